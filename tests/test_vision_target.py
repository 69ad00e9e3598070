"""Attention requests to world points from rendered depth images (the Z-buffer path)."""

import math

import numpy as np
import pytest

from cambio import messages as m
from cambio.camera import project
from cambio.render import Renderer, parse_scene
from cambio.render.scene import Scene
from cambio.render.scene_message import scene_message
from cambio.vision import target as tg

BALL = {"name": "ball", "shape": "sphere", "radius": 0.1, "position": [1.0, 0.15, 0.1]}
BOX = {"name": "crate", "shape": "box", "size": [0.2, 0.3, 0.2], "position": [1.5, -0.3, 0.0]}
HIDDEN = {"name": "hidden", "shape": "sphere", "radius": 0.03, "position": [1.8, 0.15, 0.1]}
NOW = 1000.0


@pytest.fixture(scope="module")
def world():
    """Depth images of the left eye and the overview camera, and the scene message."""
    scene: Scene = parse_scene({"objects": [BALL, BOX, HIDDEN],
                                "overview": {"position": [0.0, 2.5, 0.5],
                                             "look_at": [1.2, 0.0, 0.0]}})
    renderer = Renderer(scene)
    try:
        depths = {}
        for cam in (renderer.eye_cameras()["left"], renderer.overview_camera()):
            _, depth, ids = renderer.render_ids(cam)
            msg = m.Depth(camera=cam, depth=depth, ids=ids, revision=3, scene_revision=1)
            msg.header.stamp = NOW
            depths[cam.name] = msg
    finally:
        renderer.release()
    return depths, scene_message(scene, {}, 3, 1)


def sphere_error(point, spec=BALL) -> float:
    return abs(np.linalg.norm(np.asarray(point) - spec["position"]) - spec["radius"])


def test_pixel_on_a_rendered_sphere_resolves_to_its_surface(world):
    depths, _ = world
    cam = depths["left"].camera
    u, v = project(np.array(BALL["position"]), cam)
    rng = np.random.default_rng(5)
    for du, dv in rng.uniform(-12, 12, size=(20, 2)):
        point, name = tg.resolve_pixel("left", [u + du, v + dv], depths, NOW, 0.5,
                                       world[1], 3)
        assert sphere_error(point) < 1e-3
        assert name == "ball"  # the environment's picking precision at 1 m


def test_background_pixel_is_no_surface(world):
    depths, scene = world
    with pytest.raises(tg.TargetError, match="background") as err:
        tg.resolve_pixel("left", [5, 5], depths, NOW, 0.5, scene)
    assert err.value.phase == "no_surface"


@pytest.mark.parametrize(("camera", "pixel", "now", "reason"), [
    ("left", [256, 10], NOW, "outside"),
    ("left", [-1, 10], NOW, "outside"),
    ("left", [float("nan"), 10], NOW, "two finite numbers"),
    ("left", [10], NOW, "two finite numbers"),
    ("right", [128, 128], NOW, "no depth image from camera 'right'"),
    ("left", [128, 128], NOW + 2.0, "2.00 s old"),
])
def test_bad_pixel_requests_are_invalid_with_the_reason(world, camera, pixel, now, reason):
    depths, scene = world
    with pytest.raises(tg.TargetError, match=reason) as err:
        tg.resolve_pixel(camera, pixel, depths, now, 0.5, scene)
    assert err.value.phase == "invalid"
    # only a missing or old depth image may come right by waiting
    assert err.value.missing_input == (reason.startswith("no depth") or reason.endswith("old"))


def test_world_point_passes_through_and_nan_is_invalid():
    np.testing.assert_array_equal(tg.resolve_world([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0])
    with pytest.raises(tg.TargetError, match="three finite"):
        tg.resolve_world([1.0, math.inf, 0.0])


def test_object_resolves_to_its_visible_point_nearest_the_centre(world):
    depths, scene = world
    point, camera = tg.resolve_object("ball", scene, depths, ["left", "overview"], NOW, 0.5)
    assert camera == "left"
    eye = depths["left"].camera.pose_matrix()[:3, 3]
    centre = np.asarray(BALL["position"])
    facing = centre - BALL["radius"] * (centre - eye) / np.linalg.norm(centre - eye)
    assert np.linalg.norm(point - facing) < 5e-3
    assert sphere_error(point) < 1e-3


def test_object_on_a_box_lies_on_the_box(world):
    depths, scene = world
    point, _ = tg.resolve_object("crate", scene, depths, ["left"], NOW, 0.5)
    local = np.abs(point - BOX["position"]) - np.asarray(BOX["size"]) / 2
    assert np.max(local) == pytest.approx(0.0, abs=1.5e-3)  # on a face
    assert np.all(local < 1.5e-3)


def test_occluded_object_falls_back_to_the_next_camera(world):
    depths, scene = world
    with pytest.raises(tg.TargetError, match="occluded from camera 'left' by 'ball'") as err:
        tg.resolve_object("hidden", scene, depths, ["left"], NOW, 0.5)
    assert err.value.phase == "no_surface"
    point, camera = tg.resolve_object("hidden", scene, depths, ["left", "overview"], NOW, 0.5)
    assert camera == "overview"
    assert sphere_error(point, HIDDEN) < 2e-3


def test_bad_object_requests(world):
    depths, scene = world
    with pytest.raises(tg.TargetError, match="unknown object 'nope'.*ball, crate, hidden") as e:
        tg.resolve_object("nope", scene, depths, ["left"], NOW, 0.5)
    assert e.value.phase == "invalid"
    with pytest.raises(tg.TargetError, match="no scene") as e:
        tg.resolve_object("ball", None, depths, ["left"], NOW, 0.5)
    assert e.value.missing_input
    with pytest.raises(tg.TargetError, match="s old") as e:
        tg.resolve_object("ball", scene, depths, ["left"], NOW + 5, 0.5)
    assert e.value.phase == "invalid"


def test_frames_older_than_the_request_or_of_another_scene_make_it_wait(world):
    depths, scene = world
    for request in (lambda: tg.resolve_object("ball", scene, depths, ["left"], NOW, 0.5, 4),
                    lambda: tg.resolve_pixel("left", [128, 128], depths, NOW, 0.5, scene, 4)):
        with pytest.raises(tg.TargetError, match="revision 3, older than the request's 4") as e:
            request()
        assert e.value.missing_input
    newer = scene_message(parse_scene({"objects": [BALL]}), {}, 9, 9)
    with pytest.raises(tg.TargetError, match="scene of revision 1, /env/scene is of 9") as e:
        tg.resolve_object("ball", newer, depths, ["left"], NOW, 0.5)
    assert e.value.missing_input


def test_an_identity_image_of_another_size_than_the_depth_is_invalid(world):
    depths, scene = world
    left = depths["left"]
    bad = m.Depth(header=left.header, camera=left.camera, depth=left.depth, ids=left.ids[:10],
                  revision=3, scene_revision=1)
    for request in (lambda: tg.resolve_object("ball", scene, {"left": bad}, ["left"], NOW, 0.5),
                    lambda: tg.resolve_pixel("left", [128, 128], {"left": bad}, NOW, 0.5,
                                             scene)):
        with pytest.raises(tg.TargetError, match=r"identity image is \(10, 256\)"):
            request()


def _avatar_view(position: list[float]) -> tuple[dict, m.Scene, m.SceneObject]:
    """The left eye's depth image of a scene with one avatar at ``position``, turned toward
    the agent; the scene message and the avatar's entry (its position is its face)."""
    scene = parse_scene({"avatars": [{"name": "bob", "position": position,
                                      "orientation_deg": [0, 0, 180]}]})
    renderer = Renderer(scene)
    try:
        cam = renderer.eye_cameras()["left"]
        _, depth, ids = renderer.render_ids(cam)
    finally:
        renderer.release()
    msg = m.Depth(camera=cam, depth=depth, ids=ids, revision=3, scene_revision=1)
    msg.header.stamp = NOW
    scene_msg = scene_message(scene, {"bob": {}}, 3, 1)
    return {"left": msg}, scene_msg, next(o for o in scene_msg.objects if o.name == "bob")


def test_an_avatar_is_looked_at_in_the_face_and_not_at_a_shoulder_when_its_face_is_out_of_view():
    depths, scene, bob = _avatar_view([1.5, 0.1, 0.0])
    point, _ = tg.resolve_object("bob", scene, depths, ["left"], NOW, 0.5)
    assert np.linalg.norm(point - bob.position) < 0.1  # on the face, between the eyes
    depths, scene, bob = _avatar_view([0.7, 0.45, 0.0])  # near, to the left: a shoulder shows
    assert np.any(depths["left"].ids == bob.id)
    with pytest.raises(tg.TargetError, match="its face is outside the field of view of camera "
                                             "'left'") as err:
        tg.resolve_object("bob", scene, depths, ["left"], NOW, 0.5)
    assert err.value.phase == "no_surface"  # the resolver turns toward the face, then looks
