"""The multi-resolution fovea of thesis §5.2.

From a 256×256 attention window, four 32×32 images: level 0 is the whole window box-filtered
8×8 and sampled every 8 pixels, level 1 the central 128×128 filtered 4×4, level 2 the central
64×64 filtered 2×2 and level 3 the central 32×32 as is. A box filter followed by sampling every
``f`` pixels is the mean of each non-overlapping ``f``×``f`` block, computed here with a
reshape and two sums (rows of each block first, then columns; no pixel loops). Each level covers half the width of the one before.

Images are grey levels in [0, 1], row 0 at the top (``grey``).
"""

from __future__ import annotations

import numpy as np

WINDOW = 256
"""Side of the attention window (pixels)."""

LEVEL_SIZE = 32
"""Side of each fovea image (pixels)."""

FACTORS = (8, 4, 2, 1)
"""Box-filter size of each level; level ``k`` covers the central ``32·FACTORS[k]`` pixels."""

LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32) / 255.0
"""ITU-R BT.601 luma weights, scaled so that a uint8 RGB image maps to [0, 1]."""


def grey(image: np.ndarray) -> np.ndarray:
    """An H×W×3 uint8 RGB image as H×W float32 grey levels in [0, 1] (BT.601 luma)."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an H×W×3 RGB image, got shape {image.shape}")
    return image.astype(np.float32) @ LUMA


def attention_window(img: np.ndarray, center: tuple[int, int] | None = None) -> np.ndarray:
    """The 256×256 window of a grey image ``img`` (H×W) centred on the image point ``center``.

    ``center`` = (u, v) are integer continuous image coordinates (pixel (u, v) covers
    [u, u+1) × [v, v+1)): the window spans columns ``u − 128 … u + 127`` and rows
    ``v − 128 … v + 127``. By default it is (W // 2, H // 2), the principal point of a centred
    camera, so a 256×256 eye image is its own window. Parts of the window outside the image are
    filled with the nearest edge pixel.
    """
    if img.ndim != 2:
        raise ValueError(f"expected an H×W grey image, got shape {img.shape}")
    h, w = img.shape
    u, v = (w // 2, h // 2) if center is None else (int(center[0]), int(center[1]))
    half = WINDOW // 2
    if (u - half, v - half) == (0, 0) and (w, h) == (WINDOW, WINDOW):
        return img
    cols = np.clip(np.arange(u - half, u + half), 0, w - 1)
    rows = np.clip(np.arange(v - half, v + half), 0, h - 1)
    return img[np.ix_(rows, cols)]


def fovea(window: np.ndarray) -> np.ndarray:
    """The four fovea levels (4×32×32, same dtype as ``window``) of a 256×256 grey window."""
    if window.shape != (WINDOW, WINDOW):
        raise ValueError(f"the attention window must be {WINDOW}×{WINDOW}, got {window.shape}")
    levels = []
    for f in FACTORS:
        side = LEVEL_SIZE * f
        lo = (WINDOW - side) // 2
        crop = window[lo : lo + side, lo : lo + side]
        levels.append(_block_mean(crop, f))
    return np.stack(levels).astype(window.dtype, copy=False)


def _block_mean(img: np.ndarray, f: int) -> np.ndarray:
    """Mean of each non-overlapping f×f block of a square image whose side is 32·f."""
    side = img.shape[0]
    rows = img.reshape(LEVEL_SIZE, f, side).sum(axis=1)
    return rows.reshape(LEVEL_SIZE, LEVEL_SIZE, f).sum(axis=2) / (f * f)


def binocular_fovea(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The 2×4×32×32 float32 fovea of two RGB eye images, each windowed at its centre."""
    return np.stack([fovea(attention_window(grey(img))) for img in (left, right)])
