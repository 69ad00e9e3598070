"""Control-cycle rate and jitter of the dynamixel backend on the emulated bus, and the cycle
time budget of a real bus.

One cycle is what the control node does per tick: ``write_goals`` (one SyncWrite of Goal
Position) and ``read_state`` (one SyncRead of Present Current/Velocity/Position, plus the
Hardware Error Status poll every 0.1 s). Five servos, the real dynamixel-sdk on the emulator's
pty (emulator in its own process). ``wire`` mode makes the emulator hold each reply for its
bytes' time at the baud rate, as a real half-duplex bus would.

    .venv/bin/python benchmarks/dynamixel.py [--seconds 3]
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time

import numpy as np
import yaml

from cambio.hardware.dynamixel import protocol as p
from cambio.hardware.dynamixel.backend import DynamixelBackend, default_config_path
from cambio.hardware.dynamixel.emulator import EmulatorProcess
from cambio.kinematics import HeadDescription

IDS = (1, 2, 3, 4, 5)
TARGET_HZ = 200.0


def config_for(baud: int) -> str:
    with open(default_config_path()) as fh:
        data = yaml.safe_load(fh)
    data["baud_rate"] = baud
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as tmp:
        yaml.safe_dump(data, tmp)
    return tmp.name


def goals(t: float) -> np.ndarray:
    """A slow sweep inside the limits, so every cycle carries new goals."""
    return np.radians([30, 10, 5, 8, -8]) * np.sin(2 * np.pi * 0.5 * t)


def free_running(be: DynamixelBackend, seconds: float) -> np.ndarray:
    times, start = [], time.perf_counter()
    while (now := time.perf_counter()) - start < seconds:
        be.write_goals(goals(now - start))
        be.read_state()
        times.append(time.perf_counter() - now)
    return np.array(times)


def paced(be: DynamixelBackend, seconds: float, rate_hz: float) -> np.ndarray:
    """Cycle start times of a loop paced at ``rate_hz`` with absolute deadlines."""
    period, starts = 1.0 / rate_hz, []
    t0 = time.perf_counter()
    for k in range(int(seconds * rate_hz)):
        deadline = t0 + k * period
        while (now := time.perf_counter()) < deadline:
            time.sleep(min(deadline - now, 0.0005))
        starts.append(now)
        be.write_goals(goals(now - t0))
        be.read_state()
    return np.diff(np.array(starts))


def measure(baud: int, wire: bool, seconds: float) -> dict[str, float]:
    path = config_for(baud)
    try:
        with EmulatorProcess(ids=IDS, baud=baud, wire_time=wire) as emu, \
                DynamixelBackend(HeadDescription(), path, port=emu.port,
                                 log=logging.getLogger("bench")) as be:
            cycle = free_running(be, seconds) * 1e3
            periods = paced(be, seconds, TARGET_HZ) * 1e3
            faults = be.stats["faults"]
    finally:
        os.unlink(path)
    return {"median_ms": np.median(cycle), "p99_ms": np.percentile(cycle, 99),
            "max_ms": cycle.max(), "rate_hz": 1e3 / np.median(cycle),
            "paced_hz": 1e3 / periods.mean(), "jitter_ms": periods.std(),
            "late_p50_ms": np.median(np.abs(periods - 1e3 / TARGET_HZ)),
            "late_p99_ms": np.percentile(np.abs(periods - 1e3 / TARGET_HZ), 99),
            "faults": faults}


def wire_bytes(n: int = len(IDS)) -> dict[str, int]:
    """Bytes on the wire per cycle (Protocol 2.0, no stuffing needed for these values)."""
    sync_write = len(p.sync_write(116, 4, {i: bytes(4) for i in range(1, n + 1)}))
    sync_read = len(p.sync_read(list(range(1, n + 1)), 126, 10))
    replies = n * len(p.encode_status(1, 0, bytes(10)))
    poll = len(p.sync_read(list(range(1, n + 1)), 70, 1)) + n * len(p.encode_status(1, 0, b"\0"))
    return {"sync_write": sync_write, "sync_read": sync_read, "replies": replies, "poll": poll}


def budget_ms(baud: int, return_delay_us: float, usb_latency_ms: float,
              poll_period_s: float = 0.1, cycle_s: float = 1 / TARGET_HZ) -> float:
    """Cycle time of a real bus: bits at the baud rate (10 per byte), each servo's return
    delay, and the USB adapter's latency timer once per read transaction (the replies reach
    the host when the timer flushes the adapter's buffer)."""
    b = wire_bytes()
    poll_share = cycle_s / poll_period_s
    wire = (b["sync_write"] + b["sync_read"] + b["replies"] + poll_share * b["poll"]) * 10 / baud
    delays = len(IDS) * return_delay_us * 1e-6 * (1 + poll_share)
    usb = usb_latency_ms * 1e-3 * (1 + poll_share)
    return (wire + delays + usb) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="per measurement")
    args = parser.parse_args()
    logging.basicConfig(level=logging.ERROR)
    print("## Emulated bus (5 servos, dynamixel-sdk on a pty)\n")
    print("| baud | wire time | cycle median | p99 | max | free rate | paced at 200 Hz | "
          "period std | period error median | p99 | faults |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for baud in (1_000_000, 4_000_000):
        for wire in (False, True):
            r = measure(baud, wire, args.seconds)
            print(f"| {baud / 1e6:g} Mbps | {'yes' if wire else 'no'} | {r['median_ms']:.2f} ms | "
                  f"{r['p99_ms']:.2f} ms | {r['max_ms']:.2f} ms | {r['rate_hz']:.0f} Hz | "
                  f"{r['paced_hz']:.1f} Hz | {r['jitter_ms']:.2f} ms | {r['late_p50_ms']:.3f} ms | "
                  f"{r['late_p99_ms']:.2f} ms | "
                  f"{r['faults']} |")
    b = wire_bytes()
    print(f"\n## Real bus budget per cycle\n\nbytes: sync write {b['sync_write']}, sync read "
          f"{b['sync_read']}, 5 replies {b['replies']}, error poll {b['poll']} every 0.1 s\n")
    print("| baud | return delay | USB latency timer | cycle budget | max rate |")
    print("|---|---|---|---|---|")
    for baud in (1_000_000, 4_000_000):
        for delay_us, usb_ms in ((0, 0), (0, 1), (500, 1), (0, 16)):
            ms = budget_ms(baud, delay_us, usb_ms)
            print(f"| {baud / 1e6:g} Mbps | {delay_us:g} µs | {usb_ms:g} ms | {ms:.2f} ms | "
                  f"{1e3 / ms:.0f} Hz |")


if __name__ == "__main__":
    main()
