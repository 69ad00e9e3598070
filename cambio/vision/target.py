"""Attention requests to world points: the Z-buffer path of thesis §5.4 (Fig. 5.6).

- ``pixel``: the pixel of a named camera, unprojected with that camera's latest depth image
  and pose (:func:`cambio.camera.pick`, the ``glReadPixels`` + ``gluUnProject`` of the thesis);
  the object-identity image of the same render pass names the object the point lies on.
- ``world``: a world point (m) passes through.
- ``object``: the pixels that really show the object, from each camera's object-identity
  image (the renderer writes every pixel's object id with its colour and depth, the false
  colours of thesis §2.2.4). Of those, the one whose line of sight makes the smallest angle
  with the line of sight to the object's centre is unprojected: for a sphere, the point
  facing the camera; for a box, a point of the face that covers the centre; for a wall or
  floor that surrounds the camera, the visible point nearest the direction of its centre.
  Cameras are tried in the order given; the first that sees the object answers. An object
  that no camera shows is refused with the reason (outside the field of view, behind the
  camera, or occluded, naming the object its centre's pixel shows): never answered with
  another object's surface.

Frames must show the world as it was when the request arrived: each request carries the
oldest world revision it accepts (:attr:`cambio.messages.Scene.revision`), and a frame of an
older revision, or of another scene than the ``/env/scene`` whose id table names its pixels,
is not used (the request waits for a newer frame).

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
                  now: float, max_age_s: float, scene: m.Scene | None = None,
                  revision: int = 0) -> tuple[np.ndarray, str]:
    """(world point (m), name of the object it lies on) of ``pixel`` = [u, v] of ``camera``
    from its latest depth image, of world ``revision`` or later. The name is '' for a depth
    image without an object-identity image."""
    if pixel is None or len(pixel) != 2 or not all(math.isfinite(x) for x in pixel):
        raise TargetError("invalid", f"a pixel request needs two finite numbers [u, v], "
                                     f"got {pixel!r}")
    depth = fresh_depth(depths, camera, now, max_age_s)
    check_frame(depth, scene, revision)
    try:
        point = pick(float(pixel[0]), float(pixel[1]), depth.depth, depth.camera)
        return point, name_at(depth, scene, math.floor(pixel[0]), math.floor(pixel[1]))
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


def find_object(scene: m.Scene | None, name: str) -> m.SceneObject:
    """The scene object called ``name``."""
    if scene is None:
        raise TargetError("invalid", "no scene from the environment yet (/env/scene)", True)
    for obj in scene.objects:
        if obj.name == name:
            return obj
    known = ", ".join(o.name for o in scene.objects) or "none"
    raise TargetError("invalid", f"unknown object {name!r} (the scene has: {known})")


def check_frame(depth: m.Depth, scene: m.Scene | None, revision: int) -> None:
    """That ``depth`` shows world ``revision`` or later and that the ids of its
    object-identity image are those of ``scene`` (else a TargetError that waiting can cure)."""
    cam = depth.camera.name
    if depth.revision < revision:
        raise TargetError("invalid", f"the depth image of camera {cam!r} shows world revision "
                                     f"{depth.revision}, older than the request's {revision}",
                          True)
    if depth.ids is None:
        return
    if depth.ids.shape != depth.depth.shape:
        raise TargetError("invalid", f"camera {cam!r}: the object-identity image is "
                                     f"{depth.ids.shape}, the depth image {depth.depth.shape}")
    if scene is None:
        raise TargetError("invalid", "no scene from the environment yet (/env/scene)", True)
    if depth.scene_revision != scene.scene_revision:
        raise TargetError("invalid", f"the depth image of camera {cam!r} shows the scene of "
                                     f"revision {depth.scene_revision}, /env/scene is of "
                                     f"{scene.scene_revision}", True)


def name_at(depth: m.Depth, scene: m.Scene | None, iu: int, iv: int) -> str:
    """The name of the object pixel (iu, iv) of ``depth`` shows ('' without an identity image
    or for an id the scene does not know)."""
    if depth.ids is None or scene is None:
        return ""
    return scene.by_id().get(int(depth.ids[iv, iu]), "")


def visible_point(obj: m.SceneObject, depth: m.Depth) -> np.ndarray | None:
    """The point of the pixels showing ``obj`` (its id in ``depth.ids``) whose line of sight
    is nearest in angle to the line of sight through the object's centre; None when the
    camera shows none of it."""
    cam = depth.camera
    vv, uu = np.nonzero((depth.ids == obj.id) & np.isfinite(depth.depth) & (depth.depth > 0.0))
    if len(uu) == 0:
        return None
    centre = to_optical(np.asarray(obj.position, dtype=float), cam)
    rays = np.stack([(uu + 0.5 - cam.cx) / cam.fx, (vv + 0.5 - cam.cy) / cam.fy,
                     np.ones(len(uu))], axis=1)
    cosines = rays @ centre / np.linalg.norm(rays, axis=1)
    best = int(np.argmax(cosines))
    u, v = uu[best], vv[best]
    return unproject(u + 0.5, v + 0.5, float(depth.depth[v, u]), cam)


def _in_view(point: Sequence[float], cam: m.CameraInfo) -> bool:
    """Whether the world ``point`` (m) projects inside ``cam``'s image, in front of it."""
    q = to_optical(np.asarray(point, dtype=float), cam)
    if q[2] <= 0.0:
        return False
    u, v = cam.fx * q[0] / q[2] + cam.cx, cam.fy * q[1] / q[2] + cam.cy
    return 0.0 <= u < cam.width and 0.0 <= v < cam.height


def why_not_visible(obj: m.SceneObject, depth: m.Depth, scene: m.Scene) -> str:
    """Why camera ``depth.camera`` shows no pixel of ``obj``."""
    cam = depth.camera
    q = to_optical(np.asarray(obj.position, dtype=float), cam)
    if q[2] <= 0.0:
        return f"behind camera {cam.name!r}"
    u, v = cam.fx * q[0] / q[2] + cam.cx, cam.fy * q[1] / q[2] + cam.cy
    if not (0.0 <= u < cam.width and 0.0 <= v < cam.height):
        return f"outside the field of view of camera {cam.name!r}"
    other = name_at(depth, scene, math.floor(u), math.floor(v))
    if other:
        return f"occluded from camera {cam.name!r} by {other!r}"
    return f"not visible from camera {cam.name!r}"


def resolve_object(name: str, scene: m.Scene | None, depths: Mapping[str, m.Depth],
                   cameras: Sequence[str], now: float, max_age_s: float,
                   revision: int = 0) -> tuple[np.ndarray, str]:
    """(world point on the object's surface, camera that saw it) for the object called
    ``name``, from frames of world ``revision`` or later. A camera without a recent depth
    image is skipped; one whose latest frame is of an older revision or another scene makes
    the request wait (TargetError with ``missing_input``) unless another camera sees it. An
    avatar is looked at in the face: a camera with its face (the avatar's position) out of view
    does not resolve it, so a request sees ``no_surface`` and turns toward the face first."""
    if not name:
        raise TargetError("invalid", "an object request needs the object's name")
    obj = find_object(scene, name)
    problems, looked, stale = [], False, False
    for camera in cameras:
        try:
            depth = fresh_depth(depths, camera, now, max_age_s)
        except TargetError as exc:
            problems.append(exc.reason)
            continue
        try:
            check_frame(depth, scene, revision)
        except TargetError as exc:
            stale = True
            problems.append(exc.reason)
            continue
        if depth.ids is None:
            problems.append(f"camera {camera!r} publishes no object-identity image")
            continue
        looked = True
        if obj.shape == "avatar" and not _in_view(obj.position, depth.camera):
            # an avatar is looked at in the face (its position): the nearest of its pixels to
            # a face out of view would be a shoulder at the image's edge
            problems.append(f"its face is {why_not_visible(obj, depth, scene)}")
            continue
        point = visible_point(obj, depth)
        if point is not None:
            return point, camera
        problems.append(why_not_visible(obj, depth, scene))
    reason = f"object {name!r}: " + "; ".join(problems)
    if looked and not stale:
        raise TargetError("no_surface", reason)
    raise TargetError("invalid", reason, missing_input=True)
