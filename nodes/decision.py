"""The decision node (thesis' Decisão): where to look next, and what was seen there.

Modes (parameter ``mode``):

- ``idle``: asks for nothing; the head looks where users send it (``cambio look``).
- ``scan``: looks at each object of the scene in turn (names from ``/env/scene``, in order,
  leaving out planes: floors and walls are not things to look at), forever.
- ``sequence``: looks at the objects named in ``sequence`` in turn, forever.
- ``meeting`` (experiment 3, thesis §6.3): the agent is the speaker of a meeting and looks at
  each participant (the scene's objects of shape ``avatar``) in turn, forever; with
  ``participants_look`` the participants turn head and eyes toward the agent's face as it
  moves: their joints (:func:`cambio.decision.meeting.face_toward`, from each avatar's pose
  and head in ``/env/scene``) go out on ``/avatars/<name>/joint_states`` whenever they
  change, and once a second in any case. A request waits until ``/env/scene`` shows each
  participant at the joints sent to it, and asks for frames of that world revision or later
  (``AttentionRequest.revision``), so the agent never looks at a participant from an image
  taken before she turned.
- ``tour``: walks a route round the scene (goals on ``/navigation/goal``, following
  ``/body/odometry`` and ``/navigation/state``) and looks at, and recognizes, each object as
  it comes into view (:mod:`cambio.decision.tour`).
- ``saliency`` (bottom-up attention): looks at the most salient point of the latest saliency
  map of ``camera``'s image (``/perception/saliency``), then the next, with inhibition of
  return in world coordinates (``inhibition_angle_deg``, ``inhibition_radius_m``,
  ``inhibition_s``), by pixel requests: from images and depth alone, never ``/env/scene``
  (:mod:`cambio.decision.attention`). Each fixation is recognized (or learned) as in the
  other modes, a new object under the name perception gives the fixated surface, else
  ``object_N``.
- ``search`` (top-down): looks for ``label``: the saliency of each salient point weighted by
  how much the window there resembles the label's stored patterns, until a fixation is
  recognized as ``label`` or ``search_budget`` fixations are spent; nothing is learned. Each
  search (started by entering the mode, or by setting ``label`` in it) goes out on
  ``/decision/search``: ``searching``, then ``found`` (where, in how many fixations) or
  ``not_found`` (why). ``cambio search LABEL`` runs one.

The scene is the environment's alone: every mode takes the objects, the avatars and their
poses from the latest ``/env/scene``, so a live scene change (``cambio param set environment
scene meeting``) reaches every mode at once.

After a request, the node waits for its answer on ``/gaze/state`` (fixated, unreachable,
no_surface, invalid, fault or preempted), then dwells ``dwell_s`` seconds before the next; a request that
gets no answer within ``timeout_s`` is abandoned and the sequence goes on.

Recognition (``recognize``, thesis §4.1.4): after a fixation of one of its requests, the node
feeds the features perception publishes from then on (``/perception/features``, stamped no
earlier than the fixation, of eye frames whose axes pass within ``look_tol_deg`` of the
fixation's target: a late frame, rendered before the eyes arrived, is not a look) to an
associative memory (:mod:`cambio.decision.memory`): a look
whose activation reaches ``threshold``, leading every other object's patterns by ``margin``,
is recognized; otherwise the next features (the next eye images, at perception's features
rate) are a new look, and after ``tries`` looks the object
is learned under the requested object's name. Each result goes out on
``/decision/recognition``, and the next request waits for it (at most ``timeout_s``).
``memory_file``: a JSON file loaded at start (a missing one is an empty memory; an unusable
one stops the node, naming the problem) and written after each learned object, so learned
objects survive restarts.

Subscribes ``/env/scene`` (Scene), ``/gaze/state`` (GazeState), ``/perception/features``
(Features, latest only), ``/perception/saliency`` (Saliency, latest only) and, in
``meeting``, ``/head/joint_states`` and ``/body/odometry`` (latest only: where the agent's
face is, the head on its body); publishes ``/attention/request`` (AttentionRequest of kind
``object``; ``pixel`` in modes ``saliency`` and ``search``), ``/decision/recognition``
(Recognition), ``/decision/search`` (SearchResult) and, in ``meeting``,
``/avatars/<name>/joint_states``. In ``tour`` it also subscribes ``/body/odometry``
(BodyOdometry, latest) and ``/navigation/state`` (NavigationState) and publishes
``/navigation/goal`` (NavigationGoal).
"""

from __future__ import annotations

import os
import random
import time
from pathlib import Path

import numpy as np

from cambio import messages as m
from cambio.decision import AssociativeMemory, Attempt
from cambio.decision.attention import ATTENTION_MODES, Attending
from cambio.decision.meeting import face_toward
from cambio.decision.tour import Tour
from cambio.kinematics import JOINT_NAMES, HeadDescription, tilt_pose
from cambio.kinematics.body import BodyTracker
from cambio.messages import topics
from cambio.render.scene import AvatarSpec
from cambio.render.scene_message import avatars
from cambio.runtime import KeepAll, Latest, Node, Param, Pub, Sub
from cambio.vision.features import LAYOUT

PARTICIPANT_REFRESH_S = 1.0
"""Participants' joints are sent again after this long even when unchanged (late joiners)."""
PARTICIPANT_MOVE_RAD = 1e-3
"""A participant's joints are sent when one of them changes by more than this."""
PARTICIPANT_SHOWN_RAD = 1e-6
"""A participant counts as turned when ``/env/scene`` shows her joints this close to those
sent (rad)."""


class DecisionNode(Node):
    PUBLISHES = (Pub(topics.ATTENTION_REQUEST, m.AttentionRequest),
                 Pub(topics.RECOGNITION, m.Recognition), Pub(topics.SEARCH, m.SearchResult),
                 Pub(topics.avatar_joint_states("*"), m.JointState,
                     when="in meeting mode, one per participant"),
                 Pub(topics.NAVIGATION_GOAL, m.NavigationGoal, when="in tour mode"))
    SUBSCRIBES = (Sub(topics.SCENE, m.Scene, Latest(1)), Sub(topics.GAZE_STATE, m.GazeState),
                  Sub(topics.FEATURES, m.Features, Latest(1)),
                  Sub(topics.SALIENCY, m.Saliency, Latest(1), when="in modes saliency and search"),
                  Sub(topics.JOINT_STATES, m.JointState, Latest(1), when="in meeting mode"),
                  Sub(topics.BODY_ODOMETRY, m.BodyOdometry, Latest(1),
                      when="in meeting and tour modes"),
                  Sub(topics.NAVIGATION_STATE, m.NavigationState, when="in tour mode"))
    """Where to look next and recognition (see the module docstring)."""

    PARAMS = (
        Param("mode", str, "scan", "what to look at",
              choices=("idle", "scan", "sequence", "meeting", "tour", *ATTENTION_MODES)),
        Param("sequence", list, [], "object names for mode sequence"),
        Param("dwell_s", float, 1.5, "seconds to keep looking after a fixation", min=0.0),
        Param("timeout_s", float, 5.0, "seconds to wait for a request's answer, and then for "
              "its recognition", min=0.1),
        Param("rate_hz", float, 20.0, "decision rate (Hz)", min=0.1, live=False),
        Param("recognize", bool, True, "recognize (or learn) what each fixation shows"),
        Param("threshold", float, 0.85, "activation at which a pattern is recognized",
              min=0.0, max=1.0),
        Param("tries", int, 3, "looks below threshold before an object is learned", min=1),
        Param("margin", float, 0.05, "lead over the most active pattern of another label that "
              "a recognition needs", min=0.0, max=1.0),
        Param("memory_file", str, "", "associative memory (JSON) loaded at start and written "
              "when an object is learned ('' = none: learned objects are forgotten at exit)"),
        Param("look_tol_deg", float, 0.5, "a look uses features of eye frames whose optical "
              "axes pass this close to the fixation's target (deg): a frame rendered before "
              "the eyes arrived is not a look", min=0.0),
        Param("participants_look", bool, True, "in mode meeting, the participants turn toward "
              "the agent"),
        Param("label", str, "", "what mode search looks for (a label the memory learned)"),
        Param("search_budget", int, 10, "fixations a search may make", min=1),
        Param("search_threshold", float, 0.7, "activation at which a fixation in mode search "
              "is recognized as the label sought (expected, it needs less than threshold)",
              min=0.0, max=1.0),
        Param("camera", str, "left", "camera whose saliency maps modes saliency and search "
              "look at", choices=topics.CAMERAS),
        Param("inhibition_angle_deg", float, 10.0, "a place fixated inhibits the rays passing "
              "within the radius that subtends this angle from the camera (deg) …", min=0.0,
              max=45.0),
        Param("inhibition_radius_m", float, 0.5, "… but no more than this (m; and no less "
              "than 0.05 m)", min=0.05, max=10.0),
        Param("inhibition_s", float, 20.0, "half-life of a place's inhibition (s): excluded "
              "for one half-life, then less and less", min=0.1),
        Param("similarity_power", float, 16.0, "in mode search, the power of the similarity "
              "to the label's patterns that weighs each salient point", min=0.0, max=64.0),
        Param("head", str, "", "the agent's head description, for where its face is in mode "
              "meeting ('' = the default head)"),
    )

    def on_start(self) -> None:
        self._unsaved = False  # first: on_shutdown runs even when on_start fails
        self.scene_objects: list[m.SceneObject] = []
        self.index = -1
        self.current = ""
        # request ids are shared with other requesters (cambio look): start somewhere random
        self.request_id = random.randrange(1 << 30)
        self.waiting_since: float | None = None
        self.next_at = time.monotonic() + 1.0  # let the graph come up
        self.memory = self._load_memory()
        self.attempt: Attempt | None = None
        self._attempt_since = 0.0
        self._features_after = 0.0
        self._bad_layout_warned = False
        self.head = HeadDescription.load(self.params["head"]) if self.params["head"] else \
            HeadDescription()
        self.scene: m.Scene | None = None
        self._participants: list[AvatarSpec] = []
        self._advertised: set[str] = set()
        self._agent_joints: dict[str, float] = dict.fromkeys(JOINT_NAMES, 0.0)
        self._sent: dict[str, tuple[np.ndarray, float]] = {}
        self._joints_sub = False
        self.tour: Tour | None = None
        self._body = BodyTracker()  # the agent's body, for where its face is (meeting mode)
        if self.params["mode"] == "meeting":
            self._start_meeting()
        if self.params["mode"] == "tour":
            self._start_tour()
        self.attending = Attending(self.params)
        self._search_pending = self.params["mode"] == "search"
        self._no_choice_since: float | None = None
        self._saliency_sub = False
        if self.params["mode"] in ATTENTION_MODES:
            self._follow_saliency()
        self.subscribe(topics.SCENE, m.Scene, self.on_scene, queue=Latest(1))
        self.subscribe(topics.GAZE_STATE, m.GazeState, self.on_state, queue=KeepAll())
        self.subscribe(topics.FEATURES, m.Features, self.on_features, queue=Latest(1))
        self.timer(self.params["rate_hz"], self.tick)

    def on_param_changed(self, name: str, value) -> None:
        if name in ("threshold", "tries", "margin"):
            setattr(self.memory, name, value)
        elif name == "mode" and value == "meeting":
            self._start_meeting()
        elif name == "mode" and value == "tour":
            self._start_tour()
        if name == "mode" and value in ATTENTION_MODES:
            self._follow_saliency()
        if name in ("inhibition_radius_m", "inhibition_angle_deg", "inhibition_s"):
            self.attending.reconfigure()
        if name == "mode" and value != "search":
            self._publish_search(self.attending.stop_search(f"mode changed to {value}"))
        if (name == "mode" and value == "search") or (name == "label"
                                                      and self.params["mode"] == "search"):
            self._search_pending = True

    def on_shutdown(self) -> None:
        if self._unsaved:
            self._save_memory()

    # --- memory ----------------------------------------------------------------------------

    def _load_memory(self) -> AssociativeMemory:
        p, path = self.params, self.params["memory_file"]
        if path and os.path.exists(path):
            memory = AssociativeMemory.load(path, LAYOUT, p["threshold"], p["tries"],
                                            p["margin"])
            self.log.info("memory %s: %d patterns (%s)", path, len(memory.patterns),
                          ", ".join(memory.labels()) or "none")
            return memory
        if path:
            self.log.info("memory %s does not exist yet: starting empty; it is written when "
                          "an object is learned", path)
        return AssociativeMemory(LAYOUT, p["threshold"], p["tries"], margin=p["margin"])

    def _save_memory(self) -> None:
        path = self.params["memory_file"]
        if not path:
            return
        try:
            self.memory.save(Path(path))
            self._unsaved = False
        except ValueError as exc:  # MemoryFileError: cannot write; keep running
            self.log.error("%s", exc)

    # --- inputs ----------------------------------------------------------------------------

    def on_scene(self, msg: m.Scene) -> None:
        self.scene = msg
        self.scene_objects = [o for o in msg.objects if o.shape != "plane"]
        if self.tour is not None:
            self.tour.on_scene(msg)
        try:
            participants = avatars(msg)
        except ValueError as exc:
            self.log.warning("/env/scene: %s; participants will not turn", exc)
            participants = []
        names = {av.name for av in participants}
        if names != {av.name for av in self._participants}:
            self.log.info("scene revision %d: participants %s", msg.revision, sorted(names))
            self._sent = {n: v for n, v in self._sent.items() if n in names}
        self._participants = participants
        if self._joints_sub:
            self._advertise_participants()

    def on_joints(self, msg: m.JointState) -> None:
        self._agent_joints.update((n, p) for n, p in zip(msg.name, msg.position, strict=False)
                                  if n in self._agent_joints)

    def on_state(self, msg: m.GazeState) -> None:
        if self.waiting_since is None or msg.request_id != self.request_id:
            return
        if msg.phase in m.FINAL_PHASES:
            self.log.info("%s: %s%s", self.current, msg.phase, f" ({msg.reason})" if msg.reason
                          else "")
            self.waiting_since = None
            self.next_at = time.monotonic() + self.params["dwell_s"]
            searching = self.attending.searching()
            if self.params["mode"] in ATTENTION_MODES:
                self.attending.on_answer(msg, time.monotonic())
                self.current = msg.object if msg.phase == m.Phase.FIXATED else ""
                if searching and msg.phase != m.Phase.FIXATED:
                    self._publish_search(self.attending.check_budget(self.memory))
            if msg.phase == m.Phase.FIXATED and (self.params["recognize"] or searching):
                self.attempt = self.memory.attempt(
                    self.current, learn=not searching,
                    threshold=self.params["search_threshold"] if searching else None)
                self._attempt_since = time.monotonic()
                self._features_after = msg.header.stamp

    def on_features(self, msg: m.Features) -> None:
        """One look for the recognition in progress: features of eye images taken after the
        fixation."""
        if self.attempt is None or msg.header.stamp < self._features_after:
            return
        if msg.sight_error_deg is None or msg.sight_error_deg > self.params["look_tol_deg"]:
            return  # frames rendered before the eyes arrived (or no fixation known)
        if list(msg.layout) != list(self.memory.layout):
            if not self._bad_layout_warned:
                self._bad_layout_warned = True
                self.log.warning("features with a layout of %d entries that the memory does "
                                 "not use (%d entries); ignored", len(msg.layout),
                                 len(self.memory.layout))
            return
        try:
            outcome = self.attempt.look(msg.vector)
        except ValueError as exc:
            self.log.warning("features ignored: %s", exc)
            return
        if not outcome.final:
            return
        self.attempt = None
        if self.attending.searching():
            self._publish_search(self.attending.on_recognition(outcome, self.memory))
        if outcome.status == "unknown":
            self.log.info("%s: not recognized (closest %s, activation %.3f, %d looks)",
                          self.current or "fixation", outcome.label or "none",
                          outcome.activation, outcome.tries)
            return
        learned = outcome.status == "learned"
        self.log.info("%s: %s %s (activation %.3f, %d looks)", self.current,
                      "learned as" if learned else "recognized as", outcome.label,
                      outcome.activation, outcome.tries)
        self.publish(topics.RECOGNITION, m.Recognition(
            label=outcome.label, activation=outcome.activation, learned=learned,
            object=self.current, request_id=self.request_id, tries=outcome.tries))
        if learned:
            self._unsaved = True
            self._save_memory()

    # --- choosing ---------------------------------------------------------------------------

    def targets(self) -> list[str]:
        mode = self.params["mode"]
        if mode == "scan":
            return [o.name for o in self.scene_objects]
        if mode == "sequence":
            return [str(name) for name in self.params["sequence"]]
        if mode == "meeting":
            return [o.name for o in self.scene_objects if o.shape == "avatar"]
        if mode == "tour" and self.tour is not None:
            name = self.tour.next_object()
            return [] if name is None else [name]
        return []

    def tick(self) -> None:
        now = time.monotonic()
        if self.params["mode"] == "meeting" and self.params["participants_look"]:
            self.turn_participants(now)
        if self.params["mode"] == "tour" and self.tour is not None:
            goal = self.tour.next_goal(now)
            if goal is not None:
                self.publish(topics.NAVIGATION_GOAL, goal)
        if self.waiting_since is not None:
            if now - self.waiting_since < self.params["timeout_s"]:
                return
            self.log.warning("%s: no answer within %.1f s, moving on", self.current,
                             self.params["timeout_s"])
            self.waiting_since = None
        if self.attempt is not None:
            if now - self._attempt_since < self.params["timeout_s"]:
                return
            self.log.warning("%s: no features to recognize within %.1f s, moving on",
                             self.current, self.params["timeout_s"])
            self.attempt = None
            if self.attending.searching():
                self._publish_search(self.attending.on_recognition(None, self.memory))
        if self.params["mode"] in ATTENTION_MODES:
            self._attend(now)
            return
        targets = self.targets()
        if now < self.next_at or not targets:
            return
        revision = self._participants_ready()
        if revision is None:
            return
        self.index = (self.index + 1) % len(targets)
        self.current = targets[self.index]
        self.request_id += 1
        self.publish(topics.ATTENTION_REQUEST, m.AttentionRequest(
            kind="object", object=self.current, request_id=self.request_id, revision=revision))
        self.waiting_since = now
        if self.tour is not None:
            self.tour.mark(self.current)

    # --- tour ------------------------------------------------------------------------------

    def _start_tour(self) -> None:
        """Follow the body and the navigation states, and walk the route (once)."""
        if self.tour is None:
            self.tour = Tour()
            self.advertise(topics.NAVIGATION_GOAL, m.NavigationGoal)
            self.subscribe(topics.BODY_ODOMETRY, m.BodyOdometry, self.tour.on_odometry,
                           queue=Latest(1))
            self.subscribe(topics.NAVIGATION_STATE, m.NavigationState, self.tour.on_state,
                           queue=KeepAll())
            if self.scene is not None:
                self.tour.on_scene(self.scene)

    # --- attention (modes saliency and search) -----------------------------------------------

    def _follow_saliency(self) -> None:
        """Subscribe the saliency maps (once; perception maps images only for a reader)."""
        if not self._saliency_sub:
            self._saliency_sub = True
            self.subscribe(topics.SALIENCY, m.Saliency, self.attending.on_saliency,
                           queue=Latest(1))

    def _attend(self, now: float) -> None:
        """Start a pending search, then send the next pixel request from the saliency map."""
        if now < self.next_at:
            return
        if self._search_pending:
            self._search_pending = False
            self._publish_search(self.attending.start_search(self.params["label"]))
        if self.params["mode"] == "search" and not self.attending.searching():
            return
        choice = self.attending.next_choice(self.memory, now)
        if choice is None:
            if self._no_choice_since is None:
                self._no_choice_since = now
            elif now - self._no_choice_since > self.params["timeout_s"]:
                self._no_choice_since = None
                if self.attending.searching():
                    self._publish_search(self.attending.nothing_left(self.memory))
                else:
                    self.log.info("no salient point to look at (none yet, or every one "
                                  "inhibited); waiting")
            return
        self._no_choice_since = None
        self.request_id += 1
        self.current = f"pixel ({choice.pixel[0]:.0f}, {choice.pixel[1]:.0f}) of {choice.camera}"
        self.publish(topics.ATTENTION_REQUEST, m.AttentionRequest(
            kind="pixel", camera=choice.camera, pixel=list(choice.pixel),
            request_id=self.request_id))
        self.waiting_since = now

    def _publish_search(self, results: list[m.SearchResult]) -> None:
        for result in results:
            if result.status == m.SearchStatus.FOUND:
                self.log.info("search %d: found %r at [%s] m (%s) in %d fixations",
                              result.search_id, result.label,
                              ", ".join(f"{v:.3f}" for v in result.point),
                              result.object or "no name", result.fixations)
            elif result.status == m.SearchStatus.NOT_FOUND:
                self.log.info("search %d: %r not found: %s", result.search_id, result.label,
                              result.reason)
            self.publish(topics.SEARCH, result)

    # --- meeting ---------------------------------------------------------------------------

    def _start_meeting(self) -> None:
        """Follow the agent's joints and advertise the participants' joint topics (once)."""
        if not self._joints_sub:
            self._joints_sub = True
            self.subscribe(topics.JOINT_STATES, m.JointState, self.on_joints, queue=Latest(1))
            self.subscribe(topics.BODY_ODOMETRY, m.BodyOdometry,
                           self._body.listener(time.time, self.log), queue=Latest(1))
        self._advertise_participants()

    def _advertise_participants(self) -> None:
        for av in self._participants:
            if av.name not in self._advertised:
                self._advertised.add(av.name)
                self.advertise(topics.avatar_joint_states(av.name), m.JointState)

    def _participants_ready(self) -> int | None:
        """The world revision the next request must be answered from, or None while a
        participant is not yet shown turned toward the agent in ``/env/scene`` (so the agent
        does not look at a participant still facing the table). Outside mode meeting, 0 (any
        revision)."""
        if self.params["mode"] != "meeting" or not self.params["participants_look"]:
            return 0
        if self.scene is None:
            return None
        for av in self._participants:
            sent = self._sent.get(av.name)
            shown = np.array([av.joints[n] for n in JOINT_NAMES])
            if sent is None or np.max(np.abs(shown - sent[0])) > PARTICIPANT_SHOWN_RAD:
                return None
        return self.scene.revision

    def turn_participants(self, now: float) -> None:
        """Send each participant's joints facing the agent's face (between its eyes, the head
        on the agent's body)."""
        face = tilt_pose(self.head, self._agent_joints, self._body.at(time.time()).base)[:3, 3]
        for av in self._participants:
            topic = topics.avatar_joint_states(av.name)
            if not self.has_subscribers(topic):
                continue  # sent as soon as the environment listens
            joints = face_toward(av.head, av.base, face)
            q = np.array([joints[n] for n in JOINT_NAMES])
            last = self._sent.get(av.name)
            if (last is not None and np.max(np.abs(q - last[0])) <= PARTICIPANT_MOVE_RAD
                    and now - last[1] < PARTICIPANT_REFRESH_S):
                continue
            self._sent[av.name] = (q, now)
            self.publish(topic, m.JointState(
                name=list(JOINT_NAMES), position=[float(x) for x in q],
                velocity=[0.0] * len(JOINT_NAMES)))
