"""The simulated-video experiments' shared part: one sequence through the whole pipeline, scored.

:func:`run_sequences` (a worker) simulates and processes sequences; :func:`run_jobs` runs them on the
shared executor (:func:`parc.scoring.executor.open_executor`), one task per sequence, with the shared
progress bar; :func:`match_episodes` pairs shown grasps with emitted activities; :func:`confusion` counts.
"""

from __future__ import annotations

import csv
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from parc.scoring.executor import open_executor, run_tasks
from parc.scoring.progress import Progress

__all__ = ["SeqResult", "confusion", "match_episodes", "run_jobs", "run_sequences", "short", "write_matrix"]


@dataclass
class SeqResult:
    """What one simulated sequence gave (picklable)."""

    index: int
    condition: str
    subject: str
    goal: str
    plan: tuple[str, ...]
    recognised: str | None
    correct: bool
    p_true: float
    pairs: list[tuple[str, str]]  # (shown action or "(none)", recognised action or "missed")
    observed: tuple[str, ...]
    frames: int
    pipeline_ms: float  # detector → recognizer, summed over frames
    source_ms: float  # rendering, summed over frames
    completion: list[dict[str, float]] = field(default_factory=list)  # exp2: per k, rank and top-1


def match_episodes(episodes: Sequence[Any], start_frame: int, observations: Sequence[Any]) -> list[tuple[str, str]]:
    """Pair the grasps the video shows with the emitted activities by frame overlap.

    Each observation goes to the visible grasp it overlaps most (each grasp takes at most one; a second one
    overlapping the same grasp counts as spurious). Returns (shown action, recognised) pairs: unrecognised
    grasps give ``missed``, activities matching no grasp give the row ``(none)``. Grasps that cannot be
    seen (the scenario's missed actions) are left out.
    """
    shown = [e for e in episodes if e.observable]
    taken: dict[int, str] = {}
    spurious: list[str] = []
    for o in observations:
        a, b = o.frame_start, o.frame_end
        best, best_ov = -1, 0
        for j, e in enumerate(shown):
            s, t = start_frame + e.start, start_frame + e.end
            ov = min(b, t) - max(a, s) + 1
            if ov > best_ov and j not in taken:
                best, best_ov = j, ov
        if best >= 0:
            taken[best] = o.symbol
        else:
            spurious.append(o.symbol)
    pairs = [(e.performed, taken.get(j, "missed")) for j, e in enumerate(shown)]
    pairs += [("(none)", s) for s in spurious]
    return pairs


def run_sequences(job: dict[str, Any]) -> list[SeqResult]:
    """Worker: simulate and process the sequences ``job["indices"]`` of one condition."""
    from parc.config import PipelineConfig, RecognizerConfig
    from parc.corpus import load_library
    from parc.pipeline import Pipeline
    from parc.recognition.factory import create_recognizer
    from parc.scoring.metrics import expected_rank, top1_credit
    from parc.sim import SimSource

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib = load_library(job["library"])
        src = SimSource(
            lib,
            job["n"],
            seed=job["seed"],
            egomotion=job["egomotion"],
            plan_noise=job["plan_noise"],
            speed=job["speed"],
            cycle_goals=True,
        )
    cfg = PipelineConfig(
        library=job["library"], recognizer=RecognizerConfig("particle", job["seed"], {"n_particles": job["particles"]})
    )
    out: list[SeqResult] = []
    for i in job["indices"]:
        seq = src.sequences[i]
        pipe = Pipeline.from_config(cfg, library=lib, source=src)
        results = pipe.process(src.frames(seq))
        summ = pipe.sequences[-1]
        b = summ.belief
        assert b is not None
        pairs = match_episodes(seq.episodes, seq.start_frame, summ.observations)
        pipe_ms = sum(r.timings_ms.get("total", 0.0) for r in results)
        src_ms = sum(r.timings_ms.get("source", 0.0) for r in results)
        completion: list[dict[str, float]] = []
        if job.get("completion"):
            # PARC's belief when the person had just finished k true actions (k = 0 … n)
            ends = [seq.start_frame + e.end for e in seq.episodes if e.action is not None]
            beliefs_at = []
            cur = results[0].belief
            j = 0
            for k_end in [seq.start_frame, *ends]:
                while j < len(results) and results[j].frame.index <= k_end + job["settle"]:
                    cur = results[j].belief if results[j].belief is not None else cur
                    j += 1
                beliefs_at.append(cur)
            beliefs_at[-1] = b  # the final belief includes a segment flushed at the end
            alone = create_recognizer(lib, "particle", seed=job["seed"], n_particles=job["particles"])
            alone.reset()
            ref = [alone.belief] + [alone.observe(a) for a in seq.plan]
            for k in range(len(seq.plan) + 1):
                pb = beliefs_at[min(k, len(beliefs_at) - 1)]
                assert pb is not None
                completion.append(
                    {
                        "k": k,
                        "n": len(seq.plan),
                        "parc_rank": expected_rank(pb, seq.goal),
                        "parc_top1": top1_credit(pb, seq.goal),
                        "alone_rank": expected_rank(ref[k], seq.goal),
                        "alone_top1": top1_credit(ref[k], seq.goal),
                    }
                )
        out.append(
            SeqResult(
                index=i,
                condition=job["condition"],
                subject=seq.subject.name,
                goal=seq.goal,
                plan=seq.plan,
                recognised=summ.recognized_goal,
                correct=bool(summ.correct),
                p_true=b.probability(seq.goal),
                pairs=pairs,
                observed=tuple(o.symbol for o in summ.observations),
                frames=seq.n_frames,
                pipeline_ms=pipe_ms,
                source_ms=src_ms,
                completion=completion,
            )
        )
    return out


def run_jobs(jobs: list[dict[str, Any]], workers: int, progress: bool, label: str) -> list[SeqResult]:
    """Every sequence of ``jobs`` on ``workers`` processes (1: in this process), in job order."""
    # one task per sequence, so that the workers share the load evenly
    small = [{**j, "indices": [i]} for j in jobs for i in j["indices"]]
    with open_executor(workers=workers) as ex, Progress(len(small), f"{label} sequences", enabled=progress) as bar:
        return run_tasks(ex, run_sequences, small, progress=bar)


def confusion(pairs: Sequence[tuple[str, str]], rows: Sequence[str], cols: Sequence[str]) -> list[list[int]]:
    """Counts of (row, column) pairs; pairs outside ``rows`` × ``cols`` are left out."""
    idx_r = {r: i for i, r in enumerate(rows)}
    idx_c = {c: i for i, c in enumerate(cols)}
    m = [[0] * len(cols) for _ in rows]
    for a, b in pairs:
        if a in idx_r and b in idx_c:
            m[idx_r[a]][idx_c[b]] += 1
    return m


def write_matrix(path: Path, rows: Sequence[str], cols: Sequence[str], m: list[list[int]], corner: str) -> Path:
    """A confusion matrix as CSV, ``corner`` in the top-left cell."""
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([corner, *cols])
        for r, line in zip(rows, m, strict=True):
            w.writerow([r, *line])
    return path


def short(s: str) -> str:
    """``Hold(mug)`` → ``mug`` (the label the matrices and tables show)."""
    from parc.plan.library import parse_action

    sig = parse_action(s)
    return sig.args[0] if sig.name == "Hold" and len(sig.args) == 1 else s
