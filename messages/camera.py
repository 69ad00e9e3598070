"""The camera node's health (topic ``/camera/state``): whether real eye cameras deliver.

Seconds throughout; the header's stamp is when the state was sent.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from .base import Header, Message, register


def _header() -> Header:
    return Header()


class CameraPhase(str, enum.Enum):
    """Values of :attr:`CameraState.phase` (the one list; a change bumps
    ``CameraState.VERSION``).

    ``starting``: the sources are open, no pair published yet; ``streaming``: pairs go out;
    ``waiting_joints``: frames arrive but no joint state covers their capture time, so no
    pose can be given and nothing is published; ``reconnecting``: a live camera dropped out
    (unplugged, no frame for ``stall_s``) and is being reopened: no frame goes out until
    both cameras deliver again, and ``reason`` says which source, why, the attempts so far
    and when the next one starts; ``fault``: a source stopped for good (the end of its file
    or folder, frames of the wrong size, a live camera with reopening off): no frame goes
    out after it, and ``reason`` says which source and why. Version 2 added
    ``reconnecting``."""

    STARTING = "starting"
    STREAMING = "streaming"
    WAITING_JOINTS = "waiting_joints"
    RECONNECTING = "reconnecting"
    FAULT = "fault"

    def __str__(self) -> str:
        return self.value


CAMERA_PHASES = tuple(p.value for p in CameraPhase)


@register
@dataclass(kw_only=True)
class CameraState(Message):
    """The stereo cameras' state, sent on each change of phase, at each failed attempt to
    reopen a camera and once a second.

    ``pairs``: left/right pairs published so far; ``rate_hz``: pairs per second over the last
    second; ``dropped``: frames dropped so far (no partner within the pairing tolerance, no
    joint state for their capture time, the node's loop lagging behind the cameras, or
    frames of one camera while the other is reconnecting);
    ``pair_error_s``: the latest pair's capture-time difference |t_left − t_right|
    (and ``max_pair_error_s`` the largest so far); ``latency_s``: the configured delay between
    a frame's exposure and its arrival, subtracted from the arrival time to give the capture
    time at which the joint states are interpolated; ``sources``: the two sources as given."""

    SCHEMA = "cambio/CameraState"
    VERSION = 2
    header: Header = field(default_factory=_header)
    phase: str = CameraPhase.STARTING.value
    reason: str = ""
    pairs: int = 0
    dropped: int = 0
    rate_hz: float = 0.0
    pair_error_s: float = 0.0
    max_pair_error_s: float = 0.0
    latency_s: float = 0.0
    sources: list[str] = field(default_factory=list)

    def content_error(self) -> str | None:
        if self.phase not in CAMERA_PHASES:
            return f"field 'phase': {self.phase!r} is not one of {list(CAMERA_PHASES)}"
        for name in ("rate_hz", "pair_error_s", "max_pair_error_s", "latency_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                return f"field {name!r}: expected a finite number >= 0, got {value!r}"
        if self.pairs < 0 or self.dropped < 0:
            return f"fields 'pairs', 'dropped': expected >= 0, got {self.pairs}, {self.dropped}"
        return None
