"""Goal recognition with concurrent goals: forward filtering over joint states (several plans at once).

The model is :mod:`parc.recognition.joint`'s (docs/time-and-concurrency.md). The belief after
``o_1..o_t`` is a distribution over joint states reached right after emitting ``o_t``; one observation is
the exact Bayes step of the single-goal recognizer, over joint states::

    c_{t-1} = Σ_k S^k b_{t-1}                  (silent events folded: missing actions, layer by layer)
    b_t(X') ∝ Σ_X c_{t-1}(X) · P(emit o_t, go to X' | X)     (× the duration likelihood, when timed)

``exact`` keeps every joint state (refused up front when the joint space bound exceeds ``max_states``);
``filter`` keeps at most ``n_particles`` distinct joint states after each step by the optimal
(Fearnhead-Clifford) resampling of :mod:`parc.recognition.resampling`, stratified by the *set of goals*
so that no goal set loses mass — the adapted filter's scheme over joint states, exact wherever a step
fits in ``n_particles``. ``auto`` picks exact when the bound is at most ``auto_bound`` and says which.

Outputs (``GoalBelief``; ``info`` holds the concurrent parts)
    ``probabilities``: P(goal g is one of the plans under way or done) — they sum to the expected number
    of plans, not to 1, when ``max_concurrent > 1``; ``info["goal_set"]``: the most probable set of goals
    and its probability; ``info["attribution"]``: the *filtered* attribution of the last observation
    (goal → P(its plan emitted it); ``"noise"`` for extraneous); :meth:`ConcurrentRecognizer.attribution`:
    the **smoothed** attribution of every past observation given all observations so far (a backward pass
    over the stored transitions, exact for ``exact``); ``info["next_by_goal"]``: the next actions of every
    plan under way; ``info["times"]``: remaining time and next start (when the library has durations and
    the observations carry times).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import StateSpaceTooLarge
from parc.plan.execution import ExecutionModel
from parc.plan.library import PlanLibrary
from parc.recognition.belief import FLAG_FINISHED, GoalBelief, PlanHypothesis
from parc.recognition.compiled import FLAG_UNEXPLAINED, top_pairs, unknown_symbol_belief
from parc.recognition.exact import count_states
from parc.recognition.joint import JointModel, JointSet, Moves
from parc.recognition.resampling import optimal
from parc.recognition.timing import NS, DurationEvidence, TimePrediction, predict_times

__all__ = ["ConcurrentRecognizer", "joint_bound"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def _fearnhead_clifford(w: FloatArray, n: int, rng: np.random.Generator) -> tuple[IntArray, FloatArray]:
    """:func:`parc.recognition.resampling.optimal` without strata, its threshold found by one sort
    (``c`` with ``Σ min(1, w/c) = n``: ``k`` heavy entries, ``c = (mass of the rest) / (n − k)``)."""
    m = len(w)
    if m <= n:
        return np.arange(m, dtype=np.int64), w
    top = np.argpartition(-w, n - 1)[:n]
    top = top[np.argsort(-w[top], kind="stable")]  # the n heaviest, heaviest first: the heavy ones are among them
    ws = w[top]
    total = float(w.sum())
    before = np.concatenate(([0.0], np.cumsum(ws)[:-1]))  # Σ_{j < k} ws[j]
    k = np.arange(n)
    c = (total - before) / (n - k)
    ok = ws < c  # the first k where entry k is light under its own threshold
    kk = int(np.argmax(ok)) if ok.any() else n - 1
    thr = float(c[kk])
    heavy = top[:kk]
    mask = np.ones(m, dtype=bool)
    mask[heavy] = False
    rest = np.flatnonzero(mask)
    cs = np.cumsum(w[rest])
    pts = (np.arange(n - kk) + rng.random()) * thr
    picks = np.minimum(np.searchsorted(cs, pts, side="right"), len(rest) - 1)
    picks = np.unique(picks)
    idx = np.concatenate((heavy, rest[picks])).astype(np.int64)
    out = np.concatenate((w[heavy], np.full(len(picks), thr)))
    return idx, out / out.sum()


def joint_bound(counts: Iterable[int], k: int) -> int:
    """Number of sets of at most ``k`` plan states of distinct goals (``counts``: states per goal)."""
    e = [1] + [0] * k
    for c in counts:
        for j in range(k, 0, -1):
            e[j] += e[j - 1] * c
    return sum(e[1:])


@dataclass
class _Step:
    """What the backward pass needs of one observation: the closure layers' weights, the silent and the
    emission transitions (node indices global over the layers), and the emitter of each emission."""

    alpha: FloatArray
    silent: list[tuple[IntArray, IntArray, FloatArray]]
    n0: int
    em_src: IntArray
    em_dst: IntArray
    em_p: FloatArray
    emitter: IntArray
    n_dst: int


class ConcurrentRecognizer:
    """P(goal active), the most probable goal set, attribution and next actions of concurrent plans.

    ``max_concurrent`` / ``start_probability``: the model's (default: the library's fields);
    ``method``: ``"exact"``, ``"filter"`` or ``"auto"``; ``n_particles``: the filter's distinct joint
    states; ``durations``: use the durations of timed observations as evidence (default: when the library
    has duration laws); ``window``: how many past steps the smoothed attribution revisits.
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        max_concurrent: int | None = None,
        start_probability: float | None = None,
        method: str = "auto",
        n_particles: int = 100,
        max_states: int = 2_000_000,
        auto_bound: int = 60_000,
        execution: ExecutionModel | None = None,
        seed: int | np.random.Generator | None = None,
        top_k: int = 3,
        explain_k: int = 3,
        tol: float = 1e-10,
        filter_tol: float = 1e-3,
        stratified: bool = False,
        durations: bool | None = None,
        window: int = 200,
    ) -> None:
        if method not in ("exact", "filter", "auto"):
            msg = f"method: expected 'exact', 'filter' or 'auto', found {method!r}"
            raise ValueError(msg)
        if n_particles < 1:
            msg = f"n_particles: expected a positive number, found {n_particles}"
            raise ValueError(msg)
        k = library.max_concurrent if max_concurrent is None else int(max_concurrent)
        s = library.start_probability if start_probability is None else float(start_probability)
        em = execution or ExecutionModel(library, after_end=library.after_end, mode=library.mode)
        self.library = library
        n_plan = count_states(em, max_states)
        self.model = JointModel(em, k, s, n_plan)
        counts = np.bincount(self.model.goal, minlength=len(library.goals))
        self.n_joint_bound = joint_bound(counts.tolist(), k)
        if method == "auto":
            method = "exact" if self.n_joint_bound <= auto_bound else "filter"
            why = "<=" if method == "exact" else ">"
            self.choice = (
                f"concurrent {method}: {self.n_joint_bound} joint states (max_concurrent={k}) {why} auto bound "
                f"{auto_bound}" + (f"; {n_particles} distinct joint states kept" if method == "filter" else "")
            )
        else:
            self.choice = f"concurrent {method} (max_concurrent={k})"
        if method == "exact" and self.n_joint_bound > max_states:
            msg = (
                f"plan library {library.name!r}: the exact concurrent recognizer needs at most {max_states} joint "
                f"states, but max_concurrent={k} allows {self.n_joint_bound}: use method='filter' (concurrent filter)"
            )
            raise StateSpaceTooLarge(msg)
        self.method = method
        self.max_concurrent = k
        self.n_particles = n_particles
        self.top_k, self.explain_k, self.tol, self.window = top_k, explain_k, tol, window
        self.filter_tol = filter_tol
        self.stratified = stratified
        self._seed = seed
        use = library.durations is not None if durations is None else durations
        if use and library.durations is None:
            msg = "durations=True, but the plan library has no duration laws (parc library fit --durations)"
            raise ValueError(msg)
        self.evidence = DurationEvidence(library, library.durations) if use and library.durations else None
        self._unknown: set[str] = set()
        self.reset()

    # -- state ------------------------------------------------------------------------------------
    def reset(self) -> None:
        self._rng = self._seed if isinstance(self._seed, np.random.Generator) else np.random.default_rng(self._seed)
        self._b = self.model.initial()
        self._n = 0
        self.log_evidence = 0.0
        self._steps: list[_Step | None] = []
        self._symbols: list[str] = []
        self._frozen: list[dict[str, float]] = []
        self._last: tuple[str | None, float | None, float | None] = (None, None, None)
        self._belief = self._make(None, frozenset(), {})

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    @property
    def reason(self) -> str:
        """How the recognizer was chosen (printed by ``parc recognize``)."""
        return self.choice

    @property
    def stats(self) -> dict[str, int]:
        return {"n_joint_states": len(self._b), "n_joint_bound": self.n_joint_bound, "n_plan_states": self.model.n}

    def joint_distribution(self) -> list[tuple[tuple[str, ...], float]]:
        """The current belief as (goals of the plans, probability), most probable first (merged per set)."""
        sets, w = self._sets()
        order = np.argsort(-w, kind="stable")
        return [(sets[i], float(w[i])) for i in order.tolist()]

    # -- one observation --------------------------------------------------------------------------
    def observe(
        self, symbol: str, *, time_ns: int | None = None, t_start: float | None = None, t_end: float | None = None
    ) -> GoalBelief:
        """One observed symbol; ``t_start``/``t_end`` (seconds) give its duration as evidence and time the
        predictions (``time_ns`` alone is taken as the start)."""
        m = self.model
        self._n += 1
        if t_start is None and time_ns is not None:
            t_start = time_ns * NS
        o = m.cm.symbol_id(symbol)
        if o is None:
            self._steps.append(None)
            self._symbols.append(symbol)
            b = unknown_symbol_belief(self._belief, symbol, self._unknown, self.library.name, self._n, time_ns)
            self._belief = dataclasses.replace(b, info={**b.info, "attribution": {}})
            return self._belief
        if self.method == "filter":
            layers = m.closure(self._b, self.filter_tol, m.cm.max_chain, self._cap)
        else:
            layers = m.closure(self._b, self.tol, m.cm.max_chain)
        offs = np.cumsum([0] + [len(js) for js, *_ in layers])
        alpha = np.concatenate([js.w for js, *_ in layers])
        if len(layers) == 1:
            every = layers[0][0]
        else:  # the emission from every layer at once (node indices global over the layers)
            every = JointSet(
                np.concatenate([js.rows for js, *_ in layers]), alpha, np.zeros(len(alpha), dtype=np.int64)
            )
        mv = m.moves(every, o)
        rows, w, src, emitter = mv.rows, mv.w, mv.src, mv.emitter
        if self.evidence is not None and t_start is not None and t_end is not None:
            f = self.evidence.factors(o, t_end - t_start)
            if f is not None:
                w = w * f[emitter + 1]
        z = float(w.sum())
        if z <= 0 or not math.isfinite(z):
            self._steps.append(None)
            self._symbols.append(symbol)
            self._belief = self._make(time_ns, frozenset({FLAG_UNEXPLAINED}), {})
            return self._belief
        self.log_evidence += math.log(z)
        nb, inv = m.merge(Moves(rows, w / z, src, emitter))
        if self.method == "filter":
            nb, remap = self._cap(nb)
            inv = remap[inv]
        ok = inv >= 0
        sil = [(src_ + offs[i - 1], dst_ + offs[i], p_) for i, (_, src_, dst_, p_) in enumerate(layers) if i > 0]
        step = _Step(
            alpha=alpha,
            silent=sil,
            n0=len(self._b),
            em_src=src[ok],
            em_dst=inv[ok],
            em_p=(w / z)[ok] / alpha[src[ok]],
            emitter=emitter[ok],
            n_dst=len(nb),
        )
        self._steps.append(step)
        self._symbols.append(symbol)
        if len(self._steps) > self.window:
            self._freeze()
        self._b = nb
        self._last = (symbol, t_start, t_end)
        att = self._attribute(step, np.ones(step.n_dst))
        self._belief = self._make(time_ns, frozenset(), att)
        return self._belief

    def _cap(self, js: JointSet) -> tuple[JointSet, IntArray]:
        """The filter's reduction: at most ``n_particles`` joint states, by optimal resampling stratified by
        the goal set (each set keeps its mass); old index → new index (-1: dropped)."""
        if len(js) <= self.n_particles:
            return js, np.arange(len(js), dtype=np.int64)
        m = self.model
        tot = float(js.w.sum())
        live = np.flatnonzero(js.w > 0)
        if self.stratified:
            strata = m.keys(np.sort(m.slot_goals(js.rows[live]), axis=1))
            sub, nw = optimal(js.w[live] / tot, self.n_particles, self._rng, strata)
        else:
            sub, nw = _fearnhead_clifford(js.w[live] / tot, self.n_particles, self._rng)
        keep = live[sub]
        remap = np.full(len(js), -1, dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        return JointSet(js.rows[keep], nw * tot, js.key[keep]), remap

    def end_observation(self, t_end: float) -> GoalBelief:
        """The last observed activity ended at ``t_end`` (seconds): its duration becomes evidence (online use,
        where the symbol is known at its start and the end only later). Reweights the last step's moves by
        the duration likelihood of their emitter and rebuilds the belief; a no-op without duration laws."""
        sym, t0, _ = self._last
        st = self._steps[-1] if self._steps else None
        if sym is None or t0 is None or st is None or self.evidence is None:
            self._last = (sym, t0, t_end)
            return self._belief
        self._last = (sym, t0, t_end)
        o = self.model.cm.symbol_id(sym)
        f = self.evidence.factors(o, t_end - t0) if o is not None else None
        if f is not None:
            st.em_p = st.em_p * f[st.emitter + 1]
            w = np.bincount(st.em_dst, weights=st.alpha[st.em_src] * st.em_p, minlength=st.n_dst)
            z = float(w.sum())
            if z > 0:
                self.log_evidence += math.log(z)
                st.em_p = st.em_p / z
                self._b = JointSet(self._b.rows, np.asarray(w / z, dtype=np.float64), self._b.key)
        att = self._attribute(st, np.ones(st.n_dst))
        self._belief = self._make(self._belief.time_ns, self._belief.flags, att)
        return self._belief

    # -- attribution --------------------------------------------------------------------------------
    def _attribute(self, st: _Step, beta: FloatArray) -> dict[str, float]:
        post = st.alpha[st.em_src] * st.em_p * beta[st.em_dst]
        g = np.bincount(st.emitter + 1, weights=post, minlength=len(self.library.goals) + 1)
        tot = float(g.sum())
        names = ("noise", *self.library.goals)
        return {names[i]: float(g[i] / tot) for i in np.flatnonzero(g > 0).tolist()} if tot > 0 else {}

    def _backward(self, st: _Step, beta: FloatArray) -> FloatArray:
        nn = len(st.alpha)
        b = np.bincount(st.em_src, weights=st.em_p * beta[st.em_dst], minlength=nn)
        for src, dst, p in reversed(st.silent):  # layer by layer, the deepest first
            b += np.bincount(src, weights=p * b[dst], minlength=nn)
        return np.asarray(b[: st.n0], dtype=np.float64)

    def attribution(self) -> list[dict[str, float]]:
        """The smoothed attribution of every observation so far: goal (or ``"noise"``) → P(it was emitted
        by that goal's plan | all observations so far); ``{}`` for unknown or unexplained symbols.
        Observations older than ``window`` steps keep the value they had when they left the window."""
        out: list[dict[str, float]] = []
        beta = np.ones(len(self._b))
        for st in reversed(self._steps):
            if st is None:
                out.append({})
                continue
            if len(beta) != st.n_dst:  # an unexplained step in between kept the population
                beta = np.ones(st.n_dst)
            out.append(self._attribute(st, beta))
            beta = self._backward(st, beta)
            s = float(beta.max()) if len(beta) else 0.0
            if s > 0:
                beta = beta / s
        return self._frozen + out[::-1]

    def _freeze(self) -> None:
        att = self.attribution()
        self._frozen.append(att[len(self._frozen)])
        self._steps.pop(0)

    # -- belief -------------------------------------------------------------------------------------
    def _sets(self) -> tuple[list[tuple[str, ...]], FloatArray]:
        m = self.model
        gs = np.sort(m.slot_goals(self._b.rows), axis=1)
        key = m.keys(gs)
        uk, first, inv = np.unique(key, return_index=True, return_inverse=True)
        w = np.bincount(inv, weights=self._b.w, minlength=len(uk))
        names = self.library.goals
        sets = [tuple(names[g] for g in gs[i] if g >= 0) for i in first.tolist()]
        return sets, np.asarray(w / w.sum(), dtype=np.float64)

    def _make(self, time_ns: int | None, flags: frozenset[str], att: dict[str, float]) -> GoalBelief:
        m, b = self.model, self._b
        lib = self.library
        total = float(b.w.sum())
        gs = m.slot_goals(b.rows)
        ng = len(lib.goals)
        full = gs >= 0
        fin = full & m.finished[np.maximum(b.rows, 0)]
        wk = np.broadcast_to(b.w[:, None], gs.shape)
        active = np.bincount(gs[full], weights=wk[full], minlength=ng).astype(np.float64)
        done = np.bincount(gs[fin], weights=wk[fin], minlength=ng)
        active /= total
        sets, sw = self._sets()
        best = int(np.argmax(sw))
        overall, per_goal = m.next_actions(b)
        terms = lib.terminals
        next_by_goal = {
            lib.goals[g]: [[s, round(p, 6)] for s, p in top_pairs(terms, per_goal[g], self.top_k)]
            for g in np.argsort(-active, kind="stable").tolist()
            if active[g] > 1e-3
        }
        all_fin = np.all((b.rows < 0) | m.finished[np.maximum(b.rows, 0)], axis=1)
        if float(b.w[all_fin].sum()) / total > 0.5:
            flags = flags | {FLAG_FINISHED}
        expl: list[PlanHypothesis] = []
        kx = min(self.explain_k, len(b))
        best_j = np.argpartition(-b.w, kx - 1)[:kx] if len(b) > kx else np.arange(len(b))
        for j in best_j[np.argsort(-b.w[best_j], kind="stable")].tolist():
            parts = [m.cm.explain(int(s)) for s in b.rows[j] if s >= 0]
            names = [lib.goals[int(m.goal[int(s)])] for s in b.rows[j] if s >= 0]
            expl.append(
                PlanHypothesis(
                    " + ".join(names),
                    float(b.w[j] / total),
                    " | ".join(p[0] for p in parts),
                    tuple(a for p in parts for a in p[1]),
                )
            )
        info: dict[str, Any] = {
            "recognizer": f"concurrent-{self.method}",
            "max_concurrent": self.max_concurrent,
            "n_states": len(b),
            "log_evidence": self.log_evidence,
            "goal_set": {"goals": list(sets[best]), "probability": float(sw[best])},
            "p_done": {lib.goals[g]: float(done[g] / total) for g in np.flatnonzero(done > 0).tolist()},
            "attribution": att,
            "next_by_goal": next_by_goal,
        }
        times = self._times(att)
        if times is not None:
            info["times"] = times.to_dict()
        return GoalBelief(
            goals=lib.goals,
            probabilities=tuple(active.tolist()),
            next_actions=top_pairs(terms, overall, self.top_k),
            n_observations=self._n,
            time_ns=time_ns,
            flags=flags,
            explanations=tuple(expl),
            info=info,
        )

    def _times(self, att: dict[str, float], now: float | None = None) -> TimePrediction | None:
        sym, t0, t1 = self._last
        if self.library.durations is None or t0 is None:
            return None
        if now is None:
            now = t1 if t1 is not None else t0
        ended = t1 is not None and now >= t1
        return predict_times(
            self.library.durations,
            sym,
            max(now - t0, 0.0),
            {g: p for g, p in att.items() if g != "noise"},
            self.library.goals,
            ended=ended,
            since_end=max(now - t1, 0.0) if (ended and t1 is not None) else 0.0,
        )

    def predict_times(self, now: float, *, ongoing: bool = False) -> TimePrediction | None:
        """Remaining time of the last observed activity and the next start, asked at ``now`` (seconds);
        ``ongoing``: the activity has not ended yet (its end time, if given, is ignored)."""
        sym, t0, t1 = self._last
        if ongoing:
            self._last = (sym, t0, None)
        try:
            return self._times(self._belief.info.get("attribution", {}), now)
        finally:
            self._last = (sym, t0, t1)
