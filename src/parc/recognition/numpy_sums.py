"""numpy's pairwise summation in numba, bit for bit: the one copy the compiled kernels share (the particle
filter's fused step, :mod:`parc.recognition.kernels_step`, and the exact recognizer's block step,
:mod:`parc.recognition.exact_numba`), so that a total computed in a kernel has the bits of ``ndarray.sum``.
Imported only where numba is installed (the ``fast`` extra)."""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

__all__ = ["block_sum", "pairwise_sum"]

njit = numba.njit(cache=True, nogil=True)


@njit  # type: ignore[misc]
def block_sum(a: Any, lo: int, n: int) -> float:
    """One leaf of numpy's pairwise sum (``n <= 128``): 8 accumulators, then the rest in order."""
    if n < 8:
        r = 0.0
        for i in range(lo, lo + n):
            r += a[i]
        return r
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    m = n - (n % 8)
    while i < m:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    r = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        r += a[lo + i]
        i += 1
    return float(r)


@njit  # type: ignore[misc]
def pairwise_sum(a: Any, lo: int, n: int) -> float:
    """numpy's pairwise sum of ``a[lo:lo + n]`` (``DOUBLE_pairwise_sum``: leaves of at most 128 entries,
    halves rounded to multiples of 8 above), so that a total computed here has the bits of ``ndarray.sum``.
    Its recursion unrolled on explicit stacks (numba's cache does not keep recursive functions)."""
    if n <= 128:
        return block_sum(a, lo, n)
    t_lo = np.empty(256, dtype=np.int64)  # tasks: (lo, n) to sum, or n = -1: add the two last values
    t_n = np.empty(256, dtype=np.int64)
    vals = np.empty(128)
    nt, nv = 1, 0
    t_lo[0], t_n[0] = lo, n
    while nt > 0:
        nt -= 1
        a_lo, a_n = t_lo[nt], t_n[nt]
        if a_n < 0:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
        elif a_n <= 128:
            vals[nv] = block_sum(a, a_lo, a_n)
            nv += 1
        else:
            n2 = a_n // 2
            n2 -= n2 % 8
            t_n[nt] = -1  # combine, after the right half, after the left half (on top)
            t_lo[nt + 1], t_n[nt + 1] = a_lo + n2, a_n - n2
            t_lo[nt + 2], t_n[nt + 2] = a_lo, n2
            nt += 3
    return float(vals[0])
