"""The global planner: A* over the occupancy grid's free cells (8-connected, octile
heuristic), then the path shortened to the fewest straight legs the grid leaves free."""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Sequence

import numpy as np

from .footprint import Point
from .grid import OccupancyGrid

START_ESCAPE_M = 0.5
"""A start in a blocked cell (the body within its clearance of something) is walked out of
to the nearest free cell this close."""
_STEPS = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1)
          if di or dj]


@dataclasses.dataclass(frozen=True)
class Plan:
    """A planning outcome: ``path`` the waypoints [[x, y], ...] (m, world frame, from the
    start to the goal; empty when none) and, without one, ``reason``."""

    path: list[list[float]]
    reason: str = ""

    @property
    def found(self) -> bool:
        return bool(self.path)

    @property
    def length(self) -> float:
        return path_length(self.path)


def path_length(path: Sequence[Point]) -> float:
    """Length (m) of a polyline."""
    if len(path) < 2:
        return 0.0
    p = np.asarray(path, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def plan(grid: OccupancyGrid, start: Point, goal: Point) -> Plan:
    """The shortest free path from ``start`` to ``goal`` ([x, y] m), smoothed."""
    sx, sy, gx, gy = (float(v) for v in (*start[:2], *goal[:2]))
    if not grid.bounds.contains(gx, gy):
        return Plan([], f"goal ({gx:.2f}, {gy:.2f}) is outside the map ({grid.bounds})")
    blocker = grid.blocker(gx, gy)
    if blocker is not None:
        return Plan([], f"goal ({gx:.2f}, {gy:.2f}) is within the body's reach of "
                        f"{blocker!r} (a body there would touch it)")
    begin = grid.cell(sx, sy, clip=True)
    head = [[sx, sy]]
    if grid.blocked[begin]:
        escape = nearest_free(grid, begin)
        if escape is None:
            return Plan([], f"the body at ({sx:.2f}, {sy:.2f}) is boxed in by "
                            f"{grid.blocker(sx, sy)!r}: no free place within "
                            f"{START_ESCAPE_M} m")
        begin = escape
        head.append(grid.center(*begin).tolist())
    cells = astar(grid.blocked, begin, grid.cell(gx, gy))
    if cells is None:
        return Plan([], f"no free way from ({sx:.2f}, {sy:.2f}) to ({gx:.2f}, {gy:.2f}): "
                        f"blocked by {', '.join(repr(n) for n in grid.names) or 'the map edge'}")
    middle = [grid.center(i, j).tolist() for i, j in cells[1:-1]]
    return Plan(smooth(grid, [*head, *middle, [gx, gy]]))


def astar(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
          ) -> list[tuple[int, int]] | None:
    """The cells of a shortest 8-connected path over the free cells of ``blocked`` (a diagonal
    step only between two free side cells: no corner cutting), or None."""
    nx, ny = blocked.shape
    free = ~blocked
    gi, gj = goal
    cost = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    frontier = [(_octile(start, goal), 0.0, start)]
    closed: set[tuple[int, int]] = set()
    while frontier:
        _, g, cur = heapq.heappop(frontier)
        if cur == goal:
            return _walk_back(parent, cur)
        if cur in closed:
            continue
        closed.add(cur)
        ci, cj = cur
        for di, dj, step in _STEPS:
            i, j = ci + di, cj + dj
            if not (0 <= i < nx and 0 <= j < ny) or not free[i, j]:
                continue
            if di and dj and not (free[ci + di, cj] and free[ci, cj + dj]):
                continue
            new = g + step
            if new < cost.get((i, j), math.inf):
                cost[(i, j)] = new
                parent[(i, j)] = cur
                heapq.heappush(frontier, (new + _octile((i, j), goal), new, (i, j)))
    return None


def _octile(a: tuple[int, int], b: tuple[int, int]) -> float:
    dx, dy = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dx, dy) + (math.sqrt(2.0) - 1.0) * min(dx, dy)


def _walk_back(parent: dict, cur: tuple[int, int]) -> list[tuple[int, int]]:
    out = [cur]
    while cur in parent:
        cur = parent[cur]
        out.append(cur)
    return out[::-1]


def nearest_free(grid: OccupancyGrid, cell: tuple[int, int]) -> tuple[int, int] | None:
    """The free cell nearest ``cell`` within :data:`START_ESCAPE_M`, or None."""
    r = math.ceil(START_ESCAPE_M / grid.resolution)
    i0, j0 = cell
    best, best_d = None, math.inf
    for i in range(max(0, i0 - r), min(grid.shape[0], i0 + r + 1)):
        for j in range(max(0, j0 - r), min(grid.shape[1], j0 + r + 1)):
            d = math.hypot(i - i0, j - j0)
            if not grid.blocked[i, j] and d < best_d and d <= r:
                best, best_d = (i, j), d
    return best


def smooth(grid: OccupancyGrid, path: list[list[float]]) -> list[list[float]]:
    """The path with every waypoint dropped that a free straight leg can skip (greedy: from
    each kept point, to the farthest point in free line of sight)."""
    if len(path) <= 2:
        return path
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not grid.segment_free(path[i], path[j]):
            j -= 1
        out.append(path[j])
        i = j
    return out
