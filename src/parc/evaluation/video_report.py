"""The report of ``parc eval --videos``: console table, CSV, Markdown, JSON and one timeline PNG per video.

Takes the scored videos (:class:`VideoResult`, built by :mod:`parc.video_eval`, which runs the pipeline) and
writes them with the harness's writers (:mod:`parc.scoring.report`); the timelines are
:func:`parc.scoring.timeline.video_timeline` (matplotlib, the ``bench`` extra; skipped with a note without it).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from parc.evaluation.video_labels import VideoLabel
from parc.evaluation.video_scoring import MISSED, NONE, THRESHOLDS, Segment, VideoScore, iou, same_object
from parc.scoring.report import fmt, markdown_table, plots_available, write_csv, write_json, write_text

__all__ = ["COLUMNS", "VideoReport", "VideoResult", "console_table", "summary_markdown", "to_json", "write_report"]


@dataclass
class VideoResult:
    """One labelled video, run and scored: its label, the true and observed segments (seconds), the score
    and what the run measured (``info``: frames, fps, ms per stage, warnings; ``error`` when it failed)."""

    label: VideoLabel
    truth: list[Segment]
    observed: list[Segment]
    score: VideoScore | None
    info: dict[str, Any] = field(default_factory=dict)
    error: str | None = None


@dataclass
class VideoReport:
    """Every video and the total; ``info``: the configuration used, the machine, the wall time."""

    results: list[VideoResult]
    total: VideoScore
    info: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


#: (key of :meth:`VideoScore.to_dict` or of the run's info, header) of the console and Markdown tables.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("video", "video"),
    ("duration_s", "s"),
    ("true_holds", "true"),
    ("observed_holds", "found"),
    ("f1@10", "F1@10"),
    ("f1@25", "F1@25"),
    ("f1@50", "F1@50"),
    ("any_f1@50", "F1@50 any obj."),
    ("edit", "edit"),
    ("object_accuracy", "right obj."),
    ("onset_delay_s", "onset s"),
    ("offset_delay_s", "offset s"),
    ("false_holds_per_min", "false/min"),
    ("goal_top1", "goal top-1"),
    ("fps", "fps"),
)
_CSV_EXTRA = ("frames", "fps", "detect_ms", "total_ms", "recognized_goal", "goal", "kind", "error")


def _row(r: VideoResult) -> dict[str, Any]:
    row: dict[str, Any] = {"video": r.label.name}
    if r.score is not None:
        row.update({k: v for k, v in r.score.to_dict().items() if not isinstance(v, list)})
    row.update({k: r.info[k] for k in ("frames", "fps", "detect_ms", "total_ms") if k in r.info})
    row.update({"kind": r.label.kind, "error": r.error or ""})
    return row


def _total_row(rep: VideoReport) -> dict[str, Any]:
    row = {k: v for k, v in rep.total.to_dict().items() if not isinstance(v, list)}
    row["video"] = f"total ({rep.total.videos} videos)"
    frames = sum(int(r.info.get("frames", 0)) for r in rep.results)
    ms = sum(float(r.info.get("total_ms", 0.0)) * int(r.info.get("frames", 0)) for r in rep.results)
    if frames:
        row["frames"] = frames
        row["fps"] = round(1000.0 * frames / ms, 1) if ms > 0 else math.nan
    return row


def _cell(v: Any, key: str) -> str:
    if v is None:
        return "–"
    if isinstance(v, float) and key in ("edit", "fps", "duration_s"):
        return f"{v:.1f}"
    if isinstance(v, float) and key.endswith("_s"):
        return f"{v:+.2f}"
    return fmt(v, 2) if isinstance(v, float) else str(v)


def _cells(rows: Sequence[dict[str, Any]]) -> list[list[str]]:
    return [[_cell(r.get(k), k) for k, _ in COLUMNS] for r in rows]


def console_table(rep: VideoReport) -> str:
    """Per video and in total, aligned for the terminal."""
    rows = [_row(r) for r in rep.results] + [_total_row(rep)]
    cells = [[h for _, h in COLUMNS], *_cells(rows)]
    widths = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS))]
    return "\n".join(
        "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths, strict=True)))
        for row in cells
    )


def _markdown(rows: Sequence[dict[str, Any]]) -> str:
    shown = [dict(zip([k for k, _ in COLUMNS], c, strict=True)) for c in _cells(rows)]
    return markdown_table(shown, [k for k, _ in COLUMNS], [h for _, h in COLUMNS])


def _confusion(score: VideoScore) -> tuple[list[str], list[str], list[list[int]]]:
    rows = sorted({t for t, _ in score.confusion if t != NONE}) + (
        [NONE] if any(t == NONE for t, _ in score.confusion) else []
    )
    cols = sorted({o for _, o in score.confusion if o != MISSED}) + (
        [MISSED] if any(o == MISSED for _, o in score.confusion) else []
    )
    m = [[sum(1 for t, o in score.confusion if t == r and o == c) for c in cols] for r in rows]
    return rows, cols, m


DEFINITIONS = (
    "F1@τ: event-level F1 of the observed holds at IoU ≥ τ (τ = 0.10, 0.25, 0.50), same object (by name or by library "
    "symbol), counts summed over the videos in the total (Lea et al. 2017); 'any obj.': the same matching ignoring "
    "the object. edit: 100·(1 − Levenshtein/longer length) of the label sequences (the total is the mean over "
    "videos). right obj.: share of the observed holds paired with a true hold (IoU ≥ 0.1, any object) whose object "
    "is right. onset/offset: median signed delay (PARC − truth, seconds) of those pairs. false/min: observed holds "
    "per minute on the hold-free videos. goal top-1: of the final goal belief, on videos with a goal label."
)


def summary_markdown(rep: VideoReport) -> str:
    lines = ["# parc eval --videos", ""]
    if rep.info.get("labels"):
        lines += [
            f"Labels: `{rep.info['labels']}`; library `{rep.info.get('library')}`, detector "
            f"`{rep.info.get('detector')}`.",
            "",
        ]
    lines.append(_markdown([_row(r) for r in rep.results] + [_total_row(rep)]))
    lines += ["", DEFINITIONS]
    for n in rep.notes:
        lines += ["", f"Note: {n}"]
    rows, cols, m = _confusion(rep.total)
    if rows and cols:
        lines += ["", "## Confusion (rows: labelled object, columns: observed symbol; all videos)", ""]
        lines.append(
            markdown_table(
                [{"true": r, **dict(zip(cols, line, strict=True))} for r, line in zip(rows, m, strict=True)],
                ["true", *cols],
            )
        )
    for r in rep.results:
        if r.error:
            lines += ["", f"**{r.label.name}** failed: {r.error}"]
    return "\n".join(lines) + "\n"


def to_json(rep: VideoReport) -> dict[str, Any]:
    return {
        "info": rep.info,
        "thresholds": list(THRESHOLDS),
        "videos": [
            {
                **(r.score.to_dict() if r.score is not None else {"video": r.label.name}),
                "path": str(r.label.path),
                "kind": r.label.kind,
                "true": [_seg(s) for s in r.truth],
                "observed": [_seg(s) for s in r.observed],
                "run": r.info,
                "error": r.error,
            }
            for r in rep.results
        ],
        "total": rep.total.to_dict(),
        "notes": rep.notes,
    }


def _seg(s: Segment) -> dict[str, Any]:
    return {"start_s": round(s.start_s, 3), "end_s": round(s.end_s, 3), "label": s.label, "keys": sorted(s.keys)}


def _holds_rows(rep: VideoReport) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for r in rep.results:
        for kind, segs, other in (("true", r.truth, r.observed), ("observed", r.observed, r.truth)):
            for s in segs:
                best = max((iou(s, o) for o in other if same_object(s, o)), default=0.0)
                best_any = max((iou(s, o) for o in other), default=0.0)
                out.append(
                    {
                        "video": r.label.name,
                        "kind": kind,
                        "start_s": round(s.start_s, 3),
                        "end_s": round(s.end_s, 3),
                        "label": s.label,
                        "best_iou_same_object": round(best, 4),
                        "best_iou_any_object": round(best_any, 4),
                    }
                )
    return out


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(name).stem).strip("_") or "video"


def timeline_rows(r: VideoResult) -> list[tuple[str, list[tuple[float, float, str, str]]]]:
    """The two rows of a timeline: labelled holds, then PARC's (an observed hold of the same object as a true
    one takes its colour)."""

    def key(s: Segment) -> str:
        return next((t.label for t in r.truth if same_object(t, s)), s.label)

    return [
        ("labelled", [(s.start_s, s.end_s, s.label, s.label) for s in r.truth]),
        ("PARC", [(s.start_s, s.end_s, s.label, key(s)) for s in r.observed]),
    ]


def write_report(rep: VideoReport, out: Path, *, plots: bool = True) -> list[Path]:
    """videos.csv (per video and total), holds.csv (every segment), confusion.csv, results.json, summary.md and
    timeline_<video>.png (with matplotlib) into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [_row(r) for r in rep.results] + [_total_row(rep)]
    cols = list(dict.fromkeys([*(k for r in rows for k in r), *_CSV_EXTRA]))
    rows_c, cols_c, m = _confusion(rep.total)
    files = [
        write_csv(out / "videos.csv", rows, cols),
        write_csv(out / "holds.csv", _holds_rows(rep)),
        write_csv(
            out / "confusion.csv",
            [{"true": r, **dict(zip(cols_c, line, strict=True))} for r, line in zip(rows_c, m, strict=True)],
            ["true", *cols_c],
        ),
        write_json(out / "results.json", to_json(rep)),
    ]
    if plots and plots_available():
        from parc.scoring.timeline import video_timeline

        used: set[str] = set()
        for r in rep.results:
            if r.score is None:
                continue
            slug = _slug(r.label.name)
            slug = (
                next(f"{slug}_{k}" for k in range(len(used) + 1) if f"{slug}_{k}" not in used) if slug in used else slug
            )
            used.add(slug)
            sc = r.score
            f50 = sc.prf(0.5)[2]
            title = (
                f"{r.label.name}: {sc.n_true} true, {sc.n_observed} found, F1@50 "
                f"{'–' if math.isnan(f50) else f'{f50:.2f}'}"
            )
            files.append(video_timeline(out / f"timeline_{slug}.png", timeline_rows(r), sc.duration_s, title))
    elif plots:
        rep.notes.append("matplotlib is not installed (pip install 'parc-robotics[bench]'): no timeline plots")
    files.append(write_text(out / "summary.md", summary_markdown(rep)))
    return files
