"""The default head on a moving body, computed independently of ``cambio.kinematics``: the
tests' own chain world → body → neck → eyes, written out from the graph contract with
explicit rotation matrices (REP 103, metres, radians).

    world_T_eye(i) = Trans(x, y, 0) · Rz(yaw) · Rz(neck_pan) · Ry(−neck_tilt) · Trans(0.08, 0, 0.10)
                     · Ry(−eye_tilt) · Trans(0, y_i, 0) · Rz(eye_pan_i)
"""

from __future__ import annotations

import math

import numpy as np

EYE_Y = {"left": 0.0325, "right": -0.0325}
TILT_OFFSET = np.array([0.08, 0.0, 0.10])
JOINTS = ("neck_pan", "neck_tilt", "eye_tilt", "left_eye_pan", "right_eye_pan")


def _rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0],
                     [0.0, 0.0, 1.0]])


def _ry(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                     [-math.sin(a), 0.0, math.cos(a)]])


def eye_centre_and_axis(body: tuple[float, float, float], joints: dict[str, float] | list,
                        eye: str) -> tuple[np.ndarray, np.ndarray]:
    """World position (m) of ``eye``'s centre and its unit optical axis, the body at
    (x, y, yaw) and the head at ``joints`` (a mapping, or five values in JOINTS order)."""
    q = dict(zip(JOINTS, joints, strict=True)) if not isinstance(joints, dict) else joints
    x, y, yaw = body
    neck = _rz(yaw) @ _rz(q["neck_pan"]) @ _ry(-q["neck_tilt"])
    tilt = neck @ _ry(-q["eye_tilt"])
    pan = q["left_eye_pan"] if eye == "left" else q["right_eye_pan"]
    centre = np.array([x, y, 0.0]) + neck @ TILT_OFFSET + tilt @ np.array([0.0, EYE_Y[eye], 0.0])
    axis = tilt @ _rz(pan) @ np.array([1.0, 0.0, 0.0])
    return centre, axis


def eye_error(body: tuple[float, float, float], joints, eye: str, point) -> float:
    """Angle (rad) between ``eye``'s optical axis and the direction to ``point`` (m, world)."""
    centre, axis = eye_centre_and_axis(body, joints, eye)
    d = np.asarray(point, dtype=float) - centre
    cos = float(np.dot(axis, d) / np.linalg.norm(d))
    return math.acos(max(-1.0, min(1.0, cos)))


def eye_angles(body: tuple[float, float, float], neck_pan: float, neck_tilt: float,
               point) -> dict[str, float]:
    """The eye joints (rad) that fixate ``point`` exactly from the given body pose and neck:
    eye_tilt and each eye's pan, solved in the tilt-axis frame (the eye centres lie on it)."""
    x, y, yaw = body
    neck = _rz(yaw) @ _rz(neck_pan) @ _ry(-neck_tilt)
    p = neck.T @ (np.asarray(point, dtype=float) - np.array([x, y, 0.0])) - TILT_OFFSET
    tilt = math.atan2(p[2], p[0])  # rotate about y so the point lies in the eyes' plane
    forward = math.hypot(p[0], p[2])
    out = {"eye_tilt": tilt}
    for eye, ey in EYE_Y.items():
        out[f"{eye}_eye_pan"] = math.atan2(p[1] - ey, forward)
    return out
