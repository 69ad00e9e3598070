"""The gaze controller as a pure library: targets in, joint goals and gaze state out.

``Controller.set_target(point)`` validates a target and plans the movement with the chosen
coordination policy; ``Controller.tick(dt, position, velocity)`` advances the controller's
clock by ``dt`` s, takes the measured joints (rad, rad/s, :data:`JOINT_NAMES` order) and
returns the goals to command and the gaze state. No processes, sockets or clocks of its own,
so it runs the same under the control node, a benchmark or a test.

The dominant-eye rule (thesis §5.5.3) runs on every tick in which the eyes pan while converged:
the eye on the side the gaze is moving toward is dominant, and of the two eyes the one whose
advance would open the angle between the axes (turning away from its partner) may not get ahead
of where its partner will be, so the vergence never drops below half the smaller of its values
at the start and the goal of the move. Both eyes thus stay converged whatever lag the motors
have.

The body (gaze while walking): each tick may carry the body's state at the tick's time
(:class:`~cambio.kinematics.body.BodyState`, world frame). With ``compensate`` the controller
plans and solves from the body extrapolated, at its velocity, to the next tick (one control
period on), the way the vestibulo-ocular reflex uses head velocity: the planned eye goals get the
counter-rotation the body's motion since planning calls for, and once fixated the eyes hold
the point exactly from the predicted neck and body. When the point is about to leave the
eyes' range (judged where the body will be when a neck move would end), the neck turns by the
policy's rule (:meth:`~cambio.control.policy.Policy.walking_neck`) while the eyes keep
counter-rotating; when no pose within the limits holds it, the phase is ``unreachable``. Without
``compensate`` the head keeps the joint goals planned for the body where it was when the target
came (a head that ignores its body's motion); the gaze state's errors are then measured from
the real body all the same.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from cambio.kinematics import (
    JOINT_NAMES,
    HeadDescription,
    eye_errors,
    eyes_within_limits,
    gaze_angles,
)
from cambio.kinematics.body import AT_ORIGIN, BodyState, extrapolate
from cambio.kinematics.inverse import (
    LEFT_PAN,
    NECK_PAN,
    NECK_TILT,
    RIGHT_PAN,
    axis_errors,
    closest_midpoint,
    eye_axes,
)
from cambio.messages import Phase

from .policy import (
    EYE_JOINTS,
    NECK_JOINTS,
    EyeTrack,
    Plan,
    Policy,
    Stage,
    Track,
    clamp_eyes,
    make_policy,
    neck_track,
    thesis_neck,
    try_solve,
)
from .targets import Rejection, as_point, planning_point
from .timing import MIN_JERK_PEAK_VELOCITY, TimingConfig

EVENTS = ("saccade_onset", "saccade_done", "motion_done")


@dataclasses.dataclass
class GazeStatus:
    """The controller's state after a tick (the content of a ``/gaze/state`` message).

    phase: idle, saccade, fixating, fixated, unreachable or invalid. fixation: midpoint of the
    shortest segment between the measured optical axes (m, world) or None. target (m, world).
    eye_error: per eye, angle (rad) between its measured axis and the target. vergence,
    version, tilt (rad) of the measured eyes. events: those of :data:`EVENTS` that happened in
    this tick, in order. moved: names of the joints the current plan moves.
    """

    phase: str
    request_id: int = 0
    reason: str = ""
    fixation: np.ndarray | None = None
    target: np.ndarray | None = None
    eye_error: dict[str, float] = dataclasses.field(default_factory=dict)
    vergence: float = 0.0
    version: float = 0.0
    tilt: float = 0.0
    events: list[str] = dataclasses.field(default_factory=list)
    moved: tuple[str, ...] = ()


@dataclasses.dataclass
class TickOutput:
    goals: np.ndarray
    status: GazeStatus


@dataclasses.dataclass
class _Motion:
    """A plan being executed."""

    plan: Plan
    tries: int = 1
    stage: int = 0
    stage_t0: float = 0.0
    stage_start: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(5))
    vergence_floor: float | None = None
    started: set = dataclasses.field(default_factory=set)
    finished: set = dataclasses.field(default_factory=set)
    plan_end: float = 0.0  # when the last stage ended (s; set then)
    waiting: bool = False  # set between ticks: its clock starts at the tick that takes it
    base: np.ndarray | None = None  # world_T_base the plan was made for


@dataclasses.dataclass
class _Tracking:
    """A fixated point held while the body moves: the neck's goal [pan, tilt] (rad) and, while
    it turns by the policy's rule, that move (started at ``t0`` from ``start``)."""

    neck: np.ndarray
    move: Track | None = None
    start: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(5))
    t0: float = 0.0
    settled: bool = True  # False until the eyes first reach the point (then motion_done)


class Controller:
    """Gaze controller for one head (see the module doc).

    head: the head description. policy: ``thesis``, ``human`` or a :class:`Policy`.
    timing: movement timing and thresholds. base: world_T_base of the head (4×4) or None for
    the identity, until a tick brings the body's state. initial: the joint vector the head
    starts at (rad), held until a target comes. compensate: hold the gaze against the body's
    motion (module doc). period_s: the tick period (s) the body is extrapolated by (None: the
    measured ticks' running mean).
    """

    def __init__(self, head: HeadDescription, policy: str | Policy = "thesis",
                 timing: TimingConfig | None = None, base: np.ndarray | None = None,
                 initial: Sequence[float] | np.ndarray | None = None, compensate: bool = True,
                 period_s: float | None = None):
        self.head = head
        self.policy = make_policy(policy) if isinstance(policy, str) else policy
        self.timing = timing or TimingConfig()
        self.compensate = compensate
        self.base = base       # world_T_base planned and solved for (the body ahead)
        self.body_base = base  # world_T_base at the tick's time (what the joints are measured in)
        self.body = AT_ORIGIN
        if period_s is not None and not (math.isfinite(period_s) and period_s > 0):
            raise ValueError(f"period_s must be a positive number of seconds, got {period_s}")
        self._nominal_period = period_s
        self._period = period_s or self.timing.lookahead_s  # the tick period (s)
        self._tracking: _Tracking | None = None
        self.t = 0.0
        self._last_tick = 0.0  # the previous tick's time (s)
        self.command = np.zeros(5) if initial is None else np.array(initial, dtype=float)
        self.target: np.ndarray | None = None  # as asked (m, world)
        self._aim: np.ndarray | None = None    # as planned for (targets.planning_point)
        self._geometry_key: tuple[bytes, bytes | None, bytes | None] | None = None
        self._geometry: tuple[np.ndarray | None, dict[str, float]] = (None, {})
        self.request_id = 0
        self.phase = Phase.IDLE
        self.reason = ""
        self.moved: tuple[str, ...] = ()
        self.plans = 0  # plans made for the current target: 1, plus one per retry
        self._motion: _Motion | None = None
        # after a VOR plan is done: (neck goal, until when) the eyes follow the measured neck
        self._holding: tuple[np.ndarray, float] | None = None
        self._events: list[str] = []

    # ---- targets ---------------------------------------------------------------------------

    def set_target(self, point: Sequence[float] | np.ndarray, request_id: int = 0
                   ) -> Rejection | None:
        """Aim at ``point`` (m, world), interrupting any movement in progress. Returns the
        Rejection (and holds still) when the target is refused, else None."""
        self.request_id = request_id
        asked = as_point(point)
        if isinstance(asked, Rejection):
            return self._reject(asked, None)
        if not self.compensate:
            self.base = self.body_base  # planned from where the body is, then held
        checked = planning_point(asked, self.base)
        plan = self.policy.plan(self.head, checked, self.command.copy(), self.timing, self.base)
        if isinstance(plan, Rejection):
            return self._reject(plan, asked, checked)
        self.target, self._aim = asked, checked
        self.reason = ""
        self.plans = 1
        self.moved = plan.moved
        self._start(_Motion(plan, waiting=True))
        return None

    def stop(self, phase: str, reason: str) -> None:
        """Abandon the current movement and hold the last command, reporting ``phase``."""
        self._motion = None
        self._holding = None
        self._tracking = None
        self.phase, self.reason = phase, reason

    def _reject(self, rejection: Rejection, point: np.ndarray | None,
                aim: np.ndarray | None = None) -> Rejection:
        self.target, self._aim = point, aim
        self.plans = 0
        self.moved = ()
        self.stop(rejection.phase, rejection.reason)
        return rejection

    def _start(self, motion: _Motion) -> None:
        motion.base = self.base
        self._motion = motion
        self._holding = None
        self._tracking = None
        self.phase = Phase.FIXATING
        motion.vergence_floor = self._vergence_floor(motion.plan, self.command)
        self._begin_stage(motion, self.command)

    @staticmethod
    def _vergence_floor(plan: Plan, start: np.ndarray) -> float | None:
        """Half the smallest vergence the movement passes through (rad), when the eyes start
        converged; None when they do not (nothing to keep yet)."""
        poses = [start, plan.goal] + [t.goal for s in plan.stages for t in s.tracks]
        vergences = [q[RIGHT_PAN] - q[LEFT_PAN] for q in poses]
        return 0.5 * min(vergences) if min(vergences) > 0 else None

    def _begin_stage(self, motion: _Motion, start: np.ndarray, t0: float | None = None) -> None:
        motion.stage_t0 = self.t if t0 is None else t0
        motion.stage_start = start.copy()
        motion.started, motion.finished = set(), set()
        if motion.stage >= len(motion.plan.stages):
            motion.plan_end = self.t

    # ---- the tick --------------------------------------------------------------------------

    def tick(self, dt: float, position: Sequence[float] | np.ndarray,
             velocity: Sequence[float] | np.ndarray | None = None,
             body: BodyState | None = None) -> TickOutput:
        """Advance by ``dt`` s with the measured joints and, when given, the body's state at
        this tick's time; return the goals and the state."""
        if not dt >= 0:
            raise ValueError(f"tick: dt must be >= 0 s, got {dt}")
        q = np.asarray(position, dtype=float)
        v = np.zeros(5) if velocity is None else np.asarray(velocity, dtype=float)
        self._last_tick = self.t
        self.t += dt
        self._events = []
        if dt > 0 and self._nominal_period is None:
            self._period += 0.2 * (dt - self._period)
        if body is not None:
            self._place_body(body)
        if self._motion is not None:
            if self._motion.waiting:
                self._motion.waiting = False
                self._begin_stage(self._motion, self.command)
            goals = self._advance(self._motion, q, v)
            if np.all(np.isfinite(goals)):
                self.command = goals
            else:  # never expected: hold still rather than command it
                self.stop(Phase.UNREACHABLE, f"no finite joint goals toward the target "
                                         f"({np.round(goals, 4).tolist()}); holding still")
        elif self._tracking_wanted() and self._tracking is not None:
            self._track(self._tracking, q, v)
        elif self._holding is not None:
            self._hold(q, v)
        # the controller owns its goals' limits: what it returns is never past one (the
        # backend's write_goals clamps again, as the guard of every writer)
        self.command = self.head.clamp_joints(self.command)
        return TickOutput(self.command.copy(), self._status(q))

    # ---- the body -------------------------------------------------------------------------

    def _place_body(self, body: BodyState) -> None:
        """The body at this tick: measured-in base now; planned-for base one period ahead."""
        self.body = body
        self.body_base = None if body == AT_ORIGIN else body.base
        if self.compensate:
            ahead = extrapolate(body, self._period)
            self.base = None if ahead == AT_ORIGIN else ahead.base

    @property
    def _walking(self) -> bool:
        return self.compensate and self.body.moving

    def _body_correction(self, motion: _Motion, goals: np.ndarray) -> None:
        """Add to the planned eye goals the counter-rotation the body's motion since planning
        calls for, at the plan's final neck pose."""
        if not self.compensate or motion.base is self.base:
            return
        neck = motion.plan.goal[list(NECK_JOINTS)]
        now = try_solve(self.head, self._aimed(), neck[0], neck[1], self.base)
        then = try_solve(self.head, self._aimed(), neck[0], neck[1], motion.base)
        if now is not None and then is not None:
            goals[list(EYE_JOINTS)] += (now.joints(*neck) - then.joints(*neck))[list(EYE_JOINTS)]

    def _tracking_wanted(self) -> bool:
        """Whether to hold the fixated point from the moving body this tick (starting to when
        the body moves under a fixation; never with compensation off)."""
        if not self.compensate:
            self._tracking = None
            return False
        if self._tracking is None and self._walking and self.phase == Phase.FIXATED \
                and self._aim is not None:
            self._holding = None
            self._tracking = _Tracking(self.command[list(NECK_JOINTS)].copy())
        return self._tracking is not None

    def _track(self, tr: _Tracking, q: np.ndarray, v: np.ndarray) -> None:
        """Hold the fixated point from the body one period ahead (``tr``: the tracking under
        way): the neck on its goal or turning by the policy's rule, the eyes on the point from
        the neck expected then."""
        h = self._period
        if tr.move is None or self.t >= tr.t0 + tr.move.end:
            tr.move = None
            self._turn_neck(tr)
        neck_goal = tr.neck.copy()
        if tr.move is not None:
            sampled = tr.start.copy()
            tr.move.sample(tr.start, self.t + h - tr.t0, sampled)
            neck_goal = sampled[list(NECK_JOINTS)]
        neck = self._neck_ahead(q, v, h)
        sol = try_solve(self.head, self._aimed(), neck[0], neck[1], self.base)
        if sol is None:
            return
        if not eyes_within_limits(self.head, sol, math.radians(self.timing.eye_done_deg)):
            held = thesis_neck(self.head, self._aimed(), neck[0], neck[1], self.timing, self.base)
            if isinstance(held, Rejection):
                self.stop(Phase.UNREACHABLE, f"while the body moves: {held.reason}")
                return
            if tr.move is None:
                self._start_neck_turn(tr, held[list(NECK_JOINTS)])
        self.command[list(NECK_JOINTS)] = neck_goal
        self.command[list(EYE_JOINTS)] = clamp_eyes(self.head, sol).joints(0.0, 0.0)[
            list(EYE_JOINTS)]
        if not tr.settled:
            errors = self._eye_geometry(q)[1]
            if max(errors.values()) <= math.radians(self.timing.eye_done_deg):
                tr.settled = True
                self.phase = Phase.FIXATED
                self._events.append("motion_done")
            else:
                self.phase = Phase.FIXATING

    def _neck_ahead(self, q: np.ndarray, v: np.ndarray, h: float) -> np.ndarray:
        """Where the neck will be ``h`` s on, at its measured velocity."""
        idx = list(NECK_JOINTS)
        lower, upper = self.head.joint_bounds()
        return np.minimum(np.maximum(q[idx] + v[idx] * h, lower[:2]), upper[:2])

    def _turn_neck(self, tr: _Tracking) -> None:
        """The policy's rule, judged where the body will be when a neck move would end."""
        horizon = self.timing.neck_base_s + self._period
        future = extrapolate(self.body, horizon).base
        turn = self.policy.walking_neck(self.head, self._aimed(), tr.neck, self.timing, future)
        if isinstance(turn, np.ndarray):
            self._start_neck_turn(tr, turn, gentle=tr.settled)

    def _start_neck_turn(self, tr: _Tracking, neck: np.ndarray, gentle: bool = False) -> None:
        """A neck turn toward ``neck``, with the policy's timing; ``gentle`` (the eyes hold
        the point): slowed so that its peak speed stays near what following the point takes
        (at least a pursuit's), since a turn much faster than the point moves makes the gaze
        depend on each period's timing, which the eyes' counter-rotation samples."""
        start = self.command.copy()
        goal = start.copy()
        goal[list(NECK_JOINTS)] = self.head.clamp_joints(np.r_[neck, goal[2:]])[:2]
        move = neck_track(self.head, self.timing, NECK_JOINTS, start, goal)
        if gentle:
            amplitude = float(np.hypot(*(goal[list(NECK_JOINTS)] - start[list(NECK_JOINTS)])))
            speed = max(math.radians(self.timing.pursuit_velocity_deg_s),
                        2.0 * self._sweep_rate())
            move = dataclasses.replace(move, duration=max(
                move.duration, MIN_JERK_PEAK_VELOCITY * amplitude / speed))
        tr.move = move
        tr.start, tr.t0, tr.neck = start, self.t, goal[list(NECK_JOINTS)]

    def _sweep_rate(self) -> float:
        """How fast (rad/s) the point's bearing turns as seen from the moving body."""
        b = self.body
        r = self._aimed()[:2] - (b.x, b.y)
        distance2 = float(r @ r)
        if distance2 <= 0.0:
            return abs(b.yaw_rate)
        return abs(b.vx * r[1] - b.vy * r[0]) / distance2 + abs(b.yaw_rate)

    def _advance(self, motion: _Motion, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        stages = motion.plan.stages
        while motion.stage < len(stages):
            stage = stages[motion.stage]
            goals = self._stage_goals(motion, stage, q, v)
            if not self._stage_done(motion, stage, q, goals):
                return goals
            self._finish_tracks(motion, stage, range(len(stage.tracks)))
            motion.stage += 1
            # the next stage starts when this one ended, not at the tick that noticed it: the
            # same movement at every rate (a stage that ended late starts from the last tick)
            self._begin_stage(motion, goals, max(motion.stage_t0 + stage.end, self._last_tick))
        return self._settle(motion, q, v)

    def _stage_goals(self, motion: _Motion, stage: Stage, q: np.ndarray, v: np.ndarray
                     ) -> np.ndarray:
        tau = self.t + self.timing.lookahead_s - motion.stage_t0
        goals = motion.stage_start.copy()
        eyes_free = False
        for i, track in enumerate(stage.tracks):
            track.sample(motion.stage_start, tau, goals)
            if track.kind == "saccade" and tau >= track.delay and i not in motion.started:
                motion.started.add(i)
                self._events.append("saccade_onset")
            if stage.vor and track.kind != "neck" and tau >= track.end:
                eyes_free = True
        if stage.vor:
            neck_now = self._neck_sensed(q, v)
            for track in stage.tracks:
                if isinstance(track, EyeTrack):
                    track.counter_rotate(motion.stage_start, tau, neck_now, goals)
        self._body_correction(motion, goals)
        self.phase = Phase.SACCADE if any(
            t.kind == "saccade" and i in motion.started and i not in motion.finished
            for i, t in enumerate(stage.tracks)) else Phase.FIXATING
        if eyes_free:
            goals[list(EYE_JOINTS)] = self._vor(q, v)[list(EYE_JOINTS)]
        self._guard_vergence(motion, goals, q, v)
        self._check_saccades(motion, stage, q, goals)
        return goals

    def _neck_sensed(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The neck pose [pan, tilt] (rad) expected one lookahead ahead of the measured one."""
        neck = q[[NECK_PAN, NECK_TILT]] + v[[NECK_PAN, NECK_TILT]] * self.timing.lookahead_s
        lower, upper = self.head.joint_bounds()
        return np.minimum(np.maximum(neck, lower[:2]), upper[:2])

    def _vor(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Eye goals that keep the target fixated from the neck pose expected one lookahead
        ahead of the measured one (counter-rotation to the neck's motion)."""
        neck = self._neck_sensed(q, v)
        sol = try_solve(self.head, self._aimed(), neck[0], neck[1], self.base)
        if sol is None:
            return self.command.copy()
        return clamp_eyes(self.head, sol).joints(neck[0], neck[1])

    def _guard_vergence(self, motion: _Motion, goals: np.ndarray, q: np.ndarray,
                        v: np.ndarray) -> None:
        """The dominant-eye rule (module doc): an eye's goal may not open the vergence past
        the floor against the farthest its partner may still go: where the partner was last
        commanded (commands in flight still arrive), or where its momentum carries it within
        the lookahead plus its braking distance."""
        floor = motion.vergence_floor
        if floor is None:
            return
        h = self.timing.lookahead_s
        lowest_r = min(self.command[RIGHT_PAN], self._reach(q, v, RIGHT_PAN, h, -1.0))
        highest_l = max(self.command[LEFT_PAN], self._reach(q, v, LEFT_PAN, h, 1.0))
        cap_l = lowest_r - floor
        if goals[LEFT_PAN] > cap_l:
            goals[LEFT_PAN] = max(cap_l, min(goals[LEFT_PAN], q[LEFT_PAN]))
        cap_r = highest_l + floor
        if goals[RIGHT_PAN] < cap_r:
            goals[RIGHT_PAN] = min(cap_r, max(goals[RIGHT_PAN], q[RIGHT_PAN]))

    def _reach(self, q: np.ndarray, v: np.ndarray, j: int, h: float, direction: float) -> float:
        """How far joint ``j`` may get in ``direction`` (±1) on its present velocity."""
        speed = max(0.0, direction * v[j])
        brake = speed * speed / (2.0 * self.head.limits[JOINT_NAMES[j]].max_acceleration)
        return q[j] + v[j] * h + direction * brake

    @property
    def _done(self) -> np.ndarray:
        """Motion-done thresholds per joint (rad)."""
        return self.timing.done_rad()

    def _within(self, q: np.ndarray, goals: np.ndarray, joints: Sequence[int]) -> bool:
        idx = list(joints)
        return bool(np.all(np.abs(q[idx] - goals[idx]) <= self._done[idx]))

    def _check_saccades(self, motion: _Motion, stage: Stage, q: np.ndarray,
                        goals: np.ndarray) -> None:
        elapsed = self.t - motion.stage_t0
        done = [i for i, t in enumerate(stage.tracks)
                if t.kind != "neck" and i not in motion.finished and elapsed >= t.end
                and self._within(q, goals, t.joints)]
        self._finish_tracks(motion, stage, done)

    def _finish_tracks(self, motion: _Motion, stage: Stage, indices) -> None:
        for i in indices:
            if i in motion.finished:
                continue
            motion.finished.add(i)
            if stage.tracks[i].kind == "saccade" and i in motion.started:
                self._events.append("saccade_done")

    def _stage_done(self, motion: _Motion, stage: Stage, q: np.ndarray, goals: np.ndarray
                    ) -> bool:
        elapsed = self.t - motion.stage_t0
        if elapsed < stage.end:
            return False
        if self._walking or elapsed >= stage.end + self.timing.settle_timeout_s:
            return True  # walking, the point is chased from the body, not the stage's goals
        return self._within(q, goals, stage.joints)

    def _settle(self, motion: _Motion, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self._walking:  # the plan is run: the point is held from the moving body from now
            self._motion = None
            self._tracking = _Tracking(motion.plan.goal[list(NECK_JOINTS)].copy(), settled=False)
            self._track(self._tracking, q, v)
            return self.command.copy()
        goals = motion.plan.goal.copy()
        self._body_correction(motion, goals)
        if any(s.vor for s in motion.plan.stages):
            # the eyes counter-rotate to the measured neck; the neck holds its planned goal
            goals[list(EYE_JOINTS)] = self._vor(q, v)[list(EYE_JOINTS)]
        self._guard_vergence(motion, goals, q, v)
        measured_in = self.body_base if self.compensate else self.base
        errors = eye_errors(self.head, q, self._aimed(), measured_in)
        tolerance = math.radians(self.timing.eye_done_deg)
        if self._within(q, goals, range(5)) and max(errors.values()) <= tolerance:
            self._motion = None
            if any(s.vor for s in motion.plan.stages):
                self._holding = (motion.plan.goal[:2].copy(),
                                 self.t + self.timing.settle_timeout_s)
            self.phase = Phase.FIXATED
            self._events.append("motion_done")
            return goals
        self.phase = Phase.FIXATING
        if self.t - motion.plan_end < self.timing.settle_timeout_s:
            return goals
        return self._retry(motion, q, errors)

    def _hold(self, q: np.ndarray, v: np.ndarray) -> None:
        """The neck may still be finishing its last fraction of a degree when the motion is
        done: the eyes go on counter-rotating until it is on its goal (a quarter of the eye
        threshold) or for ``settle_timeout_s``, so they rest on the target at any rate, and
        do not chase servo noise afterwards."""
        neck_goal, until = self._holding
        self.command[list(EYE_JOINTS)] = self._vor(q, v)[list(EYE_JOINTS)]
        arrived = np.all(np.abs(q[:2] - neck_goal) <= 0.25 * math.radians(self.timing.eye_done_deg))
        if arrived or self.t >= until:
            self._holding = None

    def _retry(self, motion: _Motion, q: np.ndarray, errors: dict[str, float]) -> np.ndarray:
        """The thesis' loop: plan again from where the head is, a bounded number of times."""
        worst = max(errors, key=lambda eye: errors[eye])
        if motion.tries >= self.timing.max_tries:
            off = [f"{JOINT_NAMES[j]} {math.degrees(q[j] - motion.plan.goal[j]):+.2f}°"
                   for j in range(5) if abs(q[j] - motion.plan.goal[j]) > self._done[j]]
            self.stop(Phase.UNREACHABLE, f"did not settle after {motion.tries} tries: {worst} eye "
                                     f"off by {math.degrees(errors[worst]):.2f}°"
                      + (f"; joints off goal: {', '.join(off)}" if off else ""))
            return self.command
        plan = self.policy.plan(self.head, self._aimed(), q.copy(), self.timing, self.base)
        if isinstance(plan, Rejection):
            self.stop(plan.phase, plan.reason)
            return self.command
        self.command = q.copy()
        self.plans += 1
        again = _Motion(plan, tries=motion.tries + 1)
        self._start(again)
        return self._advance(again, q, np.zeros(5))

    def _aimed(self) -> np.ndarray:
        """The point the movement is planned for (m, world): set while one is under way or
        held."""
        if self._aim is None:
            raise RuntimeError("controller: no target is being pursued")
        return self._aim

    # ---- state -----------------------------------------------------------------------------

    def _eye_geometry(self, q: np.ndarray) -> tuple[np.ndarray | None, dict[str, float]]:
        """Where the eyes at joints ``q`` fixate (m, world; None: nowhere) and, while a point
        is aimed at, each eye's angle off it (rad): computed once while ``q``, the aim and the
        body stay the same (a head at rest, tick after tick)."""
        key = (q.tobytes(), None if self._aim is None else self._aim.tobytes(),
               None if self.body_base is None else self.body_base.tobytes())
        if key != self._geometry_key:
            axes = eye_axes(self.head, q, self.body_base)
            fixation = closest_midpoint(*axes["left"], *axes["right"])
            errors = {} if self._aim is None else axis_errors(axes, self._aim)
            self._geometry_key, self._geometry = key, (fixation, errors)
        return self._geometry

    def _status(self, q: np.ndarray) -> GazeStatus:
        angles = gaze_angles(q)
        fixation, errors = self._eye_geometry(q)
        return GazeStatus(
            phase=self.phase, request_id=self.request_id, reason=self.reason,
            fixation=None if fixation is None else fixation.copy(),
            eye_error=dict(errors),
            target=None if self.target is None else self.target.copy(),
            vergence=angles.vergence, version=angles.version, tilt=angles.tilt,
            events=list(self._events), moved=self.moved)

