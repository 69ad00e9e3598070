"""Messages of the agent's body and its navigation (topics ``/body/odometry``,
``/navigation/goal``, ``/navigation/state``).

The body is planar: it moves on the world's ground plane (z = 0) and turns about z. The neck
pivot sits at the body's origin, so with the body at (x, y, yaw) the head description's base
frame is ``Trans(x, y, 0) · Rz(yaw)`` (:func:`cambio.kinematics.body_pose`). Metres, radians,
seconds; REP 103 world frame.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from .base import Header, Message, register
from .graph import MAX_COORDINATE_M

MAX_BODY_SPEED_M_S = 1.4
"""The fastest the body walks (m/s): a brisk human walk."""


def _header() -> Header:
    return Header()


def _finite(values: dict[str, float]) -> str | None:
    for name, value in values.items():
        if not math.isfinite(value):
            return f"field {name!r}: expected a finite number, got {value!r}"
    return None


@register
@dataclass(kw_only=True)
class BodyOdometry(Message):
    """The body's pose and velocity in the world frame: ``x``, ``y`` (m), ``yaw`` (rad, about
    +z, 0 facing +x); ``vx``, ``vy`` (m/s, world frame) and ``yaw_rate`` (rad/s). The header's
    stamp is the time the pose holds for."""

    SCHEMA = "cambio/BodyOdometry"
    header: Header = field(default_factory=_header)
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def content_error(self) -> str | None:
        problem = _finite({"x": self.x, "y": self.y, "yaw": self.yaw, "vx": self.vx,
                           "vy": self.vy, "yaw_rate": self.yaw_rate})
        if problem:
            return problem
        if max(abs(self.x), abs(self.y)) > MAX_COORDINATE_M:
            return f"body position beyond the {MAX_COORDINATE_M:g} m limit on world coordinates"
        return None


class GoalKind(str, enum.Enum):
    """Values of :attr:`NavigationGoal.kind`."""

    POINT = "point"
    OBJECT = "object"
    STOP = "stop"

    def __str__(self) -> str:
        return self.value


@register
@dataclass(kw_only=True)
class NavigationGoal(Message):
    """Where to walk. ``kind`` ``point``: to ``point`` = [x, y] (m, world frame), ending with
    ``yaw`` (rad) when given, else facing the way it walked. ``object``: up to the scene object
    named ``object``, stopping ``distance`` m from its surface (0: the navigation node's
    default), facing it. ``stop``: stop where it is. ``goal_id`` is echoed by every state."""

    SCHEMA = "cambio/NavigationGoal"
    header: Header = field(default_factory=_header)
    kind: str
    goal_id: int = 0
    point: list[float] | None = None
    yaw: float | None = None
    object: str = ""
    distance: float = 0.0


class NavigationPhase(str, enum.Enum):
    """Values of :attr:`NavigationState.phase` (the one list; a change bumps
    ``NavigationState.VERSION``)."""

    IDLE = "idle"
    PLANNING = "planning"
    MOVING = "moving"
    ARRIVED = "arrived"
    BLOCKED = "blocked"
    NO_PATH = "no_path"

    def __str__(self) -> str:
        return self.value


FINAL_NAVIGATION_PHASES = frozenset(p.value for p in (NavigationPhase.ARRIVED,
                                                      NavigationPhase.BLOCKED,
                                                      NavigationPhase.NO_PATH))
"""The phases that end a goal."""


@register
@dataclass(kw_only=True)
class NavigationState(Message):
    """The navigation node's state for goal ``goal_id``: ``phase`` (a :class:`NavigationPhase`
    value), ``reason`` (why, for blocked and no_path; what it does, otherwise), ``goal`` [x, y]
    (m, world frame; None when there is none), ``path`` the planned waypoints [[x, y], ...] (m),
    ``distance_left`` (m along the path)."""

    SCHEMA = "cambio/NavigationState"
    header: Header = field(default_factory=_header)
    phase: str
    goal_id: int = 0
    reason: str = ""
    goal: list[float] | None = None
    path: list[list[float]] = field(default_factory=list)
    distance_left: float = 0.0
