"""Every request kind (pixel, world point, object in view, object out of view) resolved by
perception's state machine with the body away from the origin and turned: the frames come from
the renderer with the head on that body, the expected points from the scene's geometry placed
by the test's own chain."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cambio import messages as m
from cambio.camera import project
from cambio.kinematics import body_pose
from cambio.render import Renderer, parse_scene
from cambio.render.scene_message import scene_message
from cambio.vision import disparity as dp
from cambio.vision.resolver import OrientStep, Resolver
from tests.support.body_chain import JOINTS, eye_angles, eye_error
from tests.test_vision_resolver import FOCAL, fixated, only, params, request, stamped

T0 = 2000.0
BODIES = [(3.0, -2.0, math.radians(90)), (-4.0, 1.5, math.radians(-150)),
          (0.5, 6.0, math.radians(179))]


def in_world(body, local) -> list[float]:
    """A point given in the body's frame (x forward, y left, z up; m), in the world."""
    x, y, yaw = body
    c, s = math.cos(yaw), math.sin(yaw)
    return [x + c * local[0] - s * local[1], y + s * local[0] + c * local[1], local[2]]


def objects(body) -> dict[str, dict]:
    return {"ball": {"name": "ball", "shape": "sphere", "radius": 0.08,
                     "position": in_world(body, [1.0, 0.1, 0.05])},
            "side": {"name": "side", "shape": "sphere", "radius": 0.06,
                     "position": in_world(body, [0.3, 0.9, 0.0])}}


def on_sphere(point, spec) -> float:
    return abs(np.linalg.norm(np.asarray(point) - spec["position"]) - spec["radius"])


class BodyWorld:
    """The scene around a body at ``body``; eye depth images at any joints."""

    def __init__(self, body):
        self.body = body
        self.specs = objects(body)
        self.scene = parse_scene({"objects": list(self.specs.values())})
        self.renderer = Renderer(self.scene)
        self.renderer.set_base(body_pose(*body))

    def depths(self, joints, stamp: float) -> dict[str, m.Depth]:
        self.renderer.set_joints(dict(zip(JOINTS, map(float, joints), strict=True)))
        out = {}
        for eye, cam in self.renderer.eye_cameras().items():
            _, depth, ids = self.renderer.render_ids(cam)
            out[eye] = stamped(m.Depth(camera=cam, depth=depth, ids=ids, revision=3,
                                       scene_revision=1), stamp)
        return out

    def resolver(self, stamp: float = T0) -> Resolver:
        r = Resolver(params())
        r.on_scene(scene_message(self.scene, {}, 3, 1))
        for eye, depth in self.depths(np.zeros(5), stamp).items():
            assert r.on_depth(eye, depth, stamp) == []
        return r


@pytest.fixture(scope="module", params=BODIES, ids=lambda b: f"{b[0]:g},{b[1]:g}")
def world(request):
    w = BodyWorld(request.param)
    yield w
    w.renderer.release()


def test_pixel_world_and_object_requests_resolve_on_a_moved_body(world):
    r = world.resolver()
    ball = world.specs["ball"]
    point = in_world(world.body, [2.0, -0.4, 0.3])
    target = only(r.on_request(request(1, kind="world", world=point), T0), m.GazeTarget)
    assert target.point == pytest.approx(point)

    cam = r.depths["left"].camera
    u, v = project(np.array(ball["position"]), cam)
    assert 0 < u < cam.width and 0 < v < cam.height  # the ball is ahead of the moved body
    target = only(r.on_request(request(2, kind="pixel", camera="left", pixel=[u, v]), T0),
                  m.GazeTarget)
    assert (target.source, target.object) == ("zbuffer", "ball")
    assert on_sphere(target.point, ball) < 1e-3
    origin, direction = dp.ray(cam, u, v)
    off = np.asarray(target.point) - origin
    assert np.linalg.norm(off - (off @ direction) * direction) < np.linalg.norm(off) / FOCAL

    target = only(r.on_request(request(3, kind="object", object="ball"), T0), m.GazeTarget)
    assert target.object == "ball" and on_sphere(target.point, ball) < 1e-3


def test_an_object_beside_a_moved_body_is_oriented_to_then_resolved(world):
    r = world.resolver()
    side = world.specs["side"]
    step = only(r.on_request(request(7, kind="object", object="side"), T0), m.GazeTarget)
    assert step.source == "orient_step" and step.point == pytest.approx(side["position"])
    assert isinstance(r.pending, OrientStep)
    assert r.on_gaze_state(fixated(side["position"], T0 + 0.5), T0 + 0.5) == []

    # the head turned toward it on the body: the neck by the bearing in the body's frame
    x, y, yaw = world.body
    dx, dy = side["position"][0] - x, side["position"][1] - y
    pan = math.atan2(dy, dx) - yaw
    pan = math.remainder(pan, math.tau)
    joints = {"neck_pan": pan, "neck_tilt": 0.0,
              **eye_angles(world.body, pan, 0.0, side["position"])}
    q = [joints[n] for n in JOINTS]
    assert max(eye_error(world.body, q, e, side["position"]) for e in ("left", "right")) < 1e-9
    there = world.depths(q, T0 + 0.7)
    assert r.on_depth("left", there["left"], T0 + 0.7) == []
    target = only(r.on_depth("right", there["right"], T0 + 0.7), m.GazeTarget)
    assert (target.request_id, target.source, target.object) == (7, "zbuffer", "side")
    assert on_sphere(target.point, side) < 1e-3
