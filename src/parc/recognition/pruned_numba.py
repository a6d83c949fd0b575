"""The pruned exact step compiled (numba; imported only by :func:`parc.recognition.pruned.kernel`).

One Bayes step of :class:`~parc.recognition.pruned.PrunedRecognizer` over the eagerly compiled tables, in
row-compressed form (one row of entries per state: :class:`~parc.recognition.pruned.PrunedTables`), so that
its cost follows the belief's support, not the library: the emission of ``o`` from the states of the
occupancy, the states below the threshold dropped, the silent closure from the states kept (its chain
states below the threshold dropped too), the prediction from the occupancy's states. Per-state scratch
(a sum and a mark per state id) is left zeroed after every call. Every sum runs in the order of the
support, which is a function of the observations alone: the same stream gives the same bits.
"""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

njit = numba.njit(cache=True, nogil=True)

# slots of the integer state vector ``st`` and of the float outputs ``out``
NB, NOCC, WORK = 0, 1, 2
Z, DROPPED, PENDING, FIN, PEND, TOTAL = 0, 1, 2, 3, 4, 5


@njit  # type: ignore[misc]
def emit_prune(
    o: int, theta: float, eptr: Any, ecol: Any, evals: Any, st: Any, b_ids: Any, b_w: Any, occ_ids: Any,
    occ_w: Any, acc: Any, mark: Any, lst: Any, out: Any,
) -> int:  # fmt: skip
    """The emission of ``o`` from the occupancy, normalised, the states below ``theta`` dropped (the heaviest
    kept if none is above it), the rest renormalised into ``(b_ids, b_w)``, in state order. Returns 0, or 1
    when the emission's mass is 0 or not finite (then the belief is left as it was)."""
    n = len(acc)
    nocc = st[NOCC]
    work = 0
    m = 0
    for j in range(nocc):  # (counted apart: a counter in the loops below slows them down)
        work += eptr[o, occ_ids[j] + 1] - eptr[o, occ_ids[j]]
    if nocc * 8 > n:  # a large support: scattered into the dense sums, then one scan for the states reached
        for j in range(nocc):
            x = occ_w[j]
            for e in range(eptr[o, occ_ids[j]], eptr[o, occ_ids[j] + 1]):
                acc[ecol[e]] += evals[e] * x
        for c in range(n):  # branch-free (a branch per state, taken at random, was most of the scan)
            lst[m] = c
            m += acc[c] != 0
        work += n // 8
    else:  # a small one: the states reached listed as they are met (marks), then sorted
        for j in range(nocc):
            x = occ_w[j]
            for e in range(eptr[o, occ_ids[j]], eptr[o, occ_ids[j] + 1]):
                c = ecol[e]
                lst[m] = c  # appended once (branch-free)
                m += 1 - mark[c]
                mark[c] = 1
                acc[c] += evals[e] * x
        lst[:m].sort()
        for j in range(m):
            mark[lst[j]] = 0
    st[WORK] += work + nocc + m
    z = 0.0
    for j in range(m):
        z += acc[lst[j]]
    out[Z] = z
    if not (z > 0 and np.isfinite(z)):
        for j in range(m):
            acc[lst[j]] = 0.0
        return 1
    nb = 0
    dropped = 0.0
    best = -1
    best_w = -1.0
    cut = theta * z
    for j in range(m):
        c = lst[j]
        v = acc[c]
        acc[c] = 0.0
        if v > best_w:
            best, best_w = c, v
        keep = v >= cut  # branch-free: kept or dropped at random
        b_ids[nb] = c
        b_w[nb] = v / z
        nb += keep
        dropped += (v / z) * (1 - keep)
    if nb == 0:
        b_ids[0] = best
        b_w[0] = best_w / z
        nb = 1
        dropped -= best_w / z
    if dropped > 0:
        kept = 0.0
        for j in range(nb):
            kept += b_w[j]
        for j in range(nb):
            b_w[j] = b_w[j] / kept
    out[DROPPED] = min(dropped, 1.0 - 1e-300) if dropped > 0 else 0.0
    st[NB] = nb
    return 0


@njit  # type: ignore[misc]
def close(
    theta: float, tol: float, max_chain: int, sptr: Any, scol: Any, svals: Any, st: Any, b_ids: Any, b_w: Any,
    occ_ids: Any, occ_w: Any, acc: Any, mark: Any, lay: Any, lmark: Any, cur_ids: Any, cur_w: Any, lst: Any,
    out: Any,
) -> None:  # fmt: skip
    """The occupancy ``Σ_k S^k b`` over the support (the exact recognizer's layers and stopping rule), in state
    order; with ``theta > 0`` the chain states of a layer lighter than it are dropped, their mass in
    ``out[PENDING]``. A layer of many states is scattered into dense sums and found by one scan; a small one
    is listed as it is met (marks)."""
    n = len(acc)
    nb = st[NB]
    total = 0.0
    for j in range(nb):
        acc[b_ids[j]] += b_w[j]
        cur_ids[j] = b_ids[j]
        cur_w[j] = b_w[j]
        total += b_w[j]
    ncur = nb
    bound = tol * total
    pending = 0.0
    work = nb
    for _ in range(max_chain):
        nl = 0
        if ncur * 8 > n:
            for j in range(ncur):
                x = cur_w[j]
                for e in range(sptr[cur_ids[j]], sptr[cur_ids[j] + 1]):
                    lay[scol[e]] += svals[e] * x
            for c in range(n):
                lst[nl] = c
                nl += lay[c] != 0
            work += n // 8
        else:
            for j in range(ncur):
                x = cur_w[j]
                for e in range(sptr[cur_ids[j]], sptr[cur_ids[j] + 1]):
                    c = scol[e]
                    lst[nl] = c
                    nl += 1 - lmark[c]
                    lmark[c] = 1
                    lay[c] += svals[e] * x
            for j in range(nl):
                lmark[lst[j]] = 0
        for j in range(ncur):  # (counted apart: a counter in the loop above slowed it down 3x)
            work += sptr[cur_ids[j] + 1] - sptr[cur_ids[j]]
        work += ncur
        if nl == 0:
            break
        ncur = 0
        mass = 0.0
        for j in range(nl):
            c = lst[j]
            v = lay[c]
            lay[c] = 0.0
            keep = v >= theta  # (theta 0: every state kept)
            cur_ids[ncur] = c
            cur_w[ncur] = v
            ncur += keep
            mass += v * keep
            pending += v * (1 - keep)
        if mass <= 0:
            break
        for j in range(ncur):
            acc[cur_ids[j]] += cur_w[j]
        if mass <= bound:
            break
    nocc = 0
    for c in range(n):  # branch-free
        v = acc[c]
        occ_ids[nocc] = c
        occ_w[nocc] = v
        acc[c] = 0.0
        nocc += v != 0
    st[NOCC] = nocc
    st[WORK] += work + nocc + n // 8
    out[PENDING] = pending


@njit  # type: ignore[misc]
def _top(mass: Any, lo: int, t: int, total: float, k: int, idx: Any, val: Any) -> None:
    """The ``k`` largest positive of ``mass[lo:lo + t]`` (ties to the lower index), divided by ``total``; -1 past them."""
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
def summarise(
    pptr: Any, prow: Any, pvals: Any, goal: Any, finished: Any, t: int, k: int, ek: int, st: Any, b_ids: Any,
    b_w: Any, occ_ids: Any, occ_w: Any, out: Any, g_out: Any, pred: Any, act_idx: Any, act_val: Any,
    sym_idx: Any, sym_val: Any, top_j: Any, lanes: Any,
) -> None:  # fmt: skip
    """The belief's numbers: P(goal), P(finished), the prediction (next symbols, actions, the end) from the
    occupancy, its top ``k`` actions and symbols, and the positions in ``b`` of the ``ek`` heaviest states
    (heaviest first, ties to the lower state id: the exact recognizer's explanations). ``lanes``: scratch of
    ``4 * max(goals, 2t + 1)``: four interleaved partial sums, so that adding to a few slots is not one chain."""
    nb = st[NB]
    total = 0.0
    fin = 0.0
    n_goals = len(g_out)
    r_n = 2 * t + 1
    for q in range(4 * max(n_goals, r_n)):
        lanes[q] = 0.0
    for j in range(nb):
        w = b_w[j]
        total += w
        lanes[(j & 3) * n_goals + goal[b_ids[j]]] += w
        if finished[b_ids[j]]:
            fin += w
    for q in range(n_goals):
        g_out[q] = ((lanes[q] + lanes[n_goals + q]) + (lanes[2 * n_goals + q] + lanes[3 * n_goals + q])) / total
    out[TOTAL] = total
    out[FIN] = fin / total
    for q in range(4 * r_n):
        lanes[q] = 0.0
    work = 0
    nocc = st[NOCC]
    for j in range(nocc):  # (counted apart: a counter in the loop below slows it down)
        work += pptr[occ_ids[j] + 1] - pptr[occ_ids[j]]
    for j in range(nocc):
        x = occ_w[j]
        base = (j & 3) * r_n
        for e in range(pptr[occ_ids[j]], pptr[occ_ids[j] + 1]):
            lanes[base + prow[e]] += pvals[e] * x
    for r in range(r_n):
        pred[r] = (lanes[r] + lanes[r_n + r]) + (lanes[2 * r_n + r] + lanes[3 * r_n + r])
    st[WORK] += work
    sym_total = 0.0
    for r in range(t):
        sym_total += pred[r]
    act_total = 0.0
    for r in range(t, 2 * t):
        act_total += pred[r]
    pred_total = sym_total + pred[2 * t]
    out[PEND] = pred[2 * t] / pred_total if pred_total > 0 else 0.0
    _top(pred, t, t, act_total, k, act_idx, act_val)
    _top(pred, 0, t, sym_total, k, sym_idx, sym_val)
    for r in range(ek):
        top_j[r] = -1
    if ek <= 0:
        return
    filled = 0
    for j in range(nb):
        w = b_w[j]
        if filled == ek:
            last = top_j[ek - 1]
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
