"""The optimal resampling's threshold ``c`` of ``Σ min(1, w/c) = n``, compiled (numba; imported by
:mod:`parc.recognition.kernels_numba`, which re-exports it): the fixed-point iteration (:func:`_threshold`) and its
faster search with the same bits (:func:`_threshold_fast`, issue 21, round 7)."""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

njit = numba.njit(cache=True, nogil=True)
# reassociated sums (vectorised): only where the bits do not matter (a search whose result is recomputed exactly)
njit_reassoc = numba.njit(cache=True, nogil=True, fastmath={"reassoc"})


@njit  # type: ignore[misc]
def _threshold(w: Any, lo: int, hi: int, n: int) -> float:
    """The ``c`` of ``Σ min(1, w/c) = n`` over ``w[lo:hi]`` (more than ``n`` entries): the fixed-point
    iteration of :func:`parc.recognition.resampling._threshold`, from ``1/n``; with ``n`` heavy
    entries (exact ties), the smallest of them."""
    c = 1.0 / n
    k_prev = -1
    for _ in range(n + 1):
        k = 0
        for i in range(lo, hi):  # the count first (no chain of sums: vectorised), the light mass if needed
            k += w[i] >= c
        if k == k_prev:
            break
        light = 0.0
        for i in range(lo, hi):  # adding 0.0 for a heavy entry leaves the sum's bits as skipping it does
            x = w[i]
            light += 0.0 if x >= c else x
        k_prev = k
        if k >= n:  # n entries of weight >= c (exact ties): keep them, the smallest is the threshold
            c0 = c
            c = np.inf
            for i in range(lo, hi):
                if w[i] >= c0 and w[i] < c:
                    c = w[i]
            break
        c = light / (n - k)
    return c


@njit_reassoc  # type: ignore[misc]
def _count_light(w: Any, lo: int, hi: int, c: float) -> tuple[int, float]:
    """The number of entries of ``w[lo:hi]`` at least ``c`` and the mass of the others, summed in any order
    (vectorised: not the sequential sum's bits, for the search of :func:`_threshold_fast` only)."""
    k = 0
    light = 0.0
    for i in range(np.uint64(lo), np.uint64(hi)):  # (unsigned indices: no wraparound test per access)
        x = w[i]
        k += x >= c
        light += x if x < c else 0.0
    return k, light


# the relative margin around the threshold within which no entry may lie for the fast search's heavy set to be
# the iteration's (their floats differ by ~1e-12 relative; two self-consistent heavy sets differ only by entries
# that close to c)
THRESHOLD_MARGIN = 1e-9


@njit  # type: ignore[misc]
def _threshold_fast(w: Any, lo: int, hi: int, n: int, c0: float) -> float:
    """:func:`_threshold`'s ``c``, bit for bit, with fewer sequential passes: the same fixed point
    ``c = (light mass) / (n - heavy count)`` searched from ``c0`` (any positive start: one step lands at or
    above the solution, the next ones decrease to it) with reassociated (vectorised) sums, then the last step taken
    as the iteration takes it (the light mass summed in order over the heavy set found: the same set gives
    the same bits). Where an entry lies within ``THRESHOLD_MARGIN`` of ``c``, the heavy set reaches ``n``
    (exact ties) or the search does not settle, :func:`_threshold` itself."""
    c = c0 if c0 > 0 and c0 < np.inf else 1.0 / n
    k_prev = -1
    settled = False
    for _ in range(64):
        k, light = _count_light(w, lo, hi, c)
        if k == k_prev:
            settled = True
            break
        if k >= n or not light > 0:
            return _threshold(w, lo, hi, n)
        k_prev = k
        c = light / (n - k)
    if not settled:
        return _threshold(w, lo, hi, n)
    light = 0.0
    for i in range(np.uint64(lo), np.uint64(hi)):  # the iteration's last step over the heavy set {w >= c}
        x = w[i]
        light += 0.0 if x >= c else x
    ce = light / (n - k_prev)
    a = min(c, ce) * (1.0 - THRESHOLD_MARGIN)
    b = max(c, ce) * (1.0 + THRESHOLD_MARGIN)
    near = 0
    for i in range(np.uint64(lo), np.uint64(hi)):
        x = w[i]
        near += (x >= a) & (x <= b)
    if near or not ce > 0:
        return _threshold(w, lo, hi, n)
    return ce
