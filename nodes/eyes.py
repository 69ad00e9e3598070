"""The eyes node: renders the eyes of a share of a group's agents (``cambio launch meeting
agents:=true renderers:=N`` starts N of them, ``eyes_0`` ... ``eyes_<N-1>``).

Fed by ``/env/scene`` alone: the objects, every avatar's pose, head and joints, the main agent
(the avatar with id :data:`cambio.messages.SELF_ID`), the light and the background
(:func:`cambio.render.scene_message.scene_of_message`); a new scene (a new ``scene_revision``)
builds a new renderer. Each process can run on another host than the environment's, with the
same ``--host/--join`` and CURVE as any node.

Subscribes: ``/env/scene`` (latest only); ``/<name>/head/joint_states`` of every agent of the
scene (every agent is drawn in the others' eyes; latest only); ``/head/joint_states`` and
``/body/odometry`` (the main agent, drawn too; latest only).

Publishes, for each agent of its share (the scene's agents in order, every ``count``-th from
``index``), at ``rate_hz``: ``/<name>/env/{left,right}/image`` (Image) and
``/<name>/env/{left,right}/depth`` (Depth with the identity image), rendered from that agent's
eyes with its own head left out, each frame stamped with the revision of the last
``/env/scene``. A camera nobody subscribes to is not rendered.
"""

from __future__ import annotations

import time
from typing import Any

from cambio import messages as m
from cambio.kinematics import JOINT_NAMES
from cambio.kinematics.body import BodyTracker
from cambio.messages import topics
from cambio.nodes.environment import EYE_CAMERA_PARAMS
from cambio.render import Renderer
from cambio.render.scene_message import scene_of_message
from cambio.runtime import Latest, Node, Param, ParamError, Pub, Sub


class EyesNode(Node):
    """Renders a share of a group's agents' eyes (see the module docstring)."""

    PUBLISHES = tuple(Pub(topics.agent_topic("*", topic(eye)), msg_type)
                      for eye in topics.EYES
                      for topic, msg_type in ((topics.image_topic, m.Image),
                                              (topics.depth_topic, m.Depth)))
    SUBSCRIBES = (Sub(topics.SCENE, m.Scene, Latest(1), handler="on_scene"),
                  Sub(topics.JOINT_STATES, m.JointState, Latest(1), handler="on_main_joints"),
                  Sub(topics.BODY_ODOMETRY, m.BodyOdometry, Latest(1), handler="on_odometry"),
                  Sub(topics.agent_topic("*", topics.JOINT_STATES), m.JointState, Latest(1),
                      when="one per agent of the scene"))
    PARAMS = (
        Param("index", int, 0, "this renderer's share: the agents whose place in the scene, "
              "modulo count, is index", min=0, live=False),
        Param("count", int, 1, "how many renderers share the agents", min=1, live=False),
        Param("rate_hz", float, 30.0, "render rate of each agent's eyes (Hz)", min=0.1,
              live=False),
        *EYE_CAMERA_PARAMS,
    )

    def __init__(self, name: str, **options: Any) -> None:
        super().__init__(name, **options)
        if self.params["index"] >= self.params["count"]:
            raise ParamError(f"parameter 'index' must be below 'count' ({self.params['count']}), "
                             f"got {self.params['index']}")
        if not self.params["near"] < self.params["far"]:
            raise ParamError("parameters 'near' and 'far' need near < far")
        self.renderer: Renderer | None = None
        self.share: list[str] = []
        self.body = BodyTracker()
        self._stamp = {"revision": 0, "scene_revision": -1}
        self._followed: set[str] = set()
        self._refused = -1  # the scene revision last refused (logged once)

    def on_start(self) -> None:
        # a pass that runs long (every agent moved at once, on a loaded machine) is made up
        # by the next, shorter ones: the agents get the rate asked for, not one tick less
        self.timer(self.params["rate_hz"], self.render, catch_up=2)

    def on_shutdown(self) -> None:
        if self.renderer is not None:
            self.renderer.release()

    def on_scene(self, msg: m.Scene) -> None:
        new_scene = self.renderer is None or msg.scene_revision != self._stamp["scene_revision"]
        if new_scene and not self._load(msg):
            return
        self._stamp = {"revision": msg.revision, "scene_revision": msg.scene_revision}

    def on_main_joints(self, msg: m.JointState) -> None:
        if self.renderer is not None:
            self.renderer.set_joints(_known(msg))
            self.renderer.set_eyelid(msg.eyelid)

    def on_odometry(self, msg: m.BodyOdometry) -> None:
        self.body.take(msg, time.time(), self.log)

    def on_agent_joints(self, agent: str, msg: m.JointState) -> None:
        r = self.renderer
        if r is not None and agent in r.avatar_joints and len(msg.name) == len(msg.position):
            r.set_joints(_known(msg), agent)
            r.set_eyelid(msg.eyelid, agent)

    def render(self) -> None:
        r, p = self.renderer, self.params
        if r is None:
            return
        r.set_base(self.body.at(time.time()).base)
        for agent in self.share:
            cams = r.avatar_eye_cameras(agent, p["width"], p["height"], p["fov_deg"], p["near"],
                                        p["far"])
            for eye, cam in cams.items():
                image_topic = topics.agent_topic(agent, topics.image_topic(eye))
                depth_topic = topics.agent_topic(agent, topics.depth_topic(eye))
                if not (self.has_subscribers(image_topic) or self.has_subscribers(depth_topic)):
                    continue
                rgb, depth, ids = r.render_ids(cam, show_self=True, hide=agent)
                header = m.Header(stamp=self.now())
                self.publish(image_topic, m.Image(header=header, camera=cam, image=rgb,
                                                  **self._stamp))
                self.publish(depth_topic, m.Depth(header=m.Header(stamp=header.stamp),
                                                  camera=cam, depth=depth, ids=ids,
                                                  **self._stamp))

    def _load(self, msg: m.Scene) -> bool:
        """A renderer of the scene of ``msg``; False (logged once) when the message cannot
        give one."""
        try:
            scene, agent = scene_of_message(msg)
        except ValueError as exc:
            if msg.scene_revision != self._refused:
                self._refused = msg.scene_revision
                self.log.error("/env/scene revision %d: %s; no eyes rendered from it",
                               msg.revision, exc)
            return False
        old = self.renderer
        self.renderer = Renderer(scene, agent.head if agent is not None else None)
        if old is not None:
            old.release()
        for av in scene.avatars:
            self.renderer.set_joints(av.joints, av.name)
        if agent is not None:
            self.renderer.set_joints(agent.joints)
        names = [av.name for av in scene.avatars]
        p = self.params
        self.share = [n for i, n in enumerate(names) if i % p["count"] == p["index"]]
        for name in names:
            if name not in self._followed:
                self._followed.add(name)
                self.subscribe(topics.agent_topic(name, topics.JOINT_STATES), m.JointState,
                               lambda state, name=name: self.on_agent_joints(name, state),
                               queue=Latest(1))
        self.log.info("scene revision %d: rendering the eyes of %s", msg.scene_revision,
                      ", ".join(self.share) or "no agent")
        return True


def _known(msg: m.JointState) -> dict[str, float]:
    return {n: p for n, p in zip(msg.name, msg.position, strict=False) if n in JOINT_NAMES}
