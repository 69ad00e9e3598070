"""The thesis' coordination rule read literally, in its own units (§5.4, §5.5.4).

The thesis measures everything in one world unit, the one in which its eyes sit ±10 units from
the neck, and reads its joint limits (eyes ±15 horizontally, ±10 vertically) as that many
units of sideways displacement at the target, whatever its distance (§5.5.5: "a rotation of
15° is a displacement of 15 pixels"). Its rule, with the target's offsets from the neck's line
of sight in those units:

- vertical first: the eyes alone tilt when |DY − NeckVerDir| ≤ MaxVerDeg; otherwise the neck
  tilts to the target and the eyes correct;
- then horizontal: the eyes alone pan when |DX − NeckHorDir| ≤ MaxHorDeg − D (the vergence
  intersection area, D the half baseline); otherwise the neck pans to the target and the eyes
  converge symmetrically.

:func:`literal_goal` makes those decisions, in the frame of the eye-tilt axis at the current
neck pose, with the unit taken from the head (half its baseline is D = 10 units), and then
solves every angle exactly, so the eyes do fixate. Policy ``thesis_literal`` plans with it
(:class:`cambio.control.policy.ThesisLiteralPolicy`); policy ``thesis`` decides with the eyes'
true reach instead.
"""

from __future__ import annotations

import math

import numpy as np

from cambio.kinematics import (
    HeadDescription,
    centered_pan,
    centered_tilt,
    eyes_within_limits,
    point_in_tilt_axis_frame,
    solve_eyes,
)

HALF_BASELINE_UNITS = 10.0
"""D of §5.5.3: the half baseline, which defines the thesis' unit."""
PICK_ALLOWANCE_UNITS = 1.0
"""Slack (units) on both decisions: the tables' screen points fit their camera to within one
unit, so a point the thesis put exactly on a boundary (Table 6.1, VER_1: the left eye at its
limit) may be picked up to one unit beyond it here."""


def thesis_unit(head: HeadDescription) -> float:
    """Metres per thesis unit for ``head``: half its baseline is 10 units."""
    return head.baseline / 2.0 / HALF_BASELINE_UNITS


def unit_offsets(head: HeadDescription, point: np.ndarray, neck_pan: float, neck_tilt: float,
                 base: np.ndarray | None = None) -> tuple[float, float]:
    """(horizontal, vertical) offset of ``point`` (world, m) from the line of sight of the neck
    at (``neck_pan``, ``neck_tilt``) rad, in thesis units: |DX − NeckHorDir|, |DY − NeckVerDir|.
    Measured in the eye-tilt-axis frame, from the midpoint between the eyes."""
    _, y, z = point_in_tilt_axis_frame(head, point, neck_pan, neck_tilt, base)
    mid = 0.5 * (head.eye_y["left"] + head.eye_y["right"])
    unit = thesis_unit(head)
    return abs(y - mid) / unit, abs(z) / unit


def _limit_units(head: HeadDescription, name: str) -> float:
    lim = head.limits[name]
    return math.degrees(min(-lim.lower, lim.upper))


def literal_goal(head: HeadDescription, point: np.ndarray, neck_pan: float, neck_tilt: float,
                 base: np.ndarray | None = None) -> np.ndarray | None:
    """The joint vector (rad, JOINT_NAMES order) the literal rule ends at for ``point``, from
    the neck at (``neck_pan``, ``neck_tilt``): neck joints moved only where the rule says, eyes
    solved exactly. None when that pose leaves the eyes beyond their true limits (the caller
    then falls back on the true-reach rule)."""
    lim = head.limits
    horizontal, vertical = unit_offsets(head, point, neck_pan, neck_tilt, base)
    eye_pan_units = min(_limit_units(head, "left_eye_pan"), _limit_units(head, "right_eye_pan"))
    tilt_moves = vertical > _limit_units(head, "eye_tilt") + PICK_ALLOWANCE_UNITS
    pan_moves = horizontal > eye_pan_units - HALF_BASELINE_UNITS + PICK_ALLOWANCE_UNITS
    pan, tilt = neck_pan, neck_tilt
    if pan_moves:
        centred = centered_pan(head, point, base)
        if centred is None:
            return None
        pan = lim["neck_pan"].clamp(centred)
    if tilt_moves:
        centred = centered_tilt(head, point, pan, base)
        if centred is None:
            return None
        tilt = lim["neck_tilt"].clamp(centred)
    try:
        sol = solve_eyes(head, point, pan, tilt, base)
    except ValueError:
        return None
    return sol.joints(pan, tilt) if eyes_within_limits(head, sol) else None
