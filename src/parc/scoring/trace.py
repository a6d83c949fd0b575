"""The one trace scorer of both harnesses: a recognizer fed one trace, its beliefs scored after every
observation.

:func:`observe_trace` runs the recognizer (the prior, then one belief per observation, timed);
:func:`score_steps` scores those beliefs against the true goal and, for the belief after observation ``k``,
against the *target* of its next-action prediction (``None`` where there is none: NaN). The experiments
(:mod:`parc.bench.trials`) predict the next *true* action (``GoalBelief.next_actions``); ``parc eval``
(:mod:`parc.evaluation.scoring`) the next *observed* symbol (``GoalBelief.next_symbols``, noise included,
which is what its baselines predict too).

>>> from parc.recognition.belief import GoalBelief
>>> beliefs = [GoalBelief(("A", "B"), (0.5, 0.5)), GoalBelief(("A", "B"), (0.9, 0.1), next_actions=(("x", 1.0),))]
>>> s = score_steps(beliefs, "A", ["y", "x"])
>>> s.top1, s.rank, s.next1
((0.5, 1.0), (1.5, 1.0), (0.0, 1.0))
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import GoalBelief
from parc.scoring.metrics import expected_rank, next_action_hit, top1_credit

__all__ = ["StepScores", "observe_trace", "score_steps"]


@dataclass(frozen=True)
class StepScores:
    """The scores of the beliefs after observations ``0..n`` (``k = 0`` is the prior): the true goal's expected
    rank, top-1 credit and probability; whether the target is the most probable / among the three most probable
    predicted next items (NaN where the target is ``None``)."""

    rank: tuple[float, ...]
    top1: tuple[float, ...]
    p_true: tuple[float, ...]
    next1: tuple[float, ...]
    next3: tuple[float, ...]


def observe_trace(recognizer: GoalRecognizer, observed: Iterable[str]) -> tuple[list[GoalBelief], int]:
    """The beliefs of an already reset ``recognizer`` before and after each observation, and the wall time
    of the ``observe`` calls in nanoseconds."""
    t0 = time.perf_counter_ns()
    beliefs = [recognizer.belief]
    beliefs.extend(recognizer.observe(s) for s in observed)
    return beliefs, time.perf_counter_ns() - t0


def score_steps(
    beliefs: Sequence[GoalBelief],
    goal: str,
    targets: Sequence[str | None],
    *,
    predicted: Literal["actions", "symbols"] = "actions",
) -> StepScores:
    """Score ``beliefs[k]`` against ``goal`` and its next-item prediction against ``targets[k]``."""
    if len(targets) != len(beliefs):
        msg = f"score_steps: expected one target per belief ({len(beliefs)}), found {len(targets)}"
        raise ValueError(msg)

    def hits(k: int) -> tuple[float, ...]:
        out = []
        for b, a in zip(beliefs, targets, strict=True):
            if a is None:
                out.append(math.nan)
            else:
                out.append(next_action_hit(b.next_actions if predicted == "actions" else b.next_symbols, a, k))
        return tuple(out)

    return StepScores(
        rank=tuple(expected_rank(b, goal) for b in beliefs),
        top1=tuple(top1_credit(b, goal) for b in beliefs),
        p_true=tuple(b.probability(goal) for b in beliefs),
        next1=hits(1),
        next3=hits(3),
    )
