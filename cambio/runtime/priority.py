"""A node process' CPU priority."""

from __future__ import annotations

import contextlib
import functools
import os
from pathlib import Path


@functools.cache
def lower_priority(nice: int) -> None:
    """Lower this process' CPU priority by ``nice`` (once per process). The launcher starts
    each node in a session of its own, and where the kernel groups sessions for scheduling
    (autogroup) a process' nice value counts only inside its session: the session's own is
    lowered too."""
    os.nice(nice)
    with contextlib.suppress(OSError):
        Path("/proc/self/autogroup").write_text(f"{nice}\n")
