"""Writing results: CSV, Markdown tables, the machine description, and PNG plots (matplotlib, lazily).

Plots use matplotlib's object API (``matplotlib.figure.Figure``) without pyplot, so nothing global is
touched. Without matplotlib (the ``bench`` extra), :func:`plots_available` is False and experiments
write CSV and Markdown only, with a note.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from parc.errors import SinkError

__all__ = [
    "AUTHORS_REFERENCE",
    "fmt",
    "machine_info",
    "markdown_table",
    "new_figure",
    "plots_available",
    "save_figure",
    "write_csv",
    "write_json",
    "write_text",
]

Row = Mapping[str, Any]

# The authors' numbers the harness's results are shown beside (../shared/docs/reference-notes.md).
AUTHORS_REFERENCE: dict[str, str] = {
    "paper, final accuracy on the experiment-2 videos": "70 % (65 % expected from the noise model)",
    "PARC-PR (ICAPS) solver, 1,000 particles, clean, final top-1": ".957",
    "PARC system solver, 1,000 particles, clean, final top-1": ".81 (.77 at 500, .85 at 10,000)",
    "exact Bayes ceiling, clean, final top-1 (5-action form)": "≈ .987–.995",
    "authors' solver, paper noise, 1,000 particles: final top-1 / ranked first at least once": ".31 / .69",
    "exact Bayes, paper noise, final top-1 (5-action form)": "≈ .50",
    "authors' C++, 1,000 particles, per observation, as shipped": "31 ms (7.0 MB)",
    "authors' C++, 1,000 particles, per observation, one seeded generator": "1.4 ms",
    "authors' C++, 10,000 / 100,000 particles, one seeded generator": "42 / 841 ms (37.5 / 336 MB)",
    "paper Table I, plan recognition, mean execution time": "0.025 s (CPU 0.08 %, memory 0.1 %)",
}


def fmt(v: Any, digits: int = 3) -> str:
    """A compact rendering for tables: floats to ``digits`` decimals, NaN as an en dash."""
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if v != 0 and (abs(v) >= 10 ** (digits + 2) or abs(v) < 10 ** (-digits)):
            return f"{v:.{digits}g}"
        return f"{v:.{digits}f}"
    return str(v)


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(round(v, 9))
    return v


def write_csv(path: Path, rows: Sequence[Row], columns: Sequence[str] | None = None) -> Path:
    """Write ``rows`` (dicts) as CSV with ``columns`` (default: the keys of the first row, in order)."""
    cols = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for r in rows:
                w.writerow([_csv_value(r.get(c, "")) for c in cols])
    except OSError as err:
        msg = f"{path}: cannot write CSV ({err.strerror or err})"
        raise SinkError(msg) from err
    return path


def write_text(path: Path, text: str) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as err:
        msg = f"{path}: cannot write ({err.strerror or err})"
        raise SinkError(msg) from err
    return path


def write_json(path: Path, data: Any) -> Path:
    return write_text(path, json.dumps(data, indent=2, default=str) + "\n")


def markdown_table(rows: Sequence[Row], columns: Sequence[str], headers: Sequence[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table of ``rows`` restricted to ``columns``."""
    head = list(headers) if headers is not None else list(columns)
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def machine_info() -> dict[str, Any]:
    """Platform, CPU and software versions, recorded with every result."""
    import numpy as np

    from parc import __version__

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        usable = os.cpu_count() or 1
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "usable_cpus": usable,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "parc": __version__,
        "git_commit": _git_commit(),  # HEAD when the run started; the working tree may hold uncommitted edits
    }


def plots_available() -> bool:
    """Whether matplotlib (the ``bench`` extra) is installed."""
    return importlib.util.find_spec("matplotlib") is not None


def new_figure(ncols: int = 1, *, width: float = 5.0, height: float = 3.6) -> tuple[Any, list[Any]]:
    """A matplotlib Figure (Agg canvas, no pyplot) with ``ncols`` axes side by side."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return fig, axes


def save_figure(fig: Any, path: Path, *, dpi: int = 110) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
    except OSError as err:
        msg = f"{path}: cannot write plot ({err.strerror or err})"
        raise SinkError(msg) from err
    return path
