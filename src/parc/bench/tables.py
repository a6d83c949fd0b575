"""The Markdown tables of the experiment summaries, each defined once as (column key, header) pairs.

The keys are the row-dict keys the experiments compute (also the CSV columns); the headers are what the
summaries show.

>>> Table(("final_top1", "final top-1"),).markdown([{"final_top1": 0.5}]).splitlines()[2]
'| 0.500 |'
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from parc.scoring.report import markdown_table

__all__ = [
    "ACCURACY",
    "CEILING",
    "CEILING_SMALLEST_N",
    "COST",
    "FIG7_SUMMARY",
    "PARTICLE_SWEEP",
    "VIDEO_EXP1",
    "VIDEO_EXP2",
    "Table",
]


class Table:
    """An ordered list of (key, header) columns."""

    def __init__(self, *columns: tuple[str, str]) -> None:
        self.columns = columns

    @property
    def keys(self) -> list[str]:
        return [k for k, _ in self.columns]

    @property
    def headers(self) -> list[str]:
        return [h for _, h in self.columns]

    def markdown(self, rows: Sequence[Mapping[str, Any]]) -> str:
        return markdown_table(rows, self.keys, self.headers)


_HEAD = (("library", "library"), ("recognizer", "recognizer"), ("noise", "noise"), ("trials", "trials"))
_HEAD_BY_NOISE = (("library", "library"), ("noise", "noise"), ("recognizer", "recognizer"))

FIG7_SUMMARY = Table(
    *_HEAD,
    ("final_top1", "final top-1"),
    ("final_top1_se", "± se"),
    ("ever_first", "ranked first at least once"),
    ("final_rank", "final rank"),
    ("final_p_true", "final P(true)"),
)

ACCURACY = Table(
    *_HEAD,
    ("final_top1", "final top-1"),
    ("final_top1_se", "± se"),
    ("per_step_top1", "per-step top-1"),
    ("ever_first", "ranked first at least once"),
    ("next1", "next-action top-1"),
    ("next3", "next-action top-3"),
    ("mean_rank", "mean rank"),
)

PARTICLE_SWEEP = Table(
    *_HEAD_BY_NOISE,
    ("trials", "trials"),
    ("final_top1", "final top-1"),
    ("final_top1_se", "± se"),
    ("per_step_top1", "per-step top-1"),
    ("ever_first", "ranked first at least once"),
    ("ms_per_obs", "ms/obs (rough, under load)"),
)

CEILING = Table(
    *_HEAD_BY_NOISE,
    ("trials", "trials"),
    ("pf_final_top1", "pf final top-1"),
    ("exact_final_top1", "exact final top-1"),
    ("final_top1_diff", "difference"),
    ("final_top1_diff_se", "± se"),
    ("per_step_top1_diff", "per-step difference"),
    ("mean_kl", "mean KL (nats)"),
    ("mean_tv", "mean TV"),
)

CEILING_SMALLEST_N = Table(
    ("library", "library"),
    ("noise", "noise"),
    ("exact_final_top1", "exact_final_top1"),
    ("smallest_n_within_1pt", "smallest_n_within_1pt"),
    ("largest_n_tested", "largest_n_tested"),
)

COST = Table(
    *_HEAD_BY_NOISE,
    ("init_ms", "init (ms)"),
    ("obs_median_ms", "median (ms/obs)"),
    ("obs_p95_ms", "p95"),
    ("obs_max_ms", "max"),
    ("obs_mean_ms", "mean"),
    ("peak_mem_mb", "peak memory (MB, tracemalloc)"),
)

# the simulated-video experiments (cells formatted by the experiments)
VIDEO_EXP1 = Table(
    ("condition", "condition"),
    ("goal_accuracy", "final goal accuracy"),
    ("activity_accuracy", "activity accuracy"),
    ("missed", "missed"),
    ("spurious", "spurious"),
    ("pipeline_fps", "pipeline fps"),
    ("with_simulator_fps", "with simulator fps"),
)

VIDEO_EXP2 = Table(
    ("completion", "completion"),
    ("parc_mean_rank", "PARC mean rank"),
    ("alone_mean_rank", "alone mean rank"),
    ("parc_top1", "PARC top-1"),
    ("alone_top1", "alone top-1"),
)
