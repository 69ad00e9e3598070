"""Real stereo cameras: the camera node's capture-to-publish latency and rate, and disparity
vergence on real-style footage.

    python benchmarks/cameras.py [--seconds 8] [--rates 30 60] [--repeats 10]

1. Two 640×480 sources (MJPEG video files of a moving noise texture, as UVC cameras deliver
   MJPEG, played in real time at each of ``--rates``) into the camera node, in its own process, with a calibration that has lens
   distortion (so every frame is undistorted) and joint states published at 100 Hz by this
   process. Per frame: capture-to-publish latency, from the frame's capture time (its stamp)
   to this process receiving it (reading, queueing, pairing, posing, undistortion, encoding,
   transport, decoding); median and p99. The rate of pairs received against the sources'
   rate, frames lost, the largest pairing error the node reported, and the node's CPU time per
   pair while streaming (both frames' decoding included; frames it had to drop cost it too).
2. Disparity vergence on real-style footage: a textured sphere (ray-cast) at several
   distances straight along the left camera's central ray; each frame as a real camera gives
   it: 640×480, fx = 560, barrel distortion (k1 = −0.2, k2 = 0.05), sensor noise (σ = 2 grey
   levels), 8 bits; then the camera node's undistortion and poses. The eyes start fixating a
   point 1 m ahead and are put on each step's guess exactly (the head's eye inverse), so the
   figures are perception's own. Per fixation: disparity steps, compute time (undistortion of
   both frames + every step's fovea, NCC and triangulation; median over ``--repeats``
   replays), and the final vergence error against the true surface point (deg).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import cv2  # noqa: E402

from cambio import messages as m  # noqa: E402
from cambio.cameras.calibration import Intrinsics, StereoCalibration  # noqa: E402
from cambio.cameras.rig import Rig  # noqa: E402
from cambio.kinematics import JOINT_NAMES, HeadDescription  # noqa: E402
from cambio.kinematics.inverse import solve_eyes  # noqa: E402
from cambio.messages import topics  # noqa: E402
from cambio.runtime import GraphClient  # noqa: E402
from cambio.vision import disparity as dp  # noqa: E402
from cambio.vision import synthetic as sy  # noqa: E402
from tests.support.graph import HandGraph  # noqa: E402

W, H, F = 640, 480, 560.0
DISTORTION = (-0.2, 0.05, 0.0, 0.0, 0.0)
NOISE = 2.0
DISTANCES = (0.5, 0.8, 1.2, 2.0)
HEAD = HeadDescription()


def calibration(distortion=DISTORTION) -> StereoCalibration:
    cam = Intrinsics(W, H, F, F, W / 2, H / 2, tuple(distortion))
    right_from_left = np.eye(4)
    right_from_left[0, 3] = -HEAD.baseline
    return StereoCalibration(cam, cam, right_from_left)


def percentiles(values: list[float]) -> tuple[float, float]:
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


# --- 1. the camera node ---------------------------------------------------------------------

def write_videos(folder: Path, rate: float, seconds: float) -> list[str]:
    rng = np.random.default_rng(0)
    texture = cv2.resize(rng.integers(0, 256, (H // 8, W // 8, 3), dtype=np.uint8), (W, H))
    paths = []
    for eye in ("left", "right"):
        path = folder / f"{eye}_{rate:g}.avi"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), rate, (W, H))
        for k in range(int(rate * seconds)):
            writer.write(np.roll(texture, k, axis=1))
        writer.release()
        paths.append(str(path))
    return paths


def node_run(rate: float, seconds: float, folder: Path) -> dict[str, float]:
    left, right = write_videos(folder, rate, seconds)
    cal = folder / "stereo.yaml"
    calibration().save(cal)
    graph = HandGraph()
    start = time.time() + 4.0
    graph.run("camera", "camera", f"left:={left}", f"right:={right}", f"calibration:={cal}",
              f"start_time:={start}")
    latency, received, states = [], {"left": 0, "right": 0}, []
    cpu: list[tuple[int, float]] = []  # (pairs received, the node's CPU seconds) at each pair
    pid = graph.procs["camera"].pid
    try:
        with GraphClient(master=graph.master) as c:
            def on_image(msg: m.Image) -> None:
                latency.append(time.time() - msg.header.stamp)
                received[msg.camera.name] += 1
                if msg.camera.name == "right":
                    cpu.append((received["right"], _cpu_seconds(pid)))

            for eye in ("left", "right"):
                c.subscribe(topics.image_topic(eye), m.Image, on_image)
            c.subscribe(topics.CAMERA_STATE, m.CameraState, states.append)
            end, next_joint = start + seconds + 1.5, time.time()
            while (now := time.time()) < end:
                if now >= next_joint:
                    c.publish(topics.JOINT_STATES, m.JointState(
                        header=m.Header(stamp=now), name=list(JOINT_NAMES),
                        position=[0.0] * 5, velocity=[0.0] * 5))
                    next_joint += 0.01
                c.spin_once(0.001)
    finally:
        graph.close()
    frames = int(rate * seconds)
    p50, p99 = percentiles(latency)
    return {"rate": rate, "frames": frames, "pairs": min(received.values()),
            "lost": 2 * frames - sum(received.values()), "p50_ms": 1e3 * p50,
            "p99_ms": 1e3 * p99, "pair_rate": min(received.values()) / seconds,
            "max_pair_error_ms": 1e3 * max((s.max_pair_error_s for s in states), default=0.0),
            "cpu_ms_per_pair": (1e3 * (cpu[-1][1] - cpu[0][1]) / (cpu[-1][0] - cpu[0][0])
                                if len(cpu) > 1 else math.nan)}


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time (s) the process has used (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def stage_costs(folder: Path, frames: int = 60) -> dict[str, float]:
    """CPU time (ms, median) of each stage one frame goes through in the camera node."""
    from cambio.cameras.rig import Undistorter
    from cambio.messages.wire import encode

    path = write_videos(folder, 30.0, frames / 30.0)[0]
    cap = cv2.VideoCapture(path)
    undistort = Undistorter(calibration().left)
    rig = Rig(calibration(), HEAD, joint_wait_s=0.0)
    costs: dict[str, list[float]] = {"decode": [], "to RGB": [], "undistort": [], "encode": []}
    for k in range(frames):
        t0 = time.process_time()
        ok, bgr = cap.read()
        t1 = time.process_time()
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        t2 = time.process_time()
        undistort(rgb)
        t3 = time.process_time()
        left, _ = rig_pair(rig, np.zeros(5), rgb, rgb, float(k + 1))
        t4 = time.process_time()
        encode("/env/left/image", left)
        t5 = time.process_time()
        for name, dt in zip(costs, (t1 - t0, t2 - t1, t3 - t2, t5 - t4), strict=True):
            costs[name].append(1e3 * dt)
    cap.release()
    return {name: float(np.median(v)) for name, v in costs.items()}


# --- 2. disparity on real-style footage -----------------------------------------------------

def _distort_maps(cam: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """For each pixel of the distorted (real) image, where to sample the ideal pinhole one."""
    k = cam.opencv_matrix
    v, u = np.mgrid[0:H, 0:W].astype(np.float32)
    pts = np.stack([u.ravel(), v.ravel()], -1).reshape(-1, 1, 2)
    ideal = cv2.undistortPoints(pts, k, np.asarray(cam.distortion), P=k).reshape(H, W, 2)
    return ideal[..., 0].astype(np.float32), ideal[..., 1].astype(np.float32)


def real_style(image: np.ndarray, maps, rng: np.random.Generator) -> np.ndarray:
    distorted = cv2.remap(image, *maps, interpolation=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE).astype(float)
    return np.clip(np.round(distorted + rng.normal(0.0, NOISE, distorted.shape)), 0,
                   255).astype(np.uint8)


def joints_fixating(point: np.ndarray) -> np.ndarray:
    return solve_eyes(HEAD, point, 0.0, 0.0).joints(0.0, 0.0)


def vergence_deg(point: np.ndarray) -> float:
    s = solve_eyes(HEAD, point, 0.0, 0.0)
    return math.degrees(s.right_pan - s.left_pan)


def fixation(distance: float, repeats: int, maps) -> dict[str, float]:
    rig = Rig(calibration(), HEAD, joint_wait_s=0.0)
    rng = np.random.default_rng(1)
    start = rig_pair(rig, joints_fixating(np.array([1.0, 0.0, 0.1])), None, None, 0.0)[0]
    origin, direction = dp.ray(start.camera, W // 2, H // 2)
    radius = 0.4 * distance
    sphere = sy.TexturedSphere(tuple(origin + direction * (distance + radius)), radius, seed=2)
    truth = origin + distance * direction
    vergence = dp.Vergence(origin, direction, 1.0)
    raw = []
    stamp = 1.0
    while True:
        q = joints_fixating(vergence.point)
        cams = sy.eye_cameras(HEAD, q)
        frames = {}
        for eye in ("left", "right"):
            cam = dataclasses.replace(cams[eye], width=W, height=H, fx=F, fy=F, cx=W / 2,
                                      cy=H / 2)
            ideal = sy.render(cam, [sphere])[0]
            frames[eye] = real_style(ideal, maps, rng)
        raw.append((q, frames))
        left, right = rig_pair(rig, q, frames["left"], frames["right"], stamp)
        stamp += 1.0
        try:
            step = vergence.measure(left.image, left.camera, right.image, right.camera)
        except dp.DisparityError as exc:
            return {"distance": distance, "steps": vergence.steps, "ms": math.nan,
                    "verg_err_deg": math.nan, "failed": str(exc)}
        if step.fixated:
            break
    times = []
    for _ in range(repeats):
        replay, clock = dp.Vergence(origin, direction, 1.0), 1000.0
        replay_rig = Rig(calibration(), HEAD, joint_wait_s=0.0)
        elapsed = 0.0
        for q, frames in raw:
            t0 = time.perf_counter()
            left, right = rig_pair(replay_rig, q, frames["left"], frames["right"], clock)
            replay.measure(left.image, left.camera, right.image, right.camera)
            elapsed += time.perf_counter() - t0
            clock += 1.0
        times.append(elapsed)
    return {"distance": distance, "steps": vergence.steps, "ms": 1e3 * percentiles(times)[0],
            "verg_err_deg": abs(vergence_deg(vergence.point) - vergence_deg(truth)),
            "failed": ""}


def rig_pair(rig: Rig, q: np.ndarray, left, right, stamp: float) -> tuple[m.Image, m.Image]:
    """The rig's posed, undistorted pair for frames taken at joints ``q``."""
    blank = np.zeros((H, W, 3), np.uint8)
    rig.add_joints(m.JointState(header=m.Header(stamp=stamp - 0.01), name=list(JOINT_NAMES),
                                position=[float(x) for x in q], velocity=[0.0] * 5))
    rig.add_joints(m.JointState(header=m.Header(stamp=stamp + 0.01), name=list(JOINT_NAMES),
                                position=[float(x) for x in q], velocity=[0.0] * 5))
    rig.add_frame("left", stamp, blank if left is None else left)
    rig.add_frame("right", stamp, blank if right is None else right)
    (pair,) = rig.poll(stamp).pairs
    return pair


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="playback per rate (s)")
    parser.add_argument("--rates", type=float, nargs="+", default=[30.0, 60.0],
                        help="source frame rates (Hz)")
    parser.add_argument("--repeats", type=int, default=10, help="replays of each fixation")
    parser.add_argument("--skip-node", action="store_true", help="only part 2")
    args = parser.parse_args()
    if not args.skip_node:
        print(f"camera node, two {W}×{H} sources (MJPEG files played in real time), "
              "undistortion on, capture-to-publish latency to another process")
        header = (f"{'rate Hz':>7} | {'pairs':>5} {'of':>4} {'lost':>4} | {'pair rate':>9} | "
                  f"{'latency p50 ms':>14} {'p99':>6} | {'max pair err ms':>15} | "
                  f"{'node CPU ms/pair':>16}")
        print(header)
        print("-" * len(header))
        with tempfile.TemporaryDirectory() as tmp:
            for rate in args.rates:
                r = node_run(rate, args.seconds, Path(tmp))
                print(f"{r['rate']:7.0f} | {r['pairs']:5d} {r['frames']:4d} {r['lost']:4d} | "
                      f"{r['pair_rate']:9.1f} | {r['p50_ms']:14.2f} {r['p99_ms']:6.2f} | "
                      f"{r['max_pair_error_ms']:15.2f} | {r['cpu_ms_per_pair']:16.1f}")
            stages = stage_costs(Path(tmp))
        print("per frame, CPU ms (median): " + ", ".join(f"{k} {v:.2f}" for k, v in
                                                         stages.items()))
        print()
    maps = _distort_maps(calibration().left)
    print(f"disparity vergence on real-style footage ({W}×{H}, fx {F:g}, k1 {DISTORTION[0]}, "
          f"k2 {DISTORTION[1]}, noise σ {NOISE:g}), guess starts at 1 m")
    header = f"{'dist m':>6} | {'steps':>5} | {'compute ms':>10} | {'verg err deg':>12} | note"
    print(header)
    print("-" * len(header))
    for distance in DISTANCES:
        r = fixation(distance, args.repeats, maps)
        print(f"{r['distance']:6.2f} | {r['steps']:5d} | {r['ms']:10.2f} | "
              f"{r['verg_err_deg']:12.4f} | {r['failed']}")


if __name__ == "__main__":
    main()
