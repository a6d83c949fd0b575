"""numpy's pairwise summation in numba, bit for bit: the one copy the compiled kernels share (the particle
filter's fused step, :mod:`parc.recognition.kernels_step`, and the exact recognizer's block step,
:mod:`parc.recognition.exact_numba`), so that a total computed in a kernel has the bits of ``ndarray.sum``.
Imported only where numba is installed (the ``fast`` extra)."""

from __future__ import annotations

from typing import Any

import numba  # type: ignore[import-untyped,import-not-found,unused-ignore]
import numpy as np

__all__ = ["block_sum", "goal_sums", "pairwise_sum", "pairwise_sum_in", "sparse_pairwise_sum", "sparse_pairwise_sum_in"]

njit = numba.njit(cache=True, nogil=True)


# unsigned offsets: numba adds no negative-index wraparound to an unsigned index, which lets the 8 accumulators run
# ~2x faster (the same additions in the same order: the same bits)
_U = tuple(np.uint64(k) for k in range(9))


@njit  # type: ignore[misc]
def block_sum(a: Any, lo: int, n: int) -> float:
    """One leaf of numpy's pairwise sum (``n <= 128``): 8 accumulators, then the rest in order."""
    u1, u2, u3, u4, u5, u6, u7, u8 = _U[1], _U[2], _U[3], _U[4], _U[5], _U[6], _U[7], _U[8]
    base = np.uint64(lo)
    if n < 8:
        r = 0.0
        for q in range(n):
            r += a[base + np.uint64(q)]
        return r
    r0, r1, r2, r3 = a[base], a[base + u1], a[base + u2], a[base + u3]
    r4, r5, r6, r7 = a[base + u4], a[base + u5], a[base + u6], a[base + u7]
    i = u8
    m = np.uint64(n - (n % 8))
    while i < m:
        j = base + i
        r0 += a[j]
        r1 += a[j + u1]
        r2 += a[j + u2]
        r3 += a[j + u3]
        r4 += a[j + u4]
        r5 += a[j + u5]
        r6 += a[j + u6]
        r7 += a[j + u7]
        i += u8
    r = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    end = np.uint64(n)
    while i < end:
        r += a[base + i]
        i += u1
    return float(r)


@njit  # type: ignore[misc]
def pairwise_sum(a: Any, lo: int, n: int) -> float:
    """numpy's pairwise sum of ``a[lo:lo + n]`` (``DOUBLE_pairwise_sum``: leaves of at most 128 entries,
    halves rounded to multiples of 8 above), so that a total computed here has the bits of ``ndarray.sum``.
    Its recursion unrolled on explicit stacks (numba's cache does not keep recursive functions)."""
    if n <= 128:
        return block_sum(a, lo, n)
    return pairwise_sum_in(a, lo, n, np.empty(256, dtype=np.int64), np.empty(256, dtype=np.int64), np.empty(128))


@njit  # type: ignore[misc]
def pairwise_sum_in(a: Any, lo: int, n: int, t_lo: Any, t_n: Any, vals: Any) -> float:
    """:func:`pairwise_sum` with its stacks given (``t_lo``, ``t_n``: 256 int64, ``vals``: 128 float64), for a
    kernel that sums many vectors per call (an allocation per sum cost ~0.1-0.2 us)."""
    if n <= 128:
        return block_sum(a, lo, n)
    nt, nv = 1, 0  # tasks: (lo, n) to sum, or n = -1: add the two last values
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


@njit  # type: ignore[misc]
def sparse_pairwise_sum(a: Any, n: int, idx: Any, p0: int, p1: int) -> float:
    """:func:`pairwise_sum` of ``a[0:n]`` bit for bit where ``a`` is zero outside the leaves (of that sum's tree
    of halves: :func:`parc.recognition.exact_kernel.leaf_starts`) that hold one of the sorted indices ``idx[p0:p1]`` (every non-zero entry's
    index, or the first index of each leaf holding one): the same tree, a subtree with no listed index
    contributing an exact 0 (what the dense sum of its zeros gives: adding it changes no bit), the leaves with a
    listed index summed as :func:`block_sum` sums them. The cost follows those leaves, not ``n``."""
    if p0 >= p1:
        return 0.0
    if n <= 128:
        return block_sum(a, 0, n)
    return sparse_pairwise_sum_in(a, n, idx, p0, p1, np.empty(256, dtype=np.int64), np.empty(256, dtype=np.int64), np.empty(128))


@njit  # type: ignore[misc]
def sparse_pairwise_sum_in(
    a: Any, n: int, idx: Any, p0: int, p1: int, t_lo: Any, t_n: Any, vals: Any, occ: Any = None
) -> float:
    """:func:`sparse_pairwise_sum` with its stacks given (as :func:`pairwise_sum_in`). ``occ``, where given (an
    array of ``n``), also receives ``a``'s leaves that hold listed entries, added in the pass that sums them (whole
    leaves, in order: a loop the compiler vectorises; ``occ + 0.0`` where ``a`` is zero changes no bit — the exact
    closure's layers, :mod:`parc.recognition.exact_numba`); without it (``None``: the branch compiled away) the
    plain sum."""
    if p0 >= p1:
        return 0.0
    if n <= 128:
        if occ is not None:
            for i in range(np.uint64(n)):
                occ[i] += a[i]
        return block_sum(a, 0, n)
    nt, nv = 1, 0
    t_lo[0], t_n[0] = 0, n
    p = p0
    while nt > 0:
        nt -= 1
        a_lo, a_n = t_lo[nt], t_n[nt]
        if a_n < 0:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
        elif p >= p1 or idx[p] >= a_lo + a_n:
            vals[nv] = 0.0  # no listed entry in this subtree: its dense sum is an exact 0
            nv += 1
        elif a_n <= 128:
            vals[nv] = block_sum(a, a_lo, a_n)
            nv += 1
            hi = a_lo + a_n
            if occ is not None:
                for i in range(np.uint64(a_lo), np.uint64(hi)):
                    occ[i] += a[i]
            while p < p1 and idx[p] < hi:
                p += 1
        else:
            n2 = a_n // 2
            n2 -= n2 % 8
            t_n[nt] = -1
            t_lo[nt + 1], t_n[nt + 1] = a_lo + n2, a_n - n2
            t_lo[nt + 2], t_n[nt + 2] = a_lo, n2
            nt += 3
    return float(vals[0])


@njit  # type: ignore[misc]
def goal_sums(ids: Any, w: Any, goal: Any, finished: Any, n_goals: int) -> tuple[float, Any, float]:
    """The sums :func:`parc.recognition.compiled.make_belief` takes of ``(ids, w)``, with its bits: the total
    (numpy's pairwise sum), ``P(goal)`` (summed in array order, as :func:`numpy.bincount`, over the total) and
    the finished mass (pairwise over the finished entries, over the total). The one copy for the bounded
    recognizer's step and the particle filter's."""
    m = len(w)
    total = 0.0 + pairwise_sum(w, 0, m)
    g = np.zeros(n_goals)
    fw = np.empty(m)
    nf = 0
    for i in range(np.uint64(m)):  # (unsigned indices: no wraparound test per access; ids are never negative)
        s = np.uint64(ids[i])
        x = w[i]
        g[np.uint64(goal[s])] += x
        if finished[s]:
            fw[np.uint64(nf)] = x
            nf += 1
    for j in range(n_goals):
        g[j] = g[j] / total
    return total, g, (0.0 + pairwise_sum(fw, 0, nf)) / total
