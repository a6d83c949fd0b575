"""``parc eval LIB TRACES``: score recognizers and data-driven baselines on labelled traces (docs/evaluation.md)."""

from __future__ import annotations

import argparse
import sys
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
)
from parc.cli._shared import LIB_HELP, TRACES_HELP
from parc.errors import ConfigError

__all__ = ["register"]


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "eval",
        help="score recognizers (and data-driven baselines) on labelled traces",
        description="Score goal recognition on labelled traces: top-1 after 25/50/75/100 %% of each trace, ranked "
        "first at least once, mean log P(true goal), next-action hit rates, confusion matrix, time per "
        "observation; beside a per-goal Markov chain and a naive Bayes baseline trained on --train. Writes "
        "summary.csv, summary.md, results.json, confusion_*.csv and summary.png into --out. See docs/evaluation.md.",
    )
    p.add_argument("lib", metavar="LIB", help=LIB_HELP)
    p.add_argument("traces", metavar="TRACES", type=Path, help=TRACES_HELP)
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
    p.set_defaults(func=_run)


def _is_segments(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return b'"segments"' in fh.readline()
    except OSError:
        return False


def _run(args: argparse.Namespace) -> int:
    from parc.corpus import load_library
    from parc.evaluation.report import console_table, to_json, write_report
    from parc.evaluation.scoring import evaluate
    from parc.evaluation.traces import load_traces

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
    traces = load_traces(args.traces, library=lib)
    train = None if args.train is None else load_traces(args.train, library=lib)
    ev = evaluate(
        lib,
        traces,
        args.recognizer or ["auto"],
        train=train,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress and sys.stderr.isatty(),
        smoothing=args.smoothing,
    )
    files = write_report(ev, out, plots=not args.no_plots)
    if args.json:
        print_json(to_json(ev))
    else:
        print(console_table(ev))
    for note in ev.notes:
        message(f"note: {note}")
    print(f"parc eval: wrote {len(files)} files to {out}", file=sys.stderr)
    return 0
