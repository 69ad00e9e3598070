"""Images the page shows that the graph does not publish as such: a depth view, the fovea
mosaic and a saliency view, each H×W×3 uint8 RGB ready for
:func:`cambio.render.png.encode_png`."""

from __future__ import annotations

import numpy as np

FOVEA_GAP = 2
"""Pixels between the fovea tiles of the mosaic."""


def depth_view(depth: np.ndarray) -> np.ndarray:
    """A depth image (H×W metres, ``inf`` on background) as grey levels: the nearest surface
    of the frame white, the farthest dark grey, background black."""
    if depth.ndim != 2:
        raise ValueError(f"expected an H×W depth image, got shape {depth.shape}")
    finite = np.isfinite(depth)
    grey = np.zeros(depth.shape, np.uint8)
    if finite.any():
        near, far = float(depth[finite].min()), float(depth[finite].max())
        scale = (far - near) or 1.0
        grey[finite] = (255.0 - 200.0 * (depth[finite] - near) / scale).astype(np.uint8)
    return np.repeat(grey[:, :, None], 3, axis=2)


def fovea_mosaic(images: np.ndarray) -> np.ndarray:
    """The fovea (E×L×S×S grey levels in [0, 1]: eye, level) as one image: a row per eye,
    levels left to right, tiles ``FOVEA_GAP`` pixels apart on black."""
    if images.ndim != 4 or images.shape[2] != images.shape[3]:
        raise ValueError(f"expected eye×level×S×S fovea images, got shape {images.shape}")
    eyes, levels, side, _ = images.shape
    tiles = (np.clip(np.nan_to_num(images, nan=0.0), 0.0, 1.0) * 255.0).astype(np.uint8)
    padded = np.pad(tiles, ((0, 0), (0, 0), (0, FOVEA_GAP), (0, FOVEA_GAP)))
    step = side + FOVEA_GAP
    out = padded.transpose(0, 2, 1, 3).reshape(eyes * step, levels * step)
    out = out[:-FOVEA_GAP, :-FOVEA_GAP]
    return np.repeat(out[:, :, None], 3, axis=2)


def saliency_view(smap: np.ndarray, cell: int, peaks: np.ndarray | None = None) -> np.ndarray:
    """A saliency map (h×w in [0, 1]) at image size (each cell ``cell``×``cell`` pixels), dark
    to bright orange, with its peaks (K×3 rows ``[u, v, value]`` in image pixels) marked by a
    white 3×3 dot, the strongest first."""
    if smap.ndim != 2 or cell < 1:
        raise ValueError(f"expected an h×w saliency map and a cell of ≥ 1 pixel, got shape "
                         f"{smap.shape} and cell {cell!r}")
    level = np.clip(np.nan_to_num(smap), 0.0, 1.0).repeat(cell, axis=0).repeat(cell, axis=1)
    out = (level[..., None] * np.array([255.0, 150.0, 40.0])).astype(np.uint8)
    h, w = out.shape[:2]
    for u, v, _ in np.asarray(peaks if peaks is not None else [], float).reshape(-1, 3):
        col, row = int(np.clip(u, 0, w - 1)), int(np.clip(v, 0, h - 1))
        out[max(row - 1, 0):row + 2, max(col - 1, 0):col + 2] = 255
    return out
