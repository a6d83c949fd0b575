"""The pruned exact step: the exact recognizer's eager tables, its Bayes step pushed from the kept support only.

:class:`~parc.recognition.exact.ExactRecognizer` moves dense vectors over every reachable state at every
observation (27,064 states: the emission's 104k entries, up to 64 silent passes over 52k, the prediction's
174k), although with the paper's noise most of the belief's mass sits on a few thousand states and the rest
is tiny. :class:`PrunedRecognizer` keeps the same compiled tables, in row-compressed form (one row of
entries per state: :class:`PrunedTables`), and after each emission keeps only the states whose normalised
mass is at least ``threshold``; the silent closure (its chain states below ``threshold`` dropped too), the
next emission and the prediction then start from the kept states' rows, so a step's cost follows the
support, not the library. The step is one compiled call (numba, the ``fast`` extra:
:mod:`parc.recognition.pruned_numba`); without numba the class refuses, naming the extra, and ``auto``
keeps the exact recognizer.

The rows are *blocks* of forward-equivalent states (:mod:`parc.recognition.lumping`: same goal, flag,
prediction and moves into the blocks; the forward filter over the blocks is the exact one summed over each
block), so the step runs over fewer, heavier rows: 27,064 states are 7,230 blocks on the paper's
experiment-2 library. Goal posteriors, ``p_finished`` and the prediction are exact to rounding at threshold 0;
an explanation is its block's (the first state's plan tree, the block's mass).

What is dropped is reported as the bounded recognizer (:mod:`parc.recognition.bounded`) reports it, with the
same ``info`` keys: ``discarded_mass`` (this step), ``discarded_total`` (``1 - Π (1 - dropped share)``, an
estimate of the error), ``error_bound`` (a provable upper bound on the total-variation distance of the
belief over execution states to the exact one: the *ghost* of the dropped mass, multiplied at each step by
the largest probability any state gives to the symbol), and ``threshold``. With ``threshold = 0`` nothing is
dropped and the belief is the exact recognizer's to rounding (the sums run in the support's order, not by
state id; tested). Deterministic: the support's order is a function of the observations alone.

:func:`probe_work` measures, on a few seeded sampled scenarios, the entries a step visits (per observation,
for each threshold): ``auto`` turns it into an estimated cost against its time budget
(:mod:`parc.recognition.auto`), without timing anything, so its choice does not depend on the machine's load.

Size: the recognizer and the row-compressed tables only it reads (:class:`PrunedTables`, built from the exact
recognizer's), with the probes ``auto`` runs on it: one role, the pruned step (about 530 lines).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from parc.plan.execution import ExecState, ExecutionModel, Symmetry
from parc.plan.library import PlanLibrary
from parc.recognition.belief import (
    FLAG_FINISHED,
    FLAG_TRUNCATED,
    GoalBelief,
    PlanHypothesis,
    fast_belief,
    fast_hypothesis,
)
from parc.recognition.compiled import (
    FLAG_UNEXPLAINED,
    SILENT,
    CompiledModel,
    SparseModel,
    resolve_execution,
    unknown_symbol_belief,
)
from parc.recognition.drop_ledger import ROULETTE_SEED, DropLedger
from parc.recognition.kernels import switched_off
from parc.recognition.lumping import forward_blocks

if TYPE_CHECKING:
    from parc.recognition.exact import ExactRecognizer

__all__ = ["PrunedRecognizer", "PrunedTables", "available", "installed", "kernel", "probe_streams", "probe_work", "why_not"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

_FINISHED = frozenset({FLAG_FINISHED})
_TRUNCATED = frozenset({FLAG_TRUNCATED})


def _named_pairs(terms: tuple[str, ...], idx: list[int], val: list[float]) -> tuple[tuple[str, float], ...]:
    """The top (index, value) lists as (name, value) pairs, -1 past the positive ones (as ``exact``'s)."""
    if len(idx) == 3 and idx[2] >= 0:
        i, j, k = idx
        x, y, z = val
        return ((terms[i], x), (terms[j], y), (terms[k], z))
    return tuple([(terms[i], v) for i, v in zip(idx, val, strict=True) if i >= 0])

_state: dict[str, Any] = {}


def kernel() -> Any:
    """The compiled step's module (:mod:`parc.recognition.pruned_numba`), or None (no numba, or
    ``PARC_KERNELS=numpy``: :func:`why_not` says which)."""
    if switched_off():
        return None
    if "k" not in _state:
        try:
            from parc.recognition import pruned_numba as k
        except ImportError as exc:
            _state["why"] = f"numba is not installed ({exc}; the 'fast' extra)"
            _state["k"] = None
        else:
            _state["k"] = k
    return _state["k"]


def installed() -> bool:
    """Whether the pruned step would run here, without importing numba (its module is found, and
    ``PARC_KERNELS`` is not ``numpy``): what ``auto`` asks before it counts states."""
    if switched_off():
        return False
    if "k" in _state:
        return _state["k"] is not None
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def available() -> bool:
    """Whether the pruned step can run here (numba imports and ``PARC_KERNELS`` is not ``numpy``)."""
    return kernel() is not None


def why_not() -> str:
    """Why the pruned step cannot run ('' when it can)."""
    if off := switched_off():
        return off
    kernel()
    return str(_state.get("why", ""))


def _pairs(cols: npt.NDArray[Any], vals: npt.NDArray[Any]) -> FloatArray:
    """Entries as (column, value) pairs side by side in one float64 array (a column is exact in a float64): a
    row's entries are then one run of memory, read with one cache miss where two arrays cost two."""
    out = np.empty(2 * len(cols))
    out[0::2] = cols
    out[1::2] = vals
    return out


def _csr(rows: IntArray, n: int) -> IntArray:
    """Row pointers (``n + 1``) of entries sorted by row."""
    out: IntArray = np.searchsorted(rows, np.arange(n + 1)).astype(np.int64)
    return out


def _lumped(
    block: IntArray, is_rep: npt.NDArray[np.bool_], nb: int, rows: Any, cols: Any, vals: Any
) -> tuple[IntArray, IntArray, FloatArray]:
    """The entries of the blocks' first states, their columns the blocks: (block, block, mass), by (row, col)."""
    r, c, v = np.asarray(rows, np.int64), np.asarray(cols, np.int64), np.asarray(vals, np.float64)
    sel = is_rep[r]
    u, inv = np.unique(block[r[sel]] * nb + block[c[sel]], return_inverse=True)
    mass = np.asarray(np.bincount(inv.reshape(-1), weights=v[sel], minlength=len(u)), np.float64)
    return np.asarray(u // nb, np.int64), np.asarray(u % nb, np.int64), mass


def _prediction_profiles(cm: CompiledModel, n: int, t: int) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """The prediction's entries of every state (see :class:`PrunedTables`): (state, profile, mass) in the
    order of (state, true action), and the profiles' rows ``pp`` (profiles x ``2 t + 1``: the next symbols,
    the true actions behind them, the end)."""
    ne = cm.n_entries
    own, sym, act, prob = cm.owner[:ne], cm.sym[:ne], cm.act[:ne], cm.prob[:ne]
    loud = (sym != SILENT) & (own < n)  # (states compiled after the tables, if any, are not in them)
    own, sym, act, prob = own[loud], sym[loud], act[loud], prob[loud]
    w = t + 1  # the profile's columns: the next symbols, the end (t)
    col = np.where(sym >= 0, sym, t).astype(np.int64)
    u, inv = np.unique(own * (t + 1) + (act + 1), return_inverse=True)
    dense = np.bincount(inv.reshape(-1) * w + col, weights=prob, minlength=len(u) * w).reshape(-1, w)
    mass = dense.sum(axis=1)
    prof = dense / np.where(mass > 0, mass, 1.0)[:, None]
    g_own, g_act = u // (t + 1), u % (t + 1) - 1
    keys, first, kinv = np.unique(np.column_stack([g_act, np.round(prof, 13)]), axis=0, return_index=True,
                                  return_inverse=True)  # fmt: skip
    kinv = kinv.reshape(-1)
    canon, p_act = prof[first], keys[:, 0].astype(np.int64)
    off = np.flatnonzero(np.abs(prof - canon[kinv]).max(axis=1, initial=0.0) > 1e-15)
    if len(off):  # not equal to rounding: a profile of their own
        kinv[off] = len(canon) + np.arange(len(off))
        canon, p_act = np.concatenate([canon, prof[off]]), np.concatenate([p_act, g_act[off]])
    pp = np.zeros((len(canon), 2 * t + 1))
    pp[:, :t] = canon[:, :t]
    acts = np.flatnonzero(p_act >= 0)
    pp[acts, t + p_act[acts]] = canon[acts, :t].sum(axis=1)
    pp[:, 2 * t] = canon[:, t]
    return g_own.astype(np.int64), kinv.astype(np.int64), mass, pp


class PrunedTables:
    """The eager tables of a :class:`~parc.recognition.compiled.SparseModel`, one row of entries per state:
    the emission of each symbol (``eptr[o, s]`` .. ``eptr[o, s + 1]``: entries of ``ed``, (column, value) pairs
    side by side), and the closure's row (``cptr[s]`` .. ``cptr[s + 1]`` of ``cd``: the silent moves, (column,
    value) pairs, then the prediction's entries, (``n + q``, mass) pairs for profile ``q``: columns past the
    states, so that one loop sums both).

    The prediction's entries factor the noise out: a state's loud events (and its end) are summed by true
    action, and each sum is its mass times a *profile*, the vector over the next symbols and the end
    normalised. With the noise model a profile depends on the true action only (the correct, mislabeled and
    extraneous shares of the symbols; the end of a plan: the after-end law), so a library has about ``t + 1``
    of them, and a state's ``2 t + 1`` prediction numbers (next symbols, true actions, end) become about one
    entry per next action: ``pp[q]`` holds the ``2 t + 1`` numbers of a unit of profile ``q``. Profiles equal
    to 1e-13 are merged (checked to 1e-15, else kept apart): the prediction is the exact tables' to rounding.
    The closure reads the prediction's entries of the states it moves, from the same row, while they are in
    the cache (the prediction is linear in the occupancy)."""

    def __init__(self, cm: CompiledModel, sp: SparseModel, *, lump: bool = True) -> None:
        n, t = sp.n, sp.n_terminals
        self.t = t
        empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
        groups = {o: sp.groups.get(o, empty) for o in (SILENT, *range(t))}
        q_own, q_id, q_mass, self.pp = _prediction_profiles(cm, n, t)
        goal, finished = cm.goal[:n], cm.finished[:n]
        #: the block of each state (:mod:`~parc.recognition.lumping`), and each block's first state: the
        #: tables' rows are the blocks' (the identity without ``lump``, or where no two states are equivalent)
        self.block = forward_blocks(n, goal, finished, groups, (q_own, q_id, q_mass)) if lump else np.arange(n)
        nb = int(self.block.max()) + 1 if n else 0
        self.rep = np.full(nb, -1, np.int64)
        self.rep[self.block[::-1]] = np.arange(n)[::-1]
        if nb < n:
            is_rep = np.zeros(n, np.bool_)
            is_rep[self.rep] = True
            groups = {o: _lumped(self.block, is_rep, nb, *g) for o, g in groups.items()}
            sel = is_rep[q_own]
            q_own, q_id, q_mass = self.block[q_own[sel]], q_id[sel], q_mass[sel]
            goal, finished = goal[self.rep], finished[self.rep]
        n = nb
        self.n = n
        cols, vals, ptrs = [], [], []
        offset = 0
        for o in range(t):
            r, c, v = groups[o]  # sorted by (row, col): np.unique's order
            ptrs.append(_csr(np.asarray(r, np.int64), n) + offset)
            cols.append(c)
            vals.append(v)
            offset += len(r)
        self.eptr = np.ascontiguousarray(np.stack(ptrs) if ptrs else np.zeros((0, n + 1)), np.int64)
        self.ed = _pairs(np.concatenate(cols) if cols else np.zeros(0), np.concatenate(vals) if vals else np.zeros(0))
        sr, sc, sv = groups[SILENT]
        own = np.concatenate([np.asarray(sr, np.int64), q_own])
        part = np.concatenate([np.zeros(len(sr), np.int64), np.ones(len(q_own), np.int64)])
        order = np.lexsort((part, own))  # stable: each part keeps its order
        self.cptr = _csr(own[order], n)
        ccols = np.concatenate([np.asarray(sc, np.int64), n + q_id])  # the prediction's entries past the states
        self.cd = _pairs(ccols[order], np.concatenate([sv, q_mass])[order])
        self.goal = np.ascontiguousarray(goal, np.int64)
        self.finished = np.ascontiguousarray(finished, np.bool_)
        self.nbytes = sum(a.nbytes for a in (self.eptr, self.ed, self.cptr, self.cd, self.pp))

    def scratch(self) -> dict[str, Any]:
        """A fresh belief and scratch (the step leaves the sums and bits zeroed)."""
        n = max(self.n, 1)
        return {
            "st": np.zeros(3, np.int64), "b_ids": np.zeros(n, np.int64), "b_w": np.zeros(n),
            "occ_ids": np.zeros(n, np.int64), "occ_w": np.zeros(n), "acc": np.zeros(n),
            "bits": np.zeros((n + 63) // 64, np.int64), "lay": np.zeros(n + len(self.pp)),
            "lbits": np.zeros((n + len(self.pp) + 63) // 64, np.int64),
            "cur_ids": np.zeros(n, np.int64), "cur_w": np.zeros(n), "lst": np.zeros(n + len(self.pp), np.int64),
            "out": np.zeros(7), "kacc": np.zeros(max(len(self.pp), 1)),
        }  # fmt: skip


class PrunedRecognizer:
    """Exact forward filtering over the eager tables, the states below ``threshold`` dropped after each step
    (see the module docstring).

    Parameters
        ``threshold``: normalised mass below which a state is dropped (0: nothing dropped); ``base``: an
        :class:`~parc.recognition.exact.ExactRecognizer` of the same execution whose compiled tables are
        reused (``auto`` passes its own), else one is built (``max_states``, ``n_reachable``, ``large_symmetry`` as its);
        ``tol``, ``top_k``, ``explain_k``, ``sequential_goals``, ``execution``: as every recognizer's;
        ``lump``: the tables' rows are blocks of forward-equivalent states (default), else one per state;
        ``roulette``, ``chain_floor``: the unbiased cut and the closure's floor as a share of the threshold, as the
        bounded recognizer's (:class:`~parc.recognition.bounded.BoundedRecognizer`; the offsets from a generator of
        fixed seed, seeded again by :meth:`reset`).
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        execution: ExecutionModel | None = None,
        threshold: float = 1e-7,
        max_states: int = 200_000,
        top_k: int = 3,
        explain_k: int = 3,
        sequential_goals: bool = False,
        tol: float = 1e-10,
        n_reachable: int | None = None,
        base: ExactRecognizer | None = None,
        tables: PrunedTables | None = None,
        lump: bool = True,
        large_symmetry: Symmetry = "residual",
        roulette: bool = False,
        chain_floor: float = 1.0,
    ) -> None:
        if not 0.0 <= threshold < 1.0:
            msg = f"threshold: expected a mass in [0, 1), found {threshold}"
            raise ValueError(msg)
        if not 0.0 < chain_floor <= 1.0:
            msg = f"chain_floor: expected a share of the threshold in (0, 1], found {chain_floor}"
            raise ValueError(msg)
        k = kernel()
        if k is None:
            msg = f"the pruned exact step needs numba (the 'fast' extra: pip install 'parc[fast]'): {why_not()}"
            raise ImportError(msg)
        self._k = k
        self.library = library
        self.execution = resolve_execution(library, execution, sequential_goals, "PrunedRecognizer")
        if base is None:
            from parc.recognition.exact import ExactRecognizer

            base = ExactRecognizer(
                library, execution=self.execution, max_states=max_states, top_k=top_k, explain_k=0, tol=tol,
                n_reachable=n_reachable, large_symmetry=large_symmetry,
            )  # fmt: skip
        self.execution = base.execution  # (over canonical states where the unreduced ones exceed max_states)
        self.n_reachable = base.n_reachable
        self._cm: CompiledModel = base._cm
        self.threshold = float(threshold)
        self.roulette = roulette
        self.chain_floor = chain_floor
        self.top_k = max(int(top_k), 0)
        self.explain_k = max(int(explain_k), 0)
        self.tol = tol
        self.tables = tables if tables is not None else PrunedTables(self._cm, base._sp, lump=lump)
        self._s = self.tables.scratch()
        self._bound = self._cm.emission_bound()
        self._ledger = DropLedger()
        cm = self._cm
        t = cm.n_terminals
        self._g = np.zeros(cm.n_goals)
        self._pred = np.zeros(2 * t + 1)
        kk = max(self.top_k, 1)
        self._ai, self._av = np.zeros(kk, np.int64), np.zeros(kk)
        self._si, self._sv = np.zeros(kk, np.int64), np.zeros(kk)
        self._top = np.zeros(max(self.explain_k, 1), np.int64)
        self._lanes = np.zeros(4 * max(cm.n_goals, 2 * t + 1))
        self._unknown: set[str] = set()
        self._described: dict[int, tuple[str, str, tuple[str, ...]]] = {}
        tb, sc = self.tables, self._s
        self._close_args = (
            tb.cptr, tb.cd, sc["st"], sc["b_ids"], sc["b_w"], sc["occ_ids"], sc["occ_w"], sc["acc"], sc["bits"],
            sc["lay"], sc["lbits"], sc["cur_ids"], sc["cur_w"], sc["lst"], sc["kacc"], sc["out"],
        )  # fmt: skip
        self._sum_args = (
            tb.pp, sc["kacc"], tb.goal, tb.finished, tb.t, self.top_k, self.explain_k, sc["st"], sc["b_ids"],
            sc["b_w"], sc["occ_ids"], sc["occ_w"], sc["out"], self._g, self._pred, self._ai, self._av, self._si,
            self._sv, self._top, self._lanes,
        )  # fmt: skip
        self._emit_args = (
            tb.eptr, tb.ed, sc["st"], sc["b_ids"], sc["b_w"], sc["occ_ids"], sc["occ_w"], sc["acc"], sc["bits"],
            sc["lst"], sc["out"],
        )  # fmt: skip
        self.reset()

    # -- state ----------------------------------------------------------------------------------
    def reset(self) -> None:
        cm = self._cm
        ids, p = cm.initial()
        ids, w = cm.aggregate(ids, np.asarray(p, dtype=np.float64) / float(np.sum(p)))
        if self.tables.n < len(self.tables.block):  # the blocks of the initial states
            u, inv = np.unique(self.tables.block[ids], return_inverse=True)
            w = np.asarray(np.bincount(inv.reshape(-1), weights=w, minlength=len(u)), np.float64)
            ids = u.astype(np.int64)
        s = self._s
        s["st"][:] = 0
        s["b_ids"][: len(ids)] = ids
        s["b_w"][: len(ids)] = w
        s["st"][0] = len(ids)
        self._ledger.reset()
        self._rng = np.random.default_rng(ROULETTE_SEED)
        self._pending = 0.0
        self._n = 0
        self.log_evidence = 0.0
        self._close()
        self._belief = self._make(None, frozenset())

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    @property
    def error_bound(self) -> float:
        """Upper bound on the total-variation distance of the current belief to the exact one."""
        return self._ledger.error_bound

    @property
    def n_support(self) -> int:
        """States of the current belief."""
        return int(self._s["st"][0])

    @property
    def work(self) -> int:
        """Table entries and states visited since the last :meth:`reset` (the cost :func:`probe_work` reads)."""
        return int(self._s["st"][2])

    @property
    def stats(self) -> dict[str, Any]:
        return {"n_reachable": self.n_reachable, "n_rows": self.tables.n, "n_support": self.n_support,
                "threshold": self.threshold, **self._cm.stats}  # fmt: skip

    def state_distribution(self) -> list[tuple[ExecState, float]]:
        """The current belief over execution states, most probable first (ties: by state id). With lumped
        tables, over their blocks: each block's first state with the block's mass (:meth:`by_block` puts another
        distribution in that form)."""
        nb = self.n_support
        ids, w = self._s["b_ids"][:nb], self._s["b_w"][:nb]
        order = np.lexsort((ids, -w))
        rep = self.tables.rep
        return [(self._cm.state_of(int(rep[ids[j]])), float(w[j])) for j in order.tolist()]

    def by_block(self, dist: Sequence[tuple[ExecState, float]]) -> list[tuple[ExecState, float]]:
        """A distribution over execution states (an exact recognizer's :meth:`state_distribution`) summed over
        the tables' blocks, in the form of :meth:`state_distribution` (the identity without lumping)."""
        cm, tb = self._cm, self.tables
        blocks = np.array([tb.block[cm.intern(st)] for st, _ in dist], np.int64)
        w = np.bincount(blocks, weights=[p for _, p in dist], minlength=tb.n)
        ids = np.flatnonzero(w > 0)
        order = np.lexsort((ids, -w[ids]))
        return [(cm.state_of(int(tb.rep[ids[j]])), float(w[ids[j]])) for j in order.tolist()]

    # -- the step -------------------------------------------------------------------------------
    def _close(self) -> None:
        self._k.close(self.threshold * self.chain_floor, self.tol, self._cm.max_chain, *self._close_args)
        self._pending = float(self._s["out"][2])

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        cm = self._cm
        self._n += 1
        o = cm.symbol_id(symbol)
        if o is None:
            self._belief = unknown_symbol_belief(
                self._belief, symbol, self._unknown, self.library.name, self._n, time_ns
            )
            return self._belief
        pending = self._pending  # the previous closure's
        u = float(self._rng.random()) if self.roulette and self.threshold > 0 else -1.0
        bad = self._k.emit_prune(o, self.threshold, u, *self._emit_args)
        out = self._s["out"]
        if bad:
            self._ledger.unexplained(pending)
            self._belief = self._make(time_ns, frozenset({FLAG_UNEXPLAINED}))
            return self._belief
        z, d, added = float(out[0]), float(out[1]), float(out[6])
        self.log_evidence += math.log(z)
        self._ledger.step(z, d, pending, float(self._bound[o]), added)
        if d > 0 or added > 0:
            self.log_evidence += math.log1p(-(d - added))
        self._close()
        self._belief = self._make(time_ns, frozenset())
        return self._belief

    def observe_many(self, symbols: Sequence[str], *, time_ns: int | None = None) -> list[GoalBelief]:
        """:meth:`observe` of each symbol in turn."""
        return [self.observe(sym, time_ns=time_ns) for sym in symbols]

    def _make(self, time_ns: int | None, flags: frozenset[str]) -> GoalBelief:
        self._k.summarise(*self._sum_args)
        return self._finish(time_ns, flags)

    def _finish(self, time_ns: int | None, flags: frozenset[str]) -> GoalBelief:
        """The belief from the numbers :func:`~parc.recognition.pruned_numba.summarise` left (built as
        ``belief.fast_belief`` builds it; each block's explanation text memoised)."""
        cm, s = self._cm, self._s
        _, _, _, fin, p_end, total = s["out"][:6].tolist()
        if fin > 0.5:
            flags = flags | _FINISHED
        if cm.em.n_truncated > 0:
            flags = flags | _TRUNCATED
        lib = self.library
        terms = lib.terminals
        expl: tuple[PlanHypothesis, ...] = ()
        st = s["st"].tolist()
        nb = st[0]
        if self.explain_k > 0:
            hyps = []
            ids, w, rep = s["b_ids"], s["b_w"], self.tables.rep
            described = self._described  # per state: its goal's name, tree and actions done (cm.explain's)
            for j in self._top[: min(self.explain_k, nb)].tolist():
                sid = int(rep[ids[j]])
                d = described.get(sid)
                if d is None:
                    d = described[sid] = (lib.goals[int(cm.goal[sid])], *cm.explain(sid))
                hyps.append(fast_hypothesis(d[0], float(w[j]) / total, d[1], d[2]))
            expl = tuple(hyps)
        acts: tuple[tuple[str, float], ...] = ()
        syms: tuple[tuple[str, float], ...] = ()
        k = self.top_k
        if k > 0:
            acts = _named_pairs(terms, self._ai[:k].tolist(), self._av[:k].tolist())
            syms = _named_pairs(terms, self._si[:k].tolist(), self._sv[:k].tolist())
        info = {
            "recognizer": "pruned",
            "n_states": nb,
            "n_enumerated": st[1],
            "log_evidence": self.log_evidence,
            "threshold": self.threshold,
            **self._ledger.info(),
            "p_finished": fin,
            "p_end": p_end,
        }
        return fast_belief(lib.goals, tuple(self._g.tolist()), acts, self._n, syms, time_ns, flags, expl, info)


def probe_streams(rec: PrunedRecognizer, count: int, seed: int, length: int) -> list[list[str]]:
    """``count`` observation streams of at most ``length`` symbols sampled from the recognizer's own model
    (its compiled tables: the noise and the silent moves included), with ``seed``: what :func:`probe_work`
    runs (``auto``'s estimate; recognition does not import the scenario sampler)."""
    cm = rec._cm
    rng = np.random.default_rng(seed)
    ids, p = cm.initial()
    terms = rec.library.terminals
    out = []
    for _ in range(count):
        sid = int(ids[rng.choice(len(ids), p=p / p.sum())])
        stream: list[str] = []
        while len(stream) < length:
            ev = int(cm.advance(np.array([sid], dtype=np.int64), rng)[0])
            if ev < 0 or int(cm.sym[ev]) < 0:  # the stream ends (or stays silent)
                break
            stream.append(terms[int(cm.sym[ev])])
            sid = int(cm.nxt[ev])
        out.append(stream)
    return out


def probe_work(rec: PrunedRecognizer, streams: Sequence[Sequence[str]], thresholds: Sequence[float]) -> list[float]:
    """Mean table entries and states a step visits per observation over ``streams`` (each from
    :meth:`~PrunedRecognizer.reset`), for each threshold (the recognizer is left reset, at its own)."""
    keep = rec.threshold
    out = []
    for th in thresholds:
        rec.threshold = float(th)
        work = steps = 0
        for stream in streams:
            rec.reset()
            start = rec.work
            for sym in stream:
                rec.observe(sym)
            work += rec.work - start
            steps += len(stream)
        out.append(work / max(steps, 1))
    rec.threshold = keep
    rec.reset()
    return out
