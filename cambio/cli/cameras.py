"""``cambio capture`` and ``cambio calibrate``: image pairs from the head's cameras, and a
stereo calibration from checkerboard pairs (docs/cameras.md).

    cambio capture --left 0 --right 1 -o pairs/ --count 20 --interval 1.5
    cambio calibrate pairs/ --board 9x6 --square 0.025 -o stereo.yaml
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from cambio.cameras.calibration import CalibrationError, calibrate_folder, parse_board
from cambio.cameras.sources import SourceError, open_source
from cambio.kinematics import HeadDescription


def register(sub: argparse._SubParsersAction) -> None:
    cap = sub.add_parser("capture", help="save image pairs from two cameras into a folder",
                         description="Read the two sources and save left_NNN.png / "
                         "right_NNN.png pairs into OUT (numbering continues after the pairs "
                         "already there), one pair every --interval seconds.")
    cap.add_argument("--left", default="0", help="left source: V4L2 index or /dev/videoN, "
                     "video file, image folder or OpenCV URL (default 0)")
    cap.add_argument("--right", default="1", help="right source (default 1)")
    cap.add_argument("-o", "--out", required=True, metavar="DIR", help="folder for the pairs")
    cap.add_argument("--count", type=int, default=20, help="pairs to save (default 20)")
    cap.add_argument("--interval", type=float, default=1.0,
                     help="seconds between saved pairs (default 1; 0 = every frame)")
    cap.add_argument("--width", type=int, default=0, help="ask a V4L2 camera for this width")
    cap.add_argument("--height", type=int, default=0, help="ask a V4L2 camera for this height")
    cap.set_defaults(func=capture)
    cal = sub.add_parser("calibrate", help="stereo calibration from checkerboard image pairs",
                         description="Find the checkerboard in each left_*.png / right_*.png "
                         "pair of DIR (matched in sorted order), calibrate each camera and "
                         "the pair with OpenCV, and write the calibration file (YAML).")
    cal.add_argument("dir", metavar="DIR")
    cal.add_argument("--board", required=True, metavar="COLSxROWS",
                     help="inner corners of the board, e.g. 9x6 (OpenCV's convention)")
    cal.add_argument("--square", required=True, type=float, metavar="M",
                     help="side of a square (m)")
    cal.add_argument("-o", "--output", required=True, metavar="FILE", help="calibration YAML")
    cal.add_argument("--head", default="", help="head description file, for each camera's "
                     "pose in its eye's frame ('' = the default head)")
    cal.set_defaults(func=calibrate)


def capture(args: argparse.Namespace) -> int:
    if args.count < 1 or args.interval < 0:
        print("cambio capture: --count must be >= 1 and --interval >= 0", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        sources = [open_source(s, args.width, args.height) for s in (args.left, args.right)]
    except (SourceError, OSError) as exc:
        print(f"cambio capture: {exc}", file=sys.stderr)
        return 1
    import cv2

    first = _next_index(out)
    saved = 0
    try:
        next_at = time.monotonic()
        while saved < args.count:
            frames = [s.read().image for s in sources]  # the latest pair, read back to back
            if time.monotonic() < next_at:
                continue
            if frames[0].shape != frames[1].shape:
                print(f"cambio capture: the left frames are {frames[0].shape[1]}×"
                      f"{frames[0].shape[0]}, the right ones {frames[1].shape[1]}×"
                      f"{frames[1].shape[0]}", file=sys.stderr)
                return 1
            n = first + saved
            for eye, image in zip(("left", "right"), frames, strict=True):
                path = out / f"{eye}_{n:03d}.png"
                if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
                    print(f"cambio capture: cannot write {path}", file=sys.stderr)
                    return 1
            saved += 1
            print(f"pair {n:03d} saved", flush=True)
            next_at = time.monotonic() + args.interval
    except SourceError as exc:
        print(f"cambio capture: {exc} ({saved} pairs saved)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"cambio capture: interrupted ({saved} pairs saved)", file=sys.stderr)
        return 130
    finally:
        for s in sources:
            s.release()
    print(f"{saved} pairs in {out}")
    return 0


def _next_index(folder: Path) -> int:
    """One past the highest NNN of the folder's left_NNN.png files (0 for none)."""
    numbers = [int(p.stem[5:]) for p in folder.glob("left_*.png") if p.stem[5:].isdigit()]
    return max(numbers, default=-1) + 1


def calibrate(args: argparse.Namespace) -> int:
    try:
        board = parse_board(args.board)
        head = HeadDescription.load(args.head) if args.head else HeadDescription()
        result, views = calibrate_folder(args.dir, board, args.square, head)
        result.save(args.output)
    except (CalibrationError, ValueError, OSError) as exc:
        print(f"cambio calibrate: {exc}", file=sys.stderr)
        return 1
    for line in views.skipped:
        print(f"skipped {line}")
    e = result.reprojection_error_px
    for eye in ("left", "right"):
        c = result.camera(eye)
        print(f"{eye}: {c.width}×{c.height}, fx {c.fx:.2f} fy {c.fy:.2f} cx {c.cx:.2f} "
              f"cy {c.cy:.2f} px, reprojection error {e[eye]:.3f} px")
    print(f"stereo: baseline {result.baseline * 1000:.2f} mm, reprojection error "
          f"{e['stereo']:.3f} px, {result.views} views")
    print(f"written to {args.output}")
    return 0
