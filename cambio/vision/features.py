"""Gaussian-derivative features of thesis §5.3 (eq. 5.3–5.5).

Six 7×7 kernels (s = 3, σ = 1.7), derivatives of order 0, 1 and 2 of a Gaussian in x and in
y, exactly as the thesis writes them, with a = −1/(2σ²) and λ = 1/(σ√(2π))::

    g_x⁰(x, y) = λ·e^(a·x²)                     g_y⁰(x, y) = λ·e^(a·y²)              (5.3)
    g_x¹(x, y) = 2aλ·e^(a(x²+y²))·x             g_y¹(x, y) = 2aλ·e^(a(x²+y²))·y      (5.4)
    g_x²(x, y) = 2aλ·e^(a(x²+y²))·(2a·x² + 1)   g_y²(x, y) = 2aλ·e^(a(x²+y²))·(2a·y² + 1)  (5.5)

for x, y ∈ {−3, …, 3}; x is the column offset (to the right), y the row offset (down, as image
rows and the optical frame's y). Kernel arrays are indexed ``[y + 3, x + 3]``.

Normalisation. The thesis rescales its kernels to integers and then normalises them to avoid
overflow; in floating point there is no overflow, so the kernels here are the equations'
values (:data:`EQ_KERNELS`) with one gain per kernel chosen so that each map has a meaning
(:data:`KERNELS`, the ones applied):

- order 0: divided by its sum, so a uniform image of grey level c gives c (unit DC gain);
- order 1: already zero-sum (antisymmetric); divided by its response to a unit ramp, so the
  map is the image's slope along x (or y) in grey levels per pixel;
- order 2: its mean is removed first, because the truncated kernel does not sum to zero and
  would otherwise add a multiple of the local brightness (which order 0 already measures) to
  the curvature; then divided by its response to the parabola d²/2, so the map is the
  second derivative along x (or y) in grey levels per pixel².

Each kernel is applied by 2-D convolution (eq. 5.2; the kernel is flipped, which matters only
for the antisymmetric order 1) over the *valid* part of each 32×32 fovea image, i.e. the
26×26 output pixels whose 7×7 neighbourhood lies inside the image, so no border values are
invented. Each of the 48 maps (2 eyes × 4 levels × 6 kernels) is reduced to its mean and
its (population) variance: the thesis' 96 entries (:data:`GREY_LAYOUT`).

Colour (an extension, not in the thesis). The grey-level statistics are nearly the same for
two objects side by side far away, whose foveas show much the same picture shifted by a few
pixels (the default scene's shelf and the purple ball on it, 3.8 m away: 0.82–0.88 against a
0.85 threshold). What tells them apart is the colour of the fixated spot itself, which the grey
levels drop. :func:`colour_features` adds, for each eye, the mean chromaticity (r, g, b, each
channel over their sum, so shading leaves it unchanged) of the central
:data:`COLOUR_PATCH`² pixels of the eye image (the centre of the fovea's finest level): 6
entries (:data:`COLOUR_LAYOUT`). The full vector (:func:`features`, layout :data:`LAYOUT`) is
the 96 grey entries followed by the 6 colour ones; :func:`feature_blocks` tells the two apart,
so that recognition can require both to agree (:mod:`cambio.decision.memory`).
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from cambio.messages.topics import EYES

SIGMA = 1.7
S = 3
SIZE = 2 * S + 1
A = -1.0 / (2.0 * SIGMA**2)
LAMBDA = 1.0 / (SIGMA * np.sqrt(2.0 * np.pi))

KERNEL_NAMES = ("g0x", "g0y", "g1x", "g1y", "g2x", "g2y")
"""Kernel order in every array and in the layout: order 0, 1, 2, each in x then y."""

LEVELS = 4
STATS = ("mean", "var")


def eq_kernel(order: int, direction: str, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Eq. 5.3–5.5 evaluated at offsets ``x`` (columns) and ``y`` (rows), broadcast."""
    if direction not in ("x", "y"):
        raise ValueError(f"direction must be 'x' or 'y', got {direction!r}")
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    d = x if direction == "x" else y
    if order == 0:
        return LAMBDA * np.exp(A * d**2)
    envelope = 2.0 * A * LAMBDA * np.exp(A * (x**2 + y**2))
    if order == 1:
        return envelope * d
    if order == 2:
        return envelope * (2.0 * A * d**2 + 1.0)
    raise ValueError(f"order must be 0, 1 or 2, got {order!r}")


def _grid() -> tuple[np.ndarray, np.ndarray]:
    offsets = np.arange(-S, S + 1, dtype=float)
    y, x = np.meshgrid(offsets, offsets, indexing="ij")
    return x, y


def _eq_kernels() -> np.ndarray:
    x, y = _grid()
    return np.stack([eq_kernel(int(n[1]), n[2], x, y) for n in KERNEL_NAMES])


def _normalised(eq: np.ndarray) -> np.ndarray:
    """Apply the gains documented in the module docstring to the six equation kernels."""
    x, y = _grid()
    out = []
    for name, k in zip(KERNEL_NAMES, eq, strict=True):
        order, d = int(name[1]), (x if name[2] == "x" else y)
        if order == 0:
            k = k / k.sum()
        elif order == 1:
            k = k / np.sum(k * -d)  # convolution with the ramp I = d
        else:
            k = k - k.mean()
            k = k / np.sum(k * d**2 / 2.0)  # convolution with the parabola I = d²/2
        out.append(k)
    return np.stack(out)


EQ_KERNELS = _eq_kernels()
"""6×7×7 float64: the equations' values, in :data:`KERNEL_NAMES` order."""

KERNELS = _normalised(EQ_KERNELS)
"""6×7×7 float64: the kernels applied (normalised as documented above)."""

_CONV_MATRIX = KERNELS[:, ::-1, ::-1].reshape(len(KERNEL_NAMES), -1).T.astype(np.float32)

GREY_LAYOUT = tuple(
    f"{eye}/L{level}/{kernel}/{stat}"
    for eye in EYES
    for level in range(LEVELS)
    for kernel in KERNEL_NAMES
    for stat in STATS
)
"""Name of each grey-level entry (the thesis' features): eye, fovea level, kernel, statistic
(96)."""

COLOUR_PATCH = 8
"""Side (pixels) of the central patch of each eye image whose chromaticity is measured."""
CHANNELS = ("r", "g", "b")
COLOUR_LAYOUT = tuple(f"{eye}/colour/{c}" for eye in EYES for c in CHANNELS)
"""Name of each colour entry: eye, chromaticity channel (6)."""

LAYOUT = GREY_LAYOUT + COLOUR_LAYOUT
"""Name of each entry of the published feature vector (102): grey levels, then colour."""


def feature_maps(images: np.ndarray) -> np.ndarray:
    """Convolve each N×N image of ``images`` (…×N×N) with the six kernels, valid part only.

    Returns …×6×(N−6)×(N−6) float32.
    """
    images = np.asarray(images, dtype=np.float32)
    if images.ndim < 2 or images.shape[-1] < SIZE or images.shape[-2] < SIZE:
        raise ValueError(f"images must be at least {SIZE}×{SIZE}, got shape {images.shape}")
    lead, (h, w) = images.shape[:-2], images.shape[-2:]
    patches = sliding_window_view(images, (SIZE, SIZE), axis=(-2, -1))
    responses = patches.reshape(-1, SIZE * SIZE) @ _CONV_MATRIX
    maps = responses.reshape(*lead, h - SIZE + 1, w - SIZE + 1, len(KERNEL_NAMES))
    return np.moveaxis(maps, -1, -3)


def feature_vector(fovea: np.ndarray) -> np.ndarray:
    """The 96-entry float32 feature vector (layout :data:`LAYOUT`) of a 2×4×32×32 fovea."""
    if fovea.shape[:2] != (len(EYES), LEVELS) or fovea.ndim != 4:
        raise ValueError(f"expected a 2×4×N×N fovea, got shape {fovea.shape}")
    maps = feature_maps(fovea).reshape(fovea.shape[0] * fovea.shape[1] * len(KERNEL_NAMES), -1)
    mean = maps.mean(axis=1)
    dev = maps - mean[:, None]
    var = np.einsum("ij,ij->i", dev, dev) / maps.shape[1]
    return np.stack([mean, var], axis=-1).reshape(-1).astype(np.float32)


def colour_features(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The 6 colour entries (layout :data:`COLOUR_LAYOUT`, float32) of two H×W×3 uint8 RGB eye
    images (each at least ``COLOUR_PATCH`` pixels a side): the :func:`chromaticity` of each at
    its centre (the attention window's)."""
    for image in (left, right):
        if image.ndim != 3 or image.shape[2] != 3 or min(image.shape[:2]) < COLOUR_PATCH:
            raise ValueError(f"expected an H×W×3 RGB image of at least {COLOUR_PATCH} pixels, "
                             f"got shape {image.shape}")
    return np.concatenate([chromaticity(left), chromaticity(right)])


def chromaticity(image: np.ndarray, center: tuple[int, int] | None = None) -> np.ndarray:
    """The mean chromaticity (r, g, b over their sum; float32) of the ``COLOUR_PATCH``² pixels
    of an H×W×3 uint8 RGB image around ``center`` = (u, v) (default (W // 2, H // 2)): pixels
    ``u − 4 … u + 3``, likewise in rows, those inside the image (the pixel nearest ``center``
    when none is). A black patch has chromaticity (1/3, 1/3, 1/3)."""
    if image.ndim != 3 or image.shape[2] != 3 or not image.size:
        raise ValueError(f"expected an H×W×3 RGB image, got shape {image.shape}")
    h, w = image.shape[:2]
    u, v = (w // 2, h // 2) if center is None else (int(center[0]), int(center[1]))
    half = COLOUR_PATCH // 2
    patch = image[max(v - half, 0):max(v + half, 1), max(u - half, 0):max(u + half, 1)]
    if not patch.size:
        patch = image[min(max(v, 0), h - 1), min(max(u, 0), w - 1)][None, None]
    mean = patch.reshape(-1, 3).astype(np.float64).mean(axis=0) + 1.0  # black: neutral, not 0/0
    return (mean / mean.sum()).astype(np.float32)


def features(fovea: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The published 102-entry vector (layout :data:`LAYOUT`): :func:`feature_vector` of the
    2×4×32×32 ``fovea`` of the RGB eye images ``left`` and ``right``, then their
    :func:`colour_features`."""
    return np.concatenate([feature_vector(fovea), colour_features(left, right)])


def feature_blocks(layout: tuple[str, ...] | list[str]) -> list[np.ndarray]:
    """Indices of ``layout``'s grey-level entries and of its colour entries (``*/colour/*``),
    leaving out a block that has none."""
    colour = np.array(["/colour/" in name for name in layout], dtype=bool)
    return [idx for idx in (np.flatnonzero(~colour), np.flatnonzero(colour)) if len(idx)]
