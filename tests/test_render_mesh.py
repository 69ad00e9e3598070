"""Primitive meshes: outward winding (back faces can be culled) and tessellation tolerance."""

from __future__ import annotations

import numpy as np
import pytest

from cambio.render import mesh


def _face_normals(m: mesh.Mesh) -> tuple[np.ndarray, np.ndarray]:
    p = m.positions[m.triangles].astype(float)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = np.linalg.norm(n, axis=1)
    return n, area


@pytest.mark.parametrize("m", [mesh.sphere(0.1), mesh.box((0.2, 0.3, 0.4)),
                               mesh.cylinder(0.05, 0.3), mesh.plane((1.0, 2.0))],
                         ids=["sphere", "box", "cylinder", "plane"])
def test_triangles_wind_counter_clockwise_seen_from_outside(m: mesh.Mesh) -> None:
    n, area = _face_normals(m)
    keep = area > 1e-12  # a UV sphere has degenerate triangles at its poles
    vertex_normals = m.normals[m.triangles[keep]].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", n[keep], vertex_normals) > 0)
    assert m.triangles.max() < len(m.positions)


@pytest.mark.parametrize(("radius", "tol"), [(0.02, 1e-4), (0.1, 1e-4), (0.5, 5e-5)])
def test_sphere_facets_stay_within_twice_the_tolerance_of_the_surface(radius: float,
                                                                      tol: float) -> None:
    m = mesh.sphere(radius, tol)
    np.testing.assert_allclose(np.linalg.norm(m.positions, axis=1), radius, rtol=1e-6)
    p = m.positions[m.triangles].astype(float)
    centroids = p.mean(axis=1)  # the facet points farthest from the sphere are near these
    gap = radius - np.linalg.norm(centroids, axis=1)
    assert gap.max() <= 2 * tol


def test_finer_tolerance_means_more_segments() -> None:
    assert mesh.segments(0.1, 1e-5) > mesh.segments(0.1, 1e-4) > mesh.segments(0.1, 1e-3)
    assert mesh.segments(0.001, 1.0) == 12
