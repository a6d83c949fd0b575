"""Particle filter: convergence to the exact posterior, noise inside particles, rebuilds, anytime, bounds."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from conftest import NOISY, kitchen, tv, two_goals
from parc.plan.execution import ExecutionModel
from parc.plan.library import PlanLibrary, PlanLibraryWarning, Rule
from parc.plan.noise import NoiseModel
from parc.recognition import (
    FLAG_REBUILT,
    FLAG_UNEXPLAINED,
    FLAG_UNKNOWN_SYMBOL,
    ExactRecognizer,
    GoalRecognizer,
    ParticleFilterRecognizer,
    RecognitionWarning,
    recognize,
)
from parc.synth.scenarios import sample_scenarios


@pytest.mark.parametrize(("stratified", "bound"), [(True, 4.0), (False, 11.0)])
def test_posterior_converges_to_the_exact_one(stratified: bool, bound: float) -> None:
    """The oracle test: PF goal shares → exact P(goal | o_1..t) as N grows.

    Tolerance: the PF error scales as 1/sqrt(effective sample size) and the effective size at a step is
    about its number of survivors (as low as 4 % of N on these traces). Measured on this library and
    these traces over 30 seeds x 21 steps, total variation x sqrt(N) at N = 20,000 has median 0.08,
    99th percentile 1.5 and maximum 2.4 with stratified draws (the default), and median 0.7, 99th
    percentile 6.5, maximum 9.4 with independent draws; ``bound``/sqrt(N) sits above each maximum. The
    error shrinks with N, so the mean error at N = 20,000 must be well under a third of that at N = 500
    (ratio expected ≥ sqrt(40) ≈ 6.3). The seeds are fixed, so the test is deterministic.
    """
    lib = kitchen(NOISY)
    traces = [s.observed for s in sample_scenarios(lib, 6, seed=3)]
    exact = ExactRecognizer(lib)
    ref = [[b.probabilities for b in recognize(exact, t)] for t in traces]
    mean_tv = {}
    for n in (500, 20_000):
        tvs = []
        for seed in range(3):
            pf = ParticleFilterRecognizer(lib, n_particles=n, seed=seed, stratified=stratified)
            for t, r in zip(traces, ref, strict=True):
                tvs += [tv(b.probabilities, q) for b, q in zip(recognize(pf, t), r, strict=True)]
        mean_tv[n] = float(np.mean(tvs))
        if n == 20_000:
            assert max(tvs) < bound / np.sqrt(n)
    assert mean_tv[20_000] < mean_tv[500] / 3


def test_next_action_prediction_converges() -> None:
    lib = kitchen(NOISY)
    trace = ["e", "c", "d"]
    ex = recognize(ExactRecognizer(lib, top_k=5), trace)[-1]
    pf = recognize(ParticleFilterRecognizer(lib, n_particles=20_000, seed=5, top_k=5), trace)[-1]
    for mine, ref in ((pf.next_actions, ex.next_actions), (pf.next_symbols, ex.next_symbols)):
        d = dict(mine)
        for s, p in ref:
            assert d.get(s, 0.0) == pytest.approx(p, abs=0.03)


def test_prior_before_any_observation() -> None:
    pf = ParticleFilterRecognizer(kitchen(), n_particles=1000, seed=0)
    assert isinstance(pf, GoalRecognizer)
    b = pf.belief
    assert b.n_observations == 0
    assert b.probabilities == pytest.approx((0.5, 0.3, 0.2), abs=1e-3)  # stratified start
    assert {s for s, _ in b.next_actions} <= {"c", "d", "e"} and b.next_actions


def test_mislabel_noise_is_emitted_by_particles() -> None:
    """'z' belongs to no plan: only a mislabeled emission explains it (the authors' code has none)."""
    with pytest.warns(PlanLibraryWarning, match="unreachable"):
        lib = PlanLibrary(
            ("a", "b", "c", "z"),
            ("X", "Y"),
            ("X", "Y"),
            (Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("a", "c"), ((0, 1),))),
            noise=NoiseModel(mislabeled=0.3),
        )
    pf = ParticleFilterRecognizer(lib, n_particles=2000, seed=1)
    b = pf.observe("z")
    assert FLAG_REBUILT not in b.flags and b.info["survivors"] > 100  # ≈ 2000 · 0.3 / 3 = 200
    assert pf.observe("b").top_goal == "X"


def test_extraneous_noise_does_not_crash_and_holds_the_pending_action() -> None:
    lib = kitchen(NoiseModel(extraneous=0.3, missing=0.1))
    pf = ParticleFilterRecognizer(lib, n_particles=500, seed=2)
    for s in sample_scenarios(lib, 20, seed=4):
        for b in recognize(pf, s.observed):
            assert sum(b.probabilities) == pytest.approx(1.0)
    pf.reset()
    pf.observe("e")
    assert any(state[2] >= 0 for state, _ in pf.population)  # some particles hold a pending action


def test_no_match_rebuilds_consistently_with_the_history() -> None:
    """A lone particle that drew the wrong symbol is rebuilt through its state's emission law."""
    lib = kitchen(NoiseModel(mislabeled=0.2))
    ex = ExactRecognizer(lib)
    for seed in range(5):
        pf = ParticleFilterRecognizer(lib, n_particles=1, seed=seed, proposal="bootstrap")
        drawn = pf.belief.next_symbols[0][0]  # the one particle's emitted symbol
        other = next(t for t in lib.terminals if t != drawn)
        b = pf.observe(other)
        assert FLAG_REBUILT in b.flags and FLAG_UNEXPLAINED not in b.flags
        assert b.info["survivors"] == 0 and sum(b.probabilities) == 1.0
        ((state, _),) = pf.population
        assert ex.belief.probability(lib.goals[state[0]]) > 0  # a state consistent with the history
    # with many particles the rebuilt population follows the conditioned law: mostly no rebuild at all
    pf = ParticleFilterRecognizer(lib, n_particles=2000, seed=0, proposal="bootstrap")
    assert FLAG_REBUILT not in pf.observe("b").flags


def test_impossible_observation_keeps_the_population() -> None:
    pf = ParticleFilterRecognizer(two_goals(), n_particles=100, seed=0, proposal="bootstrap")
    b = pf.observe("c")
    assert {FLAG_REBUILT, FLAG_UNEXPLAINED} <= b.flags
    assert sum(b.probabilities) == pytest.approx(1.0)
    assert pf.observe("a").top_goal == "X"


def test_unknown_symbol_is_uninformative() -> None:
    pf = ParticleFilterRecognizer(kitchen(NOISY), n_particles=300, seed=0)
    before = pf.observe("e")
    with pytest.warns(RecognitionWarning, match="not a terminal"):
        b = pf.observe("Hold(unicorn)")
    assert FLAG_UNKNOWN_SYMBOL in b.flags and b.probabilities == before.probabilities
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pf.observe("Hold(unicorn)")
    assert FLAG_UNKNOWN_SYMBOL not in pf.observe("a").flags


def test_seeded_runs_are_reproducible() -> None:
    lib = kitchen(NOISY)
    trace = ["e", "d", "c", "d", "a", "b"]
    a = recognize(ParticleFilterRecognizer(lib, n_particles=400, seed=7), trace)
    pf = ParticleFilterRecognizer(lib, n_particles=400, seed=7)
    b = recognize(pf, trace)
    c = recognize(pf, trace)  # reset() restarts the seeded stream
    assert [x.to_dict() for x in a] == [x.to_dict() for x in b] == [x.to_dict() for x in c]
    d = recognize(ParticleFilterRecognizer(lib, n_particles=400, seed=8), trace)
    assert [x.probabilities for x in a] != [x.probabilities for x in d]


def test_sequential_goals_keep_the_filter_alive() -> None:
    lib = two_goals(NoiseModel(mislabeled=0.05))
    pf = ParticleFilterRecognizer(lib, n_particles=1000, seed=3, sequential_goals=True)
    beliefs = recognize(pf, ["a", "b", "b", "c", "a", "b"])
    assert [b.top_goal for b in beliefs] == ["X", "X", "Y", "Y", "X", "X"]
    assert not any(FLAG_REBUILT in b.flags for b in beliefs)


@pytest.mark.slow
def test_memory_stays_bounded_on_an_endless_stream() -> None:
    """A recursive library in sequential mode has unboundedly many states: the tables are rebuilt."""
    lib = PlanLibrary(
        ("stir", "pour", "sip"),
        ("Tea", "Stir"),
        ("Tea",),
        (
            Rule("Tea", ("pour", "Stir", "sip"), ((0, 1), (1, 2))),
            Rule("Stir", ("stir", "Stir"), ((0, 1),), probability=0.9),
            Rule("Stir", ("stir",), probability=0.1),
        ),
        noise=NoiseModel(mislabeled=0.1, missing=0.05, extraneous=0.05),
    )
    pf = ParticleFilterRecognizer(lib, n_particles=200, seed=0, sequential_goals=True, max_cached_states=300)
    stream = ["pour"] + ["stir"] * 150 + ["sip"]
    peak = 0
    for s in stream * 2:
        b = pf.observe(s)
        peak = max(peak, pf._cm.n_states)
    assert peak < 300 + 200 * 40  # the bound plus at most one step of new states
    assert pf._cm.generation > 0  # the tables were rebuilt at least once
    assert b.top_goal == "Tea" and sum(b.probabilities) == pytest.approx(1.0)


@pytest.mark.slow
def test_tables_saturate_on_a_finite_library() -> None:
    lib = kitchen(NOISY)
    pf = ParticleFilterRecognizer(lib, n_particles=300, seed=1, sequential_goals=True)
    rng = np.random.default_rng(0)
    stream = rng.choice(lib.terminals, 3000).tolist()
    for s in stream[:1500]:
        pf.observe(s)
    n = pf._cm.n_states
    for s in stream[1500:]:
        pf.observe(s)
    assert pf._cm.n_states == n <= ExactRecognizer(lib).n_reachable


def test_time_budget_adapts_the_population() -> None:
    lib = kitchen(NOISY)
    pf = ParticleFilterRecognizer(lib, n_particles=5000, budget_ms=0.001, min_particles=40, seed=0)
    for s in ["e", "d", "c", "a"]:
        b = pf.observe(s)
    assert b.info["n_particles"] == 40  # an impossible budget drives it to the floor
    big = ParticleFilterRecognizer(lib, n_particles=300, budget_ms=10_000.0, seed=0)
    for s in ["e", "d", "c", "a"]:
        b = big.observe(s)
    assert b.info["n_particles"] == 300  # never above n_particles
    with pytest.raises(ValueError, match="budget_ms"):
        ParticleFilterRecognizer(lib, budget_ms=0)


def test_execution_model_must_match_the_library() -> None:
    with pytest.raises(ValueError, match="another library"):
        ParticleFilterRecognizer(kitchen(), execution=ExecutionModel(two_goals()))
    lib = kitchen()
    with pytest.raises(ValueError, match="sequential_goals=True"):
        ExactRecognizer(lib, execution=ExecutionModel(lib), sequential_goals=True)
