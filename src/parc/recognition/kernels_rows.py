"""The compiled kernels of the adapted filter's memoised emission rows (numba; issue 21, round 4), re-exported
by :mod:`parc.recognition.kernels_step`; used by :mod:`parc.recognition.emission_memo`."""

from __future__ import annotations

from typing import Any

import numpy as np

from parc.recognition.kernels_numba import _flush, _silent_layer, njit
from parc.recognition.numpy_sums import pairwise_sum
from parc.recognition.prefetch import prefetch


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

    Returns ``(done, lens, row ids, row w, need)``: rows for ``xs[:done]`` (``lens[done - 1] = -2``: the closure
    of ``xs[done - 1]`` has more than ``limit`` states, no row, and the call stops there); ``done < len(xs)``
    otherwise: the walk from ``xs[done]`` met the states ``need``, not compiled yet (compile them, call again
    from there)."""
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
        if big:  # no row; the rows after it are not built (the step walks: EmissionRows._build)
            lens[a] = -2
            return a + 1, lens[: a + 1], out_i[:n_out], out_w[:n_out], np.zeros(0, dtype=np.int64)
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
def rows_status(ids: Any, ptr: Any, ln: Any) -> int:
    """:func:`rows_missing` and :func:`rows_oversize` in one pass: 3 when some entry of ``ids`` is negative (the
    rank of a state not compiled: ``EmissionRows`` compiles it first), else 1 when some state of ``ids`` has no row
    yet, else 2 when some row is over the size limit, else 0."""
    npt_ = len(ptr)
    over = False
    missing = False
    for s in ids:
        if s < 0:
            return 3
        if s >= npt_ or ptr[s] == -1:
            missing = True
        else:
            over |= ln[s] == -2
    return 1 if missing else 2 if over else 0


@njit  # type: ignore[misc]
def known_keys(ids: Any, ok: Any, ckey: Any) -> tuple[bool, Any]:
    """``ckey[ids]`` where every state of ``ids`` has its canonical key already (``ok``), else ``(False, empty)``
    (then :meth:`CompiledModel.canonical_keys` computes the missing ones)."""
    out = np.empty(len(ids), dtype=np.int64)
    n_ok = min(len(ok), len(ckey))
    for i in range(len(ids)):
        s = ids[i]
        if s >= n_ok or not ok[s]:
            return False, out[:0]
        out[i] = ckey[s]
    return True, out


@njit  # type: ignore[misc]
def rows_entries(ids: Any, ln: Any) -> int:
    """The entries of the rows of ``ids`` in all (every row memoised, none oversized)."""
    n = 0
    for s in ids:
        n += ln[s]
    return n


@njit  # type: ignore[misc]
def emit_rows(ids: Any, w: Any, ptr: Any, ln: Any, pool_i: Any, pool_w: Any, acc: Any, mark: Any) -> tuple[Any, Any]:
    """``Σ_x w_x · row(x)`` over the memoised rows of the states ``ids`` (in order, each row in order),
    summed per next state, sorted by id: the adapted filter's step without walking the chains. Where the
    entries are many against the tables (``acc``), summed without marks and read back by one scan of the
    ids met (the same sums, order and output).

    Issue 21, round 10: unsigned indices (numba adds no negative-index wraparound test to them: three per entry
    before), every line of the row ``ROW_AHEAD`` places on requested early (:func:`~parc.recognition.prefetch.prefetch`), and the
    span of the ids met found after the sums by the scratch's zeros at both ends instead of a running min and max
    per entry: the same additions in the same order, the same output (an id outside that span got no entry or
    sums to zero, which the scan leaves out either way)."""
    m_ids = len(ids)
    n_ev = 0
    for k in range(np.uint64(m_ids)):
        n_ev += ln[np.uint64(ids[k])]
    if len(acc) <= 4 * n_ev:
        _rows_into(ids, w, ptr, ln, pool_i, pool_w, acc)
        na = len(acc)
        lo = 0
        while lo < na and acc[lo] == 0.0:
            acc[lo] = 0.0  # (a -0.0 reset as the scan below resets it)
            lo += 1
        hi = na - 1
        while hi >= lo and acc[hi] == 0.0:
            acc[hi] = 0.0
            hi -= 1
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
    for k in range(np.uint64(m_ids)):
        s = np.uint64(ids[k])
        ws = w[k]
        b = np.uint64(ptr[s])
        for e in range(b, b + np.uint64(ln[s])):
            t = np.uint64(pool_i[e])
            if mark[t] == 0:
                mark[t] = 1
                touched[cnt] = t
                cnt += 1
            acc[t] += ws * pool_w[e]
    return _flush(touched, cnt, acc, mark)


# how many rows ahead :func:`_rows_into` requests a row's lines (measured in the filter's warm pass on exp2 with the
# paper's noise: every line of the row 8 or 16 rows on, 19-25 % off the kernel; its first lines alone 4 on, ~0-15 %)
ROW_AHEAD = 8


@njit  # type: ignore[misc]
def _rows_into(ids: Any, w: Any, ptr: Any, ln: Any, pool_i: Any, pool_w: Any, acc: Any) -> None:
    """``acc[x'] += w_x · row(x)[x']`` over the rows of ``ids`` in order, each row in order (unsigned indices), every
    cache line of the row ``ROW_AHEAD`` places on requested meanwhile (its ids and its weights)."""
    m_ids = np.uint64(len(ids))
    ahead = np.uint64(ROW_AHEAD)
    last_i = np.uint64(max(len(pool_i) - 1, 0))
    last_w = np.uint64(max(len(pool_w) - 1, 0))
    for k in range(m_ids):
        if k + ahead < m_ids:
            s2 = np.uint64(ids[k + ahead])
            b2 = np.uint64(ptr[s2])
            e2 = b2 + np.uint64(ln[s2])
            for q in range(b2, e2, np.uint64(8)):  # (8 weights a 64-byte line)
                prefetch(pool_w, min(q, last_w))
            for q in range(b2, e2, np.uint64(16)):  # (16 ids a line)
                prefetch(pool_i, min(q, last_i))
        s = np.uint64(ids[k])
        ws = w[k]
        b = np.uint64(ptr[s])
        for e in range(b, b + np.uint64(ln[s])):
            acc[np.uint64(pool_i[e])] += ws * pool_w[e]


# -- the thinned step (issue 21, round 5): the light entries of the rows kept at random, unbiased ---------------
@njit  # type: ignore[misc]
def _mix64(z: Any) -> Any:
    """The splitmix64 finaliser of a uint64 (the thinning's hash; :func:`parc.recognition.emission_memo.mix64`)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit  # type: ignore[misc]
def _n_distinct(ids: Any, ptr: Any, ln: Any, pool_i: Any, mark: Any, stop: int) -> int:
    """The number of distinct next states in the rows of ``ids``, counted up to ``stop`` (``mark``: all 0, left so)."""
    seen = np.empty(stop, dtype=np.int64)
    n_seen = 0
    for k in range(len(ids)):
        s = ids[k]
        for e in range(ptr[s], ptr[s] + ln[s]):
            j = pool_i[e]
            if mark[j] == 0:
                mark[j] = 1
                seen[n_seen] = j
                n_seen += 1
                if n_seen == stop:
                    break
        if n_seen == stop:
            break
    for q in range(n_seen):
        mark[seen[q]] = 0
    return n_seen


@njit  # type: ignore[misc]
def emit_rows_thin(
    ids: Any,
    w: Any,
    keys: Any,
    n: int,
    share: float,
    seed: Any,
    n_goals: int,
    goal: Any,
    ptr: Any,
    ln: Any,
    pool_i: Any,
    pool_w: Any,
    acc: Any,
    mark: Any,
) -> tuple[int, float, Any, float, Any, Any]:
    """``Σ_x w_x · row(x)`` with the light entries thinned (``EmissionRows.step_thinned``; the numpy path
    computes the same). The total, per-goal and finished masses are read from the rows' headers
    (``pool_w[ptr - 1]`` the mass, ``pool_w[ptr - 2]`` the finished mass, ``pool_i[ptr - 1]`` the goal, or
    MIXED: per entry), summed in order. Each row is stored heaviest entry first: its entries
    ``v = w_x · row(x)[x']`` of at least ``tau = share · total`` (a prefix) are kept as they are; along the
    rest, points ``tau`` apart from ``u_x · tau`` (``u_x``: a hash of the step's ``seed`` and ``x``'s canonical
    key ``keys``) each keep the entry whose running sum (the row's sequential sums from its first entry, as
    ``row_sums``; the last one is the row's mass) first passes it, at weight ``tau`` (so each light entry with
    probability ``v / tau``: unbiased), found by one scan along the row, summing as it goes (issue 21, round 9:
    the running sums are no longer stored, 8 bytes an entry of the memo; the scan stops at the last point). The kept ones are summed per next state (sorted by id), each goal's
    weights scaled to its exact mass (a goal whose entries were all thinned away keeps its heaviest entry,
    the first on ties), normalised by the total.

    Returns ``(status, total, P(goal), P(finished), ids, w)``; status 0: at most ``n`` distinct successors
    (nothing else returned: the caller takes the exact step)."""
    m = len(ids)
    total = 0.0
    fm = 0.0
    n_ev = 0
    for k in range(m):
        s = ids[k]
        n_ev += ln[s]
        total += w[k] * pool_w[ptr[s] - 1]
        fm += w[k] * pool_w[ptr[s] - 2]
    tau = share * total
    gm = np.zeros(n_goals)
    tg = np.zeros(n_goals)
    cap = 4 * m + 64
    kept = np.empty(cap, dtype=np.int64)
    n_kept = 0
    scale = 1.0 / 9007199254740992.0
    for k in range(m):
        s = ids[k]
        ws = w[k]
        b = ptr[s]
        end = b + ln[s]
        rg = pool_i[b - 1]
        if rg >= 0:
            gm[rg] += ws * pool_w[b - 1]
        else:  # (a row of several goals: per entry)
            for e in range(b, end):
                gm[goal[pool_i[e]]] += ws * pool_w[e]
        h = b
        run = 0.0  # the row's running sum through h - 1
        while h < end:
            v = ws * pool_w[h]
            if v < tau:
                break
            run += pool_w[h]
            h += 1
            j = pool_i[h - 1]
            tg[goal[j]] += v
            if n_kept == cap:
                cap *= 2
                bigger = np.empty(cap, dtype=np.int64)
                bigger[:n_kept] = kept[:n_kept]
                kept = bigger
            if acc[j] == 0.0:
                kept[n_kept] = j
                n_kept += 1
            acc[j] += v
        if h == end:
            continue
        base = run
        last = ws * (pool_w[b - 1] - base)  # (the header's mass: the row's last running sum)
        pt = np.float64(_mix64(seed ^ keys[k]) >> np.uint64(11)) * scale * tau
        lo = h
        run += pool_w[h]  # the running sum through lo
        while pt < last:
            # the first entry from lo whose running sum passes pt, else the row's last (the running sums do not
            # decrease: the first where a binary search over them would stop)
            while lo < end - 1 and not ws * (run - base) > pt:
                lo += 1
                run += pool_w[lo]
            j = pool_i[lo]
            tg[goal[j]] += tau
            if n_kept == cap:
                cap *= 2
                bigger = np.empty(cap, dtype=np.int64)
                bigger[:n_kept] = kept[:n_kept]
                kept = bigger
            if acc[j] == 0.0:
                kept[n_kept] = j
                n_kept += 1
            acc[j] += tau
            lo += 1
            if lo < end:
                run += pool_w[lo]
            pt += tau
    # more than n kept (distinct: each of positive weight): more than n distinct successors; otherwise they
    # are counted over the rows (up to n + 1)
    if (n_kept <= n or not tau > 0) and _n_distinct(ids, ptr, ln, pool_i, mark, n + 1) <= n:
        for q in range(n_kept):
            acc[kept[q]] = 0.0
        return 0, total, gm, fm, kept[:0], np.zeros(0)
    if n_kept + n_goals > cap:
        bigger = np.empty(n_kept + n_goals, dtype=np.int64)
        bigger[:n_kept] = kept[:n_kept]
        kept = bigger
    for g in range(n_goals):
        if gm[g] > 0 and tg[g] == 0:  # every entry of goal g thinned away: its heaviest (first) one kept
            best_v = 0.0
            best_j = -1
            for k in range(m):
                s = ids[k]
                for e in range(ptr[s], ptr[s] + ln[s]):
                    v = w[k] * pool_w[e]
                    if goal[pool_i[e]] == g and v > best_v:
                        best_v = v
                        best_j = pool_i[e]
            if best_j >= 0:
                tg[g] = gm[g]
                if acc[best_j] == 0.0:
                    kept[n_kept] = best_j
                    n_kept += 1
                acc[best_j] += gm[g]
    for q in range(n_kept):
        mark[kept[q]] = 1
    out_i, out_w = _flush(kept, n_kept, acc, mark)
    fac = np.zeros(n_goals)
    for g in range(n_goals):
        if tg[g] > 0:
            fac[g] = gm[g] / tg[g]
    for i in range(len(out_i)):
        out_w[i] = out_w[i] * fac[goal[out_i[i]]] / total
    p_goal = np.empty(n_goals)
    for g in range(n_goals):
        p_goal[g] = gm[g] / total
    return 1, total, p_goal, fm / total, out_i, out_w


@njit  # type: ignore[misc]
def row_sums(rw: Any, first: Any, sizes: Any) -> Any:
    """The running sums of ``rw`` within each row (``sizes`` entries from ``first``), in order
    (``emission_memo._row_sums``: ``numpy.cumsum``'s sequential sums)."""
    out = np.empty(len(rw))
    for r in range(len(first)):
        f = first[r]
        run = 0.0
        for i in range(f, f + sizes[r]):
            run += rw[i]
            out[i] = run
    return out
