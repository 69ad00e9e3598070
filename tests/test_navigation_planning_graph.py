"""Slow plans in the real navigation node: on a large map (a 24 m floor, 230 000 cells), a goal
fenced off makes the A* search the whole free region. While it runs the odometry keeps
flowing at its rate; a newer goal supersedes it and wins; a scene change that fences off the
goal of a walk has the body replan (as slowly) while it walks, stopping short of the new fence
within its limits. The scene comes from the test (no environment node)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from cambio import messages as m
from cambio.cli.walk_request import wait_until_navigation_ready
from cambio.messages import topics
from cambio.render.scene import parse_scene
from cambio.render.scene_message import scene_message
from cambio.runtime import GraphClient, KeepAll
from tests.support.graph import REPO_ROOT, launched
from tests.support.walking import box_distance

pytestmark = pytest.mark.processes

RATE_HZ = 100.0
RADIUS = 0.25
FLOOR = {"name": "floor", "shape": "plane", "size": [24.0, 24.0], "position": [0.0, 0.0, -1.2]}


def fence(name: str, x: float, y: float, half: float) -> list[dict]:
    """Four thin boxes closing the square of side 2·``half`` about (x, y) (m)."""
    sides = [(x, y - half, (2 * half + 0.1, 0.1)), (x, y + half, (2 * half + 0.1, 0.1)),
             (x - half, y, (0.1, 2 * half + 0.1)), (x + half, y, (0.1, 2 * half + 0.1))]
    return [{"name": f"{name}{i}", "shape": "box", "size": [sx, sy, 1.0],
             "position": [cx, cy, -0.7]} for i, (cx, cy, (sx, sy)) in enumerate(sides)]


FAR_FENCE = fence("far", 8.0, 8.0, 0.8)
NEAR_FENCE = fence("near", 4.6, 0.0, 0.8)  # its west side, x = 3.8, crosses the walk to 4.6
NEAR_WEST = ((3.8, 0.0), (0.05, 0.85))  # centre, half sizes (m)


def scene(objects: list[dict], revision: int) -> m.Scene:
    parsed = parse_scene({"objects": objects})
    return scene_message(parsed, {}, revision, revision)


class Watch:
    """Every odometry and navigation state, with the node's stamps; the scene republished."""

    def __init__(self, client: GraphClient):
        self.client = client
        self.odometry: list[tuple[float, ...]] = []
        self.states: list[m.NavigationState] = []
        self.scene = scene([FLOOR, *FAR_FENCE], 1)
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

    def final(self, goal_id: int) -> m.NavigationState | None:
        return next((s for s in self.states if s.goal_id == goal_id
                     and s.phase in m.FINAL_NAVIGATION_PHASES), None)

    def send(self, goal_id: int, point: list[float]) -> None:
        self.client.publish(topics.NAVIGATION_GOAL,
                            m.NavigationGoal(kind="point", point=point, goal_id=goal_id))

    def stamps(self, goal_id: int, first: str, last: str) -> tuple[float, float]:
        """Stamps of goal ``goal_id``'s first state ``first`` and its next state ``last``."""
        mine = [s for s in self.states if s.goal_id == goal_id]
        start = next(s for s in mine if s.phase == first)
        end = next(s for s in mine if s.phase == last and s.header.stamp >= start.header.stamp)
        return start.header.stamp, end.header.stamp

    def gaps_between(self, t0: float, t1: float) -> np.ndarray:
        """The intervals between odometry messages from ``t0`` to ``t1`` (s, node stamps)."""
        t = np.array([o[0] for o in self.odometry])
        inside = t[(t >= t0 - 0.05) & (t <= t1 + 0.05)]
        return np.diff(inside)


def check_flowing(gaps: np.ndarray, seconds: float) -> None:
    """The odometry kept its rate over a plan ``seconds`` long: no interval beyond 0.1 s (ten
    periods; the plan itself lasts longer) and at least half the messages due."""
    assert seconds >= 0.3, f"the plan took only {seconds:.3f} s: not slow enough to tell"
    assert len(gaps) >= 0.5 * seconds * RATE_HZ, f"{len(gaps)} intervals in {seconds:.3f} s"
    assert np.max(gaps) <= 0.1, np.sort(gaps)[-5:]


def test_slow_plans_leave_the_odometry_flowing_and_a_newer_goal_wins(tmp_path):
    launch = REPO_ROOT / "launch" / "navigation.yaml"
    with launched(launch, {"body_start": "[0.0, 0.0, 0.0]", "rate_hz": RATE_HZ}) as graph:
        with GraphClient(master=graph.master) as client:
            watch = Watch(client)
            wait_until_navigation_ready(client, 30)
            watch.until(lambda: len(watch.odometry) > 10, 10)

            watch.send(1, [8.0, 8.0])  # fenced off: the whole free region is searched
            watch.until(lambda: watch.final(1) is not None, 30)
            assert watch.final(1).phase == "no_path"
            assert "no free way" in watch.final(1).reason
            t0, t1 = watch.stamps(1, "planning", "no_path")
            check_flowing(watch.gaps_between(t0, t1), t1 - t0)

            watch.send(2, [8.0, 8.0])  # as slow, and superseded at once
            watch.send(3, [1.5, 0.0])
            watch.until(lambda: watch.final(3) is not None, 30)
            two = [s for s in watch.states if s.goal_id == 2]
            assert [s.phase for s in two] == ["planning", "blocked"]
            assert "preempted by goal 3" in two[-1].reason
            assert watch.final(3).phase == "arrived", watch.final(3).reason

            watch.send(4, [4.6, 0.0])
            watch.until(lambda: any(s.goal_id == 4 and s.phase == "moving"
                                    for s in watch.states), 10)
            watch.until(lambda: watch.odometry[-1][1] > 2.0, 10)
            watch.scene = scene([FLOOR, *FAR_FENCE, *NEAR_FENCE], 2)  # fences goal 4 off
            watch.until(lambda: watch.final(4) is not None, 30)
            four = watch.final(4)
            assert four.phase == "blocked" and "the scene changed" in four.reason
            assert "no free way" in four.reason  # not stopped against the fence
            t0, t1 = watch.stamps(4, "planning", "blocked")
            check_flowing(watch.gaps_between(t0, t1), t1 - t0)
            watch.until(lambda: watch.odometry[-1][3] == 0.0, 5)
        check_track(np.array(watch.odometry))


def check_track(samples: np.ndarray) -> None:
    """Every odometry message: within the speeds and accelerations (1 m/s, 1 m/s², 4 rad/s²
    and 1.5 rad/s by default), clear of the fence that came in the way."""
    t, xy, speed, turn = samples[:, 0], samples[:, 1:3], samples[:, 3], samples[:, 4]
    assert np.all(np.diff(t) > 0)
    assert np.max(speed) <= 1.0 + 1e-9 and np.max(np.abs(turn)) <= 1.5 + 1e-9
    assert np.max(speed) > 0.5  # it did walk
    slack = 0.06  # a period is at most 0.05 s of simulated time, stamped a little later
    assert np.all(np.abs(np.diff(speed)) <= 1.0 * (np.diff(t) + slack))
    assert np.all(np.abs(np.diff(turn)) <= 4.0 * (np.diff(t) + slack))
    assert np.min(box_distance(xy, *NEAR_WEST)) >= RADIUS
