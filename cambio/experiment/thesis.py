"""What chapter 6 of the thesis states, in its own units, and how those units map to ours.

The thesis' world unit (its "pixel") is the unit in which the eyes sit at X = ±10 around the
neck at the origin (§5.4); its frame is OpenGL's: X right, Y up, Z towards the viewer, the
scene at negative Z. Its screen points are pixels of a 256×256 view from the origin with y up
(OpenGL's window coordinates). It reads one unit of displacement as one degree of rotation
(§5.5.5): a joint direction of 15 means "15 units sideways", not 15°.

Here one thesis unit is :data:`UNIT_M` metres, chosen so that the thesis' baseline of 20 units
is a human interocular distance of 65 mm (the default head's); the angles do not depend on the
choice, only the rendered sizes do. :func:`to_world` maps a thesis point to REP 103 (x forward,
y left, z up, metres): x = −Z·u, y = −X·u, z = Y·u.

:data:`TABLES` holds Tables 6.1 and 6.2 as printed; :func:`literal_rule` replays the rule of
§5.5.4 in thesis units on a table's Z-buffer points (the table's rows where the table itself
departs from its rule are the :data:`NOTES`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

UNIT_M = 0.0325 / 10.0
"""Metres per thesis unit: the eyes at X = ±10 units are ±32.5 mm from the neck."""
EYE_X = {"left": -10.0, "right": 10.0}
"""Thesis X of each eye centre (units)."""
HALF_BASELINE = 10.0
"""D of §5.5.3 (units)."""
EYE_PAN_LIMIT = 15.0
"""MaxHorDeg (thesis units, read as degrees by the thesis)."""
EYE_TILT_LIMIT = 10.0
"""MaxVerDeg (thesis units)."""
NECK_LIMIT = 127.0
"""The neck's range both ways (thesis units)."""
SCREEN = 256
"""Side of the thesis' window (pixels)."""
FOCAL_PX = 224.0
"""Focal length (pixels) of the pinhole that the tables' screen points fit (:func:`fit_pinhole`)."""
CENTRE_PX = 127.0
"""Principal point of that pinhole, both axes (pixel index, y up)."""


def fov_deg(focal_px: float = FOCAL_PX, side: int = SCREEN) -> float:
    """Field of view (deg) of a ``side``-pixel camera with focal length ``focal_px``."""
    return math.degrees(2.0 * math.atan(side / 2.0 / focal_px))


@dataclasses.dataclass(frozen=True)
class Direction:
    """A joint direction as the tables print it: (X, Y) in thesis units."""

    x: float
    y: float


@dataclasses.dataclass(frozen=True)
class Row:
    """One column of Table 6.1 or 6.2 (a step, e.g. ``VER_2``): the screen point (pixels, y
    up), the Z-buffer point (thesis units, or None where the table gives the origin for
    "nothing picked"), and the initial and final directions of each eye and of the neck."""

    step: str
    screen: tuple[int, int]
    zbuffer: tuple[float, float, float] | None
    initial: dict[str, Direction]
    final: dict[str, Direction]


def _row(step: str, screen: tuple[int, int], zbuffer: tuple[float, float, float] | None,
         initial: Sequence[tuple[float, float]], final: Sequence[tuple[float, float]]) -> Row:
    names = ("left", "right", "neck")
    return Row(step, screen, zbuffer, {n: Direction(*v) for n, v in zip(names, initial, strict=True)},
               {n: Direction(*v) for n, v in zip(names, final, strict=True)})


TABLES: dict[str, tuple[Row, ...]] = {
    "1": (  # Table 6.1
        _row("VER_1", (138, 127), (5, 0, -122), [(0, 0), (0, 0), (0, 0)],
             [(15, 0), (-5, 0), (0, 0)]),
        _row("VER_2", (169, 128), (28, 0, -150), [(15, 0), (-5, 0), (0, 0)],
             [(10, 0), (-10, 0), (28, 0)]),
        _row("VER_3", (92, 111), (-20, -9, -124), [(10, 0), (-10, 0), (28, 0)],
             [(10, -9), (-10, -9), (-20, -9)]),
        _row("VER_4", (91, 151), (-23, 15, -143), [(10, -9), (-10, -9), (-20, -9)],
             [(10, 15), (-10, 15), (-23, 15)]),
    ),
    "2": (  # Table 6.2
        _row("VER_1", (0, 0), None, [(0, 0), (0, 0), (0, 0)], [(0, 0), (0, 0), (0, 0)]),
        _row("VER_2", (126, 113), (0, -8, -134), [(0, 0), (0, 0), (0, 0)],
             [(10, -8), (-10, 8), (0, 0)]),
        _row("VER_3", (27, 111), (-42, -7, -94), [(10, -8), (-10, 8), (0, 0)],
             [(10, -7), (-10, 7), (-42, 0)]),
        _row("VER_4", (221, 111), (40, -7, -95), [(10, -7), (-10, 7), (-42, 0)],
             [(10, -7), (-10, -7), (45, 0)]),
    ),
}

NOTES: dict[tuple[str, str], str] = {
    ("1", "VER_1"): "The left eye ends at 15, its limit: the text says the agent goes to the "
                    "eyes' maximum horizontal vergence. In true angles that is 7.0°, not 15°.",
    ("1", "VER_2"): "The text calls the target beyond the eyes' *left* limit; it is on the "
                    "right (X = +28, screen x 169 > 127). In true angles both eyes could reach "
                    "it (left eye 14.2° < 15°): the neck moves only under the thesis' units.",
    ("1", "VER_3"): "The table tilts the neck to −9, but the rule (|DY − NeckVerDir| = 9 ≤ 10) "
                    "moves the eyes alone, and the eyes' final −9 is then counted twice. We "
                    "follow the rule: the eyes tilt, the neck only pans.",
    ("1", "VER_4"): "The text says the neck only tilts; the table also pans it (−20 → −23, "
                    "though |DX − NeckHorDir| = 3 ≤ 5 keeps that to the eyes), and it gives the "
                    "eyes a tilt of 15, beyond their ±10 limit (it repeats the neck's). We "
                    "follow the text and the rule: the neck tilts, the eyes correct.",
    ("2", "VER_1"): "Screen point (0, 0) is the window's corner and the 'Z-buffer point' the "
                    "origin: nothing was picked, nothing moves. Our corner shows background, "
                    "so the request ends no_surface, with no motion.",
    ("2", "VER_2"): "The right eye's Y is +8 where the left's is −8, though the eyes share one "
                    "tilt (§4.1.2); the same sign slip carries into VER_3 and is undone in "
                    "VER_4. We read both as −8.",
    ("2", "VER_3"): "Consistent with the rule, apart from the right eye's Y sign (+7).",
    ("2", "VER_4"): "The neck ends at 45 for a target at X = 40 (the rule puts it at DX = 40); "
                    "the right eye's Y is −7 again. We follow the rule.",
}


def to_world(point: Sequence[float], unit_m: float = UNIT_M) -> np.ndarray:
    """A thesis point (X right, Y up, Z to the viewer; units) in the world (REP 103, m)."""
    x, y, z = (float(v) for v in point)
    return np.array([-z * unit_m, -x * unit_m, y * unit_m])


def from_world(point: Sequence[float], unit_m: float = UNIT_M) -> np.ndarray:
    """A world point (REP 103, m) in thesis coordinates (units): the inverse of :func:`to_world`."""
    x, y, z = (float(v) for v in point)
    return np.array([-y / unit_m, z / unit_m, -x / unit_m])


def screen_to_pixel(screen: tuple[int, int], side: int = SCREEN) -> tuple[int, int]:
    """A thesis screen point (OpenGL window pixel, y up) as cambio's pixel index (row 0 at
    the top)."""
    x, y = screen
    return int(x), side - 1 - int(y)


def true_deg(value: float, depth: float) -> float:
    """The true angle (deg) that a thesis direction ``value`` (units sideways) stands for at
    ``depth`` units in front: atan(value / depth)."""
    if not depth > 0:
        raise ValueError(f"a thesis direction needs a positive depth, got {depth}")
    return math.degrees(math.atan(value / depth))


def fit_pinhole(rows: Sequence[Row]) -> tuple[float, float, float]:
    """Least-squares pinhole through the rows' (screen, Z-buffer) pairs with the principal
    point at :data:`CENTRE_PX`: (focal length px, RMS residual px, RMS residual in thesis
    units at each point's depth). Screen x − c = f·X/−Z and y − c = f·Y/−Z."""
    a, b, depth = [], [], []
    for r in rows:
        if r.zbuffer is None:
            continue
        x, y, z = r.zbuffer
        for s, w in ((r.screen[0], x), (r.screen[1], y)):
            a.append(w / -z)
            b.append(s - CENTRE_PX)
            depth.append(-z)
    av, bv, dv = np.array(a), np.array(b), np.array(depth)
    f = float(av @ bv / (av @ av))
    res = bv - f * av
    return f, float(np.sqrt(np.mean(res**2))), float(np.sqrt(np.mean((res * dv / f) ** 2)))


@dataclasses.dataclass(frozen=True)
class LiteralStep:
    """The rule of §5.5.4 applied in thesis units: the final directions and the joints it
    moves (``neck_tilt``, ``eye_tilt``, ``neck_pan``, ``eye_pan``), in the rule's order."""

    final: dict[str, Direction]
    moved: tuple[str, ...]


def literal_rule(target: Sequence[float] | None, neck: Direction,
                 eyes: dict[str, Direction] | None = None) -> LiteralStep:
    """The thesis' rule in its units, for the Z-buffer point ``target`` (units; None: nothing
    picked) from the neck direction ``neck``: vertical first (eyes alone when
    |DY − NeckVerDir| ≤ MaxVerDeg, else the neck goes to DY and the eyes to 0 relative), then
    horizontal (eyes alone when |DX − NeckHorDir| ≤ MaxHorDeg − D, else the neck goes to DX);
    each eye's X is then DX − X_eye − NeckHorDir (both eyes' Y the same). ``eyes`` (the
    current directions) is returned unchanged for an empty pick."""
    if target is None:
        same = dict(eyes or {e: Direction(0.0, 0.0) for e in EYE_X})
        return LiteralStep({**same, "neck": neck}, ())
    eyes = eyes or {e: Direction(0.0, 0.0) for e in EYE_X}
    dx, dy = float(target[0]), float(target[1])
    moved: list[str] = []
    neck_y = neck.y
    if abs(dy - neck.y) > EYE_TILT_LIMIT:
        neck_y = max(-NECK_LIMIT, min(NECK_LIMIT, dy))
        moved.append("neck_tilt")
    eye_y = dy - neck_y
    if abs(eye_y - eyes["left"].y) > 1e-9:
        moved.append("eye_tilt")
    neck_x = neck.x
    if abs(dx - neck.x) > EYE_PAN_LIMIT - HALF_BASELINE:
        neck_x = max(-NECK_LIMIT, min(NECK_LIMIT, dx))
        moved.append("neck_pan")
    final = {e: Direction(dx - x - neck_x, eye_y) for e, x in EYE_X.items()}
    if any(abs(final[e].x - eyes[e].x) > 1e-9 for e in EYE_X):
        moved.append("eye_pan")
    return LiteralStep({**final, "neck": Direction(neck_x, neck_y)}, tuple(moved))
