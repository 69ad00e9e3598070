"""``cambio scenario FILE --json OUT``: launch a graph, send a scenario's targets one by one,
write what happened to each.

A scenario file::

    backend: sim                  # or dynamixel, with port: /dev/ttyUSB0 (dynamixel_config:)
    policy: thesis                # optional: thesis, thesis_literal or human
    head: my_head.yaml            # optional head description (paths relative to this file)
    vergence_source: zbuffer      # optional, for perception: zbuffer or disparity
    scene:                        # optional; replaces the default scene entirely
      objects:
        - {name: ball, shape: sphere, radius: 0.05, position: [1.0, 0.2, 0.1], color: [1, 0, 0]}
    targets:
      - world: [1.0, 0.2, 0.1]
      - {pixel: [128, 128], camera: left}
      - {object: ball, expect: fixated, timeout_s: 8}
    timeout_s: 5                  # per target
    body: {start: [0.5, -1.0, 90]}   # optional: the body's start pose [x, y, yaw_deg]

Targets may also walk the body: ``{walk_to: [x, y]}`` (optionally ``yaw_deg``: the heading
to end with) or ``{walk_to_object: NAME}`` (optionally ``distance``: m from its surface); a
walk's status is arrived, blocked, no_path or timeout.

Each target is sent once the previous one has settled (or timed out). ``expect`` (optional)
is the status a target should end with; the exit status is 1 when one does not. The JSON
written is ``{"scenario": FILE, "launch": ..., "results": [...]}``, one result per target,
with ``status`` (fixated, unreachable, no_surface, invalid, fault or timeout),
``target_world`` (m, or null), ``joints`` (name → rad after settling), ``eye_error_deg``
(left, right), ``center_offset_px`` (left, right: the target's distance from each eye image's
centre, from the eye cameras' intrinsics and the eye poses at the final joints),
``settle_time_s`` (from sending to fixation; null unless fixated), ``moved`` (joints that
moved for this target), ``body`` (the body's [x, y, yaw] at the end, m and rad), ``reason``,
``request_id`` and the ``target`` as given.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from cambio.scenario import (
    Observer,
    RunResult,
    ScenarioAborted,
    ScenarioError,
    ScenarioTarget,
    TargetResult,
    load_scenario,
    positive_seconds,
    run_scenario,
    run_target,
)

__all__ = ["Observer", "ScenarioError", "ScenarioTarget", "load_scenario", "register", "run",
           "run_target"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "scenario", help="run a scenario file against a freshly launched graph",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", metavar="FILE", help="scenario file (YAML)")
    parser.add_argument("--json", metavar="OUT", required=True, help="where to write results")
    parser.add_argument("--launch", metavar="LAUNCH", default="default",
                        help="launch file of the graph (path or packaged name; default "
                             "%(default)s)")
    parser.add_argument("--direct", action="store_true",
                        help="send world targets straight to control on /gaze/target (for a "
                             "graph without perception, e.g. --launch control)")
    parser.add_argument("--start-timeout", type=float, default=60.0, metavar="S",
                        help="how long the graph may take to come up (default %(default)s s)")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="show the graph's output as it runs")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    json_dir = Path(args.json).parent
    if not json_dir.is_dir():  # found before the run, not after it
        print(f"cambio scenario: --json {args.json}: no directory {json_dir}", file=sys.stderr)
        return 2
    try:
        scenario = load_scenario(args.file)
        positive_seconds(args.start_timeout, "--start-timeout")
        results = run_scenario(scenario, args.launch, args.direct, args.start_timeout,
                               args.verbose, run_one=run_target, on_result=_report)
    except ScenarioError as exc:
        print(f"cambio scenario: {exc}", file=sys.stderr)
        return 2
    except ScenarioAborted as exc:
        print(f"cambio scenario: {exc}", file=sys.stderr)
        if exc.results:
            _write(args.json, RunResult(str(args.file), args.launch, exc.results,
                                        aborted=str(exc).splitlines()[0]))
        return 1
    run_result = RunResult(str(args.file), args.launch, results)
    if not _write(args.json, run_result):
        return 1
    if run_result.failed:
        print(f"cambio scenario: targets {run_result.failed} did not end as expected",
              file=sys.stderr)
        return 1
    return 0


def _report(i: int, n: int, target: ScenarioTarget, r: TargetResult) -> None:
    """One line per target as it ends."""
    line = f"[{i + 1}/{n}] {target.describe()}: {r.status}"
    if r.settle_time_s is not None:
        line += f" in {r.settle_time_s:.3f} s"
    if r.moved:
        line += f", moved {', '.join(r.moved)}"
    if r.eye_error_deg:
        e = r.eye_error_deg
        line += f", eye errors {e['left']:.3f}°/{e['right']:.3f}°"
    if target.walk is not None and r.body is not None:
        line += f", body at ({r.body[0]:.3f}, {r.body[1]:.3f}) m, yaw {math.degrees(r.body[2]):.1f}°"
    if r.status not in ("fixated", "arrived") and r.reason:
        line += f" ({r.reason})"
    if r.as_expected is False:
        line += f"  << expected {r.expect}"
    print(line, flush=True)


def _write(path: str, run_result: RunResult) -> bool:
    """Write the results to ``path``; on failure print them instead. Whether it wrote."""
    out = run_result.to_json()
    try:
        Path(path).write_text(json.dumps(out, indent=2) + "\n")
    except OSError as exc:
        print(f"cambio scenario: cannot write {path}: {exc.strerror}; the results:\n"
              f"{json.dumps(out)}", file=sys.stderr)
        return False
    return True
