"""``parc eval --videos``: the real-camera pipeline on each labelled video, scored against its holds.

The one part that both runs the pipeline and scores it: :mod:`parc.evaluation` (labels, metrics, report)
must not import the pipeline (docs/architecture.md), and the pipeline must not import evaluation, so this
top-level module sits above both. Each video is one task on the shared executor
(:func:`parc.scoring.executor.open_executor`: in-process, a process pool or Dask), with the shared progress bar.

>>> from parc.config import PipelineConfig
>>> from parc.choices import resolve_defaults
>>> from parc.evaluation.video_labels import VideoLabel, HoldLabel
>>> v = VideoLabel("clip.mp4", Path("clip.mp4"), (HoldLabel(1.0, 3.0, "cup"), HoldLabel(4.5, 6.0, "bottle")))
>>> [(s.start_s, s.end_s, s.label) for s in true_segments(v, {"cup": "Hold(cup)"}, max_seconds=5.0)]
[(1.0, 3.0, 'cup'), (4.5, 5.0, 'bottle')]
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from parc.choices import resolve_defaults
from parc.config import PipelineConfig
from parc.errors import ConfigError, ParcError
from parc.evaluation.video_labels import VideoLabel, VideoLabelSet
from parc.evaluation.video_report import VideoReport, VideoResult
from parc.evaluation.video_scoring import Segment, observed_segment, score_video, total, true_segment
from parc.plan.library import PlanLibrary
from parc.recognition.belief import GoalBelief
from parc.scoring.executor import open_executor, run_tasks
from parc.scoring.progress import Progress

__all__ = ["DEFAULT_LIBRARY", "VideoRun", "evaluate_videos", "run_video", "true_segments"]

#: The library used when neither the command line nor the label file names one: PARC's kitchen over COCO
#: objects, with which ``parc run`` picks the real-camera defaults (COCO objects + hands, ``coco-kitchen``).
DEFAULT_LIBRARY = "kitchen-coco"


@dataclass
class VideoRun:
    """What the pipeline gave on one video (picklable; times in seconds from the first frame)."""

    name: str
    observed: list[tuple[float, float, str, float]] = field(default_factory=list)  # start, end, symbol, confidence
    belief: GoalBelief | None = None
    frames: int = 0
    duration_s: float = 0.0
    frame_s: float = 0.0
    mean_ms: dict[str, float] = field(default_factory=dict)
    aliases: dict[str, str] = field(default_factory=dict)  # labelled object → its symbol under the mapping
    warnings: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    error: str | None = None


def run_video(task: dict[str, Any]) -> list[VideoRun]:
    """Worker: the pipeline of ``task["config"]`` over the video ``task["path"]`` (at most ``max_seconds``)."""
    from parc.corpus import load_library
    from parc.pipeline import Pipeline
    from parc.sources.registry import create_source

    name, path, cfg = task["name"], Path(task["path"]), task["config"]
    max_s: float | None = task.get("max_seconds")
    run = VideoRun(name)
    t_wall = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lib = load_library(cfg.library)
        source = create_source(str(path))
        pipe = Pipeline.from_config(replace(cfg, source=str(path)), library=lib, source=source)
        mapping = getattr(pipe.activity, "mapping", None)
        if mapping is not None:
            for obj in task.get("objects", ()):
                sym = mapping.action_for(obj)
                if sym is not None:
                    run.aliases[obj] = sym
        t0: int | None = None
        last = 0
        enter = getattr(source, "__enter__", None)
        ctx: Any = enter() if enter is not None else source
        try:
            for frame in ctx:
                if t0 is None:
                    t0 = frame.timestamp_ns
                if max_s is not None and (frame.timestamp_ns - t0) / 1e9 >= max_s:
                    break
                last = frame.timestamp_ns
                r = pipe.update(frame)
                if r.activity is not None:
                    run.observed.append(_obs(r.activity, t0))
        finally:
            exit_ = getattr(ctx, "__exit__", None)
            if exit_ is not None:
                exit_(None, None, None)
        final = pipe.finish()
        if final is not None and final.activity is not None and t0 is not None:
            run.observed.append(_obs(final.activity, t0))
        n = pipe.stats.frames
        run.frames = n
        run.frame_s = (last - (t0 or 0)) / 1e9 / (n - 1) if n > 1 else 1 / 30
        run.duration_s = n * run.frame_s
        run.observed = [(s, e + run.frame_s, sym, c) for s, e, sym, c in run.observed]  # a frame lasts frame_s
        run.belief = pipe.belief
        run.mean_ms = pipe.stats.mean_ms()
        run.warnings = list(pipe.warnings) + list(getattr(source, "skipped", []) or [])
        pipe.close()
    except ParcError as err:
        run.error = str(err)
    except Exception as err:  # a failure on one video must not lose the others: reported with its type
        run.error = f"{type(err).__name__}: {err}"
    run.wall_s = time.perf_counter() - t_wall
    return [run]


def _frames(path: str) -> int:
    """The frames a video announces (1 when it does not say): the progress bar's weight of its task."""
    from parc.sources.registry import create_source

    try:
        src: Any = create_source(path)
        with src:
            n = src.length
    except ParcError:
        return 1
    return max(1, int(n or 1))


def _obs(o: Any, t0: int) -> tuple[float, float, str, float]:
    return ((o.t_start_ns - t0) / 1e9, (o.t_end_ns - t0) / 1e9, o.symbol, float(o.confidence))


def true_segments(v: VideoLabel, aliases: Mapping[str, str], *, max_seconds: float | None = None) -> list[Segment]:
    """The labelled holds of ``v`` as segments, cut at ``max_seconds`` (holds that start after are left out)."""
    out = []
    for h in v.holds:
        end = h.end_s if max_seconds is None else min(h.end_s, max_seconds)
        if end > h.start_s:
            out.append(true_segment(h.start_s, end, h.object, h.symbol, aliases))
    return out


def evaluate_videos(
    labels: VideoLabelSet,
    config: PipelineConfig,
    *,
    library: PlanLibrary | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    progress: bool = False,
    max_seconds: float | None = None,
) -> VideoReport:
    """Run ``config``'s pipeline (its library, detector, mapping, recognizer) on every labelled video and score
    it (:mod:`parc.evaluation.video_scoring`). The detector ``auto`` and the empty mapping are resolved here
    (:func:`parc.choices.resolve_defaults`, the rule ``parc run`` follows), so the workers and the report see the same
    choice. A video that cannot be read is reported in its result's ``error`` and left out of the total; the
    others are still scored."""
    from parc.corpus import load_library

    if library is None and not config.library:
        msg = "no plan library: give --library LIB (or 'library:' in the configuration file)"
        raise ConfigError(msg)
    lib = library if library is not None else load_library(str(config.library))
    config = resolve_defaults(config, lib)
    notes: list[str] = []
    if config.sinks:  # every video would write to the same outputs: the report is the output here
        notes.append(f"the configuration's {len(config.sinks)} sink(s) are not used by the video evaluation")
        config = replace(config, sinks=())
    tasks = [
        {
            "name": v.name,
            "path": str(v.path),
            "config": config,
            "max_seconds": max_seconds,
            "objects": sorted({h.object for h in v.holds if h.object is not None}),
        }
        for v in labels.videos
    ]
    sizes = [_frames(str(v.path)) for v in labels.videos] if progress else None
    t0 = time.perf_counter()
    done: dict[int, VideoRun] = {}
    interrupted = False
    try:
        with (
            open_executor(workers=workers, scheduler=scheduler, start_method="spawn") as ex,  # native threads: no fork
            Progress(sum(sizes) if sizes else len(tasks), "video frames", enabled=progress) as bar,
        ):
            run_tasks(ex, run_video, tasks, sizes=sizes, progress=bar, on_done=lambda i, rs: done.__setitem__(i, rs[0]))
    except KeyboardInterrupt:
        interrupted = True  # the videos finished so far are scored and reported
    wall = time.perf_counter() - t0
    results: list[VideoResult] = []
    for i, v in enumerate(labels.videos):
        if i not in done:
            continue
        run = done[i]
        # cut where the run stopped (the last frame processed lasts one frame period)
        truth = true_segments(v, run.aliases, max_seconds=run.duration_s if max_seconds is not None else None)
        observed = [observed_segment(s, e, sym) for s, e, sym, _ in run.observed]
        info: dict[str, Any] = {
            "frames": run.frames,
            "fps": round(1000.0 / ms, 1) if (ms := run.mean_ms.get("total", 0.0)) > 0 else None,
            "detect_ms": round(run.mean_ms.get("detect", 0.0), 2),
            "total_ms": round(run.mean_ms.get("total", 0.0), 2),
            "mean_ms": {k: round(x, 3) for k, x in run.mean_ms.items()},
            "wall_s": round(run.wall_s, 2),
            "warnings": run.warnings,
            "aliases": run.aliases,
            "confidences": [round(c, 3) for *_, c in run.observed],
        }
        if run.error is not None:
            results.append(VideoResult(v, truth, observed, None, info, run.error))
            continue
        score = score_video(v.name, truth, observed, run.duration_s, goal=v.goal, belief=run.belief)
        results.append(VideoResult(v, truth, observed, score, info))
    scored = [r.score for r in results if r.score is not None]
    if interrupted:
        notes.append(f"interrupted: {len(done)} of {len(tasks)} videos finished and scored, the others left out")
    for r in results:
        late = [s for s in r.truth if s.end_s > (r.score.duration_s if r.score else 0) + 0.5]
        if r.score is not None and late:
            notes.append(
                f"{r.label.where}: {len(late)} hold(s) of {r.label.name} end after the video ({r.score.duration_s:.2f} s)"
            )
    info = {
        "labels": str(labels.path),
        "library": config.library,
        "detector": config.detector.name,
        "detector_settings": dict(config.detector.settings),
        "mapping": dict(config.mapping),
        "recognizer": config.recognizer.type,
        "workers": workers,
        "max_seconds": max_seconds,
        "wall_s": round(wall, 1),
        "interrupted": interrupted,
    }
    return VideoReport(results, total(scored), info, notes)
