"""The execution model compiled into flat numpy tables, shared by both recognizers.

:meth:`parc.plan.execution.ExecutionModel.outcomes` gives the next emission of a state with every chain
of missing actions folded in. Folding is exact but the folded distribution of an early state can hold
tens of thousands of entries (every state reachable by unobserved actions), which is far too slow to
build and to draw from. This module keeps the *same law* in its step-wise form, the one the paper
describes ("missing observation: we expand the particle to obtain the next low-level action"): from a
state, one table row per possible next event,

- an **emission** ``(symbol, true action, next state, probability)``: correct, mislabeled, extraneous
  (the true action becomes ``pending``) or, after the end of a plan, an after-end emission (symbol = a
  terminal, action = -1) or "the stream ends" (symbol :data:`END`);
- a **silent** move ``(SILENT, action, next state, probability)``: the action happens unobserved
  (missing), or — in ``sequential_goals`` mode — a finished plan hands over to a new goal drawn from
  the priors.

Folding the silent moves (``outcomes = emissions + Σ silent · outcomes(next)``) gives back
``ExecutionModel.outcomes`` exactly (the test suite checks it), so the sampler, the particle filter and
the exact recognizer follow one law. The next true actions come from :meth:`ExecutionModel.next_steps`
(memoised there); the noise from the library's :class:`~parc.plan.noise.NoiseModel`, with the same
rates, confusion and extraneous distributions as the execution model and the sampler.

States are interned to integer ids; each compiled state owns one contiguous segment of the flat
arrays ``sym``, ``act``, ``nxt``, ``prob`` (sorted by symbol) and ``key`` (the segment's cumulative
distribution shifted by the segment's rank, so that one :func:`numpy.searchsorted` draws one event for
every particle at once). States are compiled lazily, the first time they need to move.

Size: one data structure — the interned states and their flat event tables — with the primitives both
recognizers use over it (draw, closure of the missing-action chains, folding, conditioned moves; issue 12 asks
that nothing outside reads its arrays, so they live here), plus :class:`SparseModel`, its matrix view for the
exact recognizer, and the few helpers that turn a population of its states into a belief.
"""

from __future__ import annotations

import dataclasses
import sys
import warnings
from collections.abc import Iterable
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from parc.errors import RecognitionWarning
from parc.plan.execution import DONE, ExecState, ExecutionModel
from parc.plan.library import PlanLibrary
from parc.recognition.belief import FLAG_FINISHED, FLAG_TRUNCATED, FLAG_UNKNOWN_SYMBOL, GoalBelief, PlanHypothesis
from parc.recognition.gc_pause import gc_paused, release_free_memory
from parc.recognition.state_index import StateIndex, resized

__all__ = [
    "END",
    "FLAG_UNEXPLAINED",
    "SILENT",
    "CompiledModel",
    "RecognitionWarning",
]

END = -1  # "the stream ends" (after the end of a plan, without sequential goals)
SILENT = -2  # a silent move: missing action, or hand-over to a new goal (sequential goals)

FLAG_UNEXPLAINED = "unexplained"  # the observation has probability 0 under every hypothesis kept
FOLD_TOL = 1e-9  # folded laws: silent (missing-chain) mass per state left out, far below any Monte Carlo error
COMPACT_KEEP = 0.5  # past max_states, the tables keep the most recently used states up to this share of it
PRED_ROWS_MAX = 64  # alphabets with 2 T + 1 <= this keep a prediction row per compiled state
COMPILE_CHUNK = 4096  # states compiled at once (bounds the padded matrix of their cumulative laws)
# the tables grow by this factor (not doubled: at 10^6 states a doubling leaves up to half of the tables unused and
# holds three times the old size while it copies; issue 21, round 8)
GROWTH = 1.5
FOLD_MAX_FRONTIER_PER_STATE = 8  # folded laws: bound on the states a fold walk may hold per folded state

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


_add_reduce = np.add.reduce  # what ndarray.sum computes on a 1-D array, without the Python wrapper


class CompiledModel(StateIndex):
    """An :class:`ExecutionModel` as lazily compiled event tables (see the module docstring).

    ``max_states`` bounds the number of interned states: :meth:`over_capacity` tells the owner when to
    call :meth:`rebuild` with the states it still needs (the particle filter does so between
    observations), which keeps memory flat on unbounded (recursive, sequential) executions.

    >>> from parc.plan.library import PlanLibrary, Rule
    >>> lib = PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("a", "b"), ((0, 1),)),))
    >>> cm = CompiledModel(ExecutionModel(lib))
    >>> s = cm.intern(cm.em.initial_state(0))
    >>> cm.ensure(np.array([s]))
    >>> [(lib.terminals[int(cm.sym[k])], float(cm.prob[k])) for k in cm.segment(s)]
    [('a', 1.0)]
    """

    def __init__(
        self,
        execution: ExecutionModel,
        *,
        max_states: int = 200_000,
        max_chain: int | None = None,
        compact: bool = False,
        max_bytes: int | None = None,
    ) -> None:
        self.em = execution
        self.library = execution.library
        self.n_terminals = execution.n_terminals
        self.n_goals = len(self.library.goals)
        self.max_states = max_states
        self.max_chain = execution.max_missing_chain if max_chain is None else max_chain
        # compact: the events' symbols and actions as int16 (int32 for 32,000 terminals or more) and their next
        # states as int32, 8 bytes an event instead of 24 (the filters' tables; issue 21, round 8)
        compact = compact and max_states < 2**31 - 1
        small_t = execution.n_terminals < 32_000
        self._ev_dtype: type[np.integer[Any]] = (np.int16 if small_t else np.int32) if compact else np.int64
        self._id_dtype: type[np.integer[Any]] = np.int32 if compact else np.int64
        self._in_place = compact  # (and grown in place: state_index.resized)
        # the tables' bound in bytes (:attr:`n_bytes`; None: none): past it :meth:`over_capacity` as past max_states
        self.max_bytes = max_bytes
        lib = self.library
        index = {t: i for i, t in enumerate(lib.terminals)}
        self.symbol_index: dict[str, int] = index
        nm = lib.noise
        self._rows: list[tuple[float, float, float, float, tuple[tuple[int, float], ...]]] = []
        for a in lib.terminals:
            s = nm.spec(a)
            conf = tuple((index[b], p) for b, p in nm.confusion_for(a, lib.terminals).items())
            self._rows.append((s.correct, s.mislabeled, s.missing, s.extraneous, conf))
        self._extraneous = tuple((index[b], p) for b, p in nm.extraneous_for(lib.terminals).items())
        self._initial = [(p, s) for p, s in execution.initial_states()]
        self._describe: dict[int, tuple[str, tuple[str, ...]]] = {}
        self._tpl: tuple[IntArray, IntArray, IntArray, IntArray, FloatArray] | None = None
        self._tpl_flags: list[tuple[bool, bool, bool]] = []
        self._init_tables()

    # -- tables ---------------------------------------------------------------------------------
    def _init_tables(self) -> None:
        self._index: dict[ExecState, int] = {}
        self.states: list[ExecState] = []
        self.goal = np.zeros(64, dtype=np.int64)
        self.finished = np.zeros(64, dtype=bool)
        self.start = np.zeros(64, dtype=np.int64)
        self.length = np.full(64, -1, dtype=np.int64)  # -1: not compiled yet
        # each state's compile rank (-1: not compiled yet): the rows of ``pred_rows`` and ``sym_off``, which only
        # the compiled states use, are indexed by it (a quarter of the interned states at 10^6: issue 21, round 8)
        self.crank = np.full(64, -1, dtype=np.int64)
        self.n_silent = np.zeros(64, dtype=np.int64)  # silent events: the first ones of each segment
        self.truncated = np.zeros(64, dtype=bool)  # next steps cut by a recursion bound (ExecutionModel)
        # a key of each state that does not depend on the order states were met (hash of the state:
        # ints and tuples of ints, the same in every process): the filters order states by it before
        # drawing, so a seeded run gives the same result whatever the tables held before (reset, rebuilds)
        # (computed on demand: hashing a deep recursive state costs as much as interning it)
        self.ckey = np.zeros(64, dtype=np.int64)
        self._ck_ok = np.zeros(64, dtype=bool)
        # the canonical ranks of the keyed states (by (goal, key, id) and by (key, id)), so that the kernels
        # order a population by a scan instead of a sort (:meth:`goal_order_kernel`); rebuilt as keys arrive
        self._rank_g = np.zeros(0, dtype=np.int64)
        self._rank_c = np.zeros(0, dtype=np.int64)
        self._rank_slot = np.zeros(0, dtype=np.int64)
        self._n_rank = 0
        self._rank_pending = 0  # states keyed since the ranks were built
        self._rank_miss = 0  # orders that needed a sort since then
        self.last_used = np.zeros(64, dtype=np.int64)  # tick of the last ensure() that asked for the state
        self._tick = getattr(self, "_tick", 0)
        self.n_compiled = 0
        self.n_entries = 0
        self.sym = np.zeros(256, dtype=self._ev_dtype)
        self.act = np.zeros(256, dtype=self._ev_dtype)
        self.nxt = np.zeros(256, dtype=self._id_dtype)
        self.prob = np.zeros(256, dtype=np.float64)
        # the events' cumulative laws (draws: the bootstrap filter's), filled from the first use of :attr:`key` on
        # (the adapted filter never draws from them: 8 bytes an event saved; issue 21, round 8)
        self._key = np.zeros(0, dtype=np.float64)
        self._keys_on: bool = getattr(self, "_keys_on", False)  # (kept on through a rebuild)
        # (compile rank of the owner, symbol) of each event, one sorted key: the segments are laid out in
        # compile order and sorted by symbol, so the events of a state for one symbol are one range
        # (only for large alphabets: small ones read those ranges from ``sym_off``, 8 bytes an event saved)
        small = 2 * self.n_terminals + 1 <= PRED_ROWS_MAX
        self.skey = np.zeros(0 if small else 256, dtype=np.int64)
        # per compiled state (row ``crank[id]``), its next-emission law without the silent moves: [end, symbols,
        # actions] (only for small alphabets: 2 T + 1 floats per state), so that a prediction is one product
        self.pred_rows: FloatArray | None = np.zeros((64, 2 * self.n_terminals + 1)) if small else None
        # and where each symbol's events start in its segment (offsets by symbol + 2, T + 3 of them)
        self.sym_off: npt.NDArray[np.int32] | None = (
            np.zeros((64, self.n_terminals + 3), dtype=np.int32) if self.pred_rows is not None else None
        )
        self._describe.clear()
        self.generation = getattr(self, "generation", -1) + 1
        t = self.n_terminals
        # memo of the folded next-emission law per compiled state (row ``crank[id]``, as ``pred_rows``)
        self._fold_sym: FloatArray = np.zeros((0, t + 1))
        self._fold_act: FloatArray = np.zeros((0, t))
        self._fold_ok: npt.NDArray[np.bool_] = np.zeros(0, dtype=bool)

    def _grow_states(self, n: int) -> None:
        # (``n``: the state index's doubling; the tables grow by GROWTH instead, at least to the next id)
        n = max(len(self.states) + 1, int(GROWTH * len(self.goal)), 64)
        ip = self._in_place
        self.goal = resized(self.goal, n, in_place=ip)
        self.finished = resized(self.finished, n, in_place=ip)
        self.start = resized(self.start, n, in_place=ip)
        self.truncated = resized(self.truncated, n, in_place=ip)
        self.n_silent = resized(self.n_silent, n, in_place=ip)
        self.ckey = resized(self.ckey, n, in_place=ip)
        self._ck_ok = resized(self._ck_ok, n, in_place=ip)
        self.last_used = resized(self.last_used, n, in_place=ip)
        self.length = resized(self.length, n, -1, in_place=ip)
        self.crank = resized(self.crank, n, -1, in_place=ip)
        if not ip:
            release_free_memory()  # (the old arrays' pages)

    def canonical_keys(self, ids: IntArray) -> IntArray:
        """The canonical key of each state of ``ids`` (independent of the ids, see :attr:`ckey`)."""
        todo = ids[~self._ck_ok[ids]]
        if len(todo):
            u = np.unique(todo).tolist()
            for k in u:
                self.ckey[k] = hash(self.states[k])
            self._ck_ok[todo] = True
            self._rank_pending += len(u)
        out: IntArray = self.ckey[ids]
        return out

    def canonical_order(self, ids: IntArray) -> IntArray:
        """The permutation that sorts ``ids`` by their canonical key (ties: by id)."""
        out: IntArray = np.lexsort((ids, self.canonical_keys(ids)))
        return out

    def _fit_recent(self, keep: IntArray, cand: IntArray, budget: float) -> int:
        """The largest ``m`` such that the states ``keep``, ``cand[:m]`` and the next states of the compiled
        ones among them are at most ``budget`` (one pass: each state's first position in ``cand``)."""
        first = np.full(self.n_states, len(cand), dtype=np.int64)  # len(cand): not met
        kc = keep[self.length[keep] >= 0]
        _, idx = self.gather(kc)
        first[keep] = -1
        first[self.nxt[idx]] = -1
        pos, idx = self.gather(cand)
        seen = np.concatenate((cand, self.nxt[idx]))
        rank = np.concatenate((np.arange(len(cand), dtype=np.int64), pos))
        order = np.argsort(rank, kind="stable")
        u, at = np.unique(seen[order], return_index=True)  # first occurrence = smallest rank
        np.minimum.at(first, u, rank[order][at])
        n_fixed = int(np.count_nonzero(first < 0))
        met = first[(first >= 0) & (first < len(cand))]
        cum = np.cumsum(np.bincount(met, minlength=len(cand)))
        return int(np.searchsorted(cum, budget - n_fixed, side="right"))

    def _state_budget(self) -> int:
        """The states the tables may hold: ``max_states``, or fewer where ``max_bytes`` holds fewer at the bytes a
        state takes now (the tables' bytes over their interned states)."""
        if self.max_bytes is None or not self.n_states:
            return self.max_states
        return max(1, min(self.max_states, int(self.max_bytes * self.n_states / max(self.n_bytes, 1))))

    def rebuild(self, keep: Iterable[int], *, recent: float = 0.0) -> dict[int, int]:
        """Rebuild the tables with the states ``keep`` (old ids) and, with ``recent`` > 0, the most recently
        used states up to that share of ``max_states`` (of fewer states where ``max_bytes`` holds fewer: see
        :meth:`_state_budget`; least recently used forgotten first); the compiled
        tables of the states kept are *copied*, not compiled again. Returns old id → new id (of ``keep``
        and of the recent states)."""
        keep_l = list(dict.fromkeys(int(k) for k in keep))
        n_old = self.n_states
        budget = self._state_budget()
        if recent > 0 and n_old:
            room = int(recent * budget) - len(keep_l)
            if room > 0:
                lu = self.last_used[:n_old]
                cand = np.flatnonzero(self.length[:n_old] >= 0)  # compiled states: worth keeping
                cand = cand[np.argsort(-lu[cand], kind="stable")][:room]
                # their next states are interned too: the most recent ones whose tables fit the share
                cand = cand[: self._fit_recent(np.array(keep_l, dtype=np.int64), cand, recent * budget)]
                have = set(keep_l)
                keep_l += [k for k in np.sort(cand).tolist() if k not in have]
        old_states = self.states
        old = (self.start, self.length, self.sym, self.act, self.nxt, self.prob, self.truncated, self.last_used)
        self._init_tables()
        remap = {k: self.intern(old_states[k]) for k in keep_l}
        o_start, o_len, o_sym, o_act, o_nxt, o_prob, o_trunc, o_lu = old
        done = [k for k in keep_l if o_len[k] >= 0]
        if done:  # the next states of the compiled segments kept: interned (compiled or not), once each
            d = np.array(done, dtype=np.int64)
            lens = o_len[d]
            idx = np.repeat(o_start[d], lens) + (np.arange(int(lens.sum())) - np.repeat(np.cumsum(lens) - lens, lens))
            targets = np.unique(o_nxt[idx])
            new_of = np.zeros(n_old, dtype=np.int64)
            new_of[targets] = [self.intern(old_states[j]) for j in targets.tolist()]
            # copy the compiled segments, in one go (the prediction rows, offsets and cumulative laws are
            # recomputed from the same events in the same order: the same floats as when compiled)
            own = np.repeat(np.arange(len(d), dtype=np.int64), lens)
            sids = np.array([remap[k] for k in done], dtype=np.int64)
            self._place_many(sids, own, o_sym[idx], o_act[idx], new_of[o_nxt[idx]], o_prob[idx])
            self.truncated[sids] = o_trunc[d]
        for k in keep_l:
            self.last_used[remap[k]] = o_lu[k]
        return remap

    # -- compilation ----------------------------------------------------------------------------
    def _events(self, state: ExecState) -> list[tuple[int, int, int, float]]:
        """(symbol, action, next id, probability) of every next event of ``state``, merged."""
        goal, node, pending = state
        acc: dict[tuple[int, int, int], float] = {}

        def add(sym: int, act: int, nxt: ExecState, p: float) -> None:
            if p > 0:
                k = (sym, act, self.intern(nxt))
                acc[k] = acc.get(k, 0.0) + p

        if pending >= 0:
            actions: list[tuple[float, int, ExecState]] = [(1.0, pending, (goal, node, -1))]
        elif node == DONE:
            if self.em.sequential_goals:
                for p, s0 in self._initial:
                    add(SILENT, -1, s0, p)
            else:
                ae = self.em.after_end
                for b, q in self._extraneous:
                    add(b, -1, state, ae * q)
                add(END, -1, state, 1.0 - ae)
            actions = []
        else:
            actions = [(s.probability, s.action, (goal, s.node, -1)) for s in self.em.next_steps(state)]
        for p, a, nxt in actions:
            correct, mislabeled, missing, extraneous, conf = self._rows[a]
            add(a, a, nxt, p * correct)
            if mislabeled > 0:
                for b, q in conf:
                    add(b, a, nxt, p * mislabeled * q)
            if extraneous > 0:
                held = (nxt[0], nxt[1], a)
                for b, q in self._extraneous:
                    add(b, a, held, p * extraneous * q)
            add(SILENT, a, nxt, p * missing)
        # sorted by symbol and action, then in the order the events were generated (a function of the state
        # only), not by the next state's id: a segment's order does not depend on the order states were met
        return sorted(((s, a, n, p) for (s, a, n), p in acc.items()), key=lambda e: (e[0], e[1]))

    def ensure(self, ids: IntArray) -> None:
        """Compile the states among ``ids`` that are not compiled yet (``ids`` need not be unique)."""
        if len(ids) == 0:
            return
        self.last_used[ids] = self._tick
        todo = ids[self.length[ids] < 0]
        if len(todo) == 0:
            return
        todo_l = np.unique(todo).tolist()
        with gc_paused():  # many tuples, no cycle (see parc.recognition.gc_pause)
            for i in range(0, len(todo_l), COMPILE_CHUNK):
                self._compile_many(todo_l[i : i + COMPILE_CHUNK])

    def _templates(self) -> tuple[IntArray, IntArray, IntArray, IntArray, FloatArray]:
        """Per true action ``a``, the events one step to ``a`` makes, in :meth:`_events`' order (flat, with
        ``(start, length)`` per action): symbol, target kind (0: the next state, 1: it with ``a`` pending,
        the extraneous emissions) and rates ``(r1, r2, r3, r4)``: an event of a step of probability ``p``
        has probability ``(p·r1)·r2 + (p·r3)·r4`` — the very products and sum :meth:`_events` computes
        (the correct emission and the mislabeling to ``a`` itself are one event, summed in that order)."""
        if self._tpl is not None:
            return self._tpl
        sym: list[int] = []
        kind: list[int] = []
        rates: list[tuple[float, float, float, float]] = []
        start, length = [], []

        def event(b: int, k: int, rate: tuple[float, float, float, float]) -> None:
            sym.append(b)
            kind.append(k)
            rates.append(rate)

        for a, (correct, mislabeled, missing, extraneous, conf) in enumerate(self._rows):
            start.append(len(sym))
            qa = dict(conf).get(a, 0.0) if mislabeled > 0 else 0.0
            event(a, 0, (correct, 1.0, mislabeled, qa))
            if mislabeled > 0:
                for b, q in conf:
                    if b != a:
                        event(b, 0, (mislabeled, q, 0.0, 0.0))
            if extraneous > 0:
                for b, q in self._extraneous:
                    event(b, 1, (extraneous, q, 0.0, 0.0))
            event(SILENT, 0, (missing, 1.0, 0.0, 0.0))
            length.append(len(sym) - start[-1])
        self._tpl = (
            np.array(start, dtype=np.int64),
            np.array(length, dtype=np.int64),
            np.array(sym, dtype=np.int64),
            np.array(kind, dtype=np.int64),
            np.array(rates, dtype=np.float64).reshape(-1, 4),
        )
        # which targets a step to ``a`` interns, in :meth:`_events`' order: the next state (if the correct or
        # a mislabeled emission has mass), the held state (extraneous), the next state (missing)
        self._tpl_flags = [
            (
                correct > 0 or (mislabeled > 0 and any(q > 0 for _, q in conf)),
                extraneous > 0 and any(q > 0 for _, q in self._extraneous),
                missing > 0,
            )
            for correct, mislabeled, missing, extraneous, conf in self._rows
        ]
        return self._tpl

    def _compile_many(self, sids: list[int]) -> None:
        """Compile the states ``sids`` (ascending, not compiled yet) at once: the same tables, state ids and
        floats as compiling them one by one with :meth:`_events` (tested), with the noise expanded by numpy
        over every step of the batch instead of one Python call per event. The end of a plan (rare) takes
        :meth:`_events` itself."""
        t_start, t_len, t_sym, t_kind, t_rate = self._templates()
        flags = self._tpl_flags
        intern = self.intern
        k = len(sids)
        st_own: list[int] = []
        st_p: list[float] = []
        st_a: list[int] = []
        st_nxt: list[int] = []
        st_held: list[int] = []
        sp_own: list[int] = []
        sp_ev: list[tuple[int, int, int, float]] = []
        trunc = np.zeros(k, dtype=bool)
        for loc, sid in enumerate(sids):
            st = self.states[sid]
            goal, node, pending = st
            if pending >= 0:
                steps: list[tuple[float, int, ExecState]] = [(1.0, pending, (goal, node, -1))]
            elif node == DONE:
                ev = self._events(st)
                sp_own += [loc] * len(ev)
                sp_ev += ev
                trunc[loc] = self.em.is_truncated(st)
                continue
            else:  # (next_paths: the same floats as next_steps, without a memo of whole states that would only
                # hold a second copy of what the tables keep: ~30 MB at 10^6 states; issue 21, round 8)
                steps = [(p, a, (goal, nn, -1)) for a, p, nn in self.em.next_paths(st)]
            trunc[loc] = self.em.is_truncated(st)
            for p, a, nxt in steps:
                if not p > 0:
                    continue
                early, held, silent = flags[a]
                n_id = intern(nxt) if early else -1
                h_id = intern((nxt[0], nxt[1], a)) if held else -1
                if silent and n_id < 0:
                    n_id = intern(nxt)
                st_own.append(loc)
                st_p.append(p)
                st_a.append(a)
                st_nxt.append(n_id)
                st_held.append(h_id)
        a_arr = np.array(st_a, dtype=np.int64)
        rep = t_len[a_arr]
        step_of = np.repeat(np.arange(len(a_arr), dtype=np.int64), rep)
        first = np.cumsum(rep) - rep
        ent = t_start[a_arr][step_of] + (np.arange(int(rep.sum()), dtype=np.int64) - first[step_of])
        pp = np.array(st_p, dtype=np.float64)[step_of]
        r = t_rate[ent]
        val = (pp * r[:, 0]) * r[:, 1] + (pp * r[:, 2]) * r[:, 3]
        tgt = np.where(
            t_kind[ent] == 1, np.array(st_held, dtype=np.int64)[step_of], np.array(st_nxt, dtype=np.int64)[step_of]
        )
        own = np.array(st_own, dtype=np.int64)[step_of]
        sym, act = t_sym[ent], a_arr[step_of]
        pos = val > 0
        own, sym, act, tgt, val = own[pos], sym[pos], act[pos], tgt[pos], val[pos]
        if sp_ev:
            sp = np.array(sp_ev, dtype=np.float64).reshape(-1, 4)
            own = np.concatenate((own, np.array(sp_own, dtype=np.int64)))
            sym = np.concatenate((sym, sp[:, 0].astype(np.int64)))
            act = np.concatenate((act, sp[:, 1].astype(np.int64)))
            tgt = np.concatenate((tgt, sp[:, 2].astype(np.int64)))
            val = np.concatenate((val, sp[:, 3]))
        # by state, then (symbol, action), then in the order the events were generated (as _events)
        order = np.lexsort((np.arange(len(own)), act, sym, own))
        own, sym, act, tgt, val = own[order], sym[order], act[order], tgt[order], val[order]
        self._place_many(np.array(sids, dtype=np.int64), own, sym, act, tgt, val)
        self.truncated[sids] = trunc

    def _place_many(
        self, sids: IntArray, own: IntArray, sym: IntArray, act: IntArray, nxt: IntArray, prob: FloatArray
    ) -> None:
        """Append the segments of the states ``sids`` (events grouped by ``own``, the position in ``sids``,
        each group already sorted) to the flat tables, in one go."""
        k = len(sids)
        t = self.n_terminals
        m = len(own)
        n0 = self.n_entries
        need = n0 + m
        if need > len(self.sym):
            n, ip = max(need, int(GROWTH * len(self.sym))), self._in_place
            self.sym = resized(self.sym, n, in_place=ip)
            self.act = resized(self.act, n, in_place=ip)
            self.nxt = resized(self.nxt, n, in_place=ip)
            self.prob = resized(self.prob, n, in_place=ip)
            if self.sym_off is None:
                self.skey = resized(self.skey, n, in_place=ip)
            if not ip:
                release_free_memory()  # (the old arrays' pages)
        if self.pred_rows is not None and self.n_compiled + k > len(self.pred_rows):  # (rows by compile rank)
            n, ip = max(self.n_compiled + k, int(GROWTH * len(self.pred_rows))), self._in_place
            self.pred_rows = resized(self.pred_rows, n, in_place=ip)
            if self.sym_off is not None:
                self.sym_off = resized(self.sym_off, n, in_place=ip)
        if self._keys_on and need > len(self._key):
            self._key = resized(self._key, max(need, int(GROWTH * len(self._key))))
        lens = np.bincount(own, minlength=k).astype(np.int64)
        first = np.cumsum(lens) - lens
        rank = self.n_compiled + np.arange(k, dtype=np.int64)
        sl = slice(n0, need)
        self.sym[sl], self.act[sl], self.nxt[sl], self.prob[sl] = sym, act, nxt, prob
        if self.sym_off is None:
            self.skey[sl] = rank[own] * (t + 3) + sym + 2
        if m and self._keys_on:
            self._key[sl] = self._cum_keys(own, lens, first, rank, prob)
        self.start[sids] = n0 + first
        self.length[sids] = lens
        self.crank[sids] = rank
        silent = sym == SILENT
        self.n_silent[sids] = np.bincount(own[silent], minlength=k)
        if self.pred_rows is not None:
            loud = ~silent
            rows = np.bincount(own[loud] * (t + 1) + sym[loud] + 1, weights=prob[loud], minlength=k * (t + 1))
            self.pred_rows[rank, : t + 1] = rows.reshape(k, t + 1)
            la = loud & (act >= 0)
            rows = np.bincount(own[la] * t + act[la], weights=prob[la], minlength=k * t)
            self.pred_rows[rank, t + 1 :] = rows.reshape(k, t)
        if self.sym_off is not None:
            cnt = np.bincount(own * (t + 2) + sym + 2, minlength=k * (t + 2)).reshape(k, t + 2)
            self.sym_off[rank, 1:] = np.cumsum(cnt, axis=1)
        self.n_compiled += k
        self.n_entries = need

    @staticmethod
    def _cum_keys(own: IntArray, lens: IntArray, first: IntArray, rank: IntArray, prob: FloatArray) -> FloatArray:
        """The draw keys of consecutive segments (``lens`` events each from ``first``, event ``j`` of segment
        ``own[j]``, compile ranks ``rank``): each segment's cumulative law, normalised, shifted by its rank."""
        m, k = len(own), len(lens)
        # each segment's cumulative law, normalised: a sequential cumsum per row of a padded matrix
        # (the floats of np.cumsum over the segment alone, unlike one cumsum over all segments)
        # (rows taken a chunk at a time: the padded matrix stays small)
        col = np.arange(m, dtype=np.int64) - first[own]
        cc = np.empty(m)
        for r0 in range(0, k, COMPILE_CHUNK):
            r1 = min(k, r0 + COMPILE_CHUNK)
            e0, e1 = int(first[r0]), int(first[r1 - 1] + lens[r1 - 1])
            if e1 == e0:
                continue
            o_, c_ = own[e0:e1] - r0, col[e0:e1]
            mat = np.zeros((r1 - r0, int(lens[r0:r1].max())))
            mat[o_, c_] = prob[e0:e1]
            c = np.cumsum(mat, axis=1)
            cc[e0:e1] = c[o_, c_] / c[o_, lens[r0:r1][o_] - 1]
        cc[first[lens > 0] + lens[lens > 0] - 1] = 1.0
        out: FloatArray = rank[own].astype(np.float64) + cc
        return out

    def _compiled_in_order(self) -> IntArray:
        """The compiled states in the order of their segments (compile order: the segments are contiguous)."""
        done = np.flatnonzero(self.length[: self.n_states] >= 0).astype(np.int64)
        out: IntArray = done[np.argsort(self.start[done], kind="stable")]
        return out

    @property
    def key(self) -> FloatArray:
        """Per event: its segment's cumulative law (normalised) plus the segment's compile rank, so that one
        :func:`numpy.searchsorted` draws one event per particle (:meth:`draw`). Kept from its first use on (the
        bootstrap filter's draws); the adapted filter never reads it (issue 21, round 8: 8 bytes an event)."""
        if not self._keys_on:
            sids = self._compiled_in_order()
            lens = self.length[sids].astype(np.int64)
            first = np.cumsum(lens) - lens
            own = np.repeat(np.arange(len(sids), dtype=np.int64), lens)
            n = self.n_entries
            self._key = np.zeros(max(len(self.sym), 256))
            if n:
                rank = self.crank[sids]
                self._key[:n] = self._cum_keys(own, lens, first, rank, self.prob[:n])
            self._keys_on = True
        return self._key

    @property
    def rank(self) -> FloatArray:
        """Each state's compile rank as a float (the draws' shift of :attr:`key`; -1: not compiled), computed when
        asked: the draws read :attr:`crank` itself (issue 21, round 9: 8 bytes a state not kept)."""
        out: FloatArray = self.crank.astype(np.float64)
        return out

    @property
    def owner(self) -> IntArray:
        """Per event (the first :attr:`n_entries`): the state whose segment holds it (computed when asked: the
        exact recognizers' matrices read it once; issue 21, round 8: 8 bytes an event not kept)."""
        sids = self._compiled_in_order()
        out: IntArray = np.repeat(sids, self.length[sids].astype(np.int64))
        return out

    def compile_all(self) -> None:
        """Compile every state reachable from the initial states (the caller bounds their number)."""
        self.initial()
        i = 0
        while i < self.n_states:
            j = self.n_states
            self.ensure(np.arange(i, j, dtype=np.int64))
            i = j

    def matrices(self) -> SparseModel:
        """The compiled tables as sparse matrices over state ids (see :class:`SparseModel`)."""
        return SparseModel(self)

    def segment(self, sid: int) -> range:
        """Flat indices of the events of a compiled state."""
        s = int(self.start[sid])
        return range(s, s + int(self.length[sid]))

    # -- vectorised helpers ---------------------------------------------------------------------
    def gather(self, ids: IntArray, *, silent: bool = False) -> tuple[IntArray, IntArray]:
        """For compiled states ``ids``: (position in ``ids``, flat event index) of all their events (with
        ``silent``: of their silent moves only, the first events of each segment)."""
        lens = self.n_silent[ids] if silent else self.length[ids]
        total = int(lens.sum())
        pos = np.repeat(np.arange(len(ids), dtype=np.int64), lens)
        first = np.cumsum(lens) - lens
        idx = self.start[ids][pos] + (np.arange(total, dtype=np.int64) - first[pos])
        return pos, idx

    def draw(self, ids: IntArray, rng: np.random.Generator, *, stratified: bool = False) -> IntArray:
        """One event per particle (compiled states ``ids``), silent moves *not* followed.

        ``stratified``: the ``c`` particles of one state get the uniforms ``(j + U_j) / c``, j = 0..c-1
        instead of ``c`` independent ones: each particle's event still follows the
        state's law exactly, but the counts per event are spread evenly (lower variance).
        """
        n = len(ids)
        u = rng.random(n)
        if stratified and n > 1:
            order = np.argsort(ids, kind="stable")
            s = ids[order]
            start = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])
            cnt = np.diff(np.r_[start, n])
            grp = np.repeat(np.arange(len(start)), cnt)
            j = np.arange(n) - start[grp]
            u_sorted = (j + u[order]) / cnt[grp]  # each particle its own uniform: independent of the ids
            u = np.empty(n)
            u[order] = u_sorted
        k: IntArray = np.searchsorted(self.key[: self.n_entries], self.crank[ids] + u, side="right")
        # (where rounding takes rank + u up to rank + 1, the key of the segment's last event: its last event,
        # not the next state's first)
        np.minimum(k, self.start[ids] + self.length[ids] - 1, out=k)
        return k

    def advance(self, ids: IntArray, rng: np.random.Generator, *, stratified: bool = False) -> IntArray:
        """Draw every particle's next *emission* (flat event index), following silent moves.

        A particle still silent after ``max_chain`` moves (only with extreme missing rates) gets -1:
        it emits nothing and matches no observation (the folded law drops that mass too).
        """
        n = len(ids)
        out = np.full(n, -1, dtype=np.int64)
        cur = ids
        live = np.arange(n, dtype=np.int64)
        for _ in range(self.max_chain):
            self.ensure(cur)
            ev = self.draw(cur, rng, stratified=stratified)
            silent = self.sym[ev] == SILENT
            if not silent.any():
                out[live] = ev
                break
            loud = ~silent
            out[live[loud]] = ev[loud]
            live = live[silent]
            cur = self.nxt[ev[silent]]
        return out

    def aggregate(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        """Sum weights of equal ids; returns sorted unique ids with positive weight."""
        if len(ids) == 0:
            return ids, w
        n = len(self.states)
        if n <= 8 * len(ids) + 4096:
            acc = np.bincount(ids, weights=w, minlength=n)
            nz = np.flatnonzero(acc > 0)
            return nz.astype(np.int64), np.asarray(acc[nz], dtype=np.float64)
        u, inv = np.unique(ids, return_inverse=True)
        s = np.bincount(inv, weights=w)
        keep = s > 0
        return u[keep].astype(np.int64), np.asarray(s[keep], dtype=np.float64)

    def aggregate_canonical(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        """:meth:`aggregate`, its result in canonical order (:meth:`canonical_order`) instead of by id: a
        sum taken over it (or over what is moved from it, event by event) then runs in an order that does
        not depend on how the states were numbered, so results do not depend on the tables' history."""
        u, s = self.aggregate(ids, w)
        order = self.canonical_order(u)
        return u[order], s[order]

    def closure(self, ids: IntArray, w: FloatArray, tol: float = 1e-13) -> tuple[IntArray, FloatArray]:
        """Expected visits before the next emission: ``Σ_k S^k w`` (S = silent moves), aggregated.

        Stops when the silent mass left is below ``tol`` times the start mass, or after ``max_chain``
        (:meth:`closure_bounded` with no bound on the states visited).
        """
        occ_i, occ_w, _, _ = self.closure_bounded(ids, w, tol, sys.maxsize)
        return occ_i, occ_w

    def emit(
        self, ids: IntArray, w: FloatArray, symbol: int, gathered: tuple[IntArray, IntArray] | None = None
    ) -> tuple[IntArray, FloatArray]:
        """Unnormalised weights of the states after emitting ``symbol`` from occupancy ``(ids, w)``
        (already closed under silent moves). ``gathered``: :meth:`gather` of ``ids``, if already known."""
        self.ensure(ids)
        pos, idx = self.gather(ids) if gathered is None else gathered
        m = self.sym[idx] == symbol
        idx = idx[m]
        return self.aggregate(self.nxt[idx], w[pos[m]] * self.prob[idx])

    def emit_sparse(self, ids: IntArray, w: FloatArray, symbol: int) -> tuple[IntArray, FloatArray]:
        """As :meth:`emit`, reading only the events of ``ids`` that emit ``symbol`` (one binary search per
        state in the sorted event keys): the cost follows the events that match, not all events."""
        self.ensure(ids)
        if self.sym_off is not None:
            st, rk = self.start[ids], self.crank[ids]
            lo = st + self.sym_off[rk, symbol + 2]
            hi = st + self.sym_off[rk, symbol + 3]
            return self._ranges(ids, w, lo, hi)
        n = self.n_entries
        base = self.crank[ids] * (self.n_terminals + 3) + (symbol + 2)
        order = np.argsort(base)  # sorted queries: the binary searches walk the keys in order (cache)
        lo = np.empty(len(ids), dtype=np.int64)
        hi = np.empty(len(ids), dtype=np.int64)
        lo[order] = np.searchsorted(self.skey[:n], base[order], side="left")
        hi[order] = np.searchsorted(self.skey[:n], base[order], side="right")
        return self._ranges(ids, w, lo, hi)

    def _ranges(self, ids: IntArray, w: FloatArray, lo: IntArray, hi: IntArray) -> tuple[IntArray, FloatArray]:
        lens = hi - lo
        total = int(lens.sum())
        pos = np.repeat(np.arange(len(ids), dtype=np.int64), lens)
        first = np.cumsum(lens) - lens
        idx = lo[pos] + (np.arange(total, dtype=np.int64) - first[pos])
        return self.aggregate(self.nxt[idx], w[pos] * self.prob[idx])

    def predict(
        self, ids: IntArray, w: FloatArray, gathered: tuple[IntArray, IntArray] | None = None
    ) -> tuple[FloatArray, FloatArray, float]:
        """From an occupancy closed under silent moves: mass per next observed symbol, per true action
        behind it, and the mass of "the stream ends". ``gathered``: as for :meth:`emit`."""
        self.ensure(ids)
        if self.pred_rows is not None:
            t = self.n_terminals
            r = w @ self.pred_rows[self.crank[ids]]
            return np.asarray(r[1 : t + 1]), np.asarray(r[t + 1 :]), float(r[0])
        pos, idx = self.gather(ids) if gathered is None else gathered
        sym = self.sym[idx]
        m = sym != SILENT
        idx = idx[m]
        ww = w[pos[m]] * self.prob[idx]
        t = self.n_terminals
        by_sym = np.bincount(sym[m] + 1, weights=ww, minlength=t + 1)
        by_act = np.bincount(self.act[idx] + 1, weights=ww, minlength=t + 1)
        return np.asarray(by_sym[1:], dtype=np.float64), np.asarray(by_act[1:], dtype=np.float64), float(by_sym[0])

    # -- primitives for the recognizers (they never read the tables themselves) -----------------
    def goals_of(self, ids: IntArray) -> IntArray:
        """Goal index of each state id."""
        out: IntArray = self.goal[ids]
        return out

    def any_truncated(self, ids: IntArray) -> bool:
        """Whether a compiled state among ``ids`` had its next steps cut by a recursion bound."""
        return bool(len(ids)) and bool(self.truncated[ids].any())

    def event_fields(self, ev: IntArray) -> tuple[IntArray, IntArray, IntArray]:
        """(symbol, true action, next state id) of flat event indices ``ev`` (from :meth:`advance`);
        an index -1 (no emission) gives symbol -3, matching no observation."""
        ok = ev >= 0
        e = np.where(ok, ev, 0)
        sym = np.where(ok, self.sym[e], -3)
        return sym, np.where(ok, self.act[e], -1), np.where(ok, self.nxt[e], -1)

    def compact(self, ids: IntArray) -> IntArray:
        """When the tables are over capacity: rebuild them keeping the states ``ids`` and the most recently
        used ones (up to :data:`COMPACT_KEEP` of ``max_states``, their tables copied: an LRU, not a
        cliff), and return ``ids`` renumbered (the same array otherwise). Memory stays flat on endless
        streams."""
        if not self.over_capacity():
            return ids
        u = np.unique(ids)
        remap = self.rebuild(u.tolist(), recent=COMPACT_KEEP)
        release_free_memory()  # (the old tables' pages)
        new = np.array([remap[k] for k in u.tolist()], dtype=np.int64)
        out: IntArray = new[np.searchsorted(u, ids)]
        return out

    @property
    def n_bytes(self) -> int:
        """Bytes held by the compiled tables: every numpy array of the tables (events, per-state arrays, folded
        laws, ranks; their capacity, not only what is used), what :attr:`max_bytes` bounds."""
        return sum(v.nbytes for v in vars(self).values() if isinstance(v, np.ndarray))

    def over_capacity(self) -> bool:
        """More interned states than ``max_states``, or (with ``max_bytes``) more bytes than that in the tables."""
        if len(self.states) > self.max_states:
            return True
        return self.max_bytes is not None and self.n_bytes > self.max_bytes

    @property
    def stats(self) -> dict[str, int]:
        """Sizes of the compiled tables: interned and compiled states, event entries, folded laws
        memoised, rebuilds so far (``generation``)."""
        return {
            "n_states": self.n_states,
            "n_compiled": self.n_compiled,
            "n_entries": self.n_entries,
            "n_folded": int(self._fold_ok.sum()),
            "memo_rows": len(self._fold_ok),
            "generation": self.generation,
            "table_bytes": self.n_bytes,
        }

    def closure_bounded(
        self, ids: IntArray, w: FloatArray, tol: float, max_states: int
    ) -> tuple[IntArray, FloatArray, IntArray, FloatArray]:
        """:meth:`closure` enumerated exactly while it fits: layers of silent moves are added while the
        states visited stay within ``max_states``. Returns the occupancy ``(ids, w)`` of the enumerated
        layers and the *residual* frontier ``(ids, w)`` (the mass after one more silent move, not
        enumerated; empty when the closure converged to ``tol``)."""
        total = float(w.sum())
        all_ids, all_w = [ids], [w]
        size = len(ids)
        cur_ids, cur_w = ids, w
        empty_i, empty_w = np.zeros(0, dtype=np.int64), np.zeros(0)
        for _ in range(self.max_chain):
            self.ensure(cur_ids)
            pos, idx = self.gather(cur_ids, silent=True)  # the silent moves: the first events of each segment
            if len(idx) == 0:
                break
            nw = cur_w[pos] * self.prob[idx]
            cur_ids, cur_w = self.aggregate(self.nxt[idx], nw)
            if cur_w.sum() <= tol * total:
                break
            if size + len(cur_ids) > max_states:
                occ = self.aggregate(np.concatenate(all_ids), np.concatenate(all_w))
                return occ[0], occ[1], cur_ids, cur_w
            size += len(cur_ids)
            all_ids.append(cur_ids)
            all_w.append(cur_w)
        if len(all_ids) == 1:
            return ids, w, empty_i, empty_w
        occ = self.aggregate(np.concatenate(all_ids), np.concatenate(all_w))
        return occ[0], occ[1], empty_i, empty_w

    def closure_exact(
        self, ids: IntArray, w: FloatArray, tol: float, floor: float = 0.0, *, canonical: bool = False
    ) -> tuple[IntArray, FloatArray, float]:
        """:meth:`SparseModel.closure` over the states ``ids`` only (compiled on demand): the same layers
        and the same stopping rule (a layer is added, then the walk stops once its mass is at most ``tol``
        times the start mass, or after ``max_chain`` layers), so the lazy exact recognizer gives the eager
        one's belief to rounding. With ``floor > 0``, the states of a layer (after the first) whose mass is
        below ``floor`` are dropped (with every chain through them); the third value is the mass dropped
        (0 without ``floor``). With ``canonical``, every layer and the result are in canonical order
        (:meth:`aggregate_canonical`; ``ids`` should be too): the sums do not depend on the state ids."""
        agg = self.aggregate_canonical if canonical else self.aggregate

        def silent(cur_i: IntArray, cur_w: FloatArray) -> tuple[IntArray, FloatArray]:
            self.ensure(cur_i)
            pos, idx = self.gather(cur_i, silent=True)
            if len(idx) == 0:
                return cur_i[:0], cur_w[:0]
            return agg(self.nxt[idx], cur_w[pos] * self.prob[idx])

        return self._silent_layers(ids, w, tol, floor, silent, agg)

    def emission_bound(self) -> FloatArray:
        """``M[o]`` ≥ ``P(the next observed symbol is o | x)`` for *every* state ``x`` (reachable or not),
        from the noise model alone: the next emission comes from one true action ``a`` (after any missed
        ones), which shows ``o`` with probability ``(correct·[o = a] + mislabeled·confusion(o) +
        extraneous·extraneous(o)) / (1 - missing)``, or, after the end of a plan, from the after-end law
        (``after_end · extraneous(o)``); a mixture of these is at most their maximum. The bounded exact
        recognizer uses it to bound the future evidence of the mass it discarded."""
        t = self.n_terminals
        out = np.zeros(t)
        for a, (correct, mislabeled, missing, extraneous, conf) in enumerate(self._rows):
            if missing >= 1.0:
                continue
            e = np.zeros(t)
            e[a] += correct
            for b, q in conf:
                e[b] += mislabeled * q
            for b, q in self._extraneous:
                e[b] += extraneous * q
            np.maximum(out, e / (1.0 - missing), out=out)
        after = np.zeros(t)
        for b, q in self._extraneous:
            after[b] += self.em.after_end * q
        return np.minimum(np.maximum(out, after), 1.0)

    def folded(self, ids: IntArray) -> tuple[FloatArray, FloatArray]:
        """Per state of ``ids``: the mass of each next observed symbol (column 0: the stream ends, then
        symbol ``s`` at column ``s + 1``) and of each true action behind it, missing chains folded in
        (to :data:`FOLD_TOL`, or until the walk holds more than :data:`FOLD_MAX_FRONTIER_PER_STATE` states per
        folded state, which only exploding chain spaces reach), memoised per state."""
        self._folded_ready(ids)
        rk = self.crank[ids]
        return self._fold_sym[rk], self._fold_act[rk]

    def _fold_known(self, ids: IntArray) -> npt.NDArray[np.bool_]:
        """Whether each state of ``ids`` has its folded law memoised (compiled, and folded)."""
        rk = self.crank[ids]
        ok = (rk >= 0) & (rk < len(self._fold_ok))
        ok[ok] = self._fold_ok[rk[ok]]
        return ok

    def _grow_fold(self) -> None:
        ns = self.n_compiled  # (rows by compile rank: only compiled states are folded)
        if len(self._fold_ok) < ns:
            m, ip = max(ns, int(GROWTH * len(self._fold_ok)), 64), self._in_place
            self._fold_sym = resized(self._fold_sym, m, in_place=ip)
            self._fold_act = resized(self._fold_act, m, in_place=ip)
            self._fold_ok = resized(self._fold_ok, m, in_place=ip)

    def _fold(self, todo: IntArray) -> None:
        """Fill the memo of :meth:`folded` for the (unique, not yet folded) states ``todo``: one batched
        walk over the silent moves that tracks which state each mass came from."""
        t = self.n_terminals
        k = len(todo)
        acc_sym = np.zeros(k * (t + 1))
        acc_act = np.zeros(k * (t + 1))
        org = np.arange(k, dtype=np.int64)
        cur, w = todo, np.ones(k)
        for _ in range(self.max_chain):
            self.ensure(cur)
            pos, idx = self.gather(cur)
            sym = self.sym[idx]
            ww = w[pos] * self.prob[idx]
            o_ = org[pos]
            loud = sym != SILENT
            acc_sym += np.bincount(o_[loud] * (t + 1) + sym[loud] + 1, weights=ww[loud], minlength=k * (t + 1))
            acc_act += np.bincount(
                o_[loud] * (t + 1) + self.act[idx[loud]] + 1, weights=ww[loud], minlength=k * (t + 1)
            )
            sil = ~loud
            if not sil.any():
                break
            nxt, o_, ww = self.nxt[idx[sil]], o_[sil], ww[sil]
            self._grow_fold()  # the walk may have compiled new states
            known = self._fold_known(nxt)
            if known.any():  # a folded successor: take its folded law at once
                nk = int(known.sum())
                rows = np.repeat(o_[known] * (t + 1), t + 1) + np.tile(np.arange(t + 1), nk)
                rk = self.crank[nxt[known]]
                acc_sym += np.bincount(
                    rows, weights=(ww[known][:, None] * self._fold_sym[rk]).ravel(), minlength=k * (t + 1)
                )
                fa = np.hstack((np.zeros((nk, 1)), self._fold_act[rk]))
                acc_act += np.bincount(rows, weights=(ww[known][:, None] * fa).ravel(), minlength=k * (t + 1))
                nxt, o_, ww = nxt[~known], o_[~known], ww[~known]
            if len(ww) == 0 or ww.sum() <= FOLD_TOL * k:
                break
            key = o_ * self.n_states + nxt
            uk, inv = np.unique(key, return_inverse=True)
            if len(uk) > FOLD_MAX_FRONTIER_PER_STATE * k + 2000:
                break  # an exploding chain space (unordered recursion): the silent mass left is dropped
            w = np.bincount(inv, weights=ww).astype(np.float64)
            org, cur = uk // self.n_states, (uk % self.n_states).astype(np.int64)
        self._grow_fold()
        rk = self.crank[todo]  # (compiled by the walk's first round)
        self._fold_sym[rk] = acc_sym.reshape(k, t + 1)
        self._fold_act[rk] = acc_act.reshape(k, t + 1)[:, 1:]
        self._fold_ok[rk] = True

    def move_conditioned(
        self, anc: IntArray, o: int, rng: np.random.Generator, *, stratified: bool = True, silent_first: bool = False
    ) -> IntArray:
        """Move each particle (states ``anc``, all with ``P(emit o | x) > 0``) through the emission law
        conditioned on ``o``: at each state an event is drawn with weight ``p`` if it emits ``o``,
        ``p · P(emit o | next)`` if it is silent (then again from the next state), 0 otherwise. With
        ``silent_first``, the first event is a silent one (the law conditioned on "o after a missed
        action"). Returns the state each particle reaches right after emitting ``o``."""
        out = anc.copy()
        cur = anc
        live = np.arange(len(anc), dtype=np.int64)
        for step in range(self.max_chain):
            u_ids, inv = np.unique(cur, return_inverse=True)
            u_ids = u_ids.astype(np.int64)
            self.ensure(u_ids)
            pos, idx = self.gather(u_ids)
            sym = self.sym[idx]
            sel = (sym == SILENT) if silent_first and step == 0 else (sym == o) | (sym == SILENT)
            pos, idx, sym = pos[sel], idx[sel], sym[sel]
            wt = self.prob[idx]
            sil = sym == SILENT
            if sil.any():
                fs, _ = self.folded(self.nxt[idx[sil]])
                wt[sil] *= fs[:, o + 1]
            ok = wt > 0
            pos, idx, wt = pos[ok], idx[ok], wt[ok]
            # per-state cumulative law, shifted by the state's rank in u_ids (as draw)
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
            if stratified and len(cur) > 1:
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
            emitted = self.sym[ev] == o
            out[live[emitted]] = self.nxt[ev[emitted]]
            going = ~emitted
            if not going.any():
                break
            live = live[going]
            cur = self.nxt[ev[going]]
        return out

    # -- the same primitives through the compiled kernels (parc.recognition.kernels) -------------
    # (additive: the numpy methods above stay the reference; tests/recognition/test_kernels.py checks both)
    def _scratch(self) -> tuple[FloatArray, npt.NDArray[np.int8]]:
        """Zeroed per-state scratch (a sum and a mark per state id) for the kernels, which leave it zeroed."""
        n = len(self.goal)  # the capacity of the state tables: every state id is below it
        s: tuple[FloatArray, npt.NDArray[np.int8]] | None = getattr(self, "_kscratch", None)
        if s is None or len(s[0]) < n:
            s = (np.zeros(n), np.zeros(n, dtype=np.int8))
            self._kscratch = s
        return s

    def ensure_kernel(self, ids: IntArray) -> None:
        """:meth:`ensure` with its bookkeeping in one compiled loop (numpy only for states not compiled yet)."""
        from parc.recognition.kernels import kernels

        if len(ids) and kernels().touch(ids, self.last_used, self._tick, self.length):
            self.ensure(ids)

    def closure_bounded_kernel(
        self, ids: IntArray, w: FloatArray, tol: float, max_states: int
    ) -> tuple[IntArray, FloatArray, IntArray, FloatArray]:
        """:meth:`closure_bounded` in one compiled loop (the states it meets are compiled on demand)."""
        from parc.recognition.kernels import kernels

        k = kernels()
        while True:
            acc, mark = self._scratch()
            status, a, b, c, d = k.closure(
                ids, w, tol, max_states, self.max_chain, self.start, self.length, self.n_silent, self.nxt,
                self.prob, acc, mark,
            )
            if status == 0:
                return a, b, c, d
            self.ensure(a)  # a layer with states not compiled yet: compile them, walk again

    def emit_sparse_kernel(self, ids: IntArray, w: FloatArray, symbol: int) -> tuple[IntArray, FloatArray]:
        """:meth:`emit_sparse` in one compiled loop."""
        from parc.recognition.kernels import kernels

        self.ensure_kernel(ids)
        acc, mark = self._scratch()
        if self.sym_off is not None:
            out: tuple[IntArray, FloatArray] = kernels().emit_offsets(
                ids, self.crank[ids], w, symbol, self.start, self.sym_off, self.nxt, self.prob, acc, mark
            )
        else:
            out = kernels().emit(ids, w, symbol, self.start, self.length, self.sym, self.nxt, self.prob, acc, mark)
        return out

    def predict_kernel(self, ids: IntArray, w: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        """:meth:`predict` in one compiled loop (with per-state prediction rows; :meth:`predict` otherwise)."""
        if self.pred_rows is None:
            return self.predict(ids, w)
        from parc.recognition.kernels import kernels

        self.ensure_kernel(ids)
        t = self.n_terminals
        r = kernels().predict(self.crank[ids], w, self.pred_rows)
        return np.asarray(r[1 : t + 1]), np.asarray(r[t + 1 :]), float(r[0])

    def prediction_kernel(
        self, ids: IntArray, w: FloatArray, res_i: IntArray, res_w: FloatArray
    ) -> tuple[FloatArray, FloatArray, float]:
        """The adapted filter's prediction from its occupancy ``(ids, w)`` (closed) and residual frontier
        ``(res_i, res_w)`` (folded laws) in one compiled call, with the floats of :meth:`predict_kernel` plus
        :meth:`folded_mass_kernel`."""
        from parc.recognition.kernels import kernels

        k = kernels()
        if self.pred_rows is None:
            by_sym, by_act, p_end = self.predict(ids, w)
            if len(res_i):
                s, sa = self.folded_mass_kernel(res_i, res_w)
                by_sym, by_act, p_end = by_sym + s[1:], by_act + sa, p_end + float(s[0])
            return by_sym, by_act, p_end
        self.ensure_kernel(ids)
        if len(res_i) and k.n_unfolded(self.crank[res_i], self._fold_ok):
            self._folded_ready(res_i)
        by_sym, by_act, p_end = k.prediction(
            self.crank[ids], w, self.pred_rows, self.crank[res_i], res_w, self._fold_sym, self._fold_act, self.n_terminals
        )
        return by_sym, by_act, float(p_end)

    def _folded_ready(self, ids: IntArray) -> None:
        """Fill the folded-law memo for the states of ``ids`` not folded yet (as :meth:`folded` does)."""
        todo = np.unique(ids[~self._fold_known(ids)]) if len(ids) else ids
        if len(todo):
            self._fold(todo.astype(np.int64))
        self._grow_fold()

    def folded_symbol(self, ids: IntArray, symbol: int) -> FloatArray:
        """``folded(ids)[0][:, symbol + 1]`` without gathering the other columns."""
        self._folded_ready(ids)
        out: FloatArray = self._fold_sym[self.crank[ids], symbol + 1]
        return out

    def folded_mass_kernel(self, ids: IntArray, w: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(w @ folded(ids)[0], w @ folded(ids)[1])`` in one compiled loop each (no gather, no BLAS)."""
        from parc.recognition.kernels import kernels

        self._folded_ready(ids)
        k = kernels()
        rk = self.crank[ids]
        return k.predict(rk, w, self._fold_sym), k.predict(rk, w, self._fold_act)

    def _rank_missed(self) -> None:
        """An order was sorted (some state not ranked): rebuild the ranks once enough keys are new (an eighth
        of the ranked states, or, on tables of at most 65,536 states, after 16 such sorts: so that a stream
        that stays among known states orders them by scans)."""
        self._rank_miss += 1
        p = self._rank_pending
        if p and (8 * p >= self._n_rank or (self._rank_miss >= 16 and self._n_rank <= 65_536)):
            keyed = np.flatnonzero(self._ck_ok[: self.n_states]).astype(np.int64)
            ck = self.ckey[keyed]
            n, cap = len(keyed), len(self.goal)
            self._rank_g = np.full(cap, -1, dtype=np.int64)
            self._rank_g[keyed[np.lexsort((keyed, ck, self.goal[keyed]))]] = np.arange(n)
            self._rank_c = np.full(cap, -1, dtype=np.int64)
            self._rank_c[keyed[np.lexsort((keyed, ck))]] = np.arange(n)
            self._rank_slot = np.full(n, -1, dtype=np.int64)
            self._n_rank, self._rank_pending, self._rank_miss = n, 0, 0

    def goal_order_kernel(self, ids: IntArray) -> IntArray:
        """The permutation sorting the distinct ``ids`` by (goal, canonical key, id) (``numpy.lexsort``'s): a
        scan of the canonical ranks when every state is ranked, :func:`sort_by_goal` otherwise."""
        from parc.recognition.kernels import kernels

        k = kernels()
        ok, order = k.rank_order(ids, self._rank_g, self._n_rank, self._rank_slot)
        if not ok:
            order = k.sort_by_goal(ids, self.goal[ids], self.canonical_keys(ids), self.n_goals)
            self._rank_missed()
        out: IntArray = order
        return out

    def canonical_order_kernel(self, ids: IntArray) -> IntArray:
        """:meth:`canonical_order` of distinct ``ids`` through the canonical ranks where every state has one."""
        from parc.recognition.kernels import kernels

        ok, order = kernels().rank_order(ids, self._rank_c, self._n_rank, self._rank_slot)
        if not ok:
            order = self.canonical_order(ids)
            self._rank_missed()
        out: IntArray = order
        return out

    def resample_optimal_kernel(
        self, ids: IntArray, w: FloatArray, n: int, rng: np.random.Generator
    ) -> tuple[IntArray, FloatArray]:
        """The per-goal optimal resampling of the distinct ``(ids, w)`` (``len(ids) > n``) down to ``n`` states,
        in two compiled calls (the goals' uniforms drawn in between, one per goal that draws), aggregated."""
        from parc.recognition.kernels import kernels

        k = kernels()
        order = self.goal_order_kernel(ids)
        ids_s, w_s, g_s, mass, slots, draws = k.resample_plan(ids, w, order, self.goal, n, self.n_goals)
        acc, mark = self._scratch()
        out: tuple[IntArray, FloatArray] = k.resample_finish(
            ids_s, w_s, g_s, mass, slots, rng.random(draws), acc, mark
        )
        return out

    def belief_sums_kernel(self, ids: IntArray, w: FloatArray, k: int) -> tuple[float, FloatArray, float, IntArray]:
        """:func:`make_belief`'s reductions of ``(ids, w)`` in one compiled loop (its ``sums``)."""
        from parc.recognition.kernels import kernels

        out: tuple[float, FloatArray, float, IntArray] = kernels().belief_sums(
            ids, w, self.goal, self.finished, self.n_goals, max(k, 0)
        )
        return out

    def move_conditioned_kernel(
        self, anc: IntArray, o: int, rng: np.random.Generator, *, stratified: bool = True, silent_first: bool = False
    ) -> IntArray:
        """:meth:`move_conditioned` with each round in one compiled call (the same events, floats and uniforms)."""
        from parc.recognition.kernels import kernels

        k = kernels()
        out = anc.copy()
        cur = anc
        live = np.arange(len(anc), dtype=np.int64)
        for step in range(self.max_chain):
            self.ensure(cur)
            silent_only = silent_first and step == 0
            uni = rng.random(len(cur))  # (folding draws nothing: the same stream as move_conditioned)
            while True:
                status, ev = k.move_step(
                    cur, o, uni, stratified, silent_only, self.start, self.length, self.sym, self.nxt, self.prob,
                    self._fold_sym, self._fold_ok, self.crank,
                )
                if status == 0:
                    break
                self._folded_ready(ev)  # the folded laws of the silent moves' next states first
            nx = self.nxt[ev]
            emitted = self.sym[ev] == o
            out[live[emitted]] = nx[emitted]
            going = ~emitted
            if not going.any():
                break
            live = live[going]
            cur = nx[going].astype(np.int64)  # (int64 ids, as on the first round: one specialization of move_step)
        return out

    def aggregate_kernel(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        """:meth:`aggregate` in one compiled loop."""
        from parc.recognition.kernels import kernels

        acc, mark = self._scratch()
        out: tuple[IntArray, FloatArray] = kernels().aggregate(ids, w, acc, mark)
        return out

    # -- the bootstrap filter's step through its compiled kernels (parc.recognition.kernels_bootstrap) --
    # (additive: draw / advance / event_fields / canonical_order above stay the reference, with the same results)
    def _count_scratch(self) -> tuple[IntArray, IntArray]:
        """Two zeroed per-state integer scratch arrays for the bootstrap kernels, which leave them zeroed."""
        n = len(self.goal)
        s: tuple[IntArray, IntArray] | None = getattr(self, "_bscratch", None)
        if s is None or len(s[0]) < n:
            s = (np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64))
            self._bscratch = s
        return s

    def advance_bootstrap(self, ids: IntArray, rng: np.random.Generator, *, stratified: bool = False) -> IntArray:
        """:meth:`advance` with each round in one compiled call (the same uniforms, events and result)."""
        from parc.recognition.kernels import bootstrap_kernels

        k = bootstrap_kernels()
        n = len(ids)
        out = np.full(n, -1, dtype=np.int64)
        cur, live = ids, np.arange(n, dtype=np.int64)
        for _ in range(self.max_chain):
            u = rng.random(len(cur))
            while True:
                cnt, seen = self._count_scratch()
                status, nc, nl = k.advance_round(
                    cur, live, u, stratified, self.start, self.length, self.last_used, self._tick, self.key,
                    self.crank, self.sym, self.nxt, out, cnt, seen,
                )  # fmt: skip
                if status == 0:
                    break
                self.ensure(cur)  # states not compiled yet: compile them (the tables may grow), the same round
            cur, live = nc, nl
            if len(cur) == 0:
                break
        return out

    def survivors_bootstrap(self, drawn: IntArray, o: int) -> IntArray:
        """``nxt[drawn][sym[drawn] == o]`` of :meth:`event_fields`, in one compiled loop."""
        from parc.recognition.kernels import bootstrap_kernels

        out: IntArray = bootstrap_kernels().survivors(drawn, o, self.sym, self.nxt)
        return out

    def canonical_sorted_bootstrap(self, ids: IntArray) -> IntArray:
        """``ids[canonical_order(ids)]`` (``ids`` not distinct): the distinct states counted in one compiled
        loop, ordered by :meth:`canonical_order`, repeated."""
        u, c = self.counts_bootstrap(ids)
        order = self.canonical_order(u)
        out: IntArray = np.repeat(u[order], c[order].astype(np.int64))
        return out

    def counts_bootstrap(self, ids: IntArray) -> tuple[IntArray, FloatArray]:
        """``numpy.unique(ids, return_counts=True)`` (the counts as floats) in one compiled loop."""
        from parc.recognition.kernels import bootstrap_kernels

        cnt, _ = self._count_scratch()
        out: tuple[IntArray, FloatArray] = bootstrap_kernels().distinct_counts(ids, cnt)
        return out

    def emission_counts_bootstrap(self, drawn: IntArray) -> tuple[FloatArray, FloatArray, float]:
        """The drawn emissions (:meth:`advance`'s) per symbol, per true action, and "the stream ends"."""
        from parc.recognition.kernels import bootstrap_kernels

        by_sym, by_act, end = bootstrap_kernels().emission_counts(drawn, self.sym, self.act, self.n_terminals)
        return by_sym, by_act, float(end)


class SparseModel:
    """Transition matrices of all compiled states, in coordinate form grouped by symbol.

    ``emit[o]`` = (rows, cols, vals): ``P(emit o, go to col | row)``; ``silent`` likewise for silent
    moves; ``by_sym`` / ``by_act`` = (rows, cols, vals) of the mass of each next observed symbol / true
    action behind it per state; ``end`` = mass of "the stream ends" per state. Dense vectors over state
    ids are then moved with one gather and one :func:`numpy.bincount` per matrix.
    """

    def __init__(self, cm: CompiledModel) -> None:
        n = cm.n_entries
        self.n = cm.n_states
        self.n_terminals = cm.n_terminals
        sym, act, nxt, prob, own = cm.sym[:n], cm.act[:n], cm.nxt[:n], cm.prob[:n], cm.owner[:n]
        # entries by (state, symbol, action, next state): the summation order of every aggregate below is
        # then the one of PARC 0.2 whatever the order of events within a segment (bit-for-bit results)
        perm = np.lexsort((nxt, act, sym, own))
        sym, act, nxt, prob, own = sym[perm], act[perm], nxt[perm], prob[perm], own[perm]
        order = np.argsort(sym, kind="stable")
        ss = sym[order]
        t = cm.n_terminals
        bounds = np.searchsorted(ss, np.arange(SILENT, t + 1))
        self.groups: dict[int, tuple[IntArray, IntArray, FloatArray]] = {}
        for k, o in enumerate(range(SILENT, t)):
            sel = order[bounds[k] : bounds[k + 1]]
            self.groups[o] = self._agg(own[sel], nxt[sel], prob[sel], self.n)  # merge equal (row, col)
        loud = sym != SILENT
        self.end = np.bincount(own[sym == END], weights=prob[sym == END], minlength=self.n)
        ls = loud & (sym >= 0)
        self.by_sym = self._agg(own[ls], sym[ls], prob[ls], t)
        la = loud & (act >= 0)
        self.by_act = self._agg(own[la], act[la], prob[la], t)
        # small enough: dense (state x terminal) matrices, so that a prediction is two BLAS products
        # (one stacked matrix [symbols; actions; end]: one product per prediction, the same sums row by row)
        self._dense: FloatArray | None = None
        if self.n * t <= 4_000_000:
            dense = np.zeros((2 * t + 1, self.n))
            dense[self.by_sym[1], self.by_sym[0]] = self.by_sym[2]
            dense[t + self.by_act[1], self.by_act[0]] = self.by_act[2]
            dense[2 * t] = self.end
            self._dense = dense

    @staticmethod
    def _agg(rows: IntArray, cols: IntArray, vals: FloatArray, t: int) -> tuple[IntArray, IntArray, FloatArray]:
        key = rows * t + cols
        u, inv = np.unique(key, return_inverse=True)
        v = np.bincount(inv, weights=vals)
        return u // t, u % t, np.asarray(v, dtype=np.float64)

    def move(self, o: int, x: FloatArray) -> FloatArray:
        """``x`` moved by the matrix of symbol ``o`` (or :data:`SILENT`): ``y[col] = Σ x[row] · P(row → col)``.

        One gather and one scatter over all the matrix's entries: the beliefs met in practice have almost
        every state in their support, and a sparse path measured slower.
        """
        rows, cols, vals = self.groups[o]
        out: FloatArray = np.bincount(cols, weights=vals * x.take(rows), minlength=self.n)  # type: ignore[assignment]  # (float64 with weights)
        return out

    def emit(self, x: FloatArray, symbol: int) -> FloatArray:
        return self.move(symbol, x)

    def closure(self, x: FloatArray, tol: float, max_chain: int) -> FloatArray:
        """``Σ_k S^k x`` (silent moves folded), the chain cut once its mass is below ``tol`` of ``x``'s.

        The per-observation hot path: the matrix products are :meth:`move`'s, inlined (the same gathers and
        sums, so the same bits), and the masses are plain reductions (``ndarray.sum`` without its wrapper)."""
        rows, cols, vals = self.groups[SILENT]
        acc = x.copy()
        if len(rows) == 0:
            return acc
        bound = tol * float(_add_reduce(x))
        n = self.n
        cur = x
        for _ in range(max_chain):
            cur = np.bincount(cols, weights=vals * cur.take(rows), minlength=n)  # type: ignore[assignment]
            s = float(_add_reduce(cur))
            if s <= 0:
                break
            acc += cur
            if s <= bound:
                break
        return acc

    def predict(self, x: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        t = self.n_terminals
        if self._dense is not None:
            # einsum, not BLAS: a threaded gemv stalls badly on a loaded machine
            r = np.einsum("ij,j->i", self._dense, x)
            return r[:t], r[t : 2 * t], float(r[2 * t])
        r, c, v = self.by_sym
        by_sym = np.bincount(c, weights=v * x[r], minlength=t)
        r, c, v = self.by_act
        by_act = np.bincount(c, weights=v * x[r], minlength=t)
        return np.asarray(by_sym, dtype=np.float64), np.asarray(by_act, dtype=np.float64), float(self.end @ x)


def top_pairs(
    names: tuple[str, ...], mass: FloatArray, k: int, total: float | None = None
) -> tuple[tuple[str, float], ...]:
    """The ``k`` largest entries of ``mass`` (normalised to sum 1), best first, ties in index order
    (``total``: ``mass.sum()`` where the caller has it already)."""
    if total is None:
        total = float(_add_reduce(mass))
    if total <= 0 or k <= 0:
        return ()
    order = (-mass).argsort(kind="stable")[:k].tolist()
    m = mass.tolist()  # Python floats: the same quotients as numpy's, without a scalar object each
    return tuple((names[i], m[i] / total) for i in order if m[i] > 0)


class BeliefTables(Protocol):
    """What :func:`make_belief` reads of a recognizer's tables (:class:`CompiledModel`, or the bounded
    recognizer's :class:`~parc.recognition.step_tables.StepTables`)."""

    em: ExecutionModel
    library: PlanLibrary
    n_goals: int
    goal: IntArray
    finished: npt.NDArray[np.bool_]

    def explain(self, sid: int) -> tuple[str, tuple[str, ...]]: ...


def make_belief(
    cm: BeliefTables,
    ids: IntArray,
    w: FloatArray,
    prediction: tuple[FloatArray, FloatArray, float],
    *,
    n_observations: int,
    time_ns: int | None,
    flags: frozenset[str],
    info: dict[str, Any],
    top_k: int,
    explain_k: int,
    sums: tuple[float, FloatArray, float, IntArray | None] | None = None,
) -> GoalBelief:
    """A :class:`GoalBelief` from weighted states ``(ids, w)`` and a prediction from :meth:`CompiledModel.predict`.

    Called once per observation by every recognizer: plain reductions and list conversions rather than
    numpy scalars (the same floating-point operations, so the same bits). ``sums``: those reductions already
    taken (:meth:`CompiledModel.belief_sums_kernel`: total, P(goal), P(finished), the heaviest entries; None:
    chosen here)."""
    top: IntArray | None = None
    if sums is None:
        total = float(_add_reduce(w))
        g = np.bincount(cm.goal[ids], weights=w, minlength=cm.n_goals) / total
        fin = float(_add_reduce(w[cm.finished[ids]])) / total
    else:
        total, g, fin, top = sums
    if fin > 0.5:
        flags = flags | {FLAG_FINISHED}
    if cm.em.n_truncated > 0:  # some plan of this (recursive) library was cut by the recursion bounds
        flags = flags | {FLAG_TRUNCATED}
    by_sym, by_act, p_end = prediction
    lib = cm.library
    terms = lib.terminals
    expl: tuple[PlanHypothesis, ...] = ()
    if explain_k > 0 and len(ids):
        if top is None:
            k = min(explain_k, len(ids))
            top = np.argpartition(-w, k - 1)[:k] if len(ids) > k else np.arange(len(ids))
            top = top[np.lexsort((ids[top], -w[top]))]
        hyps = []
        for j in top.tolist():
            sid = int(ids[j])
            tree, done = cm.explain(sid)
            hyps.append(PlanHypothesis(lib.goals[int(cm.goal[sid])], float(w[j]) / total, tree, done))
        expl = tuple(hyps)
    sym_total = float(_add_reduce(by_sym))
    pred_total = sym_total + p_end
    info = {**info, "p_finished": fin, "p_end": p_end / pred_total if pred_total > 0 else 0.0}
    return GoalBelief(
        lib.goals,
        tuple(g.tolist()),
        top_pairs(terms, by_act, top_k),
        n_observations,
        top_pairs(terms, by_sym, top_k, sym_total),
        time_ns,
        flags,
        expl,
        info,
    )


def warn_unknown(symbol: str, seen: set[str], library_name: str) -> None:
    """Warn once per unknown symbol (per recognizer)."""
    if symbol in seen:
        return
    seen.add(symbol)
    where = f"plan library {library_name!r}" if library_name else "the plan library"
    warnings.warn(
        f"observation {symbol!r} is not a terminal action of {where}: treated as uninformative "
        "(belief carried over, flagged 'unknown_symbol')",
        RecognitionWarning,
        stacklevel=3,
    )


def unknown_symbol_belief(
    belief: GoalBelief, symbol: str, seen: set[str], library_name: str, n_observations: int, time_ns: int | None
) -> GoalBelief:
    """The belief after an observation that is not a terminal: carried over, flagged ``unknown_symbol``
    (keeping ``finished``), with one :class:`RecognitionWarning` per symbol."""
    warn_unknown(symbol, seen, library_name)
    keep = belief.flags & {FLAG_FINISHED}
    return dataclasses.replace(
        belief, n_observations=n_observations, time_ns=time_ns, flags=keep | {FLAG_UNKNOWN_SYMBOL}
    )


def resolve_execution(
    library: PlanLibrary, execution: ExecutionModel | None, sequential_goals: bool, owner: str
) -> ExecutionModel:
    """The execution model a recognizer (named ``owner`` in errors) works with: the one given, checked
    against ``library`` and ``sequential_goals``, or a new one."""
    if execution is None:
        return ExecutionModel(library, sequential_goals=sequential_goals)
    if execution.library is not library and execution.library != library:
        msg = f"{owner}: the execution model was built for another library"
        raise ValueError(msg)
    if sequential_goals and not execution.sequential_goals:
        msg = (
            f"{owner}: sequential_goals=True, but the execution model given has sequential_goals=False "
            "(set it on the ExecutionModel)"
        )
        raise ValueError(msg)
    return execution

