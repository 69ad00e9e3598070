"""Slow plans in the navigation node: on a large map (a 24 m floor, 230 000 cells) cut by
walls into a serpentine, the way to a goal a few corridors off is a long one, and the node
here (tests/support/slow_navigation.yaml) makes every plan take at least :data:`PLAN_S`
however fast the A* is on this machine. While a plan runs the odometry keeps flowing at its
rate; a newer goal supersedes it and wins; a scene change that closes the way a walk takes
has the body replan (as slowly) while it walks on, within its limits. The scene comes from
the test (no environment node)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from cambio import messages as m
from cambio.kinematics.body import MAX_EXTRAPOLATION_S
from cambio.messages import topics
from cambio.render.scene import parse_scene
from cambio.render.scene_message import scene_message
from cambio.runtime import GraphClient, KeepAll
from cambio.runtime.waits import wait_until_navigation_ready
from tests.support.graph import REPO_ROOT, HandGraph, launched
from tests.support.walking import box_distance

pytestmark = pytest.mark.processes

RATE_HZ = 100.0
PLAN_S = 1.0
"""The shortest a plan takes in the node under test (its ``plan_at_least_s``)."""
MAX_SPEED = 1.4
RADIUS = 0.25
MAX_GAP_S = MAX_EXTRAPOLATION_S
"""How far the body tracker extrapolates the odometry (0.2 s): a longer gap leaves the other
nodes without a body frame."""
HALF = 12.0
FLOOR = {"name": "floor", "shape": "plane", "size": [2 * HALF, 2 * HALF],
         "position": [0.0, 0.0, -1.2]}


def wall(name: str, x0: float, x1: float, y: float) -> dict:
    """A wall along x from ``x0`` to ``x1`` at ``y`` (m), 0.1 m thick."""
    return {"name": name, "shape": "box", "size": [x1 - x0, 0.1, 1.0],
            "position": [(x0 + x1) / 2, y, -0.7]}


WALLS = [wall("w6", -HALF + 2, HALF, 6.0), wall("w9", -HALF, HALF - 2, 9.0)]
EAST_GAP = [FLOOR, wall("w3", -HALF, HALF - 2, 3.0), *WALLS]  # y = 3 open at x > 10
WEST_GAP = [FLOOR, wall("w3", -HALF + 2, HALF, 3.0), *WALLS]  # ... closed, open at x < -10
FAR = [0.0, 10.5]  # three corridors up: a 65 m way


def scene(objects: list[dict], revision: int) -> m.Scene:
    parsed = parse_scene({"objects": objects})
    return scene_message(parsed, {}, revision, revision)


class Watch:
    """Every odometry and navigation state, with the node's stamps; the scene republished."""

    def __init__(self, client: GraphClient):
        self.client = client
        self.odometry: list[tuple[float, ...]] = []
        self.states: list[m.NavigationState] = []
        self.scene = scene(EAST_GAP, 1)
        client.subscribe(topics.BODY_ODOMETRY, m.BodyOdometry, self._on_odometry, KeepAll())
        client.subscribe(topics.NAVIGATION_STATE, m.NavigationState, self.states.append,
                         KeepAll())

    def _on_odometry(self, o: m.BodyOdometry) -> None:
        self.odometry.append((o.header.stamp, o.x, o.y, math.hypot(o.vx, o.vy), o.yaw_rate))

    def until(self, done, timeout: float) -> None:
        deadline, next_scene = time.monotonic() + timeout, 0.0
        while not done():
            now = time.monotonic()
            assert now < deadline, [(s.goal_id, s.phase, s.reason) for s in self.states[-5:]]
            if now >= next_scene:
                self.client.publish(topics.SCENE, self.scene)
                next_scene = now + 0.25
            self.client.spin_once(0.02)

    def of(self, goal_id: int) -> list[m.NavigationState]:
        """Goal ``goal_id``'s states, without the periodic repeats of the one before."""
        out: list[m.NavigationState] = []
        for s in self.states:
            if s.goal_id == goal_id and (not out or (s.phase, s.reason) != (out[-1].phase,
                                                                             out[-1].reason)):
                out.append(s)
        return out

    def phase(self, goal_id: int) -> str | None:
        mine = self.of(goal_id)
        return mine[-1].phase if mine else None

    def final(self, goal_id: int) -> m.NavigationState | None:
        return next((s for s in self.states if s.goal_id == goal_id
                     and s.phase in m.FINAL_NAVIGATION_PHASES), None)

    def send(self, goal_id: int, point: list[float] | None) -> None:
        """A goal to ``point`` (None: stop)."""
        goal = m.NavigationGoal(kind="stop", goal_id=goal_id) if point is None else \
            m.NavigationGoal(kind="point", point=point, goal_id=goal_id)
        self.client.publish(topics.NAVIGATION_GOAL, goal)

    def stamps(self, goal_id: int, phase: str) -> tuple[float, ...]:
        """Stamps (the node's clock) of goal ``goal_id``'s states ``phase``."""
        return tuple(s.header.stamp for s in self.of(goal_id) if s.phase == phase)

    def gaps_between(self, t0: float, t1: float) -> np.ndarray:
        """The intervals between the odometry messages around ``t0`` to ``t1`` (s): from the
        last before to the first after."""
        t = np.array([o[0] for o in self.odometry])
        lo, hi = np.searchsorted(t, t0) - 1, np.searchsorted(t, t1) + 1
        return np.diff(t[max(lo, 0):hi])


def check_flowing(gaps: np.ndarray, seconds: float) -> None:
    """The odometry kept flowing over a plan ``seconds`` long: a plan that held up the period
    would leave an interval as long as itself, at least :data:`PLAN_S`; none here reaches
    half of that. (On a quiet machine the longest is tens of ms while the body walks, and the
    0.1 s of ``still_rate_hz`` while it stands planning, both within the body tracker's
    :data:`MAX_GAP_S`; a loaded one delays any process's period by its own scheduling, plan
    or none: benchmarks/navigation.py measures the periods' gaps.)"""
    assert seconds >= PLAN_S, f"the plan took {seconds:.3f} s, less than the {PLAN_S} s the " \
                              "node under test holds each plan"
    assert len(gaps) > 0, f"no odometry at all around a plan of {seconds:.3f} s"
    assert np.max(gaps) < PLAN_S / 2, np.sort(gaps)[-5:]


def test_slow_plans_leave_the_odometry_flowing_and_a_newer_goal_wins():
    launch = REPO_ROOT / "tests" / "support" / "slow_navigation.yaml"
    with launched(launch, {"body_start": "[0.0, 0.0, 0.0]", "rate_hz": RATE_HZ,
                           "max_speed": MAX_SPEED, "plan_at_least_s": PLAN_S}) as graph:
        with GraphClient(master=graph.master) as client:
            watch = Watch(client)
            wait_until_navigation_ready(client, 30)
            watch.until(lambda: len(watch.odometry) > 10, 10)

            sent = time.time()  # the node's stamps are on this machine's clock too
            watch.send(1, FAR)
            watch.until(lambda: watch.phase(1) == "moving", 30)
            t1 = watch.stamps(1, "moving")[0]
            check_flowing(watch.gaps_between(sent, t1), t1 - sent)
            watch.until(lambda: watch.odometry[-1][3] > 0.3, 10)  # walking

            watch.send(2, FAR)  # as slow a plan, superseded while it runs
            watch.until(lambda: watch.phase(2) == "planning", 10)
            watch.until(lambda: watch.odometry[-1][0] > watch.stamps(2, "planning")[0] + 0.2, 10)
            assert watch.phase(2) == "planning"
            watch.send(3, [1.5, 4.5])  # the corridor above, by the east gap
            watch.until(lambda: watch.phase(3) == "moving", 30)
            assert [s.phase for s in watch.of(1)][-1] == "blocked"
            assert [s.phase for s in watch.of(2)] == ["planning", "blocked"]
            assert "preempted by goal 3" in watch.of(2)[-1].reason
            assert watch.of(3)[-1].goal == [1.5, 4.5]  # goal 3 won: it is walked
            watch.until(lambda: watch.odometry[-1][1] > 2.5, 10)
            changed = time.time()
            watch.scene = scene(WEST_GAP, 2)  # the way east closed: round by the west
            watch.until(lambda: watch.phase(3) != "planning" and any(
                s.phase == "planning" for s in watch.of(3)[2:]), 30)
            three = watch.of(3)
            assert [s.phase for s in three] == ["planning", "moving", "planning", "moving"], \
                three[-1].reason
            assert "the scene changed" in three[2].reason
            assert "walking around it" in three[3].reason
            t1 = three[3].header.stamp
            check_flowing(watch.gaps_between(changed, t1), t1 - changed)
            check_walked_on(watch.odometry, three[2].header.stamp, t1)
            watch.send(4, None)
            watch.until(lambda: watch.phase(4) == "idle" and watch.odometry[-1][3] == 0.0, 10)
        check_track(np.array(watch.odometry), changed)


def check_walked_on(odometry: list[tuple[float, ...]], replanning: float, replanned: float
                    ) -> None:
    """The body walked on at cruising speed while it replanned (its old path still free far
    ahead: the closed gap is metres off), over the :data:`PLAN_S` from the node's stamp of
    the replan that the plan is held at least. Later the body may rightly brake, nearing the
    closed gap while a slow search goes on (5 s at load average 60): how long the search
    takes is the machine's speed. A body that stood for the replan, braking at its 1 m/s²,
    would be under 1 m/s 0.4 s into it."""
    moving = [o for o in odometry if replanning <= o[0] <= min(replanned, replanning + PLAN_S)]
    assert moving, f"no odometry while replanning from {replanning:.3f} to {replanned:.3f}"
    assert min(o[3] for o in moving) > 1.0, [round(o[3], 2) for o in moving]


def check_track(samples: np.ndarray, changed: float) -> None:
    """Every odometry message: within the speeds and accelerations (1.4 m/s, 1 m/s²,
    4 rad/s² and 1.5 rad/s), clear of the walls (the piece that closed the east gap, from
    when it came)."""
    t, xy, speed, turn = samples[:, 0], samples[:, 1:3], samples[:, 3], samples[:, 4]
    assert np.all(np.diff(t) > 0)
    assert np.max(speed) <= MAX_SPEED + 1e-9 and np.max(np.abs(turn)) <= 1.5 + 1e-9
    slack = 0.06  # a period is at most 0.05 s of simulated time, stamped a little later
    assert np.all(np.abs(np.diff(speed)) <= 1.0 * (np.diff(t) + slack))
    assert np.all(np.abs(np.diff(turn)) <= 4.0 * (np.diff(t) + slack))
    assert np.min(box_distance(xy, (0.0, 3.0), (HALF - 2, 0.05))) >= RADIUS
    after = xy[t >= changed]
    assert np.min(box_distance(after, (HALF - 1, 3.0), (1.0, 0.05))) >= RADIUS


def test_a_still_body_repeats_its_odometry_at_still_rate_hz_and_a_walking_one_every_period():
    """At 100 Hz with ``still_rate_hz`` 4: standing, at most four poses a second (a slow
    machine sends fewer, never more); walking, a new pose every period."""
    graph = HandGraph()
    try:
        graph.run("navigation", "navigation", "rate_hz:=100", "still_rate_hz:=4")
        with GraphClient(master=graph.master) as client:
            watch = Watch(client)
            client.publish(topics.SCENE, scene([FLOOR], 1))
            wait_until_navigation_ready(client, 30)
            watch.until(lambda: len(watch.odometry) >= 2, 10)
            watch.odometry.clear()
            t0 = time.monotonic()
            client.spin_for(2.0)
            standing, elapsed = list(watch.odometry), time.monotonic() - t0
            assert 1 <= len(standing) <= 4.0 * elapsed + 1
            assert {o[1:] for o in standing} == {(0.0, 0.0, 0.0, 0.0)}
            watch.send(1, [2.0, 0.0])
            watch.until(lambda: watch.final(1) is not None, 20)
            assert watch.final(1).phase == "arrived"
            walking = [o for o in watch.odometry if o[3] > 0.0]
            stamps = np.array([o[0] for o in walking])
            assert len(walking) >= 20 and np.median(np.diff(stamps)) < 0.1  # every period
    finally:
        graph.close()
