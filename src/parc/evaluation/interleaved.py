"""Scoring concurrent-goal recognition on interleaved traces (ground truth: the goal of each observation).

Per trace: **set accuracy** (the true goals are the most probable active goals at the end, as many as there
are true goals), **attribution accuracy** (the most probable plan of each observation, smoothed over the
whole trace, is its true goal), **next-action top-3** on the merged stream (the next observed symbol is among
the three most probable next actions), beside a **per-goal Markov baseline told the goal of each action**:
bigrams per goal fitted on training traces; to predict observation t+1 it is told its goal g and ranks the
successors of the last action of goal g (or the first actions of g). ``parc_told_goal_top3`` is PARC on the same
footing: the top 3 next actions of the plan of goal g (``info["next_by_goal"][g]``), g told.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from parc.evaluation.timed import TimedTrace
from parc.recognition.concurrent import ConcurrentRecognizer

__all__ = ["GoalMarkov", "InterleavedScore", "score_interleaved"]

START = "<start>"


class GoalMarkov:
    """Bigram next-action model per goal (training traces of one goal each)."""

    def __init__(self, traces: Iterable[TimedTrace]) -> None:
        self.counts: dict[str, dict[str, Counter[str]]] = defaultdict(lambda: defaultdict(Counter))
        for tr in traces:
            prev = START
            for o in tr.observations:
                if o.goal is None:
                    continue
                self.counts[o.goal][prev][o.symbol] += 1
                prev = o.symbol

    def top(self, goal: str, last: str | None, k: int = 3) -> list[str]:
        c = self.counts.get(goal, {}).get(last or START)
        if not c:
            pooled: Counter[str] = Counter()
            for row in self.counts.get(goal, {}).values():
                pooled.update(row)
            c = pooled
        return [s for s, _ in c.most_common(k)]


@dataclass
class InterleavedScore:
    n_traces: int = 0
    set_hits: int = 0
    att_hits: int = 0
    att_n: int = 0
    next_hits: int = 0
    base_hits: int = 0
    told_hits: int = 0
    next_n: int = 0
    seconds: list[float] = field(default_factory=list)
    cpu_seconds: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        ms = sorted(self.seconds)
        return {
            "traces": self.n_traces,
            "set_accuracy": self.set_hits / max(self.n_traces, 1),
            "attribution_accuracy": self.att_hits / max(self.att_n, 1),
            "next_top3": self.next_hits / max(self.next_n, 1),
            "markov_told_goal_top3": self.base_hits / max(self.next_n, 1),
            "parc_told_goal_top3": self.told_hits / max(self.next_n, 1),
            "ms_per_observation_median": 1000 * ms[len(ms) // 2] if ms else float("nan"),
            "cpu_ms_per_observation_mean": 1000 * sum(self.cpu_seconds) / max(len(self.cpu_seconds), 1),
        }


def score_interleaved(
    rec: ConcurrentRecognizer, traces: Sequence[TimedTrace], baseline: GoalMarkov, *, timed: bool = False
) -> InterleavedScore:
    """Run ``rec`` over each interleaved trace and score it (module doc); ``timed``: feed the times too."""
    sc = InterleavedScore()
    for tr in traces:
        rec.reset()
        obs = tr.observations
        truth = [o.goal for o in obs]
        goals = set(tr.goals)
        last: dict[str, str] = {}
        for t, o in enumerate(obs):
            t0, c0 = time.perf_counter(), time.process_time()
            bel = rec.observe(o.symbol, t_start=o.t_start if timed else None, t_end=o.t_end if timed else None)
            sc.seconds.append(time.perf_counter() - t0)
            sc.cpu_seconds.append(time.process_time() - c0)
            if o.goal is not None:
                last[o.goal] = o.symbol
            if t + 1 < len(obs):
                nxt = obs[t + 1]
                sc.next_n += 1
                sc.next_hits += nxt.symbol in [s for s, _ in bel.next_actions[:3]]
                if nxt.goal is not None:
                    sc.base_hits += nxt.symbol in baseline.top(nxt.goal, last.get(nxt.goal))
                    plan = bel.info.get("next_by_goal", {}).get(nxt.goal, [])
                    sc.told_hits += nxt.symbol in [s for s, _ in plan[:3]]
        sc.n_traces += 1
        top = {g for g, _ in bel.ranking()[: len(goals)]}
        sc.set_hits += top == goals
        for a, g in zip(rec.attribution(), truth, strict=True):
            if g is None:
                continue
            sc.att_n += 1
            sc.att_hits += bool(a) and max(a, key=lambda k: a[k]) == g
    return sc
