"""Rendering: where things land in the image, depth as each fragment writes it, picking, eye
cameras that follow the joints, another agent whose eyes turn, and objects culled from a view
only where none of their pixels would show."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cambio.camera import camera_info, look_at, pick, project, unproject
from cambio.kinematics import HeadDescription, eye_poses
from cambio.render import Renderer, parse_scene
from cambio.render.renderer import EYE_RADIUS

RED = [1.0, 0.0, 0.0]


def _renderer(objects: list[dict], avatars: list[dict] | None = None, **kw) -> Renderer:
    return Renderer(parse_scene({"objects": objects, "avatars": avatars or []}), **kw)


def _red_centroid(rgb: np.ndarray) -> np.ndarray:
    """Continuous image coordinates of the centroid of the red (pure R) pixels."""
    v, u = np.nonzero((rgb[..., 0] > 0) & (rgb[..., 1] == 0) & (rgb[..., 2] == 0))
    assert len(u) > 20, "the red object is not (or hardly) visible"
    return np.array([u.mean() + 0.5, v.mean() + 0.5])


@pytest.mark.parametrize("size", [(256, 256), (320, 240)])
@pytest.mark.parametrize("centre", [[1.0, 0.0325, 0.10], [1.2, 0.4, -0.2], [0.8, -0.3, 0.3]],
                         ids=["on-axis", "off-axis-left-low", "off-axis-right-high"])
def test_small_sphere_centroid_lands_on_the_projection_of_its_centre(
        centre: list[float], size: tuple[int, int]) -> None:
    r = _renderer([{"name": "s", "shape": "sphere", "radius": 0.02, "position": centre,
                    "color": RED}])
    cam = r.eye_cameras(*size)["left"]
    rgb, depth = r.render(cam)
    expected = project(centre, cam)
    if centre[1] == 0.0325:
        np.testing.assert_allclose(expected, [size[0] / 2, size[1] / 2], atol=1e-9)
    assert np.linalg.norm(_red_centroid(rgb) - expected) < 0.5
    r.release()


def _on_sphere_error(points: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    return np.abs(np.linalg.norm(points - centre, axis=1) - radius)


def _on_box_error(points: np.ndarray, pose: np.ndarray, size: np.ndarray) -> np.ndarray:
    local = (points - pose[:3, 3]) @ pose[:3, :3]
    q = np.abs(local) - size / 2
    sdf = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    return np.abs(sdf)


def _picked(r: Renderer, cam, mask_colour: list[float], n: int = 300) -> np.ndarray:
    rgb, depth = r.render(cam)
    target = np.asarray(mask_colour) > 0
    mask = np.all((rgb > 0) == target, axis=-1) & np.isfinite(depth)
    v, u = np.nonzero(mask)
    idx = np.random.default_rng(7).choice(len(u), size=min(n, len(u)), replace=False)
    return np.array([pick(u[i], v[i], depth, cam) for i in idx])


def test_picked_points_lie_on_a_sphere_and_a_box_within_1_mm_at_1_m() -> None:
    box_pose_deg = [15, 25, 35]
    scene_objs = [
        {"name": "ball", "shape": "sphere", "radius": 0.1, "position": [1.0, 0.15, 0.1],
         "color": RED},
        {"name": "box", "shape": "box", "size": [0.2, 0.15, 0.25], "position": [1.0, -0.2, 0.0],
         "orientation_deg": box_pose_deg, "color": [0.0, 1.0, 0.0]}]
    r = _renderer(scene_objs)
    cam = r.eye_cameras()["left"]
    ball = r.scene.object("ball")
    box = r.scene.object("box")
    sphere_err = _on_sphere_error(_picked(r, cam, RED), ball.position, 0.1)
    box_err = _on_box_error(_picked(r, cam, [0.0, 1.0, 0.0]), box.pose, np.array(box.dims))
    # measured: sphere ≤ 0.25 mm (its 0.1 mm-tolerance tessellation), box ≤ 0.01 mm
    assert sphere_err.max() < 1e-3 and box_err.max() < 1e-3
    assert box_err.max() < 1e-4
    r.release()


def test_a_coarse_sphere_mesh_misses_the_surface_by_more_than_1_mm() -> None:
    r = _renderer([{"name": "ball", "shape": "sphere", "radius": 0.1,
                    "position": [1.0, 0.0325, 0.1], "color": RED}], tol=5e-3)
    err = _on_sphere_error(_picked(r, r.eye_cameras()["left"], RED),
                           r.scene.object("ball").position, 0.1)
    assert err.max() > 1e-3
    r.release()


@pytest.mark.parametrize("distance", [0.3, 1.0, 5.0, 10.0, 25.0])
@pytest.mark.parametrize("pitch_deg", [0.0, 40.0])
def test_depth_is_exact_to_float32_rounding_at_any_distance(distance: float,
                                                             pitch_deg: float) -> None:
    """Each fragment writes its depth (1/gl_FragCoord.w, the optical z): no depth-buffer step
    (the 24-bit buffer's was z²(f−n)/(f·n·2²⁴), 0.48 mm at 20 m with n = 0.05, f = 30). A
    wall facing the camera, and one pitched 40° away from it, rebuilt from the depth image."""
    r = _renderer([{"name": "wall", "shape": "plane", "size": [6 * distance, 6 * distance],
                    "position": [distance, 0, 0], "orientation_deg": [0, pitch_deg - 90, 0]}])
    cam = camera_info("c", 64, 64, 60.0, look_at([0, 0, 0], [1, 0, 0]))
    _, depth = r.render(cam)
    v, u = np.nonzero(np.isfinite(depth))
    assert len(u) > 2000  # the pitched wall's far side may lie past the far plane
    points = unproject(u + 0.5, v + 0.5, depth[v, u], cam)
    turn = math.radians(pitch_deg - 90.0)  # the plane's +z normal turned about y
    normal = np.array([math.sin(turn), 0.0, math.cos(turn)])
    off_plane = np.abs((points - [distance, 0.0, 0.0]) @ normal)
    assert off_plane.max() <= 1e-6 + 1.5e-6 * distance  # float32: 11 µm seen at 10 m
    r.release()


def test_background_is_infinitely_far() -> None:
    r = _renderer([{"name": "ball", "shape": "sphere", "radius": 0.05, "position": [1, 0, 0.1]}])
    rgb, depth = r.render(r.eye_cameras()["left"])
    assert np.isinf(depth[0, 0]) and np.all(rgb[0, 0] == np.round(np.array(r.scene.background)
                                                                   * 255))
    assert np.isfinite(depth).sum() > 100
    r.release()


def test_panning_the_left_eye_10_degrees_shifts_its_image_by_fx_tan_10() -> None:
    # a small ball straight ahead of the left eye
    r = _renderer([{"name": "s", "shape": "sphere", "radius": 0.04,
                    "position": [1.58, 0.0325, 0.10], "color": RED}])
    before = {e: _red_centroid(r.render(c)[0]) for e, c in r.eye_cameras().items()}
    r.set_joints({"left_eye_pan": math.radians(10)})
    cams = r.eye_cameras()
    after = {e: _red_centroid(r.render(c)[0]) for e, c in cams.items()}
    fx = cams["left"].fx
    np.testing.assert_allclose(before["left"], [128, 128], atol=0.3)
    # gaze turns left, so the ball moves right in the image by fx·tan(10°) ≈ 39.1 px
    np.testing.assert_allclose(after["left"] - before["left"], [fx * math.tan(math.radians(10)), 0],
                               atol=0.5)
    np.testing.assert_allclose(after["right"], before["right"], atol=1e-9)
    r.set_joints({"eye_tilt": math.radians(5)})
    tilted = _red_centroid(r.render(r.eye_cameras()["left"])[0])
    assert tilted[1] - after["left"][1] == pytest.approx(
        fx * math.tan(math.radians(5)) / math.cos(math.radians(10)), abs=0.6)  # gaze up, ball down
    r.release()


def _pupils(rgb: np.ndarray, split_u: float) -> tuple[np.ndarray, np.ndarray]:
    """Centroids of the near-black (pupil) pixels left and right of column ``split_u``."""
    v, u = np.nonzero(rgb.max(axis=-1) < 12)
    left, right = u + 0.5 < split_u, u + 0.5 >= split_u
    assert left.sum() > 5 and right.sum() > 5, "pupils are not visible"
    return (np.array([u[left].mean() + 0.5, v[left].mean() + 0.5]),
            np.array([u[right].mean() + 0.5, v[right].mean() + 0.5]))


def _pupil_points(head: HeadDescription, joints: dict, base: np.ndarray) -> dict[str, np.ndarray]:
    """World points at the middle of each eye's pupil."""
    return {e: p[:3, 3] + EYE_RADIUS * p[:3, 0] for e, p in eye_poses(head, joints, base).items()}


def test_another_agent_is_visible_and_its_pupils_follow_its_joint_states() -> None:
    # bob sits 0.7 m in front of the agent, facing it; the agent's left eye looks at him
    bob = {"name": "bob", "position": [0.78, 0.0325, 0.0], "orientation_deg": [0, 0, 180]}
    r = _renderer([], [bob])
    cam = r.eye_cameras(512, 512, 30.0)["left"]
    spec = r.scene.avatar("bob")
    rgb, depth = r.render(cam)
    assert np.isfinite(depth[256, 256]) and 0.55 < depth[256, 256] < 0.7  # his face
    moves = []
    for joints in ({}, {"left_eye_pan": math.radians(15), "right_eye_pan": math.radians(5),
                        "eye_tilt": math.radians(-10)}):
        r.set_joints(joints, avatar="bob")
        rgb, _ = r.render(cam)
        expected = project(np.array(list(_pupil_points(spec.head, r.avatar_joints["bob"],
                                                       spec.base).values())), cam)
        image_left, image_right = _pupils(rgb, expected[:, 0].mean())
        # bob faces us: his left eye is on our right
        np.testing.assert_allclose(image_right, expected[0], atol=1.0)
        np.testing.assert_allclose(image_left, expected[1], atol=1.0)
        moves.append((image_right, image_left))
    # his gaze turned to his left (our right) and down: both pupils moved right and down
    shift = np.array(moves[1]) - np.array(moves[0])
    assert np.all(shift[:, 0] > 1.5) and np.all(shift[:, 1] > 1.5), shift
    assert shift[0, 0] > shift[1, 0]  # the left eye turned more (15° against 5°)
    r.release()


def test_the_agents_own_head_shows_only_when_asked() -> None:
    r = _renderer([])
    cam = camera_info("overview", 128, 128, 40.0, look_at([0.8, -0.3, 0.3], [0.05, 0, 0.05]))
    _, without = r.render(cam)
    _, with_self = r.render(cam, show_self=True)
    assert np.isinf(without).all() and np.isfinite(with_self).sum() > 500
    # the eye cameras never see it: they sit inside its eyeballs
    assert np.isinf(r.render(r.eye_cameras()["left"])[1]).all()
    r.release()


def test_unprojecting_the_whole_depth_image_rebuilds_the_plane() -> None:
    r = _renderer([{"name": "floor", "shape": "plane", "size": [20, 20],
                    "position": [3, 0, -0.5]}])
    cam = r.eye_cameras()["left"]
    _, depth = r.render(cam)
    v, u = np.nonzero(np.isfinite(depth))
    points = unproject(u + 0.5, v + 0.5, depth[v, u], cam)
    assert len(u) > 5000 and np.abs(points[:, 2] + 0.5).max() < 1e-4
    r.release()


def _pixel(rgb: np.ndarray, point: np.ndarray, cam) -> np.ndarray:
    u, v = project(point[None], cam)[0]
    return rgb[int(v), int(u)].astype(int)


def _is_skin(rgb: np.ndarray) -> bool:
    """The avatars' default skin (0.85, 0.68, 0.55) under the scene's light: red above green
    above blue, far from the near-black pupil and the grey-white sclera."""
    r, g, b = (int(x) for x in rgb)
    return r > 60 and r - b > 20 and r > g > b


def test_an_avatars_eyelids_cover_its_eyes_in_the_image() -> None:
    bob = {"name": "bob", "position": [0.78, 0.0325, 0.0], "orientation_deg": [0, 0, 180]}
    r = _renderer([], [bob])
    cam = r.eye_cameras(512, 512, 30.0)["left"]
    spec = r.scene.avatar("bob")
    eyes = eye_poses(spec.head, r.avatar_joints["bob"], spec.base)
    pupils = [p[:3, 3] + EYE_RADIUS * p[:3, 0] for p in eyes.values()]
    # a point of the sclera above each pupil: local direction (0.8, 0, 0.6) on the eyeball
    above = [p[:3, 3] + EYE_RADIUS * (0.8 * p[:3, 0] + 0.6 * p[:3, 2]) for p in eyes.values()]
    seen = {}
    for opening in (1.0, 0.5, 0.0):
        r.set_eyelid(opening, avatar="bob")
        rgb, _ = r.render(cam)
        seen[opening] = ([_pixel(rgb, p, cam) for p in pupils],
                         [_pixel(rgb, p, cam) for p in above])
    for pupil, sclera in zip(*seen[1.0], strict=True):  # open: pupil black, sclera white
        assert pupil.max() < 12 and sclera.min() > 150 and not _is_skin(sclera)
    for pupil, sclera in zip(*seen[0.5], strict=True):  # half: the lid's edge at mid-eye
        assert pupil.max() < 12 and _is_skin(sclera)
    for pupil, sclera in zip(*seen[0.0], strict=True):  # shut: all lid
        assert _is_skin(pupil) and _is_skin(sclera)
    with pytest.raises(ValueError, match="eyelid"):
        r.set_eyelid(1.2, avatar="bob")
    r.release()


def test_the_agents_own_blink_shows_on_its_avatar_and_never_in_its_eye_cameras() -> None:
    r = _renderer([{"name": "ball", "shape": "sphere", "radius": 0.1, "position": [1.0, 0, 0],
                    "color": RED}])
    left = eye_poses(r.head, r.joints)["left"]
    pupil = left[:3, 3] + EYE_RADIUS * left[:3, 0]
    overview = camera_info("overview", 256, 256, 10.0, look_at(pupil + [0.5, 0.1, 0.05], pupil))
    images = {}
    for opening in (1.0, 0.0):
        r.set_eyelid(opening)
        eyes = {e: r.render_ids(c) for e, c in r.eye_cameras().items()}
        images[opening] = (eyes, r.render(overview, show_self=True)[0])
    for eye in ("left", "right"):  # colour, depth and ids of the eye cameras: unchanged
        for a, b in zip(images[1.0][0][eye], images[0.0][0][eye], strict=True):
            assert np.array_equal(a, b)
    assert _pixel(images[1.0][1], pupil, overview).max() < 12  # the overview sees it blink
    assert _is_skin(_pixel(images[0.0][1], pupil, overview))
    r.release()


def test_an_unchanged_view_is_not_drawn_again_and_any_change_is() -> None:
    """render_ids hands out its last images, read-only, while nothing the view depends on has
    changed; a change of the agent's joints, body or lids, of an avatar's joints or lids, or
    of the camera gives a new render that shows it."""
    bob = {"name": "bob", "position": [0.78, 0.0325, 0.0], "orientation_deg": [0, 0, 180]}
    r = _renderer([{"name": "ball", "shape": "sphere", "radius": 0.05,
                    "position": [1.0, 0.2, 0.0], "color": RED}], [bob])
    cam = r.eye_cameras()["left"]
    first = r.render_ids(cam)
    again = r.render_ids(r.eye_cameras()["left"])
    assert all(a is b for a, b in zip(first, again, strict=True))
    assert not any(a.flags.writeable for a in first)
    with pytest.raises(ValueError):
        first[0][0, 0] = 0
    overview = r.overview_camera(None, None, None, [0.4, -1.2, 0.3], [0.4, 0.0, 0.0])  # both heads

    def changed(before, after) -> bool:
        return not all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))

    view = r.render_ids(overview, show_self=True)
    for change in (lambda: r.set_joints({"neck_pan": 0.3}),
                   lambda: r.set_base(np.array([[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0],
                                                [0, 0, 0, 1.0]])),
                   lambda: r.set_eyelid(0.0),
                   lambda: r.set_joints({"neck_pan": 0.5}, avatar="bob"),
                   lambda: r.set_eyelid(0.0, avatar="bob")):
        change()
        now = r.render_ids(overview, show_self=True)
        assert changed(view, now)
        view = now
    moved = r.eye_cameras()["left"]  # the eyes moved with the neck and the body
    assert changed(first, r.render_ids(moved))
    r.release()


def test_an_object_whose_centre_is_out_of_view_but_whose_surface_reaches_in_is_drawn() -> None:
    # a big sphere centred past the image's left edge (38.7° off the axis, the half angle of
    # view 30°), 18.2° in angular radius: a crescent about 10 pixels wide shows
    cam = camera_info("c", 64, 64, 60.0, look_at([0, 0, 0], [2, 0, 0]))
    centre = np.array([2.0, 1.6, 0.0])
    assert project(centre[None], cam)[0][0] < 0
    r = Renderer(parse_scene({"objects": [
        {"name": "ball", "shape": "sphere", "radius": 0.8, "position": centre.tolist(),
         "color": [0.0, 1.0, 0.0]}]}))
    _, _, ids = r.render_ids(cam)
    shown = ids == r.ids["ball"]
    columns = np.nonzero(shown.any(axis=0))[0]
    assert shown.sum() > 100 and columns[0] == 0 and 8 <= columns[-1] <= 12
    r.release()
