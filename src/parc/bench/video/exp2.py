"""``parc bench video-exp2``: experiment 2 (paper §IV-B2, Fig. 7) on simulated video.

The experiment-2 library (coloured balls, 5-action form, the paper's noise model 30/5/5 % in the
recognizer) executed as simulated video. Two curves by scenario completion: PARC (perception +
recognition on the video) and recognition alone on the true observations (perfect observability). At
completion c the recognizer alone has seen the first ⌈c·n⌉ true actions; PARC's belief is the one it
held when the person had just finished the same number of actions in the video. Reported: mean rank of
the true goal (ties: expected rank) and top-1 accuracy (ties split), CSV + PNG.
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path
from typing import Any

from parc.bench import plots, tables
from parc.bench.runner import machine_line
from parc.bench.video.sequences import run_jobs
from parc.scoring.report import machine_info, plots_available

__all__ = ["run_exp2"]


def run_exp2(
    *,
    out: Path,
    n: int = 50,
    seed: int = 0,
    workers: int = 1,
    particles: int = 1000,
    speed: float = 1.5,
    library: str = "exp2",
    bins: int = 10,
    egomotion: float = 0.0,
    plan_noise: str = "none",
    progress: bool = True,
    command: str | None = None,
) -> dict[str, Any]:
    """Experiment 2 (Fig. 7) on ``n`` simulated executions of ``library``; writes into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    job = {
        "library": library,
        "n": n,
        "seed": seed,
        "egomotion": egomotion,
        "plan_noise": plan_noise,
        "speed": speed,
        "particles": particles,
        "condition": "static" if egomotion == 0 else f"egomotion {egomotion:g}",
        "indices": list(range(n)),
        "completion": True,
        "settle": 12,  # frames after the hand left: the segment closes (release_frames) and is observed
    }
    t0 = time.perf_counter()
    res = run_jobs([job], workers, progress, "video-exp2")
    wall = time.perf_counter() - t0
    # by completion: bin c = k / n into 0, 1/bins, … 1 (each sequence contributes its value at the nearest k)
    rows: list[dict[str, Any]] = []
    for b in range(bins + 1):
        c = b / bins
        vals = []
        for r in res:
            nk = len(r.plan)
            k = min(nk, math.ceil(c * nk - 1e-9))
            vals.append(r.completion[k])
        rows.append(
            {
                "completion": round(c, 3),
                "parc_mean_rank": sum(v["parc_rank"] for v in vals) / len(vals),
                "alone_mean_rank": sum(v["alone_rank"] for v in vals) / len(vals),
                "parc_top1": sum(v["parc_top1"] for v in vals) / len(vals),
                "alone_top1": sum(v["alone_top1"] for v in vals) / len(vals),
            }
        )
    with (out / "fig7_video.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in row.items()})
    if plots_available():
        plots.fig7_video(rows, out / "fig7_video.png")
    pairs = [p for r in res for p in r.pairs]
    real = [p for p in pairs if p[0] != "(none)"]
    act_acc = sum(a == b for a, b in real) / max(len(real), 1)
    frames = sum(r.frames for r in res)
    pipe_fps = 1000.0 * frames / max(sum(r.pipeline_ms for r in res), 1e-9)
    final = rows[-1]
    lines = [
        f"# Experiment 2 on simulated video ({n} executions of {library!r}, seed {seed}, {particles} particles)",
        "",
    ]
    if command:
        lines += ["Command: `" + command + "`", ""]
    lines += [
        f"Machine: {machine_line(machine_info())}",
        "",
        tables.VIDEO_EXP2.markdown(
            [
                {
                    "completion": f"{100 * row['completion']:.0f} %",
                    "parc_mean_rank": f"{row['parc_mean_rank']:.2f}",
                    "alone_mean_rank": f"{row['alone_mean_rank']:.2f}",
                    "parc_top1": f"{row['parc_top1']:.3f}",
                    "alone_top1": f"{row['alone_top1']:.3f}",
                }
                for row in rows
            ]
        ),
    ]
    lines += [
        "",
        f"Final top-1: PARC {final['parc_top1']:.3f}, recognition alone {final['alone_top1']:.3f}; activity accuracy "
        f"{act_acc:.3f} over {len(real)} grasps; pipeline {pipe_fps:.0f} fps; wall {wall:.0f} s.",
    ]
    (out / "summary.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return {
        "rows": rows,
        "final_parc_top1": final["parc_top1"],
        "final_alone_top1": final["alone_top1"],
        "activity_accuracy": act_acc,
        "pipeline_fps": pipe_fps,
        "wall_s": wall,
        "summary": "\n".join(lines),
    }
