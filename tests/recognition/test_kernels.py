"""The adapted filter's compiled kernels (numba, the ``fast`` extra) against its numpy path, and the
optimal resampling's exact ties (issue 21)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOISY, kitchen
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition.adapted import AdaptedFilter
from parc.recognition.resampling import _allocate, _threshold, optimal
from parc.synth.scenarios import sample_scenarios

numba = pytest.importorskip("numba", reason="the compiled kernels need numba (pip install 'parc-robotics[fast]')")

from parc.recognition import kernels as kmod  # noqa: E402


def _generated() -> PlanLibrary:
    from parc.synth.generator import generate_library

    noise = NoiseModel(mislabeled=0.3, missing=0.1, extraneous=0.1)
    return generate_library(
        noise=noise, n_actions=6, n_goals=4, depth=3, and_branching=4, order_probability=0.5, seed=2
    )


def _pair(lib: PlanLibrary, **kw: object) -> tuple[AdaptedFilter, AdaptedFilter]:
    fast = AdaptedFilter(lib, seed=3, fast=True, **kw)  # type: ignore[arg-type]
    slow = AdaptedFilter(lib, seed=3, fast=False, **kw)  # type: ignore[arg-type]
    assert fast._fast and not slow._fast
    return fast, slow


@pytest.mark.parametrize(
    "kw",
    [
        {"n_particles": 40},  # resampling draws at every step
        {"n_particles": 40, "max_enumerated": 60},  # rows of closures up to 60 states
        {"n_particles": 40, "max_enumerated": 60, "rows": False},  # walked, cut: the Monte Carlo residual too
        {"n_particles": 5000},  # every step exact
        {"n_particles": 40, "max_cached_states": 150},  # tables rebuilt between observations
    ],
)
def test_kernels_give_the_numpy_paths_beliefs_and_populations(kw: dict[str, object]) -> None:
    lib = _generated()
    fast, slow = _pair(lib, **kw)
    n_steps, drawn = 0, 0
    for s in sample_scenarios(lib, 12, seed=4):
        fast.reset()
        slow.reset()
        for sym in s.observed:
            a, b = fast.observe(sym), slow.observe(sym)
            n_steps += 1
            drawn += a.info["n_successors"] > fast._n_target
            assert a.probabilities == pytest.approx(b.probabilities, abs=1e-12)
            assert a.next_actions[0][0] == b.next_actions[0][0]
            assert a.next_actions[0][1] == pytest.approx(b.next_actions[0][1], abs=1e-12)
            assert a.info["log_evidence"] == pytest.approx(b.info["log_evidence"], abs=1e-9)
            pa = dict((repr(x), p) for x, p in fast.population)
            pb = dict((repr(x), p) for x, p in slow.population)
            assert pa.keys() == pb.keys()
            assert all(pa[k] == pytest.approx(pb[k], abs=1e-12) for k in pa)
    assert n_steps > 30
    assert drawn > 0 or kw["n_particles"] == 5000  # the resampling drew (or, at N = 5000, never had to)


def test_kernels_on_the_kitchen_library_with_a_handful_of_particles() -> None:
    lib = kitchen(NOISY)
    fast, slow = _pair(lib, n_particles=3)
    for s in sample_scenarios(lib, 8, seed=5):
        fast.reset()
        slow.reset()
        for sym in s.observed:
            assert fast.observe(sym).probabilities == pytest.approx(slow.observe(sym).probabilities, abs=1e-12)


def test_environment_switches_the_kernels_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(kmod.ENV, "numpy")
    assert not kmod.enabled()
    assert not AdaptedFilter(kitchen(NOISY), seed=0)._fast
    monkeypatch.delenv(kmod.ENV)
    assert kmod.enabled() and AdaptedFilter(kitchen(NOISY), seed=0)._fast


def test_sort_by_goal_is_lexsorts_order_even_on_equal_high_bits() -> None:
    k = kmod.kernels()
    rng = np.random.default_rng(0)
    m = 3000
    ids = np.sort(rng.choice(10**6, m, replace=False)).astype(np.int64)
    goals = rng.integers(0, 9, m).astype(np.int64)
    ck = rng.integers(-(2**63), 2**63 - 1, m, dtype=np.int64)
    ck[100:140] = (ck[100:140] & ~np.int64(0xFFFFFFFF)) | (ck[0] & np.int64(0xFFFFFFFF))  # low halves equal
    ck[200:260] = (ck[5] & ~np.int64(0xFFFFFFFF)) | rng.integers(0, 2**32, 60)  # high halves equal
    goals[200:260] = 3
    ck[300:305] = ck[7]  # whole keys equal: by id
    goals[300:305] = goals[7]
    assert np.array_equal(k.sort_by_goal(ids, goals, ck, 9), np.lexsort((ids, ck, goals)))


def test_aggregate_and_allocation_match_numpy() -> None:
    k = kmod.kernels()
    rng = np.random.default_rng(1)
    acc, mark = np.zeros(50_001), np.zeros(50_001, dtype=np.int8)
    for m, hi in ((10, 50_000), (5000, 50_000), (4000, 6000)):  # radix sort and scan of the marks
        ids = rng.integers(0, hi, m).astype(np.int64)
        w = rng.random(m)
        u, s = k.aggregate(ids, w, acc, mark)
        assert np.array_equal(u, np.unique(ids))
        assert np.array_equal(s, np.bincount(ids, weights=w)[u])  # the same sums, in the same order
        assert not acc.any() and not mark.any()  # the scratch is left zeroed
    for _ in range(200):
        g = int(rng.integers(1, 12))
        count = rng.integers(0, 30, g).astype(np.int64)
        mass = np.where(count > 0, rng.random(g), 0.0) * (rng.random(g) > 0.2)
        n = int(rng.integers(1, 60))
        assert np.array_equal(k.allocate(mass, count, n), _allocate(mass, count, n))


# -- exact ties in the optimal resampling (noticed in issue 21's round 1: ZeroDivisionError) -----------
@pytest.mark.parametrize(
    ("w", "n"),
    [([0.5, 0.5, 0.0], 2), ([1 / 3, 1 / 3, 1 / 3, 0.0, 0.0], 3), ([0.25, 0.25, 0.25, 0.25, 0.0], 4)],
)
def test_optimal_resampling_of_exact_ties_keeps_the_tied_entries(w: list[float], n: int) -> None:
    wa = np.array(w)
    c = _threshold(wa, n)
    assert np.isfinite(c) and c > 0 and np.minimum(1.0, wa / c).sum() == pytest.approx(n)
    idx, wt = optimal(wa, n, np.random.default_rng(0), None)
    assert sorted(idx.tolist()) == [i for i, x in enumerate(w) if x > 0]
    assert wt.sum() == pytest.approx(1.0)
    idx, wt = optimal(wa, n, np.random.default_rng(0), np.zeros(len(w), dtype=np.int64))  # one stratum
    assert sorted(idx.tolist()) == [i for i, x in enumerate(w) if x > 0]
    k = kmod.kernels()
    goals = np.zeros(len(w), dtype=np.int64)
    mass, _, _ = k.goal_shares(wa, goals, n, 1)
    kidx, kwt = k.optimal_by_goal(wa, goals, mass, np.array([n]), np.array([0.5]))
    assert sorted(kidx.tolist()) == sorted(idx.tolist()) and kwt == pytest.approx(wt)


def test_fast_threshold_search_gives_the_iterations_bits() -> None:
    """Issue 21, round 7: ``_threshold_fast`` (vectorised search from any start, then the iteration's last
    step in order) returns the fixed-point iteration's ``c`` bit for bit: spread, tied, sparse and
    near-uniform weights, starts below, at and above the solution."""
    from parc.recognition import kernels_numba as kn

    rng = np.random.default_rng(1)
    for trial in range(800):
        m = int(rng.integers(2, 2500))
        n = int(rng.integers(1, m + 1))
        kind = trial % 4
        if kind == 0:
            w = rng.random(m) ** 8
        elif kind == 1:
            w = np.round(rng.random(m), 2)  # exact ties
        elif kind == 2:
            w = np.where(rng.random(m) < 0.5, 0.0, rng.exponential(size=m))
        else:
            w = np.full(m, 1.0 / m)
            w[: m // 3] *= 3
        w = w / w.sum() if w.sum() > 0 else np.full(m, 1.0 / m)
        ref = kn._threshold(w, 0, m, n)
        for c0 in (1.0 / n, float(rng.random()) * 3 / n, 1e-12, 10.0):
            assert kn._threshold_fast(w, 0, m, n, c0) == ref


def test_kernels_that_fail_on_this_platform_fall_back_to_numpy_with_a_warning(monkeypatch: pytest.MonkeyPatch) -> None:
    import types

    from parc.errors import RecognitionWarning

    def broken(*_: object) -> None:
        raise RuntimeError("no machine code for this CPU")

    monkeypatch.setattr(kmod, "_state", {})
    monkeypatch.setattr(kmod, "_build", lambda: types.SimpleNamespace(aggregate=broken))
    with pytest.warns(RecognitionWarning, match="numpy path"):
        assert kmod.kernels() is None
    assert not kmod.enabled() and not AdaptedFilter(kitchen(NOISY), seed=0)._fast
