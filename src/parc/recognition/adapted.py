"""The fully adapted particle filter (``proposal="adapted"``, the default), exact wherever it fits.

The population is a set of distinct execution states with normalised weights ``w``. The compiled
tables give every state's exact next-emission law, so nothing is drawn that can be enumerated:

Per observation ``o``
    1. **Missing-action chains, enumerated.** The population is closed under silent moves (missing
       actions; goal hand-over with ``sequential_goals``) exactly as the exact recognizer does,
       ``c = Σ_k S^k w`` (to a relative tolerance ``tol``), as long as the states visited stay within
       ``max_enumerated`` (default ``max(4 N, 2000)``). Only the mass still silent past that bound
       (the *residual*; none on libraries of up to that many states) is handled by Monte Carlo:
       ``ceil(N · its share)`` particles drawn from it by ``P(emit o | x)`` (missing chains folded in)
       and moved through the emission law conditioned on ``o``.
    2. **Emission, enumerated.** The successors ``x'`` get ``Σ_x c(x) · P(emit o, go to x' | x)``;
       ``P(goal)``, the plan explanations and the step's evidence are read from these weights.
    3. **Resampling** (``resampling=``, :mod:`parc.recognition.resampling`) of the successors, ordered by
       goal: ``"optimal"`` (default; Fearnhead-Clifford: at most ``N`` distinct weighted states, every
       successor kept when there are at most ``N``), ``"systematic"`` or ``"multinomial"`` (``N`` equal
       particles). The next observed symbols and the true actions behind them are predicted exactly from
       the resampled population (its closure, as in step 1).

So a step whose closure fits in ``max_enumerated`` and whose successors number at most ``N`` is exact
(with ``"optimal"``): on a library of at most ``N`` reachable states the filter *is* the exact recognizer
(``info["exact_step"]`` says so per step). Earlier versions enumerated only the direct emissions and
sampled every chain of missing actions: that sampling error, injected at every step, is what made the
filter drift from the exact posterior on long noisy traces (issue 11).

Since issue 21's fourth round steps 1 and 2 run through rows memoised per (state, symbol)
(:mod:`parc.recognition.emission_memo`): each state's closure is enumerated once, on its own, to ``tol``
(``max_enumerated`` then bounds one state's closure; past it the step walks the chains as above), entries
below ``row_tol`` of a row's mass are left out of a step that resamples, and a step that would keep every
successor walks the chains (exact). The prediction is read from the population's folded laws. Since its
fifth round, the steps after a wide one (more than ``WIDE_STEP`` successors a particle) go through the rows
*thinned* (``thin``: the entries below ``1 / (thin N)`` of the step's mass kept at random, unbiased, the goals'
masses exact; :meth:`EmissionRows.step_thinned`) instead of walking the chains with the residual.

Weights are renormalised at every step (they cannot underflow over a long stream); the evidence
``log P(o_1..o_t)`` accumulates in log space (``info["log_evidence"]``, an estimate, exact when every
step was). No particle can miss the observation, so ``rebuilt`` never occurs; an observation impossible
from every state keeps the population and flags ``unexplained``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from parc.plan.execution import ExecState
from parc.recognition.belief import GoalBelief
from parc.recognition.compiled import FLAG_UNEXPLAINED, FloatArray, IntArray
from parc.recognition.emission_memo import DEFAULT_MAX_MEMO_MB, EmissionRows
from parc.recognition.filtering import ParticleFilterBase, check_mb
from parc.recognition.kernels import enabled as kernels_enabled
from parc.recognition.kernels import kernels
from parc.recognition.resampling import Resampler, multinomial, resampler, systematic

__all__ = ["DEFAULT_RESAMPLING", "DEFAULT_ROW_TOL", "DEFAULT_THIN", "AdaptedFilter"]

# "optimal" measured closer to exact at equal N and within the time targets (docs/recognition.md, "Resampling")
DEFAULT_RESAMPLING = "optimal"
# the entries of a memoised emission row below this share of its mass are left out while the step resamples
# (docs/benchmarks.md, issue 21 round 4: 1e-6 measured as accurate as the whole rows against exact)
DEFAULT_ROW_TOL = 1e-6
# a step through the rows with more than WIDE_STEP successors per particle (a wide posterior over a large
# library: resampling them all costs more than the walk's cut closure and residual) makes the next
# WALK_STEPS steps go through the rows *thinned* (thin > 0: the entries below 1 / (thin N) of a step's mass
# kept at random, unbiased, by systematic sampling along each row; the goals' masses exact;
# docs/recognition.md, "Thinned steps"), or walk the chains (thin=0, as in issue 21's round 4)
# (measured on or4, 234k states: 41k successors a step against the walk's 12k and the thinned rows' 2.7k)
DEFAULT_THIN = 8.0
WIDE_STEP = 24
WALK_STEPS = 16


class AdaptedFilter(ParticleFilterBase):
    """The fully adapted filter over weighted distinct states (see the module docstring).

    Extra parameters: ``resampling`` (a name of :data:`parc.recognition.resampling.RESAMPLINGS`;
    ``"systematic"`` becomes ``"multinomial"`` with ``stratified=False``), ``max_enumerated`` (the bound
    on the states an exact closure may visit per step), ``tol`` (relative silent mass left out),
    ``fast`` (None: the compiled kernels of :mod:`parc.recognition.kernels` when numba imports; False: the
    numpy path; both give the same beliefs to rounding), ``rows`` (default True: the step through the rows
    memoised per state and symbol, :mod:`parc.recognition.emission_memo`; False: the chains walked at every
    step), ``row_tol`` (a row's entries below this share of its mass are left out of a step that resamples;
    0: never), ``thin`` (default 8: after a wide step, the rows' entries below ``1 / (thin N)`` of the
    step's mass are thinned, unbiased; 0: those steps walk the chains, as before), ``max_memo_mb`` (the rows'
    memo's bound in MB, default :data:`~parc.recognition.emission_memo.DEFAULT_MAX_MEMO_MB`: past it the rows are
    dropped and built again on demand, with the same floats; None: unbounded).
    """

    proposal = "adapted"

    def __init__(
        self,
        *args: Any,
        resampling: str = DEFAULT_RESAMPLING,
        max_enumerated: int | None = None,
        tol: float = 1e-10,
        fast: bool | None = None,
        rows: bool = True,
        row_tol: float = DEFAULT_ROW_TOL,
        thin: float = DEFAULT_THIN,
        max_memo_mb: float | None = DEFAULT_MAX_MEMO_MB,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        memo_mb = check_mb("max_memo_mb", max_memo_mb)
        if resampling == "systematic" and not self.stratified:
            resampling = "multinomial"
        self._resample: Resampler = resampler(resampling)
        self.resampling = resampling
        if max_enumerated is not None and max_enumerated < 1:
            msg = f"max_enumerated: expected a positive number of states, found {max_enumerated}"
            raise ValueError(msg)
        self.max_enumerated = max_enumerated
        if not 0 <= row_tol < 1:
            msg = f"row_tol: expected a share in [0, 1), found {row_tol}"
            raise ValueError(msg)
        self.tol = tol
        if not (thin == 0 or thin >= 1) or not math.isfinite(thin):
            msg = f"thin: expected 0 (off) or a number of entries per particle of at least 1, found {thin}"
            raise ValueError(msg)
        self.thin = float(thin)
        self._thin_walk = False
        # the compiled kernels (numba, the `fast` extra) where they import; the numpy path otherwise
        self._fast = kernels_enabled() if fast is None else bool(fast) and kernels_enabled()
        # the step through the rows memoised per (state, symbol); rows=False: the chains walked every step
        self._rows: EmissionRows | None = (
            EmissionRows(self.model, tol, self._limit(), fast=self._fast, prune=row_tol, max_mb=memo_mb) if rows else None
        )
        self._ids: IntArray = np.zeros(0, dtype=np.int64)
        self._w: FloatArray = np.zeros(0)
        self._walk_left = 0  # steps left that walk the chains after a wide step (WIDE_STEP)
        self._occ: tuple[IntArray, FloatArray] = (self._ids, self._w)
        self._res: tuple[IntArray, FloatArray] = (self._ids, self._w)
        # the prediction of the population, where _set_population took it already (rows, compiled kernels)
        self._pred: tuple[FloatArray, FloatArray, float] | None = None
        self.reset()

    # -- public ---------------------------------------------------------------------------------
    @property
    def population(self) -> list[tuple[ExecState, float]]:
        """Distinct states of the population with their weights (sum 1), largest first."""
        order = np.lexsort((self._ids, -self._w))
        return [(self.model.state_of(int(self._ids[j])), float(self._w[j])) for j in order.tolist()]

    def start_from(self, states: Sequence[tuple[ExecState, float]], *, n_observations: int = 0) -> GoalBelief:
        """Continue from a given belief over execution states (e.g. the exact recognizer's, when the
        ``auto`` recognizer switches to the filter): resampled down to ``N`` states, as after a step."""
        cm = self.model
        ids = np.array([cm.intern(s) for s, _ in states], dtype=np.int64)
        w = np.array([p for _, p in states], dtype=np.float64)
        ids, w = cm.aggregate(ids, w)
        w = w / w.sum()
        self._n = n_observations
        self._set_population(*self._resampled(ids, w))
        self._belief = self._make(self._ids, self._w, None, frozenset(), {"survivors": self._n_target})
        return self._belief

    @property
    def stats(self) -> dict[str, Any]:
        return {**super().stats, "n_distinct": len(self._ids), "n_enumerated": len(self._occ[0])}

    # -- steps ----------------------------------------------------------------------------------
    def _limit(self) -> int:
        return self.max_enumerated if self.max_enumerated is not None else max(4 * self._n_target, 2000)

    def _set_population(self, ids: IntArray, w: FloatArray) -> None:
        self._ids, self._w = ids, w
        self._pred = None
        cm = self.model
        if self._rows is not None:  # closed per step, through the rows; predicted from the folded laws
            self._occ, self._res = (ids[:0], w[:0]), (ids, w)
            if self._fast and cm.pred_rows is not None:  # touched and predicted in one compiled call
                status, by_sym, by_act, p_end = kernels().touch_predict(
                    ids, w, cm.last_used, cm._tick, cm.length, cm.crank, cm._fold_ok, cm._fold_sym, cm._fold_act,
                    cm.n_terminals,
                )
                if status == 0:
                    self._pred = (by_sym, by_act, float(p_end))
                    return
            (cm.ensure_kernel if self._fast else cm.ensure)(ids)
            return
        self._close()

    def _close(self) -> None:
        """The population closed under the silent moves, walked (the residual: past ``max_enumerated``)."""
        cm, ids, w = self.model, self._ids, self._w
        close = cm.closure_bounded_kernel if self._fast else cm.closure_bounded
        occ_i, occ_w, res_i, res_w = close(ids, w, self.tol, self._limit())
        self._occ, self._res = (occ_i, occ_w), (res_i, res_w)
        (cm.ensure_kernel if self._fast else cm.ensure)(occ_i)

    def _resampled(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        cm = self.model
        if self._fast and self.resampling == "optimal":
            return self._resampled_kernel(ids, w)
        goals = cm.goals_of(ids)
        # by goal (each goal gets floor/ceil of its share), then by the states' canonical keys, not their
        # ids: the draws do not depend on the order the tables met the states (same seed, same result)
        order = np.lexsort((ids, cm.canonical_keys(ids), goals))
        ids, w, goals = ids[order], w[order], goals[order]
        idx, wts = self._resample(w, self._n_target, self._rng, goals)  # "optimal": per goal, mass kept
        return cm.aggregate(ids[idx], wts)

    def _resampled_kernel(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        """:meth:`_resampled` with ``"optimal"`` through the compiled kernels: the same order (goal,
        canonical key, id), the same slots per goal (the rule of :func:`~parc.recognition.resampling.optimal`)
        and the same uniforms, one per goal that draws."""
        cm, n = self.model, self._n_target
        if len(ids) <= n:  # every successor kept: the step is exact
            return cm.aggregate_kernel(ids, w)
        k = kernels()
        ok, ids_s, w_s, g_s, mass, slots, draws, c_all = k.resample_ranked(
            ids, w, cm._rank_g, cm._n_rank, cm._rank_slot, cm.goal, n, cm.n_goals
        )
        if not ok:  # some state without a canonical rank: sorted (CompiledModel.goal_order_kernel)
            return cm.resample_optimal_kernel(ids, w, n, self._rng)
        acc, mark = cm._scratch()
        uniforms = self._rng.random(draws)  # one per goal that draws, as CompiledModel.resample_optimal_kernel
        out: tuple[IntArray, FloatArray] = k.resample_finish_from(
            ids_s, w_s, g_s, mass, slots, uniforms, c_all, acc, mark
        )
        return out

    def _start(self) -> GoalBelief:
        self._walk_left = 0  # (reset with the stream: the same seed takes the same steps)
        ids, p = self.model.initial()
        ids, w = self.model.aggregate(ids, np.asarray(p, dtype=np.float64) / float(np.sum(p)))
        if len(ids) > self._n_target:  # more goals than particles; otherwise the prior is kept exactly
            ids, w = self._resampled(ids, w)
        self._set_population(ids, w)
        return self._make(self._ids, self._w, None, frozenset(), {"survivors": self._n_target})

    def _step(self, o: int, time_ns: int | None) -> GoalBelief:
        cm, n, fast = self.model, self._n_target, self._fast
        # exact: every missing chain (through the memoised rows, or walked), then the emission of o
        rows = self._rows if self._walk_left == 0 else None
        after_wide = self._walk_left > 0
        self._walk_left = max(0, self._walk_left - 1)
        if after_wide and self._rows is not None and self.thin > 0:
            # after a wide step: the rows, thinned, instead of the walk (taken as before where it does not apply)
            thinned = self._step_thinned(self._rows, o, time_ns)
            if thinned is not None:
                return thinned
            rows = None if self._thin_walk else self._rows
        stepped = None if rows is None else rows.step(self._ids, self._w, o)
        if stepped is not None and rows is not None and rows.prune > 0 and len(stepped[0]) <= n:
            stepped = None  # nothing to resample: the step walks the chains, leaving nothing out (exact)
        elif stepped is not None and len(stepped[0]) > WIDE_STEP * n:
            self._walk_left = WALK_STEPS  # a wide step: the next ones thinned (or walking the chains, thin=0)
        if stepped is None and self._rows is not None:  # (or some state's closure was too large for a row)
            self._close()
        if stepped is not None:
            nxt, w = stepped
            res_i, res_w = self._ids[:0], self._w[:0]
            n_anc = len(self._ids)
        else:
            emit = cm.emit_sparse_kernel if fast else cm.emit_sparse
            nxt, w = emit(*self._occ, o)  # only the events that emit o
            res_i, res_w = self._res
            n_anc = len(self._occ[0])
        exact_part = float(w.sum())
        sampled = 0
        if len(res_i):  # the mass still silent past the enumeration bound: Monte Carlo
            canon = cm.canonical_order_kernel(res_i) if fast else cm.canonical_order(res_i)
            res_i, res_w = res_i[canon], res_w[canon]
            rw = res_w * (cm.folded_symbol(res_i, o) if fast else cm.folded(res_i)[0][:, o + 1])
            r_tot = float(rw.sum())
            if r_tot > 0:
                sampled = max(1, math.ceil(n * r_tot / (exact_part + r_tot)))
                draw = systematic if self.stratified else multinomial  # equal-weight particles
                pick, _ = draw(rw / r_tot, sampled, self._rng, None)
                move = cm.move_conditioned_kernel if fast else cm.move_conditioned
                moved = move(res_i[pick], o, self._rng, stratified=self.stratified)
                nxt, w = (cm.aggregate_kernel if fast else cm.aggregate)(
                    np.concatenate((nxt, moved)), np.concatenate((w, np.full(sampled, r_tot / sampled)))
                )
        if fast:
            total, wn = kernels().normalise(w)  # float(w.sum()) and w / it, the same bits
        else:
            total = float(w.sum())
        if not total > 0 or not math.isfinite(total):
            # impossible from every state (only without noise): keep the population and its prediction
            info = {"survivors": 0, "n_ancestors": 0}
            return self._make(self._ids, self._w, time_ns, frozenset({FLAG_UNEXPLAINED}), info)
        self.log_evidence += math.log(total)
        w = wn if fast else w / total
        n_succ = len(nxt)
        # the belief's reductions now (a compaction below renumbers the states, not their order)
        sums = cm.belief_sums_kernel(nxt, w, self.explain_k) if fast else None
        pop, pw = self._resampled(nxt, w)
        if cm.over_capacity():  # keep the successors (for the belief) and the new population
            both = cm.compact(np.concatenate((nxt, pop)))
            nxt, pop = both[:n_succ], both[n_succ:]
        self._set_population(pop, pw)
        info = {
            "survivors": n,
            "n_ancestors": n_anc,
            "n_successors": n_succ,
            "n_sampled": sampled,
            "exact_step": sampled == 0 and n_succ <= n and self.resampling == "optimal",
        }
        return self._make(nxt, w, time_ns, frozenset(), info, sums)

    def _step_thinned(self, rows: EmissionRows, o: int, time_ns: int | None) -> GoalBelief | None:
        """The step through the rows with the light entries thinned (``thin``; docs/recognition.md, "Thinned
        steps"): None where it does not apply (a state without a row, or at most N distinct successors:
        the step is then taken exactly, as before; ``_thin_walk`` says whether by walking the chains)."""
        cm, n = self.model, self._n_target
        out = rows.step_thinned(self._ids, self._w, o, n, 1.0 / (self.thin * n), self._rng)
        self._thin_walk = out is None
        if out is None or out is False:
            return None
        assert not isinstance(out, bool)
        total, g, fin, nxt, w = out
        if not total > 0 or not math.isfinite(total):
            info0 = {"survivors": 0, "n_ancestors": 0}
            return self._make(self._ids, self._w, time_ns, frozenset({FLAG_UNEXPLAINED}), info0)
        self.log_evidence += math.log(total)
        n_anc, n_succ = len(self._ids), len(nxt)
        if self._fast:  # (the goals' and the finished masses are the kernel's)
            t, top = kernels().total_top(nxt, w, max(self.explain_k, 0))
            sums = (t, g, fin, top)
        else:
            sums = (float(w.sum()), g, fin, self._top(nxt, w))
        pop, pw = self._resampled(nxt, w)
        if cm.over_capacity():
            both = cm.compact(np.concatenate((nxt, pop)))
            nxt, pop = both[:n_succ], both[n_succ:]
        self._set_population(pop, pw)
        info = {"survivors": n, "n_ancestors": n_anc, "n_successors": n_succ, "n_sampled": 0, "exact_step": False}
        return self._make(nxt, w, time_ns, frozenset(), info, sums)

    def _top(self, ids: IntArray, w: FloatArray) -> IntArray:
        """The positions of the ``explain_k`` heaviest entries, by weight (descending) then id."""
        k = min(self.explain_k, len(ids))
        if k <= 0:
            return np.zeros(0, dtype=np.int64)
        top = np.argpartition(-w, k - 1)[:k] if len(ids) > k else np.arange(len(ids))
        out: IntArray = top[np.lexsort((ids[top], -w[top]))]
        return out

    def _prediction(self) -> tuple[FloatArray, FloatArray, float]:
        cm = self.model
        if self._pred is not None:
            return self._pred
        if self._fast:
            return cm.prediction_kernel(*self._occ, *self._res)
        by_sym, by_act, p_end = cm.predict(*self._occ)
        res_i, res_w = self._res
        if len(res_i):
            fs, fa = cm.folded(res_i)
            s, sa = res_w @ fs, res_w @ fa
            by_sym, by_act, p_end = by_sym + s[1:], by_act + sa, p_end + float(s[0])
        return by_sym, by_act, p_end

    def _make(
        self,
        ids: IntArray,
        w: FloatArray,
        time_ns: int | None,
        flags: frozenset[str],
        info: dict[str, Any],
        sums: tuple[float, FloatArray, float, IntArray] | None = None,
    ) -> GoalBelief:
        return self._belief_of(
            ids,
            w,
            self._prediction(),
            time_ns,
            flags,
            {
                "resampling": self.resampling,
                # with resampling="optimal", N bounds the distinct weighted states
                "n_particles": self._n_target,
                "n_distinct": len(self._ids),
                "log_evidence": self.log_evidence,
                **info,
            },
            sums,
        )
