"""Scoring time predictions on timed traces: when does the current action end, when does the next one start.

The recognizer is fed each observation at its start (symbol and ``t_start``; the end is not known yet) and
asked once per second while the action lasts (``now = t_start, t_start + 1, …``): the **remaining time**
of the current action (truth ``t_end − now``) and the **time until the next action starts** (truth: the
next observation's ``t_start − now``). At the action's end its duration is given as evidence
(:meth:`ConcurrentRecognizer.end_observation`). Two baselines: the training **median duration of the
current action** (minus the time already spent, at least 0; the next start adds the median gap), and the
same **per goal** (the true goal's median, where it has durations of that action). Also the goal top-1 at
25 % of each trace, with and without duration evidence.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field

from parc.evaluation.timed import TimedTrace
from parc.recognition.concurrent import ConcurrentRecognizer

__all__ = ["Medians", "TimeScore", "score_times"]


class Medians:
    """Training medians: duration per action, per (goal, action), and of the gaps."""

    def __init__(self, traces: Sequence[TimedTrace]) -> None:
        by_a: dict[str, list[float]] = {}
        by_g: dict[tuple[str, str], list[float]] = {}
        gaps: list[float] = []
        for tr in traces:
            prev = None
            for o in tr.observations:
                by_a.setdefault(o.symbol, []).append(o.t_end - o.t_start)
                if o.goal is not None:
                    by_g.setdefault((o.goal, o.symbol), []).append(o.t_end - o.t_start)
                if prev is not None:
                    gaps.append(max(o.t_start - prev.t_end, 0.0))
                prev = o
        self.action = {a: statistics.median(v) for a, v in by_a.items()}
        self.goal = {k: statistics.median(v) for k, v in by_g.items()}
        self.gap = statistics.median(gaps) if gaps else 0.0
        self.overall = statistics.median([d for v in by_a.values() for d in v]) if by_a else 0.0

    def duration(self, action: str, goal: str | None = None) -> float:
        if goal is not None and (goal, action) in self.goal:
            return self.goal[(goal, action)]
        return self.action.get(action, self.overall)


@dataclass
class TimeScore:
    err: dict[str, list[float]] = field(default_factory=dict)
    top1_at_25: list[bool] = field(default_factory=list)

    def add(self, key: str, value: float) -> None:
        self.err.setdefault(key, []).append(abs(value))

    def summary(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for k, v in sorted(self.err.items()):
            out[f"{k}_mae_s"] = sum(v) / len(v)
            out[f"{k}_median_s"] = statistics.median(v)
        out["queries"] = float(len(self.err.get("remaining_parc", [])))
        if self.top1_at_25:
            out["goal_top1_at_25pct"] = sum(self.top1_at_25) / len(self.top1_at_25)
        return out


def score_times(
    rec: ConcurrentRecognizer, traces: Sequence[TimedTrace], medians: Medians, *, step_s: float = 1.0
) -> TimeScore:
    """Score ``rec``'s time predictions on single-goal timed traces (module doc)."""
    sc = TimeScore()
    for tr in traces:
        rec.reset()
        obs = tr.observations
        goal = obs[0].goal if obs else None
        at25 = max(1, math.ceil(0.25 * len(obs)))
        for t, o in enumerate(obs):
            rec.observe(o.symbol, t_start=o.t_start)
            nxt = obs[t + 1].t_start if t + 1 < len(obs) else None
            now = o.t_start
            while now < o.t_end:
                pred = rec.predict_times(now, ongoing=True)
                el = now - o.t_start
                b1 = max(medians.duration(o.symbol) - el, 0.0)
                b2 = max(medians.duration(o.symbol, goal) - el, 0.0)
                if pred is not None and pred.remaining is not None:
                    sc.add("remaining_parc", pred.remaining - (o.t_end - now))
                    sc.add("remaining_median_action", b1 - (o.t_end - now))
                    sc.add("remaining_median_goal", b2 - (o.t_end - now))
                    if nxt is not None and pred.next_start is not None:
                        sc.add("next_start_parc", pred.next_start - (nxt - now))
                        sc.add("next_start_median_action", b1 + medians.gap - (nxt - now))
                        sc.add("next_start_median_goal", b2 + medians.gap - (nxt - now))
                now += step_s
            bel = rec.end_observation(o.t_end)
            if t + 1 == at25 and goal is not None:
                sc.top1_at_25.append(bel.top_goal == goal)
    return sc
