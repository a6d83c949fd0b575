"""The concurrent-goals model as tables: joint states (several plans under way) and their one-event moves.

A **joint state** is a set of at most ``K`` (``max_concurrent``) plan states of *distinct* goals, each a
state of the single-goal execution model compiled by :class:`~parc.recognition.compiled.CompiledModel`
(goal, partial plan tree, pending action). It is stored as one row of ``K`` state ids sorted by goal,
``-1`` for an empty slot, and keyed by one integer. One **event** from ``X = (x_1..x_n)``:

- with probability ``σ(X) = start_probability`` when ``n < K`` and a goal is left (else 0), a new plan
  starts: goal ``g`` among those not in ``X`` with probability ∝ its prior, and its initial state takes
  one event of its own table;
- otherwise one *unfinished* plan, chosen uniformly, takes one event of its table (emission: correct,
  mislabeled, extraneous with its action held pending; or silent: a missing action); when every plan is
  finished, the after-the-end law of the single-goal model (``after_end`` emission or the end).

A silent event is followed by another event (the start chance again). With ``K = 1`` no plan ever starts
after the first, and this *is* the single-goal model: the same tables, the same law. An emission is
**attributed** to the goal of the plan that took the event, or to noise (an extraneous symbol while the
action stays pending, an emission after the end) — :data:`NOISE`.

Everything is vectorised over the joint states: one gather per slot of the per-symbol sparse rows of the
single-goal tables, so a step costs ~ (joint states) × (events per plan state emitting the symbol).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from parc.plan.execution import ExecutionModel
from parc.recognition.compiled import SILENT, CompiledModel

__all__ = ["NOISE", "JointModel", "JointSet", "Moves"]

NOISE = -1  # attribution of an emission that no plan's action explains (extraneous, after the end)

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


class JointSet:
    """Weighted joint states: ``rows`` (M × K state ids, -1 = empty slot), ``w`` (M), ``key`` (M)."""

    __slots__ = ("key", "rows", "shares", "w")

    def __init__(self, rows: IntArray, w: FloatArray, key: IntArray) -> None:
        self.rows, self.w, self.key = rows, w, key
        self.shares: tuple[FloatArray, FloatArray, FloatArray] | None = None  # memo of JointModel.shares

    def __len__(self) -> int:
        return len(self.w)


class Moves:
    """The events of one move of a :class:`JointSet`: successor rows, weights, source index, emitter goal."""

    __slots__ = ("emitter", "rows", "src", "w")

    def __init__(self, rows: IntArray, w: FloatArray, src: IntArray, emitter: IntArray) -> None:
        self.rows, self.w, self.src, self.emitter = rows, w, src, emitter


class JointModel:
    """The tables of the concurrent model over one fully compiled single-goal :class:`CompiledModel`."""

    def __init__(self, execution: ExecutionModel, max_concurrent: int, start_probability: float, max_states: int):
        if max_concurrent < 1:
            msg = f"max_concurrent: expected a number of plans >= 1, found {max_concurrent}"
            raise ValueError(msg)
        if not 0.0 <= start_probability < 1.0:
            msg = f"start_probability: expected a probability in [0, 1), found {start_probability}"
            raise ValueError(msg)
        if execution.sequential_goals:
            msg = "concurrent goals: sequential_goals is a different model (one goal after another); leave it off"
            raise ValueError(msg)
        self.K = max_concurrent
        self.s = start_probability
        cm = CompiledModel(execution, max_states=max_states + 1)
        cm.compile_all()
        self.cm = cm
        sp = cm.matrices()
        n = cm.n_states
        self.n = n
        self.base = n + 1
        if float(self.base) ** self.K >= 2.0**62:
            msg = f"max_concurrent={self.K}: too many plans for {n} plan states (joint keys overflow)"
            raise ValueError(msg)
        self.goal = cm.goal[:n].copy()
        self.finished = cm.finished[:n].copy()
        self.pending = np.array([s[2] >= 0 for s in cm.states], dtype=bool)
        self.csr: dict[int, tuple[IntArray, IntArray, FloatArray, npt.NDArray[np.bool_]]] = {}
        for o, (r, c, v) in sp.groups.items():
            indptr = np.searchsorted(r, np.arange(n + 1)).astype(np.int64)
            noise = self.pending[c] | self.finished[r]
            self.csr[o] = (indptr, c.astype(np.int64), v, noise)
        ids, p = cm.initial()
        prior = np.zeros(cm.n_goals)
        prior[cm.goal[ids]] = p / p.sum()
        self.prior = prior
        self.init_state = np.full(cm.n_goals, -1, dtype=np.int64)
        self.init_state[cm.goal[ids]] = ids
        self.pow = self.base ** np.arange(self.K, dtype=np.int64)
        ip, _, sv, _ = self.csr[SILENT]
        self.silent_out = np.add.reduceat(np.append(sv, 0.0), ip[:-1]) * (np.diff(ip) > 0)
        _, fold_act = cm.folded(np.arange(n, dtype=np.int64))
        tot = fold_act.sum(axis=1, keepdims=True)
        self.next_act = np.divide(fold_act, tot, out=np.zeros_like(fold_act), where=tot > 0)

    # -- joint sets -------------------------------------------------------------------------------
    def keys(self, rows: IntArray) -> IntArray:
        return np.asarray(((rows + 1) * self.pow).sum(axis=1), dtype=np.int64)

    def initial(self) -> JointSet:
        gs = np.flatnonzero(self.prior > 0)
        rows = np.full((len(gs), self.K), -1, dtype=np.int64)
        rows[:, 0] = self.init_state[gs]
        return JointSet(rows, self.prior[gs].copy(), self.keys(rows))

    def merge(self, mv: Moves) -> tuple[JointSet, IntArray]:
        """Merge equal successor rows: the new set and, per move, its index in it."""
        key = self.keys(mv.rows)
        uk, first, inv = np.unique(key, return_index=True, return_inverse=True)
        w = np.bincount(inv, weights=mv.w, minlength=len(uk))
        return JointSet(mv.rows[first], np.asarray(w, dtype=np.float64), uk.astype(np.int64)), inv.astype(np.int64)

    def slot_goals(self, rows: IntArray) -> IntArray:
        g = np.where(rows >= 0, self.goal[np.maximum(rows, 0)], -1)
        return np.asarray(g, dtype=np.int64)

    def shares(self, rows: IntArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per joint row: σ (start chance), the acting weight of each slot (M × K), and of "start"
        split per goal (M × goals) — the event's first choice (who acts)."""
        m, k = rows.shape
        full = rows >= 0
        nplans = full.sum(axis=1)
        gs = self.slot_goals(rows)
        avail = np.repeat(self.prior[None, :], m, axis=0)
        for j in range(k):
            has = gs[:, j] >= 0
            avail[np.flatnonzero(has), gs[has, j]] = 0.0
        mass = avail.sum(axis=1)
        sigma = np.where((nplans < self.K) & (mass > 0), self.s, 0.0)
        start = avail * np.divide(sigma, mass, out=np.zeros(m), where=mass > 0)[:, None]
        unf = full & ~self.finished[np.maximum(rows, 0)]
        u = unf.sum(axis=1)
        act = np.where(unf, ((1.0 - sigma) / np.maximum(u, 1))[:, None], 0.0)
        none = (u == 0) & full[:, 0]
        act[none, 0] = 1.0 - sigma[none]
        return sigma, act, start

    def shares_of(self, js: JointSet) -> tuple[FloatArray, FloatArray, FloatArray]:
        if js.shares is None:
            js.shares = self.shares(js.rows)
        return js.shares

    def silent_next(self, js: JointSet) -> float:
        """The mass of the next silent layer of ``js`` (without building it)."""
        _, act, start = self.shares_of(js)
        full = js.rows >= 0
        out = (act * np.where(full, self.silent_out[np.maximum(js.rows, 0)], 0.0)).sum(axis=1)
        out += start @ self.silent_out[np.maximum(self.init_state, 0)]
        return float(js.w @ out)

    # -- moves ------------------------------------------------------------------------------------
    def moves(self, js: JointSet, o: int) -> Moves:
        """Every event of the joint states ``js`` that emits symbol ``o`` (or is :data:`SILENT`): one gather
        of the single-goal rows over every (joint state, acting plan) pair, starts included."""
        indptr, cols, vals, noise = self.csr[o]
        rows = js.rows
        _, act, start = self.shares_of(js)
        j_act, k_act = np.nonzero(act)
        j_st, g_st = np.nonzero(start)
        who = np.concatenate((j_act, j_st))
        slot = np.concatenate((k_act, np.full(len(j_st), self.K - 1, dtype=np.int64)))
        sid = np.concatenate((rows[j_act, k_act], self.init_state[g_st]))
        share = np.concatenate((act[j_act, k_act], start[j_st, g_st]))
        lens = indptr[sid + 1] - indptr[sid]
        tot = int(lens.sum())
        if tot == 0:
            z = np.zeros(0, dtype=np.int64)
            return Moves(np.zeros((0, self.K), dtype=np.int64), np.zeros(0), z, z.copy())
        pos = np.repeat(np.arange(len(sid), dtype=np.int64), lens)
        first = np.cumsum(lens) - lens
        idx = indptr[sid][pos] + (np.arange(tot, dtype=np.int64) - first[pos])
        src = who[pos]
        new = rows[src]
        kk = slot[pos]
        new[np.arange(tot), kk] = cols[idx]
        started = pos >= len(j_act)
        if started.any() and self.K > 1:  # a new plan went to the last slot: restore the goal order
            sub = new[started]
            gk = np.where(sub >= 0, self.goal[np.maximum(sub, 0)], 1 << 30)
            if self.K == 2:  # one comparison: the new plan goes first when its goal comes first
                swap = gk[:, 1] < gk[:, 0]
                sub[swap] = sub[swap][:, ::-1]
                new[started] = sub
            else:
                order = np.argsort(gk, axis=1, kind="stable")
                new[started] = np.take_along_axis(sub, order, axis=1)
        w = js.w[src] * share[pos] * vals[idx]
        emitter = np.where(noise[idx], NOISE, self.goal[sid[pos]])
        return Moves(new, w, src, emitter)

    def next_actions(self, js: JointSet) -> tuple[FloatArray, FloatArray]:
        """The next true action: overall law (over who acts next) and, per goal, the law of that goal's
        plan (goals × terminals, rows of inactive goals 0), each weighted by the joint weights."""
        rows = js.rows
        _, act, start = self.shares_of(js)
        t = self.cm.n_terminals
        overall = np.zeros(t)
        per_goal = np.zeros((self.cm.n_goals, t))
        full = rows >= 0
        sids = rows[full]
        na = self.next_act[sids]
        wk = np.broadcast_to(js.w[:, None], rows.shape)[full]
        overall += np.einsum("i,ij->j", wk * act[full], na)
        onehot = np.zeros((len(sids), self.cm.n_goals))
        onehot[np.arange(len(sids)), self.goal[sids]] = wk
        per_goal += np.einsum("ig,ij->gj", onehot, na)
        init = self.next_act[np.maximum(self.init_state, 0)] * (self.init_state >= 0)[:, None]
        overall += np.einsum("g,gj->j", js.w @ start, init)
        return overall, per_goal

    def closure(
        self,
        js: JointSet,
        tol: float,
        max_chain: int,
        cap: Callable[[JointSet], tuple[JointSet, IntArray]] | None = None,
    ) -> list[tuple[JointSet, IntArray, IntArray, FloatArray]]:
        """The layers of the silent closure, ``[(js, ·), (S js, src, dst, p), (S² js, …), …]``, until the
        silent mass left is below ``tol`` of the total; ``src``/``dst``/``p``: the silent moves from the
        previous layer (indices into it and into this layer, transition probabilities). ``cap`` (the
        filter): reduces a layer to fewer states, returning old index → new index (-1: dropped)."""
        z = np.zeros(0, dtype=np.int64)
        layers: list[tuple[JointSet, IntArray, IntArray, FloatArray]] = [(js, z, z, np.zeros(0))]
        total = float(js.w.sum())
        cur = js
        for _ in range(max_chain):
            if cap is not None and self.silent_next(cur) <= tol * total:
                break  # the filter drops a silent layer lighter than tol (the exact recognizer keeps it)
            mv = self.moves(cur, SILENT)
            if len(mv.w) == 0 or float(mv.w.sum()) <= 0:
                break
            nxt, inv = self.merge(mv)
            p = mv.w / cur.w[mv.src]
            src = mv.src
            if cap is not None:
                nxt, remap = cap(nxt)
                inv = remap[inv]
                ok = inv >= 0
                src, inv, p = src[ok], inv[ok], p[ok]
            layers.append((nxt, src, inv, p))
            if float(nxt.w.sum()) <= tol * total:
                break
            cur = nxt
        return layers
