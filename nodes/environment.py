"""The environment node: the world the agent sees (thesis' Modelo do Ambiente).

Holds a scene (primitives and other agents' heads) and renders it headless with moderngl from
the agent's two eyes and from an overview camera.

Subscribes:
- ``/head/joint_states`` (JointState, latest only): the agent's joints (rad); the eye cameras
  follow them by forward kinematics. A change triggers a render right away (at most
  ``max_rate_hz``), otherwise the eyes render at ``rate_hz``. Its ``eyelid`` closes the lids
  of the agent's own avatar (seen by the overview), never its eye cameras.
- ``/avatars/<name>/joint_states`` for each avatar of the scene: that head's joints (rad) and
  eyelid opening, drawn on its eyes.
- ``/<name>/head/joint_states`` instead, with ``agents`` (a group, ``cambio launch meeting
  agents:=true``): each avatar is an agent of its own, whose control node moves it.
- ``/body/odometry`` (BodyOdometry, latest only): the agent's body; the eyes, the body camera
  and the agent's own avatar sit on it (world → body → neck → eyes), its pose extrapolated to
  each render's time (:class:`cambio.kinematics.body.BodyTracker`: a refused message is logged
  and ignored; none yet = the body at the world origin). A new pose triggers a render as a
  joint change does.

Publishes:
- ``/env/{left,right,overview}/image`` (Image: H×W×3 uint8 RGB) and ``/env/{...}/depth``
  (Depth: H×W float32, metres along the optical axis, ``inf`` on background, and the
  object-identity image ``ids`` of the same render pass: H×W uint16, each pixel's object id),
  each with its camera's intrinsics and world pose (CameraInfo). A camera nobody subscribes to
  is not rendered.
- ``/env/body/depth`` (Depth with ids; no colour image): the body camera
  (``topics.BODY_CAMERA``), at the body's origin, level, looking along the body's +x
  (``body_camera_*`` parameters: 128×64 pixels, 100° horizontal FOV), rendered with the eyes
  when subscribed. It does not see the agent's own head.
- ``/env/scene`` (Scene) on start, on every change and at ``scene_rate_hz``: the one source of
  the scene for the other nodes. The objects (id, shape, pose, sizes in metres: sphere
  [radius], box [x, y, z], cylinder [radius, height], plane [x, y]) and the avatars (shape
  ``avatar``, position = the point between its eyes, pose = the neck pivot's, head
  description and current joints); the id → name table of the identity images.

With ``agents``, for each avatar ``<name>`` of the scene (an agent of the group): its seat on
``/<name>/body/odometry`` (BodyOdometry, at :data:`SEAT_RATE_HZ`: an agent's avatar sits
upright at floor height). Its eyes are rendered by the eyes nodes (``nodes/eyes.py``), fed by
``/env/scene``. The agent itself is in
``/env/scene`` too, as the avatar ``agent_name`` (its id :data:`cambio.messages.SELF_ID`), so
the others can see and name it. Every agent has the agent's head description (``head``). An
agent's moves change no world revision: ``/env/scene`` shows them at
:data:`AGENTS_SCENE_RATE_HZ`.

World revision: a counter that goes up at every change of what the cameras look at (a scene
loaded, an avatar's joints changed). ``/env/scene`` carries it (``revision``, and
``scene_revision``: the revision at which the scene was loaded) and is sent at once on each
change, before any frame of the new revision; every image and depth image carries the
revision it shows, so a reader can wait for frames rendered after a change.

Parameters take effect on ``cambio param set`` (``scene`` and ``head`` reload the scene; the
new scene reaches every node through ``/env/scene``), except the rates, which are read at
start.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Any

import numpy as np

from cambio import messages as m
from cambio.configuration import ConfigurationError
from cambio.kinematics import JOINT_NAMES, HeadDescription
from cambio.kinematics.body import BodyTracker
from cambio.messages import topics
from cambio.render import Renderer, Scene, SceneError, load_scene
from cambio.render.renderer import SELF_COLOR, SELF_IRIS
from cambio.render.scene import AvatarSpec
from cambio.render.scene_message import scene_message
from cambio.runtime import Latest, Node, Param, ParamError, Pub, Sub

SCENE_PARAMS = ("scene", "head")
SEAT_RATE_HZ = 2.0
"""How often each agent's seat (``/<name>/body/odometry``) is published (Hz)."""
AGENTS_SCENE_RATE_HZ = 2.0
"""How often ``/env/scene`` is republished while agents move (Hz): their faces' positions."""


def load_setup(scene: str, head: str) -> tuple[Scene, HeadDescription]:
    """The scene and the agent's head description from file paths ('' = the defaults; a bare
    scene name such as ``meeting`` is a packaged scene)."""
    loaded = load_scene(scene)
    try:
        description = HeadDescription.load(head) if head else HeadDescription()
    except ConfigurationError as exc:  # names the file
        raise SceneError(f"head description {exc}") from exc
    return loaded, description


EYE_CAMERA_PARAMS = (
    Param("width", int, 256, "eye image width (pixels)", min=8, max=4096),
    Param("height", int, 256, "eye image height (pixels)", min=8, max=4096),
    Param("fov_deg", float, 60.0, "eye cameras' horizontal field of view (deg)",
          min=1.0, max=170.0),
    Param("near", float, 0.05, "near clip plane (m)", min=1e-3),
    Param("far", float, 30.0, "far clip plane (m)", min=0.1),
)
"""The eye cameras' parameters, the environment's and each eyes node's (nodes/eyes.py)."""


class EnvironmentNode(Node):
    PUBLISHES = (*(Pub(topics.image_topic(cam), m.Image) for cam in topics.CAMERAS),
                 *(Pub(topics.depth_topic(cam), m.Depth) for cam in topics.CAMERAS),
                 Pub(topics.depth_topic(topics.BODY_CAMERA), m.Depth),
                 Pub(topics.SCENE, m.Scene),
                 Pub(topics.agent_topic("*", topics.BODY_ODOMETRY), m.BodyOdometry,
                     when="with agents"))
    SUBSCRIBES = (Sub(topics.JOINT_STATES, m.JointState, Latest(1), handler="on_joints"),
                  Sub(topics.BODY_ODOMETRY, m.BodyOdometry, Latest(1), handler="on_odometry"),
                  Sub(topics.avatar_joint_states("*"), m.JointState, Latest(1),
                      when="one per avatar of the scene"),
                  Sub(topics.agent_topic("*", topics.JOINT_STATES), m.JointState, Latest(1),
                      when="with agents, one per avatar of the scene"))
    """Renders the scene from the agent's eyes and an overview camera (see module docstring)."""

    PARAMS = (
        Param("scene", str, "", "the graph's scene: a file (YAML) or packaged scene name, '' = "
              "the default scene; other nodes take it from /env/scene"),
        Param("head", str, "", "head description (YAML); '' = the default head"),
        Param("rate_hz", float, 30.0, "eye-camera render rate without joint changes (Hz)",
              min=0.1, live=False),
        Param("max_rate_hz", float, 60.0, "upper bound on renders triggered by joint states (Hz)",
              min=0.1, live=False),
        *EYE_CAMERA_PARAMS,
        Param("overview_rate_hz", float, 10.0, "overview render rate (Hz); 0 = off", min=0.0,
              live=False),
        Param("overview_width", int, 0, "overview width (pixels); 0 = the scene file's", min=0),
        Param("overview_height", int, 0, "overview height (pixels); 0 = the scene file's", min=0),
        Param("overview_fov_deg", float, 0.0, "overview FOV (deg); 0 = the scene file's",
              min=0.0, max=170.0),
        Param("overview_position", list, [], "overview camera position [x, y, z] (m); "
              "[] = the scene file's"),
        Param("overview_look_at", list, [], "point the overview camera looks at [x, y, z] (m); "
              "[] = the scene file's"),
        Param("scene_rate_hz", float, 1.0, "rate of /env/scene (Hz)", min=0.01, live=False),
        Param("body_camera_width", int, 128, "body camera width (pixels)", min=8, max=4096),
        Param("body_camera_height", int, 64, "body camera height (pixels)", min=8, max=4096),
        Param("body_camera_fov_deg", float, 100.0, "body camera's horizontal field of view "
              "(deg)", min=1.0, max=170.0),
        Param("real_cameras", str, "", "calibration file of real eye cameras: when set, the "
              "camera node publishes the eye images and this node renders the overview only"),
        Param("agents", bool, False, "every avatar of the scene is an agent of a group, moved "
              "by its own control node on /<name>/head/joint_states (its eyes: the eyes nodes)",
              live=False),
        Param("agent_name", str, "agent", "with agents: the agent's own name in /env/scene "
              "(the others see and name it)", live=False),
    )

    @property
    def renderer(self) -> Renderer:
        """The loaded scene's renderer (on_start loads one before any callback can run)."""
        if self._renderer is None:
            raise RuntimeError("environment: no scene is loaded")
        return self._renderer

    def __init__(self, name: str, **options: Any) -> None:
        super().__init__(name, **options)
        self._renderer: Renderer | None = None
        self.revision = 0
        self.scene_revision = 0
        self._announce = False  # scene changes are published once /env/scene is advertised
        self._overview: m.CameraInfo | None = None  # on_start sets it from the loaded scene
        self._clip = (self.params["near"], self.params["far"])  # checked by on_start
        self._dirty = True
        self._last_eyes = 0.0
        self._warned: set[str] = set()
        self.body = BodyTracker()
        self._avatar_subs: set[str] = set()
        self._agents: list[str] = []  # the avatars that are agents (with ``agents``)
        self._agents_moved = False  # since /env/scene was last published

    def on_start(self) -> None:
        self._load()
        self._overview = self._overview_camera()
        self._clip = _clip_planes(self.params)
        self._announce = True
        self._subscribe_avatars()
        self.timer(self.params["rate_hz"], self._periodic)
        self.timer(self.params["max_rate_hz"], self._catch_up)
        if self.params["overview_rate_hz"] > 0:
            self.timer(self.params["overview_rate_hz"], self.render_overview)
        self.timer(self.params["scene_rate_hz"], self.publish_scene)
        if self.params["agents"]:
            self.timer(SEAT_RATE_HZ, self.publish_seats)
            self.timer(AGENTS_SCENE_RATE_HZ, self._agents_scene)
        self.publish_scene()

    def on_param_changed(self, name: str, value: object) -> None:
        if name in SCENE_PARAMS:
            try:
                self._load()
            except SceneError as exc:
                raise ValueError(f"keeping the current scene: {exc}") from None
            self._subscribe_avatars()
        if name in ("near", "far"):
            try:
                self._clip = _clip_planes(self.params)
            except ValueError as exc:
                raise ValueError(f"keeping near, far = {self._clip}: {exc}") from None
        if name in SCENE_PARAMS or name.startswith("overview_"):
            try:
                self._overview = self._overview_camera()
            except ValueError as exc:
                raise ValueError(f"keeping the current overview camera: {exc}") from None
        self._dirty = True

    def on_shutdown(self) -> None:
        if self._renderer is not None:
            self._renderer.release()

    # --- inputs ----------------------------------------------------------------------------

    def on_joints(self, msg: m.JointState, avatar: str | None = None) -> None:
        """Joint positions of the agent (``avatar`` None) or of an avatar; renders on change."""
        if avatar is not None and avatar not in self.renderer.avatar_joints:
            return  # an avatar of a scene replaced since
        if self.params["agents"] and avatar in self._agents:
            self._on_agent_joints(msg, avatar)
            return
        who = avatar or "the agent"
        if len(msg.name) != len(msg.position):
            self._warn(who, f"joint state for {who} has {len(msg.name)} names but "
                            f"{len(msg.position)} positions; ignored")
            return
        known = {n: p for n, p in zip(msg.name, msg.position, strict=True) if n in JOINT_NAMES}
        if len(known) < len(msg.name):
            self._warn(who, f"joint state for {who}: ignoring unknown joints "
                            f"{sorted(set(msg.name) - set(JOINT_NAMES))}")
        current = self.renderer.joints if avatar is None else self.renderer.avatar_joints[avatar]
        before = (dict(current), self._avatar_eyelid(avatar))
        self.renderer.set_joints(known, avatar)
        self.renderer.set_eyelid(msg.eyelid, avatar)  # checked in [0, 1] on decode
        if (current, self._avatar_eyelid(avatar)) != before:
            self._dirty = True
            if avatar is not None:
                self._changed()
            elif self.params["agents"]:  # the agent is an avatar of /env/scene for the others
                self._agents_moved = True
            if time.monotonic() - self._last_eyes >= 0.9 / self.params["max_rate_hz"]:
                self.render_eyes()

    def _on_agent_joints(self, msg: m.JointState, agent: str) -> None:
        """An agent's own joints: its avatar moves (no new world revision: agents move all
        the time), seen in the next renders and in /env/scene within half a second."""
        if len(msg.name) != len(msg.position):
            self._warn(agent, f"joint state for agent {agent} has {len(msg.name)} names but "
                              f"{len(msg.position)} positions; ignored")
            return
        joints = {n: p for n, p in zip(msg.name, msg.position, strict=True) if n in JOINT_NAMES}
        before = (dict(self.renderer.avatar_joints[agent]), self._avatar_eyelid(agent))
        self.renderer.set_joints(joints, agent)
        self.renderer.set_eyelid(msg.eyelid, agent)
        if (self.renderer.avatar_joints[agent], self._avatar_eyelid(agent)) != before:
            self._agents_moved = True

    def _avatar_eyelid(self, avatar: str | None) -> float | None:
        """An avatar's lids' opening; None for the agent, whose own lids change nothing its
        eye cameras see (the overview shows them at its next render)."""
        return None if avatar is None else self.renderer.avatar_eyelids[avatar]

    def on_odometry(self, msg: m.BodyOdometry) -> None:
        """The body's pose: the eyes move with it, rendered at once (at most ``max_rate_hz``);
        a body standing where it stood changes nothing."""
        before = self.body.latest
        if not self.body.take(msg, time.time(), self.log) or self.body.latest == before:
            return
        self._dirty = True
        self._agents_moved = self.params["agents"] or self._agents_moved
        if time.monotonic() - self._last_eyes >= 0.9 / self.params["max_rate_hz"]:
            self.render_eyes()

    # --- outputs ---------------------------------------------------------------------------

    def _periodic(self) -> None:
        # skip when a joint-state change rendered less than half a period ago
        if time.monotonic() - self._last_eyes >= 0.5 / self.params["rate_hz"]:
            self.render_eyes()


    def publish_seats(self) -> None:
        """Each agent's seat, as its body's odometry: where its control and decision are."""
        for agent in self._agents:
            base = self.renderer.scene.avatar(agent).base
            self.publish(topics.agent_topic(agent, topics.BODY_ODOMETRY), m.BodyOdometry(
                x=float(base[0, 3]), y=float(base[1, 3]),
                yaw=math.atan2(float(base[1, 0]), float(base[0, 0]))))

    def _agents_scene(self) -> None:
        if self._agents_moved:
            self.publish_scene()

    def _catch_up(self) -> None:
        if self._dirty:
            self.render_eyes()

    def render_overview(self) -> None:
        if self._overview is not None and self._wanted("overview"):
            self.renderer.set_base(self.body.at(time.time()).base)
            self._publish("overview", self._overview, show_self=True)

    def render_eyes(self) -> None:
        """Render and publish both eye cameras at the current joint positions and body pose,
        and the body camera when subscribed."""
        self._last_eyes = time.monotonic()
        self._dirty = False
        p = self.params
        self.renderer.set_base(self.body.at(time.time()).base)
        cams = self.renderer.eye_cameras(p["width"], p["height"], p["fov_deg"], *self._clip)
        for eye, cam in cams.items():
            if self._wanted(eye):
                self._publish(eye, cam, show_self=False)
        if self.has_subscribers(topics.depth_topic(topics.BODY_CAMERA)):
            self._publish_body_depth()

    def _publish_body_depth(self) -> None:
        p = self.params
        try:
            cam = self.renderer.body_camera(p["body_camera_width"], p["body_camera_height"],
                                            p["body_camera_fov_deg"], *self._clip)
        except ValueError as exc:
            self._warn("body camera", f"body camera not rendered: {exc}")
            return
        _, depth, ids = self.renderer.render_ids(cam, show_self=False)
        self.publish(topics.depth_topic(topics.BODY_CAMERA),
                     m.Depth(camera=cam, depth=depth, ids=ids, revision=self.revision,
                             scene_revision=self.scene_revision))

    def publish_scene(self) -> None:
        self._agents_moved = False
        agent = None
        if self.params["agents"]:
            r = self.renderer
            agent = AvatarSpec(name=self.params["agent_name"], base=self.body.at(time.time()).base,
                               head=r.head, joints=dict(r.joints), color=SELF_COLOR,
                               iris_color=SELF_IRIS)
        self.publish(topics.SCENE, scene_message(self.renderer.scene, self.renderer.avatar_joints,
                                                 self.revision, self.scene_revision, agent))

    # --- internals -------------------------------------------------------------------------

    def _load(self) -> None:
        scene, head = load_setup(self.params["scene"], self.params["head"])
        if self.params["agents"]:
            scene, self._agents = agents_of(scene, head, self.params["agent_name"], self.log)
        old = self._renderer
        self._renderer = Renderer(scene, head)
        if old is not None:
            self.renderer.joints.update(old.joints)
            self.renderer.eyelid = old.eyelid
            old.release()
        self._changed(new_scene=True)
        self.log.info("scene %s: %d objects, avatars %s", self.params["scene"] or "(default)",
                      len(scene.objects), [a.name for a in scene.avatars])

    def _subscribe_avatars(self) -> None:
        for av in self.renderer.scene.avatars:
            if av.name not in self._avatar_subs:
                self._avatar_subs.add(av.name)
                topic = (topics.agent_topic(av.name, topics.JOINT_STATES)
                         if av.name in self._agents else topics.avatar_joint_states(av.name))
                self.subscribe(topic, m.JointState,
                               lambda msg, name=av.name: self.on_joints(msg, name),
                               queue=Latest(1))

    def _overview_camera(self) -> m.CameraInfo:
        """The overview camera the ``overview_*`` parameters describe; ParamError when they
        describe none (a point that is not [x, y, z], a size this GL cannot render)."""
        p = self.params
        position = _point(p["overview_position"], "overview_position")
        target = _point(p["overview_look_at"], "overview_look_at")
        try:
            return self.renderer.overview_camera(p["overview_width"] or None,
                                                 p["overview_height"] or None,
                                                 p["overview_fov_deg"] or None, position, target)
        except ValueError as exc:
            raise ParamError(str(exc)) from exc

    def _wanted(self, camera: str) -> bool:
        if camera in topics.EYES and self.params["real_cameras"]:
            return False  # the real cameras' node owns the eye topics
        return (self.has_subscribers(topics.image_topic(camera))
                or self.has_subscribers(topics.depth_topic(camera)))

    def _changed(self, new_scene: bool = False) -> None:
        """What the cameras look at changed: a new world revision, announced at once."""
        self.revision += 1
        if new_scene:
            self.scene_revision = self.revision
        if self._announce:
            self.publish_scene()

    def _publish(self, name: str, cam: m.CameraInfo, show_self: bool) -> None:
        rgb, depth, ids = self.renderer.render_ids(cam, show_self=show_self)
        # one stamp for the image and the depth image of one render: readers pair them by it
        stamp = dict(revision=self.revision, scene_revision=self.scene_revision)
        now = self.now()
        self.publish(topics.image_topic(name), m.Image(header=m.Header(stamp=now), camera=cam,
                                                       image=rgb, **stamp))
        self.publish(topics.depth_topic(name), m.Depth(header=m.Header(stamp=now), camera=cam,
                                                       depth=depth, ids=ids, **stamp))

    def _warn(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.log.warning("%s", text)


def agents_of(scene: Scene, head: HeadDescription, agent_name: str,
              log: logging.Logger) -> tuple[Scene, list[str]]:
    """``scene`` with each avatar an agent of the group: the agent's head description
    ``head`` on each (control moves them with it), and the names of those that can be
    agents. An avatar not seated upright at floor height (z = 0, turned about +z only) has no
    body odometry to give its nodes: it stays a puppet, with an error naming it."""
    if agent_name in {av.name for av in scene.avatars} | {o.name for o in scene.objects}:
        raise SceneError(f"agent_name {agent_name!r} is already the name of something in the "
                         "scene: the agent needs a name of its own among the participants")
    avatars, agents = [], []
    for av in scene.avatars:
        upright = (abs(av.base[2, 3]) < 1e-9 and np.allclose(av.base[2, :3], (0, 0, 1))
                   and np.allclose(av.base[:2, 2], 0))
        if not upright:
            log.error("avatar %s cannot be an agent: its seat is not upright at floor height "
                      "(z = 0 m, turned about +z only); it stays a puppet "
                      "(/avatars/%s/joint_states)", av.name, av.name)
            avatars.append(av)
            continue
        agents.append(av.name)
        avatars.append(dataclasses.replace(av, head=head))
    return dataclasses.replace(scene, avatars=tuple(avatars)), agents


def _point(value: list, name: str) -> list[float] | None:
    """A parameter's [x, y, z] (m), or None when empty."""
    if not value:
        return None
    if len(value) != 3 or not all(isinstance(v, int | float) and math.isfinite(v) for v in value):
        raise ParamError(f"parameter {name!r} must be [x, y, z] in metres, got {value!r}")
    return [float(v) for v in value]


def _clip_planes(params: dict) -> tuple[float, float]:
    """The eye cameras' (near, far) clip planes (m), checked."""
    near, far = params["near"], params["far"]
    if not near < far:
        raise ParamError(f"parameters 'near' and 'far' need near < far, got {near} and {far} m")
    return near, far
