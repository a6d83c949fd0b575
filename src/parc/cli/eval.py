"""``parc eval LIB TRACES``: score recognizers and data-driven baselines on labelled traces; ``parc eval --videos
LABELS``: run the real-camera pipeline on labelled videos and score its holds (docs/evaluation.md)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from parc.cli._args import (
    add_json,
    add_out,
    add_overwrite,
    message,
    positive_float,
    print_json,
    refuse_existing,
    seed_number,
    whole_number,
    with_folder_lock,
)
from parc.cli._shared import LIB_HELP, TRACES_HELP
from parc.defaults import RECOGNIZER
from parc.errors import ConfigError

__all__ = ["register"]


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "eval",
        help="score recognizers (and data-driven baselines) on labelled traces",
        description="Score goal recognition on labelled traces: top-1 after 25/50/75/100 %% of each trace, ranked "
        "first at least once, mean log P(true goal), next-action hit rates, confusion matrix, time per "
        "observation; beside a per-goal Markov chain and a naive Bayes baseline trained on --train. Writes "
        "summary.csv, summary.md, results.json, confusion_*.csv and summary.png into --out, and per_trace.csv (every "
        "trace's scores, written as they come: the traces are streamed, in memory that does not grow with their "
        "number). See docs/evaluation.md.",
    )
    p.add_argument("lib", metavar="LIB", nargs="?", help=LIB_HELP)
    p.add_argument("traces", metavar="TRACES", nargs="?", type=Path, help=TRACES_HELP)
    p.add_argument(
        "--recognizer",
        action="append",
        metavar="SPEC",
        help="recognizer to score, repeatable: auto, exact, pf:N[:proposal[:resampling]], module.path:factory, "
        "options as :key=value (default: auto — exact when the state space is small, the particle filter otherwise)",
    )
    p.add_argument("--train", type=Path, metavar="TRACES", help="labelled traces to train the baselines on")
    p.add_argument(
        "--smoothing",
        type=positive_float("smoothing constant"),
        default=1.0,
        metavar="K",
        help="add-k smoothing of the baselines (default 1)",
    )
    add_out(p, "output folder (default parc-out/eval, replaced on each run)", metavar="DIR")
    add_overwrite(p)
    add_json(p, "print the results as JSON instead of a table")
    p.add_argument("--seed", type=seed_number, default=0, help="seed of the particle filters (default 0)")
    p.add_argument(
        "--workers",
        type=whole_number(1),
        metavar="N",
        help="worker processes (default: one per CPU; 1 runs in this process)",
    )
    p.add_argument("--scheduler", metavar="ADDR", help="run on an existing Dask cluster (e.g. tcp://host:8786)")
    p.add_argument("--no-plots", action="store_true", help="CSV, Markdown and JSON only")
    p.add_argument(
        "--persons",
        default="",
        metavar="P1,P2",
        help="timed TRACES given as a segments file: only these persons (and --train without them)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar (shown only on a terminal)")
    _add_video_options(p)
    p.set_defaults(func=with_folder_lock(_run, _out_folder))


def _out_folder(args: argparse.Namespace) -> Path:
    """The folder this evaluation writes (locked while it runs: two evaluations never write one report)."""
    if args.out is not None:
        return Path(args.out)
    return Path("parc-out") / ("eval-videos" if args.videos is not None else "eval")


def _is_segments(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return b'"segments"' in fh.readline()
    except OSError:
        return False


def _run(args: argparse.Namespace) -> int:
    if args.videos is not None:
        return _run_videos(args)
    if args.lib is None or args.traces is None:
        msg = "parc eval: give LIB TRACES (labelled traces) or --videos LABELS (labelled videos)"
        raise ConfigError(msg)
    video_only = [
        f"--{k.replace('_', '-')}"
        for k in ("config", "library", "detector", "map_file", "particles", "max_seconds")
        if getattr(args, k) is not None
    ] + [f"--{k.replace('_', '-')}" for k in ("detector_setting", "map") if getattr(args, k)]
    if video_only:
        msg = f"parc eval: {', '.join(video_only)} apply to labelled videos only (--videos LABELS)"
        raise ConfigError(msg)
    from parc.corpus import load_library
    from parc.evaluation.report import console_table, to_json, write_report
    from parc.evaluation.scoring import PER_TRACE_FILE, evaluate
    from parc.evaluation.traces import iter_traces, load_traces

    if args.scheduler and args.workers:
        msg = "--workers and --scheduler: give one (the Dask cluster has its own workers)"
        raise ConfigError(msg)
    out = args.out if args.out is not None else Path("parc-out") / "eval"
    if args.out is not None:
        refuse_existing(out, args.overwrite, what="output")
    lib = load_library(args.lib)
    from parc.cli.recognize_concurrent import is_timed

    if is_timed(args.traces) or _is_segments(args.traces):
        from parc.cli.eval_timed import run_timed_eval

        return run_timed_eval(args, lib, out)
    train = None if args.train is None else load_traces(args.train, library=lib)
    progress = not args.no_progress and sys.stderr.isatty()
    # the traces are streamed (read as they are scored); a first pass reads them through, so that a format error
    # anywhere stops the run before any work, and counts them for the bar (memory flat: nothing is kept)
    total = sum(1 for _ in iter_traces(args.traces, library=lib))
    ev = evaluate(
        lib,
        iter_traces(args.traces, library=lib),
        args.recognizer or [RECOGNIZER],
        train=train,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=progress,
        smoothing=args.smoothing,
        per_trace=out / PER_TRACE_FILE,
        total=total,
    )
    files = [out / PER_TRACE_FILE, *_show(args, ev, out, write_report, to_json, console_table)]
    print(f"parc eval: wrote {len(files)} files to {out}", file=sys.stderr)
    return 0


# -- parc eval --videos LABELS ------------------------------------------------------------------------
def _add_video_options(p: Any) -> None:
    g = p.add_argument_group(
        "labelled videos",
        "parc eval --videos LABELS runs the real-camera pipeline (the defaults of parc run; --library, --detector, "
        "--map as there) on every labelled video and writes videos.csv, holds.csv, confusion.csv, results.json, "
        "summary.md and timeline_<video>.png into --out (default parc-out/eval-videos). The other options that "
        "apply: --recognizer (one), --seed, --workers (default 1), --scheduler, --json, --no-plots, --no-progress.",
    )
    g.add_argument("--videos", type=Path, metavar="LABELS", help="label file of the videos (JSON, YAML or CSV)")
    g.add_argument("--config", type=Path, metavar="FILE", help="pipeline configuration (YAML), as for parc run")
    g.add_argument(
        "--library", metavar="LIB", help="plan library (default: the label file's 'library', else kitchen-coco)"
    )
    g.add_argument("--detector", metavar="NAME", help="detector, as for parc run (default auto)")
    g.add_argument(
        "--detector-setting", action="append", default=[], metavar="KEY=VALUE", help="a detector setting (repeatable)"
    )
    g.add_argument("--map", action="append", default=[], metavar="CLASS=ACTION", help="class → action (repeatable)")
    g.add_argument("--map-file", metavar="FILE|NAME", help="class → action mapping file or shipped name")
    g.add_argument("--particles", type=whole_number(1, 10_000_000), metavar="N", help="particles of the filter")
    g.add_argument(
        "--max-seconds",
        type=positive_float("seconds"),
        metavar="S",
        help="evaluate only the first S seconds of each video (labels cut there)",
    )


def _run_videos(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from parc.cli._args import setting_items
    from parc.config import PipelineConfig, load_config
    from parc.corpus import load_library
    from parc.evaluation.video_labels import load_video_labels
    from parc.evaluation.video_report import console_table, to_json, write_report
    from parc.launch import override_config
    from parc.video_eval import DEFAULT_LIBRARY, evaluate_videos

    if args.traces is not None:
        msg = f"parc eval --videos: a trace file ({args.traces}) and --videos: give one"
        raise ConfigError(msg)
    if args.train is not None or args.smoothing != 1.0:
        msg = "parc eval --videos: --train and --smoothing apply to labelled traces (the baselines), not to videos"
        raise ConfigError(msg)
    if args.lib and args.library and args.lib != args.library:
        msg = f"parc eval --videos: two libraries ({args.lib!r} and --library {args.library!r}): give one"
        raise ConfigError(msg)
    if args.scheduler and args.workers:
        msg = "--workers and --scheduler: give one (the Dask cluster has its own workers)"
        raise ConfigError(msg)
    if args.recognizer and len(args.recognizer) > 1:
        msg = f"parc eval --videos: one --recognizer (the pipeline's), found {len(args.recognizer)}"
        raise ConfigError(msg)
    out = args.out if args.out is not None else Path("parc-out") / "eval-videos"
    if args.out is not None:
        refuse_existing(out, args.overwrite, what="output")
    labels = load_video_labels(args.videos)  # format errors first, before any library or model is loaded
    cfg = override_config(
        load_config(args.config) if args.config else PipelineConfig(),
        library=args.lib or args.library,
        detector=args.detector,
        detector_settings=setting_items(args.detector_setting, "--detector-setting"),
        map_file=args.map_file,
        map_items=args.map,
        recognizer=args.recognizer[0] if args.recognizer else None,
        particles=args.particles,
        seed=args.seed,
    )
    if not cfg.library:  # neither the options nor the configuration name one: the label file's, else the default
        cfg = replace(cfg, library=labels.library or DEFAULT_LIBRARY)
    lib = load_library(cfg.library or DEFAULT_LIBRARY)
    labels = load_video_labels(args.videos, library=lib)  # goals and symbols against the library
    rep = evaluate_videos(
        labels,
        cfg,
        library=lib,
        workers=args.workers or (None if args.scheduler else 1),
        scheduler=args.scheduler,
        progress=not args.no_progress and sys.stderr.isatty(),
        max_seconds=args.max_seconds,
    )
    files = _show(args, rep, out, write_report, to_json, console_table)
    failed = [r for r in rep.results if r.error]
    print(f"parc eval: wrote {len(files)} files to {out}", file=sys.stderr)
    if rep.info.get("interrupted"):
        return 130
    if failed:
        shown = "; ".join(f"{r.label.name}: {r.error}" for r in failed[:3])
        msg = f"{len(failed)} of {len(rep.results)} video(s) could not be evaluated (the others are in {out}): {shown}"
        raise ConfigError(msg)
    return 0


def _show(
    args: argparse.Namespace,
    report: Any,
    out: Path,
    write: Callable[..., list[Path]],
    to_json: Callable[[Any], Any],
    table: Callable[[Any], str],
) -> list[Path]:
    """Write ``report``'s files into ``out``, print it (``--json`` or the table) and its notes: the same for the
    trace and the video evaluation, each with its own report module's functions."""
    files = write(report, out, plots=not args.no_plots)
    if args.json:
        print_json(to_json(report))
    else:
        print(table(report))
    for note in report.notes:
        message(f"note: {note}")
    return files
