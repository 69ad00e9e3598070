"""Navigation: planning time against map size, and the cost of the navigation node's period
and of a body-camera depth image.

    python benchmarks/navigation.py [--sizes 5 10 20 40] [--plans 20] [--gap-plans 5]
                                    [--seed 1]

Maps: square rooms ``size`` m on a side (5 cm cells, so size² · 400 cells) holding one box
(0.2–0.8 m a side, any yaw) per 4 m² at random, the body's radius plus clearance (0.30 m)
inflated around each. Each plan goes from a random free point to another at least half the
room away (A* over the grid, then the path smoothed), ``--plans`` of them per size; printed:
the map's build time, the planning time's median and p99, and the path length. Unreachable
pairs are counted apart (their time is the whole free region searched).

The odometry gap: the longest interval between two periods of a 100 Hz loop that runs as the
navigation node's does (the navigator's step and the simulated body's, then what the node
would publish) from a goal to the outcome of its plan, on the same rooms: with the plan run
in the period (an :class:`~cambio.navigation.navigator.Immediate` executor, as the node did
before) and on a worker thread (as the node does), the median and the worst over
``--gap-plans`` goals.

Also, on the default scene: one navigation period (the follower's command, the simulated
body's step with its collision check) while walking, and one 128×64 body-camera depth image
turned into obstacles on the working map, median and p99 over a walk.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ThreadPoolExecutor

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
from cambio.navigation.navigator import Executor, Immediate
from cambio.nodes.navigation import SWITCH_INTERVAL_S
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


PERIOD_S = 0.01


def far_pair(nav: Navigator, size: float, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    free = nav.map.centers()[~nav.map.blocked]
    while True:
        a, b = free[rng.integers(len(free))], free[rng.integers(len(free))]
        if math.dist(a, b) >= size / 2:
            return a, b


def gap_during_plan(nav: Navigator, start: np.ndarray, goal: np.ndarray,
                    executor: Executor) -> tuple[float, float]:
    """(the longest interval between periods, the plan's time) (s): a 100 Hz loop sends the
    goal in a period and runs until the plan's outcome comes out of the navigator's step."""
    nav.executor = executor
    body = SimBody((*start, 0.0), nav.config.limits, nav.config.radius, nav.footprints)
    stamps: list[float] = []
    due, sent, outcome = time.perf_counter(), None, None
    while outcome is None or time.perf_counter() < outcome + 3 * PERIOD_S:
        time.sleep(max(0.0, due - time.perf_counter()))
        now = time.perf_counter()
        stamps.append(now)
        states = []
        if sent is None:
            sent = now
            states = nav.set_goal(m.NavigationGoal(kind="point", point=goal.tolist()),
                                  body.state, now)
        v, w, more = nav.step(body.state, now, body.bumped)
        body.step(v, w, PERIOD_S)
        if outcome is None and any(st.phase != "planning" for st in states + more):
            outcome = time.perf_counter()
        due = max(due + PERIOD_S, now)
    nav.set_goal(m.NavigationGoal(kind="stop"), body.state, 0.0)
    return float(np.max(np.diff(stamps))), outcome - sent


def odometry_gaps(sizes: list[float], plans: int, seed: int) -> None:
    print("\n| room (m) | plan (ms, median) | gap, plan in the period (ms, median / max) | "
          "gap, plan on a worker thread (ms, median / max) |")
    print("| --- | --- | --- | --- |")
    worker = ThreadPoolExecutor(1)
    default_switch = sys.getswitchinterval()
    try:
        for size in sizes:
            rng = np.random.default_rng(seed)
            nav = Navigator()
            nav.set_scene(room(size, rng), (0.0, 0.0))
            inline, threaded, took = [], [], []
            for _ in range(plans):
                a, b = far_pair(nav, size, rng)
                gap, plan_s = gap_during_plan(nav, a, b, Immediate())
                inline.append(gap)
                took.append(plan_s)
                sys.setswitchinterval(SWITCH_INTERVAL_S)  # as the node sets it
                threaded.append(gap_during_plan(nav, a, b, worker)[0])
                sys.setswitchinterval(default_switch)
            print(f"| {size:g} | {np.median(took) * 1e3:.0f} | {np.median(inline) * 1e3:.0f} / "
                  f"{np.max(inline) * 1e3:.0f} | {np.median(threaded) * 1e3:.0f} / "
                  f"{np.max(threaded) * 1e3:.0f} |", flush=True)
    finally:
        sys.setswitchinterval(default_switch)
        worker.shutdown()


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
    while nav.active and t < 30.0:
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
    parser.add_argument("--gap-plans", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    planning(args.sizes, args.plans, args.seed)
    odometry_gaps(args.sizes, args.gap_plans, args.seed)
    period_and_depth()


if __name__ == "__main__":
    main()
