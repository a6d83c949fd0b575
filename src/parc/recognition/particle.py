"""The Massardi particle filter (paper §III-B; Massardi, Gravel & Beaudry, ICAPS 2019), done right.

Each particle is a partial plan tree with delayed commitment (an execution state of
:class:`~parc.plan.execution.ExecutionModel`: an OR choice is drawn from the decision model only when its
node is first expanded, eq. 3) together with its **last emitted symbol**, drawn by expanding one
low-level action and applying the noise model to it:

- correct → the action itself; **mislabeled** → a symbol of the action's confusion distribution (the
  authors' code discards this and emits the true action; here the particle emits the drawn symbol);
- **missing** → the action happens unobserved and the particle expands again;
- **extraneous** → a symbol of the extraneous distribution, the true action kept pending for the next
  expansion (the authors' solver aborts on it).

Per observation ``o``
    1. keep the particles whose last emitted symbol is ``o`` (their state moves past the emission);
    2. refill the population to ``N`` by copying survivors uniformly with replacement;
    3. advance **all** particles (survivors and copies — the PARC system's variant forgets the survivors)
       by drawing their next emitted symbol; particles are thereby grouped by emitted symbol.

``P(goal)`` is the share of particles per goal after step 2; the next observed symbols and the true
actions behind them are the shares of the emissions drawn in step 3.

Representation
    The population is a vector of ``N`` interned state ids plus the ``N`` drawn events; a step is a
    handful of vectorised numpy operations over compiled event tables
    (:class:`~parc.recognition.compiled.CompiledModel`), whatever the number of distinct states.

No particle matches (flag ``rebuilt``)
    The population before ``o`` (states consistent with ``o_1..o_{t-1}``) is resampled *through* each
    state's exact next-emission distribution conditioned on ``o``: ``N`` particles drawn from
    ``Σ_x share(x) · P(emit o, go to x' | x)`` (missing chains included). This is the same population
    the filter would have had with infinitely many emission draws, so it stays consistent with the whole
    history. If ``o`` is impossible from every state (probability 0: only without noise), the
    population is kept, re-advanced, and the belief is flagged ``unexplained`` as well.

Unknown symbols (not terminals of the library) are uninformative: the belief is carried over, flagged
``unknown_symbol``, with one :class:`~parc.recognition.compiled.RecognitionWarning` per symbol.

Anytime
    With ``budget_ms``, ``n_particles`` is the maximum population and the filter starts with
    ``min(n_particles, 1000)``. After every observation it measures the wall time of that step and sets
    the population for the next one to ``clamp(N · 0.8 · budget / elapsed, min_particles, n_particles)``
    (at most doubling per step); the population is resized during the refill (step 2), and the adapted
    size is kept across :meth:`reset`. The counts used are in ``belief.info``. Timing
    makes such runs non-reproducible; without ``budget_ms`` a seeded run is reproducible exactly.

>>> from parc.plan.library import PlanLibrary, Rule
>>> lib = PlanLibrary(("a", "b", "c"), ("X", "Y"), ("X", "Y"),
...                   (Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("a", "c"), ((0, 1),))))
>>> pf = ParticleFilterRecognizer(lib, n_particles=500, seed=1)
>>> pf.observe("a").next_actions[0][1] > 0.3
True
>>> pf.observe("c").top_goal
'Y'
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from parc.plan.execution import ExecState, ExecutionModel
from parc.plan.library import PlanLibrary
from parc.recognition.belief import FLAG_FINISHED, FLAG_REBUILT, FLAG_UNKNOWN_SYMBOL, GoalBelief
from parc.recognition.compiled import (
    FLAG_UNEXPLAINED,
    CompiledModel,
    IntArray,
    make_belief,
    warn_unknown,
)

__all__ = ["ParticleFilterRecognizer"]


class ParticleFilterRecognizer:
    """Online goal recognition with the Massardi particle filter (see the module docstring).

    Parameters
        ``n_particles``: population size (the maximum with ``budget_ms``); ``budget_ms``: per-observation
        time budget that adapts the population; ``min_particles``: the floor of that adaptation;
        ``seed``: an int, a :class:`numpy.random.Generator` or None (with an int, :meth:`reset` restarts
        the same random stream, so ``recognize`` twice gives the same beliefs); ``execution``: the
        execution model (default ``ExecutionModel(library, sequential_goals=sequential_goals)``);
        ``top_k``, ``explain_k``: next actions / plan trees listed in the belief;
        ``max_cached_states``: bound on the compiled state tables (rebuilt with the live states when
        exceeded, so memory stays flat on endless streams); ``stratified`` (default True): draw the
        emissions of the particles of one state stratified and the refill copies systematically — every
        particle still follows the model's law, with less Monte Carlo noise (measured: about 30 % lower
        posterior error at 1,000 particles on paper-exp2 with the paper's noise); False gives the plain
        independent draws of the authors' scheme.
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        n_particles: int = 1000,
        budget_ms: float | None = None,
        seed: int | np.random.Generator | None = None,
        execution: ExecutionModel | None = None,
        top_k: int = 3,
        explain_k: int = 3,
        sequential_goals: bool = False,
        min_particles: int = 50,
        max_cached_states: int = 200_000,
        stratified: bool = True,
    ) -> None:
        if n_particles < 1:
            msg = f"n_particles: expected at least 1 particle, found {n_particles}"
            raise ValueError(msg)
        if budget_ms is not None and not budget_ms > 0:
            msg = f"budget_ms: expected a positive time budget in milliseconds, found {budget_ms}"
            raise ValueError(msg)
        if execution is None:
            execution = ExecutionModel(library, sequential_goals=sequential_goals)
        elif execution.library is not library and execution.library != library:
            msg = "ParticleFilterRecognizer: the execution model was built for another library"
            raise ValueError(msg)
        elif sequential_goals and not execution.sequential_goals:
            msg = (
                "ParticleFilterRecognizer: sequential_goals=True, but the execution model given has sequential_goals=False "
                "(set it on the ExecutionModel)"
            )
            raise ValueError(msg)
        self.library = library
        self.execution = execution
        self.n_particles = n_particles
        self.budget_ms = budget_ms
        self.min_particles = max(1, min(min_particles, n_particles))
        self.top_k = top_k
        self.explain_k = explain_k
        self.stratified = stratified
        self._seed = seed
        self._cm = CompiledModel(execution, max_states=max_cached_states)
        self._unknown: set[str] = set()
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        # with a budget, start from a modest population and let the measured step time adapt it; the
        # adapted size survives reset() (it is a property of the machine, not of the observed person)
        self._n_target = n_particles if budget_ms is None else min(n_particles, max(self.min_particles, 1000))
        self.reset()

    # -- public API -----------------------------------------------------------------------------
    def reset(self) -> None:
        if not isinstance(self._seed, np.random.Generator):
            self._rng = np.random.default_rng(self._seed)
        cm = self._cm
        n = self._n_target
        ids, p = cm.initial()
        # stratified start: floor(N·prior) particles per goal, the remainder drawn from the priors
        base = np.floor(n * p).astype(np.int64)
        rest = n - int(base.sum())
        if rest > 0:
            base += self._rng.multinomial(rest, p / p.sum())
        self._pop: IntArray = np.repeat(ids, base)
        self._n = 0
        self._drawn = cm.advance(self._pop, self._rng, stratified=self.stratified)
        self._belief = self._make(None, frozenset(), {"survivors": n})

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    @property
    def population(self) -> list[tuple[ExecState, int]]:
        """Distinct states of the current population with their particle counts, largest first."""
        u, c = np.unique(self._pop, return_counts=True)
        order = np.argsort(-c, kind="stable")
        return [(self._cm.states[int(u[j])], int(c[j])) for j in order.tolist()]

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        t0 = time.perf_counter()
        cm = self._cm
        rng = self._rng
        self._n += 1
        o = cm.symbol_index.get(symbol)
        if o is None:
            warn_unknown(symbol, self._unknown, self.library.name)
            keep = self._belief.flags & {FLAG_FINISHED}
            self._belief = dataclasses.replace(
                self._belief, n_observations=self._n, time_ns=time_ns, flags=keep | {FLAG_UNKNOWN_SYMBOL}
            )
            return self._belief
        n = self._n_target
        drawn = self._drawn
        match = drawn >= 0
        match[match] = cm.sym[drawn[match]] == o
        surv = cm.nxt[drawn[match]]
        m = len(surv)
        flags: frozenset[str] = frozenset()
        if m == 0:
            pop, flags = self._rebuild(o, n)
        elif m < n:
            pop = self._refill(surv, m, n, rng)
        elif m > n:
            pop = surv[rng.choice(m, n, replace=False)]
        else:
            pop = surv
        if cm.over_capacity():
            remap = cm.rebuild(np.unique(pop).tolist())
            lookup = np.array(sorted(remap), dtype=np.int64)
            new = np.array([remap[k] for k in lookup.tolist()], dtype=np.int64)
            pop = new[np.searchsorted(lookup, pop)]
        self._pop = pop
        self._drawn = cm.advance(pop, rng, stratified=self.stratified)
        info = {"survivors": m}
        self._belief = self._make(time_ns, flags, info)
        if self.budget_ms is not None:
            self._adapt(time.perf_counter() - t0)
        return self._belief

    # -- internals ------------------------------------------------------------------------------
    def _refill(self, surv: IntArray, m: int, n: int, rng: np.random.Generator) -> IntArray:
        """Keep the ``m`` survivors and add ``n - m`` copies of them, each survivor equally likely."""
        if not self.stratified:
            return np.concatenate((surv, surv[rng.integers(0, m, n - m)]))
        # systematic: the copies are evenly spaced over the survivors (sorted, so equal states group)
        surv = np.sort(surv)
        picks = ((np.arange(n - m) + rng.random()) * (m / (n - m))).astype(np.int64)
        return np.concatenate((surv, surv[np.minimum(picks, m - 1)]))

    def _rebuild(self, o: int, n: int) -> tuple[IntArray, frozenset[str]]:
        cm = self._cm
        ids, c = np.unique(self._pop, return_counts=True)
        occ = cm.closure(ids.astype(np.int64), c.astype(np.float64))
        nxt, w = cm.emit(*occ, o)
        total = float(w.sum())
        if total <= 0:
            return self._pop, frozenset({FLAG_REBUILT, FLAG_UNEXPLAINED})
        counts = self._rng.multinomial(n, w / total)
        return np.repeat(nxt, counts), frozenset({FLAG_REBUILT})

    def _adapt(self, elapsed_s: float) -> None:
        assert self.budget_ms is not None
        n = self._n_target
        target = n * 0.8 * (self.budget_ms / 1000.0) / max(elapsed_s, 1e-9)
        self._n_target = int(max(self.min_particles, min(self.n_particles, 2 * n, target)))

    def _make(self, time_ns: int | None, flags: frozenset[str], info: dict[str, int]) -> GoalBelief:
        cm = self._cm
        pop, drawn = self._pop, self._drawn
        n = len(pop)
        nstates = cm.n_states
        if nstates <= 4 * n + 4096:
            counts = np.bincount(pop, minlength=nstates)
            ids = np.flatnonzero(counts)
            w = counts[ids].astype(np.float64)
        else:
            u, c = np.unique(pop, return_counts=True)
            ids, w = u.astype(np.int64), c.astype(np.float64)
        d = drawn[drawn >= 0]
        t = cm.n_terminals
        sym = cm.sym[d]
        by_sym = np.bincount(sym + 1, minlength=t + 1).astype(np.float64)
        act = cm.act[d]
        by_act = np.bincount(act[act >= 0], minlength=t).astype(np.float64)
        return make_belief(
            cm,
            ids,
            w,
            (by_sym[1:], by_act, float(by_sym[0])),
            n_observations=self._n,
            time_ns=time_ns,
            flags=flags,
            info={"recognizer": "particle", "n_particles": n, "n_distinct": len(ids), **info},
            top_k=self.top_k,
            explain_k=self.explain_k,
        )
