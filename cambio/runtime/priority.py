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
    lowered too. The process also takes Linux's batch policy, whose wake-ups do not preempt
    the running process: a group's many agent nodes, each woken by every message, otherwise
    delay the renderers in the middle of a pass (8 agents: 14.4 Hz eyes against 13.7,
    ``benchmarks/agents.py``)."""
    os.nice(nice)
    with contextlib.suppress(OSError):
        Path("/proc/self/autogroup").write_text(f"{nice}\n")
    with contextlib.suppress(OSError, AttributeError):  # Linux's batch policy, where there is one
        os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
