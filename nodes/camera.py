"""The camera node: the head's two real cameras as the eyes' images.

Opens two sources (:mod:`cambio.cameras.sources`: a V4L2 device, a video file, an image folder
or any OpenCV source), each read in its own thread, and publishes what perception reads from
the environment in simulation, so perception works unchanged.

Subscribes:
- ``/head/joint_states`` (JointState, keep all): the joints (rad) by stamp; kept for
  ``joint_span_s`` and interpolated at each frame's capture time.

Publishes:
- ``/env/left/image``, ``/env/right/image`` (Image: H×W×3 uint8 RGB, undistorted with the
  calibration), with the calibration's intrinsics and each camera's world pose at the frame's
  capture time: world_T_eye(joints at that time) · eye_from_camera. The header's stamp is the
  capture time: a live frame's arrival time minus ``latency_s``; a recorded frame's position in
  its file or folder after ``start_time``. Left and right are paired by capture time (within
  ``max_pair_error_s``); a pair waits up to ``joint_wait_s`` for the joint states to reach its
  capture time, and is dropped otherwise.
- ``/camera/state`` (CameraState): ``starting``, ``streaming``, ``waiting_joints`` or
  ``fault`` with the reason; pairs, rate, pairing error (latest and largest); on each change
  and once a second. A source that stops (unplugged, end of file, no frame for ``stall_s``)
  is a ``fault``, logged as an error: no frame is published after it (perception's age limit
  on frames then refuses requests, so control is never driven from stale frames); the node
  keeps running and reporting.
"""

from __future__ import annotations

import collections
import contextlib
import queue
import threading
import time

from cambio import messages as m
from cambio.cameras.calibration import CalibrationError, load_calibration
from cambio.cameras.rig import Rig
from cambio.cameras.sources import Source, SourceError, open_source
from cambio.kinematics import EYES, HeadDescription
from cambio.messages import topics
from cambio.runtime import KeepAll, Node, Param, Pub, Sub

POLL_HZ = 100.0
"""How often frames from the capture threads are paired and published (Hz)."""
QUEUE_FRAMES = 6
"""Frames (both sources together) waiting for the loop at most; older ones are dropped."""
STARTUP_GRACE_S = 5.0
"""Time a live source has for its first frame, beyond ``stall_s`` (s)."""
STATE_HZ = 1.0
"""Rate of ``/camera/state`` between changes (Hz)."""


class CameraNode(Node):
    """Two capture sources as the eyes' images (see the module docstring)."""

    TYPE = "camera"
    PUBLISHES = (*(Pub(topics.image_topic(eye), m.Image) for eye in EYES),
                 Pub(topics.CAMERA_STATE, m.CameraState))
    SUBSCRIBES = (Sub(topics.JOINT_STATES, m.JointState, KeepAll()),)
    PARAMS = (
        Param("left", str, "0", "left camera's source: V4L2 index or /dev/videoN, video file, "
              "image folder or OpenCV URL", live=False),
        Param("right", str, "1", "right camera's source (as for left)", live=False),
        Param("calibration", str, "", "stereo calibration file (cambio calibrate -o FILE)",
              live=False),
        Param("head", str, "", "head description file ('' = the default head)", live=False),
        Param("latency_s", float, 0.0, "a live frame's exposure-to-arrival delay, subtracted "
              "to give its capture time (s)", min=0.0, max=2.0),
        Param("max_pair_error_s", float, 0.02, "largest capture-time difference of a "
              "left/right pair (s)", min=1e-4, max=1.0),
        Param("joint_wait_s", float, 0.25, "how long a pair waits for joint states to reach "
              "its capture time (s)", min=0.0, max=5.0),
        Param("joint_span_s", float, 2.0, "joint states kept for interpolation (s)", min=0.1,
              max=60.0, live=False),
        Param("stall_s", float, 1.0, "a live source without a frame this long is a fault (s)",
              min=0.05),
        Param("folder_rate_hz", float, 30.0, "playback rate of an image folder (Hz)", min=0.1,
              live=False),
        Param("start_time", float, 0.0, "graph time (s, Unix) at which recorded sources' "
              "frame 0 plays; 0 = when they are opened", min=0.0, live=False),
        Param("near", float, 0.05, "near clip plane in the published camera info (m)", min=1e-3),
        Param("far", float, 30.0, "far clip plane in the published camera info (m)", min=0.1),
    )

    def _open_rig(self) -> Rig:
        """The pipeline of the open cameras (on_start makes it before any frame can come)."""
        if self._rig is None:
            raise RuntimeError("camera: the cameras are not open")
        return self._rig

    def on_start(self) -> None:
        self._frames: queue.Queue = queue.Queue(maxsize=QUEUE_FRAMES)
        self._stop_event = threading.Event()
        self._threads: list[threading.Thread] = []
        self._sources: dict[str, Source] = {}
        self._ended: dict[str, str] = {}
        self._lagged = 0  # frames dropped because the loop lagged (capture threads count)
        self._dropped_pairs = 0  # pairs the rig dropped (no joint state for them)
        self._warned: set[str] = set()
        self._published: collections.deque[float] = collections.deque(maxlen=512)
        # a live camera may take a few seconds to deliver its first frame
        self._last_frame = {eye: time.time() + STARTUP_GRACE_S for eye in EYES}
        self._phase, self._reason, self._pairs = "starting", "", 0
        self._rig: Rig | None = None
        try:
            self._open()
        except (CalibrationError, SourceError, ValueError) as exc:
            self.log.error("%s", exc)
            self._release()
            self.request_shutdown(2)
            return
        self.subscribe(topics.JOINT_STATES, m.JointState, self.on_joints, queue=KeepAll())
        self.timer(POLL_HZ, self.poll)
        self.timer(STATE_HZ, self.publish_state)
        self.publish_state()

    def _open(self) -> None:
        p = self.params
        if not p["calibration"]:
            raise CalibrationError("camera: parameter 'calibration' is required (a file "
                                   "written by cambio calibrate)")
        calibration = load_calibration(p["calibration"])
        try:
            head = HeadDescription.load(p["head"]) if p["head"] else HeadDescription()
        except ValueError as exc:
            raise ValueError(f"head description {exc}") from None
        if not p["near"] < p["far"]:
            raise ValueError(f"camera: parameters near and far need near < far, got "
                             f"{p['near']} and {p['far']} m")
        self._rig = Rig(calibration, head, p["max_pair_error_s"], p["joint_wait_s"],
                        p["joint_span_s"], p["near"], p["far"])
        for eye in EYES:
            cam = calibration.camera(eye)
            self._sources[eye] = open_source(p[eye], cam.width, cam.height, p["folder_rate_hz"])
        start = p["start_time"] or time.time()
        for eye, source in self._sources.items():
            thread = threading.Thread(target=self._capture, args=(eye, source, start),
                                      name=f"capture-{eye}", daemon=True)
            self._threads.append(thread)
            thread.start()
        self.log.info("cameras: left %r, right %r, calibration %s (baseline %.4f m)",
                      p["left"], p["right"], p["calibration"], calibration.baseline)

    def on_param_changed(self, name: str, value: object) -> None:
        p, rig = self.params, self._rig
        if rig is None:
            return
        if name in ("near", "far"):
            if not p["near"] < p["far"]:
                raise ValueError(f"near and far need near < far, got {p['near']} and "
                                 f"{p['far']} m")
            rig.near, rig.far = p["near"], p["far"]
        elif name == "max_pair_error_s":
            rig.pairer.max_error_s = p["max_pair_error_s"]
        elif name == "joint_wait_s":
            rig.joint_wait_s = p["joint_wait_s"]

    # --- capture threads -------------------------------------------------------------------

    def _capture(self, eye: str, source: Source, start: float) -> None:
        """Read ``source`` until it ends or the node stops; frames (or the error) go to the
        node's loop through a queue. Recorded frames are played at their position."""
        while not self._stop_event.is_set():
            try:
                frame = source.read()
            except SourceError as exc:
                self._ended[eye] = str(exc)  # read by the loop: never dropped with the frames
                return
            if frame.position_s is None:
                stamp = time.time() - self.params["latency_s"]
            else:
                stamp = start + frame.position_s
                delay = stamp - time.time()
                if delay > 0 and self._stop_event.wait(delay):
                    return
            problem = self._open_rig().size_problem(eye, frame.image)
            if problem:
                self._ended[eye] = problem
                return
            # undistorted here, in parallel with the other camera's thread and the loop
            self._put((eye, stamp, self._open_rig().undistort[eye](frame.image)))

    def _put(self, item: tuple) -> None:
        """Queue a frame for the loop; when the loop lags, the oldest frame queued is dropped
        (a late frame is worth less than a new one)."""
        while True:
            try:
                self._frames.put_nowait(item)
                return
            except queue.Full:
                with contextlib.suppress(queue.Empty):
                    self._frames.get_nowait()
                    self._lagged += 1

    # --- the node's loop -------------------------------------------------------------------

    def on_joints(self, msg: m.JointState) -> None:
        problem = self._open_rig().add_joints(msg)
        kind = (problem or "").split(" ")[0]
        if problem and kind not in self._warned:  # once per kind: states come at 100 Hz
            self._warned.add(kind)
            self.log.warning("joint state ignored: %s (further ones like it are not logged)",
                             problem)

    def poll(self) -> None:
        """Pair and publish the frames captured since the last call; a source that ended is
        a fault once the frames it delivered before are out."""
        ended = dict(self._ended)  # before draining: every frame put before the end is queued
        frames = self._drain()
        if self._phase == "fault":
            return
        for eye, stamp, image in frames:
            self._last_frame[eye] = time.time()
            self._open_rig().add_frame(eye, stamp, image, undistorted=True)
        out = self._open_rig().poll(time.time())
        self._dropped_pairs += len(out.problems)
        for left, right in out.pairs:
            self.publish(topics.image_topic("left"), left)
            self.publish(topics.image_topic("right"), right)
            self._pairs += 1
            self._published.append(time.time())
        if ended:
            self._fault(next(iter(ended.values())))
        elif out.pairs:
            self._set_phase("streaming", "")
        elif out.problems:
            self._set_phase("waiting_joints", out.problems[-1])
        self._check_stall()

    def _drain(self) -> list[tuple]:
        frames = []
        while True:
            try:
                frames.append(self._frames.get_nowait())
            except queue.Empty:
                return frames

    def _check_stall(self) -> None:
        if self._phase == "fault":
            return
        limit = self.params["stall_s"]
        for eye, source in self._sources.items():
            quiet = time.time() - self._last_frame[eye]
            if source.live and quiet > limit:
                self._fault(f"source {source.spec!r} ({eye}): no frame for {quiet:.2f} s "
                            f"(limit stall_s = {limit:g} s)")
                return

    def _fault(self, reason: str) -> None:
        self.log.error("camera fault: %s; no frames are published from now on", reason)
        self._set_phase("fault", reason)

    def _set_phase(self, phase: str, reason: str) -> None:
        if (phase, reason) != (self._phase, self._reason):
            changed = phase != self._phase
            self._phase, self._reason = phase, reason
            if changed:
                self.publish_state()

    def publish_state(self) -> None:
        now = time.time()
        rate = sum(1 for t in self._published if now - t <= 1.0)
        rig = self._rig
        self.publish(topics.CAMERA_STATE, m.CameraState(
            phase=self._phase, reason=self._reason, pairs=self._pairs,
            dropped=self._lagged + 2 * self._dropped_pairs + (rig.pairer.dropped if rig else 0),
            rate_hz=float(rate),
            pair_error_s=rig.pair_error_s if rig else 0.0,
            max_pair_error_s=rig.max_pair_error_s if rig else 0.0,
            latency_s=float(self.params["latency_s"]),
            sources=[self.params["left"], self.params["right"]]))

    def on_shutdown(self) -> None:
        self._release()

    def _release(self) -> None:
        """Stop the capture threads and close their sources. A source whose read is still
        blocked (a hung device) is left to the process's exit: closing it under a blocked
        read is not safe in every OpenCV backend."""
        self._stop_event.set()
        for eye, source in self._sources.items():
            thread = next((t for t in self._threads if t.name == f"capture-{eye}"), None)
            if thread is not None:
                thread.join(timeout=1.0)
            if thread is not None and thread.is_alive():
                self.log.warning("camera %s: its source %r does not return from a read; "
                                 "not closed", eye, source.spec)
                continue
            source.release()
        self._sources = {}
