"""A ray-cast scene of textured spheres, for testing and benchmarking the disparity baseline.

Stereo correlation needs surface texture, and the environment's renderer paints each object one
flat colour; so the disparity tests and the benchmark see these spheres instead, ray-cast
exactly in numpy (one ray per pixel centre, vectorized). Each sphere carries a grey-level
texture that is a fixed function of the world point (a sum of 3-D sinusoids, so both eyes see
the same pattern on the surface), over a uniform, texture-less background. Depth is metres
along each camera's optical axis, ``inf`` on background, as in :class:`cambio.messages.Depth`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence

import numpy as np

from cambio.camera import camera_info
from cambio.kinematics import EYES, HeadDescription, eye_poses, optical_pose
from cambio.messages import CameraInfo

BACKGROUND = 0.3
"""Grey level of the background."""


@dataclasses.dataclass(frozen=True)
class TexturedSphere:
    """A sphere (centre in the world frame, radius; metres) with a sinusoidal texture of
    spatial frequencies ``frequencies`` (rad/m) along directions drawn from ``seed``."""

    center: tuple[float, float, float]
    radius: float
    seed: int = 0
    frequencies: tuple[float, ...] = (30.0, 60.0, 120.0, 240.0, 400.0)

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Distance along each unit ray (…×3) from ``origin`` to the first hit; ``inf`` on a miss."""
        oc = origin - np.asarray(self.center, dtype=float)
        b = dirs @ oc
        disc = b * b - (oc @ oc - self.radius**2)
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        return np.where((disc >= 0.0) & (t > 0.0), t, np.inf)

    def texture(self, points: np.ndarray) -> np.ndarray:
        """Grey level in [0.1, 0.9] at world points (…×3)."""
        rng = np.random.default_rng(self.seed)
        axes = rng.normal(size=(len(self.frequencies), 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        phases = rng.uniform(0.0, 2.0 * np.pi, len(self.frequencies))
        phase = (points @ axes.T) * np.asarray(self.frequencies) + phases
        return 0.5 + 0.4 * np.sin(phase.astype(np.float32)).mean(axis=-1)


def pixel_rays(camera: CameraInfo, samples: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origin, (H·n)×(W·n)×3 unit world directions, optical z of each unit direction) of an
    n×n grid of rays inside every pixel (n = ``samples``; n = 1: the pixel centres)."""
    optical, z = _optical_rays(camera.width, camera.height, camera.fx, camera.fy, camera.cx,
                               camera.cy, samples)
    pose = camera.pose_matrix()
    return pose[:3, 3], optical @ pose[:3, :3].T, z


@functools.lru_cache(maxsize=8)
def _optical_rays(width: int, height: int, fx: float, fy: float, cx: float, cy: float,
                  n: int) -> tuple[np.ndarray, np.ndarray]:
    v, u = (np.mgrid[0 : height * n, 0 : width * n].astype(float) + 0.5) / n
    optical = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1)
    norm = np.linalg.norm(optical, axis=-1)
    return optical / norm[..., None], 1.0 / norm


def render(camera: CameraInfo, spheres: Sequence[TexturedSphere],
           samples: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Colour (H×W×3 uint8, grey; the mean of ``samples``² rays per pixel, which keeps the
    finest texture from aliasing) and depth (H×W float32, m along the optical axis, from the
    ray through each pixel's centre)."""
    image = _shade(camera, spheres, samples)
    origin, dirs, z_per_metre = pixel_rays(camera)
    t = np.full(dirs.shape[:2], np.inf)
    for sphere in spheres:
        t = np.minimum(t, sphere.intersect(origin, dirs))
    return image, (t * z_per_metre).astype(np.float32)


def _shade(camera: CameraInfo, spheres: Sequence[TexturedSphere], n: int) -> np.ndarray:
    origin, dirs, _ = pixel_rays(camera, n)
    t = np.full(dirs.shape[:2], np.inf)
    grey = np.full(dirs.shape[:2], BACKGROUND)
    for sphere in spheres:
        hit = sphere.intersect(origin, dirs)
        nearer = hit < t
        t[nearer] = hit[nearer]
        grey[nearer] = sphere.texture(origin + dirs[nearer] * hit[nearer][:, None])
    grey = grey.reshape(camera.height, n, camera.width, n).mean(axis=(1, 3))
    return np.repeat(np.round(grey * 255.0).astype(np.uint8)[..., None], 3, axis=-1)


def eye_cameras(head: HeadDescription, joints: Mapping[str, float] | np.ndarray, size: int = 256,
                fov_deg: float = 60.0) -> dict[str, CameraInfo]:
    """The two eye cameras (square, centred, ``fov_deg`` wide) at a joint state."""
    poses = eye_poses(head, joints)
    return {e: camera_info(e, size, size, fov_deg, optical_pose(poses[e])) for e in EYES}
