"""Attention requests to world points: the Z-buffer path of thesis §5.4 (Fig. 5.6).

- ``pixel``: the pixel of a named camera, unprojected with that camera's latest depth image
  and pose (:func:`cambio.camera.pick`, the ``glReadPixels`` + ``gluUnProject`` of the thesis).
- ``world``: a world point (m) passes through.
- ``object``: the named object's visible surface point nearest its centre, in the sense of
  the camera's line of sight: of the object's surface points that the camera sees, the one
  nearest the ray from the camera through the object's centre (for a sphere, whose visible
  points are all equally far from its centre, this is the point facing the camera; for a box,
  the point of the face that covers the centre). The object's centre and size come from the
  environment's scene (``/env/scene``); the pixels of each camera's depth image that can show
  the object are unprojected, and those within its bounding sphere (radius from its shape
  and size, plus :data:`SURFACE_TOL`) are taken as its surface. Cameras are tried in the
  order given; the first that sees the object answers. (The scene message carries no
  orientation, hence the bounding sphere: a surface of another object inside that sphere can
  be taken for the object's own.)

Every failure raises :class:`TargetError` with the ``phase`` to report on ``/gaze/state``
(``no_surface``: the request points at nothing; ``invalid``: it cannot be answered) and a
reason naming what was wrong.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from cambio import messages as m
from cambio.camera import PickError, pick, to_optical, unproject

SURFACE_TOL = 0.005
"""Margin (m) added to an object's bounding radius when collecting its surface points."""
AVATAR_RADIUS = 0.15
"""Bounding radius (m) of an avatar's head around its face point."""


class TargetError(ValueError):
    """A request that resolves to no world point; ``phase`` is ``no_surface`` or ``invalid``.
    ``missing_input``: the cause is an input not received yet or too old (a depth image, the
    scene), so the same request may succeed once it arrives."""

    def __init__(self, phase: str, reason: str, missing_input: bool = False):
        self.phase = phase
        self.reason = reason
        self.missing_input = missing_input
        super().__init__(reason)


def fresh_depth(depths: Mapping[str, m.Depth], camera: str, now: float,
                max_age_s: float) -> m.Depth:
    """The latest depth image of ``camera``, if there is one not older than ``max_age_s``."""
    depth = depths.get(camera)
    if depth is None:
        raise TargetError("invalid", f"no depth image from camera {camera!r} yet", True)
    age = now - depth.header.stamp
    if age > max_age_s:
        raise TargetError("invalid", f"the depth image of camera {camera!r} is {age:.2f} s old "
                                     f"(limit {max_age_s:g} s)", True)
    return depth


def resolve_pixel(camera: str, pixel: Sequence[float] | None, depths: Mapping[str, m.Depth],
                  now: float, max_age_s: float) -> np.ndarray:
    """World point (m) of ``pixel`` = [u, v] of ``camera`` from its latest depth image."""
    if pixel is None or len(pixel) != 2 or not all(math.isfinite(x) for x in pixel):
        raise TargetError("invalid", f"a pixel request needs two finite numbers [u, v], "
                                     f"got {pixel!r}")
    depth = fresh_depth(depths, camera, now, max_age_s)
    try:
        return pick(float(pixel[0]), float(pixel[1]), depth.depth, depth.camera)
    except PickError as exc:
        raise TargetError("no_surface" if exc.kind == "background" else "invalid",
                          str(exc)) from None
    except ValueError as exc:
        raise TargetError("invalid", str(exc)) from None


def resolve_world(world: Sequence[float] | None) -> np.ndarray:
    """A world request's point, checked to be three finite numbers (m)."""
    if world is None or len(world) != 3 or not all(math.isfinite(x) for x in world):
        raise TargetError("invalid", f"a world request needs three finite numbers [x, y, z] "
                                     f"(m), got {world!r}")
    return np.asarray(world, dtype=float)


def bounding_radius(obj: m.SceneObject) -> float:
    """Radius (m) of a sphere around the object's centre that contains it."""
    s = list(obj.size)
    if obj.shape == "sphere" and len(s) == 1:
        return s[0]
    if obj.shape == "cylinder" and len(s) == 2:
        return math.hypot(s[0], s[1] / 2.0)
    if obj.shape in ("box", "plane") and len(s) in (2, 3):
        return 0.5 * math.sqrt(sum(x * x for x in s))
    if obj.shape == "avatar":
        return AVATAR_RADIUS
    raise TargetError("invalid", f"object {obj.name!r}: cannot bound shape {obj.shape!r} "
                                 f"with size {s}")


def find_object(scene: m.Scene | None, name: str) -> m.SceneObject:
    """The scene object called ``name``."""
    if scene is None:
        raise TargetError("invalid", "no scene from the environment yet (/env/scene)", True)
    for obj in scene.objects:
        if obj.name == name:
            return obj
    known = ", ".join(o.name for o in scene.objects) or "none"
    raise TargetError("invalid", f"unknown object {name!r} (the scene has: {known})")


def visible_point(obj: m.SceneObject, depth: m.Depth) -> np.ndarray | None:
    """The object's surface point seen in ``depth`` nearest the line of sight through its
    centre, or None when the camera sees none of it."""
    cam = depth.camera
    center = np.asarray(obj.position, dtype=float)
    radius = bounding_radius(obj) + SURFACE_TOL
    box = _pixel_box(center, radius, cam)
    if box is None:
        return None
    u0, v0, u1, v1 = box
    window = depth.depth[v0:v1, u0:u1].astype(float)
    ok = np.isfinite(window) & (window > 0.0)
    if not ok.any():
        return None
    vv, uu = np.mgrid[v0:v1, u0:u1] + 0.5
    points = unproject(uu[ok], vv[ok], window[ok], cam)
    points = points[np.linalg.norm(points - center, axis=1) <= radius]
    if len(points) == 0:
        return None
    eye = cam.pose_matrix()[:3, 3]
    sight = center - eye
    rel = points - eye
    if np.linalg.norm(sight) > 0.0:
        sight /= np.linalg.norm(sight)
        rel = rel - np.outer(rel @ sight, sight)
    return points[int(np.argmin(np.linalg.norm(rel, axis=1)))]


def _pixel_box(center: np.ndarray, radius: float,
               cam: m.CameraInfo) -> tuple[int, int, int, int] | None:
    """(u0, v0, u1, v1): pixels that can show a sphere of ``radius`` at ``center``, from the
    projections of its bounding cube's corners (the whole image when a corner is behind the
    camera; None when the sphere is behind it or outside the image)."""
    corners = center + radius * np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1)
                                          for z in (-1, 1)], dtype=float)
    q = to_optical(corners, cam)
    if np.all(q[:, 2] <= 0.0):
        return None
    if np.any(q[:, 2] <= 0.0):
        return 0, 0, cam.width, cam.height
    u = cam.fx * q[:, 0] / q[:, 2] + cam.cx
    v = cam.fy * q[:, 1] / q[:, 2] + cam.cy
    u0, u1 = max(0, math.floor(u.min())), min(cam.width, math.ceil(u.max()))
    v0, v1 = max(0, math.floor(v.min())), min(cam.height, math.ceil(v.max()))
    return (u0, v0, u1, v1) if u0 < u1 and v0 < v1 else None


def resolve_object(name: str, scene: m.Scene | None, depths: Mapping[str, m.Depth],
                   cameras: Sequence[str], now: float, max_age_s: float) -> tuple[np.ndarray, str]:
    """(world point, camera that saw it) for the object called ``name``."""
    if not name:
        raise TargetError("invalid", "an object request needs the object's name")
    obj = find_object(scene, name)
    problems, looked = [], False
    for camera in cameras:
        try:
            depth = fresh_depth(depths, camera, now, max_age_s)
        except TargetError as exc:
            problems.append(exc.reason)
            continue
        looked = True
        point = visible_point(obj, depth)
        if point is not None:
            return point, camera
        problems.append(f"not visible from camera {camera!r}")
    reason = f"object {name!r}: " + "; ".join(problems)
    if looked:
        raise TargetError("no_surface", reason)
    raise TargetError("invalid", reason, missing_input=True)
