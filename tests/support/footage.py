"""Stereo footage of a textured sphere along a known joint trajectory, as two video files.

What a real head's two cameras would record while its eyes sweep their vergence through the
sphere's surface: frame k of each file is captured at ``k / FPS`` s, with the joints at
:func:`trajectory` of that time. The eye poses come from the head formula written out here by
hand (not :mod:`cambio.kinematics`), so tests check the camera node's poses against them.
Rendering: :mod:`cambio.vision.synthetic` (a ray-cast sphere with a surface texture).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cambio.cameras.calibration import Intrinsics, StereoCalibration
from cambio.messages import CameraInfo, JointState
from cambio.vision import synthetic as sy

from .transforms import ry, rz, tr

FPS = 30.0
WIDTH, HEIGHT, FOCAL = 384, 288, 336.0
"""The footage's cameras: square pixels, the axis through the image centre (pixels)."""
TILT_OFFSET = (0.08, 0.0, 0.10)
EYE_Y = {"left": 0.0325, "right": -0.0325}
TARGET = sy.TexturedSphere((0.85, 0.03, 0.07), 0.2, seed=7)
SWEEP_DEG = 0.6
"""The right eye's pan runs from this far inside to this far outside the fixation (deg)."""
# eye frame (x forward, y left, z up) -> optical frame (z forward, x right, y down)
_OPTICAL = np.array([[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0],
                     [0.0, 0.0, 0.0, 1.0]])


def eye_frames(q: np.ndarray) -> dict[str, np.ndarray]:
    """world_T_eye of each eye at joints ``q`` (neck pan, neck tilt, eye tilt, left pan,
    right pan; rad): Rz(pan)·Ry(−tilt)·Trans(offset)·Ry(−eye_tilt)·Trans(0, y, 0)·Rz(eye_pan)."""
    tilt = rz(q[0]) @ ry(-q[1]) @ tr(*TILT_OFFSET) @ ry(-q[2])
    return {"left": tilt @ tr(0.0, EYE_Y["left"], 0.0) @ rz(q[3]),
            "right": tilt @ tr(0.0, EYE_Y["right"], 0.0) @ rz(q[4])}


def optical(q: np.ndarray) -> dict[str, np.ndarray]:
    """world_T_optical of each eye's camera at joints ``q``."""
    return {eye: pose @ _OPTICAL for eye, pose in eye_frames(q).items()}


def surface_on_left_axis(q: np.ndarray) -> np.ndarray:
    """Where the left eye's optical axis first meets the sphere (world, m)."""
    pose = eye_frames(q)["left"]
    o, d = pose[:3, 3], pose[:3, 0]
    oc = o - np.asarray(TARGET.center)
    b = float(d @ oc)
    t = -b - math.sqrt(b * b - (float(oc @ oc) - TARGET.radius**2))
    return o + t * d


def vergence_deg(left_centre: np.ndarray, right_centre: np.ndarray, point: np.ndarray) -> float:
    """The angle (deg) at ``point`` between the lines to the two eye centres."""
    a, b = left_centre - point, right_centre - point
    return math.degrees(math.acos(float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))))


def trajectory(t: float, duration: float) -> np.ndarray:
    """Joints (rad) at time ``t`` (s): the neck turning and tilting a little, the left eye
    panning slowly, the right eye sweeping its pan from ``SWEEP_DEG`` short of fixating the
    point the left eye looks at to ``SWEEP_DEG`` beyond it."""
    q = np.array([0.03 * math.sin(1.5 * t), -0.02 + 0.015 * t, 0.01, -0.03 + 0.01 * t, 0.0])
    point = surface_on_left_axis(q)
    # the right eye's frame before its pan; the point lies in its xy plane (shared tilt)
    base = eye_frames(q)["right"] @ rz(-q[4])
    local = np.linalg.inv(base) @ np.append(point, 1.0)
    q[4] = math.atan2(local[1], local[0]) + math.radians(SWEEP_DEG * (2.0 * t / duration - 1.0))
    return q


def camera(eye: str, pose: np.ndarray) -> CameraInfo:
    return CameraInfo(name=eye, width=WIDTH, height=HEIGHT, fx=FOCAL, fy=FOCAL, cx=WIDTH / 2,
                      cy=HEIGHT / 2, near=0.05, far=30.0,
                      pose=[float(x) for x in pose.reshape(-1)])


def calibration() -> StereoCalibration:
    """The footage cameras' exact calibration: no distortion, on the eyes' axes."""
    cam = Intrinsics(WIDTH, HEIGHT, FOCAL, FOCAL, WIDTH / 2, HEIGHT / 2)
    right_from_left = np.eye(4)
    right_from_left[0, 3] = -(EYE_Y["left"] - EYE_Y["right"])  # optical x points right
    return StereoCalibration(cam, cam, right_from_left)


def write(folder: Path, frames: int) -> tuple[tuple[Path, Path], list[dict[str, np.ndarray]]]:
    """Render ``frames`` pairs along :func:`trajectory` into ``left.avi`` and ``right.avi``
    (FFV1, lossless) in ``folder``; the files' paths and the rendered pairs (eye → image)."""
    import cv2

    duration = (frames - 1) / FPS
    paths = (folder / "left.avi", folder / "right.avi")
    writers = [cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"FFV1"), FPS, (WIDTH, HEIGHT))
               for p in paths]
    rendered = []
    for k in range(frames):
        poses = optical(trajectory(k / FPS, duration))
        rendered.append({})
        for writer, eye in zip(writers, ("left", "right"), strict=True):
            image, _ = sy.render(camera(eye, poses[eye]), [TARGET])
            writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            rendered[-1][eye] = image
    for writer in writers:
        writer.release()
    return paths, rendered


def joint_states(start: float, duration: float, rate_hz: float = 100.0,
                 phase_s: float = 0.004) -> list[JointState]:
    """The trajectory as joint states stamped ``start`` + t (s), ``rate_hz`` apart, the first
    ``phase_s`` before frame 0 (so no state falls on a frame's time)."""
    from cambio.messages import JOINT_NAMES, Header

    out = []
    t = -phase_s
    while t <= duration + 0.05:
        q = trajectory(t, duration)
        out.append(JointState(header=Header(stamp=start + t), name=list(JOINT_NAMES),
                              position=[float(x) for x in q], velocity=[0.0] * 5))
        t += 1.0 / rate_hz
    return out
