"""Navigation: planning time against map size, and the cost of the navigation node's period
and of a body-camera depth image.

    python benchmarks/navigation.py [--sizes 5 10 20 40] [--plans 20] [--seed 1]

Maps: square rooms ``size`` m on a side (5 cm cells, so size² · 400 cells) holding one box
(0.2–0.8 m a side, any yaw) per 4 m² at random, the body's radius plus clearance (0.30 m)
inflated around each. Each plan goes from a random free point to another at least half the
room away (A* over the grid, then the path smoothed), ``--plans`` of them per size; printed:
the map's build time, the planning time's median and p99, and the path length. Unreachable
pairs are counted apart (their time is the whole free region searched).

Also, on the default scene: one navigation period (the follower's command, the simulated
body's step with its collision check) while walking, and one 128×64 body-camera depth image
turned into obstacles on the working map, median and p99 over a walk.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cambio import messages as m
from cambio.camera import camera_info
from cambio.kinematics import body_pose, optical_pose
from cambio.navigation import (
    Navigator,
    OccupancyGrid,
    SimBody,
    footprints,
    obstacles_in_depth,
    plan,
)
from cambio.navigation.grid import Bounds
from cambio.render import Renderer
from cambio.render.scene import load_scene, parse_scene
from cambio.render.scene_message import scene_message

INFLATION_M = 0.30


def room(size: float, rng: np.random.Generator) -> list[m.SceneObject]:
    n = int(size * size / 4)
    boxes = [{"name": f"box{i}", "shape": "box",
              "size": [*rng.uniform(0.2, 0.8, 2).round(3).tolist(), 1.0],
              "position": [*rng.uniform(0, size, 2).round(3).tolist(), -0.5],
              "orientation_deg": [0, 0, float(rng.uniform(0, 180))]} for i in range(n)]
    scene = parse_scene({"objects": boxes})
    return scene_message(scene, {}, 1, 1).objects


def stats(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values)
    return float(np.median(a)), float(np.percentile(a, 99))


def planning(sizes: list[float], plans: int, seed: int) -> None:
    print("| room (m) | cells | obstacles | build (ms) | plan median (ms) | plan p99 (ms) | "
          "path (m, median) | unreachable |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for size in sizes:
        rng = np.random.default_rng(seed)
        objects = room(size, rng)
        t0 = time.perf_counter()
        grid = OccupancyGrid(Bounds(0, 0, size, size), footprints(objects), INFLATION_M)
        build = time.perf_counter() - t0
        free = grid.centers()[~grid.blocked]
        times, lengths, unreachable = [], [], 0
        while len(times) < plans:
            a, b = free[rng.integers(len(free))], free[rng.integers(len(free))]
            if math.dist(a, b) < size / 2:
                continue
            t0 = time.perf_counter()
            result = plan(grid, a, b)
            dt = time.perf_counter() - t0
            if not result.found:
                unreachable += 1
                if unreachable > 5 * plans:
                    break
                continue
            times.append(dt)
            lengths.append(result.length)
        med, p99 = stats(times)
        print(f"| {size:g} | {grid.shape[0] * grid.shape[1]} | {len(objects)} | "
              f"{build * 1e3:.0f} | {med * 1e3:.1f} | {p99 * 1e3:.1f} | "
              f"{np.median(lengths):.1f} | {unreachable} |", flush=True)


def period_and_depth() -> None:
    scene = load_scene("")
    objects = scene_message(scene, {a.name: a.joints for a in scene.avatars}, 1, 1).objects
    nav = Navigator()
    nav.set_scene(objects, (0.0, 0.0))
    body = SimBody((0.0, 0.0, 0.0), nav.config.limits, nav.config.radius, nav.footprints)
    renderer = Renderer(scene)
    ticks, looks, t = [], [], 0.0
    nav.set_goal(m.NavigationGoal(kind="point", point=[3.0, 1.8]), body.state, 0.0)
    mapped = {o.id for o in objects if o.mapped}
    while nav.follower is not None and t < 30.0:
        t0 = time.perf_counter()
        v, w, _ = nav.step(body.state, t, body.bumped)
        body.step(v, w, 0.01)
        ticks.append(time.perf_counter() - t0)
        if len(ticks) % 10 == 0:
            s = body.state
            cam = camera_info("body", 128, 64, 100.0, optical_pose(body_pose(s.x, s.y, s.yaw)))
            _, depth, ids = renderer.render_ids(cam)
            t0 = time.perf_counter()
            sight = obstacles_in_depth(depth, cam, ids, floor_z=nav.floor_z, top_z=0.3,
                                       skip_ids=frozenset({m.SELF_ID, *mapped}))
            nav.observe(sight, {}, s, t)
            looks.append(time.perf_counter() - t0)
        t += 0.01
    renderer.release()
    med, p99 = stats(ticks)
    print(f"\nnavigation period while walking (default scene, {len(ticks)} periods): median "
          f"{med * 1e6:.0f} µs, p99 {p99 * 1e6:.0f} µs")
    med, p99 = stats(looks)
    print(f"body depth 128×64 → obstacles on the map ({len(looks)} images): median "
          f"{med * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=float, nargs="+", default=[5, 10, 20, 40])
    parser.add_argument("--plans", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    planning(args.sizes, args.plans, args.seed)
    period_and_depth()


if __name__ == "__main__":
    main()
