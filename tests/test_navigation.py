"""The navigation core on a simulated clock: footprints, the planner, walks to points and
objects within the walking limits, local avoidance from rendered depth, and the reasons of
goals that cannot be reached. Geometry is checked with formulas computed here."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cambio import messages as m
from cambio.camera import camera_info
from cambio.kinematics import body_pose, optical_pose
from cambio.navigation import (
    Navigator,
    OccupancyGrid,
    SimBody,
    footprint,
    obstacles_in_depth,
    plan,
)
from cambio.navigation.grid import Bounds
from cambio.render import Renderer
from cambio.render.scene import parse_scene
from cambio.render.scene_message import scene_message
from tests.support.walking import DT, box_distance, disc_distance, walk

ROOT = Path(__file__).resolve().parents[1]
RADIUS = 0.25
FLOOR = {"name": "floor", "shape": "plane", "size": [8.0, 6.0], "position": [1.0, 0.0, -1.2]}
BOX = {"name": "box", "shape": "box", "size": [0.6, 0.4, 1.0], "position": [2.0, 0.0, -0.7],
       "orientation_deg": [0, 0, 30]}
PILLAR = {"name": "pillar", "shape": "cylinder", "radius": 0.2, "height": 1.4,
          "position": [1.0, 1.0, -0.5]}
BALL = {"name": "ball", "shape": "sphere", "radius": 0.2, "position": [0.3, -0.7, -0.3]}
WALL = {"name": "wall", "shape": "plane", "size": [1.4, 6.0], "position": [4.5, 0.0, 0.0],
        "orientation_deg": [0, -90, 0]}
ROOM = {"objects": [FLOOR, BOX, PILLAR, BALL, WALL]}


def objects_of(scene: dict) -> list[m.SceneObject]:
    parsed = parse_scene(scene)
    return scene_message(parsed, {a.name: a.joints for a in parsed.avatars}, 1, 1).objects


def clearance(xy: np.ndarray) -> np.ndarray:
    """Distance (m) of each body centre (T×2) to the nearest object of ROOM, by formulas."""
    return np.min([box_distance(xy, (2.0, 0.0), (0.3, 0.2), math.radians(30)),
                   disc_distance(xy, (1.0, 1.0), 0.2), disc_distance(xy, (0.3, -0.7), 0.2),
                   np.abs(xy[:, 0] - 4.5)], axis=0)


def navigator(scene: dict, start) -> tuple[Navigator, SimBody]:
    nav = Navigator()
    nav.set_scene(objects_of(scene), start)
    body = SimBody(start, nav.config.limits, nav.config.radius, nav.footprints)
    return nav, body


def check_limits(track: np.ndarray, nav: Navigator) -> None:
    lim, eps = nav.config.limits, 1e-9
    v, w = track[:, 3], track[:, 4]
    assert np.all(v >= -eps) and np.all(v <= lim.max_speed + eps)
    assert lim.max_speed <= m.MAX_BODY_SPEED_M_S
    assert np.all(np.abs(w) <= lim.max_turn_rate + eps)
    assert np.all(np.abs(np.diff(v)) <= lim.max_accel * DT + eps)
    assert np.all(np.abs(np.diff(w)) <= lim.max_turn_accel * DT + eps)
    steps = np.linalg.norm(np.diff(track[:, :2], axis=0), axis=1)
    assert np.all(steps <= np.maximum(v[1:], v[:-1]) * DT + eps)  # no jumps


def test_footprints_match_the_shapes_seen_from_above():
    objs = {o.name: o for o in objects_of(ROOM)}
    rng = np.random.default_rng(3)
    pts = rng.uniform([-1, -2], [5, 2], size=(500, 2))
    assert np.allclose(footprint(objs["box"]).distance(pts),
                       box_distance(pts, (2.0, 0.0), (0.3, 0.2), math.radians(30)), atol=1e-9)
    assert np.allclose(footprint(objs["pillar"]).distance(pts),
                       disc_distance(pts, (1.0, 1.0), 0.2), atol=1e-9)
    assert np.allclose(footprint(objs["ball"]).distance(pts),
                       disc_distance(pts, (0.3, -0.7), 0.2), atol=1e-9)
    assert np.allclose(footprint(objs["wall"]).distance(pts),
                       np.hypot(np.abs(pts[:, 0] - 4.5), np.maximum(np.abs(pts[:, 1]) - 3, 0)),
                       atol=1e-9)
    assert footprint(objs["floor"]) is None  # walked over
    lying = objects_of({"objects": [{"name": "log", "shape": "cylinder", "radius": 0.1,
                                     "height": 1.0, "position": [0, 0, 0],
                                     "orientation_deg": [90, 0, 0]}]})[0]
    d = footprint(lying).distance(pts)  # a 1.0 × 0.2 m rectangle along y: circumscribed
    exact = box_distance(pts, (0, 0), (0.1, 0.5))
    assert np.all(d <= exact + 1e-9) and np.all(d >= exact - 0.1 * (1 / math.cos(math.pi / 48) - 1) - 1e-9)


@pytest.mark.parametrize("direction_deg", range(0, 360, 45))
def test_walks_arrive_within_limits_and_never_touch_an_object(direction_deg):
    a = math.radians(direction_deg)
    start = (1.0, 0.0, a + math.pi)  # facing away from the goal
    goal = [1.0 + 2.0 * math.cos(a), 2.0 * math.sin(a)]
    yaw = math.remainder(a + math.pi / 2 + direction_deg / 100, 2 * math.pi)
    nav, body = navigator(ROOM, start)
    done = walk(nav, body, m.NavigationGoal(kind="point", point=goal, yaw=yaw, goal_id=7))
    phases = [s.phase for s in done.published]
    assert phases[:2] == ["planning", "moving"] and done.final.phase == "arrived", \
        done.final.reason
    assert done.final.goal_id == 7
    track = done.array()
    assert np.hypot(*(track[-1, :2] - goal)) <= 0.05
    assert abs(math.remainder(track[-1, 2] - yaw, 2 * math.pi)) <= math.radians(5)
    assert np.min(clearance(track[:, :2])) >= RADIUS  # the footprint never intersects
    check_limits(track, nav)


def test_a_point_goal_without_yaw_ends_facing_the_way_it_walked():
    nav, body = navigator(ROOM, (0.0, 0.0, 0.0))
    done = walk(nav, body, m.NavigationGoal(kind="point", point=[-1.5, 0.0]))
    assert done.final.phase == "arrived"
    assert abs(math.remainder(done.states[-1].yaw - math.pi, 2 * math.pi)) < math.radians(5)


def test_walk_to_an_object_stops_at_the_distance_from_its_surface_facing_it():
    nav, body = navigator(ROOM, (-1.0, -1.0, 0.0))
    for name, distance, surface in (
            ("pillar", 0.0, lambda p: disc_distance(p, (1.0, 1.0), 0.2)),
            ("box", 0.8, lambda p: box_distance(p, (2.0, 0.0), (0.3, 0.2), math.radians(30)))):
        done = walk(nav, body, m.NavigationGoal(kind="object", object=name, distance=distance))
        assert done.final.phase == "arrived", done.final.reason
        s = done.states[-1]
        want = distance or nav.config.object_distance
        assert abs(float(surface(np.array([s.x, s.y]))) - want) <= 0.05
        centre = (1.0, 1.0) if name == "pillar" else (2.0, 0.0)
        bearing = math.atan2(centre[1] - s.y, centre[0] - s.x)
        assert abs(math.remainder(bearing - s.yaw, 2 * math.pi)) <= math.radians(5)
        assert np.min(clearance(done.array()[:, :2])) >= RADIUS


@pytest.mark.parametrize(("goal", "words"), [
    (dict(kind="point", point=[2.0, 0.0]), "inside 'box'"),
    (dict(kind="point", point=[1.0, 0.9]), "inside 'pillar'"),
    (dict(kind="point", point=[40.0, 0.0]), "outside the map"),
    (dict(kind="point", point=[1e300, -1e300]), "outside the map"),
    (dict(kind="point", point=[math.nan, 0.0]), "not finite"),
    (dict(kind="point", point=[0.0, math.inf]), "not finite"),
    (dict(kind="point", point=[1.0]), "[x, y]"),
    (dict(kind="point", point=None), "[x, y]"),
    (dict(kind="point", point=[1.0, 0.5], yaw=math.nan), "yaw"),
    (dict(kind="object", object="unicorn"), "no object named 'unicorn'"),
    (dict(kind="object", object="floor"), "floor-like"),
    (dict(kind="object", object="box", distance=math.inf), "stand-off"),
    (dict(kind="object", object="box", distance=-0.5), "stand-off"),
    (dict(kind="object", object="box", distance=1e300), "stand-off"),
    (dict(kind="teleport"), "unknown goal kind"),
])
def test_bad_goals_end_no_path_with_the_reason(goal, words):
    nav, body = navigator(ROOM, (0.0, 0.0, 0.0))
    done = walk(nav, body, m.NavigationGoal(goal_id=3, **goal))
    assert done.final.phase == "no_path" and done.final.goal_id == 3
    assert words in done.final.reason
    assert len(done.states) == 1  # nothing moved


def test_an_unreachable_goal_ends_no_path_naming_what_is_in_the_way():
    ring = [{"name": f"fence{i}", "shape": "box", "size": list(size), "position": [x, y, -0.7]}
            for i, (x, y, size) in enumerate([(-1.5, 1.0, (1.6, 0.1, 1)), (-1.5, 2.6, (1.6, 0.1, 1)),
                                              (-2.3, 1.8, (0.1, 1.7, 1)), (-0.7, 1.8, (0.1, 1.7, 1))])]
    nav, body = navigator({"objects": [FLOOR, *ring]}, (1.0, 0.0, 0.0))
    done = walk(nav, body, m.NavigationGoal(kind="point", point=[-1.5, 1.8]))
    assert done.final.phase == "no_path"
    assert "no free way" in done.final.reason and "fence0" in done.final.reason
    assert len(done.states) == 1


def test_a_path_keeps_the_inflated_clearance_and_a_new_goal_preempts():
    nav, body = navigator(ROOM, (0.0, 0.0, 0.0))
    result = plan(nav.map, (0.0, 0.0), (3.5, 0.2))
    pts = np.concatenate([np.linspace(a, b, 200) for a, b in zip(result.path, result.path[1:],
                                                                 strict=False)])
    assert np.min(clearance(pts)) >= RADIUS + nav.config.clearance - nav.config.resolution
    nav.set_goal(m.NavigationGoal(kind="point", point=[3.5, 0.2], goal_id=1), body.state, 0.0)
    states = nav.set_goal(m.NavigationGoal(kind="point", point=[-1, 0], goal_id=2),
                          body.state, 0.1)
    assert (states[0].phase, states[0].goal_id) == ("blocked", 1)
    assert "preempted by goal 2" in states[0].reason


def test_the_goal_under_way_sent_again_goes_on_and_its_state_is_said_again():
    nav, body = navigator(ROOM, (0.0, 0.0, 0.0))
    goal = m.NavigationGoal(kind="point", point=[3.5, 0.2], goal_id=7)
    nav.set_goal(goal, body.state, 0.0)
    t = 0.0
    while t < 1.0:
        v, w, _ = nav.step(body.state, t, body.bumped)
        body.step(v, w, DT)
        t += DT
    path = nav.follower.path.copy()
    states = nav.set_goal(goal, body.state, t)  # what a sender that heard nothing does
    assert [(s.phase, s.goal_id) for s in states] == [("moving", 7)]
    assert nav.active and np.array_equal(nav.follower.path, path)
    done = walk(nav, body, m.NavigationGoal(kind="point", point=[3.5, 0.2], goal_id=7))
    assert done.published[-1].phase == "arrived" and done.published[-1].goal_id == 7


def test_a_stop_goal_stops_the_walk_where_it_is():
    nav, body = navigator(ROOM, (0.0, 0.0, 0.0))
    nav.set_goal(m.NavigationGoal(kind="point", point=[-1.5, 0.0], goal_id=1), body.state, 0.0)
    t = 0.0
    while t < 3.0:
        v, w, _ = nav.step(body.state, t, body.bumped)
        body.step(v, w, DT)
        t += DT
    states = nav.set_goal(m.NavigationGoal(kind="stop", goal_id=2), body.state, t)
    assert [(s.phase, s.goal_id) for s in states] == [("blocked", 1), ("idle", 2)]
    assert "preempted by goal 2" in states[0].reason
    for _ in range(200):
        v, w, _ = nav.step(body.state, t, body.bumped)
        assert (v, w) == (0.0, 0.0)
        body.step(v, w, DT)
    assert body.state.forward_speed == 0.0 and body.state.yaw_rate == 0.0


def test_a_new_scene_while_walking_replans_on_its_map():
    nav, body = navigator(ROOM, (-1.0, 0.0, 0.0))
    nav.set_goal(m.NavigationGoal(kind="point", point=[-1.0, -2.0]), body.state, 0.0)
    wall = {"name": "screen", "shape": "box", "size": [1.2, 0.1, 1.0], "position": [-1.0, -1.0, -0.7]}
    nav.set_scene(objects_of({"objects": [*ROOM["objects"], wall]}), (body.state.x, body.state.y))
    body.obstacles = nav.footprints
    states = nav.replan(body.state, 0.0, "the scene changed: replanning")
    assert [s.phase for s in states] == ["planning", "moving"]
    t = 0.0
    while nav.follower is not None and t < 30.0:
        v, w, out = nav.step(body.state, t, body.bumped)
        assert all(s.phase != "blocked" for s in out), out
        body.step(v, w, DT)
        assert box_distance(body.state.position, (-1.0, -1.0), (0.6, 0.05)) >= RADIUS
        t += DT
    assert nav.phase == "arrived"


def test_the_grid_refuses_maps_it_cannot_hold():
    with pytest.raises(ValueError, match="cells"):
        OccupancyGrid(Bounds(-1e4, -1e4, 1e4, 1e4), [], 0.3)
    with pytest.raises(ValueError, match="resolution"):
        OccupancyGrid(Bounds(0, 0, 1, 1), [], 0.3, resolution=0.0)


CRATE = {"name": "crate", "shape": "box", "size": [0.5, 0.8, 1.4], "position": [2.5, 0.1, -0.5],
         "color": [0.8, 0.5, 0.2], "mapped": False}
HALL = {"objects": [{**FLOOR, "size": [8.0, 6.0], "position": [2.5, 0.0, -1.2]}, CRATE]}


@pytest.fixture(scope="module")
def hall_renderer():
    renderer = Renderer(parse_scene(HALL))
    yield renderer
    renderer.release()


def body_camera(state) -> m.CameraInfo:
    """The body camera: at the body's origin, level, looking along body +x, 100°, 128×64."""
    return camera_info("body", 128, 64, 100.0, optical_pose(body_pose(state.x, state.y,
                                                                      state.yaw)))


def test_an_unmapped_obstacle_on_the_straight_path_is_walked_around_from_depth(hall_renderer):
    goal = m.NavigationGoal(kind="point", point=[5.0, 0.0], yaw=0.0)
    nav, body = navigator(HALL, (0.0, 0.0, 0.0))
    assert nav.map.blocker(2.5, 0.1) is None  # the map does not hold it
    blind = walk(nav, body, goal)  # without looking it walks into it and stops there
    assert blind.final.phase == "blocked" and "'crate'" in blind.final.reason

    nav, body = navigator(HALL, (0.0, 0.0, 0.0))
    names = {1: "floor", 2: "crate"}

    def see(state, t):
        camera = body_camera(state)
        _, depth, ids = hall_renderer.render_ids(camera)
        sight = obstacles_in_depth(depth, camera, ids, floor_z=nav.floor_z, top_z=0.3)
        return nav.observe(sight, names, state, t)

    done = walk(nav, body, goal, see=see)
    assert done.final.phase == "arrived", done.final.reason
    replans = [s for s in done.published if s.phase == "planning" and "crate" in s.reason]
    assert replans, [s.reason for s in done.published]
    track = done.array()
    assert np.min(box_distance(track[:, :2], (2.5, 0.1), (0.25, 0.4))) >= RADIUS
    assert np.hypot(*(track[-1, :2] - [5.0, 0.0])) <= 0.05
    check_limits(track, nav)


def test_the_floor_alone_shows_no_obstacle(hall_renderer):
    nav, _ = navigator(HALL, (0.0, 0.0, 0.0))
    empty = Renderer(parse_scene({"objects": HALL["objects"][:1]}))
    try:
        for yaw in np.linspace(-math.pi, math.pi, 8, endpoint=False):
            camera = body_camera(SimBody((0.5, 0.0, yaw), nav.config.limits, RADIUS).state)
            _, depth, ids = empty.render_ids(camera)
            sight = obstacles_in_depth(depth, camera, ids, floor_z=nav.floor_z, top_z=0.3)
            assert len(sight.points) == 0
    finally:
        empty.release()


@pytest.mark.parametrize(("start", "words"), [
    ([1.0, 2.0], "[x, y, yaw_deg]"), ([0.0, math.nan, 0.0], "finite"),
    ([0.0, 0.0, math.inf], "finite"), ([1e9, 0.0, 0.0], "limit"), ([True, 0.0, 0.0], "finite")])
def test_a_bad_start_pose_stops_the_node_with_exit_2_naming_it(start, words):
    from cambio.configuration import ConfigurationError
    from cambio.nodes.navigation import NavigationNode

    node = NavigationNode("navigation", params={"start": start}, master="tcp://127.0.0.1:1")
    try:
        with pytest.raises(ConfigurationError) as err:  # what the node ends with status 2 for
            node.on_start()
        assert "parameter 'start'" in str(err.value) and words in str(err.value)
    finally:
        node._ctx.destroy(linger=0)


def test_a_respawned_node_starts_where_its_predecessor_left_the_body():
    from cambio.nodes.navigation import NavigationNode

    node = NavigationNode("navigation", params={"start": [5.0, 5.0, 90.0]},
                          master="tcp://127.0.0.1:1")
    try:
        assert node._start_pose() == pytest.approx((5.0, 5.0, math.pi / 2))
        node.retained = {"pose": [1.5, -0.5, 0.3]}
        assert node._start_pose() == (1.5, -0.5, 0.3)
        node.retained = {"pose": [1.5, math.nan, 0.3]}  # unusable: the parameter's
        assert node._start_pose() == pytest.approx((5.0, 5.0, math.pi / 2))
    finally:
        node._ctx.destroy(linger=0)


def test_a_goal_behind_a_wall_names_that_wall_only():
    """The default room: a goal behind its back wall is walled off by the back wall alone;
    the table and the balls on it, which the straight line also crosses, can be walked
    round, and the side walls, which touch both sides, are not on the way."""
    scene = yaml.safe_load((ROOT / "launch" / "scenes" / "default.yaml").read_text())
    nav, body = navigator(scene, (0.0, 0.0, 0.0))
    done = walk(nav, body, m.NavigationGoal(kind="point", point=[4.6, 0.0]))
    assert done.final.phase == "no_path"
    assert done.final.reason == ("no free way from (0.00, 0.00) to (4.60, 0.00): blocked by "
                                 "'back_wall'")


def test_unknown_objects_are_named_in_the_scene_order_as_look_names_them():
    nav, body = navigator(ROOM, (0.0, 0.0, 0.0))
    done = walk(nav, body, m.NavigationGoal(kind="object", object="unicorn"))
    names = [o["name"] for o in ROOM["objects"]]
    assert done.final.reason.endswith(f"(it has: {', '.join(names)})")
