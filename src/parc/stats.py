"""What a pipeline run measured: per-stage timings (:class:`PipelineStats`) and one summary per sequence
(:class:`SequenceSummary`: its observations, beliefs and, with ground truth, whether the goal was right).
:class:`~parc.pipeline.Pipeline` fills them; ``parc run`` and the demo print them."""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from parc.perception.types import Observation
from parc.recognition.belief import GoalBelief

__all__ = ["STAGES", "PipelineStats", "SequenceSummary"]

STAGES = ("source", "detect", "depth", "activity", "recognize", "sinks", "total")


@dataclass
class PipelineStats:
    """Running per-stage timing (ms) and counts over the frames processed so far."""

    frames: int = 0
    observations: int = 0
    sum_ms: dict[str, float] = field(default_factory=dict)
    max_ms: dict[str, float] = field(default_factory=dict)
    wall_start: float = field(default_factory=time.perf_counter)
    skipped_frames: int = 0
    classes_seen: dict[str, int] = field(default_factory=dict)  # class name → detections over the run
    timestamps_ns: deque[int] = field(default_factory=lambda: deque(maxlen=300))  # the last frames' stamps

    def add(self, timings: dict[str, float], timestamp_ns: int | None = None) -> None:
        self.frames += 1
        if timestamp_ns is not None:
            self.timestamps_ns.append(int(timestamp_ns))
        for k, v in timings.items():
            self.sum_ms[k] = self.sum_ms.get(k, 0.0) + v
            self.max_ms[k] = max(self.max_ms.get(k, 0.0), v)

    def mean_ms(self) -> dict[str, float]:
        n = max(self.frames, 1)
        return {k: self.sum_ms[k] / n for k in STAGES if k in self.sum_ms}

    @property
    def fps(self) -> float:
        """Frames per second of the pipeline's own work (sum of its stages, source included in pull mode)."""
        total = self.sum_ms.get("total", 0.0) + self.sum_ms.get("source", 0.0)
        return 1000.0 * self.frames / total if total > 0 else 0.0

    def wall_fps(self) -> float:
        dt = time.perf_counter() - self.wall_start
        return self.frames / dt if dt > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "observations": self.observations,
            "mean_ms": {k: round(v, 3) for k, v in self.mean_ms().items()},
            "max_ms": {k: round(v, 3) for k, v in self.max_ms.items()},
            "fps": round(self.fps, 1),
            "skipped_frames": self.skipped_frames,
            "classes_seen": dict(self.classes_seen),
        }


@dataclass(frozen=True)
class SequenceSummary:
    """One sequence (execution) as the pipeline saw it: the true goal when the source knows it, the emitted
    observations, the belief after each and the final belief."""

    sequence: Any
    true_goal: str | None
    observations: tuple[Observation, ...]
    belief: GoalBelief | None
    beliefs: tuple[GoalBelief, ...]
    frames: int

    @property
    def recognized_goal(self) -> str | None:
        return self.belief.top_goal if self.belief is not None else None

    @property
    def correct(self) -> bool | None:
        if self.true_goal is None or self.belief is None or self.true_goal not in self.belief.goals:
            return None
        return self.belief.rank_of_pessimistic(self.true_goal) == 1  # ranked first, not tied


