"""The decision node (thesis' Decisão): where to look next, and what was seen there.

Wiring only: the modes, the request cycle and recognition are
:class:`cambio.decision.core.DecisionCore` (time passed in, messages out); this node feeds it
the topics below with the graph's clock, publishes what it returns, loads the associative
memory from ``memory_file`` at start (a missing file is an empty memory; an unusable one
stops the node, naming the problem, and is never written) and writes it whenever its views
change (an object learned, a new view of one kept, a view forgotten) and at shutdown when
anything the file holds changed since (a failed write, the views' last uses). Modes and parameters: docs/decision.md.

Subscribes ``/env/scene`` (Scene), ``/gaze/state`` (GazeState) and, once a mode that reads
them is entered (:attr:`cambio.decision.modes.Mode.FOLLOWS`), from then on:
``/perception/features`` (Features, latest only; every mode that recognizes fixations, all but
social: perception computes none for no reader), ``/perception/saliency``
(Saliency, latest only; modes ``saliency`` and ``search``), ``/head/joint_states`` (meeting,
social),
``/body/odometry`` (latest only; meeting, social and tour: where the agent's face is, the body's
pose), ``/navigation/state`` (tour), ``/meeting/speaker`` (latest only; social) and, with
``agents`` in mode social, the other agents' gaze states (``//<name>/gaze/state``, the main
agent's ``//gaze/state``; latest only). Publishes
``/attention/request`` (AttentionRequest of kind ``object``; ``pixel`` in modes ``saliency``
and ``search``, ``world`` too in mode ``social``), ``/decision/recognition``
(Recognition), ``/decision/search`` (SearchResult), ``/avatars/<name>/joint_states``
(meeting, social) and ``/navigation/goal`` (NavigationGoal, tour).
"""

from __future__ import annotations

import os
import random
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cambio import messages as m
from cambio.decision import AssociativeMemory
from cambio.decision.core import AvatarJoints, DecisionCore, Output
from cambio.decision.modes import MODES
from cambio.decision.recognition import Recognizer
from cambio.kinematics import HeadDescription
from cambio.messages import topics
from cambio.runtime import KeepAll, Latest, Node, Param, Pub, QueuePolicy, Sub
from cambio.vision.features import LAYOUT

_TOPIC = {m.AttentionRequest: topics.ATTENTION_REQUEST, m.Recognition: topics.RECOGNITION,
          m.SearchResult: topics.SEARCH, m.NavigationGoal: topics.NAVIGATION_GOAL}
"""Where each kind of core output is published (participants' joints: their own topics)."""


class DecisionNode(Node):
    PUBLISHES = (Pub(topics.ATTENTION_REQUEST, m.AttentionRequest),
                 Pub(topics.RECOGNITION, m.Recognition), Pub(topics.SEARCH, m.SearchResult),
                 Pub(topics.avatar_joint_states("*"), m.JointState,
                     when="in meeting and social modes, one per participant"),
                 Pub(topics.NAVIGATION_GOAL, m.NavigationGoal, when="in tour mode"))
    SUBSCRIBES = (Sub(topics.SCENE, m.Scene, Latest(1), handler="on_scene"),
                  Sub(topics.GAZE_STATE, m.GazeState, handler="on_gaze_state"),
                  Sub(topics.FEATURES, m.Features, Latest(1),
                      when="in modes that recognize fixations (all but social)"),
                  Sub(topics.SALIENCY, m.Saliency, Latest(1), when="in modes saliency and search"),
                  Sub(topics.JOINT_STATES, m.JointState, Latest(1),
                      when="in meeting and social modes"),
                  Sub(topics.BODY_ODOMETRY, m.BodyOdometry, Latest(1),
                      when="in meeting, social and tour modes"),
                  Sub(topics.NAVIGATION_STATE, m.NavigationState, when="in tour mode"),
                  Sub(topics.SPEAKER, m.Speaker, Latest(1), when="in social mode"),
                  *(Sub(topics.graph_wide(topic), m.GazeState, Latest(1),
                        when="in social mode with agents: the other agents' gaze")
                    for topic in (topics.GAZE_STATE,
                                  topics.agent_topic("*", topics.GAZE_STATE))))
    """Where to look next and recognition (see the module docstring)."""

    PARAMS = (
        Param("mode", str, "scan", "what to look at",
              choices=tuple(MODES)),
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
              "when its views change ('' = none: learned objects are forgotten at exit)"),
        Param("look_tol_deg", float, 0.5, "a look uses features of eye frames whose optical "
              "axes pass this close to the fixation's target (deg): a frame rendered before "
              "the eyes arrived is not a look", min=0.0),
        Param("participants_look", bool, True, "in mode meeting, the participants turn toward "
              "the agent; in mode social, they follow the social rules too"),
        Param("agent_name", str, "agent", "the agent's name among the meeting's participants "
              "(mode social; the name /meeting/speaker gives when the agent speaks)"),
        Param("agents", bool, False, "the participants are agents of a group (cambio launch "
              "meeting agents:=true): they move themselves, and in mode social what each "
              "looks at comes from its gaze state (//<name>/gaze/state)"),
        Param("social_address_s", float, 2.0, "mode social, speaking: seconds on each "
              "listener in turn", min=0.1),
        Param("social_listen_s", float, 3.0, "mode social, listening: seconds on the speaker "
              "between glances", min=0.1),
        Param("social_glance_s", float, 0.4, "mode social, listening: seconds of each glance "
              "away from the speaker", min=0.1),
        Param("social_max_on_target_s", float, 3.0, "mode social, nobody speaking: the longest "
              "look at any one target (s)", min=0.1),
        Param("social_min_on_target_s", float, 0.5, "mode social, nobody speaking: the "
              "shortest look at any one target (s)", min=0.1),
        Param("social_refractory_s", float, 4.0, "mode social, nobody speaking: a target left "
              "is not looked at again for this long (s)", min=0.1),
        Param("label", str, "", "what mode search looks for (a label the memory learned)"),
        Param("search_budget", int, 10, "fixations a search may make", min=1),
        Param("search_threshold", float, 0.6, "activation at which a fixation in mode search "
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

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        recognizer = Recognizer(AssociativeMemory(LAYOUT), self.log)
        # request ids are shared with other requesters (cambio look): start somewhere random
        self.core = DecisionCore(self.params, recognizer, self.log, random.randrange(1 << 30),
                                 listening=self._listening)
        self._saved = (0, 0)  # the memory's (revision, clock) that the memory file holds
        self._followed: set[str] = set()
        self._advertised: set[str] = set()

    def on_start(self) -> None:
        memory = self.core.recognizer.memory = self._load_memory()
        self._saved = (memory.revision, memory.clock)
        if self.params["head"]:
            self.core.head = HeadDescription.load(self.params["head"])
        self._emit(self.core.start(self.now()))
        self.timer(self.params["rate_hz"], lambda: self._emit(self.core.tick(self.now())))

    def on_param_changed(self, name: str, value: Any) -> None:
        self._emit(self.core.on_param(name, value, self.now()))

    def on_shutdown(self) -> None:
        memory = self.core.recognizer.memory
        if (memory.revision, memory.clock) != self._saved:  # views, or only their last uses
            self._save_memory()

    def on_scene(self, msg: m.Scene) -> None:
        self.core.on_scene(msg)
        self._wire()

    def on_gaze_state(self, msg: m.GazeState) -> None:
        self._emit(self.core.on_gaze_state(msg, self.now()))

    # --- wiring ----------------------------------------------------------------------------

    def _wire(self) -> None:
        """Subscribe the topics the mode reads and advertise those it publishes (each once:
        a topic followed once stays followed; the core ignores what its mode does not use)."""
        core = self.core
        optional: dict[str, tuple[type[m.Message], Callable[[Any], None], QueuePolicy]] = {
            topics.SALIENCY: (m.Saliency, core.on_saliency, Latest(1)),
            topics.JOINT_STATES: (m.JointState, core.on_joints, Latest(1)),
            topics.BODY_ODOMETRY: (m.BodyOdometry,
                                   lambda msg: core.on_odometry(msg, self.now()), Latest(1)),
            topics.NAVIGATION_STATE: (m.NavigationState, core.on_navigation_state, KeepAll()),
            topics.SPEAKER: (m.Speaker, core.on_speaker, Latest(1)),
            topics.FEATURES: (m.Features, lambda msg: self._emit(core.on_features(msg)),
                              Latest(1))}
        for topic in core.follows():
            if topic not in self._followed:
                self._followed.add(topic)
                msg_type, handler, queue = optional[topic]
                self.subscribe(topic, msg_type, handler, queue=queue)
        for topic, msg_type in core.advertises():
            if topic not in self._advertised:
                self._advertised.add(topic)
                self.advertise(topic, msg_type)
        for name, topic in core.peers().items():
            if topic not in self._followed:
                self._followed.add(topic)
                self.subscribe(topic, m.GazeState,
                               lambda msg, name=name: core.on_peer_gaze(name, msg),
                               queue=Latest(1))

    def _listening(self, avatar: str) -> bool:
        return self.has_subscribers(topics.avatar_joint_states(avatar))

    def _emit(self, outputs: list[Output]) -> None:
        self._wire()
        for msg in outputs:
            if isinstance(msg, AvatarJoints):
                self.publish(topics.avatar_joint_states(msg.avatar), msg.joints)
                continue
            self.publish(_TOPIC[type(msg)], msg)
        if self.core.recognizer.memory.revision != self._saved[0]:
            self._save_memory()  # an object learned, or a new view of one stored

    # --- memory file -----------------------------------------------------------------------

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
        memory = self.core.recognizer.memory
        try:
            memory.save(Path(path))
            self._saved = (memory.revision, memory.clock)
        except ValueError as exc:  # MemoryFileError: cannot write; keep running
            self.log.error("%s", exc)
