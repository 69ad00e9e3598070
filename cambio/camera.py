"""Pinhole camera geometry shared by the environment, perception and control nodes.

Conventions (those of :class:`cambio.messages.CameraInfo`): the optical frame has z forward,
x right, y down; image coordinates are continuous, pixel (u, v) covers [u, u+1) × [v, v+1)
and has its centre at (u + 0.5, v + 0.5); a point (X, Y, Z) of the optical frame projects to
(fx·X/Z + cx, fy·Y/Z + cy). Depth is Z in metres (along the optical axis), ``inf`` where a
depth image shows background. World frame REP 103, metres.

:func:`project` and :func:`unproject` are inverses of each other in continuous coordinates;
:func:`pick` takes a pixel's integer index and unprojects its centre with the depth stored
there (``glReadPixels`` + ``gluUnProject``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cambio.messages import CameraInfo

DEFAULT_NEAR = 0.05
"""Default near clip plane (m)."""
DEFAULT_FAR = 30.0
"""Default far clip plane (m)."""


class PickError(ValueError):
    """A pixel that has no world point. ``kind`` is ``"outside"`` (not in the image) or
    ``"background"`` (nothing was rendered there)."""

    def __init__(self, kind: str, message: str):
        self.kind = kind
        super().__init__(message)


def focal_length(width: int, fov_deg: float) -> float:
    """Focal length (pixels) of a camera ``width`` pixels wide with horizontal FOV ``fov_deg``."""
    if not 0.0 < fov_deg < 180.0:
        raise ValueError(f"field of view must be in (0, 180) degrees, got {fov_deg}")
    return (width / 2.0) / math.tan(math.radians(fov_deg) / 2.0)


def camera_info(name: str, width: int, height: int, fov_deg: float, pose: np.ndarray,
                near: float = DEFAULT_NEAR, far: float = DEFAULT_FAR) -> CameraInfo:
    """A camera with square pixels, its axis through the image centre and horizontal field of
    view ``fov_deg``; ``pose`` is world_T_optical (4×4)."""
    if width < 1 or height < 1:
        raise ValueError(f"camera {name!r}: image size must be positive, got {width}×{height}")
    if not 0.0 < near < far:
        raise ValueError(f"camera {name!r}: need 0 < near < far, got near={near}, far={far}")
    f = focal_length(width, fov_deg)
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (4, 4):
        raise ValueError(f"camera {name!r}: pose must be 4×4, got shape {pose.shape}")
    return CameraInfo(name=name, width=int(width), height=int(height), fx=f, fy=f,
                      cx=width / 2.0, cy=height / 2.0, near=float(near), far=float(far),
                      pose=[float(x) for x in pose.reshape(-1)])


def look_at(position: Sequence[float], target: Sequence[float],
            up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """world_T_optical of a camera at ``position`` whose optical axis points at ``target``
    with image "up" (−y) as close to world ``up`` as possible."""
    p = np.asarray(position, dtype=float)
    z = np.asarray(target, dtype=float) - p
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("look_at: position and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to 'up'")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, p
    return pose


def to_optical(points_world: np.ndarray, camera: CameraInfo) -> np.ndarray:
    """Points (..., 3) from the world frame into ``camera``'s optical frame."""
    pose = camera.pose_matrix()
    p = np.asarray(points_world, dtype=float)
    return (p - pose[:3, 3]) @ pose[:3, :3]


def project(points_world: np.ndarray | Sequence[float], camera: CameraInfo) -> np.ndarray:
    """Continuous image coordinates (..., 2) = (u, v) of world points (..., 3).

    Raises ValueError for a point that is not in front of the camera (Z <= 0)."""
    q = to_optical(np.asarray(points_world, dtype=float), camera)
    z = q[..., 2]
    if np.any(z <= 0.0):
        raise ValueError(f"camera {camera.name!r}: point(s) behind the camera "
                         f"(optical z = {np.min(z):.4g} m)")
    u = camera.fx * q[..., 0] / z + camera.cx
    v = camera.fy * q[..., 1] / z + camera.cy
    return np.stack([u, v], axis=-1)


def unproject(u: np.ndarray | float, v: np.ndarray | float, depth: np.ndarray | float,
              camera: CameraInfo) -> np.ndarray:
    """World points (..., 3) at continuous image coordinates (u, v) and depth Z (m, along the
    optical axis); the arguments broadcast against each other."""
    z = np.asarray(depth, dtype=float)
    x = (np.asarray(u, dtype=float) - camera.cx) / camera.fx * z
    y = (np.asarray(v, dtype=float) - camera.cy) / camera.fy * z
    q = np.stack(np.broadcast_arrays(x, y, z), axis=-1)
    pose = camera.pose_matrix()
    return q @ pose[:3, :3].T + pose[:3, 3]


def pick(u: float, v: float, depth_image: np.ndarray, camera: CameraInfo) -> np.ndarray:
    """The world point (3,) seen at pixel (u, v) of ``camera``: the pixel's centre unprojected
    with the depth stored there. Fractional u, v select the pixel that contains them.

    Raises :class:`PickError` when the pixel is outside the image or shows background, and
    ValueError when the depth image does not match the camera's size."""
    h, w = camera.height, camera.width
    if depth_image.shape != (h, w):
        raise ValueError(f"camera {camera.name!r}: depth image is {depth_image.shape}, "
                         f"expected ({h}, {w})")
    if not (math.isfinite(u) and math.isfinite(v)):
        raise PickError("outside", f"camera {camera.name!r}: pixel ({u}, {v}) is not finite")
    iu, iv = math.floor(u), math.floor(v)
    if not (0 <= iu < w and 0 <= iv < h):
        raise PickError("outside", f"camera {camera.name!r}: pixel ({u}, {v}) is outside the "
                                   f"{w}×{h} image")
    z = float(depth_image[iv, iu])
    if not math.isfinite(z) or z <= 0.0:
        raise PickError("background", f"camera {camera.name!r}: pixel ({iu}, {iv}) shows "
                                      "background (no surface)")
    return unproject(iu + 0.5, iv + 0.5, z, camera)
