"""Walking goals from the command line: the goal message, the wait for the navigation node,
and the wait for a goal's outcome. Shared by ``cambio walk`` and ``cambio scenario``.

A goal goes to the navigation node on ``/navigation/goal``; its outcome is the first
``/navigation/state`` that carries its goal id and a final phase (arrived, blocked, no_path).
"""

from __future__ import annotations

import math
import random
import time

from cambio import messages as m
from cambio.messages import topics
from cambio.runtime import GraphClient, Latest

from .gaze_request import RESEND_S


def new_goal_id() -> int:
    """A goal id unlikely to collide with another requester's (cambio walk, the tour)."""
    return random.randrange(1, 1 << 30)


def point_goal(x: float, y: float, yaw: float | None = None, goal_id: int = 0
               ) -> m.NavigationGoal:
    """A goal to walk to (x, y) m (world frame), ending at ``yaw`` rad when given."""
    return m.NavigationGoal(kind="point", point=[float(x), float(y)],
                            yaw=None if yaw is None else float(yaw), goal_id=goal_id)


def object_goal(name: str, distance: float = 0.0, goal_id: int = 0) -> m.NavigationGoal:
    """A goal to walk up to object ``name``, ``distance`` m from its surface (0: the node's
    default), facing it."""
    return m.NavigationGoal(kind="object", object=name, distance=float(distance),
                            goal_id=goal_id)


def describe_goal(goal: m.NavigationGoal) -> str:
    if goal.kind == "object":
        return f"walk to object {goal.object!r}"
    yaw = "" if goal.yaw is None else f" yaw {math.degrees(goal.yaw):g}°"
    return "walk to [" + ", ".join(f"{v:g}" for v in goal.point or []) + "]" + yaw


def wait_until_navigation_ready(client: GraphClient, timeout: float) -> None:
    """Block until the navigation node listens for goals and publishes its state; raises
    TimeoutError saying what is missing."""
    try:
        client.wait_for_subscribers(topics.NAVIGATION_GOAL, timeout=timeout)
    except TimeoutError:
        raise TimeoutError(f"no navigation node listens on {topics.NAVIGATION_GOAL} within "
                           f"{timeout:g} s (is the graph up, with navigation?)") from None
    client.wait_for(topics.NAVIGATION_STATE, timeout=timeout, msg_type=m.NavigationState)


class OdometryWatch:
    """The latest ``/body/odometry`` seen."""

    def __init__(self, client: GraphClient):
        self.last: m.BodyOdometry | None = None
        client.subscribe(topics.BODY_ODOMETRY, m.BodyOdometry, self._on, queue=Latest(1))

    def _on(self, msg: m.BodyOdometry) -> None:
        self.last = msg

    def pose(self) -> list[float] | None:
        """[x, y, yaw] (m, rad) of the latest odometry, or None before any."""
        o = self.last
        return None if o is None else [o.x, o.y, o.yaw]


def send_goal_and_wait(client: GraphClient, goal: m.NavigationGoal, timeout: float
                       ) -> tuple[m.NavigationState | None, float]:
    """Publish ``goal`` and wait for its final ``/navigation/state`` (sent again with the same
    id when no state has mentioned it for a while: the navigation node may have been
    respawned); the state (None on timeout) and the seconds since it was first sent."""
    start = time.monotonic()
    deadline, heard = start + timeout, start
    client.publish(topics.NAVIGATION_GOAL, goal)
    while (left := deadline - time.monotonic()) > 0:
        try:
            state = client.wait_for(topics.NAVIGATION_STATE,
                                    lambda s: s.goal_id == goal.goal_id, timeout=min(left, 0.2),
                                    msg_type=m.NavigationState)
        except TimeoutError:
            if time.monotonic() - heard > RESEND_S:
                goal.header.stamp = 0.0
                client.publish(topics.NAVIGATION_GOAL, goal)
                heard = time.monotonic()
            continue
        heard = time.monotonic()
        if state.phase in m.FINAL_NAVIGATION_PHASES:
            return state, time.monotonic() - start
    return None, time.monotonic() - start
