"""The thesis head's eyes written out by hand (the world_T_eye chain of cambio.kinematics.head
for eyes on the neck pivot at y = ±10 thesis units), to check experiment results against."""

from __future__ import annotations

import math

import numpy as np

from .transforms import ry, rz

UNIT_M = 0.0325 / 10
"""Metres per thesis unit, as launch/heads/thesis.yaml has it."""
EYE_Y_M = {"left": 10 * UNIT_M, "right": -10 * UNIT_M}


def eye_axes(q) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per eye, its centre and optical axis (world frame, m) at joints ``q`` = (neck pan,
    neck tilt, eye tilt, left pan, right pan; rad)."""
    neck_pan, neck_tilt, eye_tilt, left, right = q
    tilt = (rz(neck_pan) @ ry(-neck_tilt) @ ry(-eye_tilt))[:3, :3]
    return {eye: (tilt @ np.array([0.0, EYE_Y_M[eye], 0.0]),
                  tilt @ rz(pan)[:3, :3] @ np.array([1.0, 0.0, 0.0]))
            for eye, pan in (("left", left), ("right", right))}


def eye_errors_deg(q, point) -> dict[str, float]:
    """Per eye, the angle (deg) between its optical axis and the direction to ``point``."""
    out = {}
    for eye, (centre, axis) in eye_axes(q).items():
        d = np.asarray(point, dtype=float) - centre
        out[eye] = math.degrees(math.atan2(np.linalg.norm(np.cross(d, axis)), d @ axis))
    return out
