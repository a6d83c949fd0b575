"""Compact lazily compiled tables for the bounded recognizer: one row per next *true action*, not per event.

:class:`~parc.recognition.compiled.CompiledModel` stores, for every compiled state, one row per next event
(the noise expanded: a step to a true action ``a`` gives the correct emission, one mislabeling per confusable
symbol, one extraneous emission per symbol and a silent move: ``2T + 1`` rows of seven 8-byte fields each).
The particle filters draw from those rows and the eager exact recognizer builds its matrices from them. The
bounded recognizer (:mod:`parc.recognition.bounded`) only ever asks three questions of a state — its
emission of the observed symbol ``o``, its silent moves, its next-symbol prediction — and each is a function of
the state's next *steps* ``(a, next state, probability)`` and of the noise model alone. So these tables keep
one row per step (probability, true action, next state id, id of the next state with ``a`` pending after an
extraneous emission: 24 bytes side by side, against ``(2T + 1) · 56`` bytes per step in the event tables) and
expand the noise when a step is read, with the event tables' own products
(:class:`~parc.recognition.step_rates.StepRates`, which also describes the end of a plan's pseudo-steps): an
emission of ``o`` from a state is, event for event and in the same order (by true action, then step, the next
state before the held one), the one :meth:`CompiledModel.emit_sparse` reads: the same floats.

States are interned (a plain one as the execution model's nested tuple, once; a held one by an integer key,
:class:`~parc.recognition.state_index.HeldIndex`) and the tables grow as states are compiled; :meth:`compact`
rebuilds them keeping the states in use and the most recently used ones when more than ``max_states`` are
interned (between observations). Every result comes out in the order its states were first met while reading
the rows in order (:meth:`aggregate`): fed a belief in such an order, the step gives one again, so no sum
depends on the ids a state was given (the tables' history), without sorting.

The loops over the rows are compiled (:mod:`parc.recognition.step_kernels`, numba) where numba imports;
the numpy path gives the same floats.

Size: one class, the tables with their compilation, rebuild and every primitive the bounded step reads them with
(each a compiled call and its numpy twin, which must stay side by side to give the same floats); the loops
themselves are in step_kernels.py, the states' numbering in state_index.py.
"""

from __future__ import annotations

import functools
import operator
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.plan.execution import DONE, ExecState, ExecutionModel
from parc.recognition.gc_pause import gc_paused
from parc.recognition.mass_cut import mass_floor
from parc.recognition.state_index import HeldIndex, HeldStates, Split, StateIndex, grow
from parc.recognition.step_loops import step_kernels
from parc.recognition.step_rates import StepRates

__all__ = ["StepTables", "step_kernels"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

COMPACT_KEEP = 0.5  # past max_states, the tables keep the most recently used states up to this share of it
ROW_WORDS = 3  # a row: 3 float64 words = the probability, then (action, next state), (held state, unused) as int32
ACT, NXT, HELD = 2, 3, 4  # the int32 columns of a row (StepTables.rows_i)


#: a state id's span, int32 words side by side (16 bytes, a quarter of a cache line): its first row, its number of
#: rows (-1: not compiled yet), the tick it was last used (``last_used``: a view), one word unused
SPAN_WORDS = 4
LAST = 2
#: the int32 clock of ``last_used``: on reaching TICK_LIMIT it moves back by TICK_SHIFT, every state's tick with it
#: (at least 0: the states not used in the last TICK_SHIFT observations tie as the least recent)
TICK_LIMIT = 2**31 - 2
TICK_SHIFT = 2**30


def _new_span(n: int) -> npt.NDArray[np.int32]:
    span = np.zeros((n, SPAN_WORDS), dtype=np.int32)
    span[:, 1] = -1
    return span


_NO_GOALS = np.zeros(0)  # emit_split's per-goal sums not taken
_NO_GOAL_IDS = np.zeros(0, dtype=np.int16)  # (and the goal column it would read: not copied)

_first = operator.itemgetter(0)  # a step's action: the sort key of a state's steps (stable)


class StepTables(HeldStates):
    """An :class:`ExecutionModel`'s next steps as compact tables, compiled lazily (see the module docstring)."""

    def __init__(self, execution: ExecutionModel, *, max_states: int = 200_000, kernels: bool = True) -> None:
        self.em = execution
        self._k = step_kernels() if kernels else None
        self.library = execution.library
        self.n_terminals = t = execution.n_terminals
        self.n_goals = len(self.library.goals)
        self.max_states = max_states
        self.max_chain = execution.max_missing_chain
        index = {s: i for i, s in enumerate(self.library.terminals)}
        self.symbol_index: dict[str, int] = index
        self._initial = list(execution.initial_states())
        self.rates = rates = StepRates.of(execution, index)
        self._r, self._x, self._q, self._miss = rates.r, rates.x, rates.q, rates.miss
        self._held_flag, self._next_flag = rates.held_flag, rates.next_flag
        self._emit_row, self._end = rates.emit_row, rates.end
        # per observed symbol o, the compiled emission's rates: r[0..3][a, o] and x[a], five floats an action side by side
        rate = np.empty((t, t + 2, 5))
        rate[:, :, :4] = self._r.transpose(2, 1, 0)
        rate[:, :, 4] = self._x
        self._rate = rate.reshape(t, -1)
        self._describe: dict[int, tuple[str, tuple[str, ...]]] = {}
        self._m = t + 2  # held states' keys: id of the state without the action pending · m + the action
        self._held = HeldIndex(self._k)
        self._small_goals: npt.NDArray[np.integer[Any]] = np.zeros(0, dtype=np.int16)
        self._small_goals_key = (-1, -1)
        self._tick = 0
        self.generation = -1
        self._init_tables()

    # -- tables ---------------------------------------------------------------------------------
    def _init_tables(self) -> None:
        self._index: dict[ExecState, int] = {}
        self.states: list[Any] = []  # ExecState, or None for a held state (its key in held_of; state_of builds it)
        self._held.clear()
        self.held_of = np.full(64, -1, dtype=np.int64)  # per state id: its HeldIndex key, -1 if not held
        self.goal = np.zeros(64, dtype=np.int64)
        self.finished = np.zeros(64, dtype=bool)
        # per state id: (first row, number of rows; -1: not compiled yet, tick last used), int32 side by side (one
        # cache line: the emission marks a state used where it reads its span; before round 9, an int64 array apart)
        self.span = _new_span(64)
        self.last_used = self.span[:, LAST]  # type: ignore[assignment]
        # per row, 24 bytes side by side (one state's rows are one or two cache lines, read together):
        # the probability (float64), then the action, the next state, the held state (int32: ``rows_i``)
        self.rows = np.zeros((256, ROW_WORDS), dtype=np.float64)
        self.n_compiled = 0
        self.n_rows = 0
        self._acc = np.zeros(0)  # the compiled loops' scratch: a sum per state id (0: not met yet), left zeroed
        self._touched = np.zeros(0, dtype=np.int32)  # and the states they met, in order (an id per state id, and one)
        self._describe.clear()
        self.generation += 1

    def _grow_states(self, n: int) -> None:
        self.goal = grow(self.goal, n)  # type: ignore[assignment]
        self.finished = grow(self.finished, n)  # type: ignore[assignment]
        if n > len(self.span):
            span = _new_span(max(n, 2 * len(self.span)))
            span[: len(self.span)] = self.span
            self.span = span
            self.last_used = span[:, LAST]  # type: ignore[assignment]
        self.held_of = grow(self.held_of, n, -1)  # type: ignore[assignment]

    def tick(self) -> None:
        """Advance the clock of :attr:`last_used` (once per observation); an int32 clock, so past :data:`TICK_LIMIT`
        (2^31 observations: years of a 30 Hz stream) every tick moves back by :data:`TICK_SHIFT` — the order of the
        recent states kept, the older ones tied at 0 — instead of overflowing. Only which states a rebuild keeps
        depends on the ticks, never a belief (module docstring)."""
        super().tick()
        if self._tick >= TICK_LIMIT:
            lu = self.last_used
            np.maximum(lu - TICK_SHIFT, 0, out=lu)
            self._tick -= TICK_SHIFT

    # the columns of the tables, as views (the arrays are replaced when they grow: never keep a view)
    @property
    def start(self) -> npt.NDArray[np.int32]:
        """First row of each state id."""
        return self.span[:, 0]

    @property
    def n_steps(self) -> npt.NDArray[np.int32]:
        """Number of rows of each state id (-1: not compiled yet)."""
        return self.span[:, 1]

    @property
    def rows_i(self) -> npt.NDArray[np.int32]:
        """The rows as int32 words: columns :data:`ACT`, :data:`NXT`, :data:`HELD` (0–1: the probability)."""
        return self.rows.view(np.int32)

    @property
    def prob(self) -> FloatArray:
        return self.rows[:, 0]

    @property
    def act(self) -> npt.NDArray[np.int32]:
        return self.rows_i[:, ACT]

    @property
    def nxt(self) -> npt.NDArray[np.int32]:
        return self.rows_i[:, NXT]

    @property
    def held(self) -> npt.NDArray[np.int32]:
        return self.rows_i[:, HELD]

    # -- compilation ----------------------------------------------------------------------------
    def ensure(self, ids: IntArray, mark: bool = True) -> None:
        """Compile the states among ``ids`` not compiled yet; with ``mark``, mark them used now (the emission
        does, over the occupancy, once a step: the silent layers' and the prediction's states are in it)."""
        if len(ids) == 0:
            return
        if self._k is not None:
            if self._k.touch(ids, self.last_used, self.span, self._tick, mark) == 0:
                return
        elif mark:
            self.last_used[ids] = self._tick
        todo = ids[self.n_steps[ids] < 0]
        if len(todo):
            with gc_paused():  # many tuples, no cycle (see parc.recognition.gc_pause)
                self._compile(np.unique(todo).tolist())

    def _compile(self, sids: list[int]) -> None:
        """Append the steps of the states ``sids``: by true action (stable: the steps' own order within one),
        as :meth:`CompiledModel._compile_many` orders each state's events."""
        t = self.n_terminals
        # a plain state's id: the dict's, else StateIndex.intern (not HeldStates.intern: no held state here)
        get, new_id, next_paths, states = self._index.get, StateIndex.intern, self.em.next_paths, self.states

        def intern(st: ExecState) -> int:
            sid = get(st)
            return new_id(self, st) if sid is None else sid

        next_flag, held_flag = self._next_flag.tolist(), self._held_flag.tolist()
        miss = (self._miss > 0).tolist()
        handover = self.em.sequential_goals
        m_ = self._m
        own: list[int] = []
        acts: list[int] = []
        nxts: list[int] = []
        helds: list[int] = []
        probs: list[float] = []
        h_row: list[int] = []  # rows whose held state is to be found (HeldIndex, in one call), its base, its action
        h_base: list[int] = []
        h_act: list[int] = []
        for loc, sid in enumerate(sids):
            st = states[sid]
            if st is None:  # a held state: one step, its pending action, to its base; held again by it
                key = int(self.held_of[sid])
                a = key % m_
                own.append(loc)
                acts.append(a)
                nxts.append(key // m_ if next_flag[a] or miss[a] else -1)
                helds.append(sid if held_flag[a] else -1)
                probs.append(1.0)
                continue
            goal, node, _ = st  # (pending is -1: the held states are the None entries)
            if node == DONE:
                if handover:
                    for p, s0 in self._initial:
                        if p > 0:
                            own.append(loc)
                            acts.append(t)
                            nxts.append(intern(s0))
                            helds.append(-1)
                            probs.append(p)
                else:
                    own.append(loc)
                    acts.append(t + 1)
                    nxts.append(sid)
                    helds.append(-1)
                    probs.append(1.0)
                continue
            steps = next_paths(st)
            steps.sort(key=_first)
            for a, p, nn in steps:
                if not p > 0:
                    continue
                if held_flag[a] or next_flag[a] or miss[a]:
                    nx = (goal, nn, -1)
                    n_id = get(nx)
                    if n_id is None:
                        n_id = new_id(self, nx)
                    if held_flag[a]:
                        h_row.append(len(own))
                        h_base.append(n_id)
                        h_act.append(a)
                        if not (next_flag[a] or miss[a]):
                            n_id = -1
                else:
                    n_id = -1
                own.append(loc)
                acts.append(a)
                nxts.append(n_id)
                helds.append(-1)
                probs.append(p)
        k, m, r0 = len(sids), len(own), self.n_rows
        need = r0 + m
        if need > len(self.rows):
            rows = np.zeros((max(need, 2 * len(self.rows)), ROW_WORDS), dtype=np.float64)
            rows[:r0] = self.rows[:r0]
            self.rows = rows
        self.prob[r0:need] = probs
        ri = self.rows_i
        ri[r0:need, ACT] = acts
        ri[r0:need, NXT] = nxts
        ri[r0:need, HELD] = helds
        if h_row:
            hr = np.array(h_row, dtype=np.int64)
            ri[r0 + hr, HELD] = self._held_ids(np.array(h_base, dtype=np.int64), np.array(h_act, dtype=np.int64))
        lens = np.bincount(np.array(own, dtype=np.int64), minlength=k)
        sa = np.array(sids, dtype=np.int64)
        self.span[sa, 0] = r0 + np.cumsum(lens) - lens
        self.span[sa, 1] = lens
        self.n_rows, self.n_compiled = need, self.n_compiled + k

    def _gather(self, ids: IntArray) -> tuple[IntArray, IntArray]:
        """(position in ``ids``, row) of every step of the compiled states ``ids``."""
        lens = self.n_steps[ids].astype(np.int64)
        pos = np.repeat(np.arange(len(ids), dtype=np.int64), lens)
        first = np.cumsum(lens) - lens
        rows = self.start[ids][pos].astype(np.int64) + (np.arange(int(lens.sum()), dtype=np.int64) - first[pos])
        return pos, rows

    # -- the recognizer's primitives --------------------------------------------------------------
    def emit(
        self, ids: IntArray, w: FloatArray, o: int, by_source: FloatArray | None = None
    ) -> tuple[IntArray, FloatArray]:
        """The (unnormalised, not aggregated) mass after emitting ``o`` from the occupancy ``(ids, w)``:
        ``(next state ids, masses)``, event by event in :meth:`CompiledModel.emit_sparse`'s order; ``by_source``
        (zeros, one per state of ``ids``), where given, receives each state's events summed in that order."""
        self.ensure(ids)
        pos, rows = self._gather(ids)
        a = self.act[rows]
        p = self.prob[rows]
        r = self._r[:, :, o]
        vn = (p * r[0][a]) * r[1][a] + (p * r[2][a]) * r[3][a]
        vh = (p * self._x[a]) * self._q[o]
        wp = w[pos]
        val = np.stack((wp * vn, wp * vh), axis=1).ravel()
        tgt = np.stack((self.nxt[rows], self.held[rows]), axis=1).ravel()
        if by_source is not None:
            by_source += np.bincount(np.repeat(pos, 2), weights=val, minlength=len(ids))
        keep = val > 0  # (an event whose mass underflows to 0 moves nothing: the compiled loops skip it too)
        return tgt[keep].astype(np.int64), val[keep]

    def silent(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        """The mass moved by one silent move (a missed action or a hand-over), not aggregated."""
        self.ensure(ids, mark=False)
        pos, rows = self._gather(ids)
        v = w[pos] * (self.prob[rows] * self._miss[self.act[rows]])
        keep = v > 0
        return self.nxt[rows[keep]].astype(np.int64), v[keep]

    def predict(self, ids: IntArray, w: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        """From an occupancy closed under silent moves: mass per next observed symbol, per true action behind
        it, and the mass of "the stream ends"."""
        return self.predict_from(self.mass_by_action(ids, w))

    def mass_by_action(self, ids: IntArray, w: FloatArray) -> FloatArray:
        """``Σ w · p`` of the steps of ``ids`` per action (in row order, as :func:`numpy.bincount`)."""
        self.ensure(ids, mark=False)
        n = self.n_terminals + 2
        if self._k is not None:
            out: FloatArray = self._k.mass_by_action(ids, w, self.span, self.rows, self.rows_i, n)
            return out
        pos, rows = self._gather(ids)
        return np.bincount(self.act[rows], weights=w[pos] * self.prob[rows], minlength=n).astype(np.float64)

    def predict_from(self, m: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        """:meth:`predict` from the occupancy's mass by action (:meth:`mass_by_action`)."""
        t = self.n_terminals
        by_sym = m @ self._emit_row
        by_act = m[:t] * self._emit_row[:t].sum(axis=1)
        return np.asarray(by_sym, dtype=np.float64), np.asarray(by_act, dtype=np.float64), float(m @ self._end)

    def emission_bound(self) -> FloatArray:
        """``M[o]`` ≥ ``P(the next observed symbol is o | x)`` for every state (:meth:`StepRates.emission_bound`)."""
        return self.rates.emission_bound()

    # -- order ----------------------------------------------------------------------------------
    def canonical_keys(self, ids: IntArray) -> IntArray:
        """A key of each state of ``ids`` that does not depend on the ids: ``hash`` of the state (the same in
        every process; for orders shown to users, not in the step)."""
        return np.array([hash(self.state_of(k)) for k in ids.tolist()], dtype=np.int64)

    def small_goals(self) -> npt.NDArray[np.integer[Any]]:
        """:attr:`goal` of every state id as a compact copy (int16 where the goals fit: a quarter of the cache lines
        of the int64 column, so that a goal read per state of a step stays in cache), remade when states were added
        (or the tables rebuilt)."""
        key = (self.n_states, self.generation)
        if self._small_goals_key != key:
            dtype = np.int16 if self.n_goals < 2**15 else np.int64
            self._small_goals = self.goal[: self.n_states].astype(dtype)
            self._small_goals_key = key
        return self._small_goals

    def give_back(self, ids: IntArray, w: FloatArray, gd: FloatArray, total: bool) -> tuple[FloatArray, FloatArray]:
        """The masses ``w`` of the states ``ids`` scaled per goal so that each goal holds its kept mass plus ``gd``
        (with ``total``: ``gd`` is what each goal held, its kept mass taken off, at least 0; a goal with nothing
        kept gets nothing), and what each goal got back; one compiled call (:func:`step_kernels.goal_give_back`)
        or numpy, the same floats (the kept sums in the order given)."""
        g = self.small_goals()
        if self._k is not None:
            out: tuple[FloatArray, FloatArray] = self._k.goal_give_back(ids, w, g, gd, total)
            return out
        gi = g[ids]
        kept = np.bincount(gi, weights=w, minlength=len(gd)).astype(np.float64)
        if total:
            gd = np.maximum(gd - kept, 0.0)
        back = np.where(kept > 0, gd, 0.0)
        scale = (kept + back) / np.where(kept > 0, kept, 1.0)
        res: FloatArray = w * scale[gi]
        return res, back

    def _scratch(self) -> FloatArray:
        if len(self._acc) < len(self.goal):
            self._acc = np.zeros(len(self.goal))
            self._touched = np.zeros(len(self.goal) + 1, dtype=np.int32)
        return self._acc

    def emit_split(
        self,
        ids: IntArray,
        w: FloatArray,
        o: int,
        cut: float,
        goal_sum: FloatArray | None = None,
        u: float | None = None,
    ) -> tuple[IntArray, FloatArray, FloatArray, float]:
        """:meth:`emit` of ``o``, aggregated (:meth:`aggregate`), normalised by its sum ``z`` and cut at ``cut`` (:meth:`split`) in the
        compiled pass that reads its sums back (the same floats): ``(kept ids, kept masses, dropped masses, z)``;
        :meth:`emit` and :meth:`aggregate`, then numpy, without numba. ``goal_sum`` (zeros, one per goal), where
        given, receives the emission's (unnormalised) mass per goal (each source state's events summed in row order,
        then per goal in the order of ``ids``: the same floats both ways; an emission keeps the goal). ``u`` (in
        [0, 1)), where given: the cut is :meth:`split_systematic`'s with that offset (the states below ``cut`` kept
        by a systematic sample, at mass ``cut``; "dropped masses": of the states not kept)."""
        uu = -1.0 if u is None else float(u)
        if self._k is None:
            src = None if goal_sum is None else np.zeros(len(ids))
            nxt, v = self.aggregate(*self.emit(ids, w, o, src))
            if src is not None and goal_sum is not None:
                goal_sum += np.bincount(self.small_goals()[ids], weights=src, minlength=len(goal_sum))
            z = float(v.sum())
            if not z > 0:
                return nxt[:0], v[:0], v[:0], z
            if uu >= 0:
                return (*self.split_systematic(nxt, v / z, cut, uu), z)
            return (*self.split(nxt, v / z, cut), z)
        gd, g = (_NO_GOALS, _NO_GOAL_IDS) if goal_sum is None else (goal_sum, self.small_goals())
        while True:  # (a state not compiled yet: compiled, then the pass again)
            acc = self._scratch()
            ki, kw, dw, z, ok = self._k.emit_split(
                ids, w, self.span, self.rows, self.rows_i, self._rate[o], float(self._q[o]), acc, self._touched,
                self._tick, cut, g, gd, uu,
            )  # fmt: skip
            if ok:
                return ki, kw, dw, float(z)
            self.ensure(ids)

    def silent_aggregated(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        """:meth:`silent`, aggregated (:meth:`aggregate`)."""
        if self._k is None:
            return self.aggregate(*self.silent(ids, w))
        self.ensure(ids, mark=False)
        acc = self._scratch()
        out: tuple[IntArray, FloatArray] = self._k.silent(
            ids, w, self.span, self.rows, self.rows_i, self._miss, acc, self._touched
        )
        return out

    def split(self, ids: IntArray, w: FloatArray, threshold: float) -> tuple[IntArray, FloatArray, FloatArray]:
        """``(ids[keep], w[keep], w[~keep])`` with ``keep = w >= threshold``, in one compiled pass where numba is."""
        if self._k is not None:
            out: tuple[IntArray, FloatArray, FloatArray] = self._k.split(ids, w, threshold)
            return out
        keep = w >= threshold
        return ids[keep], w[keep], w[~keep]

    def split_systematic(
        self, ids: IntArray, w: FloatArray, threshold: float, u: float
    ) -> tuple[IntArray, FloatArray, FloatArray]:
        """The states of mass at least ``threshold`` with their masses and, of the others, a systematic sample at
        mass ``threshold`` (offset ``u`` in [0, 1): each kept with probability ``w / threshold``, an unbiased cut),
        then the masses of the states not kept, each in the order given; compiled where numba is
        (:func:`~parc.recognition.step_kernels.split_systematic`, the same floats)."""
        if self._k is not None:
            out: tuple[IntArray, FloatArray, FloatArray] = self._k.split_systematic(ids, w, threshold, u)
            return out
        light = w < threshold
        walk = np.cumsum(np.concatenate(([u], w[light] / threshold)))  # (sequential: the kernel's running sum)
        steps = np.floor(walk)
        won = np.zeros(len(w), dtype=bool)
        won[np.flatnonzero(light)[steps[1:] > steps[:-1]]] = True
        keep = ~light | won
        return ids[keep], np.where(won, threshold, w)[keep], w[light & ~won]

    def split_goals(
        self, ids: IntArray, w: FloatArray, threshold: float, gsum: FloatArray
    ) -> tuple[IntArray, FloatArray, FloatArray]:
        """:meth:`split`, the masses below ``threshold`` also added to ``gsum`` per goal, one by one in their order
        (``numpy.add.at``; the same floats both ways, also where ``gsum`` already holds masses: the closure's layers
        add to it in turn — until round 9 the numpy path added each layer's ``numpy.bincount``, other last bits)."""
        if self._k is not None:
            out: tuple[IntArray, FloatArray, FloatArray] = self._k.split_goals(
                ids, w, threshold, self.small_goals(), gsum
            )
            return out
        got = self.split(ids, w, threshold)
        if len(got[2]):
            light = w < threshold
            np.add.at(gsum, self.small_goals()[ids[light]], w[light])
        return got

    def mass_floor(self, w: FloatArray, eps: float) -> float:
        """:func:`parc.recognition.mass_cut.mass_floor` (compiled where numba is)."""
        return mass_floor(w, eps, self._k)

    def belief_sums(
        self, ids: IntArray, w: FloatArray, k: int = 0
    ) -> tuple[float, FloatArray, float, IntArray | None] | None:
        """:func:`~parc.recognition.compiled.make_belief`'s sums in one compiled loop (the same bits: total, P(goal),
        P(finished), and with ``k`` the positions of the ``k`` heaviest entries where they are the only choice,
        :func:`step_kernels.heaviest`; else None, left to make_belief, whose choice among equal masses does not
        read the ids), or None without numba (make_belief takes them)."""
        if self._k is None or len(ids) == 0:
            return None
        total, g, fin, top, ok = self._k.belief_sums(ids, w, self.small_goals(), self.finished, self.n_goals, k)
        return float(total), g, float(fin), top if ok else None

    def aggregate(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray]:
        """Sum the masses of equal ids (each sum in the order given, from 0); the states of positive sum in
        the order of their first appearance in ``ids``. That order is a function of the order given, never
        of the ids themselves: a belief kept in it, moved through rows read in a fixed order (each state's
        own), stays in an order that does not depend on how the states were numbered (the tables' history)."""
        if len(ids) == 0:
            return ids, w
        if self._k is not None:
            out: tuple[IntArray, FloatArray] = self._k.aggregate(ids, w, self._scratch())
            return out
        pos = w > 0  # (a zero mass is no appearance: as the compiled loops, whose scratch 0 means "not met")
        if not pos.all():
            ids, w = ids[pos], w[pos]
        u, first, inv = np.unique(ids, return_index=True, return_inverse=True)
        s = np.bincount(inv, weights=w)
        order = np.argsort(first)
        u, s = u[order], s[order]
        pos = s > 0
        return u[pos].astype(np.int64), np.asarray(s[pos], dtype=np.float64)

    # -- memory -----------------------------------------------------------------------------------
    def compact(self, ids: IntArray) -> IntArray:
        """When more than ``max_states`` states are interned: rebuild the tables with the states ``ids`` and
        the most recently used compiled ones (their steps copied, their next states interned) up to
        :data:`COMPACT_KEEP` of ``max_states``; returns ``ids`` renumbered."""
        if not self.over_capacity():
            return ids
        n_old = self.n_states
        compiled = np.flatnonzero(self.n_steps[:n_old] >= 0)
        recent = compiled[np.argsort(-self.last_used[compiled], kind="stable")]
        cost = np.cumsum(1 + 2 * self.n_steps[recent].astype(np.int64))  # the state and its targets, at most
        room = int(COMPACT_KEEP * self.max_states) - len(ids)
        recent = recent[: int(np.searchsorted(cost, max(room, 0), side="right"))]
        keep = np.unique(np.concatenate((ids, recent)))
        old_states, o_held_of, m_ = self.states, self.held_of, self._m
        o_start, o_len, o_lu = self.start, self.n_steps, self.last_used
        o_rows, o_nxt, o_held = self.rows, self.nxt, self.held
        tick = self._tick
        self._init_tables()
        intern = super().intern
        new_of = np.full(n_old, -1, dtype=np.int64)

        def place(js: IntArray) -> None:
            """New ids for the old states ``js`` not placed yet: the plain ones interned, the held ones in one
            call (after their bases)."""
            js = js[new_of[js] < 0]
            held = o_held_of[js] >= 0
            for k in js[~held].tolist():
                new_of[k] = intern(old_states[k])
            hj = js[held]
            if len(hj):
                keys = o_held_of[hj]
                base = keys // m_
                for b in np.unique(base[new_of[base] < 0]).tolist():
                    new_of[b] = intern(old_states[b])
                new_of[hj] = self._held_ids(new_of[base], keys % m_)

        with gc_paused():
            place(keep)
            done = keep[o_len[keep] >= 0]
            lens = o_len[done].astype(np.int64)
            pos = np.repeat(np.arange(len(done), dtype=np.int64), lens)
            first = np.cumsum(lens) - lens
            rows = o_start[done][pos] + (np.arange(int(lens.sum()), dtype=np.int64) - first[pos])
            tg = np.concatenate((o_nxt[rows], o_held[rows]))
            place(np.unique(tg[tg >= 0]))
        m = len(rows)
        self.rows = o_rows[rows]  # a copy (fancy indexing), then the targets renumbered
        ri = self.rows_i
        ri[:, NXT] = np.where(o_nxt[rows] >= 0, new_of[o_nxt[rows]], -1)
        ri[:, HELD] = np.where(o_held[rows] >= 0, new_of[o_held[rows]], -1)
        nd = new_of[done]
        self.span[nd, 0] = first
        self.span[nd, 1] = lens
        self.n_rows, self.n_compiled = m, len(done)
        self.last_used[new_of[keep]] = o_lu[keep]
        self._tick = tick
        out: IntArray = new_of[ids]
        return out

    @property
    def stats(self) -> dict[str, int]:
        """Sizes of the tables: interned and compiled states, step rows, rebuilds so far (``generation``)."""
        return {
            "n_states": self.n_states,
            "n_compiled": self.n_compiled,
            "n_entries": self.n_rows,
            "generation": self.generation,
        }

    def closure(
        self,
        ids: IntArray,
        w: FloatArray,
        tol: float,
        floor: float = 0.0,
        mass: list[FloatArray] | None = None,
        goal_drop: FloatArray | None = None,
    ) -> tuple[IntArray, FloatArray, float]:
        """:meth:`CompiledModel.closure_exact` over these tables: layers of silent moves added until a
        layer's mass is at most ``tol`` times the start mass (or ``max_chain`` layers), each layer and the
        result aggregated by :meth:`aggregate` (so in an order that does not depend on the ids); with ``floor > 0``
        a layer's states (after the first) lighter than ``floor`` are dropped with every chain through them, the
        third value being the mass dropped. ``mass``, where given, receives the :meth:`mass_by_action` of every
        layer (the first included; read with the layer's silent moves, in one pass), or with numba their sum
        already taken in order (``m0 + m1 + ...``: one vector, the same floats as summing the list): the
        occupancy's, for :meth:`predict_from`; then the layers run in one compiled call
        (:func:`step_kernels.closure`). ``goal_drop`` (zeros, one per goal), where given, receives the mass
        dropped per goal."""
        split: Split = self.split
        if goal_drop is not None:
            split = functools.partial(self.split_goals, gsum=goal_drop)

        if mass is None:
            return self._silent_layers(ids, w, tol, floor, self.silent_aggregated, self.aggregate, split)
        if self._k is not None:
            return self._closure_compiled(ids, w, tol, floor, mass, goal_drop)

        def silent(i: IntArray, v: FloatArray) -> tuple[IntArray, FloatArray]:
            mass.append(self.mass_by_action(i, v))
            return self.aggregate(*self.silent(i, v))

        def tail(i: IntArray, v: FloatArray) -> None:
            mass.append(self.mass_by_action(i, v))

        return self._silent_layers(ids, w, tol, floor, silent, self.aggregate, split, tail)

    def _closure_compiled(
        self,
        ids: IntArray,
        w: FloatArray,
        tol: float,
        floor: float,
        mass: list[FloatArray],
        goal_drop: FloatArray | None,
    ) -> tuple[IntArray, FloatArray, float]:
        """:meth:`closure` in one compiled call (:func:`step_kernels.closure`: the same layers, the same floats),
        ``mass`` receiving the layers' masses by action already summed (one vector: what the recognizer's sum of
        the list gives)."""
        assert self._k is not None
        n = self.n_terminals + 2
        while True:  # (a layer with a state not compiled yet: compiled, then the call again)
            g, gd = (_NO_GOAL_IDS, _NO_GOALS) if goal_drop is None else (self.small_goals(), goal_drop)
            acc = self._scratch()
            oi, ow, dropped, m, todo = self._k.closure(
                ids, w, self.span, self.rows, self.rows_i, self._miss, acc, self._touched, n,
                tol, floor, self.max_chain, g, gd,
            )  # fmt: skip
            if len(todo) == 0:
                mass.append(m)
                return oi, ow, float(dropped)
            self.ensure(todo, mark=False)
