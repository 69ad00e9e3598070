"""A body walking in a straight line, for tests: publishes ``/body/odometry`` (named in launch
files as ``tests.support.odometry:StraightWalk``; the repository root on ``PYTHONPATH``).

The body starts at ``start`` = [x, y, yaw] (m, m, rad) and walks along its heading, speeding
up at ``accel`` m/s² to ``speed`` m/s (a walker's start, not a jump in velocity); setting a
parameter starts the walk again from there, now. Each message is
stamped with the time its pose holds for, so a reader can place the body at any time:
``pose(t) = (x + vx·(t − stamp), y + vy·(t − stamp), yaw)``.
"""

from __future__ import annotations

import math
import time

from cambio import messages as m
from cambio.messages import topics
from cambio.runtime import Node, Param, Pub


class StraightWalk(Node):
    """Walks the body along a straight line (module doc)."""

    PUBLISHES = (Pub(topics.BODY_ODOMETRY, m.BodyOdometry),)
    PARAMS = (
        Param("start", list, [0.0, 0.0, 0.0], "where the walk starts: [x, y, yaw] (m, rad)"),
        Param("speed", float, 0.0, "walking speed along the heading (m/s)", min=0.0, max=1.4),
        Param("accel", float, 2.0, "acceleration up to the speed (m/s²)", min=0.01),
        Param("rate_hz", float, 100.0, "odometry rate (Hz)", min=1.0, live=False),
    )

    def on_start(self) -> None:
        self._restart()
        self.timer(self.params["rate_hz"], self.publish_odometry)

    def on_param_changed(self, name: str, value: object) -> None:
        if name == "start" and not (isinstance(value, list) and len(value) == 3):
            raise ValueError(f"start must be [x, y, yaw], got {value!r}")
        self._restart()

    def _restart(self) -> None:
        self._t0 = time.time()

    def publish_odometry(self) -> None:
        now = time.time()
        x, y, yaw = (float(v) for v in self.params["start"])
        distance, speed = walked(now - self._t0, self.params["speed"], self.params["accel"])
        c, s = math.cos(yaw), math.sin(yaw)
        self.publish(topics.BODY_ODOMETRY, m.BodyOdometry(
            header=m.Header(stamp=now), x=x + c * distance, y=y + s * distance, yaw=yaw,
            vx=c * speed, vy=s * speed))


def walked(t: float, speed: float, accel: float) -> tuple[float, float]:
    """(distance (m), speed (m/s)) ``t`` s into a walk that speeds up at ``accel`` to
    ``speed``."""
    ramp = speed / accel
    if t <= ramp:
        return 0.5 * accel * t * t, accel * t
    return 0.5 * accel * ramp * ramp + speed * (t - ramp), speed
