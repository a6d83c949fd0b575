"""Time in recognition: durations of observed activities as evidence, and *when* things will happen.

Evidence
    An observation with a start and an end time has a duration ``d``. Under the library's duration laws
    (:class:`~parc.plan.durations.DurationModel`) its likelihood given the plan that performed it is
    ``f(d | symbol, goal)``: the per-goal law of the symbol where the library has one, else the
    library-wide law of the symbol (noise emissions: the library-wide law). Only the *ratio* between
    hypotheses matters, so a symbol without per-goal laws is uninformative and costs nothing; the factor
    per emitter is one table look-up (:meth:`DurationEvidence.factors`).

Prediction (:func:`predict_times`)
    At time ``now`` with the current activity ``symbol`` under way since ``t_start`` (elapsed
    ``e = now − t_start``), attributed to goal ``g`` with probability ``π_g``:
    the predicted remaining time is ``Σ_g π_g · median(D − e | D > e)`` under the law of (symbol, g) (the
    conditional median: it minimises the absolute error; the mean residual life was measured worse); the next
    action starts after it ends and a gap ``G`` (the library's gap law): predicted start
    ``now + remaining + median(G)``, with an 80 % interval from the quantiles of remaining time and gap
    (their sum's interval taken as the sum of the 10 % and of the 90 % quantiles, a conservative bound).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from parc.plan.durations import DurationModel, LogNormal
from parc.plan.library import PlanLibrary

__all__ = ["DurationEvidence", "TimePrediction", "predict_times"]

FloatArray = npt.NDArray[np.float64]
NS = 1e-9


class DurationEvidence:
    """Per (symbol, emitter) log-likelihood of a duration: emitter 0 = noise, 1 + g = goal ``g``."""

    def __init__(self, library: PlanLibrary, model: DurationModel) -> None:
        self.library = library
        self.model = model
        goals = library.goals
        self.laws: list[list[LogNormal | None]] = []
        self.informative = np.zeros(len(library.terminals), dtype=bool)
        for a in library.terminals:
            base = model.law(a)
            row = [base] + [model.law(a, g) for g in goals]
            self.laws.append(row)
            self.informative[len(self.laws) - 1] = any(law is not base for law in row[1:])

    def factors(self, symbol: int, seconds: float) -> FloatArray | None:
        """Likelihood ratios per emitter (``None`` when the symbol's laws do not depend on the goal)."""
        if not self.informative[symbol] or not math.isfinite(seconds) or seconds < 0:
            return None
        row = self.laws[symbol]
        lp = np.array([law.logpdf(seconds) if law is not None else math.nan for law in row])
        base = lp[0] if math.isfinite(lp[0]) else float(np.nanmax(lp))
        lp = np.where(np.isfinite(lp), lp, base)
        return np.asarray(np.exp(lp - lp.max()), dtype=np.float64)


@dataclass(frozen=True)
class TimePrediction:
    """Seconds from ``now``: the current activity's expected remaining time, and the next action's start
    (expected, with an 80 % interval); ``None`` where the library has no law for it."""

    remaining: float | None
    remaining_interval: tuple[float, float] | None
    next_start: float | None
    next_start_interval: tuple[float, float] | None

    def to_dict(self) -> dict[str, object]:
        def r(x: float | None) -> float | None:
            return None if x is None else round(x, 3)

        def ri(x: tuple[float, float] | None) -> list[float] | None:
            return None if x is None else [round(x[0], 3), round(x[1], 3)]

        return {
            "remaining_s": r(self.remaining),
            "remaining_interval_s": ri(self.remaining_interval),
            "next_start_s": r(self.next_start),
            "next_start_interval_s": ri(self.next_start_interval),
        }


def predict_times(
    model: DurationModel,
    symbol: str | None,
    elapsed: float,
    attribution: Mapping[str, float],
    goals: Sequence[str],
    *,
    ended: bool = False,
    since_end: float = 0.0,
) -> TimePrediction:
    """Remaining time of ``symbol`` (under way for ``elapsed`` s; ``ended``: it ended ``since_end`` s ago)
    and the next action's start, mixing the per-goal laws by ``attribution`` (goal → probability)."""
    rem: float | None = 0.0
    lo = hi = 0.0
    if not ended:
        if symbol is None:
            rem = None
        else:
            mix: list[tuple[float, LogNormal]] = []
            for g, p in attribution.items():
                law = model.law(symbol, g if g in goals else None)
                if law is not None and p > 0:
                    mix.append((p, law))
            if not mix:
                law = model.law(symbol)
                mix = [(1.0, law)] if law is not None else []
            if not mix:
                rem = None
            else:
                tot = sum(p for p, _ in mix)
                # the conditional median (what minimises the absolute error; the mean residual life of a
                # log-normal is pulled far up by its tail and measured worse on real Breakfast durations)
                rem = sum(p * law.remaining_quantile(elapsed, 0.5) for p, law in mix) / tot
                lo = sum(p * law.remaining_quantile(elapsed, 0.1) for p, law in mix) / tot
                hi = sum(p * law.remaining_quantile(elapsed, 0.9) for p, law in mix) / tot
    gap = model.gap
    if rem is None:
        return TimePrediction(None, None, None, None)
    if gap is None:
        nxt, nlo, nhi = rem, lo, hi
    else:
        g_mean, g_lo, g_hi = gap.quantile(0.5), gap.quantile(0.1), gap.quantile(0.9)
        if ended:  # the gap is under way: condition it on having lasted since_end
            g_mean = gap.remaining_quantile(since_end, 0.5) if since_end > 0 else g_mean
            g_lo = gap.remaining_quantile(since_end, 0.1) if since_end > 0 else g_lo
            g_hi = gap.remaining_quantile(since_end, 0.9) if since_end > 0 else g_hi
        nxt, nlo, nhi = rem + g_mean, lo + g_lo, hi + g_hi
    return TimePrediction(rem, (lo, hi), nxt, (nlo, nhi))
