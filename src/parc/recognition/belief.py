"""The output of goal recognition: :class:`GoalBelief` (frozen), with its explanation."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["FLAG_FINISHED", "FLAG_REBUILT", "FLAG_TRUNCATED", "FLAG_UNKNOWN_SYMBOL", "GoalBelief", "PlanHypothesis"]

FLAG_REBUILT = "rebuilt"  # no particle matched the observation: the population was rebuilt
FLAG_UNKNOWN_SYMBOL = "unknown_symbol"  # the observation is not a terminal of the library
FLAG_FINISHED = "finished"  # the most probable hypotheses have completed their plan
FLAG_TRUNCATED = "truncated"  # a recursive plan was cut by the execution model's recursion bounds


@dataclass(frozen=True)
class PlanHypothesis:
    """One partial plan tree behind the estimate: its goal, probability and a readable tree."""

    goal: str
    probability: float
    tree: str
    performed: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "goal": self.goal,
            "probability": self.probability,
            "tree": self.tree,
            "performed": list(self.performed),
        }


@dataclass(frozen=True)
class GoalBelief:
    """P(goal | observations so far), the most probable next actions, and how it was obtained.

    ``goals`` and ``probabilities`` are aligned and cover every goal of the library (summing to 1).
    ``next_actions`` are the most probable next *true* actions, ``next_symbols`` the most probable next
    *observed* symbols (noise included), both as (symbol, probability) pairs, best first.

    >>> b = GoalBelief(("Tea", "Coffee"), (0.75, 0.25), (("Hold(mug)", 0.5),), n_observations=2)
    >>> b.top_goal, b.rank_of("Coffee"), b.probability("Tea")
    ('Tea', 2, 0.75)
    """

    goals: tuple[str, ...]
    probabilities: tuple[float, ...]
    next_actions: tuple[tuple[str, float], ...] = ()
    n_observations: int = 0
    next_symbols: tuple[tuple[str, float], ...] = ()
    time_ns: int | None = None
    flags: frozenset[str] = field(default_factory=frozenset)
    explanations: tuple[PlanHypothesis, ...] = ()
    info: Mapping[str, Any] = field(default_factory=dict)

    @property
    def top_goal(self) -> str:
        """The most probable goal (ties go to the goal listed first)."""
        best = max(range(len(self.goals)), key=lambda i: (self.probabilities[i], -i))
        return self.goals[best]

    def probability(self, goal: str) -> float:
        return self.probabilities[self.goals.index(goal)]

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.goals, self.probabilities, strict=True))

    def ranking(self) -> list[tuple[str, float]]:
        """Goals sorted by probability, best first (stable: ties keep library order)."""
        order = sorted(range(len(self.goals)), key=lambda i: (-self.probabilities[i], i))
        return [(self.goals[i], self.probabilities[i]) for i in order]

    def rank_of(self, goal: str) -> int:
        """1-based rank of ``goal``; tied goals share the best rank of their tie (optimistic) — use
        :meth:`rank_of_pessimistic` for the worst."""
        p = self.probability(goal)
        return 1 + sum(1 for q in self.probabilities if q > p + 1e-12)

    def rank_of_pessimistic(self, goal: str) -> int:
        p = self.probability(goal)
        return sum(1 for q in self.probabilities if q >= p - 1e-12)

    def explain(self) -> str:
        """The most probable partial plan trees behind the estimate, one per line."""
        if not self.explanations:
            return "(no explanation recorded)"
        return "\n".join(f"{h.probability:6.3f}  {h.goal}: {h.tree}" for h in self.explanations)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (used by ``--json`` output and the event log)."""
        return {
            "n_observations": self.n_observations,
            "time_ns": self.time_ns,
            "goals": self.as_dict(),
            "top_goal": self.top_goal,
            "next_actions": [[s, p] for s, p in self.next_actions],
            "next_symbols": [[s, p] for s, p in self.next_symbols],
            "flags": sorted(self.flags),
            "explanations": [h.to_dict() for h in self.explanations],
            "info": dict(self.info),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> GoalBelief:
        goals = d["goals"]
        return cls(
            tuple(goals),
            tuple(float(v) for v in goals.values()),
            tuple((str(s), float(p)) for s, p in d.get("next_actions", [])),
            int(d.get("n_observations", 0)),
            tuple((str(s), float(p)) for s, p in d.get("next_symbols", [])),
            d.get("time_ns"),
            frozenset(d.get("flags", [])),
            tuple(
                PlanHypothesis(h["goal"], float(h["probability"]), h["tree"], tuple(h.get("performed", [])))
                for h in d.get("explanations", [])
            ),
            dict(d.get("info", {})),
        )
