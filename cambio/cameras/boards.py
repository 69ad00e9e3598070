"""Checkerboards for cambio's renderer: calibration targets at known geometry.

A board with ``cols`` × ``rows`` inner corners (OpenCV's convention) of squares ``square``
metres wide. Its frame: the inner corners at (i·square, j·square, 0) for i < cols, j < rows,
in the order :func:`cambio.cameras.calibration.board_points` lists them; it is meant to be
seen from its −z side (its +z axis points away from the camera). The black squares lie in the
board's plane and a white backing, a square wider on every side (the quiet border the corner
detector needs), 1 mm behind it.
"""

from __future__ import annotations

import numpy as np

from cambio.render.scene import LightSpec, ObjectSpec, Scene

BACKING_GAP_M = 0.001
"""How far (m) the white backing lies behind the black squares."""


def checkerboard(board: tuple[int, int], square: float, pose: np.ndarray,
                 name: str = "board") -> tuple[ObjectSpec, ...]:
    """The board's objects (planes) at world_T_board ``pose`` (4×4, metres)."""
    cols, rows = board
    pose = np.asarray(pose, dtype=float)

    def at(x: float, y: float, z: float) -> np.ndarray:
        local = np.eye(4)
        local[:3, 3] = (x, y, z)
        return pose @ local

    width, height = (cols + 3) * square, (rows + 3) * square
    objects = [ObjectSpec(f"{name}_backing", "plane", (width, height),
                          at((cols - 1) * square / 2, (rows - 1) * square / 2, BACKING_GAP_M),
                          (1.0, 1.0, 1.0))]
    for a in range(cols + 1):
        for b in range(rows + 1):
            if (a + b) % 2 == 0:
                objects.append(ObjectSpec(f"{name}_{a}_{b}", "plane", (square, square),
                                          at((a - 0.5) * square, (b - 0.5) * square, 0.0),
                                          (0.0, 0.0, 0.0)))
    return tuple(objects)


def board_scene(board: tuple[int, int], square: float, pose: np.ndarray) -> Scene:
    """A scene with only the board, evenly lit (ambient light only: flat black and white)."""
    return Scene(objects=checkerboard(board, square, pose),
                 light=LightSpec(direction=(0.0, 0.0, 1.0), ambient=1.0),
                 background=(0.5, 0.5, 0.5))
