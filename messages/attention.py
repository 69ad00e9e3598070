"""Messages of attention: saliency maps (``/perception/saliency``) and the outcome of a search
(``/decision/search``). Metres, radians, seconds; REP 103 world frame."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from .base import Header, Message, array_field, register
from .graph import CameraInfo, point_problem


def _header() -> Header:
    return Header()


@register
@dataclass(kw_only=True)
class Saliency(Message):
    """The bottom-up saliency map of one camera's image (:mod:`cambio.vision.saliency`).

    The header's stamp is the image's. ``camera``: the image's camera (intrinsics and world
    pose when it was taken). ``map``: h×w float32 in [0, 1], each cell covering
    ``camera.width / w`` × ``camera.height / h`` image pixels (cell (0, 0) at the top left).
    ``peaks``: the most salient points, strongest first, each ``[u, v, value]`` (continuous
    image coordinates in pixels, saliency in [0, 1]). ``peak_features``: one row per peak, the
    features of the camera's attention window centred there (K×N float32, entry names in
    ``layout``, those of :data:`cambio.vision.features.LAYOUT` for that eye; ``None`` for a
    camera that is not an eye)."""

    SCHEMA = "cambio/Saliency"
    header: Header = field(default_factory=_header)
    camera: CameraInfo
    map: np.ndarray = array_field("float32", 2, "h×w")
    cell_px: float = 1.0
    peaks: list[list[float]] = field(default_factory=list)
    peak_features: np.ndarray | None = array_field("float32", 2, "K×N", default=None)
    layout: list[str] = field(default_factory=list)

    def content_error(self) -> str | None:
        problem = self.camera.problem((self.camera.height, self.camera.width))
        if problem:
            return problem
        h, w = self.map.shape
        if not (math.isfinite(self.cell_px) and self.cell_px >= 1.0):
            return f"field 'cell_px': expected a finite number ≥ 1, got {self.cell_px!r}"
        if (h < 1 or w < 1 or (h - 1) * self.cell_px >= self.camera.height
                or (w - 1) * self.cell_px >= self.camera.width):
            return (f"field 'map': a {w}×{h} map of {self.cell_px:g}-pixel cells for a "
                    f"{self.camera.width}×{self.camera.height} camera (expected at least 1×1 "
                    "and no cell wholly outside the image)")
        if not np.all(np.isfinite(self.map)):
            return "field 'map': non-finite values"
        for i, p in enumerate(self.peaks):
            if len(p) != 3 or not all(math.isfinite(x) for x in p):
                return f"field 'peaks': peak {i} is not three finite numbers [u, v, value]"
        if self.peak_features is not None and self.peak_features.shape != (
                len(self.peaks), len(self.layout)):
            return (f"field 'peak_features': shape {list(self.peak_features.shape)}, expected "
                    f"[{len(self.peaks)}, {len(self.layout)}] (peaks × layout)")
        if self.peak_features is not None and not np.all(np.isfinite(self.peak_features)):
            return "field 'peak_features': non-finite values"
        return None


class SearchStatus(str, enum.Enum):
    """Values of :attr:`SearchResult.status` (the one list; a change bumps
    ``SearchResult.VERSION``)."""

    SEARCHING = "searching"
    FOUND = "found"
    NOT_FOUND = "not_found"

    def __str__(self) -> str:
        return self.value


@register
@dataclass(kw_only=True)
class SearchResult(Message):
    """A search for a learned label (decision mode ``search``): ``searching`` when it starts,
    then ``found`` or ``not_found``. ``search_id`` counts the node's searches. ``fixations``:
    the fixations made so far (the one that recognized the label included); ``budget``: the
    most it may make. For ``found``: ``point``, the fixated world point (m), ``object``, the
    name perception gave the surface there (``""`` when it knows none) and ``activation``, the
    recognition's. ``reason``: why it was not found."""

    SCHEMA = "cambio/SearchResult"
    header: Header = field(default_factory=_header)
    label: str
    status: str
    search_id: int = 0
    fixations: int = 0
    budget: int = 0
    point: list[float] | None = None
    object: str = ""
    activation: float = 0.0
    reason: str = ""

    def content_error(self) -> str | None:
        if self.status not in {s.value for s in SearchStatus}:
            return (f"field 'status': {self.status!r} is not one of "
                    f"{[s.value for s in SearchStatus]}")
        if self.point is not None:
            return point_problem(self.point, "field 'point'")
        return None
