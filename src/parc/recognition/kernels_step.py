"""The fused kernels of the adapted filter's step (numba; issue 21, round 3), over those of
:mod:`parc.recognition.kernels_numba` (imported only by :func:`parc.recognition.kernels.kernels`, which
returns this module: every kernel, old and new, is an attribute of it).

What each replaces, with the same floats (``tests/recognition/test_kernels_fused.py``): numpy's pairwise sum
(:func:`psum`, :func:`normalise`), :func:`~parc.recognition.compiled.make_belief`'s reductions
(:func:`belief_sums`), the sort of a population by (goal, canonical key, id) when every state has a canonical
rank (:func:`rank_order`: a scan), the per-goal optimal resampling in two calls (:func:`resample_plan`,
:func:`resample_finish`), the emission read through the per-state symbol offsets (:func:`emit_offsets`) and
one round of the conditioned moves of the Monte Carlo residual (:func:`move_step`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from parc.recognition.kernels_numba import (  # noqa: F401  (re-exported: kernels() returns this module)
    _flush,
    _radix_order,
    _sorted_ids,
    _threshold,
    _threshold_fast,
    aggregate,
    allocate,
    closure,
    emit,
    goal_shares,
    goal_shares_c,
    njit,
    optimal_by_goal,
    optimal_by_goal_from,
    predict,
    sort_by_goal,
)
from parc.recognition.kernels_rows import (  # noqa: F401
    build_rows,
    emit_rows,
    emit_rows_thin,
    known_keys,
    row_sums,
    rows_entries,
    rows_missing,
    rows_oversize,
    rows_status,
)
from parc.recognition.numpy_sums import goal_sums, pairwise_sum
from parc.recognition.prefetch import prefetch

# how many states ahead touch_predict requests the scattered per-state entries it reads (issue 21, round 10)
AHEAD = 8


@njit  # type: ignore[misc]
def psum(a: Any) -> float:
    """``float(a.sum())`` of a 1-D float64 array, bit for bit (numpy's pairwise summation)."""
    return 0.0 + pairwise_sum(a, 0, len(a))


@njit  # type: ignore[misc]
def normalise(w: Any) -> tuple[float, Any]:
    """``(t, w / t)`` with ``t = float(w.sum())`` (the same bits as numpy's)."""
    t = psum(w)
    out = np.empty(len(w))
    for i in range(len(w)):
        out[i] = w[i] / t
    return t, out


@njit  # type: ignore[misc]
def belief_sums(ids: Any, w: Any, goal: Any, finished: Any, n_goals: int, k: int) -> tuple[float, Any, float, Any]:
    """The reductions :func:`parc.recognition.compiled.make_belief` takes of ``(ids, w)``, with its bits:
    the total (pairwise), ``P(goal)`` (summed in array order, as ``numpy.bincount``, over the total), the
    finished mass (pairwise over the finished entries, over the total) and the positions of the ``k``
    heaviest entries, by weight (descending) then id."""
    total, g, fin = goal_sums(ids, w, goal, finished, n_goals)
    return total, g, fin, _top_k(ids, w, k)


@njit  # type: ignore[misc]
def _top_k(ids: Any, w: Any, k: int) -> Any:
    """The positions of the ``k`` heaviest entries of ``(ids, w)``, by weight (descending) then id."""
    m = len(w)
    kk = min(k, m)
    top = np.empty(kk, dtype=np.int64)
    if kk <= 0:
        return top
    nt = 0
    wl, il = 0.0, 0  # the k-th best's weight and id, once there are k (issue 21, round 10: its test first)
    for i in range(m):  # insertion into the k best so far, by (-w, id)
        x = w[i]
        s = ids[i]
        if nt == kk and not (wl < x or (wl == x and il > s)):
            continue  # (the loop below would stop at once at p = k: nothing inserted)
        p = nt
        while p > 0 and (w[top[p - 1]] < x or (w[top[p - 1]] == x and ids[top[p - 1]] > s)):
            p -= 1
        if p < kk:
            q = min(nt, kk - 1)
            while q > p:
                top[q] = top[q - 1]
                q -= 1
            top[p] = i
            if nt < kk:
                nt += 1
            if nt == kk:
                wl, il = w[top[kk - 1]], ids[top[kk - 1]]
    return top


@njit  # type: ignore[misc]
def total_top(ids: Any, w: Any, k: int) -> tuple[float, Any]:
    """The total and the heaviest entries of :func:`belief_sums` alone (a thinned step has the goals' and the
    finished masses already): no read of the per-state tables."""
    return psum(w), _top_k(ids, w, k)


@njit  # type: ignore[misc]
def rank_order(ids: Any, rank: Any, n_rank: int, slot: Any) -> tuple[bool, Any]:
    """The permutation sorting the distinct ``ids`` by ``rank[ids]`` (distinct ranks below ``n_rank``; -1 or
    past the end of ``rank``: not ranked, then ``(False, empty)``). A scan of ``slot`` (at least ``n_rank``
    entries, all -1, left so) when the ids are many against ``n_rank``; a radix sort of the ranks otherwise."""
    m = len(ids)
    nr = len(rank)
    um = np.uint64(m)
    for i in range(um):  # (unsigned indices: no wraparound test per access; ids are never negative)
        s = ids[i]
        if s >= nr or rank[np.uint64(s)] < 0:
            return False, np.zeros(0, dtype=np.int64)
    if n_rank <= 8 * m + 2048:
        for i in range(um):
            slot[np.uint64(rank[np.uint64(ids[i])])] = i
        out = np.empty(m + 1, dtype=np.int64)
        c = 0
        for r in range(np.uint64(n_rank)):  # branch-free (a taken branch a rank costs more than the scan)
            i = slot[r]
            out[np.uint64(c)] = i
            c += i >= 0
            slot[r] = -1
        return True, out[:m]
    keys = np.empty(m, dtype=np.int64)
    for i in range(um):
        keys[i] = rank[np.uint64(ids[i])]
    bits = 1
    while (n_rank >> bits) > 0:
        bits += 1
    return True, _radix_order(keys, bits)


@njit  # type: ignore[misc]
def resample_plan(ids: Any, w: Any, order: Any, goal: Any, n: int, n_goals: int) -> tuple[Any, Any, Any, Any, Any, int]:
    """The first half of the per-goal optimal resampling: the entries in ``order`` (goal, canonical key, id),
    each goal's mass and slots (:func:`goal_shares`, :func:`allocate`) and the number of goals that draw
    (one uniform each: with mass, slots and more entries than slots)."""
    ids_s, w_s, g_s, mass, slots, draws, _ = _plan(ids, w, order, goal, n, n_goals)
    return ids_s, w_s, g_s, mass, slots, draws


@njit  # type: ignore[misc]
def _plan(ids: Any, w: Any, order: Any, goal: Any, n: int, n_goals: int) -> tuple[Any, Any, Any, Any, Any, int, float]:
    """:func:`resample_plan` and the global threshold (for :func:`resample_finish_from`)."""
    m = len(ids)
    ids_s = np.empty(m, dtype=np.int64)
    w_s = np.empty(m)
    g_s = np.empty(m, dtype=np.int64)
    for i in range(np.uint64(m)):  # (unsigned indices: no wraparound test per access)
        j = np.uint64(order[i])
        s = ids[j]
        ids_s[i] = s
        w_s[i] = w[j]
        g_s[i] = goal[np.uint64(s)]
    c, mass, count, expected = goal_shares_c(w_s, g_s, n, n_goals)
    slots = allocate(expected, count, n)
    draws = 0
    for g in range(n_goals):
        if slots[g] > 0 and mass[g] > 0 and count[g] > slots[g]:
            draws += 1
    return ids_s, w_s, g_s, mass, slots, draws, c


@njit  # type: ignore[misc]
def resample_ranked(
    ids: Any, w: Any, rank: Any, n_rank: int, slot: Any, goal: Any, n: int, n_goals: int
) -> tuple[bool, Any, Any, Any, Any, Any, int, float]:
    """:func:`rank_order` by the goal-major ranks, then :func:`resample_plan`, in one call, with the global
    threshold last (for :func:`resample_finish_from`); ``(False, ...)`` (nothing done, nothing changed) where
    some state has no rank."""
    ok, order = rank_order(ids, rank, n_rank, slot)
    if not ok:
        e = np.zeros(0, dtype=np.int64)
        return False, e, np.zeros(0), e, np.zeros(0), e, 0, 0.0
    ids_s, w_s, g_s, mass, slots, draws, c = _plan(ids, w, order, goal, n, n_goals)
    return True, ids_s, w_s, g_s, mass, slots, draws, c


@njit  # type: ignore[misc]
def touch_predict(
    ids: Any,
    w: Any,
    last_used: Any,
    tick: int,
    length: Any,
    crank: Any,
    fold_ok: Any,
    fold_sym: Any,
    fold_act: Any,
    t: int,
) -> tuple[int, Any, Any, float]:
    """:func:`touch` of a new population, then, with every state compiled (status 0; 1: some not) and folded
    (status 2: some not), the prediction of :func:`prediction` with no occupancy and the population as its
    residual (the same products and additions: ``0.0 +`` the folded masses; the folded laws' rows are the
    states' compile ranks ``crank``)."""
    # (issue 21, round 10: :func:`touch`, :func:`n_unfolded` and :func:`predict` inline with unsigned indices, which
    # numba gives no negative-index wraparound test, and the scattered reads of the states AHEAD places on requested
    # early: the same products and additions in the same order)
    um = np.uint64(len(ids))
    ahead = np.uint64(AHEAD)
    n_new = 0
    for i in range(um):
        if i + ahead < um:
            prefetch(crank, np.uint64(ids[i + ahead]))
        x = np.uint64(ids[i])
        last_used[x] = tick
        n_new += length[x] < 0
    if n_new:
        return 1, np.zeros(0), np.zeros(0), 0.0
    rk = np.empty(len(ids), dtype=np.int64)
    nf = len(fold_ok)
    n_unf = 0
    for i in range(um):
        if i + ahead < um:
            r2 = crank[np.uint64(ids[i + ahead])]
            if r2 >= 0 and r2 < nf:  # (the folded laws' rows: as long as fold_ok)
                u2 = np.uint64(r2)
                prefetch(fold_ok, u2)
                prefetch(fold_sym[u2], 0)
                prefetch(fold_act[u2], 0)
        r = crank[np.uint64(ids[i])]
        rk[i] = r
        n_unf += r < 0 or r >= nf or not fold_ok[np.uint64(max(r, 0))]
    if n_unf:
        return 2, np.zeros(0), np.zeros(0), 0.0
    s = predict(rk, w, fold_sym)
    sa = predict(rk, w, fold_act)
    by_sym = np.empty(t)
    by_act = np.empty(t)
    for j in range(t):
        by_sym[j] = 0.0 + s[j + 1]
        by_act[j] = 0.0 + sa[j]
    return 0, by_sym, by_act, 0.0 + s[0]


@njit  # type: ignore[misc]
def resample_finish(
    ids_s: Any, w_s: Any, g_s: Any, mass: Any, slots: Any, uniforms: Any, acc: Any, mark: Any
) -> tuple[Any, Any]:
    """The second half: :func:`optimal_by_goal` with the goals' uniforms, the kept states aggregated by id."""
    idx, wts = optimal_by_goal(w_s, g_s, mass, slots, uniforms)
    return aggregate(ids_s[idx], wts, acc, mark)


@njit  # type: ignore[misc]
def resample_finish_from(
    ids_s: Any, w_s: Any, g_s: Any, mass: Any, slots: Any, uniforms: Any, c_all: float, acc: Any, mark: Any
) -> tuple[Any, Any]:
    """:func:`resample_finish` with each goal's threshold searched from the global one ``c_all``
    (:func:`optimal_by_goal_from`): the same bits, fewer passes."""
    idx, wts = optimal_by_goal_from(w_s, g_s, mass, slots, uniforms, c_all)
    return _sorted_distinct(ids_s[idx], wts, acc, mark)


@njit  # type: ignore[misc]
def _sorted_distinct(ids: Any, w: Any, acc: Any, mark: Any) -> tuple[Any, Any]:
    """:func:`aggregate` of distinct ``ids`` (the kept entries of a resampling: each successor once): sorted by
    id, positive weights only (each sum is its one weight: ``0.0 + w``), by a radix sort of the few kept ones
    instead of marks in the per-state scratch (random accesses into tables of the library's size); where two
    ids are equal after all, :func:`aggregate` itself."""
    m = len(ids)
    hi = 0
    for i in range(m):
        hi = max(hi, ids[i])
    bits = 1
    while (hi >> bits) > 0:
        bits += 1
    order = _radix_order(ids, bits)
    out_i = np.empty(m, dtype=np.int64)
    out_w = np.empty(m)
    n_out = 0
    prev = -1
    for q in range(m):
        j = order[q]
        s = ids[j]
        if s == prev:
            return aggregate(ids, w, acc, mark)
        prev = s
        v = 0.0 + w[j]
        out_i[n_out] = s
        out_w[n_out] = v
        n_out += v > 0
    return out_i[:n_out], out_w[:n_out]


@njit  # type: ignore[misc]
def predict2(ids: Any, w: Any, rows: Any, res_i: Any, res_w: Any, fold_sym: Any, fold_act: Any) -> tuple[Any, Any, Any]:
    """:func:`predict` of the occupancy and, over the residual, of its folded laws (both, in one call)."""
    return predict(ids, w, rows), predict(res_i, res_w, fold_sym), predict(res_i, res_w, fold_act)


@njit  # type: ignore[misc]
def emit_offsets(
    ids: Any, rk: Any, w: Any, o: int, start: Any, sym_off: Any, nxt: Any, prob: Any, acc: Any, mark: Any
) -> tuple[Any, Any]:
    """:func:`emit` with the per-state offsets of each symbol's events (``sym_off``, small alphabets; row
    ``rk[k]`` for state ``ids[k]``: its compile rank) instead of two binary searches per state: the same
    ranges, so the same sums."""
    m = len(ids)
    n_ev = 0
    for k in range(m):
        r = rk[k]
        n_ev += sym_off[r, o + 3] - sym_off[r, o + 2]
    touched = np.empty(n_ev, dtype=np.int64)
    cnt = 0
    for k in range(m):
        r = rk[k]
        ws = w[k]
        b = start[ids[k]]
        for ev in range(b + sym_off[r, o + 2], b + sym_off[r, o + 3]):
            j = nxt[ev]
            if mark[j] == 0:
                mark[j] = 1
                touched[cnt] = j
                cnt += 1
            acc[j] += ws * prob[ev]
    return _flush(touched, cnt, acc, mark)


@njit  # type: ignore[misc]
def move_step(
    cur: Any,
    o: int,
    uni: Any,
    stratified: bool,
    silent_only: bool,
    start: Any,
    length: Any,
    sym: Any,
    nxt: Any,
    prob: Any,
    fold_sym: Any,
    fold_ok: Any,
    crank: Any,
) -> tuple[int, Any]:
    """One round of :meth:`CompiledModel.move_conditioned` for the particles at the (compiled) states
    ``cur``, with its floats: per distinct state (ascending) the events that emit ``o`` or are silent
    (silent ones only with ``silent_only``), weighted ``p`` or ``p · P(emit o | next)``, one cumulative sum
    over them all, each state's share shifted by its rank, and one search per particle at its uniform
    (stratified over the particles of one state). Returns ``(0, event drawn per particle)``, or ``(2, the
    next states whose folded law is needed first)``."""
    m = len(cur)
    u_ids = np.unique(cur)
    inv = np.searchsorted(u_ids, cur)
    n_u = len(u_ids)
    n_ev = 0
    for a in range(n_u):
        n_ev += length[u_ids[a]]
    need = np.empty(n_ev, dtype=np.int64)
    n_need = 0
    nf = len(fold_ok)
    for a in range(n_u):
        b = start[u_ids[a]]
        for e in range(b, b + length[u_ids[a]]):
            if sym[e] == -2:
                j = nxt[e]
                r = crank[j]
                if r < 0 or r >= nf or not fold_ok[r]:
                    need[n_need] = j
                    n_need += 1
    if n_need:
        return 2, need[:n_need]
    pos = np.empty(n_ev, dtype=np.int64)
    idx = np.empty(n_ev, dtype=np.int64)
    csum = np.empty(n_ev)
    c = 0
    run = 0.0
    for a in range(n_u):
        b = start[u_ids[a]]
        for e in range(b, b + length[u_ids[a]]):
            s = sym[e]
            if s == -2:
                wt = prob[e] * fold_sym[crank[nxt[e]], o + 1]
            elif s == o and not silent_only:
                wt = prob[e]
            else:
                continue
            if wt > 0:
                run += wt
                pos[c] = a
                idx[c] = e
                csum[c] = run
                c += 1
    seg_tot = np.zeros(n_u)
    for i in range(c):
        if i == c - 1 or pos[i + 1] != pos[i]:
            seg_tot[pos[i]] = csum[i]
    seg_base = np.zeros(n_u)
    for a in range(1, n_u):
        seg_base[a] = max(seg_base[a - 1], seg_tot[a - 1])
    key = np.empty(c)
    for i in range(c):
        p = pos[i]
        span = seg_tot[p] - seg_base[p]
        cum = 1.0 if (i == c - 1 or pos[i + 1] != p) else (csum[i] - seg_base[p]) / (span if span > 0 else 1.0)
        key[i] = p + cum
    u = uni.copy()
    if stratified and m > 1:
        cnt = np.zeros(n_u, dtype=np.int64)
        for t in range(m):
            cnt[inv[t]] += 1
        seen = np.zeros(n_u, dtype=np.int64)
        for t in range(m):
            g = inv[t]
            u[t] = (seen[g] + uni[t]) / cnt[g]
            seen[g] += 1
    ev = np.empty(m, dtype=np.int64)
    for t in range(m):
        v = inv[t] + u[t]
        lo, hi = 0, c  # searchsorted(key, v, side="right")
        while lo < hi:
            mid = (lo + hi) // 2
            if key[mid] <= v:
                lo = mid + 1
            else:
                hi = mid
        ev[t] = idx[min(lo, c - 1)]
    return 0, ev


@njit  # type: ignore[misc]
def touch(ids: Any, last_used: Any, tick: int, length: Any) -> int:
    """``last_used[ids] = tick`` (what :meth:`CompiledModel.ensure` records) and the number of ``ids`` not
    compiled yet (then ``ensure`` compiles them)."""
    n = 0
    for s in ids:
        last_used[s] = tick
        n += length[s] < 0
    return n


@njit  # type: ignore[misc]
def n_unfolded(ids: Any, fold_ok: Any) -> int:
    """How many of ``ids`` (compile ranks, -1: not compiled) have no folded law memoised yet (ranks past the
    memo count as such)."""
    n = 0
    nf = len(fold_ok)
    for s in ids:
        n += s < 0 or s >= nf or not fold_ok[s]
    return n


@njit  # type: ignore[misc]
def prediction(
    ids: Any, w: Any, rows: Any, res_i: Any, res_w: Any, fold_sym: Any, fold_act: Any, t: int
) -> tuple[Any, Any, float]:
    """The adapted filter's prediction in one call: :func:`predict` of the occupancy's rows ``[end, symbols,
    actions]``, plus, with a residual, its folded laws' masses (the same products and additions as
    ``AdaptedFilter._prediction``)."""
    r = predict(ids, w, rows)
    by_sym = r[1 : t + 1].copy()
    by_act = r[t + 1 :].copy()
    p_end = r[0]
    if len(res_i):
        s = predict(res_i, res_w, fold_sym)
        sa = predict(res_i, res_w, fold_act)
        for j in range(t):
            by_sym[j] = by_sym[j] + s[j + 1]
            by_act[j] = by_act[j] + sa[j]
        p_end = p_end + s[0]
    return by_sym, by_act, p_end

