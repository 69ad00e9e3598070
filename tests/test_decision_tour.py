"""The tour on a simulated clock: its route round the default scene, what counts as in
view, and a lap walked by the navigator on which every object is looked at once."""

from __future__ import annotations

import math

import numpy as np

from cambio import messages as m
from cambio.decision.tour import Tour, in_view, route
from cambio.launcher.description import load_launch
from cambio.navigation import Navigator, SimBody
from cambio.render.scene import load_scene
from cambio.render.scene_message import scene_message
from tests.support.walking import DT


def default_scene() -> m.Scene:
    scene = load_scene("")
    return scene_message(scene, {a.name: a.joints for a in scene.avatars}, 1, 1)


def test_the_route_goes_round_the_objects_inside_the_room():
    scene = default_scene()
    points = np.array(route(scene.objects, (0.0, 0.0)))
    assert len(points) >= 6
    assert np.all(points[:, 0] < 4.0 - 0.5) and np.all(np.abs(points[:, 1]) < 3.0 - 0.5)
    centre = points.mean(axis=0)
    angles = np.unwrap(np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0]))
    assert np.all(np.diff(angles) > 0)  # counter-clockwise
    assert angles[-1] - angles[0] > math.radians(270)  # all the way round
    assert int(np.argmin(np.linalg.norm(points, axis=1))) == 0  # from nearest the body
    assert route([o for o in scene.objects if o.shape == "plane"], (0, 0)) == []


def test_in_view_is_within_the_angle_and_range_of_the_heading():
    ball = m.SceneObject(name="b", shape="sphere", position=[2.0, 0.0, 0.0], size=[0.1])
    assert in_view(ball, [0.0, 0.0, 0.0], 50, 4) == 2.0
    assert in_view(ball, [0.0, 0.0, math.radians(49)], 50, 4) == 2.0
    assert in_view(ball, [0.0, 0.0, math.radians(51)], 50, 4) is None
    assert in_view(ball, [0.0, 0.0, math.pi], 50, 4) is None
    assert in_view(ball, [-2.5, 0.0, 0.0], 50, 4) is None  # 4.5 m: too far
    assert in_view(ball, [4.0, 0.0, math.pi], 50, 4) == 2.0  # from the other side


def test_a_lap_looks_at_every_object_once_and_never_touches_one():
    scene = default_scene()
    nav = Navigator()
    nav.set_scene(scene.objects, (0.0, 0.0))
    body = SimBody((0.0, 0.0, 0.0), nav.config.limits, nav.config.radius, nav.footprints)
    tour = Tour()
    tour.on_scene(scene)
    looked: list[str] = []
    t, arrivals = 0.0, 0
    while t < 120.0 and tour.next_waypoint <= len(tour.waypoints) and arrivals < 8:
        s = body.state
        tour.on_odometry(m.BodyOdometry(x=s.x, y=s.y, yaw=s.yaw))
        goal = tour.next_goal(t)
        states = nav.set_goal(goal, s, t) if goal is not None else []
        name = tour.next_object()
        if name is not None:  # looked at at once (the gaze itself is control's)
            looked.append(name)
            tour.mark(name)
        v, w, more = nav.step(s, t, body.bumped)
        for st in states + more:
            arrivals += st.phase == "arrived"
            assert st.phase != "blocked", st.reason
            tour.on_state(st)
        body.step(v, w, DT)
        assert min(float(f.distance(body.state.position)) for f in nav.footprints) >= 0.25
        t += DT
    things = {o.name for o in scene.objects if o.shape != "plane"}
    assert sorted(looked) == sorted(things)  # each once
    assert arrivals == len(tour.waypoints)
    goal = tour.next_goal(t + 1.0)
    assert goal is not None and tour.looked == set()  # the next lap looks afresh


def test_cambio_launch_tour_walks_with_decision_in_tour_mode():
    nodes = {n.full_name: n for n in load_launch("tour").nodes}
    assert nodes["decision"].parameters["mode"] == "tour"
    assert "navigation" in nodes


def test_a_tour_that_reaches_no_waypoint_rests_before_trying_again():
    tour = Tour()
    tour.on_scene(default_scene())
    tour.on_odometry(m.BodyOdometry(x=0.0, y=0.0, yaw=0.0))
    sent = 0
    for step in range(200):  # 10 s at the decision rate, every goal refused at once
        goal = tour.next_goal(step * 0.05)
        if goal is not None:
            sent += 1
            tour.on_state(m.NavigationState(phase="no_path", goal_id=goal.goal_id,
                                            reason="boxed in"))
    assert sent == 2 * len(tour.waypoints)  # one lap, 5 s of rest, another lap
