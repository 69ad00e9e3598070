"""When a state published every period goes out: at once when it changes, else repeated at a
lower rate (a still head's joints, a body standing still). Its readers hold the last one."""

from __future__ import annotations

import math


class Repeats:
    """Whether the state of each period goes out: at once when its key changes (or
    ``changed``), else repeated every ``1 / rate_hz`` s (``rate_hz`` 0: every period)."""

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self._key: object = None
        self._sent = -math.inf  # when the last one went out (s, the caller's clock)

    def due(self, key: object, now: float, changed: bool = False) -> bool:
        """Whether the state of ``key`` goes out at ``now`` (s); if so, it counts as sent."""
        due = changed or key != self._key or now - self._sent >= self.period_s
        if due:
            self._key, self._sent = key, now
        return due
