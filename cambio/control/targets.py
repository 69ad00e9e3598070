"""Checks on a gaze target before anything moves toward it, and why one is refused.

A refused target gets a phase and a reason a person can act on:

- ``invalid``: not a point: not 3 coordinates, a coordinate that is not a number (a string, a
  boolean), NaN or inf, or an integer beyond the float range.
- ``unreachable``: a real point that no pose within the joint limits fixates (both optical axes
  within the eye motion-done threshold of it). Which poses fixate what follows from the head
  description's geometry and limits alone (:mod:`cambio.kinematics.reach`); the reason names
  the limit and by how much: inside the head, nearer than the eyes can converge on, above or
  below the tilt range, beside or behind the head beyond the neck's pan range.

Points farther than :data:`FAR_M` from the head are planned at that distance in the same
direction: the eyes' directions to the two differ by less than 1e-9 rad, and the arithmetic
stays far from overflow whatever finite point is asked for.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence

import numpy as np

from cambio.kinematics import HeadDescription, clamp_eyes, solve_eyes
from cambio.kinematics.reach import NeckChoice, best_neck, eye_angles
from cambio.messages import Phase

FAR_M = 1e9  # m: farther targets are planned at this distance, same direction
EYE_ANGLE_NAMES = ("eye_tilt", "left_eye_pan", "right_eye_pan")


@dataclasses.dataclass(frozen=True)
class Rejection:
    """Why a target is refused: ``phase`` is ``invalid`` or ``unreachable`` (or ``fault``)."""

    phase: str
    reason: str


def format_point(point: Sequence[float] | np.ndarray) -> str:
    """Coordinates (m) for messages: millimetres, or 3 significant digits when huge."""
    return "[" + ", ".join(f"{v:.3f}" if abs(v) < 1e6 else f"{v:.3g}" for v in point) + "]"


def _deg(x: float) -> str:
    return f"{math.degrees(x):.1f}°"


def max_vergence(head: HeadDescription) -> float:
    """Largest vergence (rad) the eye-pan limits allow: right pan at its upper limit, left at
    its lower limit."""
    return head.limits["right_eye_pan"].upper - head.limits["left_eye_pan"].lower


def nearest_convergence_distance(head: HeadDescription) -> float:
    """Distance (m) from the baseline's midpoint of the nearest point the eyes can converge on
    symmetrically (inf when the limits allow no convergence)."""
    v = max_vergence(head)
    return 0.5 * head.baseline / math.tan(0.5 * v) if v > 0 else math.inf


def as_point(point: Sequence[float] | np.ndarray) -> np.ndarray | Rejection:
    """``point`` as a float array of shape (3,), or the Rejection that says what is wrong."""
    if isinstance(point, np.ndarray):
        if point.dtype.kind not in "iuf":
            return Rejection(Phase.INVALID, f"target {point!r} is not a list of 3 numbers")
        if point.shape != (3,):
            return Rejection(Phase.INVALID, f"target needs 3 coordinates [x, y, z] (m), got shape "
                                        f"{point.shape}")
        values = point.tolist()
    elif isinstance(point, (str, bytes)):
        return Rejection(Phase.INVALID, f"target {point!r} is not a list of 3 numbers")
    else:
        try:
            values = list(point)
        except TypeError:
            return Rejection(Phase.INVALID, f"target {point!r} is not a list of 3 numbers")
        if len(values) != 3:
            return Rejection(Phase.INVALID, f"target needs 3 coordinates [x, y, z] (m), got shape "
                                        f"({len(values)},)")
        if not all(isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
                   for v in values):
            return Rejection(Phase.INVALID, f"target {point!r} is not a list of 3 numbers")
    try:
        x, y, z = (float(v) for v in values)
    except OverflowError:
        return Rejection(Phase.INVALID, f"target {point!r} has a coordinate beyond the float range")
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return Rejection(Phase.INVALID, f"target {[x, y, z]} has non-finite coordinates")
    return np.array([x, y, z])


def to_base(point: np.ndarray, base: np.ndarray | None) -> np.ndarray:
    """A world point (m) in the head's base frame."""
    return point if base is None else base[:3, :3].T @ (point - base[:3, 3])


def planning_point(point: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
    """``point`` (m, world), or for one farther than :data:`FAR_M` from the head's base, the
    point at that distance in the same direction."""
    origin = np.zeros(3) if base is None else base[:3, 3]
    offset = point - origin
    scale = max(abs(float(v)) for v in offset)  # the norm of offset / scale cannot overflow
    if scale <= 0.5 * FAR_M:
        return point
    unit = offset / scale
    length = float(np.linalg.norm(unit))
    return point if length * scale <= FAR_M else origin + unit * (FAR_M / length)


def fixating_pose(head: HeadDescription, point: np.ndarray, tolerance: float,
                  base: np.ndarray | None = None) -> np.ndarray | Rejection:
    """A comfortable joint vector within the limits that fixates ``point`` (m, world)
    with both eyes within ``tolerance`` rad, or the ``unreachable`` Rejection saying why none
    does. Searches the whole neck range (a millisecond or so): the policies try their own
    rules first."""
    local = to_base(point, base)
    choice = best_neck(head, local)
    if choice.cost > tolerance:
        return Rejection(Phase.UNREACHABLE, unreachable_reason(head, point, local, choice))
    sol = solve_eyes(head, point, choice.pan, choice.tilt, base)
    return clamp_eyes(head, sol).joints(choice.pan, choice.tilt)


def unreachable_reason(head: HeadDescription, point: np.ndarray, local: np.ndarray,
                       choice: NeckChoice) -> str:
    """What keeps ``point`` (world; ``local`` in the base frame) from being fixated, told from
    the neck pose that comes nearest (``choice``): the limit and by how much."""
    where = format_point(point)
    ox, _, oz = head.tilt_axis_offset
    axis_radius = math.hypot(ox, oz)
    distance = float(np.linalg.norm(local))
    if distance < axis_radius:
        return (f"target {where} is inside the head: {distance:.3f} m from the neck pivot, "
                f"nearer than the eyes' tilt axis ({axis_radius:.3f} m)")
    angles = [float(a) for a in eye_angles(head, local, np.array(choice.pan),
                                           np.array(choice.tilt))]
    vergence = angles[2] - angles[1]
    if vergence > max_vergence(head):
        return (f"target {where} is nearer than the eyes can converge on: it needs "
                f"{_deg(vergence)} of vergence, the eye-pan limits allow "
                f"{_deg(max_vergence(head))} (nearest about "
                f"{nearest_convergence_distance(head):.3f} m from the eyes)")
    over = {name: max(head.limits[name].lower - angle, angle - head.limits[name].upper)
            for name, angle in zip(EYE_ANGLE_NAMES, angles, strict=True)}
    worst_name = max(over, key=lambda name: over[name])
    beyond = [f"{name} {_deg(angle)}, {_deg(over[name])} beyond its limits "
              f"{_deg(head.limits[name].lower)}..{_deg(head.limits[name].upper)}"
              for name, angle in zip(EYE_ANGLE_NAMES, angles, strict=True)
              if over[name] > 0.1 * over[worst_name]]  # not the slight misses of a compromise
    neck = []
    for name, value in (("neck_pan", choice.pan), ("neck_tilt", choice.tilt)):
        lim = head.limits[name]
        at = " at its limit" if min(abs(value - lim.lower), abs(value - lim.upper)) < 1e-6 else ""
        neck.append(f"{name} {_deg(value)}{at}")
    pan_at_limit = "neck_pan" in neck[0] and "at its limit" in neck[0]
    return (f"target {where} is beyond reach "
            f"({_where_beyond(head, local, angles, worst_name, pan_at_limit)}): it needs "
            f"{'; '.join(beyond) or 'its eyes past their limits'} with {', '.join(neck)}")


def _where_beyond(head: HeadDescription, local: np.ndarray, angles: list[float], name: str,
                  pan_at_limit: bool) -> str:
    if name == "eye_tilt":
        return ("above the tilt range" if angles[0] > head.limits["eye_tilt"].upper
                else "below the tilt range")
    if not pan_at_limit:
        return "beyond the eyes' pan range"
    azimuth = math.degrees(math.atan2(local[1], local[0]))
    side = "left" if azimuth > 0 else "right"
    where = "behind" if abs(azimuth) > 90.0 else "beside"
    return f"{where} the head, {abs(azimuth):.0f}° to the {side}, beyond the neck's pan range"
