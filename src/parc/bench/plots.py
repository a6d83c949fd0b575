"""Every PNG plot of ``parc bench`` (matplotlib's object API, no pyplot; see :mod:`parc.scoring.report`).

Each function takes the rows of a table (as the experiments compute them) and a target path or folder,
and returns the files it wrote. Callers check :func:`parc.scoring.report.plots_available` first.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from parc.scoring.report import new_figure, save_figure

__all__ = [
    "NOISE_TYPES",
    "accuracy_by_step",
    "ceiling",
    "confusion_matrix",
    "cost",
    "curves",
    "fig7",
    "fig7_video",
    "noise_sweep",
    "particle_sweep",
]

Rows = Sequence[dict[str, Any]]
NOISE_TYPES = ("mislabeled", "missing", "extraneous")
_STYLES = ("-", "--", ":", "-.")
_COLOURS = ("C0", "C3", "C2", "C1", "C4", "C5", "C6", "C7", "C8", "C9")


def _style(cond_labels: Sequence[str], rec_labels: Sequence[str], cond: str, rec: str) -> dict[str, Any]:
    ci = rec_labels.index(rec) % len(_COLOURS)
    si = cond_labels.index(cond) % len(_STYLES)
    return {"color": _COLOURS[ci], "linestyle": _STYLES[si], "marker": "o", "markersize": 3}


def _by_condition(rows: Rows) -> Iterator[tuple[str, str, Rows, Rows]]:
    """Per (library, noise) condition, in first-seen order: its colour (``C0``, ``C1``…), its label, its
    particle-filter rows (``n_particles`` set) and its other recognizers' rows (reference lines)."""
    for i, key in enumerate(dict.fromkeys((r["library"], r["noise"]) for r in rows)):
        mine = [r for r in rows if (r["library"], r["noise"]) == key]
        yield (
            f"C{i}",
            f"{key[0]} {key[1]}",
            [r for r in mine if r["n_particles"] != ""],
            [r for r in mine if r["n_particles"] == ""],
        )


def curves(rows: Rows, lib: str, x: str, xlabel: str, path: Path, title: str) -> Path:
    """Mean rank, top-1 and P(true goal) against ``x``, one line per (recognizer, noise), for ``lib``."""
    fig, axes = new_figure(3)
    sel = [r for r in rows if r["library"] == lib]
    conds = list(dict.fromkeys(r["noise"] for r in sel))
    recs = list(dict.fromkeys(r["recognizer"] for r in sel))
    for rec in recs:
        for cond in conds:
            pts = [r for r in sel if r["recognizer"] == rec and r["noise"] == cond]
            xs = [r[x] for r in pts]
            st = _style(conds, recs, cond, rec)
            for ax, col in zip(axes, ("mean_rank", "top1", "p_true"), strict=True):
                ax.plot(xs, [r[col] for r in pts], label=f"{rec}, {cond}", **st)
    axes[0].set_ylabel("average rank of the true goal")
    axes[1].set_ylabel("top-1 accuracy")
    axes[2].set_ylabel("P(true goal)")
    axes[0].invert_yaxis()
    for ax in axes:
        ax.set_xlabel(xlabel)
    axes[1].set_ylim(-0.02, 1.02)
    axes[2].set_ylim(-0.02, 1.02)
    axes[1].legend(fontsize=7, loc="lower right")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def fig7(by_completion: Rows, by_observation: Rows, libraries: Sequence[str], trials: int, d: Path) -> list[Path]:
    """``fig7_<lib>.png`` (by completion) and ``fig7_by_observation_<lib>.png`` per library."""
    files = []
    for lib in libraries:
        files.append(
            curves(
                by_completion,
                lib,
                "completion_pct",
                "scenario completion (% of true actions)",
                d / f"fig7_{lib}.png",
                f"{lib}: goal recognition by scenario completion ({trials} trials)",
            )
        )
        files.append(
            curves(
                by_observation,
                lib,
                "observation",
                "observation",
                d / f"fig7_by_observation_{lib}.png",
                f"{lib}: goal recognition by observation ({trials} trials)",
            )
        )
    return files


def accuracy_by_step(first_ranked_first: Rows, by_observation: Rows, d: Path) -> list[Path]:
    """Ranked first by step k, and top-1 at each step."""
    fig, axes = new_figure(2)
    rows = first_ranked_first
    conds_l = list(dict.fromkeys(r["noise"] for r in rows))
    recs = list(dict.fromkeys(r["recognizer"] for r in rows))
    for key in dict.fromkeys((r["library"], r["recognizer"], r["noise"]) for r in rows):
        pts = [r for r in rows if (r["library"], r["recognizer"], r["noise"]) == key]
        st = _style(conds_l, recs, key[2], key[1])
        axes[0].plot([r["k"] for r in pts], [r["ever_first"] for r in pts], label=f"{key[0]} {key[1]} {key[2]}", **st)
        po = [r for r in by_observation if (r["library"], r["recognizer"], r["noise"]) == key]
        axes[1].plot([r["observation"] for r in po], [r["top1"] for r in po], **st)
    axes[0].set_xlabel("observation k")
    axes[0].set_ylabel("true goal ranked first by step k")
    axes[1].set_xlabel("observation")
    axes[1].set_ylabel("top-1 accuracy at the step")
    for ax in axes:
        ax.set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=7, loc="lower right")
    return [save_figure(fig, d / "accuracy_by_step.png")]


def noise_sweep(rows: Rows, d: Path) -> list[Path]:
    """Final top-1 against each noise type's rate."""
    fig, axes = new_figure(3)
    recs = list(dict.fromkeys(r["recognizer"] for r in rows))
    libs_l = list(dict.fromkeys(r["library"] for r in rows))
    for ax, kind in zip(axes, NOISE_TYPES, strict=True):
        for lib_label in libs_l:
            for rec in recs:
                pts = [
                    r for r in rows if r["noise_type"] == kind and r["recognizer"] == rec and r["library"] == lib_label
                ]
                ax.plot(
                    [r["level"] for r in pts],
                    [r["final_top1"] for r in pts],
                    label=f"{lib_label} {rec}",
                    **_style(libs_l, recs, lib_label, rec),
                )
        ax.set_xlabel(f"{kind} rate")
        ax.set_ylim(-0.02, 1.02)
    axes[0].set_ylabel("final top-1 accuracy")
    axes[0].legend(fontsize=7, loc="lower left")
    return [save_figure(fig, d / "noise_sweep.png")]


def particle_sweep(rows: Rows, d: Path) -> list[Path]:
    """Final top-1 against the particle count; non-particle recognizers as dotted reference lines."""
    fig, axes = new_figure(1, width=6)
    ax = axes[0]
    for c, label, pts, refs in _by_condition(rows):
        ax.plot([r["n_particles"] for r in pts], [r["final_top1"] for r in pts], marker="o", label=label, color=c)
        for r in refs:
            ax.axhline(r["final_top1"], color=c, linestyle=":", label=f"{label} {r['recognizer']}")
    ax.set_xscale("log")
    ax.set_xlabel("particles")
    ax.set_ylabel("final top-1 accuracy")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=7)
    return [save_figure(fig, d / "particle_sweep.png")]


def ceiling(rows: Rows, d: Path) -> list[Path]:
    """Particle-filter final top-1 (exact dotted) and mean KL to the exact recognizer, against N."""
    if not any(r["n_particles"] != "" for r in rows):
        return []
    fig, axes = new_figure(2)
    for c, label, pts, _ in _by_condition(rows):
        if not pts:
            continue
        ns = [r["n_particles"] for r in pts]
        axes[0].plot(ns, [r["pf_final_top1"] for r in pts], marker="o", color=c, label=label)
        axes[0].axhline(pts[0]["exact_final_top1"], color=c, linestyle=":")
        axes[1].plot(ns, [r["mean_kl"] for r in pts], marker="o", color=c, label=label)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("particles")
    axes[0].set_ylabel("final top-1 (dotted: exact)")
    axes[1].set_ylabel("mean KL(exact ‖ pf), nats")
    axes[1].set_yscale("log")
    axes[0].legend(fontsize=7)
    return [save_figure(fig, d / "ceiling.png")]


def cost(rows: Rows, d: Path) -> list[Path]:
    """Median time per observation and peak memory against N; other recognizers as dotted lines."""
    if not any(r["n_particles"] != "" for r in rows):
        return []
    fig, axes = new_figure(2)
    for c, label, pts, refs in _by_condition(rows):
        ns = [r["n_particles"] for r in pts]
        axes[0].plot(ns, [r["obs_median_ms"] for r in pts], marker="o", color=c, label=label)
        axes[1].plot(ns, [r["peak_mem_mb"] for r in pts], marker="o", color=c, label=label)
        for r in refs:
            axes[0].axhline(r["obs_median_ms"], color=c, linestyle=":", label=f"{label} {r['recognizer']}")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("particles")
    axes[0].set_ylabel("median time per observation (ms)")
    axes[1].set_ylabel("peak memory (MB, tracemalloc)")
    axes[0].legend(fontsize=7)
    return [save_figure(fig, d / "cost.png")]


def confusion_matrix(
    path: Path,
    rows: Sequence[str],
    cols: Sequence[str],
    m: Sequence[Sequence[int]],
    title: str,
    xlabel: str,
    ylabel: str,
    short: Any = str,
) -> Path:
    """A confusion matrix, shaded by row share, with the counts written in; ``short`` shortens the labels."""
    import numpy as np

    a = np.asarray(m, dtype=float)
    norm = a / np.maximum(a.sum(axis=1, keepdims=True), 1)
    fig, axes = new_figure(1, width=1.2 + 0.55 * len(cols), height=1.2 + 0.45 * len(rows))
    ax = axes[0]
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels([short(c) for c in cols], rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([short(r) for r in rows], fontsize=7)
    for i in range(len(rows)):
        for j in range(len(cols)):
            if a[i, j]:
                colour = "white" if norm[i, j] > 0.6 else "black"
                ax.text(j, i, int(a[i, j]), ha="center", va="center", fontsize=7, color=colour)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title(title, fontsize=9)
    return save_figure(fig, path)


def fig7_video(rows: Rows, path: Path) -> Path:
    """PARC on video against recognition alone: mean rank and top-1 by completion."""
    fig, axes = new_figure(2, width=9.0, height=3.4)
    x = [100 * r["completion"] for r in rows]
    axes[0].plot(
        x, [r["alone_mean_rank"] for r in rows], "o-", color="tab:blue", label="recognition alone (true observations)"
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
    return save_figure(fig, path)

