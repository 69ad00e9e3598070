"""``cambio dynamixel-emulator``: emulated X-series servos behind a pseudo-terminal.

Prints the tty path on the first line of stdout, then serves until Ctrl-C or SIGTERM; point
the dynamixel backend at it (``cambio launch dynamixel port:=PATH``).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading

from cambio.hardware.dynamixel import control_table as ct
from cambio.hardware.dynamixel.emulator import Bus

EPILOG = """\
fault SPEC (repeatable):
  silent:ID            the servo never answers
  corrupt:ID:N         its next N replies carry a wrong CRC
  drop:ID:N            its next N replies are not sent
  garbage:ID:N         its next N replies are preceded by random bytes
  delay:ID:SECONDS     every reply of it waits this long
  overload:ID[:AFTER]  overload alert (torque off until REBOOT), AFTER seconds from start

example: cambio dynamixel-emulator --ids 1 2 3 4 5 --model xm430 --link /tmp/ttyDXL
"""

_COUNTED = {"corrupt": "corrupt_replies", "drop": "drop_replies", "garbage": "garbage_replies"}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "dynamixel-emulator", help="emulate Dynamixel X-series servos on a pseudo-terminal",
        description=__doc__, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ids", type=int, nargs="+", default=[1, 2, 3, 4, 5], metavar="ID",
                        help="servo IDs (default 1 2 3 4 5)")
    parser.add_argument("--model", default="xm430-w350",
                        help=f"model of every servo: {sorted(ct.MODELS)} or {sorted(ct.ALIASES)}")
    parser.add_argument("--model-of", action="append", default=[], metavar="ID=MODEL",
                        help="a different model for one ID (repeatable)")
    parser.add_argument("--baud", type=int, default=1_000_000,
                        help="the servos' baud rate (default %(default)s)")
    parser.add_argument("--wire-time", action="store_true",
                        help="delay replies by their time on a real wire at the host's baud rate")
    parser.add_argument("--fault", action="append", default=[], metavar="SPEC",
                        help="inject a fault (see below)")
    parser.add_argument("--link", metavar="PATH",
                        help="also make PATH a symbolic link to the tty (removed on exit)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        models = dict(_model_of(spec, args.ids) for spec in args.model_of)
        bus = Bus(ids=args.ids, model=args.model, models=models, baud=args.baud,
                  wire_time=args.wire_time)
        faults = [_parse_fault(spec, bus) for spec in args.fault]
    except ValueError as exc:
        print(f"cambio dynamixel-emulator: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    timers = []
    with bus:
        for apply, after in faults:
            timer = threading.Timer(after, apply)
            timer.daemon = True
            timer.start()
            timers.append(timer)
        if args.link:
            try:
                _link(bus.port, args.link)
            except OSError as exc:
                print(f"cambio dynamixel-emulator: --link {args.link}: {exc.strerror}",
                      file=sys.stderr)
                return 2
        print(bus.port, flush=True)
        try:
            stop.wait()
        finally:
            for timer in timers:
                timer.cancel()
            if args.link and os.path.islink(args.link):
                os.unlink(args.link)
    print(f"served: {dict(bus.counters())}", file=sys.stderr)
    return 0


def _model_of(spec: str, ids: list[int]) -> tuple[int, str]:
    dxl_id, sep, name = spec.partition("=")
    if not sep or not dxl_id.isdigit():
        raise ValueError(f"--model-of wants ID=MODEL, got {spec!r}")
    if int(dxl_id) not in ids:
        raise ValueError(f"--model-of {spec!r}: no servo with ID {dxl_id} (--ids {ids})")
    ct.model(name)
    return int(dxl_id), name


def _parse_fault(spec: str, bus: Bus):
    """(callable applying the fault, delay in s before applying it)."""
    kind, *rest = spec.split(":")
    if not 1 <= len(rest) <= 2:
        raise ValueError(f"bad --fault {spec!r}: expected KIND:ID[:VALUE] (see --help for the "
                         "forms)")
    try:
        dxl_id = int(rest[0])
        value = rest[1] if len(rest) > 1 else None
        if dxl_id not in bus.servos:
            raise ValueError(f"no servo with ID {dxl_id}")
        if kind == "silent" and value is None:
            return (lambda: bus.set_fault(dxl_id, silent=True)), 0.0
        if kind in _COUNTED and value is not None:
            n = int(value)
            if n < 0:
                raise ValueError(f"N must be >= 0, got {n}")
            return (lambda: bus.set_fault(dxl_id, **{_COUNTED[kind]: n})), 0.0
        if kind == "delay" and value is not None:
            seconds = _seconds(value)
            return (lambda: bus.set_fault(dxl_id, delay_s=seconds)), 0.0
        if kind == "overload":
            return (lambda: bus.overload(dxl_id)), _seconds(value or "0")
    except ValueError as exc:
        raise ValueError(f"bad --fault {spec!r}: {exc}") from None
    raise ValueError(f"bad --fault {spec!r} (see --help for the forms)")


def _seconds(text: str) -> float:
    seconds = float(text)
    if not (math.isfinite(seconds) and seconds >= 0):
        raise ValueError(f"expected seconds >= 0, got {text!r}")
    return seconds


def _link(target: str, path: str) -> None:
    if os.path.islink(path):
        os.unlink(path)
    os.symlink(target, path)
