"""Camera geometry: projection conventions, unprojection, picking's errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cambio.camera import PickError, camera_info, focal_length, look_at, pick, project, unproject


def test_256_pixel_camera_has_its_axis_through_the_image_middle() -> None:
    cam = camera_info("left", 256, 256, 60.0, np.eye(4))
    assert (cam.cx, cam.cy) == (128.0, 128.0)
    assert cam.fx == pytest.approx(128.0 / math.tan(math.radians(30.0)))
    # a point on the optical axis lands on the corner shared by pixels 127 and 128
    np.testing.assert_allclose(project([0.0, 0.0, 2.0], cam), [128.0, 128.0])
    # the edge of the field of view lands on the image's edge
    np.testing.assert_allclose(project([math.tan(math.radians(30)), 0.0, 1.0], cam), [256.0, 128.0])


def test_look_at_points_the_optical_axis_at_the_target_with_the_image_upright() -> None:
    pose = look_at([1.0, 2.0, 0.5], [3.0, 2.0, 0.5])
    np.testing.assert_allclose(pose[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)  # z forward = +x
    np.testing.assert_allclose(pose[:3, 0], [0.0, -1.0, 0.0], atol=1e-12)  # x right = −y
    np.testing.assert_allclose(pose[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # y down = −z
    with pytest.raises(ValueError, match="parallel"):
        look_at([0, 0, 0], [0, 0, 1])


def test_unproject_inverts_project_for_many_points() -> None:
    rng = np.random.default_rng(1)
    cam = camera_info("c", 320, 240, 70.0, look_at([0.3, -0.2, 0.4], [2.0, 0.5, 0.1]))
    pose = cam.pose_matrix()
    local = np.column_stack([rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500),
                             rng.uniform(0.2, 9.0, 500)])
    world = local @ pose[:3, :3].T + pose[:3, 3]
    uv = project(world, cam)
    back = unproject(uv[:, 0], uv[:, 1], local[:, 2], cam)
    np.testing.assert_allclose(back, world, atol=1e-9)


def test_project_refuses_points_behind_the_camera() -> None:
    cam = camera_info("left", 256, 256, 60.0, np.eye(4))
    with pytest.raises(ValueError, match="behind"):
        project([0.0, 0.0, -1.0], cam)


def test_pick_returns_the_pixel_centre_at_its_depth() -> None:
    cam = camera_info("left", 256, 256, 60.0, look_at([0, 0, 0], [1, 0, 0]))
    depth = np.full((256, 256), 2.0, np.float32)
    point = pick(128, 128, depth, cam)  # centre (128.5, 128.5): slightly right of and below the axis
    np.testing.assert_allclose(point, [2.0, -0.5 * 2.0 / cam.fx, -0.5 * 2.0 / cam.fx])
    np.testing.assert_allclose(pick(128.9, 128.2, depth, cam), point)  # same pixel


def test_pick_says_when_a_pixel_is_background_or_outside_the_image() -> None:
    cam = camera_info("left", 256, 256, 60.0, np.eye(4))
    depth = np.full((256, 256), np.inf, np.float32)
    with pytest.raises(PickError, match="background") as bg:
        pick(10, 20, depth, cam)
    assert bg.value.kind == "background"
    for u, v in [(-1, 5), (5, 256), (256, 0), (math.nan, 3)]:
        with pytest.raises(PickError, match="outside|not finite") as out:
            pick(u, v, depth, cam)
        assert out.value.kind == "outside"
    with pytest.raises(ValueError, match=r"\(128, 128\)"):
        pick(1, 1, np.ones((128, 128), np.float32), cam)


def test_field_of_view_is_checked() -> None:
    with pytest.raises(ValueError, match="field of view"):
        focal_length(256, 180.0)
