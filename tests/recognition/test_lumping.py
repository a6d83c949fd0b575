"""Forward-equivalent states lumped into blocks (recognition/lumping.py): the coarsest partition, checked
without hashes; the pruned step over the blocks is exact at threshold 0 (test_recognition_pruned.py)."""

from __future__ import annotations

import numpy as np
import pytest
from approx_cases import LIBRARIES

from parc.recognition import lumping, pruned
from parc.recognition.exact import ExactRecognizer
from parc.recognition.lumping import forward_blocks
from parc.recognition.pruned import PrunedTables

Entries = tuple[np.ndarray, np.ndarray, np.ndarray]


def _chain(mass_b: float = 0.5) -> tuple[dict[int, Entries], Entries]:
    """States 0..4: 0 moves to 1 or 2 (symbol 0), 1 and 2 both move to 3 (symbol 1, mass ``mass_b`` for 2),
    3 and 4 end (prediction entries alike)."""
    moves = {
        0: (np.array([0, 0]), np.array([1, 2]), np.array([0.5, 0.5])),
        1: (np.array([1, 2]), np.array([3, 3]), np.array([0.5, mass_b])),
    }
    pred = (np.array([0, 1, 2, 3, 4]), np.array([0, 1, 1, 2, 2]), np.array([1.0, 0.5, 0.5, 1.0, 1.0]))
    return moves, pred


def test_equivalent_states_share_a_block_and_others_do_not() -> None:
    moves, pred = _chain()
    goal, fin = np.zeros(5, np.int64), np.zeros(5, np.bool_)
    blk = forward_blocks(5, goal, fin, moves, pred)
    assert blk.tolist() == [0, 1, 1, 2, 2]  # 1 ~ 2 (same moves into the same blocks), 3 ~ 4; numbered by first member
    moves, pred = _chain(mass_b=0.25)
    assert forward_blocks(5, goal, fin, moves, pred).tolist() == [0, 1, 2, 3, 3]
    fin[4] = True  # another flag: another block
    assert forward_blocks(5, goal, fin, *_chain()).tolist() == [0, 1, 1, 2, 3]


def test_a_hash_collision_is_caught_by_the_check(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every hash equal (everything merges in the refinement): the check without hashes refuses, no state lumped."""
    monkeypatch.setattr(lumping, "_row_hash", lambda n, *a: np.zeros(n, np.uint64))
    moves, pred = _chain(mass_b=0.25)
    assert forward_blocks(5, np.zeros(5, np.int64), np.zeros(5, np.bool_), moves, pred).tolist() == [0, 1, 2, 3, 4]


@pytest.mark.skipif(not pruned.available(), reason=f"pruned step off: {pruned.why_not()}")
def test_the_tables_lump_a_noisy_library() -> None:
    """A test library with identical steps in a method: fewer rows than states, each block's members of one goal."""
    sizes = []
    for _, lib in LIBRARIES:
        ex = ExactRecognizer(lib)
        tb = PrunedTables(ex._cm, ex._sp)
        n = ex._sp.n
        assert len(tb.block) == n and tb.n == int(tb.block.max()) + 1 and np.all(tb.block[tb.rep] == np.arange(tb.n))
        assert np.all(ex._cm.goal[:n] == ex._cm.goal[tb.rep[tb.block]])
        sizes.append((tb.n, n))
    assert any(b < n for b, n in sizes), sizes
