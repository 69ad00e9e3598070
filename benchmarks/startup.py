"""What starting cambio's processes costs: the CPU of one command line and of bringing up a
graph, each the median of several runs, side by side with a bare interpreter importing what
every node needs (the runtime and the messages), so a slow or busy machine shows as all three
growing, not as a regression.

    python benchmarks/startup.py [--rounds 5] [--launch default] [ARG:=VALUE ...]

1. ``python -c "import cambio.runtime, cambio.messages"``: the floor every node pays.
2. ``cambio run --help`` (what each node the launcher starts imports before its own module),
   ``cambio topic list --help`` and ``cambio launch --help``.
3. ``cambio launch LAUNCH`` until every node is up (the last ``... up`` log line of the
   default graph's nodes), then Ctrl-C: the launcher's and the nodes' CPU (user + system,
   reaped children), and the wall time to up.

Run from the repository root.
"""

from __future__ import annotations

import argparse
import resource
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ARGS = ["viewer:=false", "decision_mode:=idle", "rate_hz:=15"]
UP_MARKERS = ("navigation: map of",)
"""The log line after which the default graph's nodes are all up (navigation maps the scene
once the environment has published it)."""


def children_cpu() -> float:
    """User + system CPU (s) of every child reaped so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def command_cpu(argv: list[str]) -> float:
    """CPU (s) of one run of ``argv`` to its end."""
    before = children_cpu()
    subprocess.run(argv, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=True, timeout=120)
    return children_cpu() - before


def launch_cost(launch: str, args: list[str]) -> tuple[float, float]:
    """(CPU s, wall s to up) of one launch brought up and stopped with Ctrl-C."""
    before, start = children_cpu(), time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "cambio", "launch", launch, *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    up = None
    for line in proc.stdout:
        if any(marker in line for marker in UP_MARKERS):
            up = time.monotonic() - start
            break
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    if up is None:
        raise SystemExit(f"cambio launch {launch} ended before its nodes were up")
    return children_cpu() - before, up


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--launch", default="default")
    parser.add_argument("assignments", nargs="*", metavar="ARG:=VALUE",
                        help=f"launch arguments (default: {' '.join(DEFAULT_ARGS)})")
    args = parser.parse_args()
    cambio = [sys.executable, "-m", "cambio"]
    commands = {
        "import cambio.runtime, cambio.messages": [sys.executable, "-c",
                                                   "import cambio.runtime, cambio.messages"],
        "cambio run --help": [*cambio, "run", "--help"],
        "cambio topic list --help": [*cambio, "topic", "list", "--help"],
        "cambio launch --help": [*cambio, "launch", "--help"],
    }
    print(f"CPU per command line (median of {args.rounds}, s)")
    for name, argv in commands.items():
        runs = [command_cpu(argv) for _ in range(args.rounds)]
        print(f"  {name:40s} {statistics.median(runs):6.2f}  (min {min(runs):.2f}, "
              f"max {max(runs):.2f})")
    launch_args = args.assignments or DEFAULT_ARGS
    costs = [launch_cost(args.launch, launch_args) for _ in range(args.rounds)]
    cpu, up = zip(*costs, strict=True)
    print(f"cambio launch {args.launch} {' '.join(launch_args)}, up then Ctrl-C "
          f"(median of {args.rounds}): {statistics.median(cpu):.2f} s of CPU, up after "
          f"{statistics.median(up):.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
