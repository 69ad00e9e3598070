"""Analytic surfaces of a scene, from its specification rather than from rendered images: the
distance (m) from world points to each object's surface (planes, boxes, spheres, cylinders;
an avatar as the union of its torso box, neck cylinder, head ellipsoid and eyeballs at its
joints); and how far an avatar's eyes look from a point."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from cambio.kinematics import HeadDescription, eye_axes
from cambio.messages import SELF_NAME
from cambio.render.renderer import NECK_SIZE, TORSO_SIZE, avatar_parts
from cambio.render.scene import AvatarSpec, Scene


def _local(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    inv = np.linalg.inv(pose)
    return points @ inv[:3, :3].T + inv[:3, 3]


def _box(q: np.ndarray) -> np.ndarray:
    """|signed distance| to a box from q = |local point| − half sizes (any dimension)."""
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return np.abs(outside + inside)


def primitive_distance(shape: str, dims: tuple[float, ...], pose: np.ndarray,
                       points: np.ndarray) -> np.ndarray:
    """Distance of each of ``points`` (N×3, world) to a scene primitive's surface."""
    p = _local(pose, np.atleast_2d(points))
    if shape == "sphere":
        return np.abs(np.linalg.norm(p, axis=1) - dims[0])
    if shape == "box":
        return _box(np.abs(p) - np.asarray(dims) / 2.0)
    if shape == "cylinder":
        radial = np.hypot(p[:, 0], p[:, 1]) - dims[0]
        return _box(np.stack([radial, np.abs(p[:, 2]) - dims[1] / 2.0], axis=1))
    if shape == "plane":
        out = np.maximum(np.abs(p[:, :2]) - np.asarray(dims) / 2.0, 0.0)
        return np.sqrt((out ** 2).sum(axis=1) + p[:, 2] ** 2)
    raise ValueError(f"no analytic surface for shape {shape!r}")


def _ellipsoid(model: np.ndarray, points: np.ndarray) -> np.ndarray:
    """An upper bound of the distance to the unit sphere under ``model`` (an ellipsoid): the
    distance to the point on the same ray from its centre."""
    radial = np.abs(np.linalg.norm(_local(model, points), axis=1) - 1.0)
    return radial * np.linalg.svd(model[:3, :3], compute_uv=False).max()


def head_distance(head: HeadDescription, joints: Mapping[str, float], base: np.ndarray,
                  points: np.ndarray) -> np.ndarray:
    """Distance of ``points`` to a head (an avatar's, or the agent's at the origin)."""
    points = np.atleast_2d(points)
    parts = []
    for item in avatar_parts(head, joints, base, (0, 0, 0), (0, 0, 0)):
        if item.mesh == "avatar_torso":
            parts.append(primitive_distance("box", TORSO_SIZE, item.model, points))
        elif item.mesh == "avatar_neck":
            parts.append(primitive_distance("cylinder", NECK_SIZE, item.model, points))
        else:
            parts.append(_ellipsoid(item.model, points))
    return np.min(parts, axis=0)


def distances(scene: Scene, points: np.ndarray,
              avatar_joints: Mapping[str, Mapping[str, float]] | None = None,
              agent_joints: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
    """Per object name (and :data:`SELF_NAME` for the agent's own head when
    ``agent_joints`` is given): the distance of each point to its surface."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    out = {o.name: primitive_distance(o.shape, o.dims, o.pose, points) for o in scene.objects}
    for av in scene.avatars:
        joints = (avatar_joints or {}).get(av.name, av.joints)
        out[av.name] = head_distance(av.head, joints, av.base, points)
    if agent_joints is not None:
        out[SELF_NAME] = head_distance(HeadDescription(), agent_joints, np.eye(4), points)
    return out


def eyes_off_deg(av: AvatarSpec, point: np.ndarray) -> float:
    """The larger angle (deg) between avatar ``av``'s eye axes (at its joints ``av.joints``,
    on its base) and the world point ``point`` (m)."""
    worst = 0.0
    for centre, axis in eye_axes(av.head, av.joints, av.base).values():
        to = (point - centre) / np.linalg.norm(point - centre)
        worst = max(worst, math.degrees(math.acos(float(np.clip(axis @ to, -1.0, 1.0)))))
    return worst
