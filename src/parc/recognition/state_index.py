"""The interned states that both compiled tables share: ids by state, per-state arrays grown as states arrive.

:class:`~parc.recognition.compiled.CompiledModel` (the event tables) and
:class:`~parc.recognition.step_tables.StepTables` (the bounded recognizer's compact tables) both number the
execution states they meet, keep a goal, a "finished" flag and a last-use tick per state id, and grow their
per-state arrays by doubling; each grows its own further arrays in :meth:`StateIndex._grow_states`. The step
tables number their *held* states (an action pending after an extraneous observation: three in four of the
states they intern at 10^6 states) by an integer key instead (:class:`HeldIndex`, :class:`HeldStates`).
:func:`resized` is the tables' growth (in place where asked, its zeroed capacity handed back until written) and
:func:`reserved` the room a memo reserves up to its bound (resident only once written).
"""

from __future__ import annotations

import mmap
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.plan.execution import DONE, ExecState, ExecutionModel
from parc.plan.library import PlanLibrary
from parc.recognition.gc_pause import release_free_memory, release_zero_pages

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
#: one step of a walk over states: masses (ids, w) → the masses they move to (aggregated), or empty arrays
Step = Callable[[IntArray, FloatArray], tuple[IntArray, FloatArray]]
#: masses (ids, w) and a floor → the states at or above it with their masses, and the masses below it
Split = Callable[[IntArray, FloatArray, float], tuple[IntArray, FloatArray, FloatArray]]


def grow(a: npt.NDArray[np.generic], need: int, fill: int | float = 0) -> npt.NDArray[np.generic]:
    """``a`` with room for ``need`` entries (at least doubled, at least 64), the new ones ``fill``."""
    if need <= len(a):
        return a
    out: npt.NDArray[np.generic] = resized(a, max(need, 2 * len(a), 64), fill)
    return out


def resized(a: Any, n: int, fill: int | float = 0, *, in_place: bool = False) -> Any:
    """``a`` (1-D, or 2-D by rows) with exactly ``n`` entries (rows), the new ones ``fill`` (the tables' growth).
    ``in_place``: ``a`` itself, reallocated (a large block is remapped, not copied beside the old one: the growth
    holds one copy, not two), where no view of it may outlive the call (the filters' tables and memo, read through
    their attributes at every use); its new zero entries' whole pages are handed back (:func:`release_zero_pages`:
    the capacity grown ahead is resident only once written)."""
    if n <= len(a):
        return a
    if in_place and a.flags.owndata and a.flags.c_contiguous:
        m = len(a)
        a.resize((n, *a.shape[1:]), refcheck=False)  # (the new entries zeroed)
        if fill != 0:
            a[m:] = fill
        else:  # (the zeroed capacity's pages handed back: resident only once written)
            release_zero_pages(a, m)
        release_free_memory()  # (where the block was copied: the old one's pages)
        return a
    new = np.full((n, *a.shape[1:]), fill, dtype=a.dtype)
    new[: len(a)] = a
    return new


#: the most bytes :func:`reserved` maps for one array (past it: a plain allocation, resident when zeroed)
RESERVE_MAX = 2**31


def reserved(n: int, dtype: Any) -> Any:
    """``n`` zeros of ``dtype`` (1-D) in an anonymous private mapping of their own: a page becomes resident only
    once written, so room reserved ahead (a memo's capacity up to its bound) costs no memory until it is used,
    and growing within it copies and zeroes nothing (``numpy.ndarray.resize`` zero-fills what it adds, which
    makes the whole new capacity resident at once: issue 21, round 9). The array does not own its data (the
    mapping is unmapped with its last view); :func:`resized` copies it where it must grow past ``n``. Falls
    back to :func:`numpy.zeros` where no such mapping can be made (or past :data:`RESERVE_MAX` bytes)."""
    dt = np.dtype(dtype)
    size = n * dt.itemsize
    flags = getattr(mmap, "MAP_PRIVATE", 0) | getattr(mmap, "MAP_NORESERVE", 0)
    if size <= 0 or size > RESERVE_MAX or not flags:
        return np.zeros(n, dtype=dt)
    try:
        buf = mmap.mmap(-1, size, flags=flags)
    except (OSError, ValueError, TypeError):
        return np.zeros(n, dtype=dt)
    return np.frombuffer(buf, dtype=dt, count=n)


class StateIndex:
    """State ids by state, with the per-state arrays every table keeps (a base: the tables set them up)."""

    _index: dict[ExecState, int]
    states: list[ExecState]
    goal: IntArray
    finished: npt.NDArray[np.bool_]
    last_used: IntArray
    _tick: int
    _initial: list[tuple[float, ExecState]]
    max_states: int
    max_chain: int
    symbol_index: dict[str, int]
    em: ExecutionModel
    library: PlanLibrary
    _describe: dict[int, tuple[str, tuple[str, ...]]]  # explanations by state id (cleared with the tables)

    def _grow_states(self, n: int) -> None:
        """Grow every per-state array to ``n`` entries (called when a new id reaches their length)."""
        raise NotImplementedError

    @property
    def n_states(self) -> int:
        return len(self.states)

    def intern(self, state: ExecState) -> int:
        sid = self._index.get(state)
        if sid is None:
            sid = len(self.states)
            self._index[state] = sid
            self.states.append(state)
            if sid >= len(self.goal):
                self._grow_states(2 * len(self.goal))
            self.last_used[sid] = self._tick
            self.goal[sid] = state[0]
            self.finished[sid] = state[1] == DONE and state[2] < 0
        return sid

    def initial(self) -> tuple[IntArray, FloatArray]:
        """Ids and priors of the initial states (one per goal with a positive prior)."""
        ids = np.array([self.intern(s) for _, s in self._initial], dtype=np.int64)
        return ids, np.array([p for p, _ in self._initial], dtype=np.float64)

    def over_capacity(self) -> bool:
        return len(self.states) > self.max_states

    def tick(self) -> None:
        """Advance the clock of :attr:`last_used` (the recognizers call it once per observation)."""
        self._tick += 1

    def symbol_id(self, symbol: str) -> int | None:
        """The terminal index of an observed symbol, or None if it is not a terminal of the library."""
        return self.symbol_index.get(symbol)

    def state_of(self, sid: int) -> ExecState:
        return self.states[sid]

    def explain(self, sid: int) -> tuple[str, tuple[str, ...]]:
        """The readable plan tree of state ``sid`` and the actions it has performed (memoised per state id)."""
        hit = self._describe.get(sid)
        if hit is None:
            st = self.state_of(sid)
            try:
                hit = (self.em.describe(st), tuple(self.em.performed(st)))
            except RecursionError:  # a recursive plan nested deeper than Python's stack
                hit = (f"{self.library.goals[st[0]]}[… plan tree too deep to describe]", ())
            self._describe[sid] = hit
        return hit

    def _silent_layers(
        self,
        ids: IntArray,
        w: FloatArray,
        tol: float,
        floor: float,
        silent: Step,
        aggregate: Step,
        split: Split | None = None,
        tail: Callable[[IntArray, FloatArray], None] | None = None,
    ) -> tuple[IntArray, FloatArray, float]:
        """The closure both tables give (:meth:`CompiledModel.closure_exact`, :meth:`StepTables.closure`):
        layers of silent moves (``silent``: one layer, aggregated) added until a layer's mass is at most ``tol``
        times the start mass (or ``max_chain`` layers); with ``floor > 0`` a layer's states (after the first)
        lighter than ``floor`` are dropped with every chain through them. The layers and the start are summed
        by ``aggregate``; the third value is the mass dropped. ``split(ids, w, floor)``, where given, is
        ``(ids[keep], w[keep], w[~keep])`` with ``keep = w >= floor`` in one pass (the same arrays). ``tail``,
        where given, is called on the last layer when it was not passed to ``silent`` (every other part was)."""
        total = float(w.sum())
        dropped = 0.0
        parts_i, parts_w = [ids], [w]
        cur_i, cur_w = ids, w
        for _ in range(self.max_chain):
            cur_i, cur_w = silent(cur_i, cur_w)
            if len(cur_i) == 0:
                break
            if floor > 0 and split is not None:
                ki, kw, dw = split(cur_i, cur_w, floor)
                if len(dw):
                    dropped += float(dw.sum())
                    cur_i, cur_w = ki, kw
            elif floor > 0:
                light = cur_w < floor
                if light.any():
                    dropped += float(cur_w[light].sum())
                    cur_i, cur_w = cur_i[~light], cur_w[~light]
            s = float(cur_w.sum())
            if s <= 0:
                break
            parts_i.append(cur_i)
            parts_w.append(cur_w)
            if s <= tol * total:
                if tail is not None:
                    tail(cur_i, cur_w)
                break
        else:
            if tail is not None:  # (max_chain layers: the last one not moved on)
                tail(cur_i, cur_w)
        if len(parts_i) == 1:
            return ids, w, dropped
        occ_i, occ_w = aggregate(np.concatenate(parts_i), np.concatenate(parts_w))
        return occ_i, occ_w, dropped


class HeldIndex:
    """Ids of the *held* states by an integer key, without a Python object per state.

    A held state ``(goal, node, a)`` (action ``a`` performed, its observation pending after an extraneous one) is
    fixed by the id ``n`` of ``(goal, node, -1)`` and ``a``: key ``n · m + a``. Three in four of the states the
    bounded recognizer's tables intern at 10^6 states are held ones (one per step of every compiled state), so
    they are numbered here — an open-addressing table of int64 pairs (``kernels``: the compiled lookup of
    :mod:`parc.recognition.step_kernels`; without it a dict) — instead of as nested tuples in the tables' dict:
    no tuple, no hash of a plan tree, ~32–64 bytes a state instead of ~180.
    """

    def __init__(self, kernels: object | None) -> None:
        self._k = kernels
        self.clear()

    def clear(self) -> None:
        self._tab_k = np.full(1024, -1, dtype=np.int64)
        self._tab_v = np.zeros(1024, dtype=np.int64)
        self._d: dict[int, int] = {}
        self.n = 0

    def ids(self, keys: IntArray, next_id: int) -> tuple[IntArray, IntArray]:
        """The id of each key (a new key gets ``next_id``, then on, in the order keys are first met) and the
        positions in ``keys`` of the keys that were new."""
        k = self._k
        if k is None:
            d = self._d
            out = np.empty(len(keys), dtype=np.int64)
            new: list[int] = []
            for i, key in enumerate(keys.tolist()):
                v = d.get(key)
                if v is None:
                    v = d[key] = next_id + len(new)
                    new.append(i)
                out[i] = v
            self.n += len(new)
            return out, np.array(new, dtype=np.int64)
        need = 2 * (self.n + len(keys))
        if need > len(self._tab_k):
            size = len(self._tab_k)
            while size < need:
                size *= 2
            tab_k, tab_v = np.full(size, -1, dtype=np.int64), np.zeros(size, dtype=np.int64)
            k.held_rehash(self._tab_k, self._tab_v, tab_k, tab_v)  # type: ignore[attr-defined]
            self._tab_k, self._tab_v = tab_k, tab_v
        ids, new_pos = k.held_lookup(keys, self._tab_k, self._tab_v, next_id)  # type: ignore[attr-defined]
        self.n += len(new_pos)
        return ids, new_pos


class HeldStates(StateIndex):
    """A :class:`StateIndex` whose held states are numbered by :class:`HeldIndex`: ``states[sid]`` is None for
    them, ``held_of[sid]`` their key (-1 for a plain state), :meth:`state_of` builds their tuple. The tables set
    up ``_m`` (the keys' multiplier), ``_held`` and ``held_of`` (grown with the other per-state arrays)."""

    states: list[Any]  # type: ignore[assignment]
    held_of: IntArray
    _m: int
    _held: HeldIndex

    def intern(self, state: ExecState) -> int:
        if state[2] < 0:
            return super().intern(state)
        n = super().intern((state[0], state[1], -1))
        return int(self._held_ids(np.array([n], dtype=np.int64), np.array([state[2]], dtype=np.int64))[0])

    def _held_ids(self, base: IntArray, acts: IntArray) -> IntArray:
        """The ids of the held states ``(state base, action pending)``, interned where new."""
        keys = base * self._m + acts
        n0 = len(self.states)
        ids, new = self._held.ids(keys, n0)
        if len(new):
            n1 = n0 + len(new)
            self.states.extend([None] * len(new))
            if n1 > len(self.goal):
                self._grow_states(n1)
            self.goal[n0:n1] = self.goal[base[new]]
            self.finished[n0:n1] = False
            self.last_used[n0:n1] = self._tick
            self.held_of[n0:n1] = keys[new]
        return ids

    def state_of(self, sid: int) -> ExecState:
        st = self.states[sid]
        if st is None:
            key = int(self.held_of[sid])
            base = self.states[key // self._m]
            assert base is not None
            return (base[0], base[1], key % self._m)
        out: ExecState = st
        return out

