"""``parc demo``: the whole paper on simulated video, with no files, camera or download.

A few simulated executions of the ``teadomain`` library (one per goal in turn: tea, chocolate, coffee) go
through the whole pipeline with the marker detector; a live terminal view shows the current activity, the
goal probability bars, the next predicted actions and the frame rate. Written to ``--out`` (default
``parc-out/demo``): ``annotated.mp4`` (boxes, kept depth cells, hand–object affordance, goal bars),
``events.jsonl`` (every observation and belief), ``summary.json`` and ``pipeline.yaml`` (the configuration,
runnable with ``parc run --config``). Ends with a summary: recognised vs true goal per execution, per-stage
timings, frames per second.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from parc.cli._args import (
    add_json,
    add_out,
    add_overwrite,
    print_json,
    probability,
    refuse_existing,
    seed_number,
    whole_number,
)
from parc.defaults import PARTICLES
from parc.demo import DemoRun

__all__ = ["print_summary", "register", "run_demo"]

DEFAULT_OUT = Path("parc-out/demo")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "demo",
        help="run the whole system on simulated video (no files, camera or download needed)",
        description="Simulated executions of a plan library (default teadomain: tea, chocolate, coffee) through the "
        "whole pipeline with the marker detector; writes an annotated video, a JSON-lines event log and a summary.",
    )
    p.add_argument("--headless", action="store_true", help="no live terminal view")
    add_out(p, f"output folder (default {DEFAULT_OUT}, replaced on each run)", metavar="DIR")
    add_overwrite(p)
    add_json(p, "print the summary as JSON on standard output")
    p.add_argument("--seed", type=seed_number, default=0, help="seed of the simulation and the recognizer (default 0)")
    p.add_argument("--library", default="teadomain", help="plan library (default teadomain)")
    p.add_argument(
        "-n", "--executions", type=whole_number(1), default=3, metavar="N", help="executions to simulate (default 3)"
    )
    p.add_argument(
        "--egomotion", type=probability, default=0.0, metavar="SHARE", help="share filmed by a moving camera"
    )
    p.add_argument("--no-video", action="store_true", help="do not write the annotated video (faster)")
    p.add_argument(
        "--particles", type=whole_number(1), default=PARTICLES, metavar="N", help=f"particles (default {PARTICLES})"
    )
    p.add_argument("--force", action="store_true", help="write into --out even if another PARC run writes there")
    p.set_defaults(func=_cmd)


def run_demo(
    *,
    out: Path,
    library: str = "teadomain",
    n: int = 3,
    seed: int = 0,
    headless: bool = True,
    video: bool = True,
    egomotion: float = 0.0,
    particles: int = PARTICLES,
    stream: Any = None,
) -> dict[str, Any]:
    """Run the demo (:class:`parc.demo.DemoRun`) with the live view; returns the summary (``out/summary.json``).

    The live view and the messages go to ``stream`` (default stderr: they are for the person watching).
    """
    from parc.sinks.terminal import LiveView

    demo = DemoRun(out=out, library=library, n=n, seed=seed, video=video, egomotion=egomotion, particles=particles)
    stream = stream or sys.stderr
    view = LiveView(live=not headless and stream.isatty(), progress=False, total=demo.length, stream=stream)
    if not view.live:
        goals = ", ".join(s.goal for s in demo.source.sequences)
        print(f"parc demo: {n} simulated execution(s) of {library!r} ({goals}), {demo.length} frames …", file=stream)
    last = None
    results = demo.results()
    try:
        for r in results:
            label = demo.sequence_label(r)
            if label is not None:
                view.sequence_label = label
            view.update(r)
            last = r
    finally:
        results.close()
        view.finish(last)
    return demo.summary()


def print_summary(summary: dict[str, Any], stream: Any = None) -> None:
    """The demo's results, for people (stdout by default; ``--json`` prints the summary itself)."""
    stream = stream or sys.stdout

    def p(text: str = "") -> None:
        print(text, file=stream)

    p()
    p(
        f"PARC demo — {len(summary['executions'])} simulated executions of {summary['library']!r} (seed {summary['seed']})"
    )
    for r in summary["executions"]:
        mark = "✓" if r["correct"] else "✗"
        p(
            f"  {mark} execution {r['execution']} ({r['subject']}): true goal {r['true_goal']:<14} "
            f"recognised {r['recognised_goal']} (P={r['probability']})"
        )
        p(f"      performed: {', '.join(r['true_actions'])}")
        p(f"      observed:  {', '.join(r['observed_actions']) or '-'}")
    acc = summary["accuracy"]
    p(f"  goal accuracy: {acc:.0%}")
    ms = summary["mean_ms"]
    stage = ", ".join(f"{k} {v:.2f}" for k, v in ms.items() if k not in ("total",))
    p(f"  mean ms per frame: {stage}")
    p(
        f"  {summary['frames']} frames in {summary['wall_s']} s: {summary['wall_fps']} fps end to end "
        f"(simulator, pipeline and writers), pipeline alone {1000.0 / max(ms.get('total', 0) - ms.get('sinks', 0), 1e-9):.0f} fps"
    )
    files = summary["files"]
    for k in ("video", "events", "config"):
        if files.get(k):
            p(f"  {k:<7} {files[k]}")
    p("  rerun with: parc run --config " + str(files["config"]) + " --overwrite")


def _cmd(args: argparse.Namespace) -> int:
    from parc.runtime import exit_code, lock_outputs, stop_signals

    out = args.out if args.out is not None else DEFAULT_OUT
    try:
        with lock_outputs(folders=[out], force=args.force), stop_signals():
            if args.out is not None:  # a folder the user named is not replaced without --overwrite
                refuse_existing(args.out, args.overwrite)
            summary = run_demo(
                out=out,
                library=args.library,
                n=args.executions,
                seed=args.seed,
                headless=args.headless,
                video=not args.no_video,
                egomotion=args.egomotion,
                particles=args.particles,
            )
    except KeyboardInterrupt as err:
        print(f"parc demo: interrupted ({str(err) or 'SIGINT'}); outputs flushed and closed in {out}", file=sys.stderr)
        return exit_code(err)
    if args.json:
        print_json(summary)
    else:
        print_summary(summary)
    return 0
