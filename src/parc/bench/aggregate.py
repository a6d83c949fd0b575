"""Aggregating :class:`~parc.bench.trials.TrialResult` lists into the tables the experiments write.

Every table is a list of dicts (one per row) grouped by ``library``, ``recognizer`` and ``noise``.

- :func:`by_observation` — means after observation ``k`` over the trials that have at least ``k``
  observations (``n`` says how many: noisy traces have different lengths);
- :func:`by_completion` — means at 0, 10, …, 100 % of the scenario's true actions performed: the belief
  after the last observation made by then (the prior at 0 %, the final belief at 100 %);
- :func:`summary` — the per-setting figures (final and per-step top-1, ever ranked first, next action
  hit rates, mean rank, ...);
- :func:`first_ranked_first` — share of trials whose true goal was ranked first after some
  observation ``1..k`` (how the authors' test programs scored their 70 %).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from parc.bench.trials import TrialResult
from parc.scoring.metrics import mean_and_se

__all__ = [
    "TIMING_COLUMNS",
    "by_completion",
    "by_observation",
    "first_ranked_first",
    "group",
    "summary",
    "without_timings",
]

TIMING_COLUMNS = frozenset({"ms_per_obs"})  # wall-clock figures: the only columns that differ between identical runs

Key = tuple[str, str, str]


def group(results: Sequence[TrialResult]) -> dict[Key, list[TrialResult]]:
    """Results by (library, recognizer, noise), in first-seen order, each list in trial order."""
    out: dict[Key, list[TrialResult]] = {}
    for r in sorted(results, key=lambda r: r.index):
        out.setdefault((r.library, r.recognizer, r.noise), []).append(r)
    return out


def _nanmean(values: Sequence[float]) -> float:
    a = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    return float(a.mean()) if a.size else math.nan


def _head(key: Key) -> dict[str, Any]:
    return {"library": key[0], "recognizer": key[1], "noise": key[2]}


def by_observation(results: Sequence[TrialResult]) -> list[dict[str, Any]]:
    rows = []
    for key, rs in group(results).items():
        kmax = max(r.n_observations for r in rs)
        for k in range(kmax + 1):
            sel = [r for r in rs if r.n_observations >= k]
            top1, se, _ = mean_and_se(r.top1[k] for r in sel)
            rows.append(
                {
                    **_head(key),
                    "observation": k,
                    "n": len(sel),
                    "mean_rank": _nanmean([r.rank[k] for r in sel]),
                    "top1": top1,
                    "top1_se": se,
                    "p_true": _nanmean([r.p_true[k] for r in sel]),
                    "next1": _nanmean([r.next1[k] for r in sel]),
                    "next3": _nanmean([r.next3[k] for r in sel]),
                    "completion": _nanmean([r.completion[k] for r in sel]),
                }
            )
    return rows


def _at_completion(r: TrialResult, c: float) -> int:
    k = 0
    for i, done in enumerate(r.completion):
        if done <= c + 1e-9:
            k = i
    return k


def by_completion(
    results: Sequence[TrialResult], grid: Sequence[int] = tuple(range(0, 101, 10))
) -> list[dict[str, Any]]:
    rows = []
    for key, rs in group(results).items():
        for pct in grid:
            ks = [_at_completion(r, pct / 100.0) for r in rs]
            top1, se, _ = mean_and_se(r.top1[k] for r, k in zip(rs, ks, strict=True))
            rows.append(
                {
                    **_head(key),
                    "completion_pct": pct,
                    "n": len(rs),
                    "mean_rank": _nanmean([r.rank[k] for r, k in zip(rs, ks, strict=True)]),
                    "top1": top1,
                    "top1_se": se,
                    "p_true": _nanmean([r.p_true[k] for r, k in zip(rs, ks, strict=True)]),
                    "next3": _nanmean([r.next3[k] for r, k in zip(rs, ks, strict=True)]),
                }
            )
    return rows


def _per_trial_mean(rs: Sequence[TrialResult], field: Callable[[TrialResult], Sequence[float]]) -> float:
    vals = [_nanmean(list(field(r))) for r in rs]
    return _nanmean(vals)


def summary(results: Sequence[TrialResult]) -> list[dict[str, Any]]:
    rows = []
    for key, rs in group(results).items():
        final, final_se, n = mean_and_se(r.final_top1 for r in rs)
        ever, ever_se, _ = mean_and_se(r.ever_first_by(r.n_observations) for r in rs)
        n_obs = sum(r.n_observations for r in rs)
        elapsed = sum(r.elapsed_ns for r in rs)
        rows.append(
            {
                **_head(key),
                "trials": n,
                "mean_observations": n_obs / len(rs),
                "final_top1": final,
                "final_top1_se": final_se,
                "per_step_top1": _per_trial_mean(rs, lambda r: r.top1[1:]),
                "ever_first": ever,
                "ever_first_se": ever_se,
                "mean_rank": _per_trial_mean(rs, lambda r: r.rank[1:]),
                "final_rank": _nanmean([r.rank[-1] for r in rs]),
                "final_p_true": _nanmean([r.p_true[-1] for r in rs]),
                "next1": _per_trial_mean(rs, lambda r: r.next1),
                "next3": _per_trial_mean(rs, lambda r: r.next3),
                "rebuilt_per_obs": sum(r.rebuilt for r in rs) / max(1, n_obs),
                "ms_per_obs": elapsed / 1e6 / max(1, n_obs + len(rs)),
            }
        )
    return rows


def first_ranked_first(results: Sequence[TrialResult]) -> list[dict[str, Any]]:
    rows = []
    for key, rs in group(results).items():
        kmax = max(r.n_observations for r in rs)
        for k in range(1, kmax + 1):
            share, se, n = mean_and_se(r.ever_first_by(k) for r in rs)
            rows.append({**_head(key), "k": k, "ever_first": share, "ever_first_se": se, "n": n})
    return rows


def without_timings(tables: dict[str, list[dict[str, Any]]]) -> dict[str, list[dict[str, Any]]]:
    """The tables minus their wall-clock columns (what must be identical between runs with one seed)."""
    return {
        name: [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows] for name, rows in tables.items()
    }
