"""Particle filters, every proposal x resampling (the paper's bootstrap included): each checked against
the exact recognizer in law (statistically), plus noise inside particles, rebuilds, anytime, bounds."""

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

#: every filter: (proposal, resampling); the bootstrap filter has no resampling choice (it copies survivors)
FILTERS = [("bootstrap", "systematic"), ("adapted", "systematic"), ("adapted", "multinomial"), ("adapted", "optimal")]
IDS = [f"{p}-{r}" if p == "adapted" else p for p, r in FILTERS]


def pf_of(lib: PlanLibrary, filt: tuple[str, str], **kw: object) -> ParticleFilterRecognizer:
    return ParticleFilterRecognizer(lib, proposal=filt[0], resampling=filt[1], **kw)  # type: ignore[arg-type]


#: max over 3 seeds x 6 traces x steps of TV x sqrt(N) at N = 20,000 (measured: bootstrap 2.1 / 9.3 with
#: stratified / independent draws; adapted systematic 0.12 / 4.2; multinomial 4.2 either way); the bounds
#: sit ~1.3-4x above. "optimal" keeps every state of this 50-state library: exact.
BOUNDS = {
    ("bootstrap", "systematic"): (4.0, 11.0),
    ("adapted", "systematic"): (0.5, 7.0),
    ("adapted", "multinomial"): (7.0, 7.0),
    ("adapted", "optimal"): (0.0, 0.0),
}


@pytest.mark.parametrize("stratified", [True, False])
@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_posterior_converges_to_the_exact_one(filt: tuple[str, str], stratified: bool) -> None:
    """The oracle test: goal shares -> exact P(goal | o_1..t) as N grows, at the measured rate (BOUNDS);
    the mean error at N = 20,000 must be well under a third of that at N = 500 (sqrt(40) ~ 6.3 expected).
    With "optimal" and N >= the 50 reachable states every step is exact. Fixed seeds: deterministic."""
    lib = kitchen(NOISY)
    traces = [s.observed for s in sample_scenarios(lib, 6, seed=3)]
    exact = ExactRecognizer(lib)
    ref = [[b.probabilities for b in recognize(exact, t)] for t in traces]
    mean_tv = {}
    for n in (500, 20_000):
        tvs = []
        for seed in range(3):
            pf = pf_of(lib, filt, n_particles=n, seed=seed, stratified=stratified)
            for t, r in zip(traces, ref, strict=True):
                tvs += [tv(b.probabilities, q) for b, q in zip(recognize(pf, t), r, strict=True)]
        mean_tv[n] = float(np.mean(tvs))
        if n == 20_000:
            bound = BOUNDS[filt][0 if stratified else 1]
            assert max(tvs) <= bound / np.sqrt(n) + 1e-9
    if filt[1] == "optimal":
        assert mean_tv[500] < 1e-9
    else:
        assert mean_tv[20_000] < mean_tv[500] / 3


#: (N, seeds) per filter for the test in law: the bootstrap filter's goal shares are a ratio of survivor
#: counts (bias O(1/survivors), survivors ~4 % of N here), so it gets more particles
LAW = {"bootstrap": (2000, 100), "adapted": (100, 100)}


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_each_filter_follows_the_exact_law_statistically(filt: tuple[str, str]) -> None:
    """Averaged over independent seeds, each filter's P(goal) after every step equals the exact posterior
    (each filter is consistent for the same law): |mean - exact| < 4.5 standard errors + 0.005 (the
    ratio-estimator bias). Measured max z over 4 steps x 3 goals: 1.3 (bootstrap, N = 2000), 1.9
    (systematic), 1.3 (multinomial), 2.3 (optimal at N = 20: fewer than the states)."""
    lib = kitchen(NOISY)
    trace = sample_scenarios(lib, 6, seed=3)[0].observed[:4]
    ref = np.array([b.probabilities for b in recognize(ExactRecognizer(lib), trace)])
    n, seeds = LAW[filt[0]]
    if filt[1] == "optimal":
        n = 20  # below the 50 states, so the resampling is really exercised
    runs = np.array(
        [[b.probabilities for b in recognize(pf_of(lib, filt, n_particles=n, seed=s), trace)] for s in range(seeds)]
    )
    mean = runs.mean(axis=0)
    se = runs.std(axis=0, ddof=1) / np.sqrt(seeds)
    assert np.all(np.abs(mean - ref) < 4.5 * se + 0.005), (np.abs(mean - ref), se)


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_next_action_prediction_converges(filt: tuple[str, str]) -> None:
    lib = kitchen(NOISY)
    trace = ["e", "c", "d"]
    ex = recognize(ExactRecognizer(lib, top_k=5), trace)[-1]
    pf = recognize(pf_of(lib, filt, n_particles=20_000, seed=5, top_k=5), trace)[-1]
    for mine, ref in ((pf.next_actions, ex.next_actions), (pf.next_symbols, ex.next_symbols)):
        d = dict(mine)
        for s, p in ref:
            assert d.get(s, 0.0) == pytest.approx(p, abs=0.03)


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_prior_before_any_observation(filt: tuple[str, str]) -> None:
    pf = pf_of(kitchen(), filt, n_particles=1000, seed=0)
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
    pf = ParticleFilterRecognizer(lib, n_particles=2000, seed=1, proposal="bootstrap")
    b = pf.observe("z")
    assert FLAG_REBUILT not in b.flags and b.info["survivors"] > 100  # ≈ 2000 · 0.3 / 3 = 200
    assert pf.observe("b").top_goal == "X"
    ad = ParticleFilterRecognizer(lib, n_particles=2000, seed=1)
    assert ad.observe("z").probabilities == pytest.approx(ExactRecognizer(lib).observe("z").probabilities)


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_extraneous_noise_does_not_crash_and_holds_the_pending_action(filt: tuple[str, str]) -> None:
    lib = kitchen(NoiseModel(extraneous=0.3, missing=0.1))
    pf = pf_of(lib, filt, n_particles=500, seed=2)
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


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_unknown_symbol_is_uninformative(filt: tuple[str, str]) -> None:
    pf = pf_of(kitchen(NOISY), filt, n_particles=300, seed=0)
    before = pf.observe("e")
    with pytest.warns(RecognitionWarning, match="not a terminal"):
        b = pf.observe("Hold(unicorn)")
    assert FLAG_UNKNOWN_SYMBOL in b.flags and b.probabilities == before.probabilities
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pf.observe("Hold(unicorn)")
    assert FLAG_UNKNOWN_SYMBOL not in pf.observe("a").flags


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_seeded_runs_are_reproducible(filt: tuple[str, str]) -> None:
    lib = kitchen(NOISY)
    trace = ["e", "d", "c", "d", "a", "b"]
    n = 20 if filt[1] == "optimal" else 400  # below the 50 states: the seed matters
    a = recognize(pf_of(lib, filt, n_particles=n, seed=7), trace)
    pf = pf_of(lib, filt, n_particles=n, seed=7)
    b = recognize(pf, trace)
    c = recognize(pf, trace)  # reset() restarts the seeded stream
    assert [x.to_dict() for x in a] == [x.to_dict() for x in b] == [x.to_dict() for x in c]
    d = recognize(pf_of(lib, filt, n_particles=n, seed=8), trace)
    assert [x.probabilities for x in a] != [x.probabilities for x in d]


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_sequential_goals_keep_the_filter_alive(filt: tuple[str, str]) -> None:
    lib = two_goals(NoiseModel(mislabeled=0.05))
    pf = pf_of(lib, filt, n_particles=1000, seed=3, sequential_goals=True)
    beliefs = recognize(pf, ["a", "b", "b", "c", "a", "b"])
    assert [b.top_goal for b in beliefs] == ["X", "X", "Y", "Y", "X", "X"]
    assert not any(FLAG_REBUILT in b.flags for b in beliefs)


@pytest.mark.slow
@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_memory_stays_bounded_on_an_endless_stream(filt: tuple[str, str]) -> None:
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
    pf = pf_of(lib, filt, n_particles=200, seed=0, sequential_goals=True, max_cached_states=300)
    stream = ["pour"] + ["stir"] * 150 + ["sip"]
    peak = memo = 0
    for s in stream * 2:
        b = pf.observe(s)
        peak = max(peak, pf.stats["n_states"])
        memo = max(memo, pf.stats["memo_rows"])
    assert peak < 300 + 200 * 40 and memo < 2 * (300 + 200 * 40)  # the bound plus one step of new states
    assert pf.stats["generation"] > 0  # the tables were rebuilt at least once
    assert b.top_goal == "Tea" and sum(b.probabilities) == pytest.approx(1.0)


@pytest.mark.slow
@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_tables_saturate_on_a_finite_library(filt: tuple[str, str]) -> None:
    lib = kitchen(NOISY)
    pf = pf_of(lib, filt, n_particles=300, seed=1, sequential_goals=True)
    rng = np.random.default_rng(0)
    stream = rng.choice(lib.terminals, 1000).tolist()
    for s in stream[:500]:
        pf.observe(s)
    n = pf.stats["n_states"]
    for s in stream[500:]:
        pf.observe(s)
    assert pf.stats["n_states"] == n <= ExactRecognizer(lib).n_reachable


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_time_budget_adapts_the_population(filt: tuple[str, str]) -> None:
    lib = kitchen(NOISY)
    pf = pf_of(lib, filt, n_particles=5000, budget_ms=0.001, min_particles=40, seed=0)
    for s in ["e", "d", "c", "a"]:
        b = pf.observe(s)
    assert b.info["n_particles"] == 40  # an impossible budget drives it to the floor
    big = pf_of(lib, filt, n_particles=300, budget_ms=10_000.0, seed=0)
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
