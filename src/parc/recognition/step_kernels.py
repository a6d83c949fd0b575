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

The tables' layout (:class:`~parc.recognition.step_tables.StepTables`): ``span[s] = (first row, number of rows,
tick last used, -)`` of state ``s``, four int32 words (the emission marks a source used in the line it reads its span
from); a row is three float64 words, ``rows[r, 0]`` its probability and, read as int32
(``rows_i``, the same memory), ``rows_i[r, 2]`` its action, ``rows_i[r, 3]`` its next state, ``rows_i[r, 4]``
the held state — side by side, so that a state's rows are one or two cache lines: the step is bound by memory
latency (the states a step reads are scattered over tables larger than the cache). So the loops over a belief
prefetch the span and the rows of the states a few places on (:mod:`parc.recognition.prefetch`), read the tables
through flat views with unsigned indices (no negative-index wraparound: about half the instructions a row) and
the emission's rates of the observed symbol side by side per action; the scratch keeps, beside its sum per state
id, the states it met (``touched``, an int per state id: no sizing pass, no allocation per call); and the closure
runs all its layers and their aggregation in one call (:func:`closure`; round 9: 1.7–1.9x at 10^6 states, the same bits;
tests/recognition/test_step_kernels.py checks the closure, the heaviest entries and the give-back against numpy).

Size: one role, every loop of the bounded step over one layout (the flat views' index arithmetic, the scratch's
protocol and the prefetch distances in one place), the held states' hash table and the goals' sums beside them.
"""

from __future__ import annotations

import math
from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

from parc.recognition.mass_cut import FLOOR_EMIN, FLOOR_SUB
from parc.recognition.numpy_sums import goal_sums, pairwise_sum
from parc.recognition.prefetch import prefetch

njit = numba.njit(cache=True, nogil=True)
#: the prefetches ahead of emit_split and silent_mass, in states: the span PF_SPAN states on, the rows PF_ROWS on
PF_SPAN = 16
PF_ROWS = 6
#: inlined into its callers at numba's level: a call of a compiled function that takes arrays costs their reference
#: counts (atomic operations) at every call — inside the loops over rows that was ~80 % of the emission's time
njit_inline = numba.njit(cache=True, nogil=True, inline="always")


U = np.uint64  # an unsigned index: numba adds no negative-index wraparound to it (fewer instructions a row)
SW = U(4)  # a state's span: 4 int32 words (first row, number of rows, tick last used, unused)


@njit  # type: ignore[misc]
def _flush(touched: Any, c: int, acc: Any) -> tuple[Any, Any]:
    """The touched states, in the order they were first met, with their sums; the scratch reset to 0."""
    ids = np.empty(c, dtype=np.int64)
    w = np.empty(c, dtype=np.float64)
    for j in range(c):
        t = U(touched[U(j)])
        ids[U(j)] = t
        w[U(j)] = acc[t]
        acc[t] = 0.0
    return ids, w


@njit_inline  # type: ignore[misc]
def _add(t: int, v: float, acc: Any, touched: Any, c: int) -> int:
    """``acc[t] += v`` (``v >= 0``; ``t`` < 0 only where ``v`` is 0: a row without that target), ``t`` listed in
    ``touched`` the first time a positive ``v`` meets it; the new count of touched states. Without branches: a
    branch on the masses mispredicts and stalls the scattered loads behind it (the emission was 3.3× slower with
    ``if v > 0``); adding 0 changes no sum, and ``touched[c]`` is written always, kept only when ``c`` moves on
    (``touched`` has room for every state id, and one more)."""
    u = U(max(t, 0))
    touched[U(c)] = u
    c += (acc[u] == 0.0) & (v > 0.0)
    acc[u] += v
    return c  # type: ignore[no-any-return]


@njit_inline  # type: ignore[misc]
def _ahead(ids: Any, i: int, n: int, sp: Any, rf: Any) -> None:
    """Prefetch the span of the state :data:`PF_SPAN` places on in ``ids`` and the first and last rows of the one
    :data:`PF_ROWS` places on (its span prefetched ``PF_SPAN - PF_ROWS`` states ago): their cache misses overlap
    this state's work. ``sp``, ``rf``: the span and the rows as flat views."""
    j = U(ids[U(min(i + PF_SPAN, n - 1))])
    prefetch(sp, SW * j)
    j = U(ids[U(min(i + PF_ROWS, n - 1))])
    r = sp[SW * j]
    prefetch(rf, U(3 * max(r, 0)))
    prefetch(rf, U(3 * max(r + sp[SW * j + U(1)] - 1, 0)))


@njit_inline  # type: ignore[misc]
def sample_walk(walk: float, x: float, threshold: float) -> tuple[float, bool]:
    """One light state (mass ``x < threshold``) of the unbiased cut's systematic sample: the running sum moved on by
    ``x / threshold``, and whether it passed an integer (the state is then kept, at mass ``threshold``). The one rule
    of the sample, shared by :func:`split_goals` and the pruned step (:mod:`parc.recognition.pruned_numba`)."""
    after = walk + x / threshold
    return after, math.floor(after) > math.floor(walk)


@njit  # type: ignore[misc]
def _n_new(ids: Any, span: Any) -> int:
    """The number of the states ``ids`` not compiled yet."""
    n = 0
    for i in range(len(ids)):
        n += span[ids[i], 1] < 0
    return n


@njit  # type: ignore[misc]
def _unwind(touched: Any, c: int, acc: Any) -> None:
    """The scratch reset to 0 where a pass stopped (a state not compiled yet)."""
    for j in range(c):
        acc[U(touched[U(j)])] = 0.0


@njit  # type: ignore[misc]
def aggregate(tgt: Any, val: Any, acc: Any) -> tuple[Any, Any]:
    """Sums of ``val`` per state of ``tgt`` (in the order given), the states of positive sum in the order of
    their first appearance."""
    m = len(tgt)
    touched = np.empty(m + 1, dtype=np.int64)
    c = 0
    for i in range(m):
        c = _add(tgt[i], val[i], acc, touched, c)
    return _flush(touched, c, acc)


@njit  # type: ignore[misc]
def silent(ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, miss: Any, acc: Any, touched: Any) -> tuple[Any, Any]:
    """:meth:`StepTables.silent`, aggregated (:meth:`StepTables.aggregate`); every state of ``ids`` compiled."""
    i_out, w_out, _, _ = silent_mass(ids, w, span, rows, rows_i, miss, acc, touched, 1)
    return i_out, w_out


@njit  # type: ignore[misc]
def silent_mass(
    ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, miss: Any, acc: Any, touched: Any, n_act: int
) -> tuple[Any, Any, Any, bool]:
    """:func:`silent` and :func:`mass_by_action` of the same states in one pass over their rows (``n_act`` 1: the
    mass not taken); the fourth value False (nothing computed, the scratch left zeroed) when a state of ``ids``
    is not compiled yet. ``touched``: a scratch of an int per state id, and one more."""
    m = np.zeros(n_act)
    by_act = n_act > 1
    c = 0
    n = len(ids)
    sp, rf, ri = span.reshape(-1), rows.reshape(-1), rows_i.reshape(-1)
    for i in range(n):
        _ahead(ids, i, n, sp, rf)
        s_id = U(ids[U(i)])
        s = sp[SW * s_id]
        k = sp[SW * s_id + U(1)]
        if k < 0:
            _unwind(touched, c, acc)
            return np.zeros(0, dtype=np.int64), np.zeros(0), m, False
        wi = w[U(i)]
        for row in range(s, s + k):
            b = U(6 * row)
            a = U(ri[b + U(2)])
            p = rf[U(3 * row)]
            if by_act:
                m[a] += wi * p
            c = _add(ri[b + U(3)], wi * (p * miss[a]), acc, touched, c)
    ids_out, w_out = _flush(touched, c, acc)
    return ids_out, w_out, m, True


@njit  # type: ignore[misc]
def emit_split(
    ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, rate: Any, qo: float, acc: Any, touched: Any,
    tick: int, cut: float, goal: Any, gsum: Any, u: float,
) -> tuple[Any, Any, Any, float, bool]:  # fmt: skip
    """:meth:`StepTables.emit` of the symbol whose rates per action are ``rate`` (``r0..r3`` of
    :class:`~parc.recognition.step_rates.StepRates` and ``x``, five floats an action side by side) and ``qo``,
    aggregated (:meth:`StepTables.aggregate`), then normalised and cut (:func:`split`) in the call that reads the
    scratch back: the states of normalised mass at least ``cut`` with those masses, the normalised masses of the others,
    and the evidence ``z`` (numpy's pairwise sum of the aggregated masses: what ``w.sum()``, ``w / z`` and
    :func:`split` give). The states read are marked used at ``tick``; the fifth value False (nothing computed,
    the scratch left zeroed) when one of them is not compiled yet. ``z`` not positive: nothing cut (the caller
    stops there). ``gsum`` (zeros, one per goal) receives the emission's mass per goal of the source state
    (``goal``: the goal of each state id; an emission never changes the goal): each source state's events summed
    in row order from 0, then those sums per goal in the order of ``ids`` (what ``numpy.bincount`` gives, twice);
    an empty ``gsum``: not taken (one read of ``goal`` per source state where it is, none per target).
    ``u`` in [0, 1): the cut is :func:`split_systematic`'s with that offset (the states below ``cut`` kept by a
    systematic sample, at mass ``cut``); ``u < 0``: :func:`split`'s.
    ``touched``: a scratch of an int per state id, and one more."""
    c = 0
    n = len(ids)
    by_goal = len(gsum) > 0
    e = np.zeros(0, dtype=np.int64)
    sp, rf, ri = span.reshape(-1), rows.reshape(-1), rows_i.reshape(-1)
    for i in range(n):
        _ahead(ids, i, n, sp, rf)
        s_id = U(ids[U(i)])
        sp[SW * s_id + U(2)] = tick  # (last used: beside the span, in the line read next)
        s = sp[SW * s_id]
        k = sp[SW * s_id + U(1)]
        if k < 0:
            _unwind(touched, c, acc)
            return e, np.zeros(0), np.zeros(0), 0.0, False
        wi = w[U(i)]
        si = 0.0
        for row in range(s, s + k):
            b = U(6 * row)
            a = U(5 * ri[b + U(2)])
            p = rf[U(3 * row)]
            v1 = wi * ((p * rate[a]) * rate[a + U(1)] + (p * rate[a + U(2)]) * rate[a + U(3)])
            v2 = wi * ((p * rate[a + U(4)]) * qo)
            c = _add(ri[b + U(3)], v1, acc, touched, c)
            c = _add(ri[b + U(4)], v2, acc, touched, c)
            si += v1
            si += v2
        if by_goal:
            gsum[U(goal[s_id])] += si
    out_w = np.empty(c, dtype=np.float64)  # (_flush without its copy of the ids: read from touched below)
    for j in range(c):
        t = U(touched[U(j)])
        out_w[U(j)] = acc[t]
        acc[t] = 0.0
    z = 0.0 + pairwise_sum(out_w, 0, c)
    if not z > 0:
        return e, np.zeros(0), np.zeros(0), z, True
    for j in range(c):  # (normalised in place, then cut by split: what w / z and split give)
        out_w[U(j)] /= z
    if u >= 0:
        ki, kw, dw = split_systematic(touched[:c], out_w, cut, u)
    else:
        ki, kw, dw = split(touched[:c], out_w, cut)
    return ki, kw, dw, z, True


@njit  # type: ignore[misc]
def closure(
    ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, miss: Any, acc: Any, touched: Any, n_act: int,
    tol: float, floor: float, max_chain: int, goal: Any, gdrop: Any,
) -> tuple[Any, Any, float, Any, Any]:  # fmt: skip
    """:meth:`StepTables.closure` with its mass by action, in one call: the layers of :func:`silent_mass`, each
    cut at ``floor`` by :func:`split_goals` (``floor > 0``; the masses dropped added to ``gdrop`` per goal, where
    not empty), until a layer's mass (numpy's pairwise sum) is at most ``tol`` times the start's or ``max_chain``
    layers, then the start and the layers aggregated in that order (:func:`aggregate`): what
    :meth:`StateIndex._silent_layers` computes with these loops, and the layers' masses by action summed in
    order (``m0 + m1 + ...``, as the recognizer sums them). Returns ``(ids, w, dropped, mass, todo)``: the start
    arrays themselves where no layer moved anything, ``todo`` empty; or, where a layer meets a state not compiled
    yet, that layer's states as ``todo`` (nothing else computed, ``gdrop`` untouched: compile them, call again)."""
    e = np.zeros(0, dtype=np.int64)
    total = 0.0 + pairwise_sum(w, 0, len(w))
    dropped = 0.0
    gd = gdrop.copy()
    parts_i = [ids]
    parts_w = [w]
    cur_i, cur_w = ids, w
    mass = np.zeros(n_act)
    first = True
    tail = True
    for _ in range(max_chain):
        oi, ow, m, ok = silent_mass(cur_i, cur_w, span, rows, rows_i, miss, acc, touched, n_act)
        if not ok:
            return e, ow, 0.0, mass, cur_i.copy()
        if first:
            mass = m
            first = False
        else:
            mass = mass + m
        cur_i, cur_w = oi, ow
        if len(cur_i) == 0:
            tail = False
            break
        if floor > 0:
            ki, kw, dw = split_goals(cur_i, cur_w, floor, goal, gd)
            if len(dw):
                dropped += 0.0 + pairwise_sum(dw, 0, len(dw))
                cur_i, cur_w = ki, kw
        sm = 0.0 + pairwise_sum(cur_w, 0, len(cur_w))
        if sm <= 0:
            tail = False
            break
        parts_i.append(cur_i)
        parts_w.append(cur_w)
        if sm <= tol * total:
            break
    if tail:  # (the last layer not moved on: its mass by action, from its rows: compiled first)
        if _n_new(cur_i, span) > 0:
            return e, cur_w, 0.0, mass, cur_i.copy()
        m = mass_by_action(cur_i, cur_w, span, rows, rows_i, n_act)
        mass = m if first else mass + m
    gdrop[:] = gd
    if len(parts_i) == 1:
        return ids, w, dropped, mass, e
    c = 0
    for j in range(len(parts_i)):
        pi, pw = parts_i[j], parts_w[j]
        for q in range(len(pi)):
            c = _add(pi[q], pw[q], acc, touched, c)
    occ_i, occ_w = _flush(touched, c, acc)
    return occ_i, occ_w, dropped, mass, e


@njit  # type: ignore[misc]
def mass_by_action(ids: Any, w: Any, span: Any, rows: Any, rows_i: Any, n_act: int) -> Any:
    """``Σ w · p`` per action index of the steps of ``ids`` (in row order, as :func:`numpy.bincount`)."""
    out = np.zeros(n_act)
    sp, rf, ri = span.reshape(-1), rows.reshape(-1), rows_i.reshape(-1)
    for i in range(len(ids)):
        s_id = U(ids[U(i)])
        s = sp[SW * s_id]
        wi = w[U(i)]
        for row in range(s, s + sp[SW * s_id + U(1)]):
            out[U(ri[U(6 * row) + U(2)])] += wi * rf[U(3 * row)]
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
def split_systematic(ids: Any, w: Any, threshold: float, u: float) -> tuple[Any, Any, Any]:
    """The states of mass at least ``threshold`` with their masses and, of the others, a systematic sample at
    mass ``threshold``: walking them in the order given, the running sum ``u + Σ w / threshold`` (``u`` in [0, 1))
    keeps the state at which it passes an integer, so each is kept with probability ``w / threshold`` over ``u``
    (the cut is unbiased: a state's expected mass is its mass); the masses of the states not kept. Each in the
    order given; the same floats as the numpy twin (:meth:`StepTables.split_systematic`: ``numpy.cumsum``)."""
    return split_goals(ids, w, threshold, np.zeros(0, dtype=np.int64), np.zeros(0), u)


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
def split_goals(ids: Any, w: Any, threshold: float, goal: Any, gsum: Any, u: float = -1.0) -> tuple[Any, Any, Any]:
    """:func:`split`, the masses below ``threshold`` also added to ``gsum`` per goal (one by one in their order, to
    what ``gsum`` held: ``numpy.add.at``; an empty ``gsum``: no sums); ``u`` in [0, 1): of the states below the
    threshold, :func:`split_systematic`'s sample kept at mass ``threshold`` (the others' masses added to ``gsum``)."""
    sums = len(gsum) > 0
    n = len(w)
    ki = np.empty(n, dtype=np.int64)
    kw = np.empty(n, dtype=np.float64)
    dw = np.empty(n, dtype=np.float64)
    a = 0
    b = 0
    acc = u
    for j in range(n):
        v = w[j]
        if v >= threshold:
            ki[a] = ids[j]
            kw[a] = v
            a += 1
            continue
        if u >= 0:  # (the systematic sample: kept where the running sum passes an integer)
            acc, won = sample_walk(acc, v, threshold)
            if won:
                ki[a] = ids[j]
                kw[a] = threshold
                a += 1
                continue
        dw[b] = v
        b += 1
        if sums:
            gsum[goal[ids[j]]] += v
    return ki[:a], kw[:a], dw[:b]


@njit  # type: ignore[misc]
def goal_give_back(ids: Any, w: Any, goal: Any, gd: Any, total: bool) -> tuple[Any, Any]:
    """``Σ w`` per goal of the states ``ids`` (in the order given, from 0: what :func:`numpy.bincount` gives), then
    ``w`` scaled per goal so that each goal holds its kept mass plus ``gd`` (with ``total``:
    ``gd`` is what the goal held, the kept mass taken off, at least 0; a goal with nothing kept gets nothing): the
    scaled masses and what each goal got back (the numpy path's elementwise operations, in one call)."""
    n = len(ids)
    gi = np.empty(n, dtype=np.int64)  # the goals read once (scattered), then again in order
    kept = np.zeros(len(gd))
    for j in range(n):
        q = U(goal[U(ids[U(j)])])
        gi[U(j)] = q
        kept[q] += w[U(j)]
    back = np.zeros(len(gd))
    scale = np.empty(len(gd))
    for k in range(len(gd)):
        b = max(gd[k] - kept[k], 0.0) if total else gd[k]
        back[k] = b if kept[k] > 0 else 0.0
        scale[k] = (kept[k] + back[k]) / (kept[k] if kept[k] > 0 else 1.0)
    out = np.empty(n)
    for j in range(n):
        out[U(j)] = w[U(j)] * scale[U(gi[U(j)])]
    return out, back


@njit  # type: ignore[misc]
def heaviest(ids: Any, w: Any, k: int) -> tuple[Any, bool]:
    """The positions of the ``k`` heaviest entries of ``(ids, w)`` (``w >= 0``, more than ``k`` entries), by
    weight (descending) then id — what :func:`parc.recognition.compiled.make_belief` takes with
    ``numpy.argpartition`` and ``numpy.lexsort`` — and True; or False where that choice is not unique (the
    ``k``-th heaviest mass equal to the next one: ``argpartition``'s choice among them is its own, left to it)."""
    kk = k + 1
    vals = np.full(kk, -1.0)  # the k + 1 heaviest masses so far, descending, and their positions
    pos = np.full(kk, -1, dtype=np.int64)
    for i in range(len(w)):
        x = w[i]
        if x > vals[kk - 1]:
            p = kk - 1
            while p > 0 and vals[p - 1] < x:
                vals[p] = vals[p - 1]
                pos[p] = pos[p - 1]
                p -= 1
            vals[p] = x
            pos[p] = i
    top = pos[:k].copy()
    if pos[k] < 0 or not vals[k - 1] > vals[k]:
        return top, False
    for a in range(1, k):  # by weight then id (equal weights among the k: the smaller id first)
        b = a
        while b > 0 and (w[top[b - 1]] < w[top[b]] or (w[top[b - 1]] == w[top[b]] and ids[top[b - 1]] > ids[top[b]])):
            top[b - 1], top[b] = top[b], top[b - 1]
            b -= 1
    return top, True


@njit  # type: ignore[misc]
def belief_sums(
    ids: Any, w: Any, goal: Any, finished: Any, n_goals: int, k: int
) -> tuple[float, Any, float, Any, bool]:
    """:func:`parc.recognition.numpy_sums.goal_sums` (the belief's total, P(goal), P(finished)) and, with
    ``k > 0`` and more than ``k`` entries, :func:`heaviest` (else: empty, False)."""
    total, g, fin = goal_sums(ids, w, goal, finished, n_goals)
    if k > 0 and len(w) > k:
        top, ok = heaviest(ids, w, k)
        return total, g, fin, top, ok
    return total, g, fin, np.zeros(0, dtype=np.int64), False
