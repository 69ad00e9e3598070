"""The navigator: goals in, walking commands and navigation states out.

It holds the global map (the footprints of the scene's mapped objects, inflated by the body's
radius and a clearance), plans a path to each goal (A* and smoothing), follows it within the
walking limits, and adds to a working copy of the map whatever the body camera shows in the
way (:meth:`Navigator.observe`); when that crosses the path it replans, and when no way is
left it stops ``blocked``. Pure: time comes in with each call.

Plans run on an executor (``submit(fn, *args) -> Future``): :class:`Immediate` (the default)
runs each at once, as on a simulated clock; a node passes a worker thread so that its period
keeps running while a long plan is searched. Each plan carries the generation it was asked
for; a newer goal, a stop, a replan or an abandoned walk starts a new generation, and a result
of an older one is discarded (its search is told to give up). While a plan is running the
body stands (a new goal: it slows to a stop within its limits) or, replanning while walking,
keeps following its old path only as long as the stretch it needs to stop in is free on the
working map, and brakes otherwise.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from typing import Any, Protocol

import numpy as np

from cambio import messages as m
from cambio.kinematics.body import BodyState
from cambio.messages.navigation import GoalKind, NavigationPhase

from .avoidance import Sight
from .body import WalkLimits, body_intersects, wrap
from .follower import Follower, Tolerance
from .footprint import VERTICAL_PLANE_MAX_NZ, Footprint, Point, footprint, footprints
from .grid import DEFAULT_RESOLUTION_M, Bounds, OccupancyGrid, scene_bounds
from .planner import Plan, nearest_free, plan

SEEN = "an obstacle seen by the body camera"
OBJECT_DISTANCE_STEP_M = 0.1
OBJECT_DISTANCE_EXTRA_M = 1.5  # how much further than asked a stand-off point may be
OBJECT_DIRECTIONS = 36
BRAKE_CHECK_MARGIN_M = 0.1
"""Beyond its stopping distance, how much of the old path must be free for a body to keep
walking it while a replan runs: a period of up to 0.05 s at up to 1.4 m/s, and some."""


class Executor(Protocol):
    """Where plans run: ``concurrent.futures.ThreadPoolExecutor`` or :class:`Immediate`."""

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Future: ...


class Immediate:
    """An executor that runs each job at once, in the caller (pure use, simulated clocks)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any) -> Future:
        out: Future = Future()
        try:
            out.set_result(fn(*args))
        except Exception as exc:  # delivered to whoever reads the result, as an executor does
            out.set_exception(exc)
        return out


@dataclasses.dataclass
class _Job:
    """A plan in flight: its ``generation``, the ``future`` of its :class:`Plan`, the flag that
    tells its search to give up, the final yaw, the map version it was planned on and, for a
    replan, why (None: a goal's first plan)."""

    generation: int
    future: Future
    abort: threading.Event
    yaw: float | None
    map_version: int
    why: str | None


@dataclasses.dataclass(frozen=True)
class NavConfig:
    """The body's ``radius`` and the ``clearance`` it keeps beyond it (m), the map's
    ``resolution`` (m), the default stand-off from an object's surface (m), the walking
    limits, and how long without progress counts as blocked (s)."""

    radius: float = 0.25
    clearance: float = 0.05
    resolution: float = DEFAULT_RESOLUTION_M
    object_distance: float = 0.5
    limits: WalkLimits = WalkLimits()
    stall_s: float = 5.0
    tolerance: Tolerance = Tolerance()


def floor_extents(objects: Sequence[m.SceneObject]) -> list[Bounds]:
    """The (x, y) extents of the floor-like planes below the neck pivot (z < 0)."""
    out = []
    for obj in objects:
        if obj.shape != "plane" or len(obj.size) != 2 or len(obj.pose) != 16:
            continue
        pose = obj.pose_matrix()
        if abs(pose[2, 2]) <= VERTICAL_PLANE_MAX_NZ or pose[2, 3] >= 0.0:
            continue
        hx, hy = obj.size[0] / 2, obj.size[1] / 2
        corners = np.array([[sx * hx, sy * hy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        xy = (corners @ pose[:3, :3].T + pose[:3, 3])[:, :2]
        out.append(Bounds(*xy.min(axis=0), *xy.max(axis=0)))
    return out


def floor_height(objects: Sequence[m.SceneObject]) -> float:
    """The height (m) of the highest floor-like plane below the neck pivot (-inf: none)."""
    heights = [o.pose_matrix()[2, 3] for o in objects
               if o.shape == "plane" and len(o.pose) == 16 and o.pose_matrix()[2, 3] < 0.0
               and abs(o.pose_matrix()[2, 2]) > VERTICAL_PLANE_MAX_NZ]
    return max(heights, default=-math.inf)


class Navigator:
    """See the module docstring."""

    def __init__(self, config: NavConfig = NavConfig(), executor: Executor | None = None):
        self.config = config
        self.executor: Executor = Immediate() if executor is None else executor
        self.generation = 0  # of the plan asked for last
        self._job: _Job | None = None
        self._map_version = 0  # counts changes to the working map
        self.objects: dict[str, m.SceneObject] = {}
        self.footprints: list[Footprint] = []  # every object's, mapped or not
        self.map = OccupancyGrid(Bounds(0.0, 0.0, 1.0, 1.0), [], 0.0)  # the global map
        self.work = self.map  # the global map plus what was seen
        self.has_map = False  # until set_scene
        self.floor_z = -math.inf
        self.goal: m.NavigationGoal | None = None
        self.goal_point: list[float] | None = None
        self.follower: Follower | None = None
        self.phase = NavigationPhase.IDLE.value
        self.reason = "no goal yet"
        self._progress = (math.inf, 0.0)  # best distance left, when it was reached

    # --- the world ----------------------------------------------------------------------

    def set_scene(self, objects: Sequence[m.SceneObject], start: Point) -> None:
        """Build the map from a scene's objects (a new scene: what was seen is forgotten);
        ValueError naming an unusable object."""
        c = self.config
        self.objects = {o.name: o for o in objects}
        self.footprints = footprints(objects)
        mapped = [f for f in self.footprints if f.mapped]
        bounds = scene_bounds(mapped, floor_extents(objects), start)
        self.map = OccupancyGrid(bounds, mapped, c.radius + c.clearance, c.resolution)
        self.work = self.map.copy()
        self._map_version += 1
        self.has_map = True
        self.floor_z = floor_height(objects)

    @property
    def active(self) -> bool:
        """Whether a goal is in progress: walking, or its plan running."""
        return self.follower is not None or self._job is not None

    @property
    def planning(self) -> bool:
        """Whether a plan is running."""
        return self._job is not None

    def observe(self, sight: Sight, id_names: dict[int, str], s: BodyState, now: float
                ) -> list[m.NavigationState]:
        """Put what a depth image shows onto the working map; replan when it crosses the
        path. The states to publish."""
        if not self.has_map or len(sight.points) == 0:
            return []
        added = []
        for ident in np.unique(sight.ids):
            name = id_names.get(int(ident))
            label = f"{name!r} ({SEEN})" if name else SEEN
            if self.work.block_points(sight.points[sight.ids == ident], label):
                added.append(label)
        if added:
            self._map_version += 1
        if (not added or self.follower is None or self._job is not None
                or self._path_free(self.follower.path[self.follower.leg + 1:], s)):
            return []  # a running plan's result is checked against this map when it comes
        return self.replan(s, now, f"{', '.join(added)} in the way: planning around it")

    def _path_free(self, rest: np.ndarray | Sequence, s: BodyState) -> bool:
        """Whether the legs from the body through the waypoints ``rest`` are free."""
        legs = [s.position.tolist(), *np.asarray(rest, dtype=float).reshape(-1, 2).tolist()]
        return all(self.work.segment_free(a, b) for a, b in zip(legs, legs[1:], strict=False))

    def _clear_ahead(self, f: Follower, s: BodyState) -> bool:
        """Whether the old path is free for as far as the body needs to stop on it (its
        stopping distance at full braking plus :data:`BRAKE_CHECK_MARGIN_M`)."""
        need = s.forward_speed ** 2 / (2.0 * self.config.limits.max_accel) + BRAKE_CHECK_MARGIN_M
        a = s.position
        for b in f.path[f.leg + 1:]:
            length = float(np.linalg.norm(b - a))
            if length >= need:
                return self.work.segment_free(a, a + (b - a) * (need / length))
            if not self.work.segment_free(a, b):
                return False
            a, need = b, need - length
        return True

    # --- goals --------------------------------------------------------------------------

    def set_goal(self, goal: m.NavigationGoal, s: BodyState, now: float
                 ) -> list[m.NavigationState]:
        """Start walking to ``goal``; the states to publish (a goal in progress that this one
        replaces ends ``blocked``, preempted). The goal in progress sent again (its id: a
        sender that heard nothing of it for a while sends it again) goes on as it was, its
        state published again."""
        out = []
        walking = self.goal is not None and self.phase not in m.FINAL_NAVIGATION_PHASES
        if walking and goal.goal_id and self.goal is not None \
                and goal.goal_id == self.goal.goal_id:
            return [self._state(NavigationPhase(self.phase), self.reason, s, record=False)]
        if walking:
            out.append(self._state(NavigationPhase.BLOCKED, f"preempted by goal {goal.goal_id}"))
        self._supersede()
        self.goal, self.goal_point, self.follower = goal, None, None
        if goal.kind == GoalKind.STOP:
            self.goal = None
            self.phase, self.reason = NavigationPhase.IDLE.value, "stopped on request"
            return [*out, m.NavigationState(phase=self.phase, goal_id=goal.goal_id,
                                            reason=self.reason)]
        target, problem = self._resolve(goal, s)
        if problem:
            return [*out, self._state(NavigationPhase.NO_PATH, problem)]
        self.goal_point = [float(target[0]), float(target[1])]
        out.append(self._state(NavigationPhase.PLANNING, f"planning a path to "
                                                         f"{_xy(self.goal_point)}"))
        return out + self._submit(s, now, target[2], None)

    def _resolve(self, goal: m.NavigationGoal, s: BodyState
                 ) -> tuple[tuple[float, float, float | None], str]:
        """(x, y, yaw or None) to walk to, or a reason why there is none."""
        if not self.has_map:
            return (0.0, 0.0, None), "no map yet: /env/scene has not arrived"
        if goal.kind == GoalKind.POINT:
            return self._point_goal(goal)
        if goal.kind == GoalKind.OBJECT:
            return self._object_goal(goal, s)
        return (0.0, 0.0, None), (f"unknown goal kind {goal.kind!r} (expected one of "
                                  f"{[k.value for k in GoalKind]})")

    def _point_goal(self, goal: m.NavigationGoal) -> tuple[tuple, str]:
        p = goal.point
        if p is None or len(p) != 2 or any(isinstance(v, bool) for v in p):
            return (0.0, 0.0, None), f"goal point must be [x, y] (m), got {p!r}"
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in p):
            return (0.0, 0.0, None), f"goal point {list(p)} is not finite"
        if goal.yaw is not None and not (isinstance(goal.yaw, int | float)
                                         and math.isfinite(goal.yaw)):
            return (0.0, 0.0, None), f"goal yaw {goal.yaw!r} is not a finite angle (rad)"
        x, y = float(p[0]), float(p[1])
        if not self.work.bounds.contains(x, y):
            return (0.0, 0.0, None), (f"goal ({x:.4g}, {y:.4g}) is outside the map "
                                      f"({self.work.bounds})")
        inside = body_intersects((x, y), self.config.radius, self.footprints)
        if inside is not None:
            return (0.0, 0.0, None), (f"goal ({x:.2f}, {y:.2f}) is inside {inside.name!r}: a "
                                      f"body of radius {self.config.radius} m there would "
                                      "overlap it")
        return (x, y, None if goal.yaw is None else wrap(float(goal.yaw))), ""

    def _object_goal(self, goal: m.NavigationGoal, s: BodyState) -> tuple[tuple, str]:
        obj = self.objects.get(goal.object)
        if obj is None:
            return (0.0, 0.0, None), (f"no object named {goal.object!r} in the scene (it has: "
                                      f"{', '.join(self.objects) or 'nothing'})")
        fp = footprint(obj)
        if fp is None:
            return (0.0, 0.0, None), (f"{goal.object!r} is a floor-like plane: there is "
                                      "nothing to walk up to")
        if not (math.isfinite(goal.distance) and 0.0 <= goal.distance <= 100.0):
            return (0.0, 0.0, None), (f"distance {goal.distance!r} m is not a usable stand-off "
                                      "(0 to 100 m; 0: the default)")
        d = goal.distance or self.config.object_distance
        room = self.work.reachable(*self._free_start(s))  # a flood fill: milliseconds
        for extra in np.arange(0.0, OBJECT_DISTANCE_EXTRA_M + 1e-9, OBJECT_DISTANCE_STEP_M):
            for p in standoff_points(fp, d + extra, s.position):
                if self.work.bounds.contains(*p) and room[self.work.cell(*p)]:
                    yaw = math.atan2(fp.center[1] - p[1], fp.center[0] - p[0])
                    return (float(p[0]), float(p[1]), yaw), ""
        return (0.0, 0.0, None), (f"no free place to stand {d:g}–"
                                  f"{d + OBJECT_DISTANCE_EXTRA_M:g} m from {goal.object!r} "
                                  "that a path reaches")

    def _free_start(self, s: BodyState) -> tuple[float, float]:
        """Where the body's paths begin: where it stands or, within its clearance of
        something, the nearest free cell (as the planner does)."""
        cell = self.work.cell(s.x, s.y, clip=True)
        if not self.work.blocked[cell]:
            return s.x, s.y
        escape = nearest_free(self.work, cell)
        return (s.x, s.y) if escape is None else tuple(self.work.center(*escape))

    # --- plans in flight ----------------------------------------------------------------

    def _supersede(self) -> None:
        """Start a new generation: the plan running (if any) gives up, its result unread."""
        self.generation += 1
        if self._job is not None:
            self._job.abort.set()
            self._job = None

    def _submit(self, s: BodyState, now: float, yaw: float | None, why: str | None
                ) -> list[m.NavigationState]:
        """Plan from ``s`` to the goal point on a copy of the working map; the states of its
        outcome when the executor has it at once."""
        assert self.goal_point is not None
        self._supersede()
        abort = threading.Event()
        future = self.executor.submit(plan, self.work.copy(), s.position, self.goal_point,
                                      abort.is_set)
        self._job = _Job(self.generation, future, abort, yaw, self._map_version, why)
        return self._collect(s, now)

    def _collect(self, s: BodyState, now: float) -> list[m.NavigationState]:
        """The outcome of the plan in flight, once it is done (nothing before)."""
        job = self._job
        if job is None or not job.future.done():
            return []
        self._job = None
        if job.generation != self.generation:  # superseded: never acted on
            return []
        try:
            result: Plan = job.future.result()
        except Exception as exc:  # a failing plan ends the goal, never the caller
            result = Plan([], f"planning failed ({type(exc).__name__}: {exc})")
        if job.why is None and not result.found:
            return [self._state(NavigationPhase.NO_PATH, result.reason)]
        if not result.found:
            self.follower = None
            return [self._state(NavigationPhase.BLOCKED, f"{job.why}; {result.reason}", s)]
        if job.map_version != self._map_version and not self._path_free(result.path[1:], s):
            return self._submit(s, now, job.yaw, job.why)  # planned on a map now outdated
        return self._follow(result, job.yaw, s, now, "walking" if job.why is None
                            else "walking around it")

    def _follow(self, result: Plan, yaw: float | None, s: BodyState, now: float, what: str
                ) -> list[m.NavigationState]:
        self.follower = Follower(result.path, yaw, self.config.limits, self.config.tolerance)
        self._progress = (math.inf, now)
        return [self._state(NavigationPhase.MOVING, f"{what}: {len(result.path) - 1} legs, "
                                                    f"{result.length:.2f} m", s)]

    def replan(self, s: BodyState, now: float, why: str) -> list[m.NavigationState]:
        """Plan the goal in progress again from ``s`` on the working map (``why``: the
        planning state's reason), superseding a plan still running; ``blocked`` when no way
        is left (``no_path`` for a goal whose first plan was still running)."""
        if not self.active or self.goal_point is None:
            return []
        f, job = self.follower, self._job
        again: str | None
        if f is not None:
            yaw, again = f.yaw, why
        else:  # the first plan still running: planned again as a first plan
            assert job is not None
            yaw, again = job.yaw, job.why
        out = [self._state(NavigationPhase.PLANNING, why, s)]
        return out + self._submit(s, now, yaw, again)

    # --- walking ------------------------------------------------------------------------

    def step(self, s: BodyState, now: float, bumped: str | None = None
             ) -> tuple[float, float, list[m.NavigationState]]:
        """(v, w, states): the command for the body in state ``s`` at time ``now`` (s), and
        the states to publish (among them the outcome of a plan that has finished).
        ``bumped``: the object the body stopped against, if any."""
        states = self._collect(s, now)
        v, w, more = self._command(s, now, bumped)
        return v, w, states + more

    def _command(self, s: BodyState, now: float, bumped: str | None
                 ) -> tuple[float, float, list[m.NavigationState]]:
        f = self.follower
        if f is None:  # standing, or a first plan running: (0, 0) stops a moving body
            return 0.0, 0.0, []
        if bumped is not None:
            self.follower = None
            self._supersede()
            return 0.0, 0.0, [self._state(NavigationPhase.BLOCKED, f"stopped against "
                                                                   f"{bumped!r}", s)]
        if self._job is not None:  # replanning: the old path while the way to stop is free
            v, w = f.command(s)
            return (v if self._clear_ahead(f, s) else 0.0), w, []
        if f.done(s):
            self.follower = None
            err = float(np.linalg.norm(f.goal - s.position))
            yaw = "" if f.yaw is None else f", {math.degrees(abs(wrap(f.yaw - s.yaw))):.2f}° off"
            return 0.0, 0.0, [self._state(NavigationPhase.ARRIVED, f"arrived {err:.3f} m from "
                                                                   f"the goal{yaw}", s)]
        left = f.remaining(s)
        best, since = self._progress
        if left < best - 0.05 or f.at_goal:
            self._progress = (min(left, best), now)
        elif now - since > self.config.stall_s:
            self.follower = None
            return 0.0, 0.0, [self._state(NavigationPhase.BLOCKED, f"no progress for "
                                                                   f"{self.config.stall_s:g} s", s)]
        v, w = f.command(s)
        return v, w, []

    def abandon(self, reason: str) -> m.NavigationState:
        """Stop following the goal in progress: it ends ``blocked`` with ``reason``."""
        self.follower = None
        self._supersede()
        return self._state(NavigationPhase.BLOCKED, reason)

    def close(self) -> None:
        """Give up the plan running, if any (its result is never read)."""
        self._supersede()

    # --- states -------------------------------------------------------------------------

    def current(self, s: BodyState) -> m.NavigationState:
        """The state now (as published periodically while walking)."""
        return self._state(NavigationPhase(self.phase), self.reason, s, record=False)

    def _state(self, phase: NavigationPhase, reason: str, s: BodyState | None = None,
               record: bool = True) -> m.NavigationState:
        if record:
            self.phase, self.reason = phase.value, reason
        f = self.follower
        path = [] if f is None else f.path[f.leg:].tolist()
        if f is not None and s is not None:
            path[0] = s.position.tolist()
        return m.NavigationState(
            phase=phase.value, goal_id=0 if self.goal is None else self.goal.goal_id,
            reason=reason, goal=self.goal_point, path=path,
            distance_left=0.0 if f is None or s is None else f.remaining(s))


def standoff_points(fp: Footprint, distance: float, near: Point) -> list[np.ndarray]:
    """Points ``distance`` m from footprint ``fp`` in :data:`OBJECT_DIRECTIONS` directions
    about its centre, nearest to ``near`` first."""
    angles = np.linspace(0.0, 2.0 * math.pi, OBJECT_DIRECTIONS, endpoint=False)
    u = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    lo = np.zeros(len(angles))
    hi = np.full(len(angles), distance + fp.radius + (
        0.0 if fp.polygon is None else float(np.max(np.linalg.norm(fp.polygon - fp.center,
                                                                   axis=1)))) + 1.0)
    for _ in range(40):  # bisection on the (monotone) distance along each ray
        mid = (lo + hi) / 2
        inside = fp.distance(fp.center + mid[:, None] * u) < distance
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    pts = fp.center + hi[:, None] * u
    order = np.argsort(np.linalg.norm(pts - np.asarray(near, dtype=float), axis=1))
    return [pts[i] for i in order]


def _xy(p: Point) -> str:
    return f"({p[0]:.2f}, {p[1]:.2f})"
