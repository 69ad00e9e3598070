"""Many views in one pass (:meth:`Renderer.render_views`, what the eyes nodes of a group draw):
each view's tile holds that view's images and nothing of its neighbours', the same images one
render per view gives, and views that did not change are not drawn again. Culling the objects
out of a view changes none of its pixels."""

from __future__ import annotations

import numpy as np

from cambio.camera import camera_info, look_at, project
from cambio.render import Renderer, parse_scene

RED, GREEN = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]


def _meeting() -> Renderer:
    """Five avatars round a table, each facing its centre, heads turned a little."""
    avatars = []
    for k in range(5):
        angle = 2 * np.pi * k / 5
        avatars.append({"name": f"p{k}", "position": [1.5 + np.cos(angle), np.sin(angle), 0.0],
                        "orientation_deg": [0, 0, float(np.degrees(angle + np.pi))]})
    r = Renderer(parse_scene({"objects": [
        {"name": "floor", "shape": "plane", "size": [6, 6], "position": [1.5, 0, -1.2]},
        {"name": "table", "shape": "cylinder", "radius": 0.6, "height": 0.05,
         "position": [1.5, 0, -0.325], "color": [0.55, 0.36, 0.2]}], "avatars": avatars}))
    for k, av in enumerate(r.scene.avatars):
        r.set_joints({"neck_pan": 0.1 * (k - 2), "left_eye_pan": 0.05 * k}, av.name)
    return r


def _eyes(r: Renderer) -> list:
    return [(cam, True, av.name) for av in r.scene.avatars
            for cam in r.avatar_eye_cameras(av.name).values()]


def test_one_pass_gives_each_view_the_images_a_render_of_it_alone_gives() -> None:
    r = _meeting()
    views = _eyes(r)
    alone = [r.render_ids(*view) for view in views]
    r._last_views.clear()  # drawn again, all in one pass
    together = r.render_views(views)
    for (cam, _, name), (rgb, depth, ids), (rgb1, depth1, ids1) in zip(views, alone, together,
                                                                         strict=True):
        assert rgb1.shape == (cam.height, cam.width, 3) and ids1.dtype == np.uint16
        # the same pixels, up to a vertex rounded into its tile (an edge pixel, rarely)
        assert (ids != ids1).sum() <= 5 and (np.abs(rgb.astype(int) - rgb1).max(-1) > 2).sum() <= 5
        same = ids == ids1
        assert (np.isinf(depth[same]) == np.isinf(depth1[same])).all()
        finite = same & np.isfinite(depth)
        np.testing.assert_allclose(depth1[finite], depth[finite], rtol=1e-4)
        assert r.ids[name] not in ids1  # its own head left out, in its own tile
    r.release()


def test_a_views_tile_holds_nothing_of_what_another_view_sees() -> None:
    # a red box fills the first view and reaches far past its edges; the second view looks
    # away, at nothing: its tile stays background
    r = Renderer(parse_scene({"objects": [
        {"name": "wall", "shape": "box", "size": [0.2, 8, 8], "position": [1, 0, 0],
         "color": RED}]}))
    at_wall = camera_info("a", 64, 64, 60.0, look_at([0, 0, 0], [1, 0, 0]))
    away = camera_info("b", 64, 64, 60.0, look_at([0, 0, 0], [-1, 0, 0]))
    (rgb_a, depth_a, ids_a), (rgb_b, depth_b, ids_b) = r.render_views(
        [(at_wall, False, ""), (away, False, "")])
    assert (ids_a == r.ids["wall"]).all() and (rgb_a[..., 1:] == 0).all()
    np.testing.assert_allclose(depth_a[32, 32], 0.9, rtol=1e-4)  # the wall's near face
    assert (ids_b == 0).all() and np.isinf(depth_b).all()
    assert (rgb_b == np.round(np.array(r.scene.background) * 255)).all()
    r.release()


def test_only_the_views_that_changed_are_drawn_again() -> None:
    r = _meeting()
    views = _eyes(r)
    first = r.render_views(views)
    again = r.render_views(views)
    assert all(a is b for a, b in zip(first, again, strict=True))
    r.set_joints({"neck_pan": 0.3}, "p0")  # p0 turns: its eyes, and the views that see it
    moved = r.render_views(_eyes(r))
    assert moved[0] is not first[0] and not np.array_equal(moved[0][0], first[0][0])
    for array in moved[0]:
        assert not array.flags.writeable
    r.release()


def test_an_object_whose_centre_is_out_of_view_but_whose_surface_reaches_in_is_drawn() -> None:
    # a big sphere centred past the image's left edge (38.7° off the axis, the half angle of
    # view 30°), 18.2° in angular radius: a crescent about 10 pixels wide shows
    cam = camera_info("c", 64, 64, 60.0, look_at([0, 0, 0], [2, 0, 0]))
    centre = np.array([2.0, 1.6, 0.0])
    assert project(centre[None], cam)[0][0] < 0
    r = Renderer(parse_scene({"objects": [
        {"name": "ball", "shape": "sphere", "radius": 0.8, "position": centre.tolist(),
         "color": GREEN}]}))
    rgb, depth, ids = r.render_ids(cam)
    shown = ids == r.ids["ball"]
    columns = np.nonzero(shown.any(axis=0))[0]
    assert shown.sum() > 100 and columns[0] == 0 and 8 <= columns[-1] <= 12
    r.release()
