"""Issue 21, round 10: the adapted filter's kernels with unsigned indices (no negative-index wraparound test), the
emission rows requested ahead and their span read from the scratch, and the heaviest entries' early test: each
against a plain reference of what it computed before (the same sums in the same order, so the same bits)."""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip("numba", reason="the compiled kernels need numba (pip install 'parc-robotics[fast]')")

from parc.recognition import kernels as kmod  # noqa: E402


def _emit_rows_reference(
    ids: np.ndarray, w: np.ndarray, ptr: np.ndarray, ln: np.ndarray, pool_i: np.ndarray, pool_w: np.ndarray
) -> tuple[list[int], list[float]]:
    """``Σ_x w_x · row(x)`` summed per next state in row order, each row in order; positive sums, sorted by id."""
    acc: dict[int, float] = {}
    for k, s in enumerate(ids.tolist()):
        for e in range(int(ptr[s]), int(ptr[s]) + int(ln[s])):
            j = int(pool_i[e])
            acc[j] = acc.get(j, 0.0) + float(w[k]) * float(pool_w[e])
    keys = sorted(j for j, v in acc.items() if v > 0)
    return keys, [acc[j] for j in keys]


@pytest.mark.parametrize("n_states", [40, 50_000])  # dense scratch (few states) and marked scratch (many)
def test_emit_rows_sums_in_row_order(n_states: int) -> None:
    k = kmod.kernels()
    rng = np.random.default_rng(n_states)
    n_rows = 60
    lens = rng.integers(0, 30, n_rows).astype(np.int32)
    ptr = np.zeros(n_rows, dtype=np.int32)
    pool_i, pool_w, at = [], [], 0
    for r in range(n_rows):  # rows of distinct next states, in the pool one after another (the last at its end)
        ptr[r] = at
        pool_i.extend(rng.choice(n_states, int(lens[r]), replace=False).tolist())
        vals = rng.random(int(lens[r])) ** 3
        vals[rng.random(int(lens[r])) < 0.1] = 0.0  # entries summing to zero stay out
        pool_w.extend(vals.tolist())
        at += int(lens[r])
    pi = np.array(pool_i, dtype=np.int32)
    pw = np.array(pool_w, dtype=np.float64)
    acc, mark = np.zeros(n_states), np.zeros(n_states, dtype=np.int8)
    for trial in range(20):
        m = int(rng.integers(0, n_rows + 1))
        ids = rng.choice(n_rows, m, replace=False).astype(np.int64)  # any order: the sums follow it
        w = rng.random(m)
        if trial % 4 == 0:
            ids = np.sort(ids)
        got_i, got_w = k.emit_rows(ids, w, ptr, lens, pi, pw, acc, mark)
        want_i, want_w = _emit_rows_reference(ids, w, ptr, lens, pi, pw)
        assert got_i.tolist() == want_i
        assert got_w.tobytes() == np.array(want_w, dtype=np.float64).tobytes()
        assert not acc.any() and not mark.any() and not np.signbit(acc).any()  # the scratch left at +0.0


def test_top_k_is_the_lexsort_of_weight_then_id() -> None:
    k = kmod.kernels()
    rng = np.random.default_rng(7)
    for m in (0, 1, 2, 3, 4, 10, 300):
        for kk in (0, 1, 3, 5, 400):
            for ties in (False, True):
                ids = rng.choice(10 * m + 1, m, replace=False).astype(np.int64)
                w = rng.integers(0, 3, m).astype(np.float64) if ties else rng.random(m)
                top = k._top_k(ids, w, kk)
                assert top.tolist() == np.lexsort((ids, -w))[: min(kk, m)].tolist()


def test_radix_order_is_a_stable_argsort() -> None:
    k = kmod.kernels()
    rng = np.random.default_rng(11)
    for m, hi in ((0, 4), (1, 4), (500, 7), (3000, 1 << 20), (3000, 1 << 40)):
        keys = rng.integers(0, hi, m).astype(np.int64)
        bits = max(1, int(hi - 1).bit_length())
        assert k._radix_order(keys, bits).tolist() == np.argsort(keys, kind="stable").tolist()


def test_per_goal_resampling_unchanged_by_unsigned_loops() -> None:
    """``optimal_by_goal_from`` (unsigned loops) against ``optimal_by_goal``'s fixed-point start (``c_all`` = 0) and the
    numpy scheme's kept entries, over weight vectors with ties and goals of one entry."""
    from parc.recognition.resampling import optimal

    k = kmod.kernels()
    rng = np.random.default_rng(13)
    for trial in range(60):
        m = int(rng.integers(2, 400))
        n_goals = int(rng.integers(1, 6))
        goals = np.sort(rng.integers(0, n_goals, m)).astype(np.int64)
        w = rng.random(m) ** 4 if trial % 3 else np.repeat(rng.random(1), m)
        w /= w.sum()
        n = int(rng.integers(1, m))  # (more entries than slots, as the filter calls it)
        c, mass, count, expected = k.goal_shares_c(w, goals, n, n_goals)
        slots = k.allocate(expected, count, n)
        draws = sum(1 for g in range(n_goals) if slots[g] > 0 and mass[g] > 0 and count[g] > slots[g])
        u = rng.random(draws)
        a_i, a_w = k.optimal_by_goal_from(w, goals, mass, slots, u, c)
        b_i, b_w = k.optimal_by_goal_from(w, goals, mass, slots, u, 0.0)
        assert np.array_equal(a_i, b_i) and a_w.tobytes() == b_w.tobytes()
        assert len(a_i) <= max(n, int((mass > 0).sum()))
        assert abs(float(a_w.sum()) - 1.0) < 1e-12
        # each goal keeps its mass exactly (to rounding), as the numpy scheme's strata do
        kept = np.bincount(goals[a_i], weights=a_w, minlength=n_goals)
        idx, wts = optimal(w, n, np.random.default_rng(0), goals)
        assert np.allclose(kept, np.bincount(goals[idx], weights=wts, minlength=n_goals), atol=1e-12)
