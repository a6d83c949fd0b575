"""Writing an :class:`~parc.evaluation.scoring.Evaluation`: CSV, Markdown, JSON and a plot.

Uses the harness's writers (:mod:`parc.scoring.report`); the plot needs matplotlib (the ``bench`` extra) and
is skipped with a note without it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from parc.evaluation.scoring import FRACTIONS, LOG_FLOOR, Evaluation
from parc.scoring.report import (
    fmt,
    markdown_table,
    new_figure,
    plots_available,
    save_figure,
    write_csv,
    write_json,
    write_text,
)

__all__ = ["COLUMNS", "HEADERS", "confusion_markdown", "summary_markdown", "to_json", "write_report"]

COLUMNS = (
    "recognizer",
    "traces",
    "top1_25",
    "top1_50",
    "top1_75",
    "top1_100",
    "top1_100_se",
    "ever_first",
    "mean_log_p_true",
    "next1",
    "next3",
    "ms_per_obs",
)
HEADERS = (
    "recognizer",
    "traces",
    "top-1 @25%",
    "@50%",
    "@75%",
    "@100%",
    "± s.e.",
    "first at least once",
    "mean log P(true)",
    "next top-1",
    "next top-3",
    "ms / obs",
)


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip("_") or "recognizer"


def confusion_markdown(ev: Evaluation, label: str) -> str:
    mat = ev.confusion[label]
    rows = [{"true goal": g, **{h: v for h, v in zip(ev.goals, mat[i], strict=True)}} for i, g in enumerate(ev.goals)]
    return markdown_table(rows, ["true goal", *ev.goals])


def summary_markdown(ev: Evaluation, *, title: str = "parc eval") -> str:
    lines = [f"# {title}", "", f"{ev.n_traces} traces, {len(ev.goals)} goals.", ""]
    lines.append(markdown_table(ev.rows, COLUMNS, HEADERS))
    lines.append("")
    lines.append(
        "top-1 after 25/50/75/100 % of each trace (ties count 1/t); first at least once = the best top-1 credit "
        f"over the trace; mean log P(true) over every observation, floored at P = {LOG_FLOOR:g}; next top-k: the "
        "next observed symbol among the k most probable predicted; ms / obs: time per observation."
    )
    for note in ev.notes:
        lines += ["", f"Note: {note}."]
    for row in ev.rows:
        label = str(row["recognizer"])
        lines += ["", f"## Confusion, {label} (rows: true goal, columns: final top goal, row-normalised)", ""]
        lines.append(confusion_markdown(ev, label))
    return "\n".join(lines) + "\n"


def to_json(ev: Evaluation) -> dict[str, Any]:
    return {
        "goals": list(ev.goals),
        "n_traces": ev.n_traces,
        "fractions": list(FRACTIONS),
        "log_floor": LOG_FLOOR,
        "recognizers": ev.rows,
        "confusion": ev.confusion,
        "unknown_symbols": ev.unknown_symbols,
        "notes": ev.notes,
    }


def _plot(ev: Evaluation, path: Path) -> Path:
    fig, (ax1, ax2) = new_figure(2)
    xs = [100 * f for f in FRACTIONS]
    for row in ev.rows:
        ax1.plot(xs, [row[f"top1_{round(f * 100)}"] for f in FRACTIONS], marker="o", label=str(row["recognizer"]))
    ax1.set_xlabel("share of the trace observed (%)")
    ax1.set_ylabel("top-1 goal accuracy")
    ax1.set_ylim(0, 1.02)
    ax1.legend(fontsize=8)
    n = len(ev.rows)
    width = 0.8 / max(1, n)
    metrics = [("ever_first", "first once"), ("next1", "next top-1"), ("next3", "next top-3")]
    for k, row in enumerate(ev.rows):
        ax2.bar(
            [i + k * width for i in range(len(metrics))],
            [float(row[m]) for m, _ in metrics],
            width,
            label=str(row["recognizer"]),
        )
    ax2.set_xticks([i + width * (n - 1) / 2 for i in range(len(metrics))], [t for _, t in metrics])
    ax2.set_ylim(0, 1.02)
    return save_figure(fig, path)


def write_report(ev: Evaluation, out: Path, *, plots: bool = True) -> list[Path]:
    """Write summary.csv, summary.md, results.json, confusion_<recognizer>.csv and summary.png into ``out``."""
    files = [
        write_csv(out / "summary.csv", ev.rows, [*COLUMNS, "observations"]),
        write_text(out / "summary.md", summary_markdown(ev)),
        write_json(out / "results.json", to_json(ev)),
    ]
    for row in ev.rows:
        label = str(row["recognizer"])
        rows = [
            {"true_goal": g, **dict(zip(ev.goals, ev.confusion[label][i], strict=True))} for i, g in enumerate(ev.goals)
        ]
        files.append(write_csv(out / f"confusion_{_slug(label)}.csv", rows, ["true_goal", *ev.goals]))
    if plots and plots_available():
        files.append(_plot(ev, out / "summary.png"))
    elif plots:
        ev.notes.append("matplotlib is not installed (pip install 'parc-robotics[bench]'): no plot")
    return files


def console_table(ev: Evaluation) -> str:
    """The summary table as aligned text for the terminal."""
    cells = [list(HEADERS)] + [[fmt(r.get(c, "")) for c in COLUMNS] for r in ev.rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(HEADERS))]
    return "\n".join(
        "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths, strict=True)))
        for row in cells
    )
