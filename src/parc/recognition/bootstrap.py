"""The paper's particle filter (``proposal="bootstrap"``; PARC §III-B, Massardi, Gravel & Beaudry 2019).

Each particle is a partial plan tree with delayed commitment (an execution state) together with its
**last emitted symbol**, drawn by expanding one low-level action and applying the noise model to it
(correct; mislabeled: a symbol of the action's confusion distribution; missing: the action happens
unobserved and the particle expands again; extraneous: a symbol of the extraneous distribution, the true
action kept pending).

Per observation ``o``
    1. keep the particles whose last emitted symbol is ``o`` (their state moves past the emission);
    2. refill the population to ``N`` by copying survivors uniformly with replacement (systematically
       with ``stratified=True``);
    3. advance **all** particles by drawing their next emitted symbol.

``P(goal)`` is the share of particles per goal after step 2; the next observed symbols and the true
actions behind them are the shares of the emissions drawn in step 3.

Losing a goal for good (the paper's behaviour, kept)
    A goal whose particles all draw another symbol than ``o`` gets probability 0 and, since particles are
    only copied from survivors, never comes back — even if later observations make it by far the most
    likely (seen on real data: 18 of 140 traces end on the wrong goal at N = 1000). This is the paper's
    filter, kept as the reference; :class:`~parc.recognition.adapted.AdaptedFilter` (the default) weighs
    every state by its exact emission probability instead and cannot lose a hypothesis that way.

No particle matches (flag ``rebuilt``)
    The population before ``o`` is resampled *through* each state's exact next-emission law conditioned
    on ``o`` (missing chains included). If ``o`` is impossible from every state (probability 0: only
    without noise), the population is kept, re-advanced, and the belief is flagged ``unexplained`` too.
"""

from __future__ import annotations

import numpy as np

from parc.plan.execution import ExecState
from parc.recognition.belief import FLAG_REBUILT, GoalBelief
from parc.recognition.compiled import FLAG_UNEXPLAINED, IntArray
from parc.recognition.filtering import ParticleFilterBase
from parc.recognition.kernels import bootstrap_enabled

__all__ = ["BootstrapFilter"]


class BootstrapFilter(ParticleFilterBase):
    """The paper's keep-the-matching-particles filter (see the module docstring); N equal particles."""

    proposal = "bootstrap"

    def __init__(self, *args: object, fast: bool | None = None, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        # the compiled kernels (numba, the `fast` extra; parc.recognition.kernels_bootstrap) where they import:
        # the same draws and posteriors as the numpy path, bit for bit; False: the numpy path
        self._fast = bootstrap_enabled() if fast is None else bool(fast) and bootstrap_enabled()
        self._pop: IntArray = np.zeros(0, dtype=np.int64)
        self._drawn: IntArray = np.zeros(0, dtype=np.int64)
        self.reset()

    @property
    def population(self) -> list[tuple[ExecState, float]]:
        """Distinct states of the population with their particle counts, largest first."""
        u, c = np.unique(self._pop, return_counts=True)
        order = np.argsort(-c, kind="stable")
        return [(self.model.state_of(int(u[j])), int(c[j])) for j in order.tolist()]

    def _start(self) -> GoalBelief:
        cm, n = self.model, self._n_target
        ids, p = cm.initial()
        # stratified start: floor(N·prior) particles per goal, the remainder drawn from the priors
        base = np.floor(n * p).astype(np.int64)
        rest = n - int(base.sum())
        if rest > 0:
            base += self._rng.multinomial(rest, p / p.sum())
        self._pop = np.repeat(ids, base)
        self._drawn = self._advance(self._pop)
        return self._make(None, frozenset(), {"survivors": n})

    def _step(self, o: int, time_ns: int | None) -> GoalBelief:
        cm, rng, n = self.model, self._rng, self._n_target
        if self._fast:
            surv = cm.survivors_bootstrap(self._drawn, o)
        else:
            sym, _, nxt = cm.event_fields(self._drawn)
            surv = nxt[sym == o]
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
        self._pop = cm.compact(pop)
        self._drawn = self._advance(self._pop)
        return self._make(time_ns, flags, {"survivors": m})

    def _advance(self, pop: IntArray) -> IntArray:
        """Every particle's next emission (:meth:`CompiledModel.advance`, compiled where it can be)."""
        if self._fast:
            return self.model.advance_bootstrap(pop, self._rng, stratified=self.stratified)
        return self.model.advance(pop, self._rng, stratified=self.stratified)

    def _refill(self, surv: IntArray, m: int, n: int, rng: np.random.Generator) -> IntArray:
        """Keep the ``m`` survivors and add ``n - m`` copies of them, each survivor equally likely."""
        if not self.stratified:
            return np.concatenate((surv, surv[rng.integers(0, m, n - m)]))
        # systematic: the copies are evenly spaced over the survivors (sorted, so equal states group)
        # (by canonical key: independent of the ids)
        cm = self.model
        surv = cm.canonical_sorted_bootstrap(surv) if self._fast else surv[cm.canonical_order(surv)]
        picks = ((np.arange(n - m) + rng.random()) * (m / (n - m))).astype(np.int64)
        return np.concatenate((surv, surv[np.minimum(picks, m - 1)]))

    def _rebuild(self, o: int, n: int) -> tuple[IntArray, frozenset[str]]:
        cm = self.model
        ids, c = np.unique(self._pop, return_counts=True)
        occ = cm.closure(ids.astype(np.int64), c.astype(np.float64))
        nxt, w = cm.emit(*occ, o)
        canon = cm.canonical_order(nxt)
        nxt, w = nxt[canon], w[canon]
        total = float(w.sum())
        if total <= 0:
            return self._pop, frozenset({FLAG_REBUILT, FLAG_UNEXPLAINED})
        counts = self._rng.multinomial(n, w / total)
        return np.repeat(nxt, counts), frozenset({FLAG_REBUILT})

    def _make(self, time_ns: int | None, flags: frozenset[str], info: dict[str, int]) -> GoalBelief:
        cm = self.model
        if self._fast:
            ids, w = cm.counts_bootstrap(self._pop)
            prediction = cm.emission_counts_bootstrap(self._drawn)
        else:
            u, c = np.unique(self._pop, return_counts=True)
            ids, w = u.astype(np.int64), c.astype(np.float64)
            sym, act, _ = cm.event_fields(self._drawn)
            t = cm.n_terminals
            loud = sym >= -1  # an emission or "the stream ends"; -3: no emission drawn
            by_sym = np.bincount(sym[loud] + 1, minlength=t + 1).astype(np.float64)
            by_act = np.bincount(act[act >= 0], minlength=t).astype(np.float64)
            prediction = (by_sym[1:], by_act, float(by_sym[0]))
        return self._belief_of(
            ids,
            w,
            prediction,
            time_ns,
            flags,
            {"n_particles": len(self._pop), "n_distinct": len(ids), **info},
        )
