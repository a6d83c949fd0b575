"""The compiled kernels of the adapted filter's memoised emission rows (numba; issue 21, round 4), re-exported
by :mod:`parc.recognition.kernels_step`; used by :mod:`parc.recognition.emission_memo`."""

from __future__ import annotations

from typing import Any

import numpy as np

from parc.recognition.kernels_numba import _flush, _silent_layer, njit
from parc.recognition.numpy_sums import pairwise_sum


# -- the emission rows through the closure, memoised per (state, symbol) (issue 21, round 4) ----------------
@njit  # type: ignore[misc]
def build_rows(
    xs: Any,
    o: int,
    tol: float,
    max_chain: int,
    limit: int,
    prune: float,
    start: Any,
    length: Any,
    n_silent: Any,
    sym: Any,
    nxt: Any,
    prob: Any,
    acc: Any,
    mark: Any,
) -> tuple[int, Any, Any, Any, Any]:
    """Each state ``x`` of ``xs``: its closure under the silent moves (layers from ``x`` with mass 1, each
    flushed in id order, until a layer's mass is at most ``tol`` (numpy's pairwise sum), ``max_chain``
    layers, or more than ``limit`` states), then the events emitting ``o`` of every layer entry in order,
    summed per next state: the row ``P(silent chain, then emit o to x' | x)``, sorted by ``x'``.

    With ``prune`` > 0, only the entries of a row at least ``prune`` times its mass (numpy's pairwise sum)
    are kept (in id order).

    Returns ``(done, lens, row ids, row w, need)``: rows for ``xs[:done]`` (``lens[i] = -2``: the closure of
    ``xs[i]`` has more than ``limit`` states, no row); ``done < len(xs)``: the walk from ``xs[done]`` met the
    states ``need``, not compiled yet (compile them, call again from there)."""
    n = len(xs)
    lens = np.empty(n, dtype=np.int64)
    cap = 64 * n + 64
    out_i = np.empty(cap, dtype=np.int64)
    out_w = np.empty(cap)
    n_out = 0
    ocap = 256
    occ_i = np.empty(ocap, dtype=np.int64)
    occ_w = np.empty(ocap)
    for a in range(n):
        x = xs[a]
        if length[x] < 0:
            return a, lens[:a], out_i[:n_out], out_w[:n_out], xs[a : a + 1].copy()
        occ_i[0] = x
        occ_w[0] = 1.0
        n_occ = 1
        cur_lo, cur_hi = 0, 1
        big = False
        for _ in range(max_chain):
            n_ev = 0
            for k in range(cur_lo, cur_hi):
                s = occ_i[k]
                if length[s] < 0:
                    need = np.empty(cur_hi - cur_lo, dtype=np.int64)
                    nn = 0
                    for q in range(cur_lo, cur_hi):
                        if length[occ_i[q]] < 0:
                            need[nn] = occ_i[q]
                            nn += 1
                    return a, lens[:a], out_i[:n_out], out_w[:n_out], need[:nn]
                n_ev += n_silent[s]
            if n_ev == 0:
                break
            li, lw = _silent_layer(
                occ_i[cur_lo:cur_hi], occ_w[cur_lo:cur_hi], n_ev, start, n_silent, nxt, prob, acc, mark
            )
            if n_occ + len(li) > limit:
                big = True
                break
            if n_occ + len(li) > ocap:
                ocap = 2 * (n_occ + len(li))
                bi = np.empty(ocap, dtype=np.int64)
                bw = np.empty(ocap)
                bi[:n_occ] = occ_i[:n_occ]
                bw[:n_occ] = occ_w[:n_occ]
                occ_i, occ_w = bi, bw
            occ_i[n_occ : n_occ + len(li)] = li
            occ_w[n_occ : n_occ + len(li)] = lw
            cur_lo, cur_hi = n_occ, n_occ + len(li)
            n_occ += len(li)
            if 0.0 + pairwise_sum(lw, 0, len(lw)) <= tol:
                break
        if big:
            lens[a] = -2
            continue
        n_ev = 0
        nn = 0
        for k in range(n_occ):
            if length[occ_i[k]] < 0:
                nn += 1
            else:
                n_ev += length[occ_i[k]]
        if nn:  # the last layer holds states not compiled yet
            need = np.empty(nn, dtype=np.int64)
            nn = 0
            for k in range(n_occ):
                if length[occ_i[k]] < 0:
                    need[nn] = occ_i[k]
                    nn += 1
            return a, lens[:a], out_i[:n_out], out_w[:n_out], need
        touched = np.empty(n_ev, dtype=np.int64)
        cnt = 0
        for k in range(n_occ):
            s = occ_i[k]
            ws = occ_w[k]
            b = start[s]
            e_hi = b + length[s]
            lo, hi = b, e_hi  # the events of s emitting o: one range of its segment (sorted by symbol)
            while lo < hi:
                m = (lo + hi) // 2
                if sym[m] < o:
                    lo = m + 1
                else:
                    hi = m
            for ev in range(lo, e_hi):
                if sym[ev] != o:
                    break
                j = nxt[ev]
                if mark[j] == 0:
                    mark[j] = 1
                    touched[cnt] = j
                    cnt += 1
                acc[j] += ws * prob[ev]
        ri, rw = _flush(touched, cnt, acc, mark)
        if prune > 0 and len(rw):
            floor = prune * (0.0 + pairwise_sum(rw, 0, len(rw)))
            m = 0
            for q in range(len(rw)):
                if rw[q] >= floor:
                    ri[m] = ri[q]
                    rw[m] = rw[q]
                    m += 1
            ri, rw = ri[:m], rw[:m]
        if n_out + len(ri) > cap:
            cap = 2 * (n_out + len(ri))
            bi = np.empty(cap, dtype=np.int64)
            bw = np.empty(cap)
            bi[:n_out] = out_i[:n_out]
            bw[:n_out] = out_w[:n_out]
            out_i, out_w = bi, bw
        out_i[n_out : n_out + len(ri)] = ri
        out_w[n_out : n_out + len(ri)] = rw
        n_out += len(ri)
        lens[a] = len(ri)
    return n, lens, out_i[:n_out], out_w[:n_out], np.zeros(0, dtype=np.int64)


@njit  # type: ignore[misc]
def rows_missing(ids: Any, ptr: Any) -> int:
    """How many of ``ids`` have no memoised row (``ptr`` -1, or ids past its end)."""
    n = 0
    npt_ = len(ptr)
    for s in ids:
        n += s >= npt_ or ptr[s] == -1
    return n


@njit  # type: ignore[misc]
def rows_oversize(ids: Any, ln: Any) -> int:
    """How many states of ``ids`` have a closure too large for a row (``ln`` -2)."""
    n = 0
    for s in ids:
        n += ln[s] == -2
    return n


@njit  # type: ignore[misc]
def emit_rows(ids: Any, w: Any, ptr: Any, ln: Any, pool_i: Any, pool_w: Any, acc: Any, mark: Any) -> tuple[Any, Any]:
    """``Σ_x w_x · row(x)`` over the memoised rows of the states ``ids`` (in order, each row in order),
    summed per next state, sorted by id: the adapted filter's step without walking the chains. Where the
    entries are many against the tables (``acc``), summed without marks and read back by one scan of the
    ids met (the same sums, order and output)."""
    n_ev = 0
    for k in range(len(ids)):
        n_ev += ln[ids[k]]
    if len(acc) <= 4 * n_ev:
        lo, hi = len(acc), -1
        for k in range(len(ids)):
            s = ids[k]
            ws = w[k]
            b = ptr[s]
            for e in range(b, b + ln[s]):
                j = pool_i[e]
                lo = min(lo, j)
                hi = max(hi, j)
                acc[j] += ws * pool_w[e]
        size = max(min(n_ev, hi - lo + 1), 0)
        out_i = np.empty(size, dtype=np.int64)
        out_w = np.empty(size)
        m = 0
        for j in range(lo, hi + 1):  # branch-free: every id written, the count moves on at positive sums
            v = acc[j]
            if m < size:
                out_i[m] = j
                out_w[m] = v
            m += v > 0
            acc[j] = 0.0
        return out_i[:m], out_w[:m]
    touched = np.empty(n_ev, dtype=np.int64)
    cnt = 0
    for k in range(len(ids)):
        s = ids[k]
        ws = w[k]
        b = ptr[s]
        for e in range(b, b + ln[s]):
            j = pool_i[e]
            if mark[j] == 0:
                mark[j] = 1
                touched[cnt] = j
                cnt += 1
            acc[j] += ws * pool_w[e]
    return _flush(touched, cnt, acc, mark)
