"""``parc sim LIB -n N --out DIR``: write simulated RGB-D executions to disk.

``--out DIR`` writes one image folder per execution (``DIR/seq_000/color/000000.png``, 16-bit
``depth/000000.png`` in millimetres, ``gt/000000.json`` ground truth, ``intrinsics.json`` and
``sequence.json`` with the true plan), readable with ``parc run --source DIR/seq_000``, plus
``DIR/sequences.jsonl`` (one line per execution) and ``DIR/pipeline.yaml``, a configuration whose source is the
folder itself: ``parc run --config DIR/pipeline.yaml`` (or ``parc run --source DIR``) replays every execution with
its true goal (:class:`parc.sources.sim.SimRecordingSource`). ``--out run.mcap`` / ``.db3`` / ``.bag`` (or a folder
with ``--format bag``) writes a ROS bag through :func:`parc.sources.bag.write_bag` instead, plus
``run.mcap.parc.yaml`` (library and marker colours, read by ``parc run --detector marker``),
``run.mcap.sequences.jsonl`` and ``run.mcap.pipeline.yaml``. ``--png-compression`` sets the PNG level (0-9).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from parc.errors import ConfigError, SinkError, require

__all__ = ["register", "write_folders"]

BAG_SUFFIXES = (".mcap", ".db3", ".bag")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sim",
        help="write simulated RGB-D executions of a plan library (image folders or ROS bags)",
        description="Simulate N executions of a plan library as RGB-D video with ground truth. See docs/simulator.md.",
    )
    p.add_argument("library", help="plan library (example name or file)")
    p.add_argument("-n", type=int, default=1, metavar="N", help="executions (default 1)")
    p.add_argument("--out", type=Path, required=True, help="output folder, or a .mcap/.db3/.bag file")
    p.add_argument("--format", choices=("folder", "bag"), help="force the output kind (default: from --out)")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    p.add_argument("--egomotion", type=float, default=0.0, metavar="SHARE", help="share of moving-camera executions")
    p.add_argument(
        "--plan-noise",
        choices=("none", "library"),
        default="none",
        help="'library': the library's noise model adds missed, wrong and extra grasps (default none)",
    )
    p.add_argument("--speed", type=float, default=1.0, help="speed factor of the person (default 1)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=float, default=30.0)
    p.add_argument("--distractors", type=int, default=2, help="unsaturated objects not in the library (default 2)")
    p.add_argument("--cycle-goals", action="store_true", help="execution i pursues goal i mod |goals|")
    p.add_argument(
        "--png-compression",
        type=int,
        default=1,
        choices=range(10),
        metavar="0-9",
        help="PNG compression level of image folders (0 none … 9 smallest, far slower; default 1)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    p.add_argument("--force", action="store_true", help="write even if another PARC run writes the same output")
    p.set_defaults(func=_run)


def _seq_record(src: Any, seq: Any) -> dict[str, Any]:
    rec: dict[str, Any] = seq.to_dict()
    rec["library"] = src.library.name if src.library is not None else None
    rec["objects"] = [{"name": o.name, "bgr": list(o.bgr), "shape": o.shape} for o in src.objects]
    rec["marker_classes"] = src.marker_classes()
    return rec


def write_folders(
    src: Any, out: Path, *, overwrite: bool = False, progress: Any = None, png_compression: int = 1
) -> int:
    """Write every sequence of ``src`` as an image folder under ``out``; returns the number of frames.

    ``png_compression``: OpenCV's PNG level, 0 (none, fastest) to 9 (smallest)."""
    cv2: Any = require("cv2", "vision")
    if not 0 <= int(png_compression) <= 9:
        msg = f"png_compression: expected a level 0..9, found {png_compression}"
        raise ConfigError(msg)
    if out.exists() and any(p.name != ".parc-lock" for p in out.iterdir()) and not overwrite:
        msg = f"{out}: already exists and is not empty (pass --overwrite to replace its sequences)"
        raise SinkError(msg)
    n = 0
    png = [cv2.IMWRITE_PNG_COMPRESSION, int(png_compression)]
    try:
        out.mkdir(parents=True, exist_ok=True)
        with (out / "sequences.jsonl").open("w", encoding="utf-8") as index:
            for seq in src.sequences:
                d = out / f"seq_{seq.index:03d}"
                for sub in ("color", "depth", "gt"):
                    (d / sub).mkdir(parents=True, exist_ok=True)
                k = src.intrinsics
                (d / "intrinsics.json").write_text(
                    json.dumps(
                        {
                            "width": k.width,
                            "height": k.height,
                            "fx": k.fx,
                            "fy": k.fy,
                            "cx": k.cx,
                            "cy": k.cy,
                            "depth_scale": 0.001,
                        }
                    )
                    + "\n"
                )
                rec = _seq_record(src, seq)
                (d / "sequence.json").write_text(json.dumps(rec, indent=1) + "\n")
                index.write(json.dumps({**rec, "folder": d.name}) + "\n")
                with (d / "timestamps.txt").open("w") as ts:
                    for f in src.frames(seq):
                        i = f.meta["ground_truth"]["frame"]
                        name = f"{i:06d}"
                        if not cv2.imwrite(str(d / "color" / f"{name}.png"), f.color, png):
                            msg = f"{d / 'color' / name}.png: OpenCV could not write the image"
                            raise SinkError(msg)
                        if not cv2.imwrite(str(d / "depth" / f"{name}.png"), f.depth, png):
                            msg = f"{d / 'depth' / name}.png: OpenCV could not write the image"
                            raise SinkError(msg)
                        (d / "gt" / f"{name}.json").write_text(json.dumps(f.meta["ground_truth"]) + "\n")
                        ts.write(f"{i} {f.timestamp_ns / 1e9:.6f}\n")
                        n += 1
                        if progress is not None:
                            progress(n)
    except OSError as err:
        msg = f"{out}: cannot write the simulated sequences ({err.strerror or err})"
        raise SinkError(msg) from err
    return n


def _run(args: argparse.Namespace) -> int:
    from parc.runtime import lock_outputs

    kind = args.format or ("bag" if args.out.suffix.lower() in BAG_SUFFIXES else "folder")
    target = {"folders": [args.out]} if kind == "folder" or not args.out.suffix else {"files": [args.out]}
    with lock_outputs(**target, force=args.force):
        return _write(args, kind)


def _write(args: argparse.Namespace, kind: str) -> int:
    from parc.sources.sim import SimSource

    if args.n < 1:
        msg = f"parc sim -n: expected at least 1 execution, found {args.n}"
        raise ConfigError(msg)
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
    total = src.length or 0
    tty = sys.stderr.isatty()
    step = max(1, total // (20 if tty else 4))

    def progress(i: int) -> None:
        if i % step == 0 or i == total:
            end = "\r" if tty and i < total else "\n"
            print(f"parc sim: {i}/{total} frames", end=end, file=sys.stderr, flush=True)

    if kind == "bag":
        try:
            from parc.sources.bag import write_bag
        except ImportError as err:
            msg = "parc sim --out *.mcap/.db3/.bag needs the ROS bag writer (parc.sources.bag, extra 'ros')"
            raise SinkError(msg) from err

        def frames() -> Any:
            for i, f in enumerate(src, start=1):
                progress(i)
                yield f

        n = write_bag(args.out, frames(), overwrite=args.overwrite)
        side = (
            args.out.with_name(args.out.name + ".sequences.jsonl") if args.out.suffix else args.out / "sequences.jsonl"
        )
        with side.open("w", encoding="utf-8") as fh:
            for seq in src.sequences:
                fh.write(json.dumps(_seq_record(src, seq)) + "\n")
        from parc.sources.sim.recording import write_sidecar

        write_sidecar(  # beside the bag: what `parc run --detector marker` needs (its colours)
            args.out,
            library=src.library.name if src.library is not None else args.library,
            detector_settings=src.detector_settings(),
            sequences=str(side.name),
            goals=[s.goal for s in src.sequences],
        )
    else:
        n = write_folders(
            src, args.out, overwrite=args.overwrite, progress=progress, png_compression=args.png_compression
        )
        side = args.out / "sequences.jsonl"
    # a configuration to run PARC on what was written (marker colours of the simulator)
    from parc.config import DetectorConfig, PipelineConfig, save_config

    lib_name = src.library.name if src.library is not None else args.library
    # relative to the configuration file; "." is the folder itself: every execution with its true goal
    first = Path(args.out.name) if kind == "bag" else Path()
    cfg_path = (
        args.out.with_name(args.out.name + ".pipeline.yaml")
        if kind == "bag" and args.out.suffix
        else (args.out / "pipeline.yaml")
    )
    save_config(
        PipelineConfig(
            library=lib_name if lib_name else args.library,
            source=str(first),
            detector=DetectorConfig("marker", {"palette": "sim"}),
        ),
        cfg_path,
    )
    goals = ", ".join(s.goal for s in src.sequences)
    print(f"parc sim: wrote {n} frames of {len(src.sequences)} execution(s) ({goals}) to {args.out}; plans in {side}")
    print(f"parc sim: run PARC on it with: parc run --config {cfg_path}")
    return 0
