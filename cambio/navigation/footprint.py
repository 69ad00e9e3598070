"""Objects' footprints on the ground plane: the region of the world's (x, y) plane an object
covers, seen from above, and the distance of points to it.

A footprint is a convex polygon (boxes, cylinders, vertical planes and avatars: the convex
hull of the object's outline projected onto the ground) or a disc (spheres, and cylinders
standing upright). Horizontal planes (floors, table tops without legs) have none: the body
walks over them. Metres, world frame (REP 103).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import numpy as np

from cambio import messages as m

Point = Sequence[float] | np.ndarray
"""A ground point or pose given as numbers: [x, y] (m), or [x, y, yaw]."""

AVATAR_RADIUS_M = 0.25
"""The footprint of another agent (shape ``avatar``): a disc this wide about its neck pivot,
covering its torso and its head turned any way."""
VERTICAL_PLANE_MAX_NZ = math.cos(math.radians(45.0))
"""A plane whose normal is further than 45° from vertical is a wall (an obstacle); closer,
it is floor-like and walked over."""
CYLINDER_OUTLINE_POINTS = 48


@dataclasses.dataclass(frozen=True)
class Footprint:
    """The ground region of object ``name``: the disc of ``radius`` about ``center`` when
    ``polygon`` is None, else the convex ``polygon`` (K×2, counter-clockwise; K = 2 is a
    segment: a wall seen edge-on). ``mapped``: whether the global map holds it."""

    name: str
    center: np.ndarray
    radius: float = 0.0
    polygon: np.ndarray | None = None
    mapped: bool = True

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from each point (..., 2) to the footprint; 0 inside it."""
        p = np.asarray(points, dtype=float)
        if self.polygon is None:
            return np.maximum(np.linalg.norm(p - self.center, axis=-1) - self.radius, 0.0)
        return polygon_distance(p, self.polygon)


def polygon_distance(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance (m) of points (..., 2) to a convex counter-clockwise polygon (K×2); 0 inside."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    p = points[..., None, :]  # (..., 1, 2) against K edges
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-18),
                0.0, 1.0)
    nearest = a + t[..., None] * ab
    d = np.min(np.linalg.norm(p - nearest, axis=-1), axis=-1)
    if len(polygon) < 3:
        return d
    cross = ab[:, 0] * (p[..., 1] - a[:, 1]) - ab[:, 1] * (p[..., 0] - a[:, 0])
    inside = np.all(cross >= 0.0, axis=-1)
    return np.where(inside, 0.0, d)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """The convex hull (counter-clockwise, K×2) of 2-D points (N×2): Andrew's monotone chain.
    Collinear input gives its two end points."""
    pts = np.unique(np.round(np.asarray(points, dtype=float), 12), axis=0)
    if len(pts) <= 2:
        return pts

    def half(seq: Iterable[np.ndarray]) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for q in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], q) <= 0.0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(pts[::-1])
    hull = np.array(lower[:-1] + upper[:-1])
    return hull if len(hull) >= 2 else pts[[0, -1]]


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def footprint(obj: m.SceneObject) -> Footprint | None:
    """The footprint of an object of ``/env/scene`` (None for a floor-like plane); ValueError
    naming the object when its shape or sizes are unusable."""
    pose = obj.pose_matrix() if len(obj.pose) == 16 else _translation(obj.position)
    if not np.all(np.isfinite(pose)):
        raise ValueError(f"object {obj.name!r}: its pose is not finite")
    centre = pose[:2, 3].copy()
    mapped = obj.mapped
    if obj.shape == "avatar":
        return Footprint(obj.name, centre, AVATAR_RADIUS_M, mapped=mapped)
    size = list(obj.size)
    need = {"sphere": 1, "cylinder": 2, "box": 3, "plane": 2}.get(obj.shape)
    if need is None:
        raise ValueError(f"object {obj.name!r}: unknown shape {obj.shape!r}")
    if len(size) != need or not all(math.isfinite(s) and s > 0 for s in size):
        raise ValueError(f"object {obj.name!r}: a {obj.shape} needs {need} sizes > 0 m, "
                         f"got {size}")
    if obj.shape == "sphere":
        return Footprint(obj.name, centre, size[0], mapped=mapped)
    r = pose[:3, :3]
    if obj.shape == "plane" and abs(r[2, 2]) > VERTICAL_PLANE_MAX_NZ:
        return None
    outline = _outline(obj.shape, size) @ r.T + pose[:3, 3]
    if obj.shape == "cylinder" and abs(r[2, 2]) > 1.0 - 1e-12:
        return Footprint(obj.name, centre, size[0], mapped=mapped)  # upright: a disc
    hull = convex_hull(outline[:, :2])
    return Footprint(obj.name, hull.mean(axis=0), polygon=hull, mapped=mapped)


def _outline(shape: str, size: Sequence[float]) -> np.ndarray:
    """Points (N×3, object frame) whose convex hull holds the shape (a cylinder's rim is
    circumscribed, so its hull never falls short of the true outline)."""
    if shape == "box":
        h = np.asarray(size) / 2.0
        return np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1)
                         for sz in (-1, 1)])
    if shape == "plane":
        hx, hy = size[0] / 2.0, size[1] / 2.0
        return np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
    radius, height = size
    a = np.linspace(0.0, 2.0 * math.pi, CYLINDER_OUTLINE_POINTS, endpoint=False)
    rim = radius / math.cos(math.pi / CYLINDER_OUTLINE_POINTS)  # circumscribed polygon
    ring = np.stack([rim * np.cos(a), rim * np.sin(a)], axis=1)
    return np.concatenate([np.column_stack([ring, np.full(len(a), z)])
                           for z in (-height / 2.0, height / 2.0)])


def _translation(position: Sequence[float]) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = list(position)[:3]
    return pose


def footprints(objects: Iterable[m.SceneObject]) -> list[Footprint]:
    """The footprints of a scene's objects (those that have one)."""
    return [f for f in (footprint(o) for o in objects) if f is not None]
