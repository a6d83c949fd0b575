"""The paper's experiments on simulated video (``parc bench video-exp1`` / ``parc bench video-exp2``).

Experiment 1 (paper §IV-B1, Figs. 5 and 6)
    Simulated Teadomain executions by four "subjects" (glove shade, table layout, speed, handedness), goals
    taken in turn, each sequence filmed twice: by a static camera and by a moving one (egomotion with motion
    blur) — the paper's "with and without motion" split. The whole pipeline (marker detector, Alg. 1, Eq. 1,
    segmentation + Eq. 2 fusion, particle filter) runs on every sequence. Outputs: the activity confusion
    matrix (rows: the action the video shows; columns: the recognised activity, plus a ``missed`` column;
    a ``(none)`` row counts recognised activities that match no grasp) and the plan recognition confusion
    matrix (true goal × final recognised goal), per condition, as CSV and PNG, and the final goal accuracy.

Experiment 2 (paper §IV-B2, Fig. 7)
    The experiment-2 library (coloured balls, 5-action form, the paper's noise model 30/5/5 % in the
    recognizer) executed as simulated video. Two curves by scenario completion: PARC (perception +
    recognition on the video) and recognition alone on the true observations (perfect observability). At
    completion c the recognizer alone has seen the first ⌈c·n⌉ true actions; PARC's belief is the one it
    held when the person had just finished the same number of actions in the video. Reported: mean rank of
    the true goal (ties: expected rank) and top-1 accuracy (ties split), CSV + PNG.

Each sequence is independent; ``--workers`` runs them in processes. Everything is seeded.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["match_episodes", "register", "run_exp1", "run_exp2"]


# -- one sequence through the pipeline (in a worker) -----------------------------------------------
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


def _run_sequences(job: dict[str, Any]) -> list[SeqResult]:
    """Worker: simulate and process the sequences ``job["indices"]`` of one condition."""
    from parc.bench.metrics import expected_rank, top1_credit
    from parc.config import PipelineConfig, RecognizerConfig
    from parc.corpus import load_library
    from parc.pipeline import Pipeline, make_recognizer
    from parc.sources.sim import SimSource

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
            alone = make_recognizer(lib, "particle", seed=job["seed"], n_particles=job["particles"])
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


def _run_jobs(jobs: list[dict[str, Any]], workers: int, progress: bool) -> list[SeqResult]:
    total = sum(len(j["indices"]) for j in jobs)
    done = 0
    out: list[SeqResult] = []
    t0 = time.perf_counter()

    def tick(n: int) -> None:
        nonlocal done
        done += n
        if progress:
            el = time.perf_counter() - t0
            print(f"\rparc bench: {done}/{total} sequences ({el:.0f} s)", end="", file=sys.stderr, flush=True)

    # one job per sequence, so that the workers share the load evenly
    small = [{**j, "indices": [i]} for j in jobs for i in j["indices"]]
    if workers <= 1:
        for j in small:
            r = _run_sequences(j)
            out.extend(r)
            tick(len(r))
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for r in ex.map(_run_sequences, small):
                out.extend(r)
                tick(len(r))
    if progress:
        print(file=sys.stderr)
    return out


# -- tables and plots ------------------------------------------------------------------------------
def confusion(pairs: Sequence[tuple[str, str]], rows: Sequence[str], cols: Sequence[str]) -> list[list[int]]:
    idx_r = {r: i for i, r in enumerate(rows)}
    idx_c = {c: i for i, c in enumerate(cols)}
    m = [[0] * len(cols) for _ in rows]
    for a, b in pairs:
        if a in idx_r and b in idx_c:
            m[idx_r[a]][idx_c[b]] += 1
    return m


def _write_matrix(path: Path, rows: Sequence[str], cols: Sequence[str], m: list[list[int]], corner: str) -> None:
    import csv

    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([corner, *cols])
        for r, line in zip(rows, m, strict=True):
            w.writerow([r, *line])


def _plot_matrix(
    path: Path, rows: Sequence[str], cols: Sequence[str], m: list[list[int]], title: str, xlabel: str, ylabel: str
) -> bool:
    try:
        from parc.bench.report import new_figure, plots_available, save_figure
    except ImportError:  # pragma: no cover
        return False
    if not plots_available():
        return False
    import numpy as np

    a = np.asarray(m, dtype=float)
    norm = a / np.maximum(a.sum(axis=1, keepdims=True), 1)
    fig, axes = new_figure(1, width=1.2 + 0.55 * len(cols), height=1.2 + 0.45 * len(rows))
    ax = axes[0]
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels([_short(c) for c in cols], rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([_short(r) for r in rows], fontsize=7)
    for i in range(len(rows)):
        for j in range(len(cols)):
            if a[i, j]:
                ax.text(
                    j,
                    i,
                    int(a[i, j]),
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if norm[i, j] > 0.6 else "black",
                )
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title(title, fontsize=9)
    save_figure(fig, path)
    return True


def _short(s: str) -> str:
    from parc.plan.library import parse_action

    sig = parse_action(s)
    return sig.args[0] if sig.name == "Hold" and len(sig.args) == 1 else s


def _machine() -> str:
    try:
        from parc.bench.report import machine_info

        mi = machine_info()
        return ", ".join(f"{k}: {v}" for k, v in mi.items() if k in ("cpu", "cpus", "python", "commit"))
    except Exception:  # pragma: no cover
        return "unknown machine"


# -- experiment 1 ---------------------------------------------------------------------------------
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
    res = _run_jobs(jobs, workers, progress)
    wall = time.perf_counter() - t0
    actions = list(lib.terminals)
    figures: dict[str, Any] = {"n_per_condition": n, "seed": seed, "wall_s": round(wall, 1), "conditions": {}}
    lines = [f"# Experiment 1 on simulated video ({n} Teadomain sequences per condition, seed {seed})", ""]
    if command:
        lines += ["Command: `" + command + "`", ""]
    lines += [
        f"Machine: {_machine()}",
        "",
        "| condition | final goal accuracy | activity accuracy | missed | spurious |"
        " pipeline fps | with simulator fps |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in [*conditions, "all"]:
        rs = [r for r in res if c in ("all", r.condition)]
        if not rs:
            continue
        pairs = [p for r in rs for p in r.pairs]
        used = [a for a in actions if any(p[0] == a or p[1] == a for p in pairs)]
        rows = [*used, "(none)"]
        cols = [*used, "missed"]
        m = confusion(pairs, rows, cols)
        _write_matrix(out / f"activity_confusion_{c}.csv", rows, cols, m, "shown \\ recognised")
        _plot_matrix(
            out / f"activity_confusion_{c}.png", rows, cols, m, f"Activities ({c})", "recognised", "shown in the video"
        )
        goals = list(lib.goals)
        gm = confusion([(r.goal, r.recognised or "") for r in rs], goals, goals)
        _write_matrix(out / f"plan_confusion_{c}.csv", goals, goals, gm, "true \\ recognised")
        _plot_matrix(out / f"plan_confusion_{c}.png", goals, goals, gm, f"Plans ({c})", "recognised", "true goal")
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
        lines.append(
            f"| {c} | {acc:.3f} ({sum(r.correct for r in rs)}/{len(rs)}) | {act_acc:.3f} ({len(real)} grasps) | "
            f"{missed} | {spurious} | {pipe_fps:.0f} | {sim_fps:.0f} |"
        )
    import csv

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
                    " ".join(_short(a) for a in r.plan),
                    " ".join(_short(a) for a in r.observed),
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


# -- experiment 2 ---------------------------------------------------------------------------------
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
    res = _run_jobs([job], workers, progress)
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
    import csv

    with (out / "fig7_video.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in row.items()})
    try:
        from parc.bench.report import new_figure, plots_available, save_figure

        if plots_available():
            fig, axes = new_figure(2, width=9.0, height=3.4)
            x = [100 * r["completion"] for r in rows]
            axes[0].plot(
                x,
                [r["alone_mean_rank"] for r in rows],
                "o-",
                color="tab:blue",
                label="recognition alone (true observations)",
            )
            axes[0].plot(x, [r["parc_mean_rank"] for r in rows], "s-", color="tab:red", label="PARC (simulated video)")
            axes[0].set_xlabel("scenario completion (%)")
            axes[0].set_ylabel("mean rank of the true goal")
            axes[0].legend(fontsize=7)
            axes[1].plot(x, [r["alone_top1"] for r in rows], "o-", color="tab:blue", label="recognition alone")
            axes[1].plot(x, [r["parc_top1"] for r in rows], "s-", color="tab:red", label="PARC")
            axes[1].set_xlabel("scenario completion (%)")
            axes[1].set_ylabel("top-1 accuracy")
            axes[1].set_ylim(0, 1.02)
            save_figure(fig, out / "fig7_video.png")
    except ImportError:  # pragma: no cover
        pass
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
        f"Machine: {_machine()}",
        "",
        "| completion | PARC mean rank | alone mean rank | PARC top-1 | alone top-1 |",
        "| --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        lines.append(
            f"| {100 * row['completion']:.0f} % | {row['parc_mean_rank']:.2f} | {row['alone_mean_rank']:.2f} | "
            f"{row['parc_top1']:.3f} | {row['alone_top1']:.3f} |"
        )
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


# -- CLI --------------------------------------------------------------------------------------------
def register(subparsers: Any) -> None:
    """Add ``video-exp1`` and ``video-exp2`` to ``parc bench``."""
    p1 = subparsers.add_parser(
        "video-exp1",
        help="experiment 1 on simulated Teadomain video: activity and plan confusion matrices (Figs. 5, 6)",
        description="Experiment 1 on simulated video (four subjects, static and moving camera). See docs/benchmarks.md.",
    )
    p1.add_argument("-n", "--trials", type=int, default=24, help="sequences per condition (default 24)")
    p1.add_argument(
        "--plan-noise",
        choices=("none", "library"),
        default="none",
        help="'library': the person also makes the library's noise (missed, wrong, extra grasps)",
    )
    p1.add_argument("--conditions", default="static,egomotion", help="comma list of static, egomotion")
    p1.add_argument("--speed", type=float, default=1.0, help="speed factor of the simulated people (default 1)")
    p1.set_defaults(func=_cmd_exp1)
    p2 = subparsers.add_parser(
        "video-exp2",
        help="experiment 2 on simulated video: PARC vs recognition alone by scenario completion (Fig. 7)",
        description="Experiment 2 on simulated video (coloured balls). See docs/benchmarks.md.",
    )
    p2.add_argument("-n", "--trials", type=int, default=50, help="executions (default 50, as the paper's videos)")
    p2.add_argument("--library", default="exp2", help="plan library (default exp2, the paper's 5-action form)")
    p2.add_argument("--speed", type=float, default=1.5, help="speed factor of the simulated person (default 1.5)")
    p2.add_argument("--egomotion", type=float, default=0.0, metavar="SHARE", help="share filmed by a moving camera")
    p2.add_argument(
        "--plan-noise",
        choices=("none", "library"),
        default="none",
        help="'library': the person also commits the library's noise (30/5/5 %% for exp2) as wrong, missed and "
        "extra grasps; recognition alone still gets the true actions",
    )
    p2.set_defaults(func=_cmd_exp2)
    for p, name in ((p1, "video-exp1"), (p2, "video-exp2")):
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--particles", type=int, default=1000, help="particles of the particle filter (default 1000)")
        p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
        p.add_argument("--out", type=Path, default=Path("bench-results") / name)
        p.add_argument("--no-progress", action="store_true")


def _command() -> str:
    return "parc " + " ".join(sys.argv[1:])


def _cmd_exp1(args: argparse.Namespace) -> int:
    conds = [c.strip() for c in args.conditions.split(",") if c.strip()]
    bad = [c for c in conds if c not in ("static", "egomotion")]
    if bad or not conds:
        from parc.errors import ConfigError

        msg = f"--conditions: expected a comma list of static, egomotion; found {args.conditions!r}"
        raise ConfigError(msg)
    fig = run_exp1(
        out=args.out,
        n=args.trials,
        seed=args.seed,
        workers=args.workers,
        particles=args.particles,
        speed=args.speed,
        plan_noise=args.plan_noise,
        conditions=conds,
        progress=not args.no_progress,
        command=_command(),
    )
    print(fig["summary"])
    print(f"parc bench: results in {args.out}")
    return 0


def _cmd_exp2(args: argparse.Namespace) -> int:
    fig = run_exp2(
        out=args.out,
        n=args.trials,
        seed=args.seed,
        workers=args.workers,
        particles=args.particles,
        speed=args.speed,
        library=args.library,
        egomotion=args.egomotion,
        plan_noise=args.plan_noise,
        progress=not args.no_progress,
        command=_command(),
    )
    print(fig["summary"])
    print(f"parc bench: results in {args.out}")
    return 0
