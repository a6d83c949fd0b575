"""The compiled kernels themselves (numba; imported only by :func:`parc.recognition.kernels.kernels`).

See :mod:`parc.recognition.kernels` for what they compute and how they are checked. Module-level
functions, so that numba caches their machine code on disk (``cache=True``) between processes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

# (re-exported: the optimal resampling's threshold lives in its own module, with the decorator)
from parc.recognition.kernels_threshold import _threshold as _threshold
from parc.recognition.kernels_threshold import _threshold_fast as _threshold_fast
from parc.recognition.kernels_threshold import njit as njit


@njit  # type: ignore[misc]
def _radix_order(keys: Any, bits: int) -> Any:
    """The stable permutation sorting the int64 ``keys`` (non-negative, below ``2**bits``): LSD radix
    sort, 11 bits a pass (a comparison sort costs several times more at a few thousand keys)."""
    m = len(keys)
    order = np.arange(m)
    tmp = np.empty(m, dtype=np.int64)
    cnt = np.empty(2049, dtype=np.int64)
    shift = 0
    um, one = np.uint64(m), np.uint64(1)
    while shift < bits:  # (unsigned indices: no wraparound test per access; the keys are non-negative)
        cnt[:] = 0
        for i in range(um):
            cnt[np.uint64((keys[i] >> shift) & 2047) + one] += 1
        for b in range(2048):
            cnt[b + 1] += cnt[b]
        for i in range(um):
            j = order[i]
            d = np.uint64((keys[np.uint64(j)] >> shift) & 2047)
            tmp[np.uint64(cnt[d])] = j
            cnt[d] += 1
        order, tmp = tmp, order
        shift += 11
    return order


@njit  # type: ignore[misc]
def _sorted_ids(touched: Any, cnt: int, mark: Any) -> Any:
    """``touched[:cnt]`` (distinct state ids, marked in ``mark``) in increasing order: a scan of the
    marks when they are few against the ids met, a radix sort otherwise."""
    hi = 0
    for k in range(cnt):
        if touched[k] > hi:
            hi = touched[k]
    if hi < 16 * cnt:
        out = np.empty(hi + 2, dtype=np.int64)
        m = 0
        for j in range(hi + 1):  # branch-free: every id written, the count moves on at the marked ones
            out[m] = j
            m += mark[j] != 0
        return out[:m]
    bits = 8
    while (hi >> bits) > 0:
        bits += 8
    t = touched[:cnt]
    return t[_radix_order(t, bits)]


@njit  # type: ignore[misc]
def _flush(touched: Any, cnt: int, acc: Any, mark: Any) -> tuple[Any, Any]:
    """The states marked in ``touched[:cnt]``, sorted, with their positive sums; scratch reset to 0."""
    t = _sorted_ids(touched, cnt, mark)
    out_i = np.empty(cnt, dtype=np.int64)
    out_w = np.empty(cnt, dtype=np.float64)
    m = 0
    for j in t:  # branch-free, as above
        v = acc[j]
        out_i[m] = j
        out_w[m] = v
        m += v > 0
        acc[j] = 0.0
        mark[j] = 0
    return out_i[:m], out_w[:m]


@njit  # type: ignore[misc]
def _silent_layer(
    ids: Any, w: Any, n_ev: int, start: Any, n_silent: Any, nxt: Any, prob: Any, acc: Any, mark: Any
) -> tuple[Any, Any]:  # fmt: skip
    """The states one silent move from the masses ``(ids, w)`` (``n_ev`` silent events in all: the first
    ``n_silent`` of each state's segment), each sum ``Σ w · p`` in event order, summed by :func:`_flush`."""
    touched = np.empty(n_ev, dtype=np.int64)
    cnt = 0
    for k in range(len(ids)):
        s = ids[k]
        ws = w[k]
        b = start[s]
        for e in range(b, b + n_silent[s]):
            j = nxt[e]
            if mark[j] == 0:
                mark[j] = 1
                touched[cnt] = j
                cnt += 1
            acc[j] += ws * prob[e]
    return _flush(touched, cnt, acc, mark)


@njit  # type: ignore[misc]
def closure(
    ids: Any,
    w: Any,
    tol: float,
    max_states: int,
    max_chain: int,
    start: Any,
    length: Any,
    n_silent: Any,
    nxt: Any,
    prob: Any,
    acc: Any,
    mark: Any,
) -> tuple[int, Any, Any, Any, Any]:
    """:meth:`CompiledModel.closure_bounded`: returns (status, occ ids, occ w, residual ids, residual w);
    status 1: a layer to expand holds states not compiled yet, returned as "occ ids" (compile them, call
    again)."""
    total = 0.0
    for x in w:
        total += x
    cap = 4 * len(ids) + 1024
    buf_i = np.empty(cap, dtype=np.int64)
    buf_w = np.empty(cap, dtype=np.float64)
    buf_i[: len(ids)] = ids
    buf_w[: len(ids)] = w
    nbuf = len(ids)
    size = len(ids)
    cur_i = ids
    cur_w = w
    n_layers = 1
    empty_i = np.zeros(0, dtype=np.int64)
    empty_w = np.zeros(0, dtype=np.float64)
    res_i = empty_i
    res_w = empty_w
    for _ in range(max_chain):
        n_ev = 0
        for s in cur_i:
            if length[s] < 0:  # compile this layer first
                return 1, cur_i, empty_w, empty_i, empty_w
            n_ev += n_silent[s]
        if n_ev == 0:
            break
        cur_i, cur_w = _silent_layer(cur_i, cur_w, n_ev, start, n_silent, nxt, prob, acc, mark)
        layer = 0.0
        for x in cur_w:
            layer += x
        if layer <= tol * total:
            break
        if size + len(cur_i) > max_states:
            res_i, res_w = cur_i, cur_w
            break
        size += len(cur_i)
        if nbuf + len(cur_i) > cap:
            cap = 2 * (nbuf + len(cur_i))
            bi = np.empty(cap, dtype=np.int64)
            bw = np.empty(cap, dtype=np.float64)
            bi[:nbuf] = buf_i[:nbuf]
            bw[:nbuf] = buf_w[:nbuf]
            buf_i, buf_w = bi, bw
        buf_i[nbuf : nbuf + len(cur_i)] = cur_i
        buf_w[nbuf : nbuf + len(cur_i)] = cur_w
        nbuf += len(cur_i)
        n_layers += 1
    if n_layers == 1:
        return 0, ids, w, res_i, res_w
    touched = np.empty(nbuf, dtype=np.int64)
    cnt = 0
    for k in range(nbuf):
        j = buf_i[k]
        if mark[j] == 0:
            mark[j] = 1
            touched[cnt] = j
            cnt += 1
        acc[j] += buf_w[k]
    occ_i, occ_w = _flush(touched, cnt, acc, mark)
    return 0, occ_i, occ_w, res_i, res_w


@njit  # type: ignore[misc]
def emit(
    ids: Any, w: Any, o: int, start: Any, length: Any, sym: Any, nxt: Any, prob: Any, acc: Any, mark: Any
) -> tuple[Any, Any]:
    """:meth:`CompiledModel.emit_sparse` over compiled states: the events of each state emitting ``o``
    (one range of its segment, sorted by symbol), summed per next state."""
    lo = np.empty(len(ids), dtype=np.int64)
    hi = np.empty(len(ids), dtype=np.int64)
    n_ev = 0
    for k in range(len(ids)):
        s = ids[k]
        b = start[s]
        e = b + length[s]
        a, z = b, e  # first event with sym >= o
        while a < z:
            m = (a + z) // 2
            if sym[m] < o:
                a = m + 1
            else:
                z = m
        lo[k] = a
        z = e
        while a < z:  # first event with sym > o
            m = (a + z) // 2
            if sym[m] <= o:
                a = m + 1
            else:
                z = m
        hi[k] = a
        n_ev += hi[k] - lo[k]
    touched = np.empty(n_ev, dtype=np.int64)
    cnt = 0
    for k in range(len(ids)):
        ws = w[k]
        for ev in range(lo[k], hi[k]):
            j = nxt[ev]
            if mark[j] == 0:
                mark[j] = 1
                touched[cnt] = j
                cnt += 1
            acc[j] += ws * prob[ev]
    return _flush(touched, cnt, acc, mark)


@njit  # type: ignore[misc]
def sort_by_goal(ids: Any, goals: Any, ckeys: Any, n_goals: int) -> Any:
    """The permutation sorting ``ids`` (ascending) by (goal, canonical key, id): ``numpy.lexsort``'s.

    One radix sort by (goal, the key's 32 high bits), then the runs of equal such pairs (about one
    in 10^6 pairs of states) sorted by (the whole key, id) by insertion."""
    m = len(ids)
    comp = np.empty(m, dtype=np.int64)
    for i in range(m):
        hi32 = ((ckeys[i] >> 32) & 0xFFFFFFFF) ^ 0x80000000  # signed order of the high half
        comp[i] = (goals[i] << 32) | hi32
    gb = 1
    while (n_goals >> gb) > 0:
        gb += 1
    order = _radix_order(comp, 32 + gb)
    i = 0
    while i < m:  # runs of equal (goal, high bits): by (whole key, id); the order is stable by id
        j = i + 1
        while j < m and comp[order[j]] == comp[order[i]]:
            j += 1
        if j - i > 1:
            for a in range(i + 1, j):
                x = order[a]
                b = a - 1
                while b >= i and ckeys[order[b]] > ckeys[x]:
                    order[b + 1] = order[b]
                    b -= 1
                order[b + 1] = x
        i = j
    return order


@njit  # type: ignore[misc]
def allocate(mass: Any, count: Any, n: int) -> Any:
    """:func:`parc.recognition.resampling.allocate_slots` (the same rule, compiled)."""
    g_n = len(mass)
    cap = np.zeros(g_n, dtype=np.int64)
    slots = np.zeros(g_n, dtype=np.int64)
    n_live = 0
    for g in range(g_n):
        if mass[g] > 0:
            cap[g] = count[g]
            slots[g] = 1
            n_live += 1
    left = max(n, n_live) - n_live
    ideal = np.zeros(g_n)
    while left > 0:
        tot = 0.0
        any_room = False
        for g in range(g_n):
            if slots[g] < cap[g]:
                tot += mass[g]
                any_room = True
        if not any_room:
            break
        added = 0
        for g in range(g_n):
            room = slots[g] < cap[g]
            ideal[g] = (mass[g] / tot * left) if room else 0.0
            a = min(int(np.floor(ideal[g])), cap[g] - slots[g]) if room else 0
            slots[g] += a
            added += a
        if added == 0:  # the largest remainders get one each
            best, bv = 0, -1.0
            for g in range(g_n):
                v = ideal[g] if slots[g] < cap[g] else -1.0
                if v > bv:
                    best, bv = g, v
            slots[best] += 1
            added = 1
        left -= added
    return slots


@njit  # type: ignore[misc]
def goal_shares(w: Any, goals: Any, n: int, n_goals: int) -> tuple[Any, Any, Any]:
    """Per goal (``goals`` sorted): mass, number of entries and expected number kept by the global
    scheme ``Σ min(1, w/c)``."""
    _, mass, count, expected = goal_shares_c(w, goals, n, n_goals)
    return mass, count, expected


@njit  # type: ignore[misc]
def goal_shares_c(w: Any, goals: Any, n: int, n_goals: int) -> tuple[float, Any, Any, Any]:
    """:func:`goal_shares` with the global threshold ``c`` first (the per-goal thresholds' start in
    :func:`optimal_by_goal_from`)."""
    c = _threshold_fast(w, 0, len(w), n, 1.0 / n)
    mass = np.zeros(n_goals)
    count = np.zeros(n_goals, dtype=np.int64)
    expected = np.zeros(n_goals)
    for i in range(np.uint64(len(w))):  # (unsigned indices: no wraparound test per access)
        g = np.uint64(goals[i])
        x = w[i]
        mass[g] += x
        count[g] += 1
        expected[g] += min(1.0, x / c)
    return c, mass, count, expected


@njit  # type: ignore[misc]
def optimal_by_goal(w: Any, goals: Any, mass: Any, slots: Any, uniforms: Any) -> tuple[Any, Any]:
    """:func:`parc.recognition.resampling.optimal` with strata ``goals`` (sorted), given the slots per
    goal and one uniform per goal that draws (in goal order; a goal draws when it has mass, slots and
    more entries than slots)."""
    return optimal_by_goal_from(w, goals, mass, slots, uniforms, 0.0)


@njit  # type: ignore[misc]
def optimal_by_goal_from(w: Any, goals: Any, mass: Any, slots: Any, uniforms: Any, c_all: float) -> tuple[Any, Any]:
    """:func:`optimal_by_goal`, each goal's threshold searched from ``c_all / mass`` (``c_all``: the global
    threshold of :func:`goal_shares_c`, close to each goal's; 0: from ``1 / slots``), the same bits."""
    # (unsigned indices where they are positions: numba adds no negative-index wraparound test to them; issue 21,
    # round 10: the same operations in the same order)
    m = len(w)
    idx = np.empty(m, dtype=np.int64)
    out = np.empty(m, dtype=np.float64)
    n_out = 0
    u_at = 0
    lo = 0
    sub = np.empty(m, dtype=np.float64)
    while lo < m:
        g = goals[np.uint64(lo)]
        hi = lo
        while hi < m and goals[np.uint64(hi)] == g:
            hi += 1
        ns = slots[g]
        mg = mass[g]
        ulo, uhi = np.uint64(lo), np.uint64(hi)
        if ns > 0 and mg > 0:
            cnt = hi - lo
            for i in range(ulo, uhi):
                sub[i] = w[i] / mg
            first = n_out
            if cnt <= ns:  # every entry kept, unchanged (no renormalisation)
                for i in range(ulo, uhi):
                    idx[np.uint64(n_out)] = i
                    out[np.uint64(n_out)] = sub[i] * mg
                    n_out += 1
            else:
                c = _threshold_fast(sub, lo, hi, ns, c_all / mg if c_all > 0 else 1.0 / ns)
                k = 0
                for i in range(ulo, uhi):
                    if sub[i] >= c:
                        idx[np.uint64(n_out)] = i
                        out[np.uint64(n_out)] = sub[i]
                        n_out += 1
                        k += 1
                u = uniforms[u_at]
                u_at += 1
                n_pts = ns - k
                if n_pts > 0 and cnt > k:
                    # systematic points (j + u) c over the light entries' cumulative mass, each light
                    # entry hit at most once (searchsorted "right", clipped to the last light entry)
                    cs = 0.0
                    last_pick = -1
                    last_light = -1
                    p = 0
                    pt = (p + u) * c
                    for i in range(lo, hi):
                        x = sub[np.uint64(i)]
                        if x >= c:
                            continue
                        last_light = i
                        cs += x
                        while p < n_pts and cs > pt:
                            if i != last_pick:
                                idx[np.uint64(n_out)] = i
                                out[np.uint64(n_out)] = c
                                n_out += 1
                                last_pick = i
                            p += 1
                            pt = (p + u) * c
                    if p < n_pts and last_light != last_pick:
                        idx[np.uint64(n_out)] = last_light
                        out[np.uint64(n_out)] = c
                        n_out += 1
                tot = 0.0
                for i in range(np.uint64(first), np.uint64(n_out)):
                    tot += out[i]
                for i in range(np.uint64(first), np.uint64(n_out)):
                    out[i] = out[i] / tot * mg
        lo = hi
    tot = 0.0
    for i in range(np.uint64(n_out)):
        tot += out[i]
    for i in range(np.uint64(n_out)):
        out[i] /= tot
    return idx[:n_out], out[:n_out]


@njit  # type: ignore[misc]
def aggregate(ids: Any, w: Any, acc: Any, mark: Any) -> tuple[Any, Any]:
    """:meth:`CompiledModel.aggregate`: sorted unique ids, weights summed in order, positive only."""
    touched = np.empty(len(ids), dtype=np.int64)
    cnt = 0
    for k in range(len(ids)):
        j = ids[k]
        if mark[j] == 0:
            mark[j] = 1
            touched[cnt] = j
            cnt += 1
        acc[j] += w[k]
    return _flush(touched, cnt, acc, mark)


@njit  # type: ignore[misc]
def predict(ids: Any, w: Any, rows: Any) -> Any:
    """``w @ rows[ids]`` (:meth:`CompiledModel.predict` with per-state rows), without the gather's copy
    and without a (threaded) BLAS call, which stalls on a loaded machine. Every id is a row of ``rows`` (never
    negative: unsigned indices, which numba gives no wraparound test)."""
    nc = rows.shape[1]
    out = np.zeros(nc)
    unc = np.uint64(nc)
    for k in range(np.uint64(len(ids))):
        r = np.uint64(ids[k])
        x = w[k]
        for j in range(unc):
            out[j] += x * rows[r, j]
    return out

