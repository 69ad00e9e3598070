"""Rendering from a body away from the origin: the body camera (depth for obstacle avoidance)
and the eye cameras sit where the test's own chain world → body → neck → eyes puts them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cambio.camera import project
from cambio.kinematics import HeadDescription, body_pose
from cambio.messages import SELF_ID
from cambio.render import Renderer, parse_scene
from tests.support.body_chain import eye_centre_and_axis

POSES = [(0.0, 0.0, 0.0), (2.0, -1.5, math.radians(90)), (-3.0, 4.0, math.radians(-135)),
         (5.0, 5.0, math.radians(179.9))]
WALL_AHEAD = 1.5  # m from the body's origin to the wall's near face, along the body's +x


def _ahead(body, forward: float, left: float = 0.0, up: float = 0.0) -> list[float]:
    x, y, yaw = body
    return [x + forward * math.cos(yaw) - left * math.sin(yaw),
            y + forward * math.sin(yaw) + left * math.cos(yaw), up]


def _scene(body) -> dict:
    """A wall 1.5 m ahead of the body, facing it, and a ball 45° to its left at 1 m."""
    wall_centre = _ahead(body, WALL_AHEAD + 0.05)
    return {"objects": [
        {"name": "wall", "shape": "box", "size": [0.1, 4.0, 3.0], "position": wall_centre,
         "orientation_deg": [0, 0, math.degrees(body[2])], "color": [0.5, 0.5, 0.5]},
        {"name": "ball", "shape": "sphere", "radius": 0.05,
         "position": _ahead(body, math.sqrt(0.5), math.sqrt(0.5)), "color": [1, 0, 0]}]}


@pytest.mark.parametrize("body", POSES, ids=lambda b: f"{b[0]:g},{b[1]:g},{math.degrees(b[2]):.0f}")
def test_the_body_camera_looks_level_along_the_bodys_x_from_its_origin(body) -> None:
    r = Renderer(parse_scene(_scene(body)))
    r.set_base(body_pose(*body))
    cam = r.body_camera(128, 64, 100.0)
    assert (cam.name, cam.width, cam.height) == ("body", 128, 64)
    assert cam.fx == pytest.approx(64.0 / math.tan(math.radians(50.0)))
    pose = cam.pose_matrix()
    np.testing.assert_allclose(pose[:3, 3], [body[0], body[1], 0.0], atol=1e-12)
    np.testing.assert_allclose(pose[:3, 2], [math.cos(body[2]), math.sin(body[2]), 0.0],
                               atol=1e-12)  # optical z: the body's +x
    np.testing.assert_allclose(pose[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # level: y down
    _, depth, ids = r.render_ids(cam)
    ids_of = r.scene.object_ids()
    # the wall fills the middle at 1.5 m along the axis (depth is along the optical axis, so a
    # wall facing the camera reads the same across its face)
    middle = depth[24:40, 40:88]
    np.testing.assert_allclose(middle, WALL_AHEAD, atol=2e-3)
    assert np.all(ids[24:40, 40:88] == ids_of["wall"])
    # the ball, 45° to the left at 1 m, lands at u = cx − fx·tan 45°
    v, u = np.nonzero(ids == ids_of["ball"])
    assert len(u) > 5
    assert abs(u.mean() + 0.5 - (64.0 - cam.fx)) < 1.0
    assert abs(v.mean() + 0.5 - 32.0) < 1.0
    r.release()


@pytest.mark.parametrize("body", POSES[1:], ids=lambda b: f"{b[0]:g},{b[1]:g}")
def test_the_eye_cameras_and_the_agents_avatar_ride_on_the_body(body) -> None:
    r = Renderer(parse_scene(_scene(body)), HeadDescription())
    r.set_base(body_pose(*body))
    joints = {"neck_pan": 0.3, "neck_tilt": -0.2, "eye_tilt": 0.1, "left_eye_pan": -0.05,
              "right_eye_pan": 0.12}
    r.set_joints(joints)
    for eye, cam in r.eye_cameras().items():
        centre, axis = eye_centre_and_axis(body, joints, eye)
        pose = cam.pose_matrix()
        np.testing.assert_allclose(pose[:3, 3], centre, atol=1e-12)
        np.testing.assert_allclose(pose[:3, 2], axis, atol=1e-12)
    # the overview shows the agent's own head where the body carries it
    overview = r.overview_camera(position=_ahead(body, 1.2, -0.3, 0.4),
                                 look_at_point=[body[0], body[1], 0.0])
    _, _, ids = r.render_ids(overview, show_self=True)
    v, u = np.nonzero(ids == SELF_ID)
    assert len(u) > 50
    uh, vh = project(eye_centre_and_axis(body, joints, "left")[0], overview).astype(int)
    assert np.any(ids[vh - 2:vh + 3, uh - 2:uh + 3] == SELF_ID)  # the head, on its eye
    r.release()


def test_a_body_pose_that_is_not_a_finite_transform_is_refused() -> None:
    r = Renderer(parse_scene({"objects": []}))
    bad = body_pose(1.0, 0.0, 0.0)
    bad[0, 3] = math.inf
    with pytest.raises(ValueError, match="finite 4×4"):
        r.set_base(bad)
    with pytest.raises(ValueError, match="4×4"):
        r.set_base(np.eye(3))
    np.testing.assert_array_equal(r.base, np.eye(4))
    r.release()
