"""Exact inverse kinematics of the binocular head and the gaze quantities derived from a pose.

World frame REP 103 (x forward, y left, z up), metres and radians. Joint vectors are in
:data:`~cambio.kinematics.head.JOINT_NAMES` order. The chain is the one of
:mod:`cambio.kinematics.head`; the inverse rests on its one structural fact: both eye centres
lie on the shared eye-tilt axis. So for any neck pose the eye tilt that puts the target in the
plane containing the baseline exists, and inside that plane each eye pans onto the target. This
is the thesis' generalized model (§5.5.6) solved exactly instead of in its pixel-per-degree unit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from .head import EYES, HeadDescription, eye_poses, joint_vector

NECK_PAN, NECK_TILT, EYE_TILT, LEFT_PAN, RIGHT_PAN = range(5)
EYE_PAN_INDEX = {"left": LEFT_PAN, "right": RIGHT_PAN}

_PARALLEL_EPS = 1e-12


@dataclasses.dataclass(frozen=True)
class EyeSolution:
    """Eye joint angles (rad) that fixate a point for a given neck pose."""

    eye_tilt: float
    left_pan: float
    right_pan: float

    @property
    def vergence(self) -> float:
        return self.right_pan - self.left_pan

    def joints(self, neck_pan: float, neck_tilt: float) -> np.ndarray:
        """The full joint vector with this eye solution and the given neck pose."""
        return np.array([neck_pan, neck_tilt, self.eye_tilt, self.left_pan, self.right_pan])


def _base_inverse(point: np.ndarray, base: np.ndarray | None) -> np.ndarray:
    if base is None:
        return point
    return base[:3, :3].T @ (point - base[:3, 3])


def point_in_tilt_axis_frame(head: HeadDescription, point: np.ndarray, neck_pan: float,
                             neck_tilt: float, base: np.ndarray | None = None) -> np.ndarray:
    """``point`` (world, m) in the frame on the eye-tilt axis before the eye tilt rotates it.

    That frame is the neck frame moved by ``tilt_axis_offset``; its y axis is the tilt axis.
    """
    x, y, z = _base_inverse(np.asarray(point, dtype=float), base)
    c, s = math.cos(neck_pan), math.sin(neck_pan)
    x1, y1 = c * x + s * y, -s * x + c * y
    ct, st = math.cos(neck_tilt), math.sin(neck_tilt)
    x2, z2 = ct * x1 + st * z, -st * x1 + ct * z
    ox, oy, oz = head.tilt_axis_offset
    return np.array([x2 - ox, y1 - oy, z2 - oz])


def solve_eyes(head: HeadDescription, point: np.ndarray, neck_pan: float, neck_tilt: float,
               base: np.ndarray | None = None) -> EyeSolution:
    """The eye tilt and pans that put ``point`` (world, m) on both optical axes.

    Exact for any head description. Limits are not applied: check them with
    :func:`eyes_within_limits`. Raises ValueError when the point lies on the eye-tilt axis,
    where no tilt is defined.
    """
    x, y, z = point_in_tilt_axis_frame(head, point, neck_pan, neck_tilt, base)
    forward = math.hypot(x, z)
    if forward < 1e-9:
        raise ValueError(f"point {list(map(float, point))} lies on the eye-tilt axis")
    tilt = math.atan2(z, x)
    pans = {e: math.atan2(y - head.eye_y[e], forward) for e in EYES}
    return EyeSolution(tilt, pans["left"], pans["right"])


def centered_pan(head: HeadDescription, point: np.ndarray,
                 base: np.ndarray | None = None) -> float | None:
    """Neck pan (rad) that puts ``point`` (world, m) on the plane midway between the eyes, so
    that the eyes converge on it symmetrically. ``None`` when the point is so close to the
    neck's pan axis that no pan does. Limits are not applied."""
    x, y, _ = _base_inverse(np.asarray(point, dtype=float), base)
    mid_y = head.tilt_axis_offset[1] + 0.5 * (head.eye_y["left"] + head.eye_y["right"])
    r = math.hypot(x, y)
    if r <= abs(mid_y):
        return None
    return math.atan2(y, x) - math.asin(mid_y / r)


def centered_tilt(head: HeadDescription, point: np.ndarray, neck_pan: float,
                  base: np.ndarray | None = None) -> float | None:
    """Neck tilt (rad) that, with the given neck pan, brings ``point`` level with the eyes
    (eye tilt zero) and in front of them. ``None`` when no tilt does. Limits are not applied."""
    x, y, z = _base_inverse(np.asarray(point, dtype=float), base)
    ox, _, oz = head.tilt_axis_offset
    x1 = math.cos(neck_pan) * x + math.sin(neck_pan) * y
    rho = math.hypot(x1, z)
    if rho <= abs(oz):
        return None
    if math.sqrt(rho * rho - oz * oz) - ox <= 0:
        return None
    return math.atan2(z, x1) - math.asin(oz / rho)


def centered_neck(head: HeadDescription, point: np.ndarray,
                  base: np.ndarray | None = None) -> tuple[float, float] | None:
    """Neck (pan, tilt) (rad) that centres ``point`` in the head: on the plane midway between
    the eyes and level with them, so the eyes fixate it with symmetric vergence and no tilt.
    It is the pose the thesis turns the neck to ("the neck moves to the target, then the eyes
    correct"). ``None`` when no pose puts the point in front of the eyes (too close to the
    neck). Joint limits are not applied.
    """
    pan = centered_pan(head, point, base)
    if pan is None:
        return None
    tilt = centered_tilt(head, point, pan, base)
    return None if tilt is None else (pan, tilt)


def eyes_within_limits(head: HeadDescription, solution: EyeSolution, tol: float = 1e-9) -> bool:
    lim = head.limits
    return (lim["eye_tilt"].contains(solution.eye_tilt, tol)
            and lim["left_eye_pan"].contains(solution.left_pan, tol)
            and lim["right_eye_pan"].contains(solution.right_pan, tol))


def clamp_eyes(head: HeadDescription, sol: EyeSolution) -> EyeSolution:
    """``sol`` within the eye limits, shifting both pans together (keeping the vergence) where
    one pan is out of range; each pan is clamped on its own only when the vergence itself is
    beyond what the limits allow."""
    lim = head.limits
    ll, lr = lim["left_eye_pan"], lim["right_eye_pan"]
    lo = max(ll.lower - sol.left_pan, lr.lower - sol.right_pan)
    hi = min(ll.upper - sol.left_pan, lr.upper - sol.right_pan)
    tilt = lim["eye_tilt"].clamp(sol.eye_tilt)
    if lo <= hi:
        shift = min(max(0.0, lo), hi)
        return EyeSolution(tilt, sol.left_pan + shift, sol.right_pan + shift)
    return EyeSolution(tilt, ll.clamp(sol.left_pan), lr.clamp(sol.right_pan))


def eye_axes(head: HeadDescription, joints: Mapping[str, float] | np.ndarray,
             base: np.ndarray | None = None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per eye: (centre (m, world), unit optical-axis direction (world))."""
    poses = eye_poses(head, joints, base)
    return {e: (p[:3, 3].copy(), p[:3, 0].copy()) for e, p in poses.items()}


def fixation_point(head: HeadDescription, joints: Mapping[str, float] | np.ndarray,
                   base: np.ndarray | None = None) -> np.ndarray | None:
    """Midpoint (m, world) of the shortest segment between the two optical axes.

    ``None`` when the axes are parallel or diverge (their closest points lie at or behind an
    eye), i.e. the eyes fixate nothing.
    """
    axes = eye_axes(head, joints, base)
    return closest_midpoint(*axes["left"], *axes["right"])


def closest_midpoint(c1: np.ndarray, d1: np.ndarray, c2: np.ndarray, d2: np.ndarray
                     ) -> np.ndarray | None:
    """Midpoint of the shortest segment between the rays ``c + t·d`` (t > 0, unit ``d``);
    ``None`` when they are parallel or their closest points are not both ahead."""
    w0 = c1 - c2
    b = float(d1 @ d2)
    d, e = float(d1 @ w0), float(d2 @ w0)
    denom = 1.0 - b * b
    if denom < _PARALLEL_EPS:
        return None
    t1 = (b * e - d) / denom
    t2 = (e - b * d) / denom
    if t1 <= 0 or t2 <= 0:
        return None
    return 0.5 * ((c1 + t1 * d1) + (c2 + t2 * d2))


def _angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Angle (rad) between two vectors of any finite length (scaled first: no overflow)."""
    (a, b, c), (x, y, z) = u.tolist(), v.tolist()
    su, sv = max(abs(a), abs(b), abs(c)) or 1.0, max(abs(x), abs(y), abs(z)) or 1.0
    a, b, c, x, y, z = a / su, b / su, c / su, x / sv, y / sv, z / sv
    cross = math.hypot(b * z - c * y, c * x - a * z, a * y - b * x)
    return math.atan2(cross, a * x + b * y + c * z)


def eye_errors(head: HeadDescription, joints: Mapping[str, float] | np.ndarray,
               point: np.ndarray, base: np.ndarray | None = None) -> dict[str, float]:
    """Per eye: angle (rad) between its optical axis and the line from its centre to ``point``."""
    return axis_errors(eye_axes(head, joints, base), point)


def axis_errors(axes: Mapping[str, tuple[np.ndarray, np.ndarray]],
                point: np.ndarray) -> dict[str, float]:
    """Per eye of ``axes`` (:func:`eye_axes`): the angle (rad) between its optical axis and the
    line from its centre to ``point`` (m, the axes' frame)."""
    p = np.asarray(point, dtype=float)
    return {e: _angle_between(d, p - c) for e, (c, d) in axes.items()}


@dataclasses.dataclass(frozen=True)
class GazeAngles:
    """Eye angles relative to the head (rad): vergence = right pan − left pan (positive when
    the axes converge), version = mean pan (positive to the left), tilt = the shared eye tilt
    (positive up)."""

    vergence: float
    version: float
    tilt: float


def gaze_angles(joints: Mapping[str, float] | np.ndarray) -> GazeAngles:
    q = joint_vector(joints)
    return GazeAngles(q[RIGHT_PAN] - q[LEFT_PAN], 0.5 * (q[LEFT_PAN] + q[RIGHT_PAN]), q[EYE_TILT])


@dataclasses.dataclass(frozen=True)
class Displacement:
    """One eye's rotation (rad) from its current line of sight to a new point (thesis §5.5.6,
    eq. 5.10–5.11): ``total`` is the 3D angle, ``horizontal`` the angle between the two lines
    projected on the world x–y plane, ``vertical`` their elevation difference."""

    total: float
    horizontal: float
    vertical: float


def displacement_angles(head: HeadDescription, joints: Mapping[str, float] | np.ndarray,
                        point: np.ndarray, base: np.ndarray | None = None
                        ) -> dict[str, Displacement]:
    """The thesis' generalized displacement model: for each eye, the angles between the line
    from the eye to where it looks now (its optical axis, which passes through the current
    fixation point) and the line from the eye to ``point``."""
    p = np.asarray(point, dtype=float)
    out = {}
    for e, (c, d1) in eye_axes(head, joints, base).items():
        d2 = p - c
        h1, h2 = math.atan2(d1[1], d1[0]), math.atan2(d2[1], d2[0])
        horizontal = abs(math.remainder(h2 - h1, math.tau))
        vertical = abs(math.atan2(d2[2], math.hypot(d2[0], d2[1]))
                       - math.atan2(d1[2], math.hypot(d1[0], d1[1])))
        out[e] = Displacement(_angle_between(d1, d2), horizontal, vertical)
    return out


def eye_direction_in_head(eye_tilt: float, pan: float) -> np.ndarray:
    """Unit optical-axis direction of an eye in the neck frame (eyes' rotation only)."""
    return np.array([math.cos(eye_tilt) * math.cos(pan), math.sin(pan),
                     math.sin(eye_tilt) * math.cos(pan)])


def eye_rotations(q0: np.ndarray, q1: np.ndarray) -> dict[str, float]:
    """Per eye: angle (rad) its line of sight turns in the head going from pose q0 to q1."""
    out = {}
    for e, i in EYE_PAN_INDEX.items():
        a = eye_direction_in_head(q0[EYE_TILT], q0[i])
        b = eye_direction_in_head(q1[EYE_TILT], q1[i])
        out[e] = _angle_between(a, b)
    return out
