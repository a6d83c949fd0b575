"""The exact recognizer's step compiled (numba, the optional ``fast`` extra): one call filters a block of
observations and returns the numbers of every posterior.

The numpy step of :class:`~parc.recognition.exact.ExactRecognizer` is some forty numpy calls per
observation on vectors of a few tens to thousands of states (the emission, the silent closure, the
belief's goal masses, the prediction, the top next actions), and their fixed costs, not the arithmetic,
are its time. :func:`parc.recognition.exact_numba.run_block` does the same operations in one compiled loop
over a block of observations, *in the same order*: the sums of equal states in the order of the
matrix entries (as :func:`numpy.bincount`), every reduction as ``numpy.add.reduce``'s pairwise sum, the
prediction as ``numpy.einsum("ij,j->i")``'s two-lane loop. So the beliefs are the numpy path's bit for
bit (``tests/recognition/test_exact_kernel.py`` compares them on the shipped libraries), and ``parc
recognize``'s output does not depend on which path ran.

:func:`kernel` checks the two sums that depend on numpy's build (the pairwise sum and einsum's loop) against
numpy on this machine, on vectors of many lengths, before it hands the kernel out; a numpy whose loops
differ (another SIMD baseline, a later version) gets the numpy path, which is then the one that gives
numpy's numbers. Without numba, or with ``PARC_KERNELS=numpy`` (the switch of
:mod:`parc.recognition.kernels`), the numpy path runs.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.recognition.compiled import SILENT
from parc.recognition.kernels import ENV, switched_off

__all__ = ["LARGE_LIBRARY", "LONG_STREAM", "ExactTables", "enabled", "kernel", "wanted", "why_not"]

#: Observations a recognizer filters with numpy before it turns to the compiled step (unless ``PARC_KERNELS=numba``):
#: loading numba and the step costs about 1.5 s of CPU (and compiling it, once per installation, about 10 s),
#: more than a short stream's whole recognition; past this many observations the stream is long.
LONG_STREAM = 4096
#: Reachable states from which the compiled step is loaded at once, whatever the stream's length: building the
#: eager tables of such a library takes seconds (1–5 s at 27,064 states, 4–13 s at 75,095), so the load is small
#: beside it, and the step saves 1–2 ms per observation there (2.1 against 3.8 ms at 27,064 states).
LARGE_LIBRARY = 20_000

_state: dict[str, Any] = {}


def wanted(n_seen: int, n_states: int = 0) -> bool:
    """Whether a recognizer that has filtered ``n_seen`` observations over ``n_states`` reachable states should
    use the compiled step now: always with ``PARC_KERNELS=numba`` (where it runs), never with
    ``PARC_KERNELS=numpy``; otherwise on a large library (:data:`LARGE_LIBRARY`), once the stream is long
    (:data:`LONG_STREAM`) or once the step is loaded in this process anyway."""
    mode = os.environ.get(ENV, "").strip().lower()
    if switched_off():
        return False
    if mode == "numba" or n_seen >= LONG_STREAM or n_states >= LARGE_LIBRARY or "k" in _state:
        return kernel() is not None
    return False


def enabled() -> bool:
    """Whether the compiled exact step is in use: numba imports, its sums are numpy's here, and
    ``PARC_KERNELS`` is not ``numpy``."""
    if switched_off():
        return False
    return kernel() is not None


def why_not() -> str:
    """Why the compiled step is not in use ('' when it is)."""
    if off := switched_off():
        return off
    kernel()
    return str(_state.get("why", ""))


def kernel() -> Any:
    """The module of the compiled step (:mod:`parc.recognition.exact_numba`), or None: without numba, or when
    its sums do not reproduce numpy's on this machine (:func:`why_not` says which)."""
    if "k" not in _state:
        k: Any = None
        try:
            from parc.recognition import exact_numba as k
        except ImportError as exc:
            _state["why"] = f"numba is not installed ({exc}; the 'fast' extra)"
            k = None
        else:
            try:
                bad = _mismatch(k)
            except Exception as exc:  # a numba that cannot compile it here: the numpy path
                bad = f"{type(exc).__name__}: {exc}"
            if bad:
                _state["why"] = f"the compiled sums differ from numpy's here ({bad})"
                k = None
        _state["k"] = k
    return _state["k"]


def _mismatch(k: Any) -> str:
    """'' when the kernel's pairwise sum and einsum rows equal numpy's on random vectors of many lengths."""
    rng = np.random.default_rng(20261224)
    for n in (*range(0, 140), 255, 256, 257, 1000, 4099, 8192, 8193, 20_001):
        x = rng.random(n) * rng.choice(np.array([1e-300, 1e-9, 1.0, 1e9]), size=n)
        if float(np.add.reduce(x)) != k.sum_of(x):
            return f"add.reduce of {n} numbers"
    for n in (*range(1, 70), 128, 129, 1000):
        for rows in (1, 5, 21):
            d = rng.random((rows, n)) * (rng.random((rows, n)) < 0.4)
            x = rng.random(n) * rng.choice(np.array([1e-300, 1e-9, 1.0, 1e9]), size=n)
            if not np.array_equal(np.einsum("ij,j->i", d, x), k.einsum_rows(d, x)):
                return f"einsum of a {rows} x {n} matrix"
    return ""


IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


def _lanes(dense: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
    """The nonzero entries of the prediction matrix, per row and per lane of einsum's loop (:func:`~parc.recognition.
    exact_numba._row_dot`), in the order it adds them: within each block of 8 columns, lane 0 takes columns 6, 4, 2,
    0 and lane 1 columns 7, 5, 3, 1; the tail past the last full block alternates, lane 0 first. Returns the
    offsets of (row, lane) segments (``2 * rows + 1``), the columns and the values."""
    rows, n = dense.shape
    r, c = np.nonzero(dense)
    n8 = n - n % 8
    main = c < n8
    block = np.where(main, c // 8, n8 // 8 + (c - n8) // 2)
    lane = np.where(main, (c % 8) % 2, (c - n8) % 2)
    within = np.where(main, 3 - (c % 8) // 2, 0)
    perm = np.lexsort((within, block, lane, r))
    seg = (2 * r + lane)[perm]
    pstart = np.zeros(2 * rows + 1, dtype=np.int64)
    pstart[1:] = np.cumsum(np.bincount(seg, minlength=2 * rows))
    return pstart, np.ascontiguousarray(c[perm], np.int64), np.ascontiguousarray(dense[r[perm], c[perm]], np.float64)


class ExactTables:
    """The flat tables :func:`~parc.recognition.exact_numba.run_block` reads, built once from the
    :class:`~parc.recognition.compiled.SparseModel` (its emission matrices by symbol, its silent moves, its
    dense prediction matrix) and the model's goal and finished flags per state, and the block's output
    arrays (grown to the longest block met)."""

    def __init__(
        self, sp: Any, goal: IntArray, finished: npt.NDArray[np.bool_], n_goals: int, top_k: int, explain_k: int = 0
    ) -> None:
        t = sp.n_terminals
        parts = [sp.groups[o] for o in range(t)]
        self.estart = np.zeros(t + 1, dtype=np.int64)
        self.estart[1:] = np.cumsum([len(r) for r, _, _ in parts])
        cat = (lambda i, dt: np.concatenate([p[i] for p in parts]).astype(dt)) if t else (lambda i, dt: np.zeros(0, dt))
        self.erow, self.ecol, self.evals = cat(0, np.int64), cat(1, np.int64), cat(2, np.float64)
        srow, scol, sval = sp.groups[SILENT] if SILENT in sp.groups else (np.zeros(0), np.zeros(0), np.zeros(0))
        self.srow, self.scol = np.ascontiguousarray(srow, np.int64), np.ascontiguousarray(scol, np.int64)
        self.svals = np.ascontiguousarray(sval, np.float64)
        self.dense = np.ascontiguousarray(sp._dense)
        self.pstart, self.pc, self.pv = _lanes(self.dense)
        # the nonzeros alone where they are few (large libraries); the whole rows, unrolled, where they are not
        self.sparse = bool(len(self.pv) * 4 < self.dense.size)
        self.goal = np.ascontiguousarray(goal[: sp.n], np.int64)
        self.finished = np.ascontiguousarray(finished[: sp.n], np.bool_)
        self.n, self.t, self.n_goals, self.k = sp.n, t, n_goals, max(int(top_k), 0)
        self.ek = max(int(explain_k), 0)
        self.work = np.zeros((4, max(self.n, 1)))
        self._size = 0
        self._grow(64)

    def _grow(self, size: int) -> None:
        k = max(self.k, 1)
        self.z = np.zeros(size)
        self.status = np.zeros(size, dtype=np.int64)
        self.g = np.zeros((size, self.n_goals))
        self.fin = np.zeros(size)
        self.nsup = np.zeros(size, dtype=np.int64)
        self.pend = np.zeros(size)
        self.act_idx = np.zeros((size, k), dtype=np.int64)
        self.act_val = np.zeros((size, k))
        self.sym_idx = np.zeros((size, k), dtype=np.int64)
        self.sym_val = np.zeros((size, k))
        ek = max(self.ek, 1)
        self.top_ids = np.zeros((size, ek), dtype=np.int64)
        self.top_w = np.zeros((size, ek))
        self.top_n = np.zeros(size, dtype=np.int64)
        self.tot = np.zeros(size)
        self._size = size

    def run(self, k_mod: Any, obs: IntArray, b: FloatArray, occ: FloatArray, tol: float, max_chain: int) -> int:
        """Filter ``obs`` from ``(b, occ)`` in place; the outputs are the first ``len(obs)`` rows."""
        if len(obs) > self._size:
            self._grow(max(len(obs), 2 * self._size))
        k_mod.run_block(
            obs, b, occ, self.estart, self.erow, self.ecol, self.evals, self.srow, self.scol, self.svals,
            float(tol), int(max_chain), self.goal, self.finished, self.dense, self.pstart, self.pc, self.pv, self.sparse, self.t, self.k,
            self.z, self.status, self.g, self.fin, self.nsup, self.pend,
            self.act_idx, self.act_val, self.sym_idx, self.sym_val, self.work,
            self.ek, self.top_ids, self.top_w, self.top_n, self.tot,
        )  # fmt: skip
        return len(obs)
