"""The group experiment (thesis §6.3, Fig. 6.4): where the participants of a meeting look.

The agent (the speaker) looks at each participant in turn; the participants, other agents'
heads in the scene (:class:`cambio.render.scene.AvatarSpec`), turn head and eyes toward the
speaker. :func:`face_toward` gives a participant's joints for that: the neck centres the
point in the head (:func:`cambio.kinematics.centered_neck`, the pose the thesis turns the neck
to), then both eyes verge on it (:func:`cambio.kinematics.solve_eyes`); everything within the
participant's joint limits, so a point beyond them is looked toward as far as the head goes.
"""

from __future__ import annotations

import numpy as np

from cambio.control.policy import clamp_eyes
from cambio.kinematics import JOINT_NAMES, HeadDescription, centered_neck, solve_eyes


def face_toward(head: HeadDescription, base: np.ndarray, point: np.ndarray) -> dict[str, float]:
    """Joint positions (rad, by joint name) of a head whose neck pivot is at ``base``
    (world_T_pivot, 4×4) that face and fixate ``point`` (world, m) as far as its limits allow.
    A point too close to the neck to face keeps the neck straight."""
    point = np.asarray(point, dtype=float)
    lim = head.limits
    neck = centered_neck(head, point, base) or (0.0, 0.0)
    pan, tilt = lim["neck_pan"].clamp(neck[0]), lim["neck_tilt"].clamp(neck[1])
    try:
        eyes = clamp_eyes(head, solve_eyes(head, point, pan, tilt, base))
    except ValueError:  # the point lies on the eye-tilt axis
        return dict(zip(JOINT_NAMES, (pan, tilt, 0.0, 0.0, 0.0), strict=True))
    return dict(zip(JOINT_NAMES, (float(x) for x in eyes.joints(pan, tilt)), strict=True))
