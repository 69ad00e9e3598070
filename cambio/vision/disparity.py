"""The disparity-vergence baseline: the approach the thesis argues against (§1, §3).

Instead of reading the attended point's depth from the Z-buffer, estimate it from the two eye
images alone, as real active-vision heads do: fixate a guess, measure the horizontal disparity
between the two foveas around the fixation, correct the guess, repeat until the disparity is
zero.

Disparity (:func:`estimate_disparity`): the central 16×16 patch of the reference eye's fovea
level is matched against horizontally shifted patches of the other eye's same level by
normalized cross-correlation (NCC), coarse to fine. Level 0 (1/8 resolution, the whole 256
window) is searched over ±8 of its pixels (±64 image pixels); each finer level (twice the
resolution, half the field) searches ±2 of its pixels around the coarser estimate, as long as
the predicted shift still fits in its 32-pixel field; the peak is refined to sub-pixel by a
parabola through the scores either side. A level stops the descent when the reference patch
has no texture (grey-level standard deviation below ``min_std``) or the best NCC is below
``min_peak``; the estimate is then as precise as the last level that matched. Vertical
disparity is taken as zero: both eyes share one tilt, so a point near the fixation is seen on
the same rows by both.

Depth (:func:`refine_depth`): the patch at the reference eye's window centre and its match in
the other eye define two rays; their closest point is the surface point the reference eye
fixates, and its position along the request's ray is the new depth guess. The disparity is
"zero" (converged) when its magnitude is within ``tolerance`` pixels of the finest level that
matched.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from cambio.camera import unproject
from cambio.messages import CameraInfo

from .fovea import FACTORS, LEVEL_SIZE, attention_window, fovea, grey

PATCH = 16
"""Side (level pixels) of the matched patch at the centre of each fovea level."""
MAX_SHIFT = (LEVEL_SIZE - PATCH) // 2
"""Largest shift (level pixels) that keeps the shifted patch inside a 32-pixel level."""


@dataclasses.dataclass(frozen=True)
class MatchParams:
    """Knobs of the matcher: coarse search (level-0 pixels), fine search (pixels of each finer
    level around the coarser estimate), texture and correlation thresholds."""

    coarse_search: int = MAX_SHIFT
    fine_search: int = 2
    min_std: float = 0.01
    min_peak: float = 0.6
    finest_level: int = 3


@dataclasses.dataclass(frozen=True)
class Disparity:
    """A disparity estimate: ``pixels`` (image pixels, other eye minus reference eye, along
    u), the finest fovea ``level`` that matched (its pixels are ``FACTORS[level]`` image
    pixels wide) and the NCC ``peak`` there."""

    pixels: float
    level: int
    peak: float

    @property
    def resolution(self) -> int:
        """Image pixels per pixel of the finest level that matched."""
        return FACTORS[self.level]


def ncc_shifts(template: np.ndarray, strip: np.ndarray) -> np.ndarray:
    """NCC of ``template`` (h×w) with every w-wide window of ``strip`` (h×W), by offset 0…W−w.

    Windows with no variance score −1."""
    windows = np.moveaxis(sliding_window_view(strip, template.shape[1], axis=1), 1, 0)
    t = template - template.mean()
    w = windows - windows.mean(axis=(1, 2), keepdims=True)
    num = np.einsum("nhw,hw->n", w, t)
    den = np.sqrt(np.einsum("nhw,nhw->n", w, w) * np.sum(t * t))
    return np.where(den > 0.0, num / np.where(den > 0.0, den, 1.0), -1.0)


def _subpixel(scores: np.ndarray, i: int) -> float:
    if 0 < i < len(scores) - 1:
        a, b, c = scores[i - 1], scores[i], scores[i + 1]
        curvature = a - 2.0 * b + c
        if curvature < 0.0:
            return i + 0.5 * (a - c) / curvature
    return float(i)


def _match_level(ref: np.ndarray, other: np.ndarray, centre: int, radius: int,
                 params: MatchParams) -> tuple[float, float] | None:
    """(shift in level pixels, peak) of the central patch of ``ref`` in ``other``."""
    lo = MAX_SHIFT
    template = ref[lo : lo + PATCH, lo : lo + PATCH]
    if template.std() < params.min_std:
        return None
    scores = ncc_shifts(template, other[lo : lo + PATCH, :])  # index i is shift i − MAX_SHIFT
    first, last = centre - radius + MAX_SHIFT, centre + radius + MAX_SHIFT
    best = first + int(np.argmax(scores[first : last + 1]))
    if scores[best] < params.min_peak:
        return None
    return _subpixel(scores, best) - MAX_SHIFT, float(scores[best])


def estimate_disparity(ref: np.ndarray, other: np.ndarray,
                       params: MatchParams = MatchParams()) -> Disparity | None:
    """Coarse-to-fine horizontal disparity between two 4×32×32 foveas (see the module doc).

    ``None`` when even level 0 finds no textured patch or no match."""
    if ref.shape != (len(FACTORS), LEVEL_SIZE, LEVEL_SIZE) or other.shape != ref.shape:
        raise ValueError(f"expected two 4×32×32 foveas, got {ref.shape} and {other.shape}")
    if not 0 < params.coarse_search <= MAX_SHIFT:
        raise ValueError(f"coarse_search must be in 1…{MAX_SHIFT}, got {params.coarse_search}")
    found: Disparity | None = None
    for level, f in enumerate(FACTORS[: params.finest_level + 1]):
        if found is None:
            centre, radius = 0, params.coarse_search
        else:
            centre, radius = round(found.pixels / f), params.fine_search
            if abs(centre) + radius > MAX_SHIFT:
                break  # the coarser estimate does not fit in this level's field
        match = _match_level(ref[level], other[level], centre, radius, params)
        if match is None:
            break
        found = Disparity(pixels=match[0] * f, level=level, peak=match[1])
    return found


def ray(camera: CameraInfo, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """(origin, unit direction) in the world frame of the ray through image point (u, v)."""
    origin = camera.pose_matrix()[:3, 3]
    direction = unproject(u, v, 1.0, camera) - origin
    return origin, direction / np.linalg.norm(direction)


def closest_point(o1: np.ndarray, d1: np.ndarray, o2: np.ndarray,
                  d2: np.ndarray) -> np.ndarray | None:
    """Midpoint of the shortest segment between two rays (unit directions), or ``None`` when
    they are parallel or meet behind either origin."""
    w = o1 - o2
    b = float(d1 @ d2)
    denom = 1.0 - b * b
    if denom < 1e-12:
        return None
    t1 = (b * float(d2 @ w) - float(d1 @ w)) / denom
    t2 = (float(d2 @ w) - b * float(d1 @ w)) / denom
    if t1 <= 0.0 or t2 <= 0.0:
        return None
    return 0.5 * (o1 + t1 * d1 + o2 + t2 * d2)


@dataclasses.dataclass(frozen=True)
class DepthStep:
    """One vergence step: the new ``depth`` (m along the request's ray) and its ``point``
    (world, m), the ``disparity`` measured and whether it counts as zero (``converged``)."""

    depth: float
    point: np.ndarray
    disparity: Disparity
    converged: bool


class DisparityError(ValueError):
    """The disparity baseline cannot go on; the message says why."""


def eye_fovea(image: np.ndarray) -> np.ndarray:
    """4×32×32 fovea of an RGB eye image, windowed at the image centre."""
    return fovea(attention_window(grey(image)))


def refine_depth(request_ray: tuple[Sequence[float], Sequence[float]],
                 ref_image: np.ndarray, ref_camera: CameraInfo,
                 other_image: np.ndarray, other_camera: CameraInfo,
                 tolerance: float = 0.5, params: MatchParams = MatchParams()) -> DepthStep:
    """One step of disparity vergence from a pair of eye images taken while both eyes fixate
    a point of ``request_ray`` = (origin, unit direction).

    Raises :class:`DisparityError` when the foveas do not match (no texture, no
    correlation) or the disparity implies no point in front of both eyes."""
    disparity = estimate_disparity(eye_fovea(ref_image), eye_fovea(other_image), params)
    if disparity is None:
        raise DisparityError("no textured patch at the fixation matches between the eyes")
    u0, v0 = ref_camera.width // 2, ref_camera.height // 2
    u1, v1 = other_camera.width // 2 + disparity.pixels, other_camera.height // 2
    surface = closest_point(*ray(ref_camera, u0, v0), *ray(other_camera, u1, v1))
    if surface is None:
        raise DisparityError(f"a disparity of {disparity.pixels:.2f} px puts the point at or "
                             "beyond infinity")
    origin = np.asarray(request_ray[0], dtype=float)
    direction = np.asarray(request_ray[1], dtype=float)
    depth = float((surface - origin) @ direction)
    if not math.isfinite(depth) or depth <= 0.0:
        raise DisparityError(f"the matched point lies behind the request's camera "
                             f"(depth {depth:.3g} m)")
    converged = abs(disparity.pixels) <= tolerance * disparity.resolution
    return DepthStep(depth=depth, point=origin + depth * direction, disparity=disparity,
                     converged=converged)
