"""The packaged Dynamixel configuration as the tests use it on the emulator's bus.

The emulator is a program on a pseudo-terminal: the OS schedules its replies, and on a loaded
machine one can come later than dynamixel-sdk's 34 ms wait, three tries in a row (a start-up
that failed with "no status packet" on a loaded 2-core machine). Real servos answer in
microseconds. So the tests wait :data:`EMULATED_REPLY_TIMEOUT_S` for each reply
(``reply_timeout_s``, docs/dynamixel.md), except where the SDK's own wait is the subject.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

import yaml

from cambio.hardware.dynamixel.backend import default_config_path

EMULATED_REPLY_TIMEOUT_S = 0.1


def packaged_config() -> dict:
    """The packaged head configuration (launch/heads/dynamixel_head.yaml) as a mapping."""
    with open(default_config_path()) as fh:
        return yaml.safe_load(fh)


def config_file(directory: Path, **top: object) -> str:
    """The packaged configuration with the emulator's reply wait and ``top`` keys replaced,
    written to ``directory``/head.yaml."""
    data = {**packaged_config(), "reply_timeout_s": EMULATED_REPLY_TIMEOUT_S, **top}
    path = Path(directory) / "head.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


@functools.cache
def emulated_config() -> str:
    """The packaged configuration with the emulator's reply wait, in a file of this process's
    (removed at exit)."""
    directory = tempfile.mkdtemp(prefix="cambio-emulated-head-")
    atexit.register(shutil.rmtree, directory, True)
    return config_file(Path(directory))
