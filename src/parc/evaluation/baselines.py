"""Data-driven baselines for goal recognition, trained on labelled traces.

Both are generative classifiers over the *observed* symbols (they know nothing of the plan library but its
goals and terminals) and behave like recognizers: one belief per observation, with a prediction of the
next observed symbol.

- :class:`MarkovBaseline` — per goal, a first-order Markov chain ``P(o_1 | g) Π P(o_t | o_{t-1}, g)``;
- :class:`NaiveBayesBaseline` — per goal, a unigram model ``Π P(o_t | g)`` (bag of symbols).

Every distribution is estimated with add-``k`` (Lidstone) smoothing over the vocabulary (the library's
terminals, the training symbols, and one bucket for symbols never seen), and the goal prior from the goal
counts of the training traces, also smoothed: ``P(g) = (n_g + k) / (n + k·|G|)``.

>>> from parc.evaluation.traces import LabelledTrace
>>> train = [LabelledTrace("A", ("a", "b")), LabelledTrace("B", ("b", "a"))]
>>> m = MarkovBaseline(("A", "B"), ("a", "b"), train, smoothing=0.1)
>>> m.observe("a").top_goal
'A'
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np
import numpy.typing as npt

from parc.evaluation.traces import LabelledTrace
from parc.recognition.belief import GoalBelief

__all__ = ["BASELINES", "MarkovBaseline", "NaiveBayesBaseline", "make_baseline"]

FloatArray = npt.NDArray[np.float64]
UNKNOWN = "<unknown>"


class _Baseline:
    """Shared parts: vocabulary, smoothed goal prior, belief bookkeeping."""

    label = "baseline"

    def __init__(
        self, goals: Sequence[str], terminals: Sequence[str], train: Sequence[LabelledTrace], *, smoothing: float
    ) -> None:
        if not smoothing > 0:
            msg = f"smoothing: expected k > 0 for add-k smoothing, found {smoothing}"
            raise ValueError(msg)
        self.goals = tuple(goals)
        vocab = list(dict.fromkeys([*terminals, *(s for t in train for s in t.observed)]))
        vocab.append(UNKNOWN)
        self.vocabulary = tuple(vocab)
        self._sym = {s: i for i, s in enumerate(vocab)}
        self.k = smoothing
        gi = {g: i for i, g in enumerate(self.goals)}
        n_g = np.zeros(len(self.goals))
        for t in train:
            if t.goal in gi:
                n_g[gi[t.goal]] += 1
        self._log_prior = np.log((n_g + smoothing) / (n_g.sum() + smoothing * len(self.goals)))
        self._fit([t for t in train if t.goal in gi], gi)
        self.reset()

    def _fit(self, train: Sequence[LabelledTrace], gi: dict[str, int]) -> None:
        raise NotImplementedError

    def index(self, symbol: str) -> int:
        return self._sym.get(symbol, len(self.vocabulary) - 1)

    def reset(self) -> None:
        self._log = self._log_prior.copy()
        self._last = -1
        self._n = 0
        self._belief = self._make()

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    def _next_dist(self) -> FloatArray:
        """Per goal (rows), the distribution of the next observed symbol."""
        raise NotImplementedError

    def _update(self, o: int) -> None:
        raise NotImplementedError

    def _make(self) -> GoalBelief:
        z = self._log - self._log.max()
        p = np.exp(z)
        p /= p.sum()
        nxt = p @ self._next_dist()
        nxt[-1] = 0.0  # never predict the unknown bucket
        order = np.argsort(-nxt, kind="stable")[:3]
        pairs = tuple((self.vocabulary[i], float(nxt[i] / nxt.sum())) for i in order.tolist())
        return GoalBelief(
            self.goals,
            tuple(p.tolist()),
            next_actions=pairs,
            n_observations=self._n,
            next_symbols=pairs,
            info={"recognizer": self.label},
        )

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        o = self.index(symbol)
        self._update(o)
        self._last = o
        self._n += 1
        self._belief = self._make()
        return self._belief


class MarkovBaseline(_Baseline):
    """Per-goal first-order Markov chain over observed symbols, add-k smoothed (see the module doc)."""

    label = "markov"

    def _fit(self, train: Sequence[LabelledTrace], gi: dict[str, int]) -> None:
        v, k = len(self.vocabulary), self.k
        first = np.zeros((len(self.goals), v))
        trans = np.zeros((len(self.goals), v, v))
        for t in train:
            g = gi[t.goal]
            ids = [self.index(s) for s in t.observed]
            if ids:
                first[g, ids[0]] += 1
            for a, b in pairwise(ids):
                trans[g, a, b] += 1
        self._first = (first + k) / (first.sum(axis=1, keepdims=True) + k * v)
        self._trans = (trans + k) / (trans.sum(axis=2, keepdims=True) + k * v)
        self._log_first = np.log(self._first)
        self._log_trans = np.log(self._trans)

    def _next_dist(self) -> FloatArray:
        if self._last < 0:
            return np.asarray(self._first, dtype=np.float64)
        return np.asarray(self._trans[:, self._last, :], dtype=np.float64)

    def _update(self, o: int) -> None:
        self._log = self._log + (self._log_first[:, o] if self._last < 0 else self._log_trans[:, self._last, o])


class NaiveBayesBaseline(_Baseline):
    """Per-goal unigram (bag-of-symbols) naive Bayes, add-k smoothed (see the module doc)."""

    label = "naive-bayes"

    def _fit(self, train: Sequence[LabelledTrace], gi: dict[str, int]) -> None:
        v, k = len(self.vocabulary), self.k
        counts = np.zeros((len(self.goals), v))
        for t in train:
            for s in t.observed:
                counts[gi[t.goal], self.index(s)] += 1
        self._uni = (counts + k) / (counts.sum(axis=1, keepdims=True) + k * v)
        self._log_uni = np.log(self._uni)

    def _next_dist(self) -> FloatArray:
        return np.asarray(self._uni, dtype=np.float64)

    def _update(self, o: int) -> None:
        self._log = self._log + self._log_uni[:, o]


BASELINES: dict[str, type[_Baseline]] = {"markov": MarkovBaseline, "naive-bayes": NaiveBayesBaseline}


def make_baseline(
    name: str, goals: Sequence[str], terminals: Sequence[str], train: Sequence[LabelledTrace], *, smoothing: float = 1.0
) -> _Baseline:
    """A trained baseline by name (``markov`` or ``naive-bayes``)."""
    return BASELINES[name](goals, terminals, train, smoothing=smoothing)
