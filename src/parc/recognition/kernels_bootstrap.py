"""The compiled kernels of the paper's bootstrap filter's step (numba; imported only by
:func:`parc.recognition.kernels.bootstrap_kernels`).

:class:`~parc.recognition.bootstrap.BootstrapFilter` moves N equal particles (N = 1000 by default) through the
flat event tables of :class:`~parc.recognition.compiled.CompiledModel`: keep those whose drawn emission is the
observation, refill, draw every particle's next emission (following the silent moves), count the population
per state and the drawn emissions per symbol. In numpy each of these is a chain of 5–15 array calls whose fixed
costs (~1 µs each) dominate at a thousand particles; here each is one loop, called by the model's
``*_bootstrap`` methods (the tables stay private to that module).

The same events, floats and uniforms as the numpy path (``tests/recognition/test_kernels_bootstrap.py``): the
stratified uniform of the ``j``-th of the ``c`` particles of one state (in population order) is ``(j + U) / c``
as there, the event is the same binary search in the shifted cumulative keys, and the counts are integers
(exact in any order), so a seeded run gives the same posteriors bit for bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from parc.recognition.kernels_numba import njit

SILENT = -2  # compiled.SILENT (a silent move: missing action, or a hand-over to a new goal)


@njit  # type: ignore[misc]
def advance_round(
    cur: Any,
    live: Any,
    u: Any,
    stratified: bool,
    start: Any,
    length: Any,
    last_used: Any,
    tick: int,
    key: Any,
    rank: Any,
    sym: Any,
    nxt: Any,
    out: Any,
    cnt: Any,
    seen: Any,
) -> tuple[int, Any, Any]:
    """One round of :meth:`CompiledModel.advance`: one event per particle of the compiled states ``cur``
    (``live``: their positions in ``out``), drawn with the uniforms ``u`` (stratified per state as
    :meth:`CompiledModel.draw` does); emissions are written to ``out``, the silent moves' next states and
    positions returned (the next round's ``cur`` and ``live``) after a status 0. First ``last_used[cur] =
    tick`` (what :meth:`CompiledModel.ensure` records); status 1, nothing drawn, where a state of ``cur`` is not
    compiled yet (the caller compiles them and calls again with the same uniforms). ``cnt``, ``seen``: zeroed
    per-state scratch, left zeroed. (The uniforms come from the caller: numba can draw from a
    :class:`numpy.random.Generator` itself, the same stream, but unboxing one costs ~40 µs a call.)

    The event is numpy's ``searchsorted(key, rank[s] + u, side="right")`` over all the keys, searched in the
    state's own segment only (the keys before it are at most ``rank[s]``, those after it above
    ``rank[s] + 1``): the same index, in a few cache lines instead of the whole table; where rounding
    takes ``rank[s] + u`` up to ``rank[s] + 1`` (``u`` within one ulp of the state's rank below 1), the
    segment's last event instead of the next state's first."""
    n = len(cur)
    todo = 0
    for s in cur:
        last_used[s] = tick
        if length[s] < 0:
            todo += 1
    if todo:
        return 1, cur[:0], live[:0]
    x = np.empty(n)
    if stratified and n > 1:
        for i in range(n):
            cnt[cur[i]] += 1
        for i in range(n):
            s = cur[i]
            j = seen[s]
            seen[s] = j + 1
            x[i] = rank[s] + (j + u[i]) / cnt[s]
        for i in range(n):
            s = cur[i]
            cnt[s] = 0
            seen[s] = 0
    else:
        for i in range(n):
            x[i] = rank[cur[i]] + u[i]
    ev = np.empty(n, dtype=np.int64)
    for i in range(n):
        s = cur[i]
        lo = start[s]
        hi = lo + length[s]
        last = hi - 1
        xi = x[i]
        while lo < hi:
            mid = (lo + hi) >> 1
            if key[mid] <= xi:
                lo = mid + 1
            else:
                hi = mid
        ev[i] = lo if lo <= last else last
    n_silent = 0
    for i in range(n):
        if sym[ev[i]] == SILENT:
            n_silent += 1
    nc = np.empty(n_silent, dtype=np.int64)
    nl = np.empty(n_silent, dtype=np.int64)
    k = 0
    for i in range(n):
        e = ev[i]
        if sym[e] == SILENT:
            nc[k] = nxt[e]
            nl[k] = live[i]
            k += 1
        else:
            out[live[i]] = e
    return 0, nc, nl


@njit  # type: ignore[misc]
def survivors(drawn: Any, o: int, sym: Any, nxt: Any) -> Any:
    """The next states of the particles whose drawn emission (flat event index; -1: none) is ``o``, in
    population order."""
    m = 0
    for e in drawn:
        if e >= 0 and sym[e] == o:
            m += 1
    out = np.empty(m, dtype=np.int64)
    k = 0
    for e in drawn:
        if e >= 0 and sym[e] == o:
            out[k] = nxt[e]
            k += 1
    return out


@njit  # type: ignore[misc]
def distinct_counts(pop: Any, cnt: Any) -> tuple[Any, Any]:
    """``numpy.unique(pop, return_counts=True)`` (sorted distinct ids, their counts as floats); ``cnt``:
    zeroed per-state scratch, left zeroed."""
    nd = 0
    for s in pop:
        if cnt[s] == 0:
            nd += 1
        cnt[s] += 1
    ids = np.empty(nd, dtype=np.int64)
    k = 0
    for s in pop:
        if cnt[s] > 0:
            ids[k] = s
            k += 1
            cnt[s] = -cnt[s]  # met: negative until read back below
    ids.sort()
    w = np.empty(nd)
    for i in range(nd):
        s = ids[i]
        w[i] = -cnt[s]
        cnt[s] = 0
    return ids, w


@njit  # type: ignore[misc]
def emission_counts(drawn: Any, sym: Any, act: Any, t: int) -> tuple[Any, Any, float]:
    """The drawn emissions per symbol, per true action behind them, and "the stream ends" (as floats);
    an index -1 (no emission drawn) counts nowhere."""
    by_sym = np.zeros(t)
    by_act = np.zeros(t)
    end = 0.0
    for e in drawn:
        if e < 0:
            continue
        s = sym[e]
        if s >= 0:
            by_sym[s] += 1.0
        elif s == -1:
            end += 1.0
        a = act[e]
        if a >= 0:
            by_act[a] += 1.0
    return by_sym, by_act, end

