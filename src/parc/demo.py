"""The demo job (``parc demo``): simulated executions of a plan library through the whole pipeline, scored.

:class:`DemoRun` builds the simulated source (one execution per goal in turn), the pipeline with the
marker detector, the event log and the annotated video, and writes ``pipeline.yaml`` (the configuration,
runnable with ``parc run --config``); :meth:`DemoRun.results` runs it; :meth:`DemoRun.summary` scores each
execution (recognised against true goal, performed against observed actions), adds the timings and writes
``summary.json``. The caller shows the results as they come (the CLI's live view).

Example (a few seconds; ``parc demo`` is this plus the live view)::

    run = DemoRun(out=Path("parc-out/demo"), n=1, video=False)
    for result in run.results():      # one PipelineResult per frame
        pass
    print(run.summary()["accuracy"])  # recognised == true goal, over the executions
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Generator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from parc.config import PipelineConfig, RecognizerConfig, SinkConfig, save_config
from parc.corpus import load_library
from parc.defaults import PARTICLES
from parc.errors import ConfigError, SinkError
from parc.pipeline import Pipeline
from parc.sim import SimSource

__all__ = ["DemoRun", "score_executions"]


def score_executions(sequences: Sequence[Any], summaries: Sequence[Any]) -> list[dict[str, Any]]:
    """One row per simulated execution: true and recognised goal, its probability, performed and observed actions.

    ``sequences``: the simulator's sequences (``SimSource.sequences``); ``summaries``: the pipeline's
    per-sequence summaries (``Pipeline.sequences``), in the same order.
    """
    rows: list[dict[str, Any]] = []
    for seq, summ in zip(sequences, summaries, strict=False):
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
    return rows


class DemoRun:
    """One demo run: ``n`` simulated executions of ``library`` (goals in turn), outputs in ``out``."""

    def __init__(
        self,
        *,
        out: Path,
        library: str = "teadomain",
        n: int = 3,
        seed: int = 0,
        video: bool = True,
        egomotion: float = 0.0,
        particles: int = PARTICLES,
    ) -> None:
        if n < 1:
            msg = f"parc demo -n: expected at least 1 execution, found {n}"
            raise ConfigError(msg)
        self.out = out
        self.library_name = library
        self.n = n
        self.seed = seed
        self.video = video
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # e.g. distractor terminals reported as unreachable
            lib = load_library(library)
        self.source = SimSource(lib, n, seed=seed, egomotion=egomotion, cycle_goals=True)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            msg = f"--out {out}: cannot create the output folder ({err.strerror or err})"
            raise SinkError(msg) from err
        sinks = [SinkConfig("jsonl", str(out / "events.jsonl"), {"truncate": True})]
        if video:
            sinks.append(SinkConfig("video", str(out / "annotated.mp4"), {}))
        source = f"sim://{library}?n={n}&seed={seed}&cycle_goals=true" + (
            f"&egomotion={egomotion}" if egomotion else ""
        )
        cfg = PipelineConfig(
            library=library,
            source=source,
            recognizer=RecognizerConfig("particle", seed, {"n_particles": particles}),
            sinks=tuple(sinks),
        )
        self.pipeline = Pipeline.from_config(cfg, library=lib, source=self.source)
        # the configuration as a user would rerun it (marker colours of the simulator made explicit)
        settings = self.source.detector_settings()
        save_config(replace(cfg, detector=replace(cfg.detector, settings=settings)), out / "pipeline.yaml")
        self.wall_s = 0.0

    @property
    def length(self) -> int:
        """Frames in all executions."""
        return int(self.source.length or 0)

    def sequence_label(self, result: Any) -> str | None:
        """``execution k/n (goal, subject)`` at the first frame of an execution, else None."""
        if not result.frame.meta.get("sequence_start"):
            return None
        k = int(result.frame.meta["sequence"])
        seq = self.source.sequences[k]
        return f"execution {k + 1}/{self.n} ({seq.goal}, {seq.subject.name})"

    def results(self) -> Generator[Any, None, None]:
        """The pipeline's result for every frame; the pipeline and its writers are closed at the end."""
        t0 = time.perf_counter()
        try:
            yield from self.pipeline.run(self.source)
        finally:
            self.pipeline.close()
            self.wall_s = time.perf_counter() - t0

    def summary(self) -> dict[str, Any]:
        """Scores, timings and file names; also written to ``out/summary.json``."""
        st = self.pipeline.stats
        rows = score_executions(self.source.sequences, self.pipeline.sequences)
        wall = self.wall_s
        summary: dict[str, Any] = {
            "library": self.library_name,
            "seed": self.seed,
            "executions": rows,
            "accuracy": sum(r["correct"] for r in rows) / max(len(rows), 1),
            "frames": st.frames,
            "wall_s": round(wall, 2),
            "wall_fps": round(st.frames / max(wall, 1e-9), 1),
            "pipeline_fps": round(st.fps, 1),
            "mean_ms": {k: round(v, 3) for k, v in st.mean_ms().items()},
            "files": {
                "video": str(self.out / "annotated.mp4") if self.video else None,
                "events": str(self.out / "events.jsonl"),
                "config": str(self.out / "pipeline.yaml"),
            },
        }
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        return summary
