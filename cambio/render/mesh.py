"""Triangle meshes of the scene primitives, in each primitive's own frame (metres).

Curved surfaces are tessellated to a chord tolerance: the distance between a facet edge and
the true surface is at most ``tol`` (default 0.1 mm), so a point read back from the depth
buffer lies within about 2·tol of the analytic surface. Triangles wind counter-clockwise seen
from outside, so back faces can be culled.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

DEFAULT_TOL = 1e-4
"""Default chord tolerance (m)."""


@dataclasses.dataclass(frozen=True)
class Mesh:
    """``positions`` and ``normals`` (N×3 float32), ``triangles`` (M×3 uint32 vertex indices)."""

    positions: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray

    def interleaved(self) -> np.ndarray:
        """N×6 float32: position then normal, as uploaded to the GPU."""
        return np.ascontiguousarray(np.hstack([self.positions, self.normals]), dtype=np.float32)


def _mesh(positions: np.ndarray, normals: np.ndarray, triangles: np.ndarray) -> Mesh:
    return Mesh(np.asarray(positions, np.float32), np.asarray(normals, np.float32),
                np.asarray(triangles, np.uint32))


MAX_SEGMENTS = 512
"""Segments around a circle at most: a huge radius gets a coarser tessellation (chords more
than ``tol`` inside), never a huge mesh (a 512-segment sphere is 131 k vertices)."""


def segments(radius: float, tol: float = DEFAULT_TOL, minimum: int = 12) -> int:
    """Segments around a circle of ``radius`` so that no chord is more than ``tol`` inside,
    within [``minimum``, :data:`MAX_SEGMENTS`]."""
    ratio = min(tol / radius, 1.0)
    step = 2.0 * math.acos(1.0 - ratio)
    if step <= 2.0 * math.pi / MAX_SEGMENTS:  # also a step of 0 (tol/radius below 1e-16)
        return MAX_SEGMENTS
    return min(MAX_SEGMENTS, max(minimum, math.ceil(2.0 * math.pi / step)))


def _grid_triangles(rows: int, cols: int) -> np.ndarray:
    """Two CCW triangles per cell of a (rows+1)×(cols+1) vertex grid, row-major."""
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (i * (cols + 1) + j).ravel()
    b, c, d = a + cols + 1, a + cols + 2, a + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def sphere(radius: float, tol: float = DEFAULT_TOL) -> Mesh:
    """A UV sphere centred on the origin."""
    cols = segments(radius, tol)
    rows = max(6, cols // 2)
    theta = np.linspace(0.0, math.pi, rows + 1)[:, None]
    phi = np.linspace(0.0, 2.0 * math.pi, cols + 1)[None, :]
    n = np.stack(np.broadcast_arrays(np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                                     np.cos(theta)), axis=-1).reshape(-1, 3)
    return _mesh(radius * n, n, _grid_triangles(rows, cols))


def box(size: tuple[float, float, float]) -> Mesh:
    """An axis-aligned box of edge lengths ``size`` centred on the origin."""
    half = np.asarray(size, dtype=float) / 2.0
    axes = np.eye(3)
    positions: list[Any] = []
    normals: list[Any] = []
    tris: list[Any] = []
    for k in range(3):
        for sign in (1.0, -1.0):
            n = sign * axes[k]
            s, t = axes[(k + 1) % 3], axes[(k + 2) % 3]
            if sign < 0:
                s, t = t, s  # keep s × t = n
            corners = [n - s - t, n + s - t, n + s + t, n - s + t]
            base = len(positions)
            positions += [c * half for c in corners]
            normals += [n] * 4
            tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return _mesh(np.array(positions), np.array(normals), np.array(tris))


def cylinder(radius: float, height: float, tol: float = DEFAULT_TOL) -> Mesh:
    """A closed cylinder along z, centred on the origin."""
    cols = segments(radius, tol)
    phi = np.linspace(0.0, 2.0 * math.pi, cols + 1)
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    z = np.array([0.0, 0.0, height / 2.0])
    side_p = np.concatenate([radius * ring - z, radius * ring + z])
    side_t = _grid_triangles(1, cols)
    # the side grid runs bottom row then top row; _grid_triangles' winding (a, b, c) goes
    # bottom j -> top j -> top j+1, which faces inward here, so flip it
    side_t = side_t[:, ::-1]
    parts = [(side_p, np.concatenate([ring, ring]), side_t)]
    for sign in (1.0, -1.0):
        rim = radius * ring[:-1] + sign * z
        p = np.concatenate([sign * z[None, :], rim])
        k = np.arange(1, cols + 1)
        t = np.stack([np.zeros(cols, int), k, k % cols + 1], axis=1)
        parts.append((p, np.tile([0.0, 0.0, sign], (cols + 1, 1)), t if sign > 0 else t[:, ::-1]))
    return _concat(parts)


def plane(size: tuple[float, float]) -> Mesh:
    """A two-sided rectangle in the xy plane (front normal +z), centred on the origin."""
    hx, hy = size[0] / 2.0, size[1] / 2.0
    quad = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
    front = np.array([[0, 1, 2], [0, 2, 3]])
    return _concat([(quad, np.tile([0.0, 0.0, 1.0], (4, 1)), front),
                    (quad, np.tile([0.0, 0.0, -1.0], (4, 1)), front[:, ::-1])])


def _concat(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Mesh:
    positions, normals, tris, offset = [], [], [], 0
    for p, n, t in parts:
        positions.append(p)
        normals.append(n)
        tris.append(np.asarray(t) + offset)
        offset += len(p)
    return _mesh(np.concatenate(positions), np.concatenate(normals), np.concatenate(tris))


def primitive(shape: str, dims: tuple[float, ...], tol: float = DEFAULT_TOL) -> Mesh:
    """The mesh of a scene primitive (see :class:`cambio.render.scene.ObjectSpec`)."""
    if shape == "sphere":
        return sphere(dims[0], tol)
    if shape == "box":
        return box((dims[0], dims[1], dims[2]))
    if shape == "cylinder":
        return cylinder(dims[0], dims[1], tol)
    if shape == "plane":
        return plane((dims[0], dims[1]))
    raise ValueError(f"unknown shape {shape!r}")
