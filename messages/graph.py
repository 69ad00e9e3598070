"""Messages of the graph contract (topics in ``cambio.messages.topics``).

Units and frames everywhere: metres, radians, seconds; REP 103 world frame (x forward, y left,
z up). Camera optical frames: z forward, x right, y down.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .base import Header, Message, Struct, array_field, register

JOINT_NAMES = ("neck_pan", "neck_tilt", "eye_tilt", "left_eye_pan", "right_eye_pan")
"""The five joints of the head, in the order used by every joint vector."""

class Phase(str, enum.Enum):
    """Values of :attr:`GazeState.phase` (the one list; a change bumps ``GazeState.VERSION``).
    On the wire a phase is its string value, and a member equals that string.

    ``fault``: control stopped commanding (``reason`` says why: the motor backend reported
    itself unhealthy, a control period failed, or the target's source went silent).
    ``preempted``: the request (``request_id``) was superseded by a newer one before it ended
    (``reason``: ``preempted by request N``). Version 2 added ``preempted``."""

    IDLE = "idle"
    SACCADE = "saccade"
    FIXATING = "fixating"
    FIXATED = "fixated"
    UNREACHABLE = "unreachable"
    NO_SURFACE = "no_surface"
    INVALID = "invalid"
    FAULT = "fault"
    PREEMPTED = "preempted"

    def __str__(self) -> str:
        return self.value


PHASES = tuple(p.value for p in Phase)
"""The phases' string values, in :class:`Phase` order."""

FINAL_PHASES = frozenset(p.value for p in (Phase.FIXATED, Phase.UNREACHABLE, Phase.NO_SURFACE,
                                            Phase.INVALID, Phase.FAULT, Phase.PREEMPTED))
"""The phases that end a request: its answer (string values; a :class:`Phase` is ``in`` it)."""

MOVING_PHASES = frozenset(p.value for p in (Phase.SACCADE, Phase.FIXATING))
"""The phases of a request under way; the others are ``idle`` (none yet) and the final ones."""

MAX_COORDINATE_M = 1.0e4
"""The largest world coordinate (m, any axis) a request or target may have: a point farther
than this is refused as ``invalid`` where it enters (perception, ``cambio look``, scenario
files), so no huge finite number reaches the geometry."""


def point_problem(point: Any, what: str = "point") -> str | None:
    """Why ``point`` (anything: it comes from outside) is not three finite world coordinates
    within :data:`MAX_COORDINATE_M`; None when it is."""
    try:
        values = [float(v) for v in point]
    except (TypeError, ValueError, OverflowError):
        return f"{what} must be three numbers [x, y, z] (m), got {point!r}"
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        return f"{what} must be three finite numbers [x, y, z] (m), got {point!r}"
    if max(abs(v) for v in values) > MAX_COORDINATE_M:
        return (f"{what} {[float(f'{v:.3g}') for v in values]} m is beyond the "
                f"{MAX_COORDINATE_M:g} m limit on world coordinates")
    return None

BACKGROUND_ID = 0
"""Object-identity value of pixels that show no object (:attr:`Depth.ids`)."""
SELF_ID = 0xFFFF
"""Object-identity value of the agent's own head (seen by the overview camera only)."""
SELF_NAME = "self"
"""The name that the agent's own head goes by (reserved: no scene object may use it)."""


def _header() -> Header:
    return Header()


@dataclass(kw_only=True)
class CameraInfo(Struct):
    """A pinhole camera.

    width, height: image size in pixels; pixel (0, 0) is the top-left one, u grows to the right,
    v down. fx, fy, cx, cy: intrinsics in pixels, in continuous image coordinates where pixel
    (u, v) covers [u, u+1) × [v, v+1) and so has its centre at (u + 0.5, v + 0.5): a point
    (X, Y, Z) of the optical frame projects to (fx·X/Z + cx, fy·Y/Z + cy). For a 256-pixel
    image with the axis through its middle, cx = 128. near, far: clip planes in metres.
    pose: world_T_optical, a 4×4 matrix (optical frame: z forward, x right, y down) as 16
    floats, row-major.
    """

    name: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    near: float
    far: float
    pose: list[float]

    def pose_matrix(self) -> np.ndarray:
        return np.asarray(self.pose, dtype=float).reshape(4, 4)

    def problem(self, shape: tuple[int, ...]) -> str | None:
        """Why this camera cannot describe an image of ``shape`` (H, W, ...); None if it can."""
        if shape[:2] != (self.height, self.width) or self.width < 1 or self.height < 1:
            return (f"image of shape {list(shape)} for a {self.width}×{self.height} camera "
                    "(expected at least 1×1, the camera's size)")
        numbers = (self.fx, self.fy, self.cx, self.cy, self.near, self.far, *self.pose)
        if len(self.pose) != 16 or not all(map(math.isfinite, numbers)):
            return "camera: intrinsics, clip planes and a 16-entry pose must be finite"
        if not (self.fx > 0 and self.fy > 0 and 0 < self.near < self.far):
            return "camera: expected fx, fy > 0 and 0 < near < far"
        return None


@register
@dataclass(kw_only=True)
class Image(Message):
    """A colour image: ``image`` is H×W×3 uint8 RGB, row 0 at the top.

    revision, scene_revision: the world state it shows (see :class:`Scene`)."""

    SCHEMA = "cambio/Image"
    VERSION = 2
    header: Header = field(default_factory=_header)
    camera: CameraInfo
    image: np.ndarray = array_field("uint8", 3, "H×W×3")
    revision: int = 0
    scene_revision: int = 0

    def content_error(self) -> str | None:
        if self.image.shape[2:] != (3,):
            return f"field 'image': expected H×W×3, got shape {list(self.image.shape)}"
        return self.camera.problem(self.image.shape)


@register
@dataclass(kw_only=True)
class Depth(Message):
    """A depth image: metres along the optical axis (camera z), ``inf`` on background.

    ids: the object-identity image rendered in the same pass (H×W uint16): per pixel, the id
    of the object whose surface the pixel's depth comes from (:attr:`SceneObject.id`),
    :data:`BACKGROUND_ID` on background, :data:`SELF_ID` on the agent's own head; ``None``
    from a source without one. revision, scene_revision: the world state it shows (see
    :class:`Scene`); the ids are those of the scene loaded at ``scene_revision``."""

    SCHEMA = "cambio/Depth"
    VERSION = 2
    header: Header = field(default_factory=_header)
    camera: CameraInfo
    depth: np.ndarray = array_field("float32", 2, "H×W")
    ids: np.ndarray | None = array_field("uint16", 2, "H×W", default=None)
    revision: int = 0
    scene_revision: int = 0

    def content_error(self) -> str | None:
        if self.ids is not None and self.ids.shape != self.depth.shape:
            return (f"field 'ids': an identity image of shape {list(self.ids.shape)} for a depth "
                    f"image of shape {list(self.depth.shape)}")
        return self.camera.problem(self.depth.shape)


@register
@dataclass(kw_only=True)
class JointState(Message):
    """A head's state: joint positions (rad) and velocities (rad/s), in the order of ``name``,
    and the eyelids' opening ``eyelid`` (1 open, 0 shut; both lids together).

    Version 2 added ``eyelid``; a version-1 message (no eyelid) is still decoded, with the
    lids open."""

    SCHEMA = "cambio/JointState"
    VERSION = 2
    OLDER_VERSIONS = (1,)
    UNITS = {"position": "rad", "velocity": "rad/s"}
    header: Header = field(default_factory=_header)
    name: list[str]
    position: list[float]
    velocity: list[float]
    eyelid: float = 1.0

    def content_error(self) -> str | None:
        if not 0.0 <= self.eyelid <= 1.0:  # also refuses NaN
            return f"field 'eyelid': the opening must be in [0, 1] (0 shut, 1 open), got {self.eyelid}"
        return None

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.name, self.position, strict=False))


@register
@dataclass(kw_only=True)
class AttentionRequest(Message):
    """Where to look. ``kind`` is ``"pixel"`` (``camera`` + ``pixel`` = [u, v]), ``"world"``
    (``world`` = [x, y, z] in metres, world frame) or ``"object"`` (``object`` = a scene
    object's name). ``request_id`` is echoed by every answer. ``revision``: the oldest world
    revision (:attr:`Scene.revision`) whose frames may answer it, for a requester that knows
    the world changed (0: the latest revision the resolver has seen when the request
    arrives)."""

    SCHEMA = "cambio/AttentionRequest"
    VERSION = 2
    header: Header = field(default_factory=_header)
    kind: str
    request_id: int = 0
    camera: str = ""
    pixel: list[float] | None = None
    world: list[float] | None = None
    object: str = ""
    revision: int = 0


@register
@dataclass(kw_only=True)
class GazeTarget(Message):
    """A resolved world point to fixate (metres, world frame), with the request it answers.

    source: where the point came from: ``zbuffer`` (a depth image), ``world`` (given by the
    request), ``disparity`` (stereo disparity, converged), or an intermediate target sent
    with ``request_id`` 0: ``disparity_step`` (a depth guess of the disparity baseline) or
    ``orient_step`` (the centre of an object out of view, looked at before its surface is
    found). object: the name of the scene object the point lies on, read from the
    object-identity image (``zbuffer``); :data:`SELF_NAME` for the agent's own head; ``""``
    when not known (``world``, ``disparity`` and the intermediate targets)."""

    SCHEMA = "cambio/GazeTarget"
    VERSION = 2
    header: Header = field(default_factory=_header)
    point: list[float]
    request: AttentionRequest | None = None
    request_id: int = 0
    source: str = "zbuffer"
    object: str = ""

    def content_error(self) -> str | None:
        if len(self.point) != 3:
            return f"field 'point': expected [x, y, z], got {len(self.point)} numbers"
        return None


@register
@dataclass(kw_only=True)
class GazeState(Message):
    """The gaze controller's state.

    phase: one of :class:`Phase` (its string value on the wire). reason: human-readable cause
    for unreachable / no_surface /
    invalid / fault. fixation: current fixation point (midpoint of the shortest segment between the
    optical axes; ``None`` when the axes are parallel or diverge). target: the point being
    fixated. eye_error: angle (rad) between each eye's optical axis and the target, keys
    ``left``/``right``. vergence, version, tilt: rad. event: ``""`` or one of
    ``saccade_onset``, ``saccade_done``, ``motion_done`` for the tick at which it happened.
    object: the name of the scene object the target lies on (:attr:`GazeTarget.object`; ``""``
    when not known), so a ``fixated`` state says which object is fixated.
    """

    SCHEMA = "cambio/GazeState"
    VERSION = 2
    UNITS = {"fixation": "m", "target": "m", "eye_error": "rad", "vergence": "rad",
             "version": "rad", "tilt": "rad"}
    header: Header = field(default_factory=_header)
    phase: str
    request_id: int = 0
    reason: str = ""
    object: str = ""
    fixation: list[float] | None = None
    target: list[float] | None = None
    eye_error: dict[str, float] = field(default_factory=dict)
    vergence: float = 0.0
    version: float = 0.0
    tilt: float = 0.0
    event: str = ""


@register
@dataclass(kw_only=True)
class Fovea(Message):
    """The multi-resolution fovea: ``images`` is 2×4×32×32 float32 (eye: left, right; level 0 =
    whole 256 window at 1/8 ... level 3 = central 32 at full resolution), grey levels in [0, 1].
    center: per eye (``left``/``right``), the attention window's centre [u, v] in that eye's
    image coordinates (pixels, continuous; the image centre for a centred camera)."""

    SCHEMA = "cambio/Fovea"
    header: Header = field(default_factory=_header)
    images: np.ndarray = array_field("float32", 4, "2×4×32×32")
    center: dict[str, list[float]] = field(default_factory=dict)


@register
@dataclass(kw_only=True)
class Features(Message):
    """A feature vector and the name of each entry (its layout). sight_error_deg: how far the
    eye frames it comes from looked off the last fixation's target, the larger of the two
    eyes' angles (deg) between optical axis and the direction to that target; ``None`` before
    any fixation. A frame rendered before the eyes arrived (a late frame) shows here."""

    SCHEMA = "cambio/Features"
    header: Header = field(default_factory=_header)
    vector: np.ndarray = array_field("float32", 1, "N")
    layout: list[str] = field(default_factory=list)
    sight_error_deg: float | None = None


MAX_LOG_TEXT = 4000
"""Characters of a log record's text that go on the wire (the rest is cut, marked ``…``)."""


@register
@dataclass(kw_only=True)
class Log(Message):
    """One record of a node's log, as the node writes it to stderr: ``level`` (``DEBUG``,
    ``INFO``, ``WARNING``, ``ERROR`` or ``CRITICAL``), ``node`` (the node's name), ``text``
    (the formatted message with any traceback, at most :data:`MAX_LOG_TEXT` characters); the
    header's stamp is the record's time (s)."""

    SCHEMA = "cambio/Log"
    header: Header = field(default_factory=_header)
    level: str
    node: str
    text: str


RECOGNITION_STATUSES = ("recognized", "learned", "unknown")
"""Values of :attr:`Recognition.status` (a change bumps ``Recognition.VERSION``)."""


@register
@dataclass(kw_only=True)
class Recognition(Message):
    """What the decision node recognized in a fixation: ``label``, the most active stored
    pattern's ``activation`` in [0, 1] (for a newly learned object, the best activation before
    it was stored), ``learned``: newly stored in long-term memory rather than recognized.
    ``object``: the scene object's name that was looked at (``""`` when the look was not for a
    named object), ``request_id``: the attention request whose fixation it was, ``tries``: the
    looks (feature vectors) it took (:mod:`cambio.decision.memory`). ``status``:
    ``recognized``, ``learned`` or ``unknown`` (not recognized: below the threshold in a look
    that does not learn, or about as close to two known labels, within the margin; ``label`` is
    then the closest one, not an answer). ``candidates`` and ``scores``: the two most active
    labels of memory (best first) and their activations, before the outcome. Version 2 added
    ``status``, ``candidates`` and ``scores`` (version 1 published nothing for an unknown)."""

    SCHEMA = "cambio/Recognition"
    VERSION = 2
    header: Header = field(default_factory=_header)
    label: str
    activation: float
    learned: bool = False
    object: str = ""
    request_id: int = 0
    tries: int = 1
    status: str = "recognized"
    candidates: list[str] = field(default_factory=list)
    scores: list[float] = field(default_factory=list)

    def content_error(self) -> str | None:
        if self.status not in RECOGNITION_STATUSES:
            return f"field 'status': {self.status!r} is not one of {list(RECOGNITION_STATUSES)}"
        if len(self.candidates) != len(self.scores):
            return (f"fields 'candidates' and 'scores' differ in length ({len(self.candidates)} "
                    f"and {len(self.scores)})")
        return None


@dataclass(kw_only=True)
class HeadInfo(Struct):
    """A head description (:class:`cambio.kinematics.HeadDescription`): ``tilt_axis_offset``
    [x, y, z] (m), ``eye_y`` {left, right} (m), ``limits`` per joint name [lower, upper (rad),
    max velocity (rad/s), max acceleration (rad/s²)]."""

    tilt_axis_offset: list[float]
    eye_y: dict[str, float]
    limits: dict[str, list[float]]


@dataclass(kw_only=True)
class SceneObject(Struct):
    """An object of the environment, as published on ``/env/scene``.

    id: its value in the object-identity images (:attr:`Depth.ids`), from 1. shape: a scene
    file's shape (sizes in metres: sphere [radius], box [x, y, z], cylinder [radius, height],
    plane [x, y], normal = local +z) or ``avatar`` (another agent's head). position: the
    centre (m; an avatar's: the point between its eyes). pose: world_T_object, 16 floats
    row-major (an avatar's: world_T_neck-pivot at zero joints). For an avatar, ``head`` is its
    head description and ``joints`` its current joint positions (rad), ``iris_color`` its
    irises' RGB in [0, 1] ([] = the default). mapped: whether the navigation node's global map
    holds it (False: an obstacle found only by looking)."""

    name: str
    shape: str
    position: list[float]
    size: list[float] = field(default_factory=list)
    color: list[float] = field(default_factory=list)
    id: int = 0
    pose: list[float] = field(default_factory=list)
    head: HeadInfo | None = None
    joints: dict[str, float] = field(default_factory=dict)
    mapped: bool = True
    iris_color: list[float] = field(default_factory=list)

    def pose_matrix(self) -> np.ndarray:
        return np.asarray(self.pose, dtype=float).reshape(4, 4)


@register
@dataclass(kw_only=True)
class Scene(Message):
    """The environment's world: every object and avatar with its pose, the one source of the
    scene for every other node.

    revision: counts the changes of what the cameras look at (a scene loaded, an avatar's
    joints); every frame says which revision it shows. scene_revision: the revision at which
    the current scene was loaded: its ids are those of frames with the same scene_revision.
    light: the direction toward the light (x, y, z, world frame) and the ambient share, as
    [x, y, z, ambient]; background: the background's RGB in [0, 1] ([] for either: the
    defaults): what a renderer fed by this message alone needs to draw the scene as the
    environment does."""

    SCHEMA = "cambio/Scene"
    VERSION = 4
    OLDER_VERSIONS = (3,)
    header: Header = field(default_factory=_header)
    objects: list[SceneObject] = field(default_factory=list)
    revision: int = 0
    scene_revision: int = 0
    light: list[float] = field(default_factory=list)
    background: list[float] = field(default_factory=list)

    def by_id(self) -> dict[int, str]:
        """The id → name table of the object-identity images."""
        table = {o.id: o.name for o in self.objects}
        table.setdefault(SELF_ID, SELF_NAME)  # the agent's own head: named in a group
        return table
