"""Checks on a gaze target before anything moves toward it.

A rejected target gets a phase and a reason a person can act on:

- ``invalid``: not a point (wrong length, NaN or inf), or at or behind the eyes' plane: the
  frontal plane through the eye centres with the neck at rest (x ≤ the tilt axis' x in the
  head's base frame). The head never looks backward.
- ``unreachable``: a real point in front, but no pose within the joint limits fixates it:
  too close to the neck, nearer than the eyes can converge on, or beyond every joint's reach
  (the last one is found by the coordination policy).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from cambio.kinematics import HeadDescription, centered_neck, solve_eyes


@dataclasses.dataclass(frozen=True)
class Rejection:
    """Why a target is refused: ``phase`` is ``invalid`` or ``unreachable``."""

    phase: str
    reason: str


def _fmt(point: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in point) + "]"


def max_vergence(head: HeadDescription) -> float:
    """Largest vergence (rad) the eye-pan limits allow: right pan at its upper limit, left at
    its lower limit."""
    return head.limits["right_eye_pan"].upper - head.limits["left_eye_pan"].lower


def nearest_convergence_distance(head: HeadDescription) -> float:
    """Distance (m) from the baseline's midpoint of the nearest point the eyes can converge on
    symmetrically."""
    return 0.5 * head.baseline / math.tan(0.5 * max_vergence(head))


def as_point(point: Sequence[float] | np.ndarray) -> np.ndarray | Rejection:
    """``point`` as a float array of shape (3,), or the Rejection that says what is wrong."""
    try:
        p = np.asarray(point, dtype=float)
    except (TypeError, ValueError):
        return Rejection("invalid", f"target {point!r} is not a list of 3 numbers")
    if p.shape != (3,):
        return Rejection("invalid", f"target needs 3 coordinates [x, y, z] (m), got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        return Rejection("invalid", f"target {p.tolist()} has non-finite coordinates")
    return p


def validate_target(head: HeadDescription, point: Sequence[float] | np.ndarray,
                    base: np.ndarray | None = None) -> np.ndarray | Rejection:
    """The target as a point (m, world) when it passes the geometric checks, else why not."""
    p = as_point(point)
    if isinstance(p, Rejection):
        return p
    local = p if base is None else base[:3, :3].T @ (p - base[:3, 3])
    plane_x = head.tilt_axis_offset[0]
    if local[0] <= plane_x:
        return Rejection("invalid", f"target {_fmt(p)} is at or behind the eyes' plane "
                                    f"(x = {plane_x:.3f} m in the head's base frame)")
    centre = centered_neck(head, p, base)
    if centre is None:
        return Rejection("unreachable", f"target {_fmt(p)} is too close to the neck for the "
                                        "eyes to face it")
    needed = solve_eyes(head, p, *centre, base=base).vergence
    if needed > max_vergence(head):
        return Rejection(
            "unreachable",
            f"target {_fmt(p)} is nearer than the eyes can converge on: it needs "
            f"{math.degrees(needed):.1f}° of vergence, the eye-pan limits allow "
            f"{math.degrees(max_vergence(head)):.1f}° (nearest about "
            f"{nearest_convergence_distance(head):.3f} m from the eyes)")
    return p
