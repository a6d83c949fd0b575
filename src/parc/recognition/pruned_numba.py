"""The pruned exact step compiled (numba; imported only by :func:`parc.recognition.pruned.kernel`).

One Bayes step of :class:`~parc.recognition.pruned.PrunedRecognizer` over the eagerly compiled tables, in
row-compressed form (one row of entries per state: :class:`~parc.recognition.pruned.PrunedTables`), so that
its cost follows the belief's support, not the library: the emission of ``o`` from the states of the
occupancy, the states below the threshold dropped, the silent closure from the states kept (its chain
states below the threshold dropped too, the prediction's sums by profile taken in the same loop over the
rows), the belief's numbers. Row loops index with unsigned integers: numba tests every signed index for
wraparound (22 instructions per entry in the emission's loop with signed indices, 11 without). Per-state scratch
(a sum per state id, a bit per state in a bitset) is left zeroed after every call. Every sum runs in the order of the
support, which is a function of the observations alone: the same stream gives the same bits.
"""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

from parc.recognition.exact_numba import top_k
from parc.recognition.step_kernels import sample_walk

njit = numba.njit(cache=True, nogil=True)

# slots of the integer state vector ``st`` and of the float outputs ``out``
NB, NOCC, WORK = 0, 1, 2
Z, DROPPED, PENDING, FIN, PEND, TOTAL, ADDED = 0, 1, 2, 3, 4, 5, 6


#: de Bruijn's table: the index of the lowest set bit ``low`` of a word is ``_DEBRUIJN[(low * _K) >> 58 & 63]``
_K = 0x03F79D71B4CB0A89
_DEBRUIJN = np.array(
    [0, 1, 48, 2, 57, 49, 28, 3, 61, 58, 50, 42, 38, 29, 17, 4, 62, 55, 59, 36, 53, 51, 43, 22, 45, 39, 33, 30,
     24, 18, 12, 5, 63, 47, 56, 27, 60, 41, 37, 16, 54, 35, 52, 21, 44, 32, 23, 11, 46, 26, 40, 15, 34, 20, 31,
     10, 25, 14, 19, 9, 13, 8, 7, 6],
    dtype=np.int64,
)  # fmt: skip


@njit  # type: ignore[misc]
def _extract(bits: Any, lst: Any, m: int) -> int:
    """Append the set bits' indices to ``lst[m:]`` in increasing order, clearing ``bits``; the new length. The
    states a step reaches are collected so, in state order (the tables' rows then read in order), at the cost
    of one word per 64 states plus one per state: no sort, no scan of every state."""
    for wi in range(len(bits)):
        w = bits[wi]
        if w != 0:
            bits[wi] = 0
            base = wi << 6
            while w != 0:
                low = w & -w
                lst[np.uint64(m)] = base + _DEBRUIJN[np.uint64(((low * _K) >> 58) & 63)]
                m += 1
                w ^= low
    return m


@njit  # type: ignore[misc]
def set_bits(bits: Any, ids: Any) -> None:
    """The loader's and the tests' check of :func:`_extract`: set the bits of ``ids``."""
    for c in ids:
        bits[c >> 6] |= 1 << (c & 63)


@njit  # type: ignore[misc]
def extract(bits: Any, out: Any) -> int:
    """:func:`_extract` from the start of ``out`` (the tests' check)."""
    return _extract(bits, out, 0)


@njit  # type: ignore[misc]
def emit_prune(
    o: int, theta: float, u: float, eptr: Any, ed: Any, st: Any, b_ids: Any, b_w: Any, occ_ids: Any,
    occ_w: Any, acc: Any, bits: Any, lst: Any, out: Any,
) -> int:  # fmt: skip
    """The emission of ``o`` from the occupancy, normalised, the states below ``theta`` dropped (the heaviest
    kept if none is above it), the rest renormalised into ``(b_ids, b_w)``, in state order. ``u`` in [0, 1): the
    unbiased cut instead (:func:`parc.recognition.step_kernels.split_systematic`: of the states below ``theta``,
    those where the running sum ``u + Σ w / theta`` passes an integer are kept at mass ``theta``; the mass they add
    in ``out[ADDED]``); ``u < 0``: the plain cut. Returns 0, or 1 when the emission's mass is 0 or not finite (then
    the belief is left as it was)."""
    nocc = st[NOCC]
    work = 0
    one, six, low = np.uint64(1), np.uint64(6), np.uint64(63)
    uo = np.uint64(o)
    for j in range(np.uint64(nocc)):  # (counted apart: a counter in the loop below slows it down)
        r = np.uint64(occ_ids[j])
        work += eptr[uo, r + one] - eptr[uo, r]
    for j in range(np.uint64(nocc)):
        x = occ_w[j]
        r = np.uint64(occ_ids[j])
        for e in range(np.uint64(eptr[uo, r]), np.uint64(eptr[uo, r + one])):
            # (column, value) pairs side by side: one cache line per row, not two; unsigned indices: no
            # wraparound test per access
            c = np.uint64(np.int64(ed[e + e]))
            acc[c] += ed[e + e + one] * x
            bits[c >> six] |= np.int64(1) << np.int64(c & low)
    m = _extract(bits, lst, 0)
    st[WORK] += work + nocc + m + len(bits)
    z = 0.0
    for j in range(np.uint64(m)):
        z += acc[np.uint64(lst[j])]
    out[Z] = z
    if not (z > 0 and np.isfinite(z)):
        for j in range(m):
            acc[lst[j]] = 0.0
        return 1
    nb = 0
    dropped = 0.0
    added = 0.0
    best = -1
    best_w = -1.0
    cut = theta * z
    n_plain = m
    if u >= 0:  # the unbiased cut: its own loop, the plain one below kept free of its branch
        nb, dropped, added = _cut_sampled(lst, m, acc, z, theta, u, b_ids, b_w)
        n_plain = 0
    for j in range(np.uint64(n_plain)):
        c = lst[j]
        v = acc[np.uint64(c)]
        acc[np.uint64(c)] = 0.0
        if v > best_w:
            best, best_w = c, v
        keep = v >= cut  # branch-free: kept or dropped at random
        b_ids[np.uint64(nb)] = c
        b_w[np.uint64(nb)] = v / z
        nb += keep
        dropped += (v / z) * (1 - keep)
    if nb == 0:
        b_ids[0] = best
        b_w[0] = best_w / z
        nb = 1
        dropped -= best_w / z
    if dropped > 0 or added > 0:
        kept = 0.0
        for j in range(np.uint64(nb)):
            kept += b_w[j]
        for j in range(np.uint64(nb)):
            b_w[j] = b_w[j] / kept
    out[DROPPED] = min(dropped, 1.0 - 1e-300) if dropped > 0 else 0.0
    out[ADDED] = added
    st[NB] = nb
    return 0


@njit  # type: ignore[misc]
def _cut_sampled(
    lst: Any, m: int, acc: Any, z: float, theta: float, u: float, b_ids: Any, b_w: Any
) -> tuple[int, float, float]:
    """:func:`emit_prune`'s unbiased cut: the states of ``lst[:m]`` (their sums in ``acc``, zeroed here) normalised
    by ``z`` into ``(b_ids, b_w)``, those below ``theta`` kept at ``theta`` where the running sum ``u + Σ w / theta``
    passes an integer (:func:`parc.recognition.step_kernels.sample_walk`), the others dropped; returns the
    number kept, the mass dropped and the mass the survivors add (at least one state is kept: the light states'
    walk passes ``1 / theta > 1`` integers where no state is heavy)."""
    nb = 0
    lost = 0.0
    gain = 0.0
    walk = u
    for j in range(np.uint64(m)):
        c = lst[j]
        x = acc[np.uint64(c)] / z
        acc[np.uint64(c)] = 0.0
        b_ids[np.uint64(nb)] = c
        if x >= theta:
            b_w[np.uint64(nb)] = x
            nb += 1
            continue
        walk, won = sample_walk(walk, x, theta)
        if won:
            b_w[np.uint64(nb)] = theta
            gain += theta - x
            nb += 1
        else:
            lost += x
    return nb, lost, gain


@njit  # type: ignore[misc]
def close(
    theta: float, tol: float, max_chain: int, cptr: Any, cd: Any, st: Any, b_ids: Any,
    b_w: Any, occ_ids: Any, occ_w: Any, acc: Any, bits: Any, lay: Any, lbits: Any, cur_ids: Any, cur_w: Any,
    lst: Any, kacc: Any, out: Any,
) -> None:  # fmt: skip
    """The occupancy ``Σ_k S^k b`` over the support (the exact recognizer's layers and stopping rule), in state
    order; with ``theta > 0`` the chain states of a layer lighter than it are dropped, their mass in
    ``out[PENDING]``. The prediction is linear in the occupancy, so its sums by profile (``kacc``) are taken
    layer by layer from the rows the closure reads anyway: a row's prediction entries are columns ``n + q``
    past the states (``n = len(acc)``), summed into ``lay`` with the silent moves in one loop, and taken out
    of each layer (they come last in state order)."""
    n = len(acc)
    n_q = len(kacc)
    one, six, low = np.uint64(1), np.uint64(6), np.uint64(63)
    for q in range(n_q):
        kacc[q] = 0.0
    nb = st[NB]
    total = 0.0
    for j in range(np.uint64(nb)):
        u = np.uint64(b_ids[j])
        acc[u] += b_w[j]
        bits[u >> six] |= np.int64(1) << np.int64(u & low)
        cur_ids[j] = u
        cur_w[j] = b_w[j]
        total += b_w[j]
    ncur = nb
    bound = tol * total
    pending = 0.0
    work = nb
    for it in range(max_chain + 1):
        for j in range(np.uint64(ncur)):  # (counted apart)
            s = np.uint64(cur_ids[j])
            work += cptr[s + one] - cptr[s]
        for j in range(np.uint64(ncur)):
            x = cur_w[j]
            r = np.uint64(cur_ids[j])
            for e in range(np.uint64(cptr[r]), np.uint64(cptr[r + one])):  # (unsigned: see emit_prune)
                u = np.uint64(np.int64(cd[e + e]))
                lay[u] += cd[e + e + one] * x
                lbits[u >> six] |= np.int64(1) << np.int64(u & low)
        nl = _extract(lbits, lst, 0)
        work += ncur + nl + len(lbits)
        while nl > 0 and lst[nl - 1] >= n:  # the prediction's sums (last in state order)
            nl -= 1
            c = lst[nl]
            kacc[c - n] += lay[c]
            lay[c] = 0.0
        if it == max_chain:  # the last layer's prediction only: its moves are not taken
            for j in range(nl):
                lay[lst[j]] = 0.0
            break
        if nl == 0:
            break
        ncur = 0
        mass = 0.0
        for j in range(np.uint64(nl)):
            c = lst[j]
            v = lay[np.uint64(c)]
            lay[np.uint64(c)] = 0.0
            keep = v >= theta  # (theta 0: every state kept)
            cur_ids[np.uint64(ncur)] = c
            cur_w[np.uint64(ncur)] = v
            ncur += keep
            mass += v * keep
            pending += v * (1 - keep)
        if mass <= 0:
            break
        for j in range(np.uint64(ncur)):
            u = np.uint64(cur_ids[j])
            acc[u] += cur_w[j]
            bits[u >> six] |= np.int64(1) << np.int64(u & low)
        if mass <= bound:  # the last layer: its prediction, its moves not taken
            for j in range(np.uint64(ncur)):
                x = cur_w[j]
                s = np.uint64(cur_ids[j])
                for e in range(np.uint64(cptr[s]), np.uint64(cptr[s + one])):
                    c = int(cd[e + e])
                    if c >= n:
                        kacc[c - n] += cd[e + e + one] * x
            break
    nocc = _extract(bits, occ_ids, 0)
    for j in range(np.uint64(nocc)):
        u = np.uint64(occ_ids[j])
        occ_w[j] = acc[u]
        acc[u] = 0.0
    st[NOCC] = nocc
    st[WORK] += work + nocc + len(bits)
    out[PENDING] = pending


@njit  # type: ignore[misc]
def summarise(
    pp: Any, kacc: Any, goal: Any, finished: Any, t: int, k: int, ek: int, st: Any, b_ids: Any,
    b_w: Any, occ_ids: Any, occ_w: Any, out: Any, g_out: Any, pred: Any, act_idx: Any, act_val: Any,
    sym_idx: Any, sym_val: Any, top_j: Any, lanes: Any,
) -> None:  # fmt: skip
    """The belief's numbers: P(goal), P(finished), the prediction (next symbols, actions, the end: the
    occupancy's sums by profile ``kacc``, from :func:`close`, times the profiles' rows ``pp``), its top ``k``
    actions and symbols, and the positions in ``b`` of the ``ek`` heaviest states (heaviest first, ties to the
    lower state id: the exact recognizer's explanations). ``lanes``: scratch of ``4 * goals`` (or more): four
    interleaved partial sums, so that adding to a few slots is not one chain."""
    nb = st[NB]
    total = 0.0
    fin = 0.0
    n_goals = len(g_out)
    r_n = 2 * t + 1
    for q in range(4 * n_goals):
        lanes[q] = 0.0
    for j in range(np.uint64(nb)):  # (unsigned indices: see emit_prune)
        w = b_w[j]
        total += w
        u = np.uint64(b_ids[j])
        lanes[np.uint64((j & np.uint64(3)) * np.uint64(n_goals) + np.uint64(goal[u]))] += w
        fin += w * finished[u]
    for q in range(n_goals):
        g_out[q] = ((lanes[q] + lanes[n_goals + q]) + (lanes[2 * n_goals + q] + lanes[3 * n_goals + q])) / total
    out[TOTAL] = total
    out[FIN] = fin / total
    n_q = len(pp)
    for r in range(r_n):
        pred[r] = 0.0
    for q in range(np.uint64(n_q)):
        x = kacc[q]
        if x != 0:
            for r in range(np.uint64(r_n)):
                pred[r] += x * pp[q, r]
    sym_total = 0.0
    for r in range(t):
        sym_total += pred[r]
    act_total = 0.0
    for r in range(t, 2 * t):
        act_total += pred[r]
    pred_total = sym_total + pred[2 * t]
    out[PEND] = pred[2 * t] / pred_total if pred_total > 0 else 0.0
    top_k(pred, t, t, act_total, k, act_idx, act_val)
    top_k(pred, 0, t, sym_total, k, sym_idx, sym_val)
    for r in range(ek):
        top_j[r] = -1
    if ek <= 0:
        return
    filled = 0
    for j in range(np.uint64(nb)):
        w = b_w[j]
        if filled == ek:
            last = np.uint64(top_j[ek - 1])
            if w < b_w[last] or (w == b_w[last] and b_ids[j] > b_ids[last]):
                continue
        else:
            filled += 1
        q = filled - 1  # insert j in the sorted list (heaviest first, ties to the lower state id)
        while q > 0:
            p = top_j[q - 1]
            if b_w[p] > w or (b_w[p] == w and b_ids[p] < b_ids[j]):
                break
            top_j[q] = p
            q -= 1
        top_j[q] = j

