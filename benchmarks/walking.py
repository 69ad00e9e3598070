"""Gaze while walking: fixation error against walking speed, with and without compensation, and
the control tick's cost with the body's motion against without.

    python benchmarks/walking.py [--rate 100] [--plot docs/images/walking_error.png]

Fixation error: the controller and the sim backend on a simulated clock at the control rate.
The body walks in a straight line along +x at a constant speed (0.25-1.4 m/s) past a ball
1.5 m to its left, from 1.5 m before it to 1 m past it (the ball swings from 45° to 124° off
the heading, so the neck must turn; the head reaches 135°). The agent fixates the ball at the start of the walk;
from its first fixation (``motion_done``) on, each tick's error is the larger of the two
eyes' angles between optical axis and ball, with the head placed on the body where it is at
that tick. Reported per policy and speed: median, p99 and max (deg), with compensation
(``body_compensation``, the default) and without (the goals planned for the body where it was
when the target came). A run that ends ``unreachable`` is marked.

Tick cost: ``Controller.tick`` alone (no backend) while holding a fixation, median and p99 in
microseconds: the body still (no odometry), and the body walking at 1 m/s past the ball
(compensation: extrapolation, the exact inverse from the predicted neck and body, the policy's
neck rule each tick).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from cambio.control import Controller, ControlLoop
from cambio.hardware import SimBackend
from cambio.kinematics import HeadDescription, eye_errors
from cambio.kinematics.body import BodyState

HEAD = HeadDescription()
BALL = np.array([0.0, 1.5, 0.1])
SPEEDS = (0.25, 0.5, 0.75, 1.0, 1.25, 1.4)
START_M, END_M = -1.5, 1.0  # the walk along x (m): the ball from 45° to 124° off the heading


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def walk(policy: str, speed: float, rate_hz: float, compensate: bool
         ) -> tuple[np.ndarray, str]:
    """Per-tick worst eye error (deg) from the first fixation on, and the last phase."""
    clock = _Clock()
    backend = SimBackend(HEAD, clock=clock)
    backend.open()
    controller = Controller(HEAD, policy, compensate=compensate, period_s=1.0 / rate_hz)
    loop = ControlLoop(backend, controller, clock=clock)

    def body_at(t: float) -> BodyState:
        return BodyState(START_M + speed * t, 0.0, 0.0, speed, 0.0, 0.0)

    loop.step(lambda: body_at(0.0))
    loop.set_target(BALL, 1)
    errors, fixated, phase = [], False, ""
    for _ in range(int((END_M - START_M) / speed * rate_hz)):
        clock.t += 1.0 / rate_hz
        now = clock.t
        out = loop.step(lambda now=now: body_at(now))
        phase = out.status.phase
        fixated = fixated or "motion_done" in out.status.events
        if fixated:
            base = body_at(now).base
            errors.append(max(eye_errors(HEAD, out.reading.position, BALL, base).values()))
    return np.degrees(errors), phase


def tick_costs(walking: bool, runs: int = 12, rate_hz: float = 100.0) -> np.ndarray:
    """Seconds per Controller.tick while holding a fixation (the joints as commanded), over
    ``runs`` walks past the ball at 1 m/s (or as many still stretches)."""
    dt = 1.0 / rate_hz
    times = []
    for _ in range(runs):
        controller = Controller(HEAD, "thesis", period_s=dt)
        q, t = controller.command.copy(), 0.0

        def body(t: float) -> BodyState | None:
            return BodyState(START_M + t, 0.0, 0.0, 1.0, 0.0, 0.0) if walking else None

        controller.set_target(BALL, 1)
        while controller.phase != "fixated" and t < 3.0:  # to the first fixation, untimed
            t += dt
            q = controller.tick(dt, q, None, body(t)).goals
        while t < END_M - START_M:
            t += dt
            start = time.perf_counter()
            q = controller.tick(dt, q, None, body(t)).goals
            times.append(time.perf_counter() - start)
    return np.array(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=100.0, help="control rate (Hz)")
    parser.add_argument("--plot", metavar="PNG", help="write the error-against-speed plot here")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}")
    print(f"fixation error walking past a ball 1.5 m aside, {args.rate:g} Hz, from the first "
          "fixation on: median / p99 / max (deg)")
    table: dict[tuple[str, bool], list[tuple[float, float, float]]] = {}
    for policy in ("thesis", "human"):
        for compensate in (True, False):
            rows = table.setdefault((policy, compensate), [])
            print(f"  {policy}, compensation {'on' if compensate else 'off'}")
            for speed in SPEEDS:
                errors, phase = walk(policy, speed, args.rate, compensate)
                med, p99, top = (float(np.median(errors)), float(np.percentile(errors, 99)),
                                 float(errors.max()))
                rows.append((med, p99, top))
                mark = "" if phase in ("fixated", "fixating") else f"  (ends {phase})"
                print(f"    {speed:4.2f} m/s  {med:7.3f} {p99:7.3f} {top:7.3f}{mark}")

    print("\ncontrol tick cost while fixating (Controller.tick alone, thesis policy)")
    for walking in (False, True):
        t = tick_costs(walking) * 1e6
        print(f"  body {'walking 1 m/s' if walking else 'still        '}  median "
              f"{np.median(t):6.1f} µs  p99 {np.percentile(t, 99):6.1f} µs")
    if args.plot:
        _plot(table, args.plot)


def _plot(table, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for (policy, compensate), rows in table.items():
        style = "-o" if compensate else "--x"
        ax.semilogy(SPEEDS, [max(r[2], 1e-3) for r in rows], style,
                    label=f"{policy}, compensation {'on' if compensate else 'off'} (max)")
    ax.axhline(0.3, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("walking speed (m/s)")
    ax.set_ylabel("worst per-eye error after fixation (deg)")
    ax.set_title("Walking past a ball 1.5 m aside")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    print(f"plot written to {path}")


if __name__ == "__main__":
    main()
