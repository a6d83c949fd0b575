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
import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

__all__ = ["print_summary", "register", "run_demo"]


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "demo",
        help="run the whole system on simulated video (no files, camera or download needed)",
        description="Simulated executions of a plan library (default teadomain: tea, chocolate, coffee) through the "
        "whole pipeline with the marker detector; writes an annotated video, a JSON-lines event log and a summary.",
    )
    p.add_argument("--headless", action="store_true", help="no live terminal view")
    p.add_argument("--out", type=Path, default=Path("parc-out/demo"), help="output folder (default parc-out/demo)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulation and the recognizer (default 0)")
    p.add_argument("--library", default="teadomain", help="plan library (default teadomain)")
    p.add_argument("-n", "--executions", type=int, default=3, metavar="N", help="executions to simulate (default 3)")
    p.add_argument("--egomotion", type=float, default=0.0, metavar="SHARE", help="share filmed by a moving camera")
    p.add_argument("--no-video", action="store_true", help="do not write the annotated video (faster)")
    p.add_argument("--particles", type=int, default=1000, metavar="N", help="particles (default 1000)")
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
    particles: int = 1000,
    stream: Any = None,
) -> dict[str, Any]:
    """Run the demo; returns the summary (also written to ``out/summary.json``)."""
    import warnings

    from parc.config import PipelineConfig, RecognizerConfig, SinkConfig, save_config
    from parc.errors import ConfigError
    from parc.pipeline import Pipeline
    from parc.plan.io import load_library
    from parc.sinks.terminal import LiveView
    from parc.sources.sim import SimSource

    if n < 1:
        msg = f"parc demo -n: expected at least 1 execution, found {n}"
        raise ConfigError(msg)
    stream = stream or sys.stdout
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. distractor terminals reported as unreachable
        lib = load_library(library)
    src = SimSource(lib, n, seed=seed, egomotion=egomotion, cycle_goals=True)
    out.mkdir(parents=True, exist_ok=True)
    sinks = [SinkConfig("jsonl", str(out / "events.jsonl"), {"truncate": True})]
    if video:
        sinks.append(SinkConfig("video", str(out / "annotated.mp4"), {}))
    cfg = PipelineConfig(
        library=library,
        source=f"sim://{library}?n={n}&seed={seed}&cycle_goals=true" + (f"&egomotion={egomotion}" if egomotion else ""),
        recognizer=RecognizerConfig("particle", seed, {"n_particles": particles}),
        sinks=tuple(sinks),
    )
    pipe = Pipeline.from_config(cfg, library=lib, source=src)
    # the configuration as a user would rerun it (marker colours of the simulator made explicit)
    save_config(replace(cfg, detector=replace(cfg.detector, settings=src.detector_settings())), out / "pipeline.yaml")
    view = LiveView(live=not headless and stream.isatty(), progress=False, total=src.length, stream=stream)
    if not view.live:
        goals = ", ".join(s.goal for s in src.sequences)
        print(f"parc demo: {n} simulated execution(s) of {library!r} ({goals}), {src.length} frames …", file=stream)
    t0 = time.perf_counter()
    last = None
    seq_label = ""
    try:
        for r in pipe.run(src):
            if r.frame.meta.get("sequence_start"):
                k = int(r.frame.meta["sequence"])
                seq_label = f"execution {k + 1}/{n} ({src.sequences[k].goal}, {src.sequences[k].subject.name})"
                view.sequence_label = seq_label
            view.update(r)
            last = r
    finally:
        view.finish(last)
        pipe.close()
    wall = time.perf_counter() - t0
    st = pipe.stats
    rows: list[dict[str, Any]] = []
    for seq, summ in zip(src.sequences, pipe.sequences, strict=False):
        b = summ.belief
        rows.append(
            {
                "execution": seq.index + 1,
                "subject": seq.subject.name,
                "true_goal": seq.goal,
                "recognised_goal": summ.recognized_goal,
                "probability": round(b.probability(summ.recognized_goal), 3)
                if b is not None and summ.recognized_goal
                else None,
                "correct": bool(summ.correct),
                "true_actions": list(seq.plan),
                "observed_actions": [o.symbol for o in summ.observations],
                "frames": seq.n_frames,
            }
        )
    summary: dict[str, Any] = {
        "library": library,
        "seed": seed,
        "executions": rows,
        "accuracy": sum(r["correct"] for r in rows) / max(len(rows), 1),
        "frames": st.frames,
        "wall_s": round(wall, 2),
        "wall_fps": round(st.frames / max(wall, 1e-9), 1),
        "pipeline_fps": round(st.fps, 1),
        "mean_ms": {k: round(v, 3) for k, v in st.mean_ms().items()},
        "files": {
            "video": str(out / "annotated.mp4") if video else None,
            "events": str(out / "events.jsonl"),
            "config": str(out / "pipeline.yaml"),
        },
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary


def print_summary(summary: dict[str, Any], stream: Any = None) -> None:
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
    p("  rerun with: parc run --config " + str(files["config"]))


def _cmd(args: argparse.Namespace) -> int:
    from parc.runtime import exit_code, lock_outputs, stop_signals

    try:
        with lock_outputs(folders=[args.out], force=args.force), stop_signals():
            summary = run_demo(
                out=args.out,
                library=args.library,
                n=args.executions,
                seed=args.seed,
                headless=args.headless,
                video=not args.no_video,
                egomotion=args.egomotion,
                particles=args.particles,
            )
    except KeyboardInterrupt as err:
        print(
            f"parc demo: interrupted ({str(err) or 'SIGINT'}); outputs flushed and closed in {args.out}",
            file=sys.stderr,
        )
        return exit_code(err)
    print_summary(summary)
    return 0
