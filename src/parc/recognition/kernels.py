"""Compiled kernels of the adapted particle filter's step (numba, the optional ``fast`` extra).

The adapted filter (:mod:`parc.recognition.adapted`) spends its time in three loops over the population's
distinct states, each a few thousand states and a few tens of events per state: the closure under the
missing-action chains, the emission of the observed symbol, and the per-goal optimal resampling. In
numpy each is a chain of some twenty array operations (gathers, sorts, ``bincount``, ``unique``) whose
fixed costs dominate at these sizes; here each is one compiled loop over the flat event tables of
:class:`~parc.recognition.compiled.CompiledModel`, which calls them through its ``*_kernel`` methods (the
tables stay private to that module).

The kernels compute what the numpy path computes, in the same order: sums over equal states are taken in
the order of the events (as :func:`numpy.bincount` does), states come out sorted by id, the resampling
sorts by (goal, canonical key, id) and consumes the same uniforms. The only difference is in how a
few totals are rounded (a sequential sum here, numpy's pairwise sum there): posteriors agree to ~1e-15,
and a seeded run draws the same states except when a uniform falls within rounding of a boundary
(``tests/recognition/test_kernels.py`` checks both paths against each other).

Since issue 21's third round the glue between those loops is compiled too (:mod:`parc.recognition.kernels_step`:
the belief's reductions with numpy's pairwise sums, canonical ranks instead of re-sorting, the resampling in
two calls, the residual's conditioned moves, the prediction), with the same posteriors bit for bit; every
kernel passes a small self-check before the filter uses it.

``numba`` is imported lazily, the first time a filter asks (:func:`enabled`); without it, or with the
environment variable ``PARC_KERNELS=numpy``, the filter keeps its numpy path (same results, slower).
The kernels are compiled on first use and cached on disk by numba (``cache=True``).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import RecognitionWarning

__all__ = ["bootstrap_enabled", "bootstrap_kernels", "enabled", "kernels"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

ENV = "PARC_KERNELS"  # "numpy": never use the compiled kernels; "numba" (or unset): use them when numba imports

_state: dict[str, Any] = {}


def switched_off() -> str:
    """``'PARC_KERNELS=<value>'`` where that switch turns every compiled kernel off (``numpy``, ``python``,
    ``off`` or ``0``), else '': the one reading of the switch, for every compiled part of recognition."""
    value = os.environ.get(ENV, "")
    return f"{ENV}={value}" if value.strip().lower() in ("numpy", "python", "off", "0") else ""


def enabled() -> bool:
    """Whether the compiled kernels are in use: numba imports and ``PARC_KERNELS`` is not ``numpy``."""
    if switched_off():
        return False
    return kernels() is not None


def kernels() -> Any:
    """The module of the compiled kernels (:mod:`parc.recognition.kernels_step`, which holds those of
    :mod:`parc.recognition.kernels_numba` too), or None without numba, or
    when they fail to compile or to pass a small self-check on this platform (with a
    :class:`~parc.errors.RecognitionWarning` naming the error: the numpy path then runs)."""
    if "k" not in _state:
        _state["k"] = _checked(_build, _selfcheck, "particle filter")
    return _state["k"]


def bootstrap_enabled() -> bool:
    """Whether the bootstrap filter's compiled kernels are in use (:func:`bootstrap_kernels` is not None)."""
    return bootstrap_kernels() is not None


def bootstrap_kernels() -> Any:
    """The module of the bootstrap filter's compiled kernels (:mod:`parc.recognition.kernels_bootstrap`), or
    None without numba, with ``PARC_KERNELS=numpy``, or where they fail their self-check (with a
    :class:`~parc.errors.RecognitionWarning`: the numpy path then runs). Loaded on their own: a bootstrap
    filter does not load the adapted filter's kernels (about 2 s of a cold start)."""
    if switched_off():
        return None
    if "b" not in _state:
        _state["b"] = _checked(_import_bootstrap, _selfcheck_bootstrap, "bootstrap filter")
    return _state["b"]


def _import_bootstrap() -> Any:
    from parc.recognition import kernels_bootstrap

    return kernels_bootstrap


def _checked(load: Callable[[], Any], selfcheck: Callable[[Any], None], what: str) -> Any:
    """The module ``load`` gives where it imports and passes ``selfcheck``; None without numba (ImportError) or
    where it fails (a numba that cannot compile the kernels here: a :class:`~parc.errors.RecognitionWarning`
    says so, and the numpy path runs)."""
    try:
        k = load()
    except ImportError:
        return None
    try:
        selfcheck(k)
    except Exception as exc:
        warnings.warn(
            f"the compiled kernels of the {what} failed ({type(exc).__name__}: {exc}); "
            f"using the numpy path (same results, slower; set {ENV}=numpy to silence this)",
            RecognitionWarning,
            stacklevel=3,
        )
        return None
    return k


def _selfcheck_bootstrap(b: Any) -> None:
    """Each bootstrap kernel once on a tiny model whose answer is known (compiles them, or loads the cache)."""
    # state 0: silent to 1 (p .5) or emit symbol 0 to 2 (p .5); state 1: emits 1 to 2; shifted cumulative keys
    sym = np.array([-2, 0, 1], dtype=np.int64)
    act = np.array([0, 0, 1], dtype=np.int64)
    nxt = np.array([1, 2, 2], dtype=np.int64)
    key = np.array([0.5, 1.0, 2.0])
    rank = np.array([0, 1, 2], dtype=np.int64)  # (the compile ranks, CompiledModel.crank)
    cnt, seen = np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int64)
    out = np.full(3, -1, dtype=np.int64)
    cur = np.array([0, 0, 1], dtype=np.int64)
    start, length = np.array([0, 2, 3], dtype=np.int64), np.array([2, 1, 0], dtype=np.int64)
    lu = np.zeros(3, dtype=np.int64)
    st, nc, nl = b.advance_round(
        cur, np.arange(3), np.array([0.5, 0.5, 0.5]), True, start, length, lu, 7, key, rank, sym, nxt, out, cnt, seen
    )
    # (0 + .5) / 2 = .25 -> event 0 (silent), (1 + .5) / 2 = .75 -> event 1, 1 + .5 -> event 2
    surv = b.survivors(np.array([1, 2, -1, 1], dtype=np.int64), 0, sym, nxt)
    ids, w = b.distinct_counts(np.array([2, 0, 2], dtype=np.int64), cnt)
    by_sym, by_act, end = b.emission_counts(np.array([1, 2, -1], dtype=np.int64), sym, act, 2)
    if (
        st != 0
        or lu.tolist() != [7, 7, 0]
        or out.tolist() != [-1, 1, 2]
        or (nc.tolist(), nl.tolist()) != ([1], [0])
        or surv.tolist() != [2, 2]
        or (ids.tolist(), w.tolist()) != ([0, 2], [1.0, 2.0])
        or (by_sym.tolist(), by_act.tolist(), end) != ([1.0, 1.0], [1.0, 1.0], 0.0)
        or cnt.any()
        or seen.any()
    ):
        msg = "the bootstrap kernels gave wrong answers on the self-check"
        raise RuntimeError(msg)


def _build() -> Any:  # pragma: no cover - exercised through the filters when numba is installed
    from parc.recognition import kernels_step  # the fused kernels, and kernels_numba's under their names

    return kernels_step


def _selfcheck(k: Any) -> None:
    """Every kernel once on a tiny input whose answer is known (compiles them, or loads numba's cache)."""
    acc, mark = np.zeros(8), np.zeros(8, dtype=np.int8)
    u, s = k.aggregate(np.array([3, 1, 3], dtype=np.int64), np.array([0.25, 0.5, 0.25]), acc, mark)
    if u.tolist() != [1, 3] or s.tolist() != [0.5, 0.5] or acc.any() or mark.any():
        msg = f"aggregate gave {u.tolist()}, {s.tolist()}"
        raise RuntimeError(msg)
    # one state (0) with a silent move to 1 (p .5) and an emission of symbol 0 to 2 (p .5); 1 emits 0 to 2
    # (the events' symbols and next states in the filters' compact dtypes, CompiledModel(compact=True): the
    # kernels are loaded in the specializations the filters call, not in a second one only this check uses,
    # which held ~10 MB of compiled code; issue 21, round 9)
    start = np.array([0, 2, 3], dtype=np.int64)
    length = np.array([2, 1, 0], dtype=np.int64)
    n_silent = np.array([1, 0, 0], dtype=np.int64)
    sym = np.array([-2, 0, 0], dtype=np.int16)
    nxt = np.array([1, 2, 2], dtype=np.int32)
    prob = np.array([0.5, 0.5, 1.0])
    ids, w = np.array([0], dtype=np.int64), np.array([1.0])
    st, oi, ow, ri, _ = k.closure(ids, w, 1e-12, 100, 10, start, length, n_silent, nxt, prob, acc, mark)
    ei, ew = k.emit(oi, ow, 0, start, length, sym, nxt, prob, acc, mark)
    if (
        st != 0
        or oi.tolist() != [0, 1]
        or ow.tolist() != [1.0, 0.5]
        or len(ri)
        or ei.tolist() != [2]
        or ew.tolist() != [1.0]
    ):
        msg = f"closure / emit gave {oi.tolist()}, {ow.tolist()}, {ei.tolist()}, {ew.tolist()}"
        raise RuntimeError(msg)
    g = np.array([1, 0, 1, 0], dtype=np.int64)
    order = k.sort_by_goal(np.arange(4, dtype=np.int64), g, np.array([5, -7, -9, 2], dtype=np.int64), 2)
    if order.tolist() != [1, 3, 2, 0]:
        msg = f"sort_by_goal gave {order.tolist()}"
        raise RuntimeError(msg)
    wt = np.array([0.4, 0.1, 0.3, 0.2])[order]
    mass, count, expected = k.goal_shares(wt, g[order], 2, 2)
    slots = k.allocate(expected, count, 2)
    idx, out = k.optimal_by_goal(wt, g[order], mass, slots, np.array([0.5, 0.5]))
    pred = k.predict(np.array([0], dtype=np.int64), np.array([2.0]), np.ones((1, 3)))
    if abs(float(out.sum()) - 1.0) > 1e-12 or len(idx) > 2 or pred.tolist() != [2.0, 2.0, 2.0]:
        msg = f"optimal_by_goal / predict gave {idx.tolist()}, {out.tolist()}, {pred.tolist()}"
        raise RuntimeError(msg)
    _selfcheck_fused(k, start, length, sym, nxt, prob, acc, mark)


def _selfcheck_fused(k: Any, start: Any, length: Any, sym: Any, nxt: Any, prob: Any, acc: Any, mark: Any) -> None:
    """The fused kernels of :mod:`parc.recognition.kernels_step` once each, on the tiny model above."""
    x = np.arange(1.0, 301.0)
    t, xn = k.normalise(x)
    if t != float(x.sum()) or not np.array_equal(xn, x / t):
        msg = f"normalise gave {t}"
        raise RuntimeError(msg)
    ids = np.array([0, 1, 2], dtype=np.int64)
    w = np.array([0.25, 0.5, 0.25])
    goal, fin = np.array([0, 1, 1], dtype=np.int64), np.array([False, False, True])
    tot, g, f, top = k.belief_sums(ids, w, goal, fin, 2, 2)
    ok, order = k.rank_order(ids, np.array([2, 0, 1], dtype=np.int64), 3, np.full(3, -1, dtype=np.int64))
    plan = k.resample_plan(ids, w, order, goal, 2, 2)
    pi, pw = k.resample_finish(*plan[:5], np.full(plan[5], 0.5), acc, mark)
    sym_off = np.array([[0, 0, 1, 2, 2], [0, 0, 0, 1, 1], [0, 0, 0, 0, 0]], dtype=np.int32)  # T = 2
    zero = np.array([0], dtype=np.int64)  # (state 0, compile rank 0)
    ei, ew = k.emit_offsets(zero, zero, np.array([1.0]), 0, start, sym_off, nxt, prob, acc, mark)
    fold = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    st, ev = k.move_step(
        np.array([0], dtype=np.int64), 0, np.array([0.75]), True, False, start, length, sym, nxt, prob, fold,
        np.ones(3, dtype=np.bool_), np.arange(3, dtype=np.int64),
    )
    n_new = k.touch(ids, np.zeros(3, dtype=np.int64), 1, length) + k.n_unfolded(ids, np.ones(2, dtype=np.bool_))
    by_sym, _, p_end = k.prediction(ids, w, np.ones((3, 5)), ids[:1], w[:1], np.ones((3, 3)), np.ones((3, 2)), 2)
    n_silent = np.array([1, 0, 0], dtype=np.int64)
    done, lens, ri, rw, need = k.build_rows(
        np.array([0], dtype=np.int64), 0, 1e-12, 10, 100, 0.0, start, length, n_silent, sym, nxt, prob, acc, mark
    )
    ptr, ln = np.array([0, -1, -1], dtype=np.int32), np.array([1, 0, 0], dtype=np.int32)
    pool_i = ri.astype(np.int32)  # (the memo's pool: int32 state ids)
    ri2, rw2 = k.emit_rows(np.array([0], dtype=np.int64), np.array([0.5]), ptr, ln, pool_i, rw, acc, mark)
    if (done, lens.tolist(), ri.tolist(), rw.tolist(), len(need)) != (1, [1], [2], [1.0], 0) or (
        ri2.tolist(),
        rw2.tolist(),
    ) != ([2], [0.5]):
        msg = "the emission-row kernels gave wrong answers on the self-check"
        raise RuntimeError(msg)
    if (
        (tot, g.tolist(), f, top.tolist()) != (1.0, [0.25, 0.75], 0.25, [1, 0])
        or not ok
        or order.tolist() != [1, 2, 0]
        or abs(float(pw.sum()) - 1.0) > 1e-12
        or len(pi) > 3
        or (ei.tolist(), ew.tolist()) != ([2], [0.5])
        or st != 0
        or ev.tolist() != [1]
        or n_new != 1
        or by_sym.tolist() != [1.25, 1.25]
        or p_end != 1.25
    ):
        msg = "the fused kernels gave wrong answers on the self-check"
        raise RuntimeError(msg)
