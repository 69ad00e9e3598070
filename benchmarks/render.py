"""Stereo rendering of the default scene: render + readback in process, and the rate at which the
environment node renders and publishes both eyes to a subscriber in another process.

    python benchmarks/render.py [--sizes 256 512] [--frames 300] [--seconds 5] [--group 8]

In process: one stereo frame = left and right eye rendered (image + depth buffer), read back,
flipped and linearized to metres; per-frame times, median and p99; then the same with the
object-identity image of the same pass read back too (what the environment node publishes).
The overview camera (512×384, with the agent's own head) is timed the same way.

A group's pass (``--group N``, 8 by default; 0 skips it): what the eyes node of a group draws
in one tick, the eyes of the N - 1 avatars of the generated N-agent meeting
(``benchmarks/agents.py``), every avatar's head turned before each pass so that every eye is
drawn again, as when a new speaker turns all heads. Wall and CPU time of the process per pass,
median and p99. Run it as a launched graph renders, llvmpipe in the calling thread, and alone:

    LP_NUM_THREADS=0 python benchmarks/render.py --sizes --group 8

Across processes: the environment node (``cambio run environment``) runs with its periodic
rate set far above what it can reach (1000 Hz) and the overview off, so it renders and
publishes back to back; a GraphClient in this process receives ``/env/{left,right}/image`` and
``/depth``. Reported: stereo frames per second delivered, and the delivery latency (receive
time minus the header stamp, which the node sets at publish, after rendering).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time

import numpy as np

from cambio.messages import topics
from cambio.nodes.environment import load_setup
from cambio.render import Renderer
from cambio.runtime import GraphClient, KeepAll, Registry


def _stats(ms: list[float]) -> str:
    a = np.asarray(ms)
    return (f"median {np.median(a):6.2f} ms  p99 {np.percentile(a, 99):6.2f} ms  "
            f"min {a.min():6.2f} ms")


def in_process(size: int, frames: int) -> None:
    scene, head = load_setup("", "")
    renderer = Renderer(scene, head)
    cams = renderer.eye_cameras(size, size)
    overview = renderer.overview_camera()
    for _ in range(10):
        for cam in cams.values():
            renderer.render(cam)
    stereo, single, with_ids = [], [], []
    for _ in range(frames):
        t0 = time.perf_counter()
        renderer.render(cams["left"])
        t1 = time.perf_counter()
        renderer.render(cams["right"])
        t2 = time.perf_counter()
        renderer.render_ids(cams["left"])
        renderer.render_ids(cams["right"])
        t3 = time.perf_counter()
        stereo.append((t2 - t0) * 1e3)
        single.append((t1 - t0) * 1e3)
        with_ids.append((t3 - t2) * 1e3)
    ov = []
    for _ in range(max(20, frames // 5)):
        t0 = time.perf_counter()
        renderer.render(overview, show_self=True)
        ov.append((time.perf_counter() - t0) * 1e3)
    renderer.release()
    rate = 1e3 / np.median(stereo)
    print(f"  in process {size}x{size}: stereo frame {_stats(stereo)}  (~{rate:.0f} stereo/s); "
          f"one eye {_stats(single)}")
    print(f"  in process {size}x{size} with the identity image: stereo frame {_stats(with_ids)}")
    print(f"  in process overview {overview.width}x{overview.height}: {_stats(ov)}")


def group_pass(count: int, passes: int) -> None:
    from agents import meeting_scene  # benchmarks/agents.py, beside this file

    from cambio.render import parse_scene

    renderer = Renderer(parse_scene(meeting_scene(count), source="generated"))
    names = [av.name for av in renderer.scene.avatars]
    rng = np.random.default_rng(0)
    wall_ms, cpu_ms = [], []
    for k in range(passes + 10):
        for name in names:  # every head turns: every eye is drawn again
            renderer.set_joints({"neck_pan": float(rng.uniform(-0.3, 0.3)),
                                 "neck_tilt": float(rng.uniform(-0.2, 0.2))}, name)
        wall, cpu = time.perf_counter(), time.process_time()
        for name in names:
            for cam in renderer.avatar_eye_cameras(name).values():
                renderer.render_ids(cam, show_self=True, hide=name)
        if k >= 10:  # after the warm-up
            wall_ms.append((time.perf_counter() - wall) * 1e3)
            cpu_ms.append((time.process_time() - cpu) * 1e3)
    renderer.release()
    print(f"  group of {count}, a pass over {len(names) * 2} eyes 256x256 with depth and ids: "
          f"wall {_stats(wall_ms)}; CPU median {np.median(cpu_ms):6.2f} ms  "
          f"p99 {np.percentile(cpu_ms, 99):6.2f} ms")


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp://127.0.0.1:{s.getsockname()[1]}"


def across_processes(size: int, seconds: float) -> None:
    master = _free_endpoint()
    registry = Registry(master)
    registry.start()
    env = dict(os.environ, CAMBIO_MASTER=master)
    node = subprocess.Popen(
        [sys.executable, "-m", "cambio.launcher.run", "--type", "environment", "--name", "env",
         "rate_hz:=1000", "max_rate_hz:=1000", "overview_rate_hz:=0", f"width:={size}",
         f"height:={size}", "--log-level", "WARNING"], env=env)
    try:
        with GraphClient(master=master) as c:
            arrivals: dict[str, list[tuple[float, float]]] = {}
            for cam in ("left", "right"):
                for topic in (topics.image_topic(cam), topics.depth_topic(cam)):
                    box = arrivals.setdefault(topic, [])
                    c.subscribe(topic, None, lambda msg, b=box: b.append(
                        (time.time(), msg.header.stamp)), queue=KeepAll())
            c.wait_for(topics.image_topic("right"), timeout=20)
            c.spin_for(1.0)  # warm up
            for box in arrivals.values():
                box.clear()
            c.spin_for(seconds)
    finally:
        node.terminate()
        node.wait(10)
        registry.stop()
    left = arrivals[topics.image_topic("left")]
    latency = [(t - stamp) * 1e3 for box in arrivals.values() for t, stamp in box]
    print(f"  across processes {size}x{size}: {len(left) / seconds:6.1f} stereo frames/s "
          f"delivered (image + depth per eye); latency {_stats(latency)}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[256, 512],
                        help="eye image sizes of the default scene's measures (none: skipped)")
    parser.add_argument("--frames", type=int, default=300, help="in-process stereo frames")
    parser.add_argument("--seconds", type=float, default=5.0, help="across-process duration")
    parser.add_argument("--group", type=int, default=8,
                        help="agents of the group pass (0: none)")
    parser.add_argument("--passes", type=int, default=100, help="group passes timed")
    args = parser.parse_args()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"default scene, {os.cpu_count()} CPUs, load average {load}")
    if args.group:
        group_pass(args.group, args.passes)
    for size in args.sizes:
        in_process(size, args.frames)
        across_processes(size, args.seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
