"""Metrics of goal recognition, computed on :class:`~parc.recognition.belief.GoalBelief` values.

Ties are scored *fairly* (as the expectation over a uniformly random tie-break), so that a recognizer
which cannot tell goals apart is not rewarded by the order of the library:

- :func:`expected_rank` — 1-based rank of the true goal, the mean rank of its tie (uniform prior over
  5 goals → 3.0);
- :func:`top1_credit` — 1 if the true goal is the unique most probable goal, ``1/t`` if it is one of
  ``t`` tied most probable goals, else 0;
- :func:`next_action_hit` — the same credit for "the true next action is among the top k predicted".

>>> from parc.recognition.belief import GoalBelief
>>> b = GoalBelief(("A", "B", "C"), (0.5, 0.25, 0.25))
>>> expected_rank(b, "B"), top1_credit(b, "A"), top1_credit(b, "B")
(2.5, 1.0, 0.0)
>>> round(kl_divergence((0.5, 0.5), (0.9, 0.1), eps=0), 4)
0.5108
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from parc.recognition.belief import GoalBelief

__all__ = [
    "TIE_TOL",
    "edit_distance",
    "expected_rank",
    "kl_divergence",
    "mean_and_se",
    "next_action_hit",
    "percentile",
    "top1_credit",
    "total_variation",
]

TIE_TOL = 1e-9  # probabilities closer than this are a tie


def _rank_bounds(probabilities: Sequence[float], p: float) -> tuple[int, int]:
    better = sum(1 for q in probabilities if q > p + TIE_TOL)
    tied = sum(1 for q in probabilities if abs(q - p) <= TIE_TOL)
    return better, tied


def expected_rank(belief: GoalBelief, goal: str) -> float:
    """1-based rank of ``goal`` under a uniformly random tie-break (the mean rank of its tie)."""
    better, tied = _rank_bounds(belief.probabilities, belief.probability(goal))
    return better + (tied + 1) / 2.0


def top1_credit(belief: GoalBelief, goal: str) -> float:
    """Probability that ``goal`` is ranked first under a uniformly random tie-break."""
    better, tied = _rank_bounds(belief.probabilities, belief.probability(goal))
    return 1.0 / tied if better == 0 else 0.0


def next_action_hit(predicted: Sequence[tuple[str, float]], action: str, k: int) -> float:
    """Credit for "``action`` is among the ``k`` most probable of ``predicted``", ties split fairly.

    ``predicted`` holds (symbol, probability) pairs (any order; missing symbols have probability 0).
    An action with probability 0 never scores.

    >>> next_action_hit([("a", 0.5), ("b", 0.3), ("c", 0.2)], "b", 1)
    0.0
    >>> next_action_hit([("a", 0.4), ("b", 0.4)], "b", 1)
    0.5
    >>> next_action_hit([("a", 0.5), ("b", 0.3), ("c", 0.2)], "c", 3)
    1.0
    """
    probs = dict(predicted)
    p = probs.get(action, 0.0)
    if p <= 0.0:
        return 0.0
    better, tied = _rank_bounds(list(probs.values()), p)
    slots = k - better
    if slots <= 0:
        return 0.0
    return min(1.0, slots / tied)


def _normalised(p: Sequence[float], eps: float) -> np.ndarray:
    a: np.ndarray = np.asarray(p, dtype=float) + eps
    out: np.ndarray = a / a.sum()
    return out


def kl_divergence(p: Sequence[float], q: Sequence[float], *, eps: float = 1e-4) -> float:
    """KL(p ‖ q) in nats, with ``eps`` added to every entry of both before normalising.

    The smoothing keeps the divergence finite when ``q`` (a particle estimate) gives 0 to a goal that
    ``p`` (the exact posterior) does not; with ``eps = 1e-4`` a goal missed entirely costs at most
    ``p·ln(p/1e-4)`` ≈ 9·p nats.
    """
    if len(p) != len(q):
        msg = f"kl_divergence: expected two distributions over the same goals, found lengths {len(p)} and {len(q)}"
        raise ValueError(msg)
    a, b = _normalised(p, eps), _normalised(q, eps)
    return max(0.0, float(np.sum(a * np.log(a / b))))  # >= 0; rounding gives -1e-17 when q equals p


def total_variation(p: Sequence[float], q: Sequence[float]) -> float:
    """Total variation distance ½·Σ|p − q| (in [0, 1]); needs no smoothing."""
    if len(p) != len(q):
        msg = f"total_variation: expected two distributions of equal length, found {len(p)} and {len(q)}"
        raise ValueError(msg)
    return 0.5 * float(np.sum(np.abs(np.asarray(p, dtype=float) - np.asarray(q, dtype=float))))


def mean_and_se(values: Iterable[float]) -> tuple[float, float, int]:
    """Mean, standard error of the mean and count of the finite values (NaN, NaN, 0 when none)."""
    a = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if a.size == 0:
        return math.nan, math.nan, 0
    se = float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else math.nan
    return float(a.mean()), se, int(a.size)


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (linear interpolation), NaN for no values."""
    if len(values) == 0:
        return math.nan
    return float(np.percentile(np.asarray(values, dtype=float), q))


def edit_distance(a: Sequence[str], b: Sequence[str]) -> int:
    """Levenshtein distance between two symbol sequences (insertions, deletions, substitutions count 1).

    >>> edit_distance(["Hold(mug)", "Hold(tea)"], ["Hold(mug)", "Hold(milk)", "Hold(tea)"])
    1
    """
    d = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        p, d[0] = d[0], i
        for j, y in enumerate(b, 1):
            p, d[j] = d[j], min(d[j] + 1, d[j - 1] + 1, p + (x != y))
    return d[-1]
