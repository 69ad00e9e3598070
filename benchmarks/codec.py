"""What decoding a message costs, per message type: the checks that build it from its msgpack.

    python benchmarks/codec.py              # the messages a meeting of agents sends most
    python benchmarks/codec.py --rounds 400

Each message is encoded once, then decoded ``--batch`` times per round, ``--rounds`` rounds;
prints µs per decode (median and p99 over rounds) beside msgpack's unpacking of the same body
alone, in the same run. The arrays are never copied (views on the frames), so an image costs
what its fields cost. Results and the command that gave them: docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import msgpack
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from cambio import messages as m  # noqa: E402
from cambio.messages import wire  # noqa: E402


def camera() -> m.CameraInfo:
    return m.CameraInfo(name="left", width=256, height=256, fx=300.0, fy=300.0, cx=128.0,
                        cy=128.0, near=0.05, far=20.0, pose=[float(v) for v in np.eye(4).ravel()])


def avatar(k: int) -> m.SceneObject:
    return m.SceneObject(
        name=f"p{k}", shape="avatar", position=[float(k), 1.0, 0.0], id=k + 2,
        pose=[float(v) for v in np.eye(4).ravel()],
        joints={n: 0.01 * k for n in m.JOINT_NAMES},
        head=m.HeadInfo(tilt_axis_offset=[0.08, 0.0, 0.1], eye_y={"left": 0.03, "right": -0.03},
                        limits={n: [-1.0, 1.0, 5.0, 26.0] for n in m.JOINT_NAMES}))


def samples() -> dict[str, m.Message]:
    return {
        "GazeState": m.GazeState(phase="fixated", request_id=3, object="p1",
                                 fixation=[1.0, 0.2, 0.5], target=[1.0, 0.2, 0.5],
                                 eye_error={"left": 1e-3, "right": 2e-3}, vergence=0.06,
                                 version=0.1, tilt=-0.05),
        "JointState": m.JointState(name=list(m.JOINT_NAMES), position=[0.1] * 5,
                                   velocity=[0.2] * 5),
        "Image 256×256": m.Image(camera=camera(), image=np.zeros((256, 256, 3), np.uint8)),
        "Depth 256×256 + ids": m.Depth(camera=camera(), depth=np.ones((256, 256), np.float32),
                                       ids=np.zeros((256, 256), np.uint16)),
        "Scene, 8 avatars": m.Scene(revision=3, scene_revision=1,
                                    objects=[avatar(k) for k in range(8)]),
    }


def per_call_us(fn: Callable[[], object], batch: int, rounds: int) -> list[float]:
    out = []
    for _ in range(rounds):
        start = time.perf_counter()
        for _ in range(batch):
            fn()
        out.append((time.perf_counter() - start) / batch * 1e6)
    return out


def p99(values: list[float]) -> float:
    return sorted(values)[min(len(values) - 1, round(0.99 * (len(values) - 1)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=200)
    parser.add_argument("--batch", type=int, default=50)
    args = parser.parse_args()
    print("message | decode p50 (µs) | decode p99 | msgpack alone p50 | body bytes")
    for name, msg in samples().items():
        msg.stamped(1)
        frames = [bytes(memoryview(f)) for f in wire.encode("/t", msg)]
        decode = per_call_us(lambda f=frames: wire.decode(f), args.batch, args.rounds)
        unpack = per_call_us(lambda f=frames: msgpack.unpackb(f[1]), args.batch, args.rounds)
        print(f"{name} | {statistics.median(decode):.1f} | {p99(decode):.1f} | "
              f"{statistics.median(unpack):.1f} | {len(frames[1])}")


if __name__ == "__main__":
    main()
