"""Distance from a world point to a scene's surfaces, from the scene's analytic geometry.

The shapes are the scene file's primitives, exact (not their tessellated meshes): sphere,
box, cylinder (closed, along its local z), plane (a rectangle in its local xy plane), and each
avatar's parts at its joints (:func:`cambio.render.renderer.avatar_parts`: torso box, neck
cylinder, ellipsoid head shell, spherical eyes). For the ellipsoid the distance is the
first-order estimate ``k0·(k0 − 1)/k1`` (``k0 = |q/a|``, ``k1 = |q/a²|``), exact on the
surface and within a fraction of a millimetre a few centimetres from it for a head-sized
shell. World frame and metres throughout.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cambio.kinematics import HeadDescription

from .renderer import EYE_RADIUS, avatar_parts
from .scene import Scene


def _box(q: np.ndarray, half: np.ndarray) -> float:
    d = np.abs(q) - half
    outside = float(np.linalg.norm(np.maximum(d, 0.0)))
    return outside if outside > 0.0 else float(-np.max(d))


def _cylinder(q: np.ndarray, radius: float, half_height: float) -> float:
    return _box(np.array([np.hypot(q[0], q[1]), q[2]]), np.array([radius, half_height]))


def _rectangle(q: np.ndarray, half: np.ndarray) -> float:
    d = np.maximum(np.abs(q[:2]) - half, 0.0)
    return float(np.sqrt(d @ d + q[2] ** 2))


def _ellipsoid(q: np.ndarray, axes: np.ndarray) -> float:
    k0 = float(np.linalg.norm(q / axes))
    k1 = float(np.linalg.norm(q / axes**2))
    if k1 == 0.0:
        return float(np.min(axes))  # the centre
    return abs(k0 * (k0 - 1.0) / k1)


def _local(pose: np.ndarray, point: np.ndarray) -> np.ndarray:
    return pose[:3, :3].T @ (point - pose[:3, 3])


def _shape_distance(shape: str, dims: tuple[float, ...], pose: np.ndarray,
                    point: np.ndarray) -> float:
    q = _local(pose, point)
    if shape == "sphere":
        return abs(float(np.linalg.norm(q)) - dims[0])
    if shape == "box":
        return _box(q, np.asarray(dims, dtype=float) / 2.0)
    if shape == "cylinder":
        return _cylinder(q, dims[0], dims[1] / 2.0)
    if shape == "plane":
        return _rectangle(q, np.asarray(dims, dtype=float) / 2.0)
    raise ValueError(f"unknown shape {shape!r}")


_AVATAR_PARTS = {"avatar_torso": ("box", (0.2, 0.36, 0.4)),
                 "avatar_neck": ("cylinder", (0.045, 0.12))}


def _avatar_distance(model: np.ndarray, mesh: str, point: np.ndarray) -> float:
    if mesh in _AVATAR_PARTS:
        shape, dims = _AVATAR_PARTS[mesh]
        return _shape_distance(shape, dims, model, point)
    scale = np.linalg.norm(model[:3, :3], axis=0)  # a unit sphere scaled along its axes
    pose = model.copy()
    pose[:3, :3] = model[:3, :3] / scale
    q = _local(pose, point)
    if mesh == "avatar_eye":
        return abs(float(np.linalg.norm(q)) - EYE_RADIUS)
    return _ellipsoid(q, scale)


def surface_distances(point: np.ndarray, scene: Scene,
                      avatar_joints: Mapping[str, Mapping[str, float]] | None = None,
                      agent: tuple[HeadDescription, Mapping[str, float]] | None = None,
                      ) -> dict[str, float]:
    """Distance (m) from ``point`` (world) to each object's and each avatar's surface, by
    name. ``avatar_joints``: joints (rad) per avatar name; an avatar left out is at the
    joints the scene gives it. ``agent``: the agent's head description and joints, to include
    its own body (``self``, neck pivot at the origin: what the overview camera sees)."""
    p = np.asarray(point, dtype=float)
    out = {o.name: _shape_distance(o.shape, o.dims, o.pose, p) for o in scene.objects}
    for av in scene.avatars:
        joints = dict(av.joints)
        joints.update((avatar_joints or {}).get(av.name, {}))
        parts = avatar_parts(av.head, joints, av.base, av.color, av.iris_color)
        out[av.name] = min(_avatar_distance(i.model, i.mesh, p) for i in parts)
    if agent is not None:
        parts = avatar_parts(agent[0], agent[1], np.eye(4), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        out["self"] = min(_avatar_distance(i.model, i.mesh, p) for i in parts)
    return out


def nearest_surface(point: np.ndarray, scene: Scene,
                    avatar_joints: Mapping[str, Mapping[str, float]] | None = None,
                    agent: tuple[HeadDescription, Mapping[str, float]] | None = None,
                    ) -> tuple[str, float]:
    """(name, distance in m) of the scene surface nearest ``point`` (world); arguments as
    :func:`surface_distances`."""
    distances = surface_distances(point, scene, avatar_joints, agent)
    name = min(distances, key=lambda n: distances[n])
    return name, distances[name]
