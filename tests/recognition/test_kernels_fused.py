"""The adapted filter's fused kernels of issue 21's third round, each against the numpy code it replaces:
bit for bit (the same sums in the same order), or, for the explanations' tie-break, as stated."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOISY, kitchen
from parc.plan.noise import NoiseModel
from parc.recognition.adapted import AdaptedFilter
from parc.recognition.compiled import make_belief
from parc.synth.scenarios import sample_scenarios

numba = pytest.importorskip("numba", reason="the compiled kernels need numba (pip install 'parc-robotics[fast]')")

from parc.recognition import kernels as kmod  # noqa: E402


def _warm_filter() -> AdaptedFilter:
    from parc.synth.generator import generate_library

    noise = NoiseModel(mislabeled=0.3, missing=0.1, extraneous=0.1)
    lib = generate_library(noise=noise, n_actions=6, n_goals=4, depth=3, and_branching=4, order_probability=0.5, seed=2)
    f = AdaptedFilter(lib, seed=3, fast=True, n_particles=40, max_enumerated=60)
    for s in sample_scenarios(lib, 6, seed=4):
        f.reset()
        for sym in s.observed:
            f.observe(sym)
    return f


def test_pairwise_sum_and_normalise_have_numpys_bits() -> None:
    k = kmod.kernels()
    rng = np.random.default_rng(0)
    for n in [*range(0, 300), 1000, 1023, 4096, 5233, 8191, 8192, 8193, 16385, 100_000]:
        a = rng.random(n) ** 5
        t, w = k.normalise(a)
        assert k.psum(a) == float(a.sum()) == t
        assert np.array_equal(w, a / float(a.sum()))


def test_belief_sums_are_make_beliefs_reductions() -> None:
    f = _warm_filter()
    cm = f.model
    rng = np.random.default_rng(1)
    for m in sorted({1, 2, 3, 7, min(200, cm.n_states), cm.n_states}):
        ids = np.sort(rng.choice(cm.n_states, m, replace=False)).astype(np.int64)
        w = rng.random(m)
        w[: m // 3] = w[0]  # exact ties too
        w = w / w.sum()
        total, g, fin, top = cm.belief_sums_kernel(ids, w, 3)
        assert total == float(w.sum())
        assert np.array_equal(g, np.bincount(cm.goal[ids], weights=w, minlength=cm.n_goals) / float(w.sum()))
        assert fin == float(w[cm.finished[ids]].sum()) / float(w.sum())
        # the k heaviest by (weight, then id): numpy's order, ties broken by the smaller id
        assert top.tolist() == np.lexsort((ids, -w))[:3].tolist()
        pred = f._prediction()
        a = make_belief(cm, ids, w, pred, n_observations=1, time_ns=None, flags=frozenset(), info={}, top_k=3, explain_k=3)
        b = make_belief(
            cm, ids, w, pred, n_observations=1, time_ns=None, flags=frozenset(), info={}, top_k=3, explain_k=3,
            sums=(total, g, fin, top),
        )
        assert a.probabilities == b.probabilities and a.info == b.info and a.next_actions == b.next_actions
        if len(set(w.tolist())) == m or m <= 3:  # no tie at the boundary: the same explanations
            assert a.explanations == b.explanations


def test_rank_orders_are_lexsorts() -> None:
    f = _warm_filter()
    cm = f.model
    rng = np.random.default_rng(2)
    for _ in range(40):  # the first orders sort and build the ranks; later ones scan them
        m = int(rng.integers(1, cm.n_states))
        ids = np.sort(rng.choice(cm.n_states, m, replace=False)).astype(np.int64)
        ck = cm.canonical_keys(ids)
        assert np.array_equal(cm.goal_order_kernel(ids), np.lexsort((ids, ck, cm.goal[ids])))
        assert np.array_equal(cm.canonical_order_kernel(ids), cm.canonical_order(ids))
    assert cm._n_rank > 0  # the ranks were built and used
    ok, _ = kmod.kernels().rank_order(ids, cm._rank_g, cm._n_rank, cm._rank_slot)
    assert ok and (cm._rank_slot == -1).all()  # the scan leaves its scratch as it found it


def test_emit_by_offsets_is_emit_by_search() -> None:
    f = _warm_filter()
    cm = f.model
    assert cm.sym_off is not None
    occ_i, occ_w = f._occ
    k = kmod.kernels()
    for o in range(cm.n_terminals):
        acc, mark = cm._scratch()
        a = k.emit(occ_i, occ_w, o, cm.start, cm.length, cm.sym, cm.nxt, cm.prob, acc, mark)
        b = k.emit_offsets(occ_i, cm.crank[occ_i], occ_w, o, cm.start, cm.sym_off, cm.nxt, cm.prob, acc, mark)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        c = cm.emit_sparse(occ_i, occ_w, o)
        assert np.array_equal(a[0], c[0]) and np.allclose(a[1], c[1], rtol=1e-14, atol=0)


@pytest.mark.parametrize("stratified", [True, False])
def test_move_conditioned_kernel_draws_what_numpy_draws(stratified: bool) -> None:
    lib = kitchen(NOISY)
    fa = AdaptedFilter(lib, seed=0, fast=True)
    cm = fa.model
    cm.compile_all()
    rng = np.random.default_rng(5)
    n_moved = 0
    for _ in range(30):
        o = int(rng.integers(0, cm.n_terminals))
        folded = cm.folded(np.arange(cm.n_states, dtype=np.int64))[0][:, o + 1]
        cand = np.flatnonzero(folded > 0)
        if not len(cand):
            continue
        anc = rng.choice(cand, int(rng.integers(1, 40))).astype(np.int64)
        seed = int(rng.integers(0, 2**31))
        a = cm.move_conditioned(anc, o, np.random.default_rng(seed), stratified=stratified)
        b = cm.move_conditioned_kernel(anc, o, np.random.default_rng(seed), stratified=stratified)
        assert np.array_equal(a, b)
        n_moved += len(anc)
    assert n_moved > 100


def test_fast_filter_is_unchanged_past_the_cache_bound() -> None:
    """The ranks are rebuilt with the tables: a filter whose tables are rebuilt between observations gives the
    numpy path's beliefs (to rounding) and, seeded, the same beliefs twice."""
    lib = kitchen(NOISY)
    runs = []
    for fast in (True, True, False):
        f = AdaptedFilter(lib, seed=7, fast=fast, n_particles=6, max_cached_states=40)
        out = []
        for s in sample_scenarios(lib, 6, seed=8):
            f.reset()
            out += [f.observe(sym).probabilities for sym in s.observed]
        runs.append(out)
    assert runs[0] == runs[1]
    assert all(a == pytest.approx(b, abs=1e-12) for a, b in zip(runs[0], runs[2], strict=True))


def test_round6_one_call_kernels_are_the_separate_ones() -> None:
    """Issue 21, round 6: touch_predict, resample_ranked, total_top, rows_status and known_keys give what the
    calls they stand for give (the same bits, the same side effects)."""
    f = _warm_filter()
    cm = f.model
    k = kmod.kernels()
    rng = np.random.default_rng(5)
    ids, w = f._ids, f._w
    # the prediction of the population through the folded laws: as prediction_kernel with no occupancy
    cm.ensure_kernel(ids)
    cm._folded_ready(ids)
    lu = cm.last_used.copy()
    status, by_sym, by_act, p_end = k.touch_predict(
        ids, w, lu, cm._tick + 1, cm.length, cm.crank, cm._fold_ok, cm._fold_sym, cm._fold_act, cm.n_terminals
    )
    ref = cm.prediction_kernel(ids[:0], w[:0], ids, w)
    assert status == 0 and np.array_equal(by_sym, ref[0]) and np.array_equal(by_act, ref[1]) and p_end == ref[2]
    assert (lu[ids] == cm._tick + 1).all()
    # resample_ranked: rank_order then resample_plan
    m = min(cm.n_states, 120)
    sub = np.sort(rng.choice(cm.n_states, m, replace=False)).astype(np.int64)
    ws = rng.random(m)
    ws /= ws.sum()
    cm.canonical_keys(sub)
    ok, order = k.rank_order(sub, cm._rank_g, cm._n_rank, cm._rank_slot)
    got = k.resample_ranked(sub, ws, cm._rank_g, cm._n_rank, cm._rank_slot, cm.goal, 10, cm.n_goals)
    assert got[0] == ok
    if ok:
        plan = k.resample_plan(sub, ws, order, cm.goal, 10, cm.n_goals)
        assert all(np.array_equal(a, b) for a, b in zip(got[1:6], plan[:5], strict=True)) and got[6] == plan[5]
        mass, _, _ = k.goal_shares(plan[1], plan[2], 10, cm.n_goals)
        assert got[7] == k._threshold(plan[1], 0, m, 10) and np.array_equal(mass, plan[3])
        u = rng.random(plan[5])
        acc, mark = cm._scratch()
        a_i, a_w = k.resample_finish(*plan[:5], u, acc, mark)
        b_i, b_w = k.resample_finish_from(*plan[:5], u, got[7], acc, mark)
        assert np.array_equal(a_i, b_i) and np.array_equal(a_w, b_w)
    # total_top: belief_sums' total and heaviest entries
    t, top = k.total_top(sub, ws, 3)
    bt, _, _, btop = cm.belief_sums_kernel(sub, ws, 3)
    assert t == bt and top.tolist() == btop.tolist()
    # rows_status: rows_missing, then rows_oversize
    ptr = np.array([4, -1, 7, 9], dtype=np.int32)
    ln = np.array([2, 0, -2, 1], dtype=np.int32)
    for case in ([0, 3], [0, 2], [0, 1, 2], [5]):
        c = np.array(case, dtype=np.int64)
        want = 1 if k.rows_missing(c, ptr) else (2 if k.rows_oversize(c, ln) else 0)
        assert k.rows_status(c, ptr, ln) == want
    # known_keys: ckey[ids] where every key is known
    known, keys = k.known_keys(sub, cm._ck_ok, cm.ckey)
    assert known and np.array_equal(keys, cm.canonical_keys(sub))
    fresh = np.array([len(cm._ck_ok) + 3], dtype=np.int64)
    assert not k.known_keys(fresh, cm._ck_ok, cm.ckey)[0]


def test_sorted_distinct_is_aggregate_of_distinct_ids() -> None:
    """Issue 21, round 7: the resampling's kept entries sorted by a radix sort (``_sorted_distinct``) give
    :func:`aggregate`'s output bit for bit, and fall back to it where ids repeat."""
    k = kmod.kernels()
    rng = np.random.default_rng(3)
    acc, mark = np.zeros(300_000), np.zeros(300_000, dtype=np.int8)
    for m in (0, 1, 5, 700, 3000):
        ids = rng.choice(300_000, m, replace=False).astype(np.int64)
        w = rng.random(m) * (rng.random(m) < 0.9)
        a_i, a_w = k.aggregate(ids, w, acc, mark)
        b_i, b_w = k._sorted_distinct(ids, w, acc, mark)
        assert np.array_equal(a_i, b_i) and np.array_equal(a_w, b_w)
    ids = np.array([5, 9, 5, 2], dtype=np.int64)
    w = np.array([0.1, 0.2, 0.3, 0.4])
    a_i, a_w = k.aggregate(ids, w, acc, mark)
    b_i, b_w = k._sorted_distinct(ids, w, acc, mark)
    assert np.array_equal(a_i, b_i) and np.array_equal(a_w, b_w) and not acc.any() and not mark.any()
