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

Thinned steps (issue 21, round 5; :meth:`EmissionRows.step_thinned`, kernel ``emit_rows_thin``): each row is
stored heaviest entry first (ties by canonical key), after a header of two entries (its mass, its finished mass,
the goal of its entries or MIXED); a thinned step keeps every entry ``v = w_x · row(x, o)[x']`` of at least
``tau`` (a share of the step's mass: a prefix of the row) and the lighter ones by systematic sampling along the
rest of the row from a point hashed from the step's seed and ``x``'s canonical key, at weight ``tau`` (the row's
running sums, summed again along it: since issue 21's ninth round they are not stored, 8 of an entry's 20 bytes;
before, a binary search per point over stored ones, the same entries): unbiased, with the goals' and the finished masses
exact (read from the headers), each goal's kept weights scaled to its mass. The order of a row does not change
:meth:`EmissionRows.step`'s sums (each successor appears once per row).
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.recognition.compiled import GROWTH, CompiledModel, FloatArray, IntArray
from parc.recognition.gc_pause import release_free_memory
from parc.recognition.state_index import RESERVE_MAX, reserved, resized

__all__ = ["DEFAULT_MAX_ENTRIES", "DEFAULT_MAX_MEMO_MB", "DEFAULT_MAX_ROW_STATES", "EmissionRows"]

I32 = npt.NDArray[np.int32]
U64 = npt.NDArray[np.uint64]

DEFAULT_MAX_ENTRIES = 8_000_000  # entries of the rows; past it the rows are dropped and rebuilt
#: the memo's bound in bytes (its pool of 20-byte entries and its per-state row tables): past it the rows are dropped
#: and rebuilt on demand (the same floats: no step changes; issue 21, round 8: docs/recognition.md, "Memory"). The
#: curve's libraries hold 70-85 MB after bench_scale's 10 scenarios (or4, and4), and a drop is costly there (rows
#: rebuilt: 32 MB made or4's step 30x slower), so the bound is the scale of the former 8 million entries
DEFAULT_MAX_MEMO_MB = 160.0
# a pool entry: its state id (int32) and its weight (float64); the running sums of a row's weights (the thinned
# step's) are summed again as it scans (issue 21, round 9: 20 bytes an entry before)
ENTRY_BYTES = 12
RESERVE_SLACK = 1 << 16  # entries reserved past the bound's (the last step's rows before the memo is dropped)
# the most states one row's closure may hold (below the filter's own limit, max(4 N, 2000)): a population holding
# a state with a wider closure walks the chains (issue 21, round 7: at 1.2M states rows of 2,500-4,000 states,
# each compiled, cost more than the walk, bounded for the whole population; no closure of the curve's libraries
# up to 234k states that has a row today is wider than 2,369 states, so their steps are unchanged)
DEFAULT_MAX_ROW_STATES = 2_500
HEADER = 2  # entries before each row in the pool: its finished mass, its mass (and its goal)
MIXED = -2  # a row's goal code: its entries are of more than one goal (goal hand-over)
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
        max_row_states: int = DEFAULT_MAX_ROW_STATES,
        max_mb: float | None = DEFAULT_MAX_MEMO_MB,
    ) -> None:
        limit = min(limit, max_row_states)  # (0 < max_row_states: the bound on one row's closure)
        self.cm, self.tol, self.limit, self.fast, self.max_entries = cm, tol, limit, fast, max_entries
        self.max_bytes = sys.maxsize if max_mb is None else int(max_mb * 2**20)  # (None: unbounded)
        self.prune = prune
        self.n_built = 0  # rows computed so far (statistics)
        self.n_dropped = 0  # times the memo was dropped (rebuilt tables, or over max_entries)
        # per state: its closure is over ``limit`` (for every symbol: the closure's walk does not read it)
        self._big = np.zeros(0, dtype=bool)
        self._clear()

    def _clear(self) -> None:
        self._gen = self.cm.generation
        self._ptr: dict[int, I32] = {}  # symbol -> per state: first entry of its row in the pool, or -1
        self._len: dict[int, I32] = {}  # symbol -> per state: its row's length (OVERSIZE: none)
        self._pool_i: I32 = np.zeros(1024, dtype=np.int32)  # (state ids, or a header's goal code)
        self._pool_w: FloatArray = np.zeros(1024)
        self._n_pool = 0

    def _grow_pool(self, need: int) -> None:
        """Room in the pool for ``need`` entries. Where the bound's entries (``max_bytes``, ``max_entries``) are
        known, the pool is reserved up to them once (:func:`~parc.recognition.state_index.reserved`: its pages
        resident only as rows are written, nothing copied or zeroed as it fills; issue 21, round 9: growing by
        1.5x zero-filled the new capacity, 33 MB resident and unused at 1.2M states); past them (one step's rows
        past the bound: the memo is dropped at the next fill) or without a bound, by :data:`GROWTH` in place."""
        cap = min(self.max_bytes // ENTRY_BYTES, self.max_entries) + RESERVE_SLACK
        n = len(self._pool_i)
        if need <= cap and n < cap and cap * ENTRY_BYTES <= RESERVE_MAX:
            m, k = cap, self._n_pool
            pools = []
            for a in (self._pool_i, self._pool_w):
                b = reserved(m, a.dtype)
                b[:k] = a[:k]
                pools.append(b)
            self._pool_i, self._pool_w = pools
            return
        # (by GROWTH, but not past the bound's entries: the pool is dropped there, not grown again)
        m = max(need, min(int(GROWTH * n), self.max_bytes // ENTRY_BYTES))
        # in place (realloc: a large block is remapped, not copied beside the old one), one array at a time; the
        # pool's arrays are the memo's own (no view of them outlives a call: the kernels only borrow them)
        self._pool_i = resized(self._pool_i, m, in_place=True)
        self._pool_w = resized(self._pool_w, m, in_place=True)

    @property
    def n_entries(self) -> int:
        """Entries held by the memo's rows."""
        return self._n_pool

    @property
    def n_bytes(self) -> int:
        """Bytes the memo holds: its pool's entries and its per-state row tables (what ``max_mb`` bounds)."""
        tables = sum(a.nbytes for d in (self._ptr, self._len) for a in d.values())
        return self._n_pool * ENTRY_BYTES + tables

    def _tables(self, o: int) -> tuple[I32, I32]:
        """The row offsets and lengths for ``o``, by compile rank (``CompiledModel.crank``: only compiled states have
        rows; a quarter of the interned states at 10^6, whose id-indexed tables held 12 MB: issue 21, round 9), at
        least as long as the compiled states (grown by :data:`GROWTH`)."""
        need = self.cm.n_compiled
        ptr, ln = self._ptr.get(o), self._len.get(o)
        if ptr is None or ln is None or len(ptr) < need:
            n_old = 0 if ptr is None else len(ptr)
            cap = max(need, int(GROWTH * n_old), 64)
            p2, l2 = np.full(cap, -1, dtype=np.int32), np.zeros(cap, dtype=np.int32)
            if ptr is not None and ln is not None:
                p2[:n_old], l2[:n_old] = ptr, ln
            self._ptr[o], self._len[o] = p2, l2
            ptr, ln = p2, l2
        return ptr, ln

    def _ranks(self, ids: IntArray) -> IntArray:
        """The compile ranks of ``ids`` (the rows' index in :meth:`_tables`). The filter's populations are
        compiled (``AdaptedFilter._set_population``); any state that is not is compiled here first."""
        cm = self.cm
        r: IntArray = cm.crank[ids]
        if len(r) and int(r.min()) < 0:
            cm.ensure(ids[r < 0])
            r = cm.crank[ids]
        return r

    def _rows_of(self, ids: IntArray, o: int) -> tuple[I32, I32, IntArray] | None:
        """The row tables of ``o`` (pointers, lengths) with a row for every state of ``ids``, built where missing
        (the memo cleared first if the tables were renumbered), and the ranks of ``ids`` that index them; None
        when some row is over the size limit."""
        if self.cm.generation != self._gen:
            self.n_dropped += 1
            self._big = np.zeros(0, dtype=bool)
            self._clear()
        big = self._big
        if len(big) and big[ids[ids < len(big)]].any():
            return None  # a state whose closure is over the limit (met with another symbol): the step walks
        ptr, ln = self._tables(o)
        if self.fast:
            from parc.recognition.kernels import kernels

            k = kernels()
            r: IntArray = self.cm.crank[ids]
            status = k.rows_status(r, ptr, ln)
            if status == 3:  # (a state not compiled: never in the filter, whose populations are compiled)
                r = self._ranks(ids)
                status = k.rows_status(r, ptr, ln)
            if status == 1:  # some row missing: built (unless some known row is over the limit), then checked
                if k.rows_oversize(r, ln):
                    return None
                ptr, ln = self._fill(ids, r, o)
                return None if k.rows_oversize(r, ln) else (ptr, ln, r)
            return None if status == 2 else (ptr, ln, r)
        r = self._ranks(ids)
        if (ln[r] == OVERSIZE).any():
            return None
        if (ptr[r] == -1).any():
            ptr, ln = self._fill(ids, r, o)
        return None if (ln[r] == OVERSIZE).any() else (ptr, ln, r)

    def step(self, ids: IntArray, w: FloatArray, o: int) -> tuple[IntArray, FloatArray] | None:
        """``Σ_x w_x · row(x, o)`` over the distinct states ``ids`` (sorted), summed per next state (sorted by
        id, positive weights only); None when some state of ``ids`` has no row (closure over ``limit``)."""
        ready = self._rows_of(ids, o)
        if ready is None:
            return None
        ptr, ln, r = ready
        if self.fast:
            from parc.recognition.kernels import kernels

            acc, mark = self.cm._scratch()
            k = kernels()
            out: tuple[IntArray, FloatArray] = k.emit_rows(r, w, ptr, ln, self._pool_i, self._pool_w, acc, mark)
            return out
        lens = ln[r].astype(np.int64)
        total = int(lens.sum())
        pos = np.repeat(np.arange(len(ids), dtype=np.int64), lens)
        first = np.cumsum(lens) - lens
        idx = ptr[r].astype(np.int64)[pos] + (np.arange(total, dtype=np.int64) - first[pos])
        return self.cm.aggregate(self._pool_i[idx].astype(np.int64), w[pos] * self._pool_w[idx])

    def step_thinned(
        self, ids: IntArray, w: FloatArray, o: int, n: int, share: float, rng: np.random.Generator
    ) -> tuple[float, FloatArray, float, IntArray, FloatArray] | bool | None:
        """The step of :meth:`step` with its light entries thinned, for a filter of ``n`` particles (see the
        module docstring, "Thinned steps"): ``(total, P(goal), P(finished), ids, w)`` with ``w`` normalised,
        the goals' and the finished masses exact; None when some state of ``ids`` has no row; False when
        the step has at most ``n`` distinct successors (nothing thinned: the caller takes the exact step).
        Draws one integer from ``rng`` (the seed of the uniforms, with the states' canonical keys)."""
        ready = self._rows_of(ids, o)
        if ready is None:
            return None
        ptr, ln, r = ready
        cm = self.cm
        if self.fast:
            from parc.recognition.kernels import kernels

            k = kernels()
            known, keys = k.known_keys(ids, cm._ck_ok, cm.ckey)
            keys = (keys if known else cm.canonical_keys(ids)).view(np.uint64)
            useed = np.uint64(rng.integers(0, 2**63 - 1))
            acc, mark = cm._scratch()
            status, total, g, fin, out_i, out_w = k.emit_rows_thin(
                r, w, keys, n, share, useed, cm.n_goals, cm.goal, ptr, ln, self._pool_i, self._pool_w,
                acc, mark,
            )  # fmt: skip
            return (float(total), g, float(fin), out_i, out_w) if status else False
        lens = ln[r].astype(np.int64)
        keys = cm.canonical_keys(ids).view(np.uint64)
        starts = ptr[r].astype(np.int64)
        return self._thinned_numpy(ids, w, keys, starts, lens, n, share, np.uint64(rng.integers(0, 2**63 - 1)))

    def _thinned_numpy(
        self, ids: IntArray, w: FloatArray, keys: U64, at: IntArray, lens: IntArray, n: int, share: float, seed: Any
    ) -> tuple[float, FloatArray, float, IntArray, FloatArray] | bool:
        """``emit_rows_thin`` in numpy: the same threshold, points, sums in the same order (``at``, ``lens``: where
        the rows of ``ids`` start in the pool and their lengths)."""
        cm = self.cm
        pi, pw = self._pool_i, self._pool_w
        starts = at
        rmass = w * pw[starts - 1]
        total = _seq_sum(rmass)
        fm = _seq_sum(w * pw[starts - 2])
        rgoal = pi[starts - 1]
        tau = share * total
        total_n = int(lens.sum())
        pos = np.repeat(np.arange(len(ids), dtype=np.int64), lens)
        first = np.cumsum(lens) - lens
        idx = starts[pos] + (np.arange(total_n, dtype=np.int64) - first[pos])
        nx = pi[idx]
        v = w[pos] * pw[idx]
        g = cm.goal[nx].astype(np.int64)
        # the goals' masses: one term per row of one goal, one per entry of the others, in order
        mixed = rgoal == MIXED
        t_key = np.concatenate((np.flatnonzero(~mixed).astype(np.float64), pos[mixed[pos]] + 0.5))
        t_g = np.concatenate((rgoal[~mixed], g[mixed[pos]]))
        t_v = np.concatenate((rmass[~mixed], v[mixed[pos]]))
        o_t = np.argsort(t_key, kind="stable")
        gm = _seq_sums_by(t_g[o_t], t_v[o_t], cm.n_goals)
        if len(np.unique(nx)) <= n:
            return False
        u = (mix64(seed ^ keys) >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
        keep_i: list[int] = []
        keep_v: list[float] = []
        for a in range(len(ids)):  # each row: its heavy prefix, then points tau apart along its light rest
            b, m = int(starts[a]), int(lens[a])
            ws = float(w[a])
            h = b
            while h < b + m and ws * pw[h] >= tau:
                keep_i.append(int(pi[h]))
                keep_v.append(ws * pw[h])
                h += 1
            if h == b + m:
                continue
            pc = np.cumsum(pw[b : b + m])  # the row's running sums (those of _row_sums)
            base = pc[h - b - 1] if h > b else 0.0
            last = ws * (pc[m - 1] - base)
            pt = u[a] * tau
            while pt < last:
                i = h + int(np.searchsorted(ws * (pc[h - b :] - base), pt, side="right"))
                keep_i.append(int(pi[i]))
                keep_v.append(tau)
                pt += tau
        nk, vk = np.array(keep_i, dtype=np.int64), np.array(keep_v)
        tg = _seq_sums_by(cm.goal[nk].astype(np.int64), vk, cm.n_goals)
        extra_i, extra_w = [], []
        for gg in range(cm.n_goals):
            if gm[gg] > 0 and tg[gg] == 0:
                cand = np.flatnonzero(g == gg)
                if len(cand):  # the heaviest (first of the heaviest, in order) of its thinned entries
                    extra_i.append(int(nx[cand[int(np.argmax(v[cand]))]]))
                    extra_w.append(gm[gg])
                    tg[gg] = gm[gg]
        out_i, out_w = cm.aggregate(
            np.concatenate((nk, np.array(extra_i, dtype=np.int64))), np.concatenate((vk, np.array(extra_w)))
        )
        fac = np.zeros(cm.n_goals)
        ok = tg > 0
        fac[ok] = gm[ok] / tg[ok]
        out_w = out_w * fac[cm.goal[out_i]] / total
        return total, gm / total, fm / total, out_i, out_w

    # -- building rows --------------------------------------------------------------------------
    def _fill(self, ids: IntArray, r: IntArray, o: int) -> tuple[I32, I32]:
        """Build the rows of ``ids`` missing for ``o`` (the memo dropped first when over ``max_entries`` or
        ``max_mb``: it then holds at most one step's rows past the bound)."""
        if self._n_pool > self.max_entries or self.n_bytes > self.max_bytes:
            self.n_dropped += 1
            self._clear()
            release_free_memory()  # (the dropped pool's pages)
        ptr, _ = self._tables(o)
        self._build(ids[ptr[r] == -1], o)
        return self._tables(o)

    def _build(self, todo: IntArray, o: int) -> None:
        """Compute and store the rows of the states ``todo`` (distinct, none memoised) for the symbol ``o``,
        in order, up to the first whose closure is over ``limit`` (the step then walks the chains: the rows
        after it are left to be built when a step needs them; issue 21, round 7: at 1.2M states nearly
        every population holds such a state, and building the other rows, each closure up to ``limit``
        states compiled, took 70 % of the time; which rows are built does not change any step)."""
        cm = self.cm
        lens_all: list[IntArray] = []
        ri_all: list[IntArray] = []
        rw_all: list[FloatArray] = []
        n_done = 0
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
                n_done += done
                if (lens == OVERSIZE).any():
                    break  # a row over the limit: the step walks (see the docstring)
                if done < len(rest):
                    cm.ensure(need)  # states the walk met, compiled now (the tables may grow)
                rest = rest[done:]
        else:
            for x in todo.tolist():
                n, ri, rw = self._row_numpy(x, o)
                lens_all.append(np.array([n], dtype=np.int64))
                ri_all.append(ri)
                rw_all.append(rw)
                n_done += 1
                if n == OVERSIZE:
                    break
        lens = np.concatenate(lens_all)
        ri, rw = np.concatenate(ri_all), np.concatenate(rw_all)
        self._store(todo[:n_done], o, lens, ri, rw)
        self.n_built += n_done

    def _store(self, todo: IntArray, o: int, lens: IntArray, ri: IntArray, rw: FloatArray) -> None:
        """Append the rows (``lens`` entries each, OVERSIZE: none) to the pool, each heaviest entry first (ties:
        by canonical key, then id), after two header entries read by the thinned step: ``pool_w[ptr - 1]`` its
        mass (the last of its running sums, :func:`_row_sums`, which the thinned step sums again), ``pool_w[ptr - 2]`` its
        finished mass, ``pool_i[ptr - 1]`` the goal of all its entries (MIXED: not one). The order of a row does
        not change :meth:`step`'s sums (each successor appears once in a row)."""
        sizes = np.maximum(lens, 0)
        need = self._n_pool + len(ri) + HEADER * len(todo)
        if need > len(self._pool_i):
            self._grow_pool(need)
        first_in = np.cumsum(sizes) - sizes  # each row's first entry in ri
        starts = self._n_pool + np.cumsum(sizes + HEADER) - sizes  # each row's first entry in the pool
        at = np.repeat(starts - first_in, sizes) + np.arange(len(ri), dtype=np.int64)
        cm = self.cm
        key = cm.canonical_keys(ri) & 0xFFFFFFFF
        order = np.lexsort((ri, key, -rw, np.repeat(np.arange(len(todo)), sizes)))
        ri, rw = ri[order], rw[order]
        if self.fast:  # each row's own running sums (the same bits when rebuilt, and in both paths)
            from parc.recognition.kernels import kernels

            run: FloatArray = kernels().row_sums(rw, first_in, sizes)
        else:
            run = _row_sums(rw, first_in, sizes)
        mass, fin = np.zeros(len(todo)), np.zeros(len(todo))
        gcode = np.zeros(len(todo), dtype=np.int64)
        full = sizes > 0
        if full.any():
            f_at = first_in[full]
            gr = cm.goal[ri]
            mass[full] = run[f_at + sizes[full] - 1]
            fin[full] = np.add.reduceat(np.where(cm.finished[ri], rw, 0.0), f_at)
            lo, hi = np.minimum.reduceat(gr, f_at), np.maximum.reduceat(gr, f_at)
            gcode[full] = np.where(lo == hi, lo, MIXED)
        self._pool_i[starts - 1], self._pool_w[starts - 1] = gcode, mass
        self._pool_i[starts - 2], self._pool_w[starts - 2] = -1, fin
        self._pool_i[at], self._pool_w[at] = ri, rw
        ptr, ln = self._tables(o)
        rk = cm.crank[todo]  # (compiled: build_rows stores no row for a state that is not)
        ptr[rk] = starts
        ln[rk] = lens
        self._n_pool = need
        over = todo[lens == OVERSIZE]
        if len(over):
            cap = len(cm.goal)  # (by state id, as the filter reads it)
            if len(self._big) < cap:
                self._big = np.concatenate((self._big, np.zeros(cap - len(self._big), dtype=bool)))
            self._big[over] = True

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


def mix64(z: U64) -> U64:
    """The splitmix64 finaliser, elementwise over uint64 (wrapping): the thinning's hash (``_mix64``)."""
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    out: U64 = z ^ (z >> np.uint64(31))
    return out


def _seq_sum(a: FloatArray) -> float:
    """The sequential sum of ``a`` in order (the kernels' ``+=``): the last of its cumulative sums."""
    return float(np.cumsum(a)[-1]) if len(a) else 0.0


def _seq_sums_by(labels: IntArray, a: FloatArray, n: int) -> FloatArray:
    """Per label in ``range(n)``: the sequential sum of ``a``'s entries of that label, in order."""
    out = np.zeros(n)
    for lab in np.unique(labels).tolist():
        out[lab] = _seq_sum(a[labels == lab])
    return out


def _row_sums(rw: FloatArray, first: IntArray, sizes: IntArray) -> FloatArray:
    """The running sums of ``rw`` within each row (``sizes`` entries from ``first``), in order."""
    out = np.empty(len(rw))
    for f, m in zip(first.tolist(), sizes.tolist(), strict=True):
        if m:
            out[f : f + m] = np.cumsum(rw[f : f + m])
    return out
