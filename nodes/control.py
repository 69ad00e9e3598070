"""The control node (thesis' Controle): fixates both eyes on the target it is given.

Subscribes:
- ``/gaze/target`` (GazeTarget, keep all): the world point to fixate (m, world frame). A new
  target interrupts the movement in progress, from where the goals are.
- ``/body/odometry`` (BodyOdometry, latest only): the body the head rides on (world → body →
  neck → eyes; none yet = the body at the world origin). Each tick takes the body's pose
  extrapolated to the tick's time (:class:`cambio.kinematics.body.BodyTracker`: at most
  ``odometry_extrapolation_s`` past the message's stamp; a refused message is logged and
  ignored). With ``body_compensation`` a fixated world point stays fixated while the body
  moves (gaze while walking, :mod:`cambio.control.controller`); off, the head keeps the goals
  planned for the body where it was when the target came.

Publishes, every control period (``rate_hz``; a state that has not changed less often, at
``joint_state_rate_hz`` and ``gaze_state_rate_hz``, where these are set):
- ``/head/joint_states`` (JointState, version 2): the five joints' positions (rad) and
  velocities (rad/s) as read from the motor backend, and the eyelids' opening (``eyelid``, 1
  open, 0 shut: always 1 unless ``blinks`` is on).
- ``/gaze/state`` (GazeState): phase, the request being served, the fixation point of the
  measured eyes (m), the target (m) and the name of the object it lies on (``object``, copied
  from the GazeTarget being pursued; ``""`` when not known), each eye's angular error (rad),
  vergence, version and eye tilt (rad). A tick in which an event happens (``saccade_onset``, ``saccade_done``,
  ``motion_done``) publishes one state per event, with ``event`` set.

The controller itself is :class:`cambio.control.Controller` (policy ``thesis`` or ``human``);
the motors are the ``sim`` or ``dynamixel`` backend. A refused target is logged and answered
with phase ``invalid`` (not a point: NaN, inf, not 3 numbers, or a coordinate beyond the wire's
bound ``messages.MAX_COORDINATE_M``) or ``unreachable`` (no pose within the joint limits
fixates it: the reason names the limit and by how much); nothing moves toward it. A planning
or tick error ends the movement as ``unreachable`` with the error, and the node goes on.
``rate_hz`` (1–2000 Hz) changes how often the movement is sampled, not the movement. If the
backend reports itself unhealthy the node publishes
phase ``fault`` with the reason and commands nothing more. On shutdown the backend is closed
(torque off). A head description, servo configuration, port or bus the node cannot start with
(unreadable, invalid, a missing servo ID, a wrong model) stops it with exit status 2 and one
log line saying what.

Robustness: a new target for another request while one is in progress answers the old one
with phase ``preempted`` (``preempted by request N``). A control period that raises is
answered with phase ``fault`` and the movement is abandoned (the node carries on with the next
target). When every node that publishes ``/gaze/target`` has been silent (no heartbeat) for
``source_timeout_s``, the movement is held where it is, with phase ``fault``; it resumes
toward the same target when the source is back. With the sim backend a respawned control
node starts from the joints its previous incarnation last read (kept in the registry), so the
head does not jump; the Dynamixel backend reads the servos.

Alive when idle (:mod:`cambio.control.idle`, both off by default): ``idle_gaze`` adds small
saccades away from a fixated point and back while it is held; ``blinks`` adds spontaneous and
gaze-evoked blinks to the published eyelid opening. ``idle_seed`` seeds both (0: a new sequence
at each start).

Timing parameters (main-sequence slope, neck duration, thresholds...) are those of
:class:`cambio.control.TimingConfig`; ``cambio param set`` changes them for the next target.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from cambio import messages as m
from cambio.configuration import ConfigurationError
from cambio.control import (
    Backend,
    Controller,
    ControlLoop,
    GazeStatus,
    HardwareError,
    TimingConfig,
)
from cambio.control.human import HUMAN_DYNAMICS_DOCS, HumanDynamics
from cambio.control.idle import Blinks, IdleGaze
from cambio.control.policy import POLICIES, HumanPolicy, Policy, make_policy
from cambio.hardware import BACKENDS, make_backend
from cambio.kinematics import JOINT_NAMES, HeadDescription
from cambio.kinematics.body import MAX_EXTRAPOLATION_S, BodyState, BodyTracker
from cambio.messages import topics
from cambio.runtime import KeepAll, Latest, Node, Param, ParamError, Pub, Sub
from cambio.runtime.registry import HEARTBEAT_S
from cambio.runtime.repeats import Repeats

_TIMING_DOCS = {
    "saccade_ms_per_deg": "main-sequence slope (ms per degree)",
    "saccade_base_ms": "main-sequence intercept (ms)",
    "saccade_peak_velocity_deg_s": "upper bound on saccade peak velocity (deg/s)",
    "pursuit_threshold_deg": "eye shifts smaller than this are smooth pursuit (deg)",
    "pursuit_velocity_deg_s": "pursuit peak velocity (deg/s)",
    "neck_base_s": "neck move duration at zero amplitude (s)",
    "neck_s_per_deg": "neck move duration per degree of amplitude (s)",
    "neck_done_deg": "neck motion-done threshold (deg)",
    "eye_done_deg": "eye motion-done threshold (deg)",
    "settle_timeout_s": "time allowed to settle after a plan before trying again (s)",
    "max_tries": "plans per target before it is declared unreachable",
    "lookahead_s": "how far ahead of now the goals are sampled (s)",
    "head_threshold_deg": "human policy: gaze shift below which the head stays (deg)",
    "head_slope": "human policy: head share per degree of gaze shift above the threshold",
    "eye_range_fraction": "human policy: the eyes end within this fraction of their range",
}
HUMAN_PREFIX = "human."
HUMAN_PARAMS = tuple(
    Param(HUMAN_PREFIX + f.name, type(f.default), f.default,
          "human policy: " + HUMAN_DYNAMICS_DOCS[f.name] + " (cambio.control.human)",
          min=None if isinstance(f.default, bool) else 0.0)
    for f in dataclasses.fields(HumanDynamics))
TIMING_PARAMS = tuple(
    Param(f.name, int if f.name == "max_tries" else float, f.default, _TIMING_DOCS[f.name],
          min=1 if f.name == "max_tries" else 0.0)
    for f in dataclasses.fields(TimingConfig))


def gaze_messages(status: GazeStatus, obj: str = "") -> list[m.GazeState]:
    """The /gaze/state messages for one tick: one per event, or one without; ``obj``: the
    name of the object the status' target lies on."""
    base = dict(
        phase=status.phase, request_id=status.request_id, reason=status.reason, object=obj,
        fixation=None if status.fixation is None else [float(v) for v in status.fixation],
        target=None if status.target is None else [float(v) for v in status.target],
        eye_error={k: float(v) for k, v in status.eye_error.items()},
        vergence=float(status.vergence), version=float(status.version),
        tilt=float(status.tilt))
    return [m.GazeState(**base, event=e) for e in status.events or [""]]


class ControlNode(Node):
    """Gaze control over a motor backend (see the module doc)."""

    TYPE = "control"
    PUBLISHES = (Pub(topics.JOINT_STATES, m.JointState), Pub(topics.GAZE_STATE, m.GazeState))
    SUBSCRIBES = (Sub(topics.GAZE_TARGET, m.GazeTarget, KeepAll(), handler="on_target"),
                  Sub(topics.BODY_ODOMETRY, m.BodyOdometry, Latest(1), handler="on_odometry"))
    PARAMS = (
        Param("rate_hz", float, 100.0, "control rate (Hz)", min=1.0, max=2000.0, live=False),
        Param("backend", str, "sim", "motor backend", choices=BACKENDS, live=False),
        Param("head", str, "", "head description YAML ('' = the default head)", live=False),
        Param("policy", str, "thesis", "eye–neck coordination policy",
              choices=tuple(POLICIES)),
        Param("dynamixel_config", str, "", "Dynamixel servo configuration YAML "
                                           "('' = the packaged default)", live=False),
        Param("port", str, "", "Dynamixel serial port ('' = the configuration's)",
              live=False),
        Param("sim_latency_s", float, 0.0, "sim backend: delay before a goal takes effect (s)",
              min=0.0, max=1.0, live=False),
        Param("source_timeout_s", float, 2.0, "hold the movement when every publisher of "
              "/gaze/target has sent no heartbeat for this long (s, at least two heartbeat "
              "periods: 1 s); 0 = never", min=0.0),
        Param("body_compensation", bool, True, "hold a fixated point while the body moves "
              "(off: the goals planned for the body where it was)"),
        Param("odometry_extrapolation_s", float, MAX_EXTRAPOLATION_S, "how far past its stamp "
              "body odometry is extrapolated (s); older odometry is held, still",
              min=0.0, max=5.0, live=False),
        Param("idle_gaze", bool, False, "small saccades away from a fixated point and back "
              "while it is held"),
        Param("blinks", bool, False, "spontaneous and gaze-evoked blinks (the published "
              "eyelid opening)"),
        Param("idle_seed", int, 0, "seed of the idle gaze and the blinks (0: a new sequence "
              "at each start)", min=0, live=False),
        Param("gaze_state_rate_hz", float, 0.0, "how often an unchanged /gaze/state is "
              "repeated (Hz; 0: every period); a new phase, request, object or event goes out "
              "at once. An agent of a group (launch/agent.yaml) sends 10 Hz: every other "
              "agent reads it", min=0.0, live=False),
        Param("joint_state_rate_hz", float, 0.0, "how often an unchanged /head/joint_states "
              "(the head still: the same positions and lids, no velocity) is repeated (Hz; 0: "
              "every period); a moving head's go out every period. An agent of a group sends "
              "5 Hz: the environment, the renderers and its decision read it", min=0.0,
              live=False),
        *TIMING_PARAMS,
        *HUMAN_PARAMS,
    )
    HEARTBEAT_S = 0.05  # the joints a respawned node starts from are at most this old

    def __init__(self, name: str, **options: Any) -> None:
        super().__init__(name, **options)
        self.head = HeadDescription()
        self._backend: Backend | None = None  # opened by on_start
        self._loop: ControlLoop | None = None
        self.body = BodyTracker(self.params["odometry_extrapolation_s"])
        self._gaze_repeats = Repeats(self.params["gaze_state_rate_hz"])
        self._joint_repeats = Repeats(self.params["joint_state_rate_hz"])
        self._held: tuple[list[float], int] | None = None  # a target held for a silent source
        self._target: tuple[list[float], int] | None = None  # the latest valid target, its id
        self._target_object: tuple[list[float] | None, str] = (None, "")  # point, its object
        self._sources: set[str] = set()
        self._tick_error_logged = -1e9
        self._read_at: float | None = None  # when the period's joints were read
        self._rng = np.random.default_rng(self.params["idle_seed"] or None)

    @property
    def loop(self) -> ControlLoop:
        """The control loop over the opened backend (on_start makes it before any callback)."""
        if self._loop is None:
            raise RuntimeError("control: the backend is not set up")
        return self._loop

    def on_start(self) -> None:
        p = self.params
        try:
            self._set_up()
        except HardwareError as exc:  # a port or bus that is not what the configuration says
            raise ConfigurationError(str(exc)) from exc
        self.timer(p["rate_hz"], self.tick)
        self.log.info("control up: %s backend, %s policy, %.0f Hz", p["backend"], p["policy"],
                      p["rate_hz"])

    def _set_up(self) -> None:
        """The head, the opened backend and the controller, from the parameters."""
        p = self.params
        try:
            self.head = HeadDescription.load(p["head"]) if p["head"] else HeadDescription()
        except ConfigurationError as exc:
            raise ConfigurationError(f"head description {exc}") from None
        options = ({"latency_s": p["sim_latency_s"], "initial": self._retained_position()}
                   if p["backend"] == "sim"
                   else {"config_path": p["dynamixel_config"], "port": p["port"]})
        backend = self._backend = make_backend(p["backend"], self.head, log=self.log, **options)
        backend.open()
        start = backend.read_state().position
        self.head = backend.head  # the servos' speeds, where they are below the head's
        controller = Controller(self.head, self._policy(), timing=self._timing(), initial=start,
                                compensate=p["body_compensation"], period_s=1.0 / p["rate_hz"])
        self._loop = ControlLoop(backend, controller, log=self.log)
        self._set_idle()
        if self.retained:
            self.log.info("carrying on from the joints the previous control node read: %s",
                          np.round(start, 4).tolist())

    def _set_idle(self) -> None:
        """The idle gaze and the blinks as the parameters ask (each seeded from the node's
        generator)."""
        p, loop, idle = self.params, self.loop, self.loop.idle
        if p["idle_gaze"] and idle is None:
            loop.idle = IdleGaze(rng=self._rng.spawn(1)[0],
                                 duration_s=lambda a: loop.controller.timing.main_sequence_s(a))
        elif p["idle_gaze"] and idle is not None and idle.stopping:
            idle.resume(loop.clock())
        elif not p["idle_gaze"] and idle is not None:
            idle.stop()  # back to the point first; the loop then drops it
        if p["blinks"] != (loop.blinks is not None):
            loop.blinks = (Blinks(rng=self._rng.spawn(1)[0], start=loop.clock())
                           if p["blinks"] else None)

    def _retained_position(self) -> list[float] | None:
        """The joints (rad) a previous control node of this name last read, when usable."""
        q = self.retained.get("position")
        if (isinstance(q, list) and len(q) == len(JOINT_NAMES)
                and all(isinstance(v, float | int) and np.isfinite(v) for v in q)):
            return [float(v) for v in q]
        return None

    def retain(self) -> dict | None:
        reading = self._loop._reading if self._loop is not None else None
        return None if reading is None else {"position": [float(v) for v in reading.position]}

    def _policy(self) -> Policy:
        """The policy the parameters name; ``human`` with the ``human.*`` dynamics (a bad
        value is a ParamError naming its parameter)."""
        if self.params["policy"] != HumanPolicy.name:
            return make_policy(self.params["policy"])
        values = {f.name: self.params[HUMAN_PREFIX + f.name]
                  for f in dataclasses.fields(HumanDynamics)}
        try:
            return HumanPolicy(HumanDynamics.from_mapping(values))
        except ValueError as exc:
            # "human dynamics: NAME ..." names the field: name its parameter
            raise ParamError(str(exc).replace("human dynamics: ", "parameter " + HUMAN_PREFIX,
                                              1)) from None

    def _timing(self) -> TimingConfig:
        """The timing the parameters describe; ParamError when they describe none."""
        try:
            return TimingConfig.from_mapping({f.name: self.params[f.name]
                                              for f in dataclasses.fields(TimingConfig)})
        except ValueError as exc:
            raise ParamError(str(exc)) from exc

    def on_odometry(self, msg: m.BodyOdometry) -> None:
        self.body.take(msg, self.now(), self.log)

    def on_target(self, msg: m.GazeTarget) -> None:
        self._target_object = (list(msg.point), msg.object)
        c = self.loop.controller
        if c.request_id and c.request_id != msg.request_id and (
                c.phase in m.MOVING_PHASES or self._held is not None):
            self.publish(topics.GAZE_STATE, m.GazeState(
                phase=m.Phase.PREEMPTED, request_id=c.request_id,
                reason=f"preempted by request {msg.request_id}"))
        self._held = None
        self._sources = {n for n, e in self.graph.items() if e["type"] != "client"
                         and self.topic(topics.GAZE_TARGET) in e["publishes"]}
        problem = m.point_problem(msg.point, "target")
        if problem:  # bounded where it enters: no huge number reaches the geometry
            self.log.warning("request %d: invalid: %s", msg.request_id, problem)
            c.request_id, c.target, c.moved = msg.request_id, None, ()
            c.stop(m.Phase.INVALID, problem)
            return
        self._target = (list(msg.point), msg.request_id)
        self.loop.set_target(msg.point, msg.request_id)

    def _source_silence(self) -> float:
        """Seconds every node publishing the current target's topic has been silent (0 when
        one of them is alive, or none is left in the graph: a crashed source's target stands)."""
        ages = [self.heartbeat_age(n) for n in self._sources if n in self.graph]
        known = [a for a in ages if a is not None]
        return min(known) if known and len(known) == len(ages) else 0.0

    def _watch_source(self) -> None:
        timeout = self.params["source_timeout_s"]
        if not timeout or not self._sources:
            return
        timeout = max(timeout, 2 * HEARTBEAT_S)  # a live source may be one period silent
        silent = self._source_silence()
        c = self.loop.controller
        if (self._held is None and self._target is not None and c.phase in m.MOVING_PHASES
                and silent > timeout):
            self._held = self._target
            names = ", ".join(sorted(self._sources))
            self.log.warning("request %d: target source %s silent for %.1f s: holding",
                             c.request_id, names, silent)
            c.stop(m.Phase.FAULT, f"target source {names} silent for {silent:.1f} s (timeout "
                            f"{timeout:g} s): holding position")
        elif self._held is not None and silent <= timeout:
            point, rid = self._held
            self._held = None
            self.log.info("request %d: target source is back: resuming", rid)
            self.loop.set_target(point, rid)

    def tick(self) -> None:
        try:
            self._watch_source()
            self._read_at = None
            out = self.loop.step(self._body_at_reading)
        except Exception as exc:  # a failing period is answered, never a silent loop
            self._tick_failed(exc)
            return
        now = time.monotonic()
        if out.reading is not None and self._joint_repeats.due(
                (tuple(out.reading.position.tolist()), out.eyelid,
                 not np.any(out.reading.velocity)), now):
            self.publish(topics.JOINT_STATES, m.JointState(
                header=m.Header(stamp=self._read_at or self.now()), name=list(JOINT_NAMES),
                position=out.reading.position.tolist(),
                velocity=out.reading.velocity.tolist(), eyelid=out.eyelid))
        point, name = self._target_object
        target = out.status.target
        same = target is not None and point is not None and all(
            abs(a - b) <= 1e-9 for a, b in zip(target.tolist(), point, strict=True))
        messages = gaze_messages(out.status, name if same else "")
        first = messages[0]
        if self._gaze_repeats.due((first.phase, first.request_id, first.object), now,
                                  changed=any(msg.event for msg in messages)):
            for msg in messages:
                self.publish(topics.GAZE_STATE, msg)

    def _body_at_reading(self) -> BodyState:
        """The body when the joints were read: that time stamps the joint state too."""
        self._read_at = self.now()
        return self.body.at(self._read_at)

    def _tick_failed(self, exc: Exception) -> None:
        now = time.monotonic()
        if now - self._tick_error_logged >= 5.0:
            self.log.exception("control period failed")
            self._tick_error_logged = now
        c = self.loop.controller
        reason = f"control period failed ({type(exc).__name__}: {exc}): movement abandoned"
        c.stop(m.Phase.FAULT, reason)
        self.publish(topics.GAZE_STATE, m.GazeState(phase=m.Phase.FAULT, request_id=c.request_id,
                                                    reason=reason))

    def on_param_changed(self, name: str, value: object) -> None:
        if name == "policy" or name.startswith(HUMAN_PREFIX):
            self.loop.controller.policy = self._policy()  # a ParamError refuses the value
            self.log.info("%s policy from the next target on", self.params["policy"])
        elif name in ("idle_gaze", "blinks"):
            self._set_idle()
        elif name == "body_compensation":
            self.loop.controller.compensate = bool(value)
        elif name in {f.name for f in dataclasses.fields(TimingConfig)}:
            self.loop.controller.timing = self._timing()  # a ValueError refuses the value
        else:
            self.log.warning("parameter %s takes effect at the next start", name)

    def on_shutdown(self) -> None:
        backend = self._loop.backend if self._loop is not None else self._backend
        if backend is not None:
            backend.close()
            self.log.info("backend closed, torque off")
