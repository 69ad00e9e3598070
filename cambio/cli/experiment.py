"""``cambio experiment {1,2,3,all} --out DIR``: reproduce the thesis' chapter 6 on the real graph.

Each experiment runs in each mode on a freshly launched graph (``launch/experiment.yaml``) and
DIR receives ``report.md``, ``results.json`` (its rows: docs/experiments.md), ``results.csv`` and the figures
(docs/experiments.md). Exit status 0 when every run completed, 1 when a graph did not start or
stopped midway, 2 for bad arguments (an unknown experiment, an unusable DIR).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from cambio.experiment import EXPERIMENTS, MODES

    p = sub.add_parser("experiment", help="reproduce the thesis' experiments (chapter 6)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("which", choices=[*EXPERIMENTS, "all"], help="experiment number, or all")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the report")
    p.add_argument("--modes", default=",".join(MODES), metavar="LIST",
                   help=f"comma-separated modes to run (default: all of {', '.join(MODES)}; "
                        "experiment 3 has no disparity run)")
    p.add_argument("--launch", metavar="FILE", help="launch file of the graph (default: the "
                   "packaged experiment.yaml); it must declare scene, head, policy and "
                   "vergence_source")
    p.add_argument("--start-timeout", type=float, default=90.0, metavar="S",
                   help="seconds the graph may take to start (default 90)")
    p.add_argument("-v", "--verbose", action="store_true", help="echo the graph's output")
    p.set_defaults(func=run)


def _modes(text: str) -> list[str]:
    from cambio.experiment import MODES

    modes = [m.strip() for m in text.split(",") if m.strip()]
    unknown = [m for m in modes if m not in MODES]
    if unknown or not modes:
        raise ValueError(f"--modes: unknown mode {unknown[0] if unknown else '(none)'!r} "
                         f"(expected some of {', '.join(MODES)})")
    return modes


def check_out_dir(path: Path) -> None:
    """Create ``path`` if needed and make sure files can be written there; ValueError why not."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {path}: not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {path}: cannot create the folder: {exc.strerror}") from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise ValueError(f"--out {path}: cannot write there: {exc.strerror}") from None


def run(args: argparse.Namespace) -> int:
    from cambio.experiment import EXPERIMENTS, MODES_OF
    from cambio.experiment.report import write_report
    from cambio.experiment.run import ExperimentError, run_series

    out = Path(args.out)
    try:
        modes = _modes(args.modes)
        check_out_dir(out)
        if args.launch is not None and not os.path.isfile(args.launch):
            raise ValueError(f"--launch {args.launch}: no such file")
        if not args.start_timeout > 0:
            raise ValueError(f"--start-timeout must be > 0 s, got {args.start_timeout:g}")
    except ValueError as exc:
        print(f"cambio experiment: {exc}", file=sys.stderr)
        return 2
    which = EXPERIMENTS if args.which == "all" else (args.which,)
    series: dict = {}
    try:
        for exp in which:
            for mode in (m for m in modes if m in MODES_OF[exp]):
                print(f"experiment {exp}, {mode} ...", flush=True)
                s = run_series(exp, mode, launch_file=args.launch,
                               start_timeout=args.start_timeout,
                               echo=sys.stdout if args.verbose else None,
                               on_step=lambda st: print(f"  {st.step}: {st.result.status}",
                                                        flush=True))
                series.setdefault(exp, {})[mode] = s
    except ExperimentError as exc:
        print(f"cambio experiment: {exc}", file=sys.stderr)
        if series:
            write_report(out, series)
            print(f"cambio experiment: the runs that completed are in {out}", file=sys.stderr)
        return 1
    if not series:
        print(f"cambio experiment: no mode of {', '.join(modes)} applies to experiment "
              f"{args.which}", file=sys.stderr)
        return 2
    write_report(out, series)
    print(f"report: {out / 'report.md'}")
    return 0
