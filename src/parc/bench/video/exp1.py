"""``parc bench video-exp1``: experiment 1 (paper §IV-B1, Figs. 5 and 6) on simulated Teadomain video.

Simulated Teadomain executions by four "subjects" (glove shade, table layout, speed, handedness), goals
taken in turn, each sequence filmed twice: by a static camera and by a moving one (egomotion with motion
blur) — the paper's "with and without motion" split. The whole pipeline (marker detector, Alg. 1, Eq. 1,
segmentation + Eq. 2 fusion, particle filter) runs on every sequence. Outputs: the activity confusion
matrix (rows: the action the video shows; columns: the recognised activity, plus a ``missed`` column;
a ``(none)`` row counts recognised activities that match no grasp) and the plan recognition confusion
matrix (true goal × final recognised goal), per condition, as CSV and PNG, and the final goal accuracy.
"""

from __future__ import annotations

import csv
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from parc.bench import plots, tables
from parc.bench.runner import machine_line
from parc.bench.video.sequences import confusion, run_jobs, short, write_matrix
from parc.scoring.report import machine_info, plots_available

__all__ = ["run_exp1"]


def run_exp1(
    *,
    out: Path,
    n: int = 24,
    seed: int = 0,
    workers: int = 1,
    particles: int = 1000,
    speed: float = 1.0,
    plan_noise: str = "none",
    conditions: Sequence[str] = ("static", "egomotion"),
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Experiment 1 on ``n`` simulated Teadomain sequences per condition; writes into ``out``; returns figures."""
    from parc.corpus import load_library

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib = load_library("teadomain")
    out.mkdir(parents=True, exist_ok=True)
    jobs = [
        {
            "library": "teadomain",
            "n": n,
            "seed": seed,
            "egomotion": 1.0 if c == "egomotion" else 0.0,
            "plan_noise": plan_noise,
            "speed": speed,
            "particles": particles,
            "condition": c,
            "indices": list(range(n)),
        }
        for c in conditions
    ]
    t0 = time.perf_counter()
    res = run_jobs(jobs, workers, progress, "video-exp1")
    wall = time.perf_counter() - t0
    actions = list(lib.terminals)
    figures: dict[str, Any] = {"n_per_condition": n, "seed": seed, "wall_s": round(wall, 1), "conditions": {}}
    lines = [f"# Experiment 1 on simulated video ({n} Teadomain sequences per condition, seed {seed})", ""]
    if command:
        lines += ["Command: `" + command + "`", ""]
    lines += [
        f"Machine: {machine_line(machine_info())}",
        "",
    ]
    cells: list[dict[str, Any]] = []
    for c in [*conditions, "all"]:
        rs = [r for r in res if c in ("all", r.condition)]
        if not rs:
            continue
        pairs = [p for r in rs for p in r.pairs]
        used = [a for a in actions if any(p[0] == a or p[1] == a for p in pairs)]
        rows = [*used, "(none)"]
        cols = [*used, "missed"]
        m = confusion(pairs, rows, cols)
        write_matrix(out / f"activity_confusion_{c}.csv", rows, cols, m, "shown \\ recognised")
        if plots_available():
            plots.confusion_matrix(
                out / f"activity_confusion_{c}.png", rows, cols, m, f"Activities ({c})", "recognised",
                "shown in the video", short,
            )  # fmt: skip
        goals = list(lib.goals)
        gm = confusion([(r.goal, r.recognised or "") for r in rs], goals, goals)
        write_matrix(out / f"plan_confusion_{c}.csv", goals, goals, gm, "true \\ recognised")
        if plots_available():
            plots.confusion_matrix(
                out / f"plan_confusion_{c}.png", goals, goals, gm, f"Plans ({c})", "recognised", "true goal", short
            )
        real = [p for p in pairs if p[0] != "(none)"]
        act_acc = sum(a == b for a, b in real) / max(len(real), 1)
        missed = sum(b == "missed" for _, b in real)
        spurious = sum(a == "(none)" for a, _ in pairs)
        acc = sum(r.correct for r in rs) / len(rs)
        frames = sum(r.frames for r in rs)
        pipe_fps = 1000.0 * frames / max(sum(r.pipeline_ms for r in rs), 1e-9)
        sim_fps = 1000.0 * frames / max(sum(r.pipeline_ms + r.source_ms for r in rs), 1e-9)
        figures["conditions"][c] = {
            "sequences": len(rs),
            "goal_accuracy": round(acc, 4),
            "activity_accuracy": round(act_acc, 4),
            "missed": missed,
            "spurious": spurious,
            "grasps": len(real),
            "pipeline_fps": round(pipe_fps, 1),
            "with_simulator_fps": round(sim_fps, 1),
        }
        cells.append(
            {
                "condition": c,
                "goal_accuracy": f"{acc:.3f} ({sum(r.correct for r in rs)}/{len(rs)})",
                "activity_accuracy": f"{act_acc:.3f} ({len(real)} grasps)",
                "missed": missed,
                "spurious": spurious,
                "pipeline_fps": f"{pipe_fps:.0f}",
                "with_simulator_fps": f"{sim_fps:.0f}",
            }
        )
    lines.append(tables.VIDEO_EXP1.markdown(cells))
    with (out / "sequences.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["condition", "index", "subject", "goal", "recognised", "correct", "p_true", "plan", "observed"])
        for r in sorted(res, key=lambda r: (r.condition, r.index)):
            w.writerow(
                [
                    r.condition,
                    r.index,
                    r.subject,
                    r.goal,
                    r.recognised,
                    int(r.correct),
                    f"{r.p_true:.3f}",
                    " ".join(short(a) for a in r.plan),
                    " ".join(short(a) for a in r.observed),
                ]
            )
    lines += [
        "",
        "Files: activity_confusion_*.csv/png (Fig. 5), plan_confusion_*.csv/png (Fig. 6), sequences.csv.",
        f"Wall time {wall:.0f} s.",
    ]
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    figures["summary"] = "\n".join(lines)
    return figures
