"""The navigation node: the agent's body, and walking it where it is sent.

The node owns the simulated body (:class:`cambio.navigation.SimBody`: a planar walker that
turns about its origin, the neck pivot) and publishes its pose on ``/body/odometry`` every
period (``rate_hz``) while it moves, and at ``still_rate_hz`` while it stands still, goal or
none. Goals (``/navigation/goal``): a world point [x, y] (with
a final yaw, or facing the way it walked), an object of the scene to walk up to (stopping
``distance`` m from its surface, or ``object_distance``, facing it), or stop. Each goal's
progress goes out on ``/navigation/state``: planning, moving (the path and the distance left,
also every 1/``state_rate_hz`` s while walking), arrived, blocked (the way is blocked and no
path is left around it, the body stopped against something, no progress for ``stall_s``, or a
newer goal preempted it) or no_path (a goal that is not finite, outside the map, inside an
object, an unknown object; or no free way), each with its reason. Between goals the last
state is repeated at ``state_rate_hz``.

The map is the footprints (seen from above) of the objects of ``/env/scene`` that are mapped
(``mapped`` true, the default), inflated by the body's ``radius`` and a ``clearance``; the
floor (horizontal planes below the neck pivot) bounds it. Paths are A* over that grid,
smoothed into straight legs, searched on a worker thread (the odometry keeps its rate while
a long plan runs; a newer goal, a stop or a scene change supersedes a running plan), and
walked within ``max_speed`` (at most 1.4 m/s),
``max_turn_rate``, ``max_accel`` and ``max_turn_accel``. Local avoidance: the body camera's
depth (``/env/body/depth``, with its world pose and object ids) shows what stands between
the floor and ``body_top`` within ``depth_range``; whatever the map does not hold goes onto a
working copy of it, and when it crosses the path the node replans around it. The simulated
body itself stops dead against any object, mapped or not, rather than pass into it.

Parameters ``start`` = [x, y, yaw_deg] place the body at start (m, degrees); a respawned
node carries on from the pose its previous incarnation last published.

Subscribes ``/env/scene`` (Scene, latest), ``/navigation/goal`` (NavigationGoal, keep all),
``/env/body/depth`` (Depth, latest; from the first goal on, so that a graph that never walks
does not render the body camera); publishes ``/body/odometry`` (BodyOdometry) and
``/navigation/state`` (NavigationState).
"""

from __future__ import annotations

import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from cambio import messages as m
from cambio.kinematics.body import BodyState
from cambio.messages import topics
from cambio.navigation import (
    NavConfig,
    Navigator,
    SimBody,
    Tolerance,
    WalkLimits,
    body_intersects,
    obstacles_in_depth,
)
from cambio.runtime import KeepAll, Latest, Node, Param, ParamError, Pub, Sub
from cambio.runtime.repeats import Repeats

BODY_DEPTH = topics.depth_topic(topics.BODY_CAMERA)
MAX_STEP_S = 0.05  # a late period is simulated as at most this long (no leaps through walls)
SWITCH_INTERVAL_S = 0.001
"""While a plan runs on its worker thread (pure Python: it holds the interpreter), the period
waits at most this long for its turn (Python's default is 5 ms: gaps of 15–30 ms in a 100 Hz
odometry; see docs/navigation.md). The node is a process of its own."""


class NavigationNode(Node):
    """The body and its navigation (see the module docstring)."""

    TYPE = "navigation"
    PUBLISHES = (Pub(topics.BODY_ODOMETRY, m.BodyOdometry),
                 Pub(topics.NAVIGATION_STATE, m.NavigationState))
    SUBSCRIBES = (Sub(topics.SCENE, m.Scene, Latest(1), handler="on_scene"),
                  Sub(topics.NAVIGATION_GOAL, m.NavigationGoal, KeepAll(), handler="on_goal"),
                  Sub(BODY_DEPTH, m.Depth, Latest(1), when="from the first goal on"))
    PARAMS = (
        Param("rate_hz", float, 100.0, "odometry and walking rate (Hz)", min=1.0, max=1000.0,
              live=False),
        Param("start", list, [0.0, 0.0, 0.0], "the body's start pose [x, y, yaw_deg] (m, deg)",
              live=False),
        Param("radius", float, 0.25, "the body's radius (m)", min=0.01, max=5.0, live=False),
        Param("clearance", float, 0.05, "how far the path keeps beyond the body's radius (m)",
              min=0.0, max=2.0, live=False),
        Param("resolution", float, 0.05, "map cell size (m)", min=0.01, max=1.0, live=False),
        Param("object_distance", float, 0.5, "default stand-off from an object's surface (m)",
              min=0.0, max=10.0, live=False),
        Param("max_speed", float, 1.0, "walking speed limit (m/s)", min=0.05,
              max=m.MAX_BODY_SPEED_M_S, live=False),
        Param("max_turn_rate", float, 1.5, "turn-rate limit (rad/s)", min=0.05, max=10.0,
              live=False),
        Param("max_accel", float, 1.0, "forward acceleration limit (m/s²)", min=0.05,
              max=10.0, live=False),
        Param("max_turn_accel", float, 4.0, "turn acceleration limit (rad/s²)", min=0.05,
              max=50.0, live=False),
        Param("stall_s", float, 5.0, "a walk without progress for this long is blocked (s)",
              min=0.5, live=False),
        Param("body_top", float, 0.3, "depth points higher than this above the neck pivot are "
              "overhead, not in the way (m)", min=0.0, max=5.0, live=False),
        Param("depth_range", float, 4.0, "depth points further than this are left to later "
              "looks (m)", min=0.1, max=100.0, live=False),
        Param("state_rate_hz", float, 5.0, "how often the current state is repeated (Hz)",
              min=0.1, max=100.0, live=False),
        Param("still_rate_hz", float, 10.0, "how often the odometry of a body standing still "
              "(the same pose, no velocity) is repeated (Hz; 0: every period); a moving "
              "body's goes out every period", min=0.0, max=1000.0, live=False),
    )

    def __init__(self, name: str, **options: Any) -> None:
        super().__init__(name, **options)
        # plans run beside the period, so that odometry keeps its rate while one is searched
        self._planner = ThreadPoolExecutor(1, thread_name_prefix="navigation-plan")
        self._nav: Navigator | None = None  # on_start: from the parameters
        self._body: SimBody | None = None  # on_start: where the previous incarnation left it
        self.scene: m.Scene | None = None
        self.pending: m.NavigationGoal | None = None  # a goal that came before the map
        self._last_tick = time.monotonic()
        self._next_state = 0.0
        self._odometry_repeats = Repeats(self.params["still_rate_hz"])
        self._depth_error_logged = -1e9
        self._looking = False  # subscribed to the body camera (from the first goal on)

    @property
    def nav(self) -> Navigator:
        """The navigator (on_start makes it before any callback can run)."""
        if self._nav is None:
            raise RuntimeError("navigation: not started")
        return self._nav

    @property
    def body(self) -> SimBody:
        if self._body is None:
            raise RuntimeError("navigation: not started")
        return self._body

    def on_start(self) -> None:
        p = self.params
        try:
            start = self._start_pose()
            config = NavConfig(
                radius=p["radius"], clearance=p["clearance"], resolution=p["resolution"],
                object_distance=p["object_distance"], stall_s=p["stall_s"],
                tolerance=Tolerance(), limits=WalkLimits(
                    p["max_speed"], p["max_turn_rate"], p["max_accel"], p["max_turn_accel"]))
        except ValueError as exc:  # the parameters describe no body or no walk
            raise ParamError(str(exc)) from exc
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self._nav = Navigator(config, executor=self._planner)
        self._body = SimBody(start, self.nav.config.limits, p["radius"])
        self._last_tick = time.monotonic()
        self.timer(p["rate_hz"], self.tick)
        s = self.body.state
        self.log.info("navigation up: body at (%.2f, %.2f) m, yaw %.1f°; waiting for /env/scene",
                      s.x, s.y, math.degrees(s.yaw))

    def _start_pose(self) -> tuple[float, float, float]:
        """The pose to start from: the previous incarnation's, else the ``start`` parameter."""
        kept = self.retained.get("pose")
        if isinstance(kept, list) and len(kept) == 3 and all(
                isinstance(v, float | int) and math.isfinite(v) for v in kept):
            return float(kept[0]), float(kept[1]), float(kept[2])
        start = self.params["start"]
        if (len(start) != 3 or any(isinstance(v, bool) or not isinstance(v, int | float)
                                   or not math.isfinite(v) for v in start)):
            raise ValueError(f"parameter 'start' must be [x, y, yaw_deg] (finite numbers), "
                             f"got {start!r}")
        if max(abs(start[0]), abs(start[1])) > m.MAX_COORDINATE_M:
            raise ValueError(f"parameter 'start': {start!r} is beyond the "
                             f"{m.MAX_COORDINATE_M:g} m limit on world coordinates")
        return float(start[0]), float(start[1]), math.radians(float(start[2]))

    def on_shutdown(self) -> None:
        if self._nav is not None:
            self._nav.close()  # a running search gives up
        self._planner.shutdown(wait=True, cancel_futures=True)

    def retain(self) -> dict | None:
        body = self._body
        return None if body is None else {"pose": [body.state.x, body.state.y, body.state.yaw]}

    # --- inputs -------------------------------------------------------------------------

    def on_scene(self, msg: m.Scene) -> None:
        if self.scene is not None and msg.scene_revision == self.scene.scene_revision:
            self.scene = msg
            return
        s = self.body.state
        try:
            # the agent's own body (in a group's scene, for the others) is no obstacle
            self.nav.set_scene([o for o in msg.objects if o.id != m.SELF_ID], (s.x, s.y))
        except ValueError as exc:
            self.log.error("/env/scene revision %d: %s; keeping the previous map",
                           msg.revision, exc)
            return
        self.scene = msg
        self.body.obstacles = self.nav.footprints
        inside = body_intersects(s.position, self.nav.config.radius, self.nav.footprints)
        if inside is not None:
            self.log.warning("the body at (%.2f, %.2f) overlaps %r", s.x, s.y, inside.name)
        self.log.info("map of %d×%d cells over %s; obstacles: %s", *self.nav.map.shape,
                      self.nav.map.bounds, ", ".join(self.nav.map.names) or "none")
        if self.nav.active:  # walking or planning: the new map's way, from here
            self._publish(self.nav.replan(s, time.monotonic(), "the scene changed: replanning"))
        if self.pending is not None:
            goal, self.pending = self.pending, None
            self.on_goal(goal)

    def on_goal(self, msg: m.NavigationGoal) -> None:
        if not self._looking:  # the environment renders the body camera only for a subscriber
            self._looking = True
            self.subscribe(BODY_DEPTH, m.Depth, self.on_depth, queue=Latest(1))
        if self.scene is None and msg.kind != "stop":
            self.pending = msg
            self._publish([m.NavigationState(phase="planning", goal_id=msg.goal_id,
                                             reason="waiting for /env/scene to build the map")])
            return
        self.log.info("goal %d: %s", msg.goal_id, _describe(msg))
        states = self.nav.set_goal(msg, self.body.state, time.monotonic())
        self._publish(states)
        final = states[-1]
        if final.phase == "no_path":
            self.log.warning("goal %d: no_path: %s", msg.goal_id, final.reason)

    def on_depth(self, msg: m.Depth) -> None:
        if self.scene is None or self.nav.follower is None:
            return  # nothing to avoid while standing; a new goal plans on the map
        mapped = {o.id for o in self.scene.objects if o.mapped}
        current = msg.scene_revision == self.scene.scene_revision
        try:
            sight = obstacles_in_depth(
                msg.depth, msg.camera, msg.ids if current else None,
                floor_z=self.nav.floor_z, top_z=self.params["body_top"],
                max_range=self.params["depth_range"],
                skip_ids=frozenset({m.SELF_ID, *mapped}) if current else frozenset())
        except ValueError as exc:
            now = time.monotonic()
            if now - self._depth_error_logged > 5.0:
                self._depth_error_logged = now
                self.log.warning("body depth ignored: %s", exc)
            return
        names = self.scene.by_id() if current else {}
        self._publish(self.nav.observe(sight, names, self.body.state, time.monotonic()))

    # --- the period ---------------------------------------------------------------------

    def tick(self) -> None:
        now = time.monotonic()
        dt = min(max(now - self._last_tick, 0.0), MAX_STEP_S)
        self._last_tick = now
        try:
            v, w, states = self.nav.step(self.body.state, now, self.body.bumped)
        except Exception as exc:  # a failing period stops the walk, never the node
            self.log.exception("navigation period failed")
            v, w = 0.0, 0.0
            states = [self.nav.abandon(f"navigation failed ({type(exc).__name__}: {exc})")]
        s = self.body.step(v, w, dt)
        self._publish_odometry(s)
        for st in states:
            if st.phase in m.FINAL_NAVIGATION_PHASES:
                self.log.info("goal %d: %s: %s", st.goal_id, st.phase, st.reason)
        self._publish(states)
        if now >= self._next_state:
            self._next_state = now + 1.0 / self.params["state_rate_hz"]
            if self.pending is None:
                self.publish(topics.NAVIGATION_STATE, self.nav.current(s))

    def _publish_odometry(self, s: BodyState) -> None:
        if self._odometry_repeats.due((s.x, s.y, s.yaw, s.vx, s.vy, s.yaw_rate),
                                      time.monotonic()):
            self.publish(topics.BODY_ODOMETRY, m.BodyOdometry(
                x=s.x, y=s.y, yaw=s.yaw, vx=s.vx, vy=s.vy, yaw_rate=s.yaw_rate))

    def _publish(self, states: list[m.NavigationState]) -> None:
        for st in states:
            self.publish(topics.NAVIGATION_STATE, st)


def _describe(goal: m.NavigationGoal) -> str:
    if goal.kind == "object":
        return f"walk up to {goal.object!r}"
    if goal.kind == "point" and goal.point is not None:
        yaw = "" if goal.yaw is None or not isinstance(goal.yaw, float | int) else \
            f", ending at yaw {math.degrees(goal.yaw):.1f}°"
        return f"walk to {np.round(goal.point, 3).tolist()}{yaw}"
    return goal.kind
