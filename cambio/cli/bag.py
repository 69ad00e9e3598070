"""``cambio bag``: record a running graph into an MCAP file, inspect one, replay one.

    cambio bag record -o run.mcap                      # every topic, until Ctrl-C
    cambio bag record /env/left/image /head/joint_states -o eyes.mcap --duration 10
    cambio bag record -o run.mcap --exclude '/perception/*'
    cambio bag record -o run.mcap --profile full       # every frame as sent (large)
    cambio bag info run.mcap                           # topics, types, counts, rates, size
    cambio bag play run.mcap --rate 0.5 --loop --topics '/env/*'

A recording holds each message losslessly (channels ``/cambio/TOPIC``; compact by default,
``--profile full`` or the lossy ``--profile small``) and in Foxglove's schemas (channels named
after the topic), so Foxglove and Rerun open it as it is (``docs/recording.md``). Exit status: 0 done; 1 a recording error (full disk); 2 bad
arguments or an unreadable file.
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys

from cambio.bag.file import (
    COMPRESSIONS,
    DEFAULT_CHUNK_BYTES,
    DEFAULT_PROFILE,
    LOSSLESS_ENCODINGS,
    PROFILES,
    BagInfo,
    check_readable,
    read_info,
)
from cambio.bag.lossless import BagError, source_topic
from cambio.bag.select import TopicSelection
from cambio.launcher.run import run_verb_node


def register(sub: argparse._SubParsersAction) -> None:
    bag = sub.add_parser("bag", help="record, inspect and replay runs (MCAP)",
                         description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = bag.add_subparsers(dest="action", required=True)

    rec = verbs.add_parser("record", help="record topics of the running graph",
                           description="Record the running graph's topics (all by default) "
                                       "until Ctrl-C or --duration.")
    rec.add_argument("topics", nargs="*", metavar="TOPIC",
                     help="topic names or patterns such as '/env/*' (default: every topic)")
    rec.add_argument("-o", "--output", required=True, metavar="FILE.mcap")
    rec.add_argument("--exclude", nargs="+", default=[], metavar="PATTERN",
                     help="topics not to record (fnmatch patterns)")
    rec.add_argument("--duration", type=_seconds, default=0.0, metavar="S",
                     help="stop after S seconds (default: until Ctrl-C)")
    rec.add_argument("--profile", choices=PROFILES, default=DEFAULT_PROFILE,
                     help="lossless (default): compact, bit-identical on replay; full: every "
                          "frame as sent, about ten times larger; small: images and depth "
                          "rounded (lossy, bounded)")
    rec.add_argument("--compression", choices=sorted(COMPRESSIONS), default=None,
                     help="chunk compression (default: zstd, lz4 for the full profile)")
    rec.add_argument("--chunk-kb", type=_chunk_kb, default=DEFAULT_CHUNK_BYTES // 1024,
                     metavar="KIB", help="chunk size (KiB): what an interrupted recording can "
                                         f"lose at most (default {DEFAULT_CHUNK_BYTES // 1024})")
    rec.add_argument("--finish", type=_seconds, default=60.0, metavar="S",
                     help="after Ctrl-C, wait up to S seconds for the writer to catch up "
                          "(default 60)")
    rec.add_argument("--no-view", action="store_true",
                     help="lossless channels only (no Foxglove channels)")
    rec.add_argument("--head", default="", help="head description file for /tf")
    rec.add_argument("--master", help="registry endpoint (default $CAMBIO_MASTER)")
    rec.add_argument("--timeout", type=_seconds, default=10.0, metavar="S",
                     help="seconds to wait for the graph (default 10)")
    rec.set_defaults(func=record)

    info = verbs.add_parser("info", help="what a recording holds",
                            description="Topics, types, message counts, duration, rates, size.")
    info.add_argument("file")
    info.set_defaults(func=show_info)

    play = verbs.add_parser("play", help="replay a recording into the running graph",
                            description="Republish a recording's messages, bit for bit, with "
                                        "their original spacing.")
    play.add_argument("file")
    play.add_argument("--rate", type=_positive, default=1.0, help="speed factor (default 1)")
    play.add_argument("--loop", action="store_true", help="start again at the end")
    play.add_argument("--start", type=_seconds, default=0.0, metavar="S",
                      help="skip the recording's first S seconds")
    play.add_argument("--duration", type=_seconds, default=0.0, metavar="S",
                      help="play S seconds (default: to the end)")
    play.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                      help="topic names or patterns to play (default: all)")
    play.add_argument("--wait", type=_seconds, default=2.0, metavar="S",
                      help="wait up to S seconds for the graph's subscribers (default 2)")
    play.add_argument("--master", help="registry endpoint (default $CAMBIO_MASTER)")
    play.add_argument("--timeout", type=_seconds, default=10.0, metavar="S",
                     help="seconds to wait for the graph (default 10)")
    play.set_defaults(func=play_bag)


def _seconds(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected seconds >= 0, got {text}")
    return value


def _positive(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and 1e-3 <= value <= 1e3):
        raise argparse.ArgumentTypeError(f"expected a factor in [0.001, 1000], got {text}")
    return value


def _chunk_kb(text: str) -> int:
    value = int(text)
    if not 1 <= value <= 1 << 20:
        raise argparse.ArgumentTypeError(f"expected a chunk size of 1 to {1 << 20} KiB, got {text}")
    return value


def record(args: argparse.Namespace) -> int:
    from cambio.nodes.recorder import RecorderNode

    try:
        TopicSelection(args.topics, args.exclude)
    except ValueError as exc:
        print(f"cambio bag record: {exc}", file=sys.stderr)
        return 2
    params = {"output": args.output, "topics": args.topics, "exclude": args.exclude,
              "duration_s": args.duration, "profile": args.profile,
              "compression": args.compression or "", "chunk_kb": args.chunk_kb,
              "viewable": not args.no_view, "head": args.head, "finish_s": args.finish}
    return run_verb_node("bag record", RecorderNode, "recorder", params, args.master,
                         args.timeout)


def play_bag(args: argparse.Namespace) -> int:
    from cambio.nodes.player import PlayerNode

    try:  # refuse a bad file or selection before joining the graph
        TopicSelection(args.topics)
        check_readable(read_info(args.file))
    except (BagError, ValueError) as exc:
        print(f"cambio bag play: {exc}", file=sys.stderr)
        return 2
    params = {"file": args.file, "rate": args.rate, "loop": args.loop, "topics": args.topics,
              "start_s": args.start, "duration_s": args.duration, "wait_s": args.wait}
    return run_verb_node("bag play", PlayerNode, "player", params, args.master,
                         args.timeout)


def show_info(args: argparse.Namespace) -> int:
    try:
        info = read_info(args.file)
    except (BagError, OSError) as exc:
        print(f"cambio bag info: {exc}", file=sys.stderr)
        return 2
    print(format_info(info))
    return 0


def format_info(info: BagInfo) -> str:
    """The text of ``cambio bag info``."""
    lines = [f"file:      {info.path}", f"size:      {_size(info.size)}",
             f"recorded:  {info.summary()}"]
    if info.complete:
        lines.append(f"state:     complete ({info.chunks} chunks, {info.compression})")
    else:
        lines.append("state:     INCOMPLETE (the recording was interrupted): read up to its "
                     f"last complete chunk ({info.problem})")
    if info.start_ns:
        lines.append(f"start:     {_when(info.start_ns)}")
        lines.append(f"end:       {_when(info.end_ns)}")
    lines.append(f"duration:  {info.duration_s:.3f} s")
    lines.append(f"messages:  {info.messages}")
    width = max([len(c.topic) for c in info.channels] + [7])
    swidth = max([len(c.schema) for c in info.channels] + [4])
    lines.append(f"{'channel':<{width}}  {'type':<{swidth}}  {'count':>7}  {'rate':>8}")
    for c in info.channels:
        kind = (c.message_encoding if not source_topic(c.topic)
                else "lossless" if c.message_encoding in LOSSLESS_ENCODINGS
                else f"unreadable ({c.message_encoding})")
        lines.append(f"{c.topic:<{width}}  {c.schema:<{swidth}}  {c.count:>7}  "
                     f"{c.rate_hz:>6.1f}Hz  {kind}")
    return "\n".join(lines)


def _size(n: int) -> str:
    return f"{n / 1e6:.2f} MB ({n} bytes)"


def _when(ns: int) -> str:
    when = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
    return when.strftime("%Y-%m-%d %H:%M:%S.%f")[:-3] + " UTC"


