"""The timeline plot of the video evaluation: labelled holds and PARC's as bars over time (matplotlib, the
``bench`` extra; imported lazily by :mod:`parc.evaluation.video_report`)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from parc.scoring.report import new_figure, save_figure

_COLOURS = ("C0", "C3", "C2", "C1", "C4", "C5", "C6", "C7", "C8", "C9")


def video_timeline(
    path: Path,
    rows: Sequence[tuple[str, Sequence[tuple[float, float, str, str]]]],
    duration_s: float,
    title: str,
) -> Path:
    """Bars over time, one row per ``(row label, [(start_s, end_s, text, colour key), …])`` (top row first):
    e.g. the labelled holds above PARC's; bars of one colour key share a colour, the text is written on the bar."""
    fig, axes = new_figure(1, width=9.0, height=1.1 + 0.55 * len(rows))
    ax = axes[0]
    keys = list(dict.fromkeys(k for _, bars in rows for *_, k in bars))
    colour = {k: _COLOURS[i % len(_COLOURS)] for i, k in enumerate(keys)}
    n = len(rows)
    for r, (_, bars) in enumerate(rows):
        y = n - 1 - r
        for start, end, text, key in bars:
            ax.broken_barh([(start, max(end - start, 1e-3))], (y - 0.35, 0.7), facecolors=colour[key], alpha=0.85)
            if end - start > 0.04 * max(duration_s, 1e-9):
                ax.text((start + end) / 2, y, text, ha="center", va="center", fontsize=7, color="white", clip_on=True)
    ax.set_yticks(range(n))
    ax.set_yticklabels([label for label, _ in reversed(rows)], fontsize=8)
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(0, max(duration_s, 1e-3))
    ax.set_xlabel("time (s)", fontsize=8)
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="x", alpha=0.3)
    ax.grid(False, axis="y")
    return save_figure(fig, path)
