"""Where to look next and what was seen there, step by step: the decision node's state
machine, pure (thesis' Decisão, §4.1.4).

:class:`DecisionCore` takes the scene, gaze states, features, saliency maps, the agent's
joints and body odometry, navigation states, parameter changes and ticks, each with an
explicit ``now`` where time matters (s, the graph's clock, the one messages are stamped
with), and returns what to publish: :class:`cambio.messages.AttentionRequest`,
:class:`cambio.messages.Recognition`, :class:`cambio.messages.SearchResult`,
:class:`cambio.messages.NavigationGoal` and :class:`AvatarJoints`. It opens no socket and reads
no clock; the decision node (``nodes/decision.py``) only wires it to topics, loads the memory
file and writes it after each learned object.

Every looking mode runs the same cycle: a request (at most one under way) is answered on
``/gaze/state`` (a final phase) or abandoned after ``timeout_s``; a fixation is then
recognized (:class:`cambio.decision.recognition.Recognizer`, at most ``timeout_s`` again);
then the core dwells ``dwell_s`` before the mode's next request. The modes
(:mod:`cambio.decision.modes`) choose what to request and react to answers and outcomes.

A mode switch (parameter ``mode``, also to the same mode, which restarts it) first exits the
old mode: its request under way and its recognition are abandoned (a late answer or look is
ignored), its own state is dropped (a search ends ``not_found``, a tour's walk is stopped, the
meeting's participants are no longer sent joints), and then enters the new one, which asks
for its first target at the next tick.

``params`` is a mapping read at each call, with the keys of the decision node's parameters.
``listening(avatar)`` says whether anyone subscribes to that participant's joints (the meeting
sends them only then).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping
from typing import Any, TypeAlias

from cambio import messages as m
from cambio.decision.modes import MODES, AvatarJoints, Idle, Mode
from cambio.decision.recognition import Recognizer
from cambio.kinematics import JOINT_NAMES, HeadDescription
from cambio.kinematics.body import BodyTracker
from cambio.messages import topics

STARTUP_S = 1.0
"""The first mode's first request waits this long after :meth:`DecisionCore.start` (s), so
that the graph comes up."""


Output: TypeAlias = (m.AttentionRequest | m.Recognition | m.SearchResult | m.NavigationGoal
                     | AvatarJoints)
"""What the core asks to publish, in order."""


@dataclasses.dataclass
class Pending:
    """The request under way: its id and when it went out (s)."""

    request_id: int
    since: float


class DecisionCore:
    """The decision node's state (module docstring). ``first_request_id``: request ids are
    shared with other requesters (``cambio look``), so the node starts somewhere random."""

    def __init__(self, params: Mapping[str, Any], recognizer: Recognizer,
                 log: logging.Logger | None = None, first_request_id: int = 0,
                 listening: Callable[[str], bool] = lambda avatar: True) -> None:
        self.params = params
        self.recognizer = recognizer
        self.log = log or logging.getLogger("cambio.decision")
        self.listening = listening
        self.head = HeadDescription()
        self.scene: m.Scene | None = None
        self.objects: list[m.SceneObject] = []  # the scene's objects, planes left out
        self.agent_joints: dict[str, float] = dict.fromkeys(JOINT_NAMES, 0.0)
        self.body = BodyTracker()  # the agent's body, for where its face is
        self.odometry: m.BodyOdometry | None = None
        self.request_id = first_request_id
        self.first_request_id = first_request_id
        self.pending: Pending | None = None
        self.current = ""  # what is looked at (the request's object, a pixel, a surface)
        self.recognizing: tuple[str, int] = ("", 0)  # the recognized fixation's what and id
        self.next_at = 0.0
        self.searches = 0  # searches started so far, over every entry of mode search
        self.mode: Mode = Idle(self)

    # --- modes -----------------------------------------------------------------------------

    def start(self, now: float) -> list[Output]:
        """Enter the mode of parameter ``mode``; its first request waits :data:`STARTUP_S`."""
        out = self.switch(self.params["mode"], now)
        self.next_at = now + STARTUP_S
        return out

    def switch(self, name: str, now: float) -> list[Output]:
        """Exit the current mode (leaving nothing of it running), enter mode ``name``."""
        if name not in MODES:
            raise ValueError(f"no decision mode {name!r} (modes: {', '.join(MODES)})")
        out = self.mode.exit(f"mode changed to {name}")
        self.pending = None
        self.recognizer.cancel()
        self.current = ""
        self.mode = MODES[name](self)
        self.next_at = now
        return out + self.mode.enter(now)

    def on_param(self, name: str, value: Any, now: float) -> list[Output]:
        """A parameter changed (already in ``params``)."""
        if name == "mode":
            return self.switch(value, now)
        if name in ("threshold", "tries", "margin"):
            p = self.params
            self.recognizer.configure(p["threshold"], p["tries"], p["margin"])
        self.mode.on_param(name)
        return []

    def follows(self) -> tuple[str, ...]:
        """The topics the current mode reads beyond the scene and gaze states: features in a
        mode that recognizes fixations."""
        return self.mode.FOLLOWS + ((topics.FEATURES,) if self.mode.RECOGNIZES else ())

    def advertises(self) -> list[tuple[str, type[m.Message]]]:
        """The topics (and types) the current mode publishes on beyond requests, recognitions
        and search results (a tour's goals, the participants' joints)."""
        return self.mode.advertises()

    def peers(self) -> dict[str, str]:
        """The other agents of a group whose gaze states the current mode reads: name →
        graph-wide topic."""
        return self.mode.peers()

    def on_peer_gaze(self, name: str, msg: m.GazeState) -> None:
        """Agent ``name``'s gaze state (what it looks at)."""
        self.mode.on_peer_gaze(name, msg)

    # --- inputs ----------------------------------------------------------------------------

    def on_scene(self, msg: m.Scene) -> None:
        self.scene = msg
        self.objects = [o for o in msg.objects if o.shape != "plane"]
        self.mode.on_scene(msg)

    def on_joints(self, msg: m.JointState) -> None:
        """The agent's joints (where its face is)."""
        self.agent_joints.update((n, p) for n, p in zip(msg.name, msg.position, strict=False)
                                 if n in self.agent_joints)

    def on_odometry(self, msg: m.BodyOdometry, now: float) -> None:
        """The agent's body: where its head is (refused odometry is logged and not kept)."""
        self.odometry = msg
        self.body.take(msg, now, self.log)
        self.mode.on_odometry(msg)

    def on_navigation_state(self, msg: m.NavigationState) -> None:
        self.mode.on_navigation_state(msg)

    def on_saliency(self, msg: m.Saliency) -> None:
        self.mode.on_saliency(msg)

    def on_speaker(self, msg: m.Speaker) -> None:
        """Who speaks in the meeting (``/meeting/speaker``)."""
        self.mode.on_speaker(msg)

    def on_gaze_state(self, msg: m.GazeState, now: float) -> list[Output]:
        """The answer to the request under way: the dwell starts, and a fixation is
        recognized. Other phases are ignored, and so are others' requests except in a mode
        that recognizes every fixation (idle: whoever asked, ``cambio look``, the viewer),
        where each request's fixation is recognized once."""
        if msg.phase not in m.FINAL_PHASES:
            return []
        if self.pending is None or msg.request_id != self.pending.request_id:
            self._recognize_others(msg, now)
            return []
        self.log.info("%s: %s%s", self.current, msg.phase,
                      f" ({msg.reason})" if msg.reason else "")
        self.pending = None
        self.next_at = now + self.params["dwell_s"]
        looking = self.mode.recognition()
        out = self.mode.on_answer(msg, now)
        if msg.phase == m.Phase.FIXATED and looking is not None:
            learn, threshold = looking
            self.recognizing = (self.current, self.request_id)
            self.recognizer.begin(self.current, msg.header.stamp, now, learn, threshold)
        return out

    def _recognize_others(self, msg: m.GazeState, now: float) -> None:
        """Recognize the fixation of another requester's request, when the mode does."""
        looking = self.mode.recognition()
        if (not self.mode.RECOGNIZES_EVERY_FIXATION or looking is None
                or msg.phase != m.Phase.FIXATED or self.pending is not None
                or msg.request_id == self.recognizing[1]
                or self.first_request_id < msg.request_id <= self.request_id):
            # one of this core's own requests answered late (after a mode switch) is ignored
            return
        learn, threshold = looking  # a newer fixation replaces an attempt under way
        self.current = msg.object
        self.recognizing = (msg.object, msg.request_id)
        self.log.info("%s: fixated (request %d), recognizing", msg.object or "fixation",
                      msg.request_id)
        self.recognizer.begin(msg.object, msg.header.stamp, now, learn, threshold)

    def on_features(self, msg: m.Features) -> list[Output]:
        """A look for the recognition under way; its result once it is final."""
        outcome = self.recognizer.look(msg, self.params["look_tol_deg"])
        if outcome is None:
            return []
        out = self.mode.on_outcome(outcome)
        said = {"unknown": "not recognized, closest", "learned": "learned as"}
        self.log.info("%s: %s %s (activation %.3f, %d looks; candidates %s)",
                      self.recognizing[0] or "fixation", said.get(outcome.status, "recognized as"),
                      outcome.label or "none", outcome.activation, outcome.tries,
                      ", ".join(f"{c} {a:.3f}" for c, a in outcome.candidates) or "none")
        return [*out, m.Recognition(
            label=outcome.label, activation=outcome.activation,
            learned=outcome.status == "learned", object=self.recognizing[0],
            request_id=self.recognizing[1], tries=outcome.tries, status=outcome.status,
            candidates=[c for c, _ in outcome.candidates],
            scores=[float(a) for _, a in outcome.candidates])]

    def tick(self, now: float) -> list[Output]:
        """The mode's own work (goals, participants), then the next request when nothing is
        under way and the dwell is over."""
        out = self.mode.tick(now)
        timeout = self.params["timeout_s"]
        if self.pending is not None:
            if now - self.pending.since < timeout:
                return out
            self.log.warning("%s: no answer within %.1f s, moving on", self.current, timeout)
            self.pending = None
        if self.recognizer.active:
            if not self.recognizer.expired(now, timeout):
                return out
            self.log.warning("%s: no features to recognize within %.1f s, moving on",
                             self.current, timeout)
            self.recognizer.cancel()
            out += self.mode.on_outcome(None)
        if now < self.next_at:
            return out
        return out + self.mode.next(now)

    # --- for the modes ---------------------------------------------------------------------

    def request(self, what: str, now: float, **fields: Any) -> m.AttentionRequest:
        """The next attention request (``fields`` of :class:`~cambio.messages.AttentionRequest`
        but its id), now under way; ``what``: it in words, for the log and recognition."""
        self.request_id += 1
        self.current = what
        self.pending = Pending(self.request_id, now)
        return m.AttentionRequest(request_id=self.request_id, **fields)
