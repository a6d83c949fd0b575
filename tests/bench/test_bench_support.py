"""Helpers for the benchmark harness tests: a toy plan library and a tiny seeded GoalRecognizer.

The toy recognizer scores goals by how many observed symbols their plans can produce, with a little
seeded jitter (so that seeds matter, like a particle filter's). Used as ``test_bench_support:toy``.
"""

from __future__ import annotations

import numpy as np

from conftest import TOY
from parc.plan.library import PlanLibrary
from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import GoalBelief

__all__ = ["TOY", "InterruptingRecognizer", "ToyRecognizer", "interrupting", "toy"]


def _reachable(lib: PlanLibrary, symbol: str) -> set[str]:
    if lib.is_terminal(symbol):
        return {symbol}
    out: set[str] = set()
    for r in lib.rules_for(symbol):
        for c in r.children:
            out |= _reachable(lib, c)
    return out


class ToyRecognizer:
    """P(goal) ∝ prior · Π_obs (0.8 if the goal can produce the symbol else 0.2) · jitter."""

    def __init__(self, library: PlanLibrary, *, seed: int | None = None, jitter: float = 0.05) -> None:
        self.library = library
        self.jitter = jitter
        self._seed = seed
        self._reach = [_reachable(library, g) for g in library.goals]
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self._seed = seed
        self._rng = np.random.default_rng(self._seed)
        self._log = np.log(np.asarray(self.library.goal_priors, dtype=float))
        self._seen: list[str] = []
        self._belief = self._make()

    def _make(self) -> GoalBelief:
        p = np.exp(self._log - self._log.max())
        p /= p.sum()
        top = int(np.argmax(p))
        todo = sorted(self._reach[top] - set(self._seen)) or sorted(self._reach[top])
        nxt = tuple((a, 1.0 / len(todo)) for a in todo)
        return GoalBelief(tuple(self.library.goals), tuple(float(x) for x in p), nxt, len(self._seen))

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        like = np.array([0.8 if symbol in r else 0.2 for r in self._reach])
        like *= 1.0 + self.jitter * self._rng.random(len(like))
        self._log = self._log + np.log(like)
        self._seen.append(symbol)
        self._belief = self._make()
        return self._belief


def toy(library: PlanLibrary, *, seed: int | None = None, jitter: float = 0.05) -> ToyRecognizer:
    """The factory used in recognizer specs (``test_bench_support:toy``)."""
    return ToyRecognizer(library, seed=seed, jitter=jitter)


def test_toy_recognizer_is_a_goal_recognizer() -> None:
    rec = toy(TOY, seed=1)
    assert isinstance(rec, GoalRecognizer)
    b = rec.observe("d")
    assert abs(sum(b.probabilities) - 1) < 1e-9
    assert b.top_goal in ("G2", "G3")


INTERRUPT_AFTER = {"trials": -1}  # trials (resets with a seed) before the interrupting recognizer raises


class InterruptingRecognizer(ToyRecognizer):
    """The toy recognizer, but it raises KeyboardInterrupt (as Ctrl-C would) after ``INTERRUPT_AFTER`` trials."""

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            INTERRUPT_AFTER["trials"] -= 1
            if INTERRUPT_AFTER["trials"] < 0:
                raise KeyboardInterrupt
        super().reset(seed)


def interrupting(library: PlanLibrary, *, seed: int | None = None) -> ToyRecognizer:
    """``test_bench_support:interrupting``: a toy recognizer interrupted part-way through a run."""
    return InterruptingRecognizer(library, seed=seed)
