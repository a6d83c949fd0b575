"""Compiled loops of the bounded recognizer's step over its step tables (numba, the optional ``fast`` extra).

Imported only by :func:`parc.recognition.step_tables.step_kernels` (lazily, when numba imports and
``PARC_KERNELS`` is not ``numpy``). Each function computes what the numpy path of
:class:`~parc.recognition.step_tables.StepTables` computes, with the same floats in the same order: the events
of the emission and of the silent moves one by one in row order (the products ``(p·r1)·r2 + (p·r3)·r4`` and
``w·v``), their sums per state in that order starting from 0 (as :func:`numpy.bincount`), the states of
positive mass in the order they were first met (tests/recognition/test_recognition_bounded.py checks both
paths equal bit for bit). What they save is the numpy path's sort (``unique``) and its fixed costs per call:
one pass over the rows read, a sum and a mark per state id as scratch.
"""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

njit = numba.njit(cache=True, nogil=True)


@njit  # type: ignore[misc]
def _flush(touched: Any, c: int, acc: Any, mark: Any) -> tuple[Any, Any]:
    """The touched states of positive sum, in the order they were first met, with their sums; the scratch
    reset to 0."""
    ids = np.empty(c, dtype=np.int64)
    w = np.empty(c, dtype=np.float64)
    n = 0
    for j in range(c):
        t = touched[j]
        v = acc[t]
        acc[t] = 0.0
        mark[t] = 0
        if v > 0:
            ids[n] = t
            w[n] = v
            n += 1
    return ids[:n], w[:n]


@njit  # type: ignore[misc]
def _add(t: int, v: float, acc: Any, mark: Any, touched: Any, c: int) -> int:
    """``acc[t] += v``, ``t`` listed in ``touched`` the first time it is met; the new count of touched states."""
    if mark[t] == 0:
        mark[t] = 1
        touched[c] = t
        c += 1
    acc[t] += v
    return c


@njit  # type: ignore[misc]
def aggregate(tgt: Any, val: Any, acc: Any, mark: Any) -> tuple[Any, Any]:
    """Sums of ``val`` per state of ``tgt`` (in the order given), the states of positive sum in the order of
    their first appearance."""
    m = len(tgt)
    touched = np.empty(m, dtype=np.int64)
    c = 0
    for i in range(m):
        c = _add(tgt[i], val[i], acc, mark, touched, c)
    return _flush(touched, c, acc, mark)


@njit  # type: ignore[misc]
def emit(
    ids: Any, w: Any, start: Any, n_steps: Any, act: Any, nxt: Any, held: Any, prob: Any,
    r0: Any, r1: Any, r2: Any, r3: Any, x: Any, qo: float, acc: Any, mark: Any,
) -> tuple[Any, Any]:  # fmt: skip
    """:meth:`StepTables.emit` of the symbol whose rates per action are ``r0..r3`` (and ``qo``), aggregated
    (:meth:`StepTables.aggregate`)."""
    total = 0
    for i in range(len(ids)):
        total += 2 * n_steps[ids[i]]
    touched = np.empty(total, dtype=np.int64)
    c = 0
    for i in range(len(ids)):
        s = start[ids[i]]
        wi = w[i]
        for row in range(s, s + n_steps[ids[i]]):
            a = act[row]
            p = prob[row]
            vn = (p * r0[a]) * r1[a] + (p * r2[a]) * r3[a]
            vh = (p * x[a]) * qo
            if vn > 0:
                c = _add(nxt[row], wi * vn, acc, mark, touched, c)
            if vh > 0:
                c = _add(held[row], wi * vh, acc, mark, touched, c)
    return _flush(touched, c, acc, mark)


@njit  # type: ignore[misc]
def silent(
    ids: Any, w: Any, start: Any, n_steps: Any, act: Any, nxt: Any, prob: Any, miss: Any, acc: Any, mark: Any
) -> tuple[Any, Any]:  # fmt: skip
    """:meth:`StepTables.silent`, aggregated (:meth:`StepTables.aggregate`)."""
    total = 0
    for i in range(len(ids)):
        total += n_steps[ids[i]]
    touched = np.empty(total, dtype=np.int64)
    c = 0
    for i in range(len(ids)):
        s = start[ids[i]]
        wi = w[i]
        for row in range(s, s + n_steps[ids[i]]):
            v = prob[row] * miss[act[row]]
            if v > 0:
                c = _add(nxt[row], wi * v, acc, mark, touched, c)
    return _flush(touched, c, acc, mark)


@njit  # type: ignore[misc]
def mass_by_action(ids: Any, w: Any, start: Any, n_steps: Any, act: Any, prob: Any, n_act: int) -> Any:
    """``Σ w · p`` per action index of the steps of ``ids`` (in row order, as :func:`numpy.bincount`)."""
    out = np.zeros(n_act)
    for i in range(len(ids)):
        s = start[ids[i]]
        wi = w[i]
        for row in range(s, s + n_steps[ids[i]]):
            out[act[row]] += wi * prob[row]
    return out
