"""The viewer node: a live web page of the head and the graph, and a way to steer it.

Serves ``http://HOST:PORT/`` (``127.0.0.1:8080`` by default; port 0 picks a free one) and logs
that URL on start; a port in use stops the node (exit status 2) with a line naming it. The
page shows the overview and both eye images with the image centre and the fixation point
marked, each eye's depth, the fovea's eight images, the left eye's saliency map with its peaks,
the gaze state, the last recognition, every request made (by a page or anyone else on
``/attention/request``) with its outcome, plots of the joints and the eye errors over the last
``history_s`` seconds (kept by the node, so a page opened late has them too), and the graph's
nodes; a click on a camera view
asks to look at that pixel, and the page can ask for a scene object by name or a world point
and change the policy, the vergence source and the decision mode.

With a group of agents (``cambio launch meeting agents:=true``) the overview shows where each
agent looks: a line from its face to the point it fixates (or moves to), from each avatar's
``/<name>/gaze/state`` and the main agent's ``/gaze/state``; and the page's agent selector
shows one agent at a time (:meth:`ViewerNode.show_agent`): the topics below become that agent's
(``/bob/env/left/image``, ``/bob/gaze/state``, ...; the overview stays the scene's), a look
asked from the page is that agent's request, and the live parameters are its nodes'.

Subscribes (only once a browser is connected, for the images): ``/env/{left,right,overview}/
image`` and ``/env/{left,right}/depth`` (Latest 1), ``/perception/fovea`` (Latest 1),
``/perception/saliency`` (Latest 1; the left eye's maps),
``/head/joint_states`` (Latest 1), ``/gaze/state`` (keep all: every answer to a request),
``/decision/recognition`` (keep all), ``/env/scene`` (Latest 1), ``/attention/request``
(keep all: requests from anyone, listed with their outcomes).

Publishes ``/attention/request`` (AttentionRequest) for each look the page asks for, after
checking it: a pixel outside the camera's last image, a camera or object the graph does not
have, or a malformed message is answered with an error on that page, and nothing is sent.
What the page is told is worked out in :mod:`cambio.viewer.page` (requests and outcomes, the
plots' history, the gaze state, the objects' order); this node is its wiring.

Frames go to each browser latest-only (:mod:`cambio.viewer.server`), PNG-encoded in the
server's thread at most ``fps`` times a second and only while a browser is connected.
"""

from __future__ import annotations

import concurrent.futures
import math
import time
from typing import Any

import numpy as np
import zmq

from cambio import messages as m
from cambio.configuration import ConfigurationError
from cambio.messages import topics
from cambio.render.png import encode_png
from cambio.requests import (
    RequestArgumentError,
    new_request_id,
    parse_target,
    request_message,
)
from cambio.runtime import KeepAll, Latest, Node, Param, Pub, Sub, transport
from cambio.runtime.dispatch import Subscription
from cambio.runtime.operations import GetParam, ListNodes, SetParam, request
from cambio.runtime.priority import lower_priority
from cambio.viewer import page
from cambio.viewer.frames import depth_view, fovea_mosaic, saliency_view
from cambio.viewer.server import ViewerServer

from . import resolve_node_class

DEPTH_CAMERAS = topics.EYES
PAGE_OPEN = "once a browser has the page open"
LIVE_PARAMS = {  # page name -> (node type, parameter); choices are read from the node
    "policy": ("control", "policy"),
    "vergence_source": ("perception", "vergence_source"),
    "decision_mode": ("decision", "mode"),
}
REGISTRY_PERIOD_S = 1.0
SHOWN = "of the agent the page shows (the main agent's, or /<name>/... in a group)"
AGENT_TOPICS = ((topics.GAZE_STATE, m.GazeState, KeepAll()),
                (topics.JOINT_STATES, m.JointState, Latest(1)),
                (topics.RECOGNITION, m.Recognition, KeepAll()),
                (topics.ATTENTION_REQUEST, m.AttentionRequest, KeepAll()))
"""The topics of the agent shown (topic, type, queue), besides its images."""


class ViewerNode(Node):
    """The web viewer (see the module docstring)."""

    TYPE = "viewer"
    PUBLISHES = (Pub(topics.ATTENTION_REQUEST, m.AttentionRequest),
                 Pub(topics.agent_topic("*", topics.ATTENTION_REQUEST), m.AttentionRequest,
                     when="the looks asked for the agent of a group the page shows"))
    SUBSCRIBES = (Sub(topics.SCENE, m.Scene, Latest(1), handler="on_scene"),
                  *(Sub(topics.agent_topic(agent, topic), msg_type, queue, when=SHOWN)
                    for agent in ("", "*")
                    for topic, msg_type, queue in AGENT_TOPICS),
                  Sub(topics.image_topic("overview"), m.Image, Latest(1), when=PAGE_OPEN),
                  *(Sub(topics.agent_topic(agent, topic(cam)), msg_type, Latest(1),
                        when=f"{PAGE_OPEN}, of the agent shown")
                    for agent in ("", "*") for cam in DEPTH_CAMERAS
                    for topic, msg_type in ((topics.image_topic, m.Image),
                                            (topics.depth_topic, m.Depth))),
                  Sub(topics.agent_topic("*", topics.GAZE_STATE), m.GazeState, Latest(1),
                      when="one per avatar of the scene: the agents of a group"),
                  Sub(topics.FOVEA, m.Fovea, Latest(1), when=PAGE_OPEN),
                  Sub(topics.SALIENCY, m.Saliency, Latest(1), when=PAGE_OPEN))
    PARAMS = (
        Param("host", str, "127.0.0.1", "address to serve on (0.0.0.0: every interface)"),
        Param("port", int, 8080, "TCP port of the page (0: a free one)", min=0, max=65535),
        Param("fps", float, 15.0, "most frames a second per view sent to a browser",
              min=0.5, max=60.0),
        Param("history_s", float, 30.0, "seconds of joint and eye-error history the page plots "
              "(kept by the node, sent to a page when it opens)", min=1.0, max=600.0),
        Param("nice", int, 10, "how much lower than the graph's the viewer's CPU priority is "
              "(0-19), so that encoding frames never competes with rendering and control",
              min=0, max=19),
    )

    def __init__(self, name: str, **options: Any) -> None:
        super().__init__(name, **options)
        self._server: ViewerServer | None = None  # serving from on_start on
        self._joints = page.History(self.params["history_s"])
        self._errors = page.History(self.params["history_s"])
        self._joint_names: list[str] = []
        self._cameras: dict[str, m.CameraInfo] = {}
        self._scene_names: list[str] = []
        self._gaze: m.GazeState | None = None
        self._scene: m.Scene | None = None
        self._agent_gazes: dict[str, m.GazeState] = {}  # each agent of a group's, by name
        self._followed_agents: set[str] = set()  # the avatars whose gaze states are followed
        self._requests = page.RequestList()
        self._images_subscribed = False
        self.agent = ""  # the agent the page shows: "" the main agent, else a group's NAME
        self._agent_subs: list[Subscription] = []  # its topics' subscriptions
        self._agents: list[str] = []  # the group's agents, from the graph's nodes
        self._worker = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="viewer-graph")
        self._worker_ctx = zmq.Context()
        self._registry_busy = False

    @property
    def server(self) -> ViewerServer:
        """The page's server (on_start starts it before any callback can run)."""
        if self._server is None:
            raise RuntimeError("viewer: not serving")
        return self._server

    def on_start(self) -> None:
        p = self.params
        lower_priority(p["nice"])
        self._server = ViewerServer(p["host"], p["port"], p["fps"], welcome=self._welcome)
        try:
            self._server.start()
        except TimeoutError:
            raise
        except OSError as exc:  # its port in use, or a host it cannot listen on
            raise ConfigurationError(exc.strerror or str(exc)) from exc
        self.log.info("viewer at %s", self._server.url)
        self.show_agent("")
        self.timer(50.0, self.serve_pages)
        self.timer(1.0 / REGISTRY_PERIOD_S, self.read_graph)

    def on_shutdown(self) -> None:
        if self._server is not None:
            self._server.stop()
        self._worker.shutdown(wait=True, cancel_futures=True)
        self._worker_ctx.destroy(linger=0)

    # ---------------------------------------------------------------- graph -> page
    def _welcome(self) -> list[dict]:
        """What a page gets first (called in the server's thread): the plots' history and the
        requests listed so far."""
        return [{"type": "hello", "history_s": self.params["history_s"],
                 "joint_names": list(self._joint_names), "joints": self._joints.samples(),
                 "eye_errors": self._errors.samples(), "requests": self._requests.listed()}]

    def show_agent(self, agent: str) -> None:
        """Show agent ``agent`` ("" the main agent): its eyes, depth, fovea, saliency, gaze
        state, joints, recognitions and requests, with the plots and the list started anew;
        the overview stays the scene's."""
        for sub in self._agent_subs:
            self.unsubscribe(sub)
        self.agent = agent
        self._joints = page.History(self.params["history_s"])
        self._errors = page.History(self.params["history_s"])
        self._requests = page.RequestList()
        self._gaze = None
        self._cameras = {c: info for c, info in self._cameras.items() if c == "overview"}
        own = {topics.GAZE_STATE: self.on_gaze, topics.JOINT_STATES: self.on_joints,
               topics.RECOGNITION: self.on_recognition, topics.ATTENTION_REQUEST: self.on_request}
        self._agent_subs = [self.subscribe(topics.agent_topic(agent, topic), msg_type,
                                           own[topic], queue=queue)
                            for topic, msg_type, queue in AGENT_TOPICS]
        if self._images_subscribed:
            self._subscribe_agent_images()
        if self._server is not None:
            self.server.set_state("agent", {"name": agent})
            self._send(self._welcome())  # every page: the new agent's (empty) history

    def _subscribe_images(self) -> None:
        self.subscribe(topics.image_topic("overview"), m.Image,
                       lambda msg: self.on_image("overview", msg), queue=Latest(1))
        self._images_subscribed = True
        self._subscribe_agent_images()

    def _subscribe_agent_images(self) -> None:
        a = self.agent
        for camera in DEPTH_CAMERAS:
            self._agent_subs.append(self.subscribe(
                topics.agent_topic(a, topics.image_topic(camera)), m.Image,
                lambda msg, c=camera: self.on_image(c, msg), queue=Latest(1)))
            self._agent_subs.append(self.subscribe(
                topics.agent_topic(a, topics.depth_topic(camera)), m.Depth,
                lambda msg, c=camera: self.on_depth(c, msg), queue=Latest(1)))
        self._agent_subs.append(self.subscribe(topics.agent_topic(a, topics.FOVEA), m.Fovea,
                                               self.on_fovea, queue=Latest(1)))
        self._agent_subs.append(self.subscribe(topics.agent_topic(a, topics.SALIENCY),
                                               m.Saliency, self.on_saliency, queue=Latest(1)))

    def on_image(self, camera: str, msg: m.Image) -> None:
        self._cameras[camera] = msg.camera
        image = msg.image
        self.server.set_frame(camera, lambda: encode_png(np.ascontiguousarray(image)))
        self._publish_marks()

    def on_depth(self, camera: str, msg: m.Depth) -> None:
        depth = msg.depth
        self.server.set_frame(f"{camera}_depth", lambda: encode_png(depth_view(depth)))

    def on_fovea(self, msg: m.Fovea) -> None:
        images = msg.images
        self.server.set_frame("fovea", lambda: encode_png(fovea_mosaic(images)))

    def on_saliency(self, msg: m.Saliency) -> None:
        if msg.camera.name != "left":
            return
        smap, cell = msg.map, max(int(round(msg.cell_px)), 1)
        peaks = np.asarray(msg.peaks, float).reshape(-1, 3)
        self.server.set_frame("saliency", lambda: encode_png(saliency_view(smap, cell, peaks)))

    def on_joints(self, msg: m.JointState) -> None:
        self._joint_names = list(msg.name)
        self._joints.add(msg.header.stamp, *page.joints_sample(msg))
        self.server.set_state("joints", {"t": msg.header.stamp, "name": list(msg.name),
                                         "position": [float(x) for x in msg.position]})

    def on_recognition(self, msg: m.Recognition) -> None:
        self.server.set_state("recognition", {
            "label": msg.label, "activation": float(msg.activation), "learned": msg.learned,
            "object": msg.object, "request_id": msg.request_id, "tries": msg.tries})

    def on_scene(self, msg: m.Scene) -> None:
        self._scene = msg
        for obj in msg.objects:
            if (obj.shape == "avatar" and obj.id != m.SELF_ID
                    and obj.name not in self._followed_agents):
                self._followed_agents.add(obj.name)
                self.subscribe(topics.agent_topic(obj.name, topics.GAZE_STATE), m.GazeState,
                               lambda state, name=obj.name: self.on_agent_gaze(name, state),
                               queue=Latest(1))
        self._scene_names = page.object_order(msg.objects)
        self.server.set_state("scene", {"objects": self._scene_names, "revision": msg.revision})

    def on_agent_gaze(self, name: str, msg: m.GazeState) -> None:
        """An agent of a group's gaze state: its line of sight on the overview."""
        self._agent_gazes[name] = msg

    def on_gaze(self, msg: m.GazeState) -> None:
        self._gaze = msg
        if msg.eye_error:  # perception's states carry none
            self._errors.add(msg.header.stamp, *page.eye_error_sample(msg))
        self.server.set_state("gaze", page.gaze_view(msg))
        self._send(self._requests.on_state(msg, time.monotonic()))
        self._publish_marks()

    def on_request(self, msg: m.AttentionRequest) -> None:
        self._send(self._requests.requested(msg.request_id, page.request_text(msg), page.TOPIC,
                                            time.monotonic()))

    def _send(self, events: list[dict]) -> None:
        for event in events:
            self.server.send_event(event)

    def _publish_marks(self) -> None:
        """Per camera: its size, the image centre and the fixation point's pixel (or None)."""
        fixation = None if self._gaze is None else _finite(self._gaze.fixation)
        marks = {}
        for camera, info in self._cameras.items():
            marks[camera] = {"width": info.width, "height": info.height,
                             "center": [info.width / 2.0, info.height / 2.0],
                             "fixation": page.pixel_of(fixation, info)}
        overview = self._cameras.get("overview")
        if overview is not None:
            gazes = dict(self._agent_gazes)
            main = [o.name for o in self._scene.objects if o.id == m.SELF_ID] if self._scene else []
            if main and self._gaze is not None:
                gazes[main[0]] = self._gaze  # the main agent, an agent of the group too
            marks["overview"]["sight"] = page.sight_lines(self._scene, gazes, overview)
            # the scene the lines start from: a page (or a test) can match them to it
            marks["overview"]["scene_stamp"] = self._scene.header.stamp if self._scene else None
        self.server.set_state("marks", {"cameras": marks})

    # ---------------------------------------------------------------- page -> graph
    def serve_pages(self) -> None:
        if not self._images_subscribed and self.server.browsers():
            self._subscribe_images()
        for browser, command in self.server.commands():
            try:
                self._command(browser, command)
            except (RequestArgumentError, ValueError) as exc:
                self.server.send_event({"type": "error", "message": str(exc),
                                        "command": _echo(command)}, browser)

    def _command(self, browser: int, command: Any) -> None:
        if isinstance(command, ValueError):
            raise command
        if not isinstance(command, dict):
            raise ValueError(f"expected a JSON object with an 'op', got {_echo(command)}")
        op = command.get("op")
        if op == "look":
            self._look(command)
        elif op == "set_param":
            self._set_live_param(browser, command)
        elif op == "agent":
            name = command.get("name")
            if name != "" and name not in self._agents:
                raise ValueError(f"no agent {_echo(name)} in the graph (agents: "
                                 f"{', '.join(self._agents) or 'none but the main one'})")
            self.show_agent(name)
        else:
            raise ValueError(f"unknown op {op!r} (expected 'look', 'set_param' or 'agent')")

    def _look(self, command: dict) -> None:
        target = {k: v for k, v in command.items() if k != "op"}
        spec = parse_target(target, where="look")
        if spec.kind == "pixel":
            info = self._cameras.get(spec.camera)
            if info is None:
                raise ValueError(f"no image from the {spec.camera} camera yet")
            u, v = spec.pixel
            if not (0.0 <= u < info.width and 0.0 <= v < info.height):
                raise ValueError(f"pixel ({u:g}, {v:g}) is outside the {spec.camera} image "
                                 f"({info.width}×{info.height}: 0 <= u < {info.width}, "
                                 f"0 <= v < {info.height})")
        if spec.kind == "object" and spec.object not in self._scene_names:
            raise ValueError(f"no object {spec.object!r} in the scene (objects: "
                             f"{', '.join(self._scene_names) or 'none received yet'})")
        rid = new_request_id()
        topic, msg = request_message(spec, rid, direct=False)
        self._send(self._requests.requested(rid, spec.describe(), page.PAGE, time.monotonic()))
        self.publish(topics.agent_topic(self.agent, topic), msg)  # the agent shown looks

    def _set_live_param(self, browser: int, command: dict) -> None:
        name, value = command.get("name"), command.get("value")
        if name not in LIVE_PARAMS:
            raise ValueError(f"no live parameter {name!r} (known: {', '.join(LIVE_PARAMS)})")
        if not isinstance(value, str) or not value:
            raise ValueError(f"{name}: expected a non-empty string value, got {_echo(value)}")
        self._worker.submit(self._set_remote, browser, name, value)

    # ---------------------------------------------------------------- worker thread
    def read_graph(self) -> None:
        if not self._registry_busy and self.server.browsers():
            self._registry_busy = True
            self._worker.submit(self._read_registry)

    def _graph(self) -> dict[str, dict]:
        reply = request(self._worker_ctx, self.master, ListNodes(), timeout_s=1.0)
        return {n: e for n, e in reply.get("nodes", {}).items()
                if isinstance(e, dict) and e.get("type") != "client"}

    def _node_of_type(self, nodes: dict[str, dict], node_type: str) -> tuple[str, dict] | None:
        """The shown agent's node of ``node_type`` (``bob/control``; ``control`` for the main
        agent), else the first of that type outside any group's agent."""
        prefix = f"{self.agent}/" if self.agent else ""
        found = sorted((n, e) for n, e in nodes.items() if e.get("type") == node_type
                       and n.startswith(prefix) and (prefix or n.split("/")[0] not in
                                                     self._agents))
        return found[0] if found else None

    def _read_registry(self) -> None:
        try:
            nodes = self._graph()
            rows = [{"name": n, "type": e.get("type", ""), "pid": e.get("pid"),
                     "state": e.get("state", "running"),
                     "heartbeat_age_s": e.get("heartbeat_age_s")}
                    for n, e in sorted(nodes.items())]
            self.server.set_state("nodes", {"nodes": rows})
            self._agents = sorted({n.split("/")[0] for n, e in nodes.items()
                                   if e.get("type") == "control" and n.count("/") == 1})
            # the agent shown is the node thread's to say ("agent" state, show_agent): this
            # thread's view of it may be stale by the time the page reads it
            self.server.set_state("agents", {"agents": self._agents})
            params = {}
            for key, (node_type, param) in LIVE_PARAMS.items():
                found = self._node_of_type(nodes, node_type)
                if found is None:
                    continue
                reply = request(self._worker_ctx, found[1]["control"], GetParam(param),
                                timeout_s=1.0)
                if "value" in reply:
                    params[key] = {"node": found[0], "value": reply["value"],
                                   "choices": _choices(node_type, param)}
            self.server.set_state("params", {"params": params})
        except (transport.RequestTimeout, zmq.ZMQError) as exc:
            self.log.debug("registry read failed: %s", exc)
        finally:
            self._registry_busy = False

    def _set_remote(self, browser: int, name: str, value: str) -> None:
        node_type, param = LIVE_PARAMS[name]
        try:
            found = self._node_of_type(self._graph(), node_type)
            if found is None:
                raise LookupError(f"no {node_type} node in the graph to set {name} on")
            reply = request(self._worker_ctx, found[1]["control"], SetParam(param, value))
        except (transport.RequestTimeout, LookupError, zmq.ZMQError) as exc:
            reply = {"error": str(exc)}
        if "error" in reply:
            self.server.send_event({"type": "error", "message": f"{name}: {reply['error']}",
                                    "command": {"op": "set_param", "name": name,
                                                "value": value}}, browser)
            return
        self.server.send_event({"type": "param", "name": name, "value": reply.get("value")})
        self._read_registry()


def _choices(node_type: str, param: str) -> list[str]:
    """The declared choices of a node type's parameter (empty when it declares none)."""
    declared = {p.name: p for p in resolve_node_class(node_type).PARAMS}
    return list(declared[param].choices or ())


def _finite(point: list[float] | None) -> list[float] | None:
    if point is None or not all(math.isfinite(v) for v in point):
        return None
    return [float(v) for v in point]


def _echo(value: Any) -> Any:
    """A short, JSON-safe rendering of what a page sent, for its error message."""
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."

