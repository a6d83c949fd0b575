"""``parc sim LIB -n N --out DIR``: write simulated RGB-D executions to disk.

``--out DIR`` writes one image folder per execution (``DIR/seq_000/color/000000.png``, 16-bit
``depth/000000.png`` in millimetres, ``gt/000000.json`` ground truth, ``intrinsics.json`` and
``sequence.json`` with the true plan), readable with ``parc run --source DIR/seq_000``, plus
``DIR/sequences.jsonl`` (one line per execution) and ``DIR/pipeline.yaml``, a configuration whose source is the
folder itself: ``parc run --config DIR/pipeline.yaml`` (or ``parc run --source DIR``) replays every execution with
its true goal (:class:`parc.sim.SimRecordingSource`). ``--out run.mcap`` / ``.db3`` / ``.bag`` (or a folder
with ``--format bag``) writes a ROS bag through :func:`parc.sinks.bag.write_bag` instead, plus
``run.mcap.parc.yaml`` (library and marker colours, read by ``parc run --detector marker``),
``run.mcap.sequences.jsonl`` and ``run.mcap.pipeline.yaml``. ``--png-compression`` sets the PNG level (0-9).

Rendering costs a few milliseconds per frame (more at large sizes), and a small library can have very long
plans (``((a){8}){19}`` is 152 actions, about 12,000 frames at 30 fps): before anything is rendered or opened,
an execution of more than ``--max-frames`` frames (default :data:`MAX_FRAMES`) is refused with a message that
names its length and the option that raises the limit.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from parc.cli._args import (
    add_json,
    add_out,
    add_overwrite,
    message,
    positive_float,
    print_json,
    probability,
    refuse_existing,
    seed_number,
    whole_number,
)

__all__ = ["MAX_FRAMES", "register"]

#: Default most frames of one execution (``--max-frames``): 67 s of video at 30 fps, about 25 actions, 2.5 times
#: the longest execution of the shipped libraries; a few seconds of rendering at small sizes.
MAX_FRAMES = 2_000

def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sim",
        help="write simulated RGB-D executions of a plan library (image folders or ROS bags)",
        description="Simulate N executions of a plan library as RGB-D video with ground truth. See docs/simulator.md.",
    )
    p.add_argument("library", help="plan library (example name or file)")
    p.add_argument("-n", type=whole_number(1), default=1, metavar="N", help="executions (default 1)")
    add_out(p, "output folder, or a .mcap/.db3/.bag file", required=True)
    p.add_argument("--format", choices=("folder", "bag"), help="force the output kind (default: from --out)")
    p.add_argument("--seed", type=seed_number, default=0, help="seed (default 0)")
    p.add_argument(
        "--egomotion", type=probability, default=0.0, metavar="SHARE", help="share of moving-camera executions"
    )
    p.add_argument(
        "--plan-noise",
        choices=("none", "library"),
        default="none",
        help="'library': the library's noise model adds missed, wrong and extra grasps (default none)",
    )
    p.add_argument(
        "--speed", type=positive_float("speed factor"), default=1.0, help="speed factor of the person (default 1)"
    )
    p.add_argument("--width", type=whole_number(16, 8192), default=640)
    p.add_argument("--height", type=whole_number(16, 8192), default=480)
    p.add_argument("--fps", type=positive_float("frame rate"), default=30.0)
    p.add_argument(
        "--distractors", type=whole_number(0), default=2, help="unsaturated objects not in the library (default 2)"
    )
    p.add_argument(
        "--max-frames",
        type=whole_number(1),
        default=MAX_FRAMES,
        metavar="N",
        help=f"refuse, before rendering, an execution of more than N frames (default {MAX_FRAMES:,})",
    )
    p.add_argument("--cycle-goals", action="store_true", help="execution i pursues goal i mod |goals|")
    p.add_argument(
        "--color-format",
        choices=("jpeg", "png", "raw"),
        default="jpeg",
        help="bags: colour as CompressedImage JPEG (default), lossless PNG, or raw Image",
    )
    p.add_argument(
        "--jpeg-quality",
        type=whole_number(1, 100),
        default=90,
        metavar="Q",
        help="bags: JPEG quality 1..100 (default 90)",
    )
    p.add_argument(
        "--start-time",
        type=_start_time,
        metavar="TIME",
        help="bags: time of the first frame, ISO 8601 (2025-01-31T12:00:00Z) or seconds since 1970 (default: now)",
    )
    p.add_argument(
        "--png-compression",
        type=int,
        default=1,
        choices=range(10),
        metavar="0-9",
        help="PNG compression level of image folders (0 none … 9 smallest, far slower; default 1)",
    )
    add_overwrite(p)
    p.add_argument("--force", action="store_true", help="write even if another PARC run writes the same output")
    add_json(p, "print what was written (frames, executions, files) as JSON on standard output")
    p.set_defaults(func=_run)


def _start_time(text: str) -> int:
    """``--start-time``: ISO 8601 (a time without zone is UTC) or seconds since 1970 → nanoseconds."""
    import datetime as dt

    try:
        return round(float(text) * 1e9)
    except OverflowError as err:  # inf, 1e309, 5,000 digits: argparse would let it through as a traceback
        msg = f"expected a finite number of seconds since 1970 or ISO 8601, found {text[:40]!r}"
        raise argparse.ArgumentTypeError(msg) from err
    except ValueError:
        pass
    try:
        when = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError as err:
        msg = f"expected ISO 8601 (2025-01-31T12:00:00Z) or seconds since 1970, found {text!r}"
        raise argparse.ArgumentTypeError(msg) from err
    if when.tzinfo is None:
        when = when.replace(tzinfo=dt.UTC)
    return round(when.timestamp() * 1e9)


def _run(args: argparse.Namespace) -> int:
    from parc.runtime import lock_outputs
    from parc.sim.writer import simulation_kind

    kind = simulation_kind(args.out, args.format, library=args.library)
    src = _source(args)  # plans and their frame counts first: a refused run opens no output
    # a bag (a file, or a rosbag2 folder that write_bag creates) is locked beside it: the lock must not create it
    target = {"folders": [args.out]} if kind == "folder" else {"files": [args.out]}
    with lock_outputs(**target, force=args.force):
        return _write(args, kind, src)


def _source(args: argparse.Namespace) -> Any:
    """The simulated executions, refused (exit 2) when one has more than ``--max-frames`` frames."""
    from parc.errors import ConfigError
    from parc.sim import SimSource

    src = SimSource(
        args.library,
        args.n,
        seed=args.seed,
        egomotion=args.egomotion,
        plan_noise=args.plan_noise,
        speed=args.speed,
        width=args.width,
        height=args.height,
        fps=args.fps,
        distractors=args.distractors,
        cycle_goals=args.cycle_goals,
    )
    longest = max(src.sequences, key=lambda s: s.n_frames, default=None)
    if longest is not None and longest.n_frames > args.max_frames:
        msg = (
            f"{args.library}: execution {longest.index} ({longest.goal}, {len(longest.plan):,} actions) has "
            f"{longest.n_frames:,} frames at {args.fps:g} fps, over --max-frames {args.max_frames:,} (about "
            f"{longest.n_frames * 0.004:,.0f} s or more to render); pass --max-frames {longest.n_frames} to render it, "
            "or lower --fps"
        )
        raise ConfigError(msg)
    return src


def _write(args: argparse.Namespace, kind: str, src: Any) -> int:
    from parc.sim.writer import write_simulation

    total = src.length or 0
    tty = sys.stderr.isatty()  # progress only for a person watching (docs/cli.md)
    step = max(1, total // 20)

    def progress(i: int) -> None:
        if tty and (i % step == 0 or i == total):
            end = "\r" if i < total else "\n"
            print(f"parc sim: {i}/{total} frames", end=end, file=sys.stderr, flush=True)

    if kind == "bag":
        refuse_existing(args.out, args.overwrite, what="recording")
    w = write_simulation(
        src,
        args.out,
        kind=kind,
        overwrite=args.overwrite,
        progress=progress,
        color_format=args.color_format,
        jpeg_quality=args.jpeg_quality,
        start_time_ns=args.start_time,
        png_compression=args.png_compression,
        library_name=args.library,
    )
    goals = ", ".join(s.goal for s in src.sequences)
    message(
        f"wrote {w.frames} frames of {len(src.sequences)} execution(s) ({goals}) to {args.out}; plans in {w.sequences}"
    )
    message(f"run PARC on it with: parc run --config {w.config}")
    if args.json:
        print_json(
            {
                "frames": w.frames,
                "executions": [{"index": s.index, "goal": s.goal, "plan": list(s.plan)} for s in src.sequences],
                "out": str(args.out),
                "sequences": str(w.sequences),
                "config": str(w.config),
            }
        )
    return 0
