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


# --- pixel requests with a window (a saliency map's cell) -------------------------------------

W, H = 40, 30
SIDES = [(du, dv) for du in (-1, 0, 1) for dv in (-1, 0, 1) if du or dv]
"""Where the near surface lies, seen from the window's centre: every direction."""


def flat_camera() -> m.CameraInfo:
    return m.CameraInfo(name="left", width=W, height=H, fx=40.0, fy=40.0, cx=W / 2, cy=H / 2,
                        near=0.05, far=30.0, pose=np.eye(4).reshape(-1).tolist())


def occluded(side: tuple[int, int], near: float = 0.8, far: float = 2.0,
             at: tuple[int, int] = (20, 15)) -> np.ndarray:
    """A depth image of a far plane with a near surface over the half-plane beyond the pixel
    ``at`` toward ``side`` (the pixel ``at`` itself shows the far plane)."""
    vv, uu = np.mgrid[0:H, 0:W]
    ahead = (uu - at[0]) * side[0] + (vv - at[1]) * side[1] > 0
    return np.where(ahead, near, far).astype(np.float32)


@pytest.mark.parametrize("side", SIDES)
def test_a_window_across_an_occluding_edge_resolves_inside_the_occluder(side):
    cam = flat_camera()
    depth = occluded(side)
    u, v = 20.5, 15.5  # the centre of pixel (20, 15), which shows the far plane
    iu, iv = tg.window_pixel(u, v, 2.0, depth, cam)
    assert depth[iv, iu] == np.float32(0.8), (iu, iv)
    assert max(abs(iu + 0.5 - u), abs(iv + 0.5 - v)) <= 2.0  # within the window
    # not on the occluder's rim: of the window's occluder pixels, one with most occluder
    # pixels among its eight neighbours
    near = np.pad(depth == np.float32(0.8), 1)
    support = sum(near[1 + dr:1 + dr + H, 1 + dc:1 + dc + W].astype(int)
                  for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc)
    window = (depth == np.float32(0.8))[13:18, 18:23]
    assert support[iv, iu] == support[13:18, 18:23][window].max() >= 5
    # without a window the same pixel request lands behind the edge
    assert depth[math.floor(v), math.floor(u)] == np.float32(2.0)


def test_a_window_on_one_surface_resolves_its_own_pixel_even_on_a_slanted_plane():
    cam = flat_camera()
    vv, uu = np.mgrid[0:H, 0:W]
    depth = (1.0 + 0.004 * vv + 0.002 * uu).astype(np.float32)  # a plane seen obliquely
    for u, v in [(20.5, 15.5), (3.5, 27.5), (0.5, 0.5), (39.5, 29.5)]:
        assert tg.window_pixel(u, v, 2.0, depth, cam) == (math.floor(u), math.floor(v))
    # a cell's centre (a pixel corner) picks one of the four pixels around it
    assert tg.window_pixel(20.0, 16.0, 2.0, depth, cam) in {(19, 15), (20, 15), (19, 16),
                                                              (20, 16)}


def test_a_window_ignores_background_and_huge_depths_and_is_clipped_by_the_image():
    cam = flat_camera()
    depth = np.full((H, W), np.inf, np.float32)
    depth[0:2, 0:2] = 1.5  # a surface in the image's corner, the window's centre on background
    assert tg.window_pixel(1.9, 1.9, 3.0, depth, cam) in {(0, 0), (1, 0), (0, 1), (1, 1)}
    depth[:] = 1e30  # huge finite depths everywhere but one pixel
    depth[10, 30] = 2.0
    assert tg.window_pixel(31.2, 11.7, 2.0, depth, cam) == (30, 10)
    depth[:] = 0.0  # nothing drawn: background
    with pytest.raises(tg.PickError, match="within 2 of"):
        tg.window_pixel(20.0, 15.0, 2.0, depth, cam)
    for u, v in [(-0.1, 5.0), (5.0, 30.0), (40.0, 5.0)]:
        with pytest.raises(tg.PickError, match="outside"):
            tg.window_pixel(u, v, 2.0, np.ones((H, W), np.float32), cam)
    with pytest.raises(ValueError, match="depth image is"):
        tg.window_pixel(5.0, 5.0, 2.0, np.ones((H, W + 1), np.float32), cam)


def test_a_pixel_request_with_a_window_resolves_on_the_nearest_surface(world):
    depths, scene = world
    cam = depths["left"].camera
    ball = np.array(BALL["position"])
    u, v = project(ball, cam)
    radius_px = cam.fx * BALL["radius"] / np.linalg.norm(to_camera(ball, cam))
    for angle in np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False):
        # just outside the ball's silhouette, in every direction: the box behind or background
        du, dv = (radius_px + 1.5) * np.cos(angle), (radius_px + 1.5) * np.sin(angle)
        point, name = tg.resolve_pixel("left", [u + du, v + dv], depths, NOW, 0.5, scene, 3,
                                       radius_px=3.0)
        assert name == "ball" and sphere_error(point) < 1e-3, (angle, point, name)
    # a window of 0 is the pixel itself; a bad window is refused with the reason
    exact, _ = tg.resolve_pixel("left", [u, v], depths, NOW, 0.5, scene, 3)
    assert np.allclose(tg.resolve_pixel("left", [u, v], depths, NOW, 0.5, scene, 3, 0.0)[0],
                       exact)
    for bad in (-1.0, float("nan"), float("inf"), 65.0, 1e300):
        with pytest.raises(tg.TargetError, match="pixel_radius") as err:
            tg.resolve_pixel("left", [u, v], depths, NOW, 0.5, scene, 3, bad)
        assert err.value.phase == "invalid"


def to_camera(point: np.ndarray, cam: m.CameraInfo) -> np.ndarray:
    return np.asarray(point, float) - cam.pose_matrix()[:3, 3]
