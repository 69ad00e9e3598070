"""Reading YAML (a file, or a value on the command line) with one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def yaml_error_line(exc: Exception) -> str:
    """``not valid YAML: PROBLEM (line L, column C)`` for a ``yaml.YAMLError``, ``not UTF-8
    text (...)`` for a ``UnicodeDecodeError``: one line, where PyYAML's own text spans several."""
    if isinstance(exc, UnicodeDecodeError):
        return f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})"
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
    return f"not valid YAML: {problem}{where}"


def read_yaml(path: str | Path, error: type[Exception] = ValueError, what: str = "") -> Any:
    """The content of the YAML file at ``path`` (None when it is empty). Any problem raises
    ``error`` with one line naming the file: ``PATH: cannot read WHAT: REASON`` or
    ``PATH: not valid YAML: ...``."""
    import yaml

    try:
        return yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        label = f"cannot read {what}" if what else "cannot read"
        raise error(f"{path}: {label}: {exc.strerror or exc}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise error(f"{path}: {yaml_error_line(exc)}") from None
