"""What the viewer node tells the page, worked out without the node: the plots' history, the
request list and its outcomes, the gaze state as the page shows it, the order of the scene's
objects and each agent's line of sight on the overview. Pure: times are passed in, results are JSON-able dicts for the page.

Units on the wire are the graph's (SI, radians, world frame, REP 103); the page converts to
degrees for display.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import threading
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from cambio import messages as m
from cambio.camera import project, to_optical
from cambio.requests import TargetSpec

HISTORY_RATE_HZ = 20.0
"""Most samples a second the plots' history keeps (the page draws at 10 Hz)."""
TRANSIENT_PHASES = frozenset(m.PHASES) - m.FINAL_PHASES
"""Phases in which a request is still being served; any other phase is its outcome."""
MAX_PENDING = 32
"""Requests whose outcome is still followed; the oldest are forgotten past this."""
MAX_LISTED = 20
"""Requests a page lists (the newest), also to a page that opens or connects again."""
PAGE, TOPIC = "page", "topic"
"""Where a listed request came from: a page of this viewer, or anyone else who published it on
``/attention/request`` (``cambio look``, decision's modes, a script)."""


class History:
    """A ring buffer of stamped samples for the plots: those of the newest ``span_s`` seconds,
    at most ``rate_hz`` a second (a sample closer than ``1/rate_hz`` s to the one before is
    skipped), so its size is bounded by ``span_s * rate_hz``. Written by the node's thread,
    read by the web server's for a page that opens (hence the lock)."""

    def __init__(self, span_s: float, rate_hz: float = HISTORY_RATE_HZ):
        if not (span_s > 0 and rate_hz > 0):
            raise ValueError(f"history needs span_s > 0 and rate_hz > 0, got {span_s}, {rate_hz}")
        self.span_s, self.min_step_s = span_s, 1.0 / rate_hz
        self._samples: collections.deque[list] = collections.deque(
            maxlen=math.ceil(span_s * rate_hz) + 1)
        self._lock = threading.Lock()

    def add(self, t: float, *values: object) -> None:
        """Keep ``[t, *values]`` (``t``: the sample's stamp, s). A sample older than the newest
        kept is skipped (two publishers' stamps interleave), unless it is older by more than
        the span (a graph started again, a clock stepped back): then the history starts anew."""
        with self._lock:
            if self._samples and t < self._samples[-1][0] - self.span_s:
                self._samples.clear()
            if self._samples and t - self._samples[-1][0] < self.min_step_s:
                return
            self._samples.append([t, *values])
            while self._samples[0][0] < t - self.span_s:
                self._samples.popleft()

    def samples(self) -> list[list]:
        with self._lock:
            return list(self._samples)


def joints_sample(msg: m.JointState) -> list:
    """A joint-state history sample's values: the joint angles (rad, None unknown) in
    ``msg.name`` order."""
    return [[_number(float(x)) for x in msg.position]]


def eye_error_sample(msg: m.GazeState) -> list:
    """A gaze history sample's values: the left and right eye errors (rad, None unknown)."""
    return [_number(msg.eye_error.get(eye, math.nan)) for eye in ("left", "right")]


def gaze_view(msg: m.GazeState) -> dict:
    """The gaze state as the page shows it. One point per request: ``target`` (the point the
    request resolved to, m, world frame; the request list gives the same one) and how far the
    eyes' fixation point is from it (``fixation_error_m``, None while the axes do not meet)."""
    target, fixation = _finite(msg.target), _finite(msg.fixation)
    off = (None if target is None or fixation is None
           else float(np.linalg.norm(np.subtract(fixation, target))))
    return {"t": msg.header.stamp, "phase": msg.phase, "request_id": msg.request_id,
            "reason": msg.reason, "object": msg.object, "target": target,
            "fixation_error_m": off,
            "eye_error": {k: _number(v) for k, v in msg.eye_error.items()},
            "vergence": _number(msg.vergence), "version": _number(msg.version),
            "tilt": _number(msg.tilt)}


def request_text(msg: m.AttentionRequest) -> str:
    """What an attention request asks for, as ``cambio look`` says it."""
    return TargetSpec(msg.kind, world=None if msg.world is None else tuple(msg.world),
                      pixel=None if msg.pixel is None else tuple(msg.pixel),
                      camera=msg.camera, object=msg.object).describe()


def object_order(objects: Sequence[m.SceneObject], origin: Sequence[float] = (0.0, 0.0, 0.0)
                 ) -> list[str]:
    """The scene's object and avatar names as the page lists them: the things to look at
    nearest ``origin`` (m, world frame; the agent's neck pivot starts at the world origin)
    first, the room's planes (floor, walls, a picture on a wall) after them, nearest first too."""
    def key(o: m.SceneObject) -> tuple[bool, float, str]:
        return (o.shape == "plane", float(np.linalg.norm(np.subtract(o.position, origin))),
                o.name)
    return [o.name for o in sorted(objects, key=key)]


def sight_lines(scene: m.Scene | None, gazes: Mapping[str, m.GazeState],
                camera: m.CameraInfo) -> list[dict]:
    """Where each agent of the scene looks, as ``camera`` (the overview) sees it: per avatar
    with a gaze state in ``gazes`` (name → its latest), ``{"name", "from", "to"}`` with the
    pixels of its face and of the point it looks at (the fixation, or the target while it
    moves); an agent either end of whose line is behind the camera is left out."""
    if scene is None:
        return []
    lines = []
    for obj in scene.objects:
        state = gazes.get(obj.name)
        if obj.shape != "avatar" or state is None:
            continue
        point = state.fixation if state.phase == m.Phase.FIXATED else state.target
        start, end = pixel_of(obj.position, camera), pixel_of(point, camera)
        if start is not None and end is not None:
            lines.append({"name": obj.name, "from": start, "to": end})
    return lines


def pixel_of(point: Sequence[float] | None, camera: m.CameraInfo) -> list[float] | None:
    """Where the world ``point`` (m) shows in ``camera``'s image (pixels, perhaps outside
    it), None when it is behind the camera or not a point."""
    point = _finite(point)
    if point is None or len(point) != 3 or to_optical(np.asarray(point), camera)[2] <= 0:
        return None
    u, v = project(np.asarray(point), camera)
    return [float(u), float(v)] if math.isfinite(u) and math.isfinite(v) else None


@dataclasses.dataclass
class _Request:
    request_id: int
    text: str
    source: str
    seen_at: float
    phase: str = "sent"


class RequestList:
    """The requests the page lists and their outcomes, from every source: each request's
    outcome is the phase of the ``/gaze/state`` messages that carry its id, until a phase other
    than ``idle``, ``saccade`` or ``fixating`` ends it; a request whose place is taken by a
    newer one before it ends is ``preempted``. Methods return the page's outcome events."""

    def __init__(self, max_pending: int = MAX_PENDING, max_listed: int = MAX_LISTED):
        self.max_pending = max_pending
        self._listed: collections.OrderedDict[int, dict] = collections.OrderedDict()
        self._max_listed = max_listed
        self._lock = threading.Lock()  # listed() is read by the web server's thread
        self._pending: collections.OrderedDict[int, _Request] = collections.OrderedDict()
        self._known: collections.OrderedDict[int, None] = collections.OrderedDict()
        self._first_state: collections.OrderedDict[int, float] = collections.OrderedDict()
        self._early: collections.OrderedDict[int, m.GazeState] = collections.OrderedDict()
        """The newest state of each request heard of before the request itself."""

    def requested(self, request_id: int, text: str, source: str, now: float) -> list[dict]:
        """A request was sent (``now``: monotonic s); nothing new for one already listed (a
        page's own request heard back on the topic, a request sent again with its id)."""
        if not request_id or request_id in self._known:
            return []
        _remember(self._known, request_id, 4 * self.max_pending)
        request = _Request(request_id, text, source, now)
        self._pending[request_id] = request
        while len(self._pending) > self.max_pending:
            self._pending.popitem(last=False)
        events = [self._event(request, final=False)]
        early = self._early.pop(request_id, None)
        return events + (self.on_state(early, now) if early is not None else [])

    def on_state(self, msg: m.GazeState, now: float) -> list[dict]:
        """The outcome events a gaze state (``now``: monotonic s) brings."""
        rid = msg.request_id
        if not rid:
            return []
        if rid not in self._known:
            _remember(self._early, rid, self.max_pending)
            self._early[rid] = msg
        if rid not in self._first_state:
            _remember(self._first_state, rid, 4 * self.max_pending)
            self._first_state[rid] = now
        # only requests older than this one are overtaken by it: a late state of an older
        # request, heard after a newer one was sent, overtakes nothing
        own = self._pending.get(rid)
        since = own.seen_at if own is not None else self._first_state[rid]
        events = []
        for request in list(self._pending.values()):
            if (request.request_id != rid and request.phase != m.Phase.PREEMPTED
                    and request.seen_at < since):
                # still followed: the request's own states, should any come, say more
                events.append(self._outcome(request, m.Phase.PREEMPTED,
                                            reason=f"superseded by request {rid}", keep=True))
        if own is not None and (msg.phase != own.phase or msg.phase not in TRANSIENT_PHASES):
            events.append(self._outcome(own, msg.phase, msg.reason, msg.object,
                                        _finite(msg.target)))
        return events

    def listed(self) -> list[dict]:
        """The newest outcome event of each listed request, oldest request first."""
        with self._lock:
            return list(self._listed.values())

    def _outcome(self, request: _Request, phase: str, reason: str = "", obj: str = "",
                 target: list[float] | None = None, keep: bool = False) -> dict:
        request.phase = phase
        final = phase not in TRANSIENT_PHASES
        if final and not keep:
            self._pending.pop(request.request_id, None)
        return self._event(request, final, reason, obj, target)

    def _event(self, request: _Request, final: bool, reason: str = "", obj: str = "",
               target: list[float] | None = None) -> dict:
        event = {"type": "outcome", "request_id": request.request_id, "text": request.text,
                 "source": request.source, "phase": request.phase, "reason": reason,
                 "object": obj, "target": target, "final": final}
        with self._lock:
            self._listed[request.request_id] = event
            while len(self._listed) > self._max_listed:
                self._listed.popitem(last=False)
        return event


def _remember(table: collections.OrderedDict, key: int, limit: int) -> None:
    table[key] = None
    table.move_to_end(key)
    while len(table) > limit:
        table.popitem(last=False)


def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _finite(point: Iterable[float] | None) -> list[float] | None:
    if point is None:
        return None
    values = [float(v) for v in point]
    return values if all(math.isfinite(v) for v in values) else None
