"""The perception node (thesis' Percepção Visual): fovea, features and attention targets.

Subscribes:
- ``/attention/request`` (AttentionRequest, keep all): where to look — a pixel of a named
  camera, a world point (m) or a scene object's name.
- ``/env/{left,right,overview}/image`` and ``/depth`` (Image, Depth; latest only): the eyes'
  and the overview camera's frames, with intrinsics and world pose. The overview's only while
  ``object_cameras`` names it, or for ``overview_hold_s`` after a request on one of its pixels
  (such a request waits for its first frame): nobody renders an overview nobody uses.
- ``/env/scene`` (Scene, latest only): the objects' names, ids, centres and sizes, and the
  world revision.
- ``/gaze/state`` (GazeState, keep all): control's progress; a ``motion_done`` event (or a
  change to ``fixated``) is a fixation, after which the next pair of eye images is analysed.
- ``/camera/state`` (CameraState, latest only): real cameras' health (the camera node); their
  presence makes ``vergence_source: auto`` use disparity.

Publishes:
- ``/gaze/target`` (GazeTarget): the world point (m) a request resolves to, with the name of
  the object it lies on (``object``, from the object-identity image; Z-buffer path).
- ``/gaze/state`` (GazeState) with phase ``no_surface`` or ``invalid`` and the reason, for a
  request that resolves to nothing (background, outside the image, stale or missing depth,
  unknown object...); nothing is sent to control then. A request whose depth image, image or
  scene has not arrived yet (or is too old) waits up to ``request_wait_s`` for it first, so a
  request made while the graph starts is answered once the environment is up. Fresh frames:
  a request is answered from depth images of the world revision current when it arrived (the
  latest ``/env/scene``'s, or the request's own ``revision`` if later) or newer; waiting for
  them (within ``request_wait_s``) is part of the request, so a look after a scene change or
  an avatar's move never uses a frame from before it.
- ``/perception/saliency`` (Saliency): the bottom-up saliency map of each camera in
  ``saliency_cameras`` (the left eye's by default), at most ``saliency_rate_hz`` times a
  second, of the latest image not mapped yet, with its strongest points and, for an eye, the
  features of the attention window at each (:mod:`cambio.vision.saliency`): what the decision
  node's ``saliency`` and ``search`` modes look at, and the viewer shows; computed only while
  some node subscribes to it.
- ``/perception/fovea`` (Fovea: 2×4×32×32 grey levels) and ``/perception/features``
  (Features: 114 values, the thesis' 96 grey-level statistics, the fixated spot's colour and
  the fixated object's shape from depth in each eye, layout in the message:
  :mod:`cambio.vision.features`; with how far the frames'
  eyes looked off the last fixation's target, ``sight_error_deg``): for the first eye-image
  pair after each fixation whose optical axes pass within ``step_fixation_tol_deg`` of its
  target (not a pair rendered before the eyes arrived), and at ``features_rate_hz`` in
  between; computed only while some node subscribes to one of them.

``vergence_source`` picks where a target's depth comes from: ``auto`` (the default) is
``disparity`` when real cameras report on ``/camera/state`` and no eye depth image has arrived
(a real camera has no Z-buffer), ``zbuffer`` otherwise; an explicit value always wins.

- ``zbuffer`` (the thesis): from the depth image, in one step (:mod:`cambio.vision.target`).
  An object request resolves on the pixels that show the object in the object-identity image.
  An object that no camera sees is looked at first: the node sends its centre (from the
  scene) as an intermediate target, waits until control has fixated it and the eyes' depth
  images are taken from there, then resolves the object's visible surface or refuses it with
  the reason (e.g. occluded, naming by what).
- ``disparity`` (the baseline): from the eye images alone. A pixel request gives a ray (from
  its camera's pose); an object request gives the ray from the reference eye through the
  object's centre (scene data is used for the direction only); a world request passes
  through. The node then verges along the ray (:class:`cambio.vision.disparity.Vergence`):
  it sends a target at a first guess (the point of the ray nearest the current fixation,
  else the point ``disparity_initial_depth_m`` from the reference eye), waits until control
  has fixated it and eye images are taken from there, measures the disparity between the two
  foveas (coarse-to-fine NCC), triangulates the surface point the reference eye's line of
  sight meets, and corrects the depth along the ray (first by projecting that point on the
  ray, then by secant steps on how far beyond the fixation it lies, so that a ray from
  another camera, an overview pixel, converges where it meets the surface). The request is
  ``fixated`` only when the last measurement reached the fovea's finest level with an NCC peak
  of at least ``disparity_min_confidence``, a disparity within ``disparity_tolerance_px`` and
  a triangulated point on the request's ray (within the depth that tolerance spans there).
  Anything else ends it with ``no_surface`` and the reason: no texture or no match at the
  fixation in the finer levels (a flat-coloured surface: the disparity cannot be measured
  there), a match below the confidence, a point behind the camera, or no convergence in
  ``disparity_max_steps`` steps. The reference eye is the right one for a right-eye pixel, the
  left one otherwise.

Intermediate targets go out with ``request_id`` 0 and source ``orient_step`` or
``disparity_step``; only the final one carries the request's id, so whoever waits on that id
sees the final fixation. A step counts as done when control reports it ``fixated`` and both
eyes' latest frames have their optical axes within ``step_fixation_tol_deg`` of its point.
Control refusing a step (its phase) or a step not done within ``step_timeout_s``
(``invalid``) ends the request with that state and the reason. Where the eyes' depth images
carry an object-identity image (the rendered world), the converged point is named after the
object the reference eye sees there, and an object request that converged on another object
(its surroundings matched) ends ``no_surface``; with real cameras the name stays ''.

The node is wiring only: the state machine (waiting for inputs, the orient and disparity
steps, preemption, the features schedule) is :class:`cambio.vision.resolver.Resolver`, fed
with the node's clock and parameters.
"""

from __future__ import annotations

import math
from typing import Any

from cambio import messages as m
from cambio.messages import topics
from cambio.runtime import Latest, Node, Param, Pub, Sub
from cambio.runtime.dispatch import Subscription
from cambio.vision.resolver import Output, Resolver
from cambio.vision.saliency import SaliencyMapper

_OVERVIEW = "while object_cameras names it, or for a while after a request on its pixels"
_TOPIC = {m.GazeTarget: topics.GAZE_TARGET, m.GazeState: topics.GAZE_STATE,
          m.Fovea: topics.FOVEA, m.Features: topics.FEATURES}
"""Where each kind of resolver output is published."""


class PerceptionNode(Node):
    """Fovea, features and attention targets (see the module docstring)."""

    TYPE = "perception"
    PUBLISHES = (Pub(topics.GAZE_TARGET, m.GazeTarget), Pub(topics.GAZE_STATE, m.GazeState),
                 Pub(topics.FOVEA, m.Fovea), Pub(topics.FEATURES, m.Features),
                 Pub(topics.SALIENCY, m.Saliency))
    SUBSCRIBES = (*(Sub(topics.image_topic(cam), m.Image, Latest(1), handler="on_image",
                        handler_args=(cam,)) for cam in topics.EYES),
                  *(Sub(topics.depth_topic(cam), m.Depth, Latest(1), handler="on_depth",
                        handler_args=(cam,)) for cam in topics.EYES),
                  Sub(topics.image_topic(topics.OVERVIEW), m.Image, Latest(1), when=_OVERVIEW),
                  Sub(topics.depth_topic(topics.OVERVIEW), m.Depth, Latest(1), when=_OVERVIEW),
                  Sub(topics.SCENE, m.Scene, Latest(1), handler="on_scene"),
                  Sub(topics.GAZE_STATE, m.GazeState, handler="on_gaze_state"),
                  Sub(topics.CAMERA_STATE, m.CameraState, Latest(1), handler="on_camera_state",
                      when="published by the camera node of a graph with real cameras"),
                  Sub(topics.ATTENTION_REQUEST, m.AttentionRequest, handler="on_request"))
    PARAMS = (
        Param("vergence_source", str, "auto", "where a target's depth comes from (auto: "
              "disparity with real cameras and no depth images, else zbuffer)",
              choices=("auto", "zbuffer", "disparity")),
        Param("depth_max_age_s", float, 0.5, "oldest depth (or, for disparity, image) frame "
              "a request may use (s)", min=0.0),
        Param("features_rate_hz", float, 2.0, "rate of fovea + features between fixations "
              "(Hz); 0 = at fixations only", min=0.0),
        Param("request_wait_s", float, 2.0, "how long a request waits for a depth image, "
              "image or scene not received yet (or too old) before it is refused (s)", min=0.0),
        Param("object_cameras", list, ["left", "right", "overview"],
              "cameras tried in turn to find an object's visible surface"),
        Param("tick_hz", float, 50.0, "rate of the node's housekeeping tick: requests waiting "
              "for frames, the features' rate, the steps' timeouts (Hz)", min=1.0, max=1000.0,
              live=False),
        Param("overview_hold_s", float, 30.0, "how long the overview's frames are followed "
              "after a request on one of its pixels, when object_cameras does not name it (s; "
              "never less than request_wait_s): the next click on it is answered at once",
              min=0.0),
        Param("disparity_initial_depth_m", float, 1.0, "first guess: the point of the ray this "
              "far from the reference eye, when the current fixation gives none (m)", min=0.05),
        Param("disparity_tolerance_px", float, 0.5, "disparity counted as zero (image pixels, "
              "at the fovea's finest level)", min=0.01),
        Param("disparity_min_confidence", float, 0.75, "NCC peak the finest level's match "
              "needs for a fixation", min=0.0, max=1.0),
        Param("disparity_max_steps", int, 8, "vergence steps before giving up", min=1),
        Param("step_timeout_s", float, 3.0, "wait for control to fixate an intermediate step "
              "(disparity, or turning toward an object out of view) and for eye frames taken "
              "there (s)", min=0.1),
        Param("saliency_cameras", list, ["left"], "cameras whose saliency maps are published "
              "on /perception/saliency"),
        Param("saliency_rate_hz", float, 4.0, "most saliency maps a second, per camera "
              "(0 = none)", min=0.0),
        Param("saliency_peaks", int, 16, "salient points listed with each map", min=1, max=64),
        Param("step_fixation_tol_deg", float, 0.25, "eye frames count as taken at a step's "
              "fixation when both optical axes pass this close to its point (deg)", min=0.001),
    )

    def __init__(self, name: str, **options: Any) -> None:
        super().__init__(name, **options)
        # the resolver reads self.params at each call: `cambio param set` takes effect at once
        self.resolver = Resolver(self.params, self.log)
        self._unmapped: dict[str, m.Image] = {}
        self._mapped_at: dict[str, float] = {}
        self._saliency = SaliencyMapper()
        self._overview_subs: list[Subscription] = []
        self._overview_until = -math.inf  # follow the overview until then (s, the node's clock)

    def on_start(self) -> None:
        self.timer(self.params["tick_hz"], self.tick)
        self._follow_overview(self.now())

    def on_scene(self, msg: m.Scene) -> None:
        self.resolver.on_scene(msg)

    def on_camera_state(self, msg: m.CameraState) -> None:
        self.resolver.on_camera_state(msg)

    def on_image(self, camera: str, msg: m.Image) -> None:
        self._describe()
        self._emit(self.resolver.on_image(camera, msg, self.now()))
        if camera in self.params["saliency_cameras"]:
            self._unmapped[camera] = msg

    def on_depth(self, camera: str, msg: m.Depth) -> None:
        self._describe()
        self._emit(self.resolver.on_depth(camera, msg, self.now()))

    def on_gaze_state(self, msg: m.GazeState) -> None:
        self._emit(self.resolver.on_gaze_state(msg, self.now()))

    def on_request(self, msg: m.AttentionRequest) -> None:
        now = self.now()
        if msg.kind == "pixel" and msg.camera == topics.OVERVIEW:
            # at least while the request may wait for its first frame
            self._overview_until = now + max(self.params["overview_hold_s"],
                                             self.params["request_wait_s"])
            self._follow_overview(now)
        self._emit(self.resolver.on_request(msg, now))

    def tick(self) -> None:
        now = self.now()
        self._follow_overview(now)
        self._describe()
        self._emit(self.resolver.tick(now))
        self._map_saliency(now)

    def _follow_overview(self, now: float) -> None:
        """Subscribe the overview's frames while they may be used, unsubscribe them after."""
        wanted = topics.OVERVIEW in self.params["object_cameras"] or now < self._overview_until
        if wanted and not self._overview_subs:
            self._overview_subs = [
                self.subscribe(topics.image_topic(topics.OVERVIEW), m.Image,
                               lambda msg: self.on_image(topics.OVERVIEW, msg), Latest(1)),
                self.subscribe(topics.depth_topic(topics.OVERVIEW), m.Depth,
                               lambda msg: self.on_depth(topics.OVERVIEW, msg), Latest(1))]
        elif not wanted and self._overview_subs:
            for sub in self._overview_subs:
                self.unsubscribe(sub)
            self._overview_subs = []

    def _describe(self) -> None:
        """Fovea and features only for a reader (recognition, a viewer, a recorder)."""
        self.resolver.describe = (self.has_subscribers(topics.FEATURES)
                                  or self.has_subscribers(topics.FOVEA))

    def _map_saliency(self, now: float) -> None:
        if not self.has_subscribers(topics.SALIENCY):
            self._unmapped.clear()  # mapped only for a reader (the attention modes, a viewer)
            return
        rate = self.params["saliency_rate_hz"]
        for camera, msg in list(self._unmapped.items()):
            if rate <= 0.0 or now - self._mapped_at.get(camera, -math.inf) < 1.0 / rate:
                continue
            depth = self.resolver.depths.get(camera)
            if depth is not None and depth.header.stamp < msg.header.stamp:
                continue  # its depth image (the same stamp) comes just after it
            del self._unmapped[camera]
            self._mapped_at[camera] = now
            same = depth is not None and depth.header.stamp == msg.header.stamp
            self.publish(topics.SALIENCY, self._saliency.map(
                msg, self.params["saliency_peaks"],
                depth.depth if depth is not None and same else None))

    def _emit(self, outputs: list[Output]) -> None:
        for msg in outputs:
            self.publish(_TOPIC[type(msg)], msg)
