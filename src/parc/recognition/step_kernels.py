"""Compiled loops of the bounded recognizer's step over its step tables (numba, the optional ``fast`` extra).

Imported only by :func:`parc.recognition.step_tables.step_kernels` (lazily, when numba imports and
``PARC_KERNELS`` is not ``numpy``). Each function computes what the numpy path of
:class:`~parc.recognition.step_tables.StepTables` computes, with the same floats in the same order: the events
of the emission and of the silent moves one by one in row order (the products ``(p·r1)·r2 + (p·r3)·r4`` and
``w·v``), their sums per state in that order starting from 0 (as :func:`numpy.bincount`), the states of
positive mass in the order they were first met (tests/recognition/test_recognition_bounded.py checks both
paths equal bit for bit). What they save is the numpy path's sort (``unique``) and its fixed costs per call:
one pass over the rows read, a sum per state id as scratch (0: not met yet; only positive masses are added, an
event whose mass underflows to 0 is skipped, as the numpy path drops it).

The tables' layout (:class:`~parc.recognition.step_tables.StepTables`): ``span[s] = (first row, number of rows)``
of state ``s``; a row is three float64 words, ``rows[r, 0]`` its probability and, read as int32
(``rows_i``, the same memory), ``rows_i[r, 2]`` its action, ``rows_i[r, 3]`` its next state, ``rows_i[r, 4]``
the held state — side by side, so that a state's rows are one or two cache lines: the step is bound by memory
latency (the states a step reads are scattered over tables larger than the cache).
"""

from __future__ import annotations

import math
from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

from parc.recognition.mass_cut import FLOOR_EMIN, FLOOR_SUB
from parc.recognition.numpy_sums import goal_sums as belief_sums  # noqa: F401  (the bounded step's belief sums)
from parc.recognition.numpy_sums import pairwise_sum

njit = numba.njit(cache=True, nogil=True)
#: the loads ahead of emit_split and silent_mass, in states: the span PF_SPAN states on, the first row PF_ROWS on
PF_SPAN = 12
PF_ROWS = 4
#: inlined into its callers at numba's level: a call of a compiled function that takes arrays costs their reference
#: counts (atomic operations) at every call — inside the loops over rows that was ~80 % of the emission's time
njit_inline = numba.njit(cache=True, nogil=True, inline="always")


@njit  # type: ignore[misc]
def _flush(touched: Any, c: int, acc: Any) -> tuple[Any, Any]:
    """The touched states, in the order they were first met, with their sums; the scratch reset to 0."""
    ids = np.empty(c, dtype=np.int64)
    w = np.empty(c, dtype=np.float64)
    for j in range(c):
        t = touched[j]
        ids[j] = t
        w[j] = acc[t]
        acc[t] = 0.0
    return ids, w


@njit_inline  # type: ignore[misc]
def _add(t: int, v: float, acc: Any, touched: Any, c: int) -> int:
    """``acc[t] += v`` (``v >= 0``; ``t`` < 0 only where ``v`` is 0: a row without that target), ``t`` listed in
    ``touched`` the first time a positive ``v`` meets it; the new count of touched states. Without branches: a
    branch on the masses mispredicts and stalls the scattered loads behind it (the emission was 3.3× slower with
    ``if v > 0``); adding 0 changes no sum, and ``touched[c]`` is written always, kept only when ``c`` moves on."""
    t = max(t, 0)
    touched[c] = t
    c += (acc[t] == 0.0) & (v > 0.0)
    acc[t] += v
    return c  # type: ignore[no-any-return]


@njit  # type: ignore[misc]
def aggregate(tgt: Any, val: Any, acc: Any) -> tuple[Any, Any]:
    """Sums of ``val`` per state of ``tgt`` (in the order given), the states of positive sum in the order of
    their first appearance."""
    m = len(tgt)
    touched = np.empty(m, dtype=np.int64)
    c = 0
    for i in range(m):
        c = _add(tgt[i], val[i], acc, touched, c)
    return _flush(touched, c, acc)


@njit  # type: ignore[misc]
def silent(ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, miss: Any, acc: Any) -> tuple[Any, Any]:
    """:meth:`StepTables.silent`, aggregated (:meth:`StepTables.aggregate`)."""
    total = 0
    for i in range(len(ids)):
        total += span[ids[i], 1]
    touched = np.empty(total, dtype=np.int64)
    c = 0
    for i in range(len(ids)):
        s = span[ids[i], 0]
        wi = w[i]
        for row in range(s, s + span[ids[i], 1]):
            c = _add(rows_i[row, 3], wi * (rows[row, 0] * miss[rows_i[row, 2]]), acc, touched, c)
    return _flush(touched, c, acc)


@njit  # type: ignore[misc]
def silent_mass(
    ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, miss: Any, acc: Any, n_act: int
) -> tuple[Any, Any, Any, bool]:
    """:func:`silent` and :func:`mass_by_action` of the same states in one pass over their rows; the fourth value
    False (and nothing computed) when a state of ``ids`` is not compiled yet (the first pass, which sizes the
    output, reads every state's row count anyway: :func:`touch` is not needed before)."""
    total = 0
    new = 0
    for i in range(len(ids)):
        k = span[ids[i], 1]
        new += k < 0
        total += k
    if new > 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0), False
    touched = np.empty(total, dtype=np.int64)
    m = np.zeros(n_act)
    c = 0
    n = len(ids)
    pf = 0
    for i in range(n):
        pf += span[ids[min(i + PF_SPAN, n - 1)], 0]  # loads ahead, as in emit_split
        pf += rows_i[span[ids[min(i + PF_ROWS, n - 1)], 0], 3]
        s = span[ids[i], 0]
        wi = w[i]
        for row in range(s, s + span[ids[i], 1]):
            a = rows_i[row, 2]
            p = rows[row, 0]
            m[a] += wi * p
            c = _add(rows_i[row, 3], wi * (p * miss[a]), acc, touched, c)
    acc[-1] += 0.0 * pf
    ids_out, w_out = _flush(touched, c, acc)
    return ids_out, w_out, m, True


@njit  # type: ignore[misc]
def emit_split(
    ids: Any, w: Any, span: Any, rows: Any, rows_i: Any,
    r0: Any, r1: Any, r2: Any, r3: Any, x: Any, qo: float, acc: Any,
    last_used: Any, tick: int, cut: float, goal: Any, gsum: Any,
) -> tuple[Any, Any, Any, float, bool]:  # fmt: skip
    """:meth:`StepTables.emit` of the symbol whose rates per action are ``r0..r3`` (and ``qo``), aggregated
    (:meth:`StepTables.aggregate`), then normalised and cut in the same pass as the scratch is read back: the states of
    normalised mass at least ``cut`` with those masses, the normalised masses of the others, and the evidence
    ``z`` (numpy's pairwise sum of the aggregated masses: what ``w.sum()``, ``w / z`` and :func:`split` give). The
    first pass marks the states used at ``tick`` (:func:`touch`); the fifth value False (nothing computed past it)
    when one of them is not compiled yet. ``z`` not positive: nothing cut (the caller stops there). ``gsum``
    (zeros, one per goal) receives the emission's mass per goal of the source state (``goal``: the goal of each
    state id; an emission never changes the goal): each source state's events summed in row order from 0, then
    those sums per goal in the order of ``ids`` (what ``numpy.bincount`` gives, twice); an empty ``gsum``: not
    taken (one read of ``goal`` per source state where it is, none per target)."""
    total = 0
    new = 0
    for i in range(len(ids)):
        s = ids[i]
        last_used[s] = tick
        k = span[s, 1]
        new += k < 0
        total += 2 * k
    e = np.zeros(0, dtype=np.int64)
    if new > 0:
        return e, np.zeros(0), np.zeros(0), 0.0, False
    touched = np.empty(total, dtype=np.int64)
    c = 0
    n = len(ids)
    pf = 0
    by_goal = len(gsum) > 0
    for i in range(n):
        # loads ahead (their values unused): the span of a state PF_SPAN on, the rows of one PF_ROWS on (its span
        # loaded PF_SPAN - PF_ROWS states ago), so that their cache misses overlap this state's work
        pf += span[ids[min(i + PF_SPAN, n - 1)], 0]
        pf += rows_i[span[ids[min(i + PF_ROWS, n - 1)], 0], 3]
        s = span[ids[i], 0]
        wi = w[i]
        si = 0.0
        for row in range(s, s + span[ids[i], 1]):
            a = rows_i[row, 2]
            p = rows[row, 0]
            v1 = wi * ((p * r0[a]) * r1[a] + (p * r2[a]) * r3[a])
            v2 = wi * ((p * x[a]) * qo)
            c = _add(rows_i[row, 3], v1, acc, touched, c)
            c = _add(rows_i[row, 4], v2, acc, touched, c)
            si += v1
            si += v2
        if by_goal:
            gsum[goal[ids[i]]] += si
    acc[-1] += 0.0 * pf  # (keeps the loads ahead; adding 0 changes no sum)
    out_i, out_w = _flush(touched, c, acc)
    z = 0.0 + pairwise_sum(out_w, 0, c)
    if not z > 0:
        return e, np.zeros(0), np.zeros(0), z, True
    ki = np.empty(c, dtype=np.int64)
    kw = np.empty(c, dtype=np.float64)
    dw = np.empty(c, dtype=np.float64)
    a = 0
    b = 0
    for j in range(c):
        v = out_w[j] / z
        if v >= cut:
            ki[a] = out_i[j]
            kw[a] = v
            a += 1
        else:
            dw[b] = v
            b += 1
    return ki[:a], kw[:a], dw[:b], z, True


@njit  # type: ignore[misc]
def mass_by_action(ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, n_act: int) -> Any:
    """``Σ w · p`` per action index of the steps of ``ids`` (in row order, as :func:`numpy.bincount`)."""
    out = np.zeros(n_act)
    for i in range(len(ids)):
        s = span[ids[i], 0]
        wi = w[i]
        for row in range(s, s + span[ids[i], 1]):
            out[rows_i[row, 2]] += wi * rows[row, 0]
    return out


#: odd: ``k * HASH_MUL`` is a bijection of the low bits, so the dense keys of held states spread without collisions
HASH_MUL = -7046029254386353131  # 0x9E3779B97F4A7C15 as int64


@njit  # type: ignore[misc]
def held_lookup(keys: Any, tab_k: Any, tab_v: Any, next_id: int) -> tuple[Any, Any]:
    """The id of each key in the open-addressing table ``(tab_k, tab_v)`` (-1: empty slot; at most half full
    after the call: the caller sizes it), a key not there inserted with the next free id (``next_id``, then on,
    in the order the keys are first met); returns the ids and the positions in ``keys`` of the new ones."""
    mask = len(tab_k) - 1
    n = len(keys)
    ids = np.empty(n, dtype=np.int64)
    new = np.empty(n, dtype=np.int64)
    c = 0
    for i in range(n):
        k = keys[i]
        j = (k * HASH_MUL) & mask
        while True:
            t = tab_k[j]
            if t == k:
                ids[i] = tab_v[j]
                break
            if t == -1:
                tab_k[j] = k
                tab_v[j] = next_id + c
                ids[i] = next_id + c
                new[c] = i
                c += 1
                break
            j = (j + 1) & mask
    return ids, new[:c]


@njit  # type: ignore[misc]
def held_rehash(old_k: Any, old_v: Any, tab_k: Any, tab_v: Any) -> None:
    """Insert every key of the old table into the new (empty, larger) one."""
    mask = len(tab_k) - 1
    for i in range(len(old_k)):
        k = old_k[i]
        if k == -1:
            continue
        j = (k * HASH_MUL) & mask
        while tab_k[j] != -1:
            j = (j + 1) & mask
        tab_k[j] = k
        tab_v[j] = old_v[i]


@njit  # type: ignore[misc]
def touch(ids: Any, last_used: Any, span: Any, tick: int, mark: bool) -> int:
    """The number of the states ``ids`` not compiled yet; with ``mark``, mark them used at ``tick``."""
    n = 0
    for i in range(len(ids)):
        s = ids[i]
        if mark:
            last_used[s] = tick
        n += span[s, 1] < 0
    return n


@njit  # type: ignore[misc]
def split(ids: Any, w: Any, threshold: float) -> tuple[Any, Any, Any]:
    """The states of mass at least ``threshold`` with their masses, and the masses of the others, each in the
    order given (what ``ids[keep]``, ``w[keep]``, ``w[~keep]`` give with ``keep = w >= threshold``)."""
    return split_goals(ids, w, threshold, np.zeros(0, dtype=np.int64), np.zeros(0))


@njit  # type: ignore[misc]
def floor_buckets(w: Any) -> Any:
    """The bucket of each mass ``0 < w <= 1`` for :func:`mass_floor` (:mod:`parc.recognition.mass_cut`): its
    exponent and the mantissa's top 3 bits, read from its IEEE bits (``bits >> 49``), less those of
    ``2^FLOOR_EMIN``; 0 below."""
    bits = w.view(np.int64)
    base = (1022 + FLOOR_EMIN) * FLOOR_SUB
    out = np.empty(len(w), dtype=np.int64)
    for i in range(len(w)):
        out[i] = max((bits[i] >> 49) - base, 0)
    return out


@njit  # type: ignore[misc]
def mass_floor(w: Any, eps: float) -> float:
    """The largest bucket edge ``f`` (:func:`floor_buckets`) with ``Σ_{w < f} w ≤ eps``: the masses summed per
    bucket in array order, the buckets from the lightest up (what the numpy path computes with ``bincount`` and
    ``cumsum``). 0 when even the lightest bucket holds more than ``eps``."""
    b = floor_buckets(w)
    nb = (1 - FLOOR_EMIN) * FLOOR_SUB + FLOOR_SUB
    acc = np.zeros(nb)
    for i in range(len(w)):
        acc[b[i]] += w[i]
    c = 0.0
    j = 0
    while j < nb:
        c2 = c + acc[j]
        if c2 > eps:
            break
        c = c2
        j += 1
    if j == 0:
        return 0.0
    return bucket_edge(j)


@njit  # type: ignore[misc]
def bucket_edge(j: int) -> float:
    """The lower edge of bucket ``j`` of :func:`floor_buckets` (``j >= 1``)."""
    return math.ldexp(0.5 + (j % FLOOR_SUB) / (2 * FLOOR_SUB), j // FLOOR_SUB + FLOOR_EMIN)


@njit  # type: ignore[misc]
def goal_kept(ids: Any, w: Any, goal: Any, n_goals: int) -> Any:
    """``Σ w`` per goal of the states ``ids`` (in the order given, from 0: what :func:`numpy.bincount` gives)."""
    out = np.zeros(n_goals)
    for j in range(len(ids)):
        out[goal[ids[j]]] += w[j]
    return out


@njit  # type: ignore[misc]
def goal_scaled(ids: Any, w: Any, goal: Any, scale: Any) -> Any:
    """``w * scale[goal[ids]]``."""
    out = np.empty(len(w))
    for j in range(len(ids)):
        out[j] = w[j] * scale[goal[ids[j]]]
    return out


@njit  # type: ignore[misc]
def split_goals(ids: Any, w: Any, threshold: float, goal: Any, gsum: Any) -> tuple[Any, Any, Any]:
    """:func:`split`, the masses below ``threshold`` also added to ``gsum`` per goal (in their order, from what
    ``gsum`` held: ``gsum + numpy.bincount`` of them; an empty ``gsum``: no sums)."""
    sums = len(gsum) > 0
    n = len(w)
    ki = np.empty(n, dtype=np.int64)
    kw = np.empty(n, dtype=np.float64)
    dw = np.empty(n, dtype=np.float64)
    a = 0
    b = 0
    for j in range(n):
        v = w[j]
        if v >= threshold:
            ki[a] = ids[j]
            kw[a] = v
            a += 1
        else:
            dw[b] = v
            b += 1
            if sums:
                gsum[goal[ids[j]]] += v
    return ki[:a], kw[:a], dw[:b]


@njit  # type: ignore[misc]
def goal_give_back(ids: Any, w: Any, goal: Any, gd: Any, total: bool) -> tuple[Any, Any]:
    """:func:`goal_kept`, then ``w`` scaled per goal so that each goal holds its kept mass plus ``gd`` (with ``total``:
    ``gd`` is what the goal held, the kept mass taken off, at least 0; a goal with nothing kept gets nothing): the
    scaled masses and what each goal got back (the numpy path's elementwise operations, in one call)."""
    kept = goal_kept(ids, w, goal, len(gd))
    back = np.zeros(len(gd))
    scale = np.empty(len(gd))
    for k in range(len(gd)):
        b = max(gd[k] - kept[k], 0.0) if total else gd[k]
        back[k] = b if kept[k] > 0 else 0.0
        scale[k] = (kept[k] + back[k]) / (kept[k] if kept[k] > 0 else 1.0)
    return goal_scaled(ids, w, goal, scale), back
