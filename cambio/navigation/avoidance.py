"""Local avoidance's eyes: the obstacles a depth image shows, as points on the ground.

A depth image (metres along the optical axis, ``inf`` on background) is unprojected into
world points; those between the floor and the top of the body are things the body would walk
into, and their ground positions (x, y) go onto the navigation map.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cambio import messages as m
from cambio.camera import unproject

FLOOR_MARGIN_M = 0.05
"""Points this little above the floor are the floor (its pixels' depth is not exact)."""


@dataclasses.dataclass(frozen=True)
class Sight:
    """What a depth image shows in the body's way: ground points (N×2, m, world frame) and
    each one's object id (0 where the image has no ids)."""

    points: np.ndarray
    ids: np.ndarray


def obstacles_in_depth(depth: np.ndarray, camera: m.CameraInfo, ids: np.ndarray | None = None,
                       *, floor_z: float, top_z: float, max_range: float = 4.0,
                       skip_ids: frozenset[int] = frozenset(), stride: int = 2) -> Sight:
    """The obstacle points of ``depth`` (H×W) seen by ``camera``: every ``stride``-th pixel
    nearer than ``max_range`` m whose world point lies above ``floor_z`` (plus
    :data:`FLOOR_MARGIN_M`) and below ``top_z`` (m); pixels whose id is in ``skip_ids`` (the
    agent itself, objects the map holds already) are left out."""
    if depth.ndim != 2 or (ids is not None and ids.shape != depth.shape):
        raise ValueError(f"depth image of shape {list(depth.shape)} (ids "
                         f"{None if ids is None else list(ids.shape)}): expected H×W for both")
    z = depth[::stride, ::stride].astype(float)
    v, u = np.mgrid[0:depth.shape[0]:stride, 0:depth.shape[1]:stride]
    ok = np.isfinite(z) & (z > 0) & (z < max_range)
    tag = ids[::stride, ::stride].astype(np.int64) if ids is not None else np.zeros_like(v)
    if skip_ids:
        ok &= ~np.isin(tag, list(skip_ids))
    world = unproject(u[ok] + 0.5, v[ok] + 0.5, z[ok], camera)
    keep = (world[:, 2] > floor_z + FLOOR_MARGIN_M) & (world[:, 2] < top_z)
    return Sight(world[keep, :2], tag[ok][keep])
