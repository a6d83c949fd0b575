"""The output of goal recognition: :class:`GoalBelief` (frozen), with its explanation; :class:`BeliefBlock`, the
beliefs of a block of observations kept as columns."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, overload

__all__ = ["FLAG_FINISHED", "FLAG_REBUILT", "FLAG_TRUNCATED", "FLAG_UNKNOWN_SYMBOL", "BeliefBlock", "GoalBelief", "PlanHypothesis"]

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

    def with_info(self, info: Mapping[str, Any]) -> GoalBelief:
        """This belief with ``info`` in place of its own: ``dataclasses.replace(self, info=info)`` without the
        constructor's per-field work (a quarter of its cost; the ``auto`` recognizer tags every belief so)."""
        new = object.__new__(GoalBelief)
        new.__dict__.update(self.__dict__)
        new.__dict__["info"] = info
        return new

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


class BeliefBlock(Sequence[GoalBelief]):
    """The beliefs after each observation of a block, kept as the compiled step's columns and built on access:
    ``block[j]`` is the :class:`GoalBelief` ``observe`` would have returned (the same values; built once, kept).
    A writer that only needs the numbers reads the columns (:func:`parc.events.block_lines`) and never builds
    the objects. Made by :meth:`parc.recognition.exact.ExactRecognizer.observe_block`.

    Columns, one row per observation: ``g`` (P(goal), rows × goals), ``act_idx``/``act_val`` and
    ``sym_idx``/``sym_val`` (the top next actions and symbols: indices into ``terminals``, -1 where fewer
    positive masses), ``unexplained`` and ``finished`` (bool flags), ``n_states`` (the posterior's support),
    ``log_evidence``, ``p_finished``, ``p_end``; ``truncated`` (the flag on every row), ``n0`` (observations
    before the first row), ``info_extra`` (appended to every belief's ``info``), ``recognizer`` (``info``'s name).
    """

    def __init__(self, **columns: Any) -> None:
        self.goals: tuple[str, ...] = columns["goals"]
        self.terminals: tuple[str, ...] = columns["terminals"]
        self.recognizer: str = columns["recognizer"]
        self.n0: int = columns["n0"]
        self.time_ns: int | None = columns["time_ns"]
        self.truncated: bool = columns["truncated"]
        self.info_extra: Mapping[str, Any] = columns["info_extra"]
        self.g, self.act_idx, self.act_val = columns["g"], columns["act_idx"], columns["act_val"]
        self.sym_idx, self.sym_val = columns["sym_idx"], columns["sym_val"]
        self.unexplained, self.finished = columns["unexplained"], columns["finished"]
        self.n_states, self.p_finished, self.p_end = columns["n_states"], columns["p_finished"], columns["p_end"]
        self.log_evidence: list[float] = columns["log_evidence"]
        self._built: dict[int, GoalBelief] = {}

    def __len__(self) -> int:
        return len(self.log_evidence)

    @overload
    def __getitem__(self, j: int) -> GoalBelief: ...

    @overload
    def __getitem__(self, j: slice) -> list[GoalBelief]: ...

    def __getitem__(self, j: int | slice) -> GoalBelief | list[GoalBelief]:
        if isinstance(j, slice):
            return [self[i] for i in range(*j.indices(len(self)))]
        m = len(self)
        if j < 0:
            j += m
        if not 0 <= j < m:
            raise IndexError(j)
        b = self._built.get(j)
        if b is None:
            b = self._built[j] = self._build(j)
        return b

    def _build(self, j: int) -> GoalBelief:
        flags: frozenset[str] = frozenset()
        if self.unexplained[j]:
            flags = flags | {"unexplained"}
        f = float(self.p_finished[j])
        if f > 0.5:
            flags = flags | {FLAG_FINISHED}
        if self.truncated:
            flags = flags | {FLAG_TRUNCATED}
        terms = self.terminals
        acts = tuple([(terms[i], v) for i, v in zip(self.act_idx[j].tolist(), self.act_val[j].tolist(), strict=True) if i >= 0])
        syms = tuple([(terms[i], v) for i, v in zip(self.sym_idx[j].tolist(), self.sym_val[j].tolist(), strict=True) if i >= 0])
        info = {"recognizer": self.recognizer, "n_states": int(self.n_states[j]), "log_evidence": self.log_evidence[j],
                "p_finished": f, "p_end": float(self.p_end[j]), **self.info_extra}  # fmt: skip
        return GoalBelief(self.goals, tuple(self.g[j].tolist()), acts, self.n0 + j + 1, syms, self.time_ns, flags, (), info)


_new = object.__new__


def fast_hypothesis(goal: str, probability: float, tree: str, performed: tuple[str, ...]) -> PlanHypothesis:
    """``PlanHypothesis(goal, probability, tree, performed)`` without the frozen dataclass's per-field
    ``object.__setattr__`` (the same object: equal, the same ``repr`` and hash; half the cost: the exact
    recognizer's live path builds three per observation)."""
    h = _new(PlanHypothesis)
    d = h.__dict__  # (item by item: a third less than ``update`` of keyword arguments, the same dict)
    d["goal"] = goal
    d["probability"] = probability
    d["tree"] = tree
    d["performed"] = performed
    return h


def fast_belief(
    goals: tuple[str, ...], probabilities: tuple[float, ...], next_actions: tuple[tuple[str, float], ...],
    n_observations: int, next_symbols: tuple[tuple[str, float], ...], time_ns: int | None, flags: frozenset[str],
    explanations: tuple[PlanHypothesis, ...], info: Mapping[str, Any],
) -> GoalBelief:  # fmt: skip
    """``GoalBelief(...)`` of these fields (all given), built as :func:`fast_hypothesis` builds a hypothesis."""
    b = _new(GoalBelief)
    d = b.__dict__
    d["goals"] = goals
    d["probabilities"] = probabilities
    d["next_actions"] = next_actions
    d["n_observations"] = n_observations
    d["next_symbols"] = next_symbols
    d["time_ns"] = time_ns
    d["flags"] = flags
    d["explanations"] = explanations
    d["info"] = info
    return b
