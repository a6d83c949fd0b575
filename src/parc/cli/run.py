"""``parc run``: the whole system on any source (camera, recording, folder, video, simulator).

``parc run --config FILE`` or ``parc run --source URI --library LIB --detector NAME [--sink SPEC ...]``.
On a terminal it shows a live view (current activity, goal probability bars, next actions, fps); otherwise it
prints progress for recordings. It processes everything readable of a bad recording and reports what was
skipped. The live view is :class:`parc.sinks.terminal.LiveView` (shared with ``parc demo``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from parc.cli._args import message, refuse_existing, seed_number, setting_items, whole_number
from parc.errors import ConfigError, ParcError
from parc.sinks.terminal import LiveView

if TYPE_CHECKING:
    from parc.config import PipelineConfig

__all__ = ["LiveView", "register"]


def _stage_line(mean_ms: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.2f}" for k, v in mean_ms.items())


def _warn(messages: list[str], already: set[str]) -> set[str]:
    """Print the pipeline's warnings not printed yet on stderr; returns every one printed so far."""
    for w in messages:
        if w not in already:
            print(f"parc: warning: {w}", file=sys.stderr, flush=True)
    return already | set(messages)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "run",
        help="run PARC on a camera, recording, folder, video or the simulator",
        description="Run the whole pipeline (detector → depth → affordances → activities → goal recognition) "
        "on a source. Give --config FILE, or --source/--library/--detector. See docs/pipeline.md.",
    )
    p.add_argument("--config", type=Path, metavar="FILE", help="pipeline configuration (YAML)")
    p.add_argument("--source", metavar="URI", help="realsense://, a .bag/.db3/.mcap, a folder, a video, sim://LIB")
    p.add_argument(
        "--library", metavar="LIB", help="plan library (example name or file); required unless the source is sim:LIB"
    )
    p.add_argument(
        "--detector",
        metavar="NAME",
        help="detector: auto (default: chosen from the source and the library, docs/pipeline.md), marker, darknet, "
        "onnx, darknet+mediapipe",
    )
    p.add_argument(
        "--detector-setting",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a detector setting (repeatable; values parsed as YAML), e.g. --detector-setting cfg=model.cfg",
    )
    p.add_argument(
        "--map",
        action="append",
        default=[],
        metavar="CLASS=ACTION",
        help="map a detector class to a library action (repeatable), added to the chosen mapping (coco-kitchen for "
        "a COCO detector), e.g. --map 'cup=Hold(mug)'",
    )
    p.add_argument(
        "--map-file",
        metavar="FILE|NAME",
        help="class → action mapping: a YAML file, a file of 'class = action' lines, or a shipped mapping "
        "(coco-kitchen); --map items are added on top",
    )
    p.add_argument(
        "--recognizer",
        metavar="SPEC",
        help="goal recognizer: auto (the default: exact when the library is small enough, else the particle "
        "filter), exact, or pf:N[:proposal[:resampling]] (docs/recognition.md)",
    )
    p.add_argument(
        "--particles", type=whole_number(1, 10_000_000), metavar="N", help="particles of the particle filter"
    )
    p.add_argument("--seed", type=seed_number, help="recognizer seed")
    p.add_argument(
        "-o",
        "--out",
        "--sink",
        dest="sink",
        action="append",
        default=[],
        metavar="SPEC",
        help="an output (repeatable): events.jsonl, out.mp4, rerun:out.rrd, ros2, …",
    )
    p.add_argument("--max-frames", type=whole_number(1), metavar="N", help="stop after N frames")
    p.add_argument(
        "--save-config",
        type=Path,
        metavar="FILE",
        help="write the resolved configuration (the detector and mapping chosen, explicit) and exit",
    )
    p.add_argument("--overwrite", action="store_true", help="replace outputs (and a --save-config file) that exist")
    p.add_argument("--no-live", action="store_true", help="no live view even on a terminal")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the event records on stdout (header, observation, belief, end: docs/schema/events.schema.json)",
    )
    p.add_argument("--force", action="store_true", help="write the outputs even if another PARC run writes them")
    p.set_defaults(func=_run)


def effective_config(args: argparse.Namespace) -> PipelineConfig:
    """The configuration ``parc run``'s arguments describe (:func:`parc.launch.override_config`)."""
    from parc.config import PipelineConfig, load_config
    from parc.launch import override_config

    return override_config(
        load_config(args.config) if args.config else PipelineConfig(),
        source=args.source,
        library=args.library,
        detector=args.detector,
        detector_settings=setting_items(args.detector_setting, "--detector-setting"),
        map_file=args.map_file,
        map_items=args.map,
        recognizer=args.recognizer,
        particles=args.particles,
        seed=args.seed,
    )


def _run(args: argparse.Namespace) -> int:
    """Handle SIGTERM/SIGHUP like Ctrl-C around :func:`_run_pipeline` (the output locks are taken by
    :func:`parc.launch.open_run`, once the inputs are checked)."""
    from parc.runtime import exit_code, stop_signals

    try:
        with stop_signals():
            return _run_pipeline(args)
    except KeyboardInterrupt as err:
        print(f"parc: interrupted ({str(err) or 'SIGINT'})", file=sys.stderr)
        return exit_code(err)


def _run_pipeline(args: argparse.Namespace) -> int:
    from parc.config import save_config
    from parc.launch import open_run, plan_run

    if not args.config and not args.source:
        msg = "parc run: give --config FILE or --source URI (e.g. --source sim://teadomain --library teadomain)"
        raise ConfigError(msg)
    cfg = effective_config(args)
    if args.save_config:
        plan = plan_run(cfg, config_file=args.config, outputs=args.sink)
        message(f"chose {plan.reason}")
        refuse_existing(args.save_config, args.overwrite)
        save_config(plan.config, args.save_config)
        message(f"wrote {args.save_config}")
        return 0
    plan = plan_run(cfg, config_file=args.config, outputs=args.sink, open=True)
    message(f"chose {plan.reason}")
    cfg = plan.config
    with open_run(
        plan, overwrite=args.overwrite, force=args.force, json_stream=sys.stdout if args.json else None
    ) as run:
        return _loop(args, run.source, run.frames, run.pipeline, cfg)


def _loop(args: argparse.Namespace, source: Any, frames: Any, pipe: Any, cfg: Any) -> int:
    warned = _warn(pipe.warnings, set())
    view = LiveView(  # for the person watching: on stderr, and only on a terminal (docs/cli.md)
        live=False if args.no_live else None,
        progress=sys.stderr.isatty(),
        total=source.length,
        stream=sys.stderr,
    )
    pipe.sinks.append(view)  # the live view is a sink like the outputs (--json's printer is one: parc.launch)
    t0 = time.perf_counter()
    interrupted = False
    close_error: ParcError | None = None
    try:
        for _ in pipe.run(frames, max_frames=args.max_frames):
            pass
    except KeyboardInterrupt:
        interrupted = True
    finally:
        try:
            pipe.close()
        except ParcError as err:  # an output that could not be finished (a full disk): exit 2 after the summary
            close_error = err
    wall = time.perf_counter() - t0
    st = pipe.stats
    out = sys.stderr if args.json else sys.stdout
    print(
        f"parc: {st.frames} frames in {wall:.1f} s ({st.frames / max(wall, 1e-9):.1f} fps wall, pipeline {st.fps:.1f} fps); "
        f"{st.observations} activities observed",
        file=out,
    )
    print(f"parc: mean ms per stage: {_stage_line(st.mean_ms())}", file=out)
    for seq in pipe.sequences:
        if seq.belief is not None:
            top = seq.belief.ranking()[0]
            truth = f" (true goal {seq.true_goal}: {'correct' if seq.correct else 'wrong'})" if seq.true_goal else ""
            label = f"sequence {seq.sequence}: " if seq.sequence is not None else ""
            print(
                f"parc: {label}recognised {top[0]} (P={top[1]:.2f}) after {len(seq.observations)} activities{truth}",
                file=out,
            )
    _warn(pipe.warnings, warned)
    from parc.pacing import declared_fps

    slow = pipe.rate_advice(declared_fps(source))  # below the camera rate: the slowest stage, the setting that cuts it
    if slow is not None:
        print(f"parc: warning: {slow.message()}", file=sys.stderr)
    skipped = list(getattr(source, "skipped", []) or [])
    if skipped:
        print(f"parc: warning: skipped {len(skipped)} unreadable item(s) of {cfg.source}:", file=sys.stderr)
        for s in skipped[:20]:
            print(f"  {s}", file=sys.stderr)
        if len(skipped) > 20:
            print(f"  … and {len(skipped) - 20} more", file=sys.stderr)
    if close_error is not None:
        if not interrupted:
            raise close_error
        print(f"parc: warning: {close_error}", file=sys.stderr)
    if interrupted:
        from parc.runtime import exit_code, stop_reason

        print(f"parc: interrupted ({stop_reason() or 'SIGINT'}); outputs flushed and closed", file=sys.stderr)
        return exit_code()
    return 0
