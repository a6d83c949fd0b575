"""The adapted filter's step through rows memoised per (state, observed symbol) (issue 21, round 4).

A state's closure under the silent moves (missing actions; goal hand-over) is a fixed sparse vector, and so
is what it emits: ``row(x, o)[x'] = P(a chain of silent moves from x, then an emission of o to x')``. The
adapted filter's step from a population ``(ids, w)`` is ``Σ_x w_x · row(x, o)``: the rows are computed once
(the first time a state of the population meets a symbol), kept, and each step gathers the rows of the
population's distinct states instead of walking the chains of every state again (the walk is the same
sparse product, taken over and over: with the emission and the Monte Carlo residual, 45 % of the step on exp2
before this).

A row is exact to ``tol``: the walk from ``x`` stops once a layer's mass is at most ``tol`` (or after
``max_chain`` layers); with ``prune`` > 0 only its entries of at least ``prune`` times its mass are kept (the
adapted filter's ``row_tol``: it walks the chains instead when a step would keep every successor). A state whose closure holds more than ``limit`` states (exploding chain spaces:
unordered recursion) gets no row; a step from a population holding one returns None and the filter walks
the chains as before (:meth:`CompiledModel.closure_bounded`, with its Monte Carlo residual).

The rows hold state ids: they are dropped when the compiled tables are rebuilt (``CompiledModel.generation``)
and when they exceed ``max_entries`` (computed again on demand, with the same floats: the ids have not
changed). The kernel path (:mod:`parc.recognition.kernels_rows`: ``build_rows``, ``emit_rows``) and the
numpy path sum the same products in the same order: the same rows and steps, bit for bit.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from parc.recognition.compiled import CompiledModel, FloatArray, IntArray

__all__ = ["DEFAULT_MAX_ENTRIES", "EmissionRows"]

I32 = npt.NDArray[np.int32]

DEFAULT_MAX_ENTRIES = 8_000_000  # ~128 MB of (id, weight) entries; past it the rows are dropped and rebuilt
OVERSIZE = -2  # a row's length: the state's closure holds more than ``limit`` states (no row)


class EmissionRows:
    """The memo of ``row(x, o)`` for one compiled model (see the module docstring)."""

    def __init__(
        self,
        cm: CompiledModel,
        tol: float,
        limit: int,
        *,
        fast: bool,
        prune: float = 0.0,
        max_entries: int = DEFAULT_MAX_ENTRIES,
    ) -> None:
        self.cm, self.tol, self.limit, self.fast, self.max_entries = cm, tol, limit, fast, max_entries
        self.prune = prune
        self.n_built = 0  # rows computed so far (statistics)
        self.n_dropped = 0  # times the memo was dropped (rebuilt tables, or over max_entries)
        self._clear()

    def _clear(self) -> None:
        self._gen = self.cm.generation
        self._ptr: dict[int, I32] = {}  # symbol -> per state: first entry of its row in the pool, or -1
        self._len: dict[int, I32] = {}  # symbol -> per state: its row's length (OVERSIZE: none)
        self._pool_i: IntArray = np.zeros(1024, dtype=np.int64)
        self._pool_w: FloatArray = np.zeros(1024)
        self._n_pool = 0

    @property
    def n_entries(self) -> int:
        """Entries held by the memo's rows."""
        return self._n_pool

    def _tables(self, o: int) -> tuple[I32, I32]:
        """The row offsets and lengths for ``o``, as long as the state tables' capacity."""
        cap = len(self.cm.goal)  # every state id is below the tables' capacity
        ptr, ln = self._ptr.get(o), self._len.get(o)
        if ptr is None or ln is None or len(ptr) < cap:
            n_old = 0 if ptr is None else len(ptr)
            p2, l2 = np.full(cap, -1, dtype=np.int32), np.zeros(cap, dtype=np.int32)
            if ptr is not None and ln is not None:
                p2[:n_old], l2[:n_old] = ptr, ln
            self._ptr[o], self._len[o] = p2, l2
            ptr, ln = p2, l2
        return ptr, ln

    def step(self, ids: IntArray, w: FloatArray, o: int) -> tuple[IntArray, FloatArray] | None:
        """``Σ_x w_x · row(x, o)`` over the distinct states ``ids`` (sorted), summed per next state (sorted by
        id, positive weights only); None when some state of ``ids`` has no row (closure over ``limit``)."""
        if self.cm.generation != self._gen:
            self.n_dropped += 1
            self._clear()
        ptr, ln = self._tables(o)
        if self.fast:
            from parc.recognition.kernels import kernels

            k = kernels()
            if k.rows_missing(ids, ptr):
                ptr, ln = self._fill(ids, o)
            if k.rows_oversize(ids, ln):
                return None
            acc, mark = self.cm._scratch()
            out: tuple[IntArray, FloatArray] = k.emit_rows(ids, w, ptr, ln, self._pool_i, self._pool_w, acc, mark)
            return out
        if (ptr[ids] == -1).any():
            ptr, ln = self._fill(ids, o)
        lens = ln[ids].astype(np.int64)
        if (lens == OVERSIZE).any():
            return None
        total = int(lens.sum())
        pos = np.repeat(np.arange(len(ids), dtype=np.int64), lens)
        first = np.cumsum(lens) - lens
        idx = ptr[ids].astype(np.int64)[pos] + (np.arange(total, dtype=np.int64) - first[pos])
        return self.cm.aggregate(self._pool_i[idx], w[pos] * self._pool_w[idx])

    # -- building rows --------------------------------------------------------------------------
    def _fill(self, ids: IntArray, o: int) -> tuple[I32, I32]:
        """Build the rows of ``ids`` missing for ``o`` (the memo dropped first when over ``max_entries``:
        it then holds at most one step's rows past the bound)."""
        if self._n_pool > self.max_entries:
            self.n_dropped += 1
            self._clear()
        ptr, _ = self._tables(o)
        self._build(ids[ptr[ids] == -1], o)
        return self._tables(o)

    def _build(self, todo: IntArray, o: int) -> None:
        """Compute and store the rows of the states ``todo`` (distinct, none memoised) for the symbol ``o``."""
        cm = self.cm
        lens_all: list[IntArray] = []
        ri_all: list[IntArray] = []
        rw_all: list[FloatArray] = []
        if self.fast:
            from parc.recognition.kernels import kernels

            k = kernels()
            rest = todo
            while len(rest):
                acc, mark = cm._scratch()
                done, lens, ri, rw, need = k.build_rows(
                    rest, o, self.tol, cm.max_chain, self.limit, self.prune, cm.start, cm.length, cm.n_silent, cm.sym, cm.nxt,
                    cm.prob, acc, mark,
                )
                lens_all.append(lens)
                ri_all.append(ri)
                rw_all.append(rw)
                if done < len(rest):
                    cm.ensure(need)  # states the walk met, compiled now (the tables may grow)
                rest = rest[done:]
        else:
            for x in todo.tolist():
                n, ri, rw = self._row_numpy(x, o)
                lens_all.append(np.array([n], dtype=np.int64))
                ri_all.append(ri)
                rw_all.append(rw)
        lens = np.concatenate(lens_all)
        ri, rw = np.concatenate(ri_all), np.concatenate(rw_all)
        self._store(todo, o, lens, ri, rw)
        self.n_built += len(todo)

    def _store(self, todo: IntArray, o: int, lens: IntArray, ri: IntArray, rw: FloatArray) -> None:
        need = self._n_pool + len(ri)
        if need > len(self._pool_i):
            m = max(need, 2 * len(self._pool_i))
            pi, pw = np.zeros(m, dtype=np.int64), np.zeros(m)
            pi[: self._n_pool], pw[: self._n_pool] = self._pool_i[: self._n_pool], self._pool_w[: self._n_pool]
            self._pool_i, self._pool_w = pi, pw
        self._pool_i[self._n_pool : need] = ri
        self._pool_w[self._n_pool : need] = rw
        ptr, ln = self._tables(o)
        sizes = np.maximum(lens, 0)
        ptr[todo] = self._n_pool + np.cumsum(sizes) - sizes
        ln[todo] = lens
        self._n_pool = need

    def _row_numpy(self, x: int, o: int) -> tuple[int, IntArray, FloatArray]:
        """``build_rows`` for one state in numpy: the same layers, stopping rule and sums in the same order."""
        cm = self.cm
        cur_i, cur_w = np.array([x], dtype=np.int64), np.ones(1)
        occ_i, occ_w = [cur_i], [cur_w]
        n_occ = 1
        for _ in range(cm.max_chain):
            cm.ensure(cur_i)
            pos, idx = cm.gather(cur_i, silent=True)
            if len(idx) == 0:
                break
            cur_i, cur_w = cm.aggregate(cm.nxt[idx], cur_w[pos] * cm.prob[idx])
            if n_occ + len(cur_i) > self.limit:
                return OVERSIZE, np.zeros(0, dtype=np.int64), np.zeros(0)
            occ_i.append(cur_i)
            occ_w.append(cur_w)
            n_occ += len(cur_i)
            if float(cur_w.sum()) <= self.tol:
                break
        ri, rw = cm.emit_sparse(np.concatenate(occ_i), np.concatenate(occ_w), o)
        if self.prune > 0 and len(rw):  # the entries below prune times the row's mass left out
            keep = rw >= self.prune * float(rw.sum())
            ri, rw = ri[keep], rw[keep]
        return len(ri), ri, rw
