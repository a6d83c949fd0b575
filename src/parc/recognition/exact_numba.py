"""The exact recognizer's compiled step (numba; imported only by :func:`parc.recognition.exact_kernel.kernel`).

See :mod:`parc.recognition.exact_kernel` for what it computes and how it is checked. Every sum is taken in
the order numpy takes it, so that the numbers are the numpy path's bit for bit: :func:`numpy.bincount`'s
sequential sums, ``numpy.add.reduce``'s pairwise sum (:func:`_sum`), and ``numpy.einsum("ij,j->i")``'s
two-lane sum of products (:func:`_row_dot`, numpy's baseline SIMD loop); the loader checks the last two
against numpy on this machine before using them. Module-level functions, so that numba caches their
machine code on disk (``cache=True``) between processes.

Size: one compiled step and the helpers it inlines — the sums and dot products in numpy's order, the posterior's
pass, the closure — kept in one module so that numba caches them together (about 550 lines).
"""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

from parc.recognition.numpy_sums import pairwise_sum, pairwise_sum_in, sparse_pairwise_sum_in

njit = numba.njit(cache=True, nogil=True)


@njit  # type: ignore[misc]
def _sum(a: Any, n: int) -> float:
    """``numpy.add.reduce(a[:n])`` (a float64 vector, contiguous): the identity plus the pairwise sum."""
    return 0.0 + pairwise_sum(a, 0, n)


@njit  # type: ignore[misc]
def _sum_in(a: Any, n: int, sc: Any) -> float:
    """:func:`_sum` on the stacks of ``sc`` (:func:`_stacks`: no allocation per sum)."""
    return 0.0 + pairwise_sum_in(a, 0, n, sc[0], sc[1], sc[2])


@njit  # type: ignore[misc]
def _stacks() -> Any:
    """The pairwise sums' stacks (:func:`~parc.recognition.numpy_sums.pairwise_sum_in`), allocated once per call."""
    return (np.empty(256, dtype=np.int64), np.empty(256, dtype=np.int64), np.empty(128))


@njit  # type: ignore[misc]
def _row_dot(d: Any, i: int, x: Any, n: int) -> float:
    """Row ``i`` of ``numpy.einsum("ij,j->i", d, x)``: two lanes, blocks of 8 multiplied-and-added from the
    last pair to the first, the lanes added at the end (numpy's ``contig_contig_outstride0_two`` loop)."""
    a0 = 0.0
    a1 = 0.0
    j = 0
    c = n
    while c >= 8:
        t0 = d[i, j + 6] * x[j + 6] + a0
        t1 = d[i, j + 7] * x[j + 7] + a1
        t0 = d[i, j + 4] * x[j + 4] + t0
        t1 = d[i, j + 5] * x[j + 5] + t1
        t0 = d[i, j + 2] * x[j + 2] + t0
        t1 = d[i, j + 3] * x[j + 3] + t1
        a0 = d[i, j] * x[j] + t0
        a1 = d[i, j + 1] * x[j + 1] + t1
        j += 8
        c -= 8
    while c > 0:
        a0 = d[i, j] * x[j] + a0
        if c >= 2:
            a1 = d[i, j + 1] * x[j + 1] + a1
        j += 2
        c -= 2
    return 0.0 + (a0 + a1)


@njit  # type: ignore[misc]
def _row_dot_sparse(pstart: Any, pc: Any, pv: Any, r: int, x: Any) -> float:
    """:func:`_row_dot` over the row's nonzero entries only, listed per lane in the order that loop adds them
    (:class:`~parc.recognition.exact_kernel.ExactTables`): a skipped entry adds an exact 0 to a non-negative
    partial sum, so the result is the same bits at the cost of the nonzeros."""
    a0 = 0.0
    for e in range(pstart[2 * r], pstart[2 * r + 1]):
        a0 = pv[e] * x[pc[e]] + a0
    a1 = 0.0
    for e in range(pstart[2 * r + 1], pstart[2 * r + 2]):
        a1 = pv[e] * x[pc[e]] + a1
    return 0.0 + (a0 + a1)


@njit  # type: ignore[misc]
def sum_of(a: Any) -> float:
    """:func:`_sum` of a whole vector (the loader's check)."""
    return _sum(a, len(a))


@njit  # type: ignore[misc]
def einsum_rows(d: Any, x: Any) -> Any:
    """``numpy.einsum("ij,j->i", d, x)`` row by row with :func:`_row_dot` (the loader's check)."""
    out = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        out[i] = _row_dot(d, i, x, d.shape[1])
    return out


@njit  # type: ignore[misc]
def top_k(mass: Any, lo: int, t: int, total: float, k: int, idx: Any, val: Any) -> None:
    """``top_pairs``: the ``k`` largest of ``mass[lo:lo + t]`` (ties to the lower index: the stable argsort of
    the negated masses), positive ones only, divided by ``total``, into ``idx`` and ``val``; -1 where there are
    fewer (shared with the pruned step, :mod:`parc.recognition.pruned_numba`)."""
    for r in range(k):
        idx[r] = -1
        val[r] = 0.0
    if total <= 0:
        return
    for r in range(k):
        best = -1
        for i in range(t):
            taken = False
            for q in range(r):
                if idx[q] == i:
                    taken = True
            if taken:
                continue
            if best < 0 or mass[lo + i] > mass[lo + best]:
                best = i
        if best < 0 or not mass[lo + best] > 0:
            return
        idx[r] = best
        val[r] = mass[lo + best] / total


@njit  # type: ignore[misc]
def _heaviest(b: Any, ek: int, top_ids: Any, top_w: Any) -> int:
    """The ``ek`` heaviest positive entries of ``b`` into ``top_ids``/``top_w`` (heaviest first, ties to the lower
    index; -1 past them), and how many positive entries weigh at least the last one kept: more than ``ek`` means
    a tie at the edge, where ``numpy.argpartition`` (``make_belief``'s choice) may keep another of the tied states."""
    filled = 0
    for r in range(ek):
        top_ids[r] = -1
        top_w[r] = 0.0
    for i in range(len(b)):
        w = b[i]
        if not w > 0:
            continue
        if filled == ek:
            if w <= top_w[ek - 1]:  # (a later index loses a tie)
                continue
        else:
            filled += 1
        q = filled - 1
        while q > 0 and top_w[q - 1] < w:
            top_ids[q] = top_ids[q - 1]
            top_w[q] = top_w[q - 1]
            q -= 1
        top_ids[q] = i
        top_w[q] = w
    if filled < ek:
        return filled
    last = top_w[ek - 1]
    count = 0
    for i in range(len(b)):
        count += b[i] >= last
    return count


@njit  # type: ignore[misc]
def _posterior(
    w: Any, z: float, fresh: bool, b: Any, occ: Any, goal: Any, finished: Any, gacc: Any, cw: Any, fw: Any, ek: int,
    top_ids: Any, top_w: Any,
) -> tuple[int, int, int]:  # fmt: skip
    """With ``fresh``, the posterior ``b = w / z`` (and ``occ``, its closure's start) written and ``w`` cleared; then, in the same pass
    over ``b``: its non-zero masses into ``cw`` and those of finished states into ``fw`` (in state order: what
    ``make_belief`` sums), the goal masses ``gacc`` (each goal's added in state order, as ``numpy.bincount``; the
    current goal's sum kept in a register while consecutive states share it, the same additions) and, with
    ``ek > 0``, :func:`_heaviest`'s states and count (the count of the states tied with the last one kept is
    followed as the list changes: the same number as counting them afterwards). Returns the support, the finished
    states' count and ``_heaviest``'s."""
    for q in range(len(gacc)):
        gacc[q] = 0.0
    for r in range(ek):
        top_ids[r] = -1
        top_w[r] = 0.0
    m = 0
    f = 0
    filled = 0
    ties = 0
    last = -np.inf  # top_w[ek - 1] once the list is full
    cur = -1  # the goal whose sum is ``acc`` (not yet stored)
    acc = 0.0
    for i in range(np.uint64(len(b))):  # (unsigned indices: no wraparound test per access)
        if fresh:
            x = w[i] / z
            w[i] = 0.0  # (read once: cleared for the next observation's emission in this pass)
            b[i] = x
            occ[i] = x
        else:
            x = b[i]
        if x != 0:
            cw[np.uint64(m)] = x
            m += 1
            g = int(goal[i])
            if g != cur:
                if cur >= 0:
                    gacc[cur] = acc
                cur = g
                acc = gacc[g]
            acc += x
            if finished[i]:
                fw[np.uint64(f)] = x
                f += 1
            if ek > 0 and x > 0 and not x < last:
                if filled == ek:
                    if x == last:  # a tie with the last kept: a later index loses it
                        ties += 1
                        continue
                    evicted = last
                else:
                    filled += 1
                    evicted = -1.0
                q = filled - 1
                while q > 0 and top_w[q - 1] < x:
                    top_ids[q] = top_ids[q - 1]
                    top_w[q] = top_w[q - 1]
                    q -= 1
                top_ids[q] = i
                top_w[q] = x
                if filled == ek:
                    new_last = top_w[ek - 1]
                    if new_last == evicted:
                        ties += 1  # the evicted state ties with the new last one
                    elif new_last != last:
                        ties = 0  # (every tie counted so far weighed the old last, now lighter)
                    last = new_last
    if cur >= 0:
        gacc[cur] = acc
    return m, f, (filled if filled < ek else ek + ties)


@njit  # type: ignore[misc]
def _rows_dot4(d: Any, r0: int, r1: int, r2: int, r3: int, x: Any, n: int, out: Any) -> None:
    """:func:`_row_dot` of rows ``r0`` to ``r3`` at once: the same additions in the same order for each row,
    the four rows' chains interleaved (one chain of additions alone waits on its adder's latency); unsigned
    column offsets (no negative-index wraparound)."""
    a0 = a1 = b0 = b1 = c0 = c1 = e0 = e1 = 0.0
    da, db, dc, de = d[r0], d[r1], d[r2], d[r3]
    j = np.uint64(0)
    u1, u8 = np.uint64(1), np.uint64(8)
    c = n
    while c >= 8:
        for q in (6, 4, 2, 0):
            p0 = j + np.uint64(q)
            p1 = p0 + u1
            x0 = x[p0]
            x1 = x[p1]
            a0 = da[p0] * x0 + a0
            a1 = da[p1] * x1 + a1
            b0 = db[p0] * x0 + b0
            b1 = db[p1] * x1 + b1
            c0 = dc[p0] * x0 + c0
            c1 = dc[p1] * x1 + c1
            e0 = de[p0] * x0 + e0
            e1 = de[p1] * x1 + e1
        j += u8
        c -= 8
    while c > 0:
        x0 = x[j]
        a0 = da[j] * x0 + a0
        b0 = db[j] * x0 + b0
        c0 = dc[j] * x0 + c0
        e0 = de[j] * x0 + e0
        if c >= 2:
            x1 = x[j + u1]
            a1 = da[j + u1] * x1 + a1
            b1 = db[j + u1] * x1 + b1
            c1 = dc[j + u1] * x1 + c1
            e1 = de[j + u1] * x1 + e1
        j += np.uint64(2)
        c -= 2
    out[r0] = 0.0 + (a0 + a1)
    out[r1] = 0.0 + (b0 + b1)
    out[r2] = 0.0 + (c0 + c1)
    out[r3] = 0.0 + (e0 + e1)


@njit  # type: ignore[misc]
def _rows_dot4c(dc: Any, dv: Any, r0: int, r1: int, r2: int, r3: int, x: Any, n: int, out: Any) -> None:
    """:func:`_rows_dot4` over the prediction matrix stored as codes (``dv[dc[i, j]]`` is its entry: the same
    numbers, a quarter of the bytes, which a large library streams from memory every observation)."""
    a0 = a1 = b0 = b1 = c0 = c1 = e0 = e1 = 0.0
    da, db, dd, de = dc[r0], dc[r1], dc[r2], dc[r3]
    j = np.uint64(0)
    u1, u8 = np.uint64(1), np.uint64(8)
    c = n
    while c >= 8:
        for q in (6, 4, 2, 0):
            p0 = j + np.uint64(q)
            p1 = p0 + u1
            x0 = x[p0]
            x1 = x[p1]
            a0 = dv[da[p0]] * x0 + a0
            a1 = dv[da[p1]] * x1 + a1
            b0 = dv[db[p0]] * x0 + b0
            b1 = dv[db[p1]] * x1 + b1
            c0 = dv[dd[p0]] * x0 + c0
            c1 = dv[dd[p1]] * x1 + c1
            e0 = dv[de[p0]] * x0 + e0
            e1 = dv[de[p1]] * x1 + e1
        j += u8
        c -= 8
    while c > 0:
        x0 = x[j]
        a0 = dv[da[j]] * x0 + a0
        b0 = dv[db[j]] * x0 + b0
        c0 = dv[dd[j]] * x0 + c0
        e0 = dv[de[j]] * x0 + e0
        if c >= 2:
            x1 = x[j + u1]
            a1 = dv[da[j + u1]] * x1 + a1
            b1 = dv[db[j + u1]] * x1 + b1
            c1 = dv[dd[j + u1]] * x1 + c1
            e1 = dv[de[j + u1]] * x1 + e1
        j += np.uint64(2)
        c -= 2
    out[r0] = 0.0 + (a0 + a1)
    out[r1] = 0.0 + (b0 + b1)
    out[r2] = 0.0 + (c0 + c1)
    out[r3] = 0.0 + (e0 + e1)


@njit  # type: ignore[misc]
def _row_dotc(dc: Any, dv: Any, i: int, x: Any, n: int) -> float:
    """:func:`_row_dot` over the coded matrix (:func:`_rows_dot4c`)."""
    a0 = 0.0
    a1 = 0.0
    row = dc[i]
    j = 0
    c = n
    while c >= 8:
        t0 = dv[row[j + 6]] * x[j + 6] + a0
        t1 = dv[row[j + 7]] * x[j + 7] + a1
        t0 = dv[row[j + 4]] * x[j + 4] + t0
        t1 = dv[row[j + 5]] * x[j + 5] + t1
        t0 = dv[row[j + 2]] * x[j + 2] + t0
        t1 = dv[row[j + 3]] * x[j + 3] + t1
        a0 = dv[row[j]] * x[j] + t0
        a1 = dv[row[j + 1]] * x[j + 1] + t1
        j += 8
        c -= 8
    while c > 0:
        a0 = dv[row[j]] * x[j] + a0
        if c >= 2:
            a1 = dv[row[j + 1]] * x[j + 1] + a1
        j += 2
        c -= 2
    return 0.0 + (a0 + a1)


@njit  # type: ignore[misc]
def coded_rows(dc: Any, dv: Any, x: Any) -> Any:
    """Every row of ``numpy.einsum("ij,j->i", dv[dc], x)`` as :func:`run_block` computes them over a coded
    prediction matrix (the loader's check and the tests')."""
    rows, n = dc.shape
    out = np.empty(rows)
    r = 0
    while r + 4 <= rows:
        _rows_dot4c(dc, dv, r, r + 1, r + 2, r + 3, x, n, out)
        r += 4
    while r < rows:
        out[r] = _row_dotc(dc, dv, r, x, n)
        r += 1
    return out


@njit  # type: ignore[misc]
def dense_rows(d: Any, x: Any) -> Any:
    """Every row of ``numpy.einsum("ij,j->i", d, x)`` as :func:`run_block` computes them (four at a time with
    :func:`_rows_dot4`, the rest with :func:`_row_dot`; the loader's check and the tests')."""
    rows, n = d.shape
    out = np.empty(rows)
    r = 0
    while r + 4 <= rows:
        _rows_dot4(d, r, r + 1, r + 2, r + 3, x, n, out)
        r += 4
    while r < rows:
        out[r] = _row_dot(d, r, x, n)
        r += 1
    return out


@njit  # type: ignore[misc]
def _push(words: Any, lo: int, hi: int, row: int, src: Any, dst: Any, wval: Any, cb: Any, vmask: Any, ish: Any) -> None:
    """``dst[col] += value * src[row]`` for the packed entries ``words[lo:hi]`` in their order
    (:func:`~parc.recognition.exact_kernel.pack_words`: the column in the low ``cb`` bits, the value's code in
    ``wval`` under ``vmask`` above them, the row's increment from ``row`` in the bits from ``ish``; a filler adds
    an exact 0): one load an entry for its three fields."""
    cmask = (np.uint64(1) << cb) - np.uint64(1)
    r = np.uint64(row)
    for e in range(np.uint64(lo), np.uint64(hi)):
        p = np.uint64(words[e])
        r += p >> ish
        dst[p & cmask] += wval[(p >> cb) & vmask] * src[r]


@njit  # type: ignore[misc]
def _mass_into(a: Any, occ: Any, n: int, idx: Any, p0: int, p1: int, t_lo: Any, t_n: Any, vals: Any) -> float:
    """:func:`~parc.recognition.numpy_sums.sparse_pairwise_sum_in` of the layer ``a`` (zero outside the leaves
    ``idx[p0:p1]``), which also adds each of those leaves to ``occ`` in the pass that sums it (``occ + 0.0`` where
    ``a`` is zero changes no bit; whole leaves, in order: a loop the compiler vectorises, not a gather per state)."""
    return sparse_pairwise_sum_in(a, n, idx, p0, p1, t_lo, t_n, vals, occ)  # type: ignore[no-any-return]


@njit  # type: ignore[misc]
def _clear_leaves(a: Any, n: int, idx: Any, p0: int, p1: int, t_lo: Any, t_n: Any) -> None:
    """Zero the leaves ``idx[p0:p1]`` of :func:`_mass_into`'s tree in ``a`` (whole leaves: a vectorised loop)."""
    if p0 >= p1:
        return
    if n <= 128:
        a[:n] = 0.0
        return
    nt = 1
    t_lo[0], t_n[0] = 0, n
    p = p0
    while nt > 0:
        nt -= 1
        a_lo, a_n = t_lo[nt], t_n[nt]
        if p >= p1 or idx[p] >= a_lo + a_n:
            continue
        if a_n <= 128:
            for i in range(np.uint64(a_lo), np.uint64(a_lo + a_n)):
                a[i] = 0.0
            while p < p1 and idx[p] < a_lo + a_n:
                p += 1
        else:
            n2 = a_n // 2
            n2 -= n2 % 8
            t_lo[nt], t_n[nt] = a_lo + n2, a_n - n2  # (the right half after the left, on top)
            t_lo[nt + 1], t_n[nt + 1] = a_lo, n2
            nt += 2


@njit  # type: ignore[misc]
def _closure(
    b: Any, occ: Any, sa: Any, sb: Any, srow: Any, scol: Any, svals: Any, lay_start: Any, lent_start: Any,
    lrow: Any, lcol: Any, lval: Any, leaf_start: Any, leaf_idx: Any, bound: float, max_chain: int, n: int, sc: Any,
    words: Any, wstart: Any, wrow0: Any, w0: int, wval: Any, cb: Any, vmask: Any, ish: Any, packed: bool,
) -> None:  # fmt: skip
    """``occ += Σ_k S^k b`` (``k >= 1``), the chain cut as the numpy path cuts it (:meth:`SparseModel.closure`):
    the same products and sums, bit for bit, at the cost of each layer's support. Layer 1 moves the whole
    belief (every silent entry, in order); layer ``j`` is non-zero only on ``L_j`` (every state ``j`` silent moves
    can reach, :func:`~parc.recognition.exact_kernel.silent_layers`, whose lists only build the tables: the closure
    reads their count, ``len(lay_start) - 1``; past the last listed layer, the last; ``leaf_idx[leaf_start[j - 1]:
    leaf_start[j]]``: the leaves of the pairwise sum that hold them), so layer ``j + 1`` pushes only the entries of the rows of ``L_j``
    (``lrow``/``lcol``/``lval[lent_start[j - 1]:lent_start[j]]``: the silent matrix's entries from those rows, in
    its order, so every state receives its additions in the order the flat pass adds them; an absent row would
    add exact zeros), and its mass, its addition to ``occ`` (in the pass that sums it: :func:`_mass_into`) and its
    clearing (:func:`_clear_leaves`) run over the leaves of the pairwise sum that hold ``L_j``'s states, whole
    leaves at a time. ``sa`` and ``sb`` are zero on entry and left zero. With ``packed`` the silent matrix and the layers' entries come as the packed words
    of segments ``w0`` and ``w0 + 1 + q`` (:func:`_push`: the same products in the same order), else as rows,
    columns and floats."""
    if max_chain <= 0:
        return
    n_lay = len(lay_start) - 1
    nxt = sa
    if packed:
        _push(words, wstart[w0], wstart[w0 + 1], wrow0[w0], b, nxt, wval, cb, vmask, ish)
    else:
        for e in range(np.uint64(len(srow))):  # (unsigned indices: no wraparound test per access)
            nxt[scol[e]] += svals[e] * b[srow[e]]
    other = sb
    q = 0
    for j in range(1, max_chain + 1):
        q = min(j, n_lay) - 1
        mass = 0.0 + _mass_into(nxt, occ, n, leaf_idx, leaf_start[q], leaf_start[q + 1], sc[0], sc[1], sc[2])
        if mass <= 0 or mass <= bound or j == max_chain:
            break
        if packed:  # the next layer from this one's rows
            g = w0 + 1 + q
            _push(words, wstart[g], wstart[g + 1], wrow0[g], nxt, other, wval, cb, vmask, ish)
        else:
            for e in range(np.uint64(lent_start[q]), np.uint64(lent_start[q + 1])):
                other[lcol[e]] += lval[e] * nxt[lrow[e]]
        _clear_leaves(nxt, n, leaf_idx, leaf_start[q], leaf_start[q + 1], sc[0], sc[1])  # (added to occ by _mass_into)
        nxt, other = other, nxt
    _clear_leaves(nxt, n, leaf_idx, leaf_start[q], leaf_start[q + 1], sc[0], sc[1])


# The layout of run_block's packed arguments (mirrored by parc.recognition.exact_kernel.ExactTables): ``offs`` holds
# the bounds of the segments of ``utab`` (uint32: erow, ecol, srow, scol, lrow, lcol, goal, finished, words, pc,
# prow), of ``vtab`` (float64: evals, svals, lval, pv, dval, wval) and of ``jtab`` (int64: estart, lay_start,
# lent_start, leaf_start, leaf_idx, pstart, wstart, wrow0), then the scalars sparse (every prediction row over its
# nonzeros), t, k, ek, n_goals, coded (the prediction matrix given as the codes ``dcode`` of the values ``dval``, not
# as the floats ``dense``), packed (the emission and silent entries as the words of segments ``wstart``: one per
# symbol, the silent matrix, one per layer; their values ``wval``; empty erow ... lval), cb and vb (the words' column
# and code bits), n_dense (the prediction rows ``prow[:n_dense]`` summed four at a time over every state, padded
# with the zero row past the last; ``prow[n_dense:]`` over their nonzeros: ``pstart``, ``pc``, ``pv``); a row of
# ``fout`` (float64) holds one observation's z, finished mass, end mass, belief total, goal masses, then the k next
# actions' and symbols' masses and the ek explanations' weights; a row of ``iout`` (int64) its status, support
# size, top_n, then the next actions' and symbols' indices and the explanations' states.
_U0 = 0
_V0 = 12
_J0 = 19
_S0 = 28


@njit  # type: ignore[misc]
def run_block(obs: Any, b: Any, occ: Any, utab: Any, vtab: Any, jtab: Any, offs: Any, dense: Any, dcode: Any,
              tol: float, max_chain: int, fout: Any, iout: Any, work: Any) -> None:  # fmt: skip
    """The exact filter over the observations ``obs`` (symbol ids; -1: not a terminal), updating the belief
    ``b`` and its silent closure ``occ`` in place, and the numbers of every posterior into the rows of ``fout``
    and ``iout`` (see :meth:`parc.recognition.exact.ExactRecognizer.observe_many`). Status: 0 a Bayes step, 1
    unexplained (the emission's mass is 0 or not finite: the belief is kept), 2 unknown symbol (skipped).
    The tables come packed in a few arrays (the layout above), so that a call of one observation does not
    pay the dispatch of some forty arguments.

    ``work``: a (5, n) scratch array, zero on entry and left zero (its first row, the emission's sums, is cleared
    by the pass that reads it: one pass over the states fewer). With ``ek > 0``, the explanations' states too (:func:`_heaviest`): the
    ``ek`` heaviest, how many states weigh at least the last of them (``top_n``), the belief's total
    (``make_belief``'s divisor)."""
    erow, ecol = utab[offs[_U0] : offs[_U0 + 1]], utab[offs[_U0 + 1] : offs[_U0 + 2]]
    srow, scol = utab[offs[_U0 + 2] : offs[_U0 + 3]], utab[offs[_U0 + 3] : offs[_U0 + 4]]
    lrow, lcol = utab[offs[_U0 + 4] : offs[_U0 + 5]], utab[offs[_U0 + 5] : offs[_U0 + 6]]
    goal, finished = utab[offs[_U0 + 6] : offs[_U0 + 7]], utab[offs[_U0 + 7] : offs[_U0 + 8]]
    words = utab[offs[_U0 + 8] : offs[_U0 + 9]]
    pc, prow = utab[offs[_U0 + 9] : offs[_U0 + 10]], utab[offs[_U0 + 10] : offs[_U0 + 11]]
    evals, svals = vtab[offs[_V0] : offs[_V0 + 1]], vtab[offs[_V0 + 1] : offs[_V0 + 2]]
    lval, pv = vtab[offs[_V0 + 2] : offs[_V0 + 3]], vtab[offs[_V0 + 3] : offs[_V0 + 4]]
    dval, wval = vtab[offs[_V0 + 4] : offs[_V0 + 5]], vtab[offs[_V0 + 5] : offs[_V0 + 6]]
    estart, lay_start = jtab[offs[_J0] : offs[_J0 + 1]], jtab[offs[_J0 + 1] : offs[_J0 + 2]]
    lent_start, leaf_start = jtab[offs[_J0 + 2] : offs[_J0 + 3]], jtab[offs[_J0 + 3] : offs[_J0 + 4]]
    leaf_idx, pstart = jtab[offs[_J0 + 4] : offs[_J0 + 5]], jtab[offs[_J0 + 5] : offs[_J0 + 6]]
    wstart, wrow0 = jtab[offs[_J0 + 6] : offs[_J0 + 7]], jtab[offs[_J0 + 7] : offs[_J0 + 8]]
    sparse = offs[_S0] != 0
    t, k, ek, n_goals = offs[_S0 + 1], offs[_S0 + 2], offs[_S0 + 3], offs[_S0 + 4]
    coded = offs[_S0 + 5] != 0
    packed = offs[_S0 + 6] != 0
    cb, vb = np.uint64(offs[_S0 + 7]), np.uint64(offs[_S0 + 8])
    vmask = (np.uint64(1) << vb) - np.uint64(1)
    ish = cb + vb
    n_dense = 0 if sparse else offs[_S0 + 9]
    kk, ekk = max(k, 1), max(ek, 1)
    f_act = 4 + n_goals
    f_sym = f_act + kk
    f_top = f_sym + kk
    i_act, i_sym, i_top = 3, 3 + kk, 3 + 2 * kk
    n = len(b)
    w = work[0]
    sa = work[1]
    sb = work[2]
    cw = work[3]
    fw = work[4]
    n_pred = 2 * t + 1
    pred = np.empty(n_pred + 1)  # (the last: the zero row's, which pads the dense rows to a multiple of four)
    gacc = np.empty(n_goals)
    sc = _stacks()
    has_silent = (wstart[t + 1] > wstart[t]) if packed else len(scol) > 0
    for s in range(len(obs)):
        fr = fout[s]
        ir = iout[s]
        o = obs[s]
        if o < 0:
            ir[0] = 2
            continue
        if packed:  # (w is zero here: see work)
            _push(words, wstart[o], wstart[o + 1], wrow0[o], occ, w, wval, cb, vmask, ish)
        else:
            for e in range(np.uint64(estart[o]), np.uint64(estart[o + 1])):
                w[ecol[e]] += evals[e] * occ[erow[e]]
        z = _sum_in(w, n, sc)
        fr[0] = z
        # the posterior's numbers (make_belief's) taken in the pass that writes it: support, goal masses, finished
        # mass, the heaviest states
        if not (z > 0 and np.isfinite(z)):
            ir[0] = 1
            m, f, top_n = _posterior(
                w, z, False, b, occ, goal, finished, gacc, cw, fw, ek, ir[i_top : i_top + ekk], fr[f_top : f_top + ekk]
            )
            w[:] = 0.0
        else:
            ir[0] = 0
            m, f, top_n = _posterior(
                w, z, True, b, occ, goal, finished, gacc, cw, fw, ek, ir[i_top : i_top + ekk], fr[f_top : f_top + ekk]
            )
            if has_silent:
                bound = tol * _sum_in(b, n, sc)
                _closure(
                    b, occ, sa, sb, srow, scol, svals, lay_start, lent_start, lrow, lcol, lval, leaf_start, leaf_idx,
                    bound, max_chain, n, sc, words, wstart, wrow0, t, wval, cb, vmask, ish, packed,
                )  # fmt: skip
        total = _sum_in(cw, m, sc)
        ir[1] = m
        fr[3] = total
        if ek > 0:
            ir[2] = top_n
        for q in range(n_goals):
            fr[4 + q] = gacc[q] / total
        fr[1] = _sum_in(fw, f, sc) / total
        # the prediction: the dense rows four at a time over every state, the sparse ones over their nonzeros
        g = 0
        while g < n_dense:
            r0, r1, r2, r3 = prow[g], prow[g + 1], prow[g + 2], prow[g + 3]
            if coded:
                _rows_dot4c(dcode, dval, r0, r1, r2, r3, occ, n, pred)
            else:
                _rows_dot4(dense, r0, r1, r2, r3, occ, n, pred)
            g += 4
        if sparse:
            for r in range(n_pred):
                pred[r] = _row_dot_sparse(pstart, pc, pv, r, occ)
        else:
            for g in range(n_dense, len(prow)):
                r = prow[g]
                pred[r] = _row_dot_sparse(pstart, pc, pv, r, occ)
        sym_total = _sum(pred, t)
        pred_total = sym_total + pred[2 * t]
        fr[2] = pred[2 * t] / pred_total if pred_total > 0 else 0.0
        act_total = _sum(pred[t:], t)
        top_k(pred, t, t, act_total, k, ir[i_act : i_act + kk], fr[f_act : f_act + kk])
        top_k(pred, 0, t, sym_total, k, ir[i_sym : i_sym + kk], fr[f_sym : f_sym + kk])


@njit  # type: ignore[misc]
def sparse_rows(pstart: Any, pc: Any, pv: Any, x: Any) -> Any:
    """Every row of :func:`_row_dot_sparse` (the tests compare it with ``numpy.einsum``)."""
    rows = (len(pstart) - 1) // 2
    out = np.empty(rows)
    for r in range(rows):
        out[r] = _row_dot_sparse(pstart, pc, pv, r, x)
    return out
