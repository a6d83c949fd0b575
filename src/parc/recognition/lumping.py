"""Forward-equivalent execution states lumped into blocks: the same goal posteriors from fewer states.

Two execution states are *forward-equivalent* (strongly lumpable) when they have the same goal, the same
"finished" flag, the same prediction (their loud events by true action and profile, :class:`~parc.recognition.pruned.PrunedTables`)
and, for every symbol (the silent moves included), the same mass of moves into each block. The forward filter
of the blocks is then the exact forward filter summed over each block's members (for a block ``B'`` and a
symbol ``o``, ``α'(B') = Σ_s α(s) Σ_{u ∈ B'} P(s → u, o) = Σ_B α(B) P(B → B', o)``): the goal posterior,
``p_finished`` and the prediction are the exact ones to rounding, from fewer states. Plan libraries have many
such states: a method with several identical steps in any order reaches a state per choice of which ones were
done (``▸S4[✓a2 ·a2 ·a2]`` and ``▸S4[·a2 ✓a2 ·a2]``); the paper's experiment-2 library with ``--seed 0`` has
27,064 reachable states in 7,230 blocks.

:func:`forward_blocks` finds the coarsest such partition by refinement (the blocks split by their members'
moves into the blocks, until no block splits; each round one 64-bit hash per state and symbol, vectorised) and
then **checks it without hashes**: every member's goal, flag, prediction entries and moves by (symbol, target
block, mass) must be its block's first member's; if the check fails (a hash collision) no state is lumped.
Masses are compared rounded to 1e-13 (sums of the same products in another order).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["forward_blocks"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
Entries = tuple[IntArray, IntArray, FloatArray]

_SCALE = 1e13  # masses compared rounded to this
_M1, _M2, _M3 = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


def _mix(x: npt.NDArray[np.uint64]) -> npt.NDArray[np.uint64]:
    """splitmix64's finaliser (wrapping arithmetic)."""
    x = (x ^ (x >> np.uint64(30))) * _M2
    x = (x ^ (x >> np.uint64(27))) * _M3
    return x ^ (x >> np.uint64(31))


def _row_hash(n: int, rows: IntArray, key: IntArray, mass: FloatArray, salt: int) -> npt.NDArray[np.uint64]:
    """One hash per state of the multiset of its (key, rounded mass) entries (a sum of mixed entries: order-free)."""
    with np.errstate(over="ignore"):
        m = np.round(mass * _SCALE).astype(np.int64).astype(np.uint64)
        h = _mix(_mix(key.astype(np.uint64) + np.uint64(salt) * _M1) ^ m)
        out = np.zeros(n, np.uint64)
        np.add.at(out, rows, h)
    return out


def _by_block(rows: IntArray, cols: IntArray, vals: FloatArray, blk: IntArray, nb: int) -> Entries:
    """A state's entries summed by the block of their target: (state, target block, mass), by (state, block)."""
    key = rows * nb + blk[cols]
    u, inv = np.unique(key, return_inverse=True)
    mass = np.asarray(np.bincount(inv.reshape(-1), weights=vals, minlength=len(u)), np.float64)
    return np.asarray(u // nb, np.int64), np.asarray(u % nb, np.int64), mass


def _shared(blk: IntArray, first: IntArray, n: int, rows: IntArray, cols: IntArray, mass: FloatArray) -> bool:
    """Whether every state's entries (by row, then column, at most one per column) are its block's first
    state's: the same columns with the same rounded masses, in the same number."""
    count = np.bincount(rows, minlength=n)
    start = np.cumsum(count) - count
    ref = first[blk]  # the state each one is compared with
    if not np.array_equal(count, count[ref]):
        return False
    at = np.arange(len(rows)) - start[rows] + start[ref[rows]]  # the same rank in the reference's row
    m = np.round(mass * _SCALE)
    return bool(np.array_equal(cols, cols[at]) and np.array_equal(m, m[at]))


def forward_blocks(
    n: int, goal: IntArray, finished: npt.NDArray[np.bool_], moves: Mapping[int, Entries], pred: Entries,
    max_rounds: int = 200,
) -> IntArray:  # fmt: skip
    """The block of each of the ``n`` states (blocks numbered in the order of their first member), for the
    coarsest forward-equivalence (module docstring). ``moves[o]`` = (state, next state, mass) of each symbol
    ``o`` (the silent moves under their own key), ``pred`` = (state, profile, mass): the prediction's entries,
    at most one per (state, profile). The identity where the check fails."""
    if n == 0:
        return np.zeros(0, np.int64)
    p_own, p_col, p_mass = (np.asarray(a) for a in pred)
    order = np.lexsort((p_col, p_own))
    p_own, p_col = p_own[order].astype(np.int64), p_col[order].astype(np.int64)
    p_mass = np.asarray(p_mass[order], np.float64)
    key = _mix(goal.astype(np.uint64) * _M1 + finished.astype(np.uint64))
    blk = _renumber(key ^ _row_hash(n, p_own, p_col, p_mass, 0))
    nb = int(blk.max()) + 1
    items = [(np.asarray(r, np.int64), np.asarray(c, np.int64), np.asarray(v, np.float64)) for _, (r, c, v) in sorted(moves.items())]
    for _ in range(max_rounds):
        h = _mix(blk.astype(np.uint64) + _M2)
        for salt, (r, c, v) in enumerate(items, start=1):
            br, bc, bm = _by_block(r, c, v, blk, nb)
            h = _mix(h ^ _row_hash(n, br, bc, bm, salt))
        new = _renumber(h)
        n_new = int(new.max()) + 1
        blk = new
        if n_new == nb:
            break
        nb = n_new
    first = np.full(nb, -1, np.int64)
    first[blk[::-1]] = np.arange(n)[::-1]
    ok = bool(np.all(goal == goal[first[blk]])) and bool(np.all(finished == finished[first[blk]]))
    ok = ok and _shared(blk, first, n, p_own, p_col, p_mass)
    for r, c, v in items:
        if not ok:
            break
        ok = _shared(blk, first, n, *_by_block(r, c, v, blk, nb))
    return blk if ok else np.arange(n, dtype=np.int64)


def _renumber(labels: npt.NDArray[Any]) -> IntArray:
    """Labels renumbered in the order of their first occurrence (a block's number follows its first member)."""
    _, first, inv = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    out: IntArray = rank[inv.reshape(-1)]
    return out
