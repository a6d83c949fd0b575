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

Proposals (``proposal=``)
    ``"bootstrap"`` is the paper's scheme above. ``"adapted"`` is the fully adapted (optimal-proposal)
    particle filter of the same generative model: the compiled tables give every distinct state's exact
    next-emission law, so instead of drawing one emission per particle and keeping the lucky ones, each
    distinct state ``x`` of the population (with its share) is weighted by ``P(emit o | x)`` (missing chains
    folded in: the emission is Rao-Blackwellised) and its successors by ``P(emit o, go to x' | x)``; ``N``
    particles are then resampled from ``Σ_x share(x) · P(emit o, go to x' | x)`` (systematically with
    ``stratified=True``, multinomially otherwise). This is exactly "resample the ancestors by ``P(o | x)``
    and move each through the emission law conditioned on ``o``", with the ancestor summed out. ``P(goal)``
    is read from those weights before resampling, and the next observed symbols / true actions from the
    exact next-emission law of each particle's state, so only the resampling of states adds Monte Carlo
    error. No particle can miss the observation, so ``rebuilt`` never occurs; an observation impossible from
    every state keeps the population and flags ``unexplained``.

Resampling (``resampling=``, adapted proposal only)
    ``"systematic"``: the population is ``N`` particles, as above. ``"optimal"`` (the default): the
    population is at most ``N`` distinct states with weights (Fearnhead & Clifford 2003): the successors
    of each weighted state by an event that emits ``o`` at once are enumerated exactly, the mass reaching
    ``o`` after missed actions is drawn (``ceil(N · its share)`` particles moved as above), and the distinct
    successors are cut back to ``N``: those with weight ``>= c`` (``Σ min(1, w/c) = N``) are kept with
    their weight, the others resampled systematically (each at most once) with weight ``c``. ``P(goal)`` is
    the weight share per goal. A step that reaches at most ``N`` distinct states is exact.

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

import time

import numpy as np
import numpy.typing as npt

from parc.plan.execution import ExecState, ExecutionModel
from parc.plan.library import PlanLibrary
from parc.recognition.belief import FLAG_REBUILT, GoalBelief
from parc.recognition.compiled import (
    FLAG_UNEXPLAINED,
    SILENT,
    CompiledModel,
    FloatArray,
    IntArray,
    make_belief,
    resolve_execution,
    unknown_symbol_belief,
)

__all__ = ["DEFAULT_PROPOSAL", "DEFAULT_RESAMPLING", "PROPOSALS", "RESAMPLINGS", "ParticleFilterRecognizer"]

PROPOSALS = ("bootstrap", "adapted")
# "adapted" measured better at equal N and within the time targets (docs/recognition.md, docs/benchmarks.md)
DEFAULT_PROPOSAL = "adapted"
RESAMPLINGS = ("systematic", "optimal")
# "optimal" measured closer to exact at equal N and within the time targets (docs/recognition.md, "Resampling")
DEFAULT_RESAMPLING = "optimal"
CLOSURE_TOL = (
    1e-6  # adapted proposal: relative silent (missing-chain) mass left out of a step, far below its Monte Carlo error
)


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
        independent draws of the authors' scheme (and multinomial resampling with ``proposal="adapted"``);
        ``proposal``: ``"bootstrap"`` (default: the paper's keep-the-matching-particles scheme,
        unchanged) or ``"adapted"`` (the fully adapted filter, see the module docstring);
        ``resampling``: ``"optimal"`` (default: weighted distinct states, Fearnhead-Clifford) or
        ``"systematic"`` (``N`` equally weighted particles); used by ``proposal="adapted"`` only.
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
        proposal: str = DEFAULT_PROPOSAL,
        resampling: str = DEFAULT_RESAMPLING,
    ) -> None:
        if proposal not in PROPOSALS:
            msg = f"proposal: expected one of {', '.join(map(repr, PROPOSALS))}, found {proposal!r}"
            raise ValueError(msg)
        if resampling not in RESAMPLINGS:
            msg = f"resampling: expected one of {', '.join(map(repr, RESAMPLINGS))}, found {resampling!r}"
            raise ValueError(msg)
        if n_particles < 1:
            msg = f"n_particles: expected at least 1 particle, found {n_particles}"
            raise ValueError(msg)
        if budget_ms is not None and not budget_ms > 0:
            msg = f"budget_ms: expected a positive time budget in milliseconds, found {budget_ms}"
            raise ValueError(msg)
        execution = resolve_execution(library, execution, sequential_goals, "ParticleFilterRecognizer")
        self.library = library
        self.execution = execution
        self.n_particles = n_particles
        self.budget_ms = budget_ms
        self.min_particles = max(1, min(min_particles, n_particles))
        self.top_k = top_k
        self.explain_k = explain_k
        self.stratified = stratified
        self.proposal = proposal
        self.resampling = resampling
        # resampling="optimal" (adapted proposal only): the population is distinct states with weights
        self._optimal = proposal == "adapted" and resampling == "optimal"
        self._pop: IntArray = np.zeros(0, dtype=np.int64)
        self._wts: FloatArray = np.zeros(0)
        self._fs_pop: FloatArray = np.zeros((0, 0))  # folded laws of the population's states (optimal)
        self._fs_gen = -1
        self._seed = seed
        self._cm = CompiledModel(execution, max_states=max_cached_states)
        self._fold_gen = -1  # memo of the folded next-emission law per state (adapted proposal)
        self._fold_sym: FloatArray = np.zeros((0, 0))
        self._fold_act: FloatArray = np.zeros((0, 0))
        self._fold_ok: npt.NDArray[np.bool_] = np.zeros(0, dtype=bool)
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
        if self._optimal:
            self._n = 0
            self._drawn = np.zeros(0, dtype=np.int64)
            w = np.asarray(p, dtype=np.float64) / float(np.sum(p))
            self._pop, self._wts = self._fc_resample(ids.astype(np.int64), w, n)
            self._belief = self._make_adapted(None, frozenset(), {"survivors": n})
            return
        # stratified start: floor(N·prior) particles per goal, the remainder drawn from the priors
        base = np.floor(n * p).astype(np.int64)
        rest = n - int(base.sum())
        if rest > 0:
            base += self._rng.multinomial(rest, p / p.sum())
        self._pop = np.repeat(ids, base)
        self._n = 0
        if self.proposal == "adapted":
            # the start population is the same; its prediction is each state's exact folded next-emission law
            self._drawn = np.zeros(0, dtype=np.int64)
            self._belief = self._make_adapted(None, frozenset(), {"survivors": n})
            return
        self._drawn = cm.advance(self._pop, self._rng, stratified=self.stratified)
        self._belief = self._make(None, frozenset(), {"survivors": n})

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    @property
    def population(self) -> list[tuple[ExecState, float]]:
        """Distinct states of the current population with their particle counts, largest first (with
        ``resampling="optimal"``: their weights, summing to 1)."""
        if self._optimal:
            order = np.lexsort((self._pop, -self._wts))
            return [(self._cm.states[int(self._pop[j])], float(self._wts[j])) for j in order.tolist()]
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
            self._belief = unknown_symbol_belief(
                self._belief, symbol, self._unknown, self.library.name, self._n, time_ns
            )
            return self._belief
        if self.proposal == "adapted":
            self._belief = self._observe_optimal(o, time_ns) if self._optimal else self._observe_adapted(o, time_ns)
            if self.budget_ms is not None:
                self._adapt(time.perf_counter() - t0)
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
    def _observe_adapted(self, o: int, time_ns: int | None) -> GoalBelief:
        """One fully adapted step (see the module docstring)."""
        cm = self._cm
        n = self._n_target
        ids, c = np.unique(self._pop, return_counts=True)
        ids = ids.astype(np.int64)
        fs, _, _ = self._folded(ids)
        w = c * fs[:, o + 1]  # share(x) · P(emit o | x), missing chains folded in
        total = float(w.sum())
        if not total > 0:
            # impossible from every state (only without noise): keep the population and its prediction
            info = {"survivors": 0, "n_ancestors": 0}
            return self._make_adapted(time_ns, frozenset({FLAG_UNEXPLAINED}), info)
        keep = w > 0
        ids, w = ids[keep], w[keep] / total
        # systematic resampling over the ancestors sorted by goal: each goal gets floor or ceil of N·P(goal)
        order = np.lexsort((ids, cm.goal[ids]))
        anc = self._resample(ids[order], w[order], n)
        pop = self._move(anc, o)
        if cm.over_capacity():
            u = np.unique(pop)
            remap = cm.rebuild(u.tolist())
            new = np.array([remap[k] for k in u.tolist()], dtype=np.int64)
            pop = new[np.searchsorted(u, pop)]
        self._pop = pop
        info = {"survivors": len(pop), "n_ancestors": len(ids)}
        return self._make_adapted(time_ns, frozenset(), info)

    def _observe_optimal(self, o: int, time_ns: int | None) -> GoalBelief:
        """One adapted step with Fearnhead-Clifford resampling (see the module docstring).

        The weighted distinct states move through the emission law of ``o``: the successors by an event
        that emits ``o`` at once are enumerated exactly (weight ``w(x) · p``); the mass that reaches ``o``
        after missed actions (missing chains) is drawn, ``ceil(N · its share)`` particles of equal weight
        moved as in :meth:`_move`. Then at most ``N`` distinct successors are kept, the heavy ones
        deterministically, the light ones resampled (:meth:`_fc_resample`)."""
        cm = self._cm
        n = self._n_target
        ids, w = self._pop, self._wts
        fs = self._fs_pop if self._fs_gen == cm.generation else self._folded(ids)[0]
        total = float(w @ fs[:, o + 1])
        if not total > 0:
            info = {"survivors": 0, "n_ancestors": 0}
            return self._make_adapted(time_ns, frozenset({FLAG_UNEXPLAINED}), info)
        cm.ensure(ids)
        pos, idx = cm.gather(ids)
        sym = cm.sym[idx]
        d = np.flatnonzero(sym == o)
        nxt_all = [cm.nxt[idx[d]]]
        w_all = [w[pos[d]] * cm.prob[idx[d]]]
        # mass reaching o after a missed action: P(emit o | x) minus its direct part, per ancestor
        direct = np.bincount(pos[d], weights=cm.prob[idx[d]], minlength=len(ids))
        silent = fs[:, o + 1] - direct
        s_w = np.where(silent > 1e-9 * fs[:, o + 1], w * silent, 0.0)  # rounding error is not a chain
        s_tot = float(s_w.sum())
        if s_tot > 0:
            k = max(1, int(np.ceil(n * s_tot / total)))
            start = self._resample(ids, s_w / s_tot, k)
            nxt_all.append(self._move(start, o, silent_first=True))
            w_all.append(np.full(k, s_tot / k))
        nxt, w2 = cm.aggregate(np.concatenate(nxt_all), np.concatenate(w_all))
        n_succ = len(nxt)
        pop, wts = self._fc_resample(nxt, w2 / float(w2.sum()), n)
        if cm.over_capacity():
            order = np.argsort(pop)
            pop, wts = pop[order], wts[order]
            remap = cm.rebuild(pop.tolist())
            pop = np.array([remap[k] for k in pop.tolist()], dtype=np.int64)
        self._pop, self._wts = pop, wts
        info = {"survivors": n, "n_ancestors": len(ids), "n_successors": n_succ}  # no particle misses o
        return self._make_adapted(time_ns, frozenset(), info)

    def _fc_resample(self, ids: IntArray, w: FloatArray, n: int) -> tuple[IntArray, FloatArray]:
        """Fearnhead-Clifford optimal resampling of the distinct states ``ids`` with weights ``w`` (sum 1)
        down to at most ``n`` states: the threshold ``c`` solves ``Σ min(1, w/c) = n``; states with
        ``w >= c`` are kept with their weight, the others are resampled systematically (each at most
        once, sorted by goal) and get weight ``c``. Unbiased, and the minimum-variance such scheme."""
        m = len(ids)
        if m <= n:
            return ids, w
        # the threshold by fixed point: c_{j+1} = (mass of the light states) / (n - number of heavy states),
        # increasing from 1/n and exact once the heavy set stops growing (at most n rounds, a few in practice)
        heavy = np.zeros(m, dtype=bool)
        c = 1.0 / n
        for _ in range(n):
            h = w >= c
            if np.array_equal(h, heavy):
                break
            heavy = h
            k = int(heavy.sum())
            c = float(w[~heavy].sum()) / (n - k)
        k = int(heavy.sum())
        hv = np.flatnonzero(heavy)
        rest = np.flatnonzero(~heavy)
        rid, rw = ids[rest], w[rest]
        so = np.argsort(self._cm.goal[rid], kind="stable")  # by goal (then id): per-goal counts floor/ceil
        rid, rw = rid[so], rw[so]
        cs = np.cumsum(rw)
        pts = (np.arange(n - k) + self._rng.random()) * c
        picks = np.minimum(np.searchsorted(cs, pts, side="right"), len(rid) - 1)  # sorted
        picks = picks[np.append(True, picks[1:] != picks[:-1])]  # a light state is hit at most once
        out_ids = np.concatenate((ids[hv], rid[picks])).astype(np.int64)
        out_w = np.concatenate((w[hv], np.full(len(picks), c)))
        out_w /= out_w.sum()
        return out_ids, out_w

    def _resample(self, ids: IntArray, w: FloatArray, n: int) -> IntArray:
        """``n`` draws of ``ids`` with probabilities ``w`` (sum 1): systematic when stratified, else multinomial."""
        if not self.stratified:
            return np.repeat(ids, self._rng.multinomial(n, w))
        c = np.cumsum(w)
        c[-1] = 1.0
        picks = np.searchsorted(c, (np.arange(n) + self._rng.random()) / n, side="right")
        out: IntArray = ids[np.minimum(picks, len(ids) - 1)]
        return out

    def _move(self, anc: IntArray, o: int, *, silent_first: bool = False) -> IntArray:
        """Move each particle (states ``anc``, all with ``P(emit o | x) > 0``) through the emission law
        conditioned on ``o``: at each state an event is drawn with weight ``p`` if it emits ``o``,
        ``p · P(emit o | next)`` if it is silent (then again from the next state), 0 otherwise. With
        ``silent_first``, the first event is a silent one (the law conditioned on "o after a missed action")."""
        cm = self._cm
        rng = self._rng
        out = anc.copy()
        cur = anc
        live = np.arange(len(anc), dtype=np.int64)
        for step in range(cm.max_chain):
            u_ids, inv = np.unique(cur, return_inverse=True)
            u_ids = u_ids.astype(np.int64)
            cm.ensure(u_ids)
            pos, idx = cm.gather(u_ids)
            sym = cm.sym[idx]
            sel = (sym == SILENT) if silent_first and step == 0 else (sym == o) | (sym == SILENT)
            pos, idx, sym = pos[sel], idx[sel], sym[sel]
            wt = cm.prob[idx]
            sil = sym == SILENT
            if sil.any():
                fs, _, _ = self._folded(cm.nxt[idx[sil]])
                wt[sil] *= fs[:, o + 1]
            ok = wt > 0
            pos, idx, wt = pos[ok], idx[ok], wt[ok]
            # per-state cumulative law, shifted by the state's rank in u_ids (as CompiledModel.draw)
            csum = np.cumsum(wt)
            seg_end = np.ones(len(pos), dtype=bool)
            np.not_equal(pos[1:], pos[:-1], out=seg_end[:-1])
            seg_tot = np.zeros(len(u_ids))
            seg_tot[pos[seg_end]] = csum[seg_end]
            seg_base = np.zeros(len(u_ids))
            seg_base[1:] = seg_tot[:-1]
            np.maximum.accumulate(seg_base, out=seg_base)
            span = seg_tot - seg_base
            cum = (csum - seg_base[pos]) / np.where(span[pos] > 0, span[pos], 1.0)
            cum[seg_end] = 1.0
            key = pos + cum
            uni = rng.random(len(cur))
            if self.stratified and len(cur) > 1:
                o_ = np.argsort(inv, kind="stable")
                g = inv[o_]
                brk = np.ones(len(g), dtype=bool)
                np.not_equal(g[1:], g[:-1], out=brk[1:])
                first = np.flatnonzero(brk)
                cnt = np.diff(np.append(first, len(g)))
                grp = np.repeat(np.arange(len(first)), cnt)
                j = np.arange(len(g)) - first[grp]
                strat = np.empty(len(g))
                strat[o_] = (j + uni[o_]) / cnt[grp]
                uni = strat
            k = np.searchsorted(key, inv + uni, side="right")
            ev = idx[np.minimum(k, len(idx) - 1)]
            emitted = cm.sym[ev] == o
            out[live[emitted]] = cm.nxt[ev[emitted]]
            going = ~emitted
            if not going.any():
                break
            live = live[going]
            cur = cm.nxt[ev[going]]
        return out

    def _folded(self, ids: IntArray) -> tuple[FloatArray, FloatArray, IntArray]:
        """Per state of ``ids``: the mass of each next observed symbol (column 0: the stream ends, then
        symbol ``s`` at column ``s + 1``) and of each true action behind it, missing chains folded in
        (to :data:`CLOSURE_TOL`), memoised per state; and ``ids`` itself."""
        cm = self._cm
        t = cm.n_terminals
        if self._fold_gen != cm.generation:
            self._fold_gen = cm.generation
            self._fold_sym = np.zeros((0, t + 1))
            self._fold_act = np.zeros((0, t))
            self._fold_ok = np.zeros(0, dtype=bool)
        ns = cm.n_states
        if len(self._fold_ok) < ns:
            m = max(ns, 2 * len(self._fold_ok), 64)
            self._fold_sym = np.vstack((self._fold_sym, np.zeros((m - len(self._fold_sym), t + 1))))
            self._fold_act = np.vstack((self._fold_act, np.zeros((m - len(self._fold_act), t))))
            self._fold_ok = np.concatenate((self._fold_ok, np.zeros(m - len(self._fold_ok), dtype=bool)))
        todo = np.unique(ids[~self._fold_ok[ids]]) if len(ids) else ids
        if len(todo):
            self._fold(todo.astype(np.int64))
        return self._fold_sym[ids], self._fold_act[ids], ids

    def _fold(self, todo: IntArray) -> None:
        """Fill the memo of :meth:`_folded` for the (unique, not yet folded) states ``todo``: one batched
        walk over the silent moves that tracks which state each mass came from."""
        cm = self._cm
        t = cm.n_terminals
        k = len(todo)
        acc_sym = np.zeros(k * (t + 1))
        acc_act = np.zeros(k * (t + 1))
        org = np.arange(k, dtype=np.int64)
        cur, w = todo, np.ones(k)
        for _ in range(cm.max_chain):
            cm.ensure(cur)
            pos, idx = cm.gather(cur)
            sym = cm.sym[idx]
            ww = w[pos] * cm.prob[idx]
            o_ = org[pos]
            loud = sym != SILENT
            acc_sym += np.bincount(o_[loud] * (t + 1) + sym[loud] + 1, weights=ww[loud], minlength=k * (t + 1))
            acc_act += np.bincount(o_[loud] * (t + 1) + cm.act[idx[loud]] + 1, weights=ww[loud], minlength=k * (t + 1))
            sil = ~loud
            if not sil.any():
                break
            nxt, o_, ww = cm.nxt[idx[sil]], o_[sil], ww[sil]
            if len(self._fold_ok) < cm.n_states:  # the walk interned new states: grow the memo
                self._folded(np.zeros(0, dtype=np.int64))
            known = self._fold_ok[nxt]
            if known.any():  # a folded successor: take its folded law at once
                acc_sym += np.bincount(
                    np.repeat(o_[known] * (t + 1), t + 1) + np.tile(np.arange(t + 1), int(known.sum())),
                    weights=(ww[known][:, None] * self._fold_sym[nxt[known]]).ravel(),
                    minlength=k * (t + 1),
                )
                fa = np.hstack((np.zeros((int(known.sum()), 1)), self._fold_act[nxt[known]]))
                acc_act += np.bincount(
                    np.repeat(o_[known] * (t + 1), t + 1) + np.tile(np.arange(t + 1), int(known.sum())),
                    weights=(ww[known][:, None] * fa).ravel(),
                    minlength=k * (t + 1),
                )
                nxt, o_, ww = nxt[~known], o_[~known], ww[~known]
            if ww.sum() <= CLOSURE_TOL * k or len(ww) == 0:
                break
            key = o_ * cm.n_states + nxt
            uk, inv = np.unique(key, return_inverse=True)
            w = np.bincount(inv, weights=ww).astype(np.float64)
            org, cur = uk // cm.n_states, (uk % cm.n_states).astype(np.int64)
        self._fold_sym[todo] = acc_sym.reshape(k, t + 1)
        self._fold_act[todo] = acc_act.reshape(k, t + 1)[:, 1:]
        self._fold_ok[todo] = True

    def _make_adapted(self, time_ns: int | None, flags: frozenset[str], info: dict[str, int]) -> GoalBelief:
        cm = self._cm
        if self._optimal:
            ids, w = self._pop.astype(np.int64), self._wts
        else:
            ids, c = np.unique(self._pop, return_counts=True)
            ids = ids.astype(np.int64)
            w = c.astype(np.float64)
        fs, fa, _ = self._folded(ids)
        if self._optimal:  # the next step's weights P(emit o | x) come from the same rows
            self._fs_pop, self._fs_gen = fs, cm.generation
        by_sym = w @ fs
        by_act = w @ fa
        return make_belief(
            cm,
            ids,
            w,
            (by_sym[1:], by_act, float(by_sym[0])),
            n_observations=self._n,
            time_ns=time_ns,
            flags=flags,
            info={
                "recognizer": "particle",
                "proposal": "adapted",
                "resampling": self.resampling,
                # with resampling="optimal", N bounds the distinct weighted states
                "n_particles": self._n_target if self._optimal else len(self._pop),
                "n_distinct": len(ids),
                **info,
            },
            top_k=self.top_k,
            explain_k=self.explain_k,
        )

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
            info={"recognizer": "particle", "proposal": "bootstrap", "n_particles": n, "n_distinct": len(ids), **info},
            top_k=self.top_k,
            explain_k=self.explain_k,
        )
