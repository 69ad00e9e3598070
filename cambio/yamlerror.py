"""One-line descriptions of the errors met reading YAML (a file, or a value on the command line)."""

from __future__ import annotations


def yaml_error_line(exc: Exception) -> str:
    """``not valid YAML: PROBLEM (line L, column C)`` for a ``yaml.YAMLError``, ``not UTF-8
    text (...)`` for a ``UnicodeDecodeError``: one line, where PyYAML's own text spans several."""
    if isinstance(exc, UnicodeDecodeError):
        return f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})"
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
    return f"not valid YAML: {problem}{where}"
