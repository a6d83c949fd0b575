"""Particle filter with the fully adapted proposal: convergence, gain over bootstrap, flags, bounds; CLI."""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import NOISY, kitchen, tv, two_goals
from parc.cli import main
from parc.plan.library import PlanLibrary, Rule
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


@pytest.mark.parametrize(("stratified", "bound"), [(True, 1.0), (False, 7.0)])
def test_adapted_posterior_converges_to_the_exact_one(stratified: bool, bound: float) -> None:
    """The oracle test for proposal="adapted": goal shares → exact P(goal | o_1..t) as N grows.

    Tolerance: every particle survives every step (no survivor bottleneck), so the error is the
    resampling error of N draws, O(1/sqrt(N)) with multinomial draws and smaller with the systematic
    resampling sorted by goal. Measured on this library and these traces over 30 seeds x 21 steps at
    N = 20,000, total variation x sqrt(N) has median 0.009, 99th percentile 0.28, maximum 0.49
    (stratified) and median 0.43, 99th percentile 3.0, maximum 4.2 (independent): ``bound``/sqrt(N)
    sits about 2x and 1.7x above each maximum. The mean error must also shrink with N (sqrt(40) ≈ 6.3
    expected from 500 to 20,000). Fixed seeds: deterministic.
    """
    lib = kitchen(NOISY)
    traces = [s.observed for s in sample_scenarios(lib, 6, seed=3)]
    exact = ExactRecognizer(lib)
    ref = [[b.probabilities for b in recognize(exact, t)] for t in traces]
    mean_tv = {}
    for n in (500, 20_000):
        tvs = []
        for seed in range(3):
            pf = ParticleFilterRecognizer(lib, n_particles=n, seed=seed, stratified=stratified, proposal="adapted")
            for t, r in zip(traces, ref, strict=True):
                tvs += [tv(b.probabilities, q) for b, q in zip(recognize(pf, t), r, strict=True)]
        mean_tv[n] = float(np.mean(tvs))
        if n == 20_000:
            assert max(tvs) < bound / np.sqrt(n)
    assert mean_tv[20_000] < mean_tv[500] / 3


def test_adapted_is_closer_to_exact_than_bootstrap_at_equal_n() -> None:
    """20 noisy scenarios x 3 seeds at N = 200 and 1,000: measured mean TV ratio adapted / bootstrap .35 and
    .27; asserted below .6 (each mean averages ~500 steps, its seed-to-seed spread is a few per cent)."""
    lib = kitchen(NOISY)
    traces = [s.observed for s in sample_scenarios(lib, 20, seed=11)]
    exact = ExactRecognizer(lib)
    ref = [[b.probabilities for b in recognize(exact, t)] for t in traces]
    for n in (200, 1000):
        err = {}
        for proposal in ("bootstrap", "adapted"):
            tvs = []
            for seed in range(3):
                pf = ParticleFilterRecognizer(lib, n_particles=n, seed=seed, proposal=proposal)
                for t, r in zip(traces, ref, strict=True):
                    tvs += [tv(b.probabilities, q) for b, q in zip(recognize(pf, t), r, strict=True)]
            err[proposal] = float(np.mean(tvs))
        assert err["adapted"] < 0.6 * err["bootstrap"], (n, err)


def test_adapted_next_emission_prediction_is_exact_per_state() -> None:
    """The prediction averages each particle's exact folded law: close to exact with many particles, and
    before any observation (particles spread exactly by the priors) equal to the exact one."""
    lib = kitchen(NOISY)
    ex = ExactRecognizer(lib, top_k=5)
    pf = ParticleFilterRecognizer(lib, n_particles=1000, seed=0, top_k=5, proposal="adapted")
    for mine, ref in (
        (pf.belief.next_actions, ex.belief.next_actions),
        (pf.belief.next_symbols, ex.belief.next_symbols),
    ):
        assert dict(mine) == pytest.approx(dict(ref), abs=1e-6)
    trace = ["e", "c", "d"]
    last_ex = recognize(ex, trace)[-1]
    last_pf = recognize(ParticleFilterRecognizer(lib, n_particles=20_000, seed=5, top_k=5, proposal="adapted"), trace)[
        -1
    ]
    for mine, ref in ((last_pf.next_actions, last_ex.next_actions), (last_pf.next_symbols, last_ex.next_symbols)):
        d = dict(mine)
        for s, p in ref:
            assert d.get(s, 0.0) == pytest.approx(p, abs=0.01)


def test_adapted_never_rebuilds_even_with_one_particle() -> None:
    lib = kitchen(NoiseModel(mislabeled=0.2))
    ex = ExactRecognizer(lib)
    for seed in range(5):
        pf = ParticleFilterRecognizer(lib, n_particles=1, seed=seed, proposal="adapted")
        assert isinstance(pf, GoalRecognizer)
        for s in ("b", "a", "e"):
            b = pf.observe(s)
            assert not b.flags & {FLAG_REBUILT, FLAG_UNEXPLAINED}
            assert sum(b.probabilities) == pytest.approx(1.0) and b.info["proposal"] == "adapted"
            ex.observe(s)
            ((state, _),) = pf.population
            assert ex.belief.probability(lib.goals[state[0]]) > 0  # consistent with the history
        ex.reset()


def test_adapted_impossible_observation_keeps_the_population() -> None:
    pf = ParticleFilterRecognizer(two_goals(), n_particles=100, seed=0, proposal="adapted")
    before = pf.population
    b = pf.observe("c")
    assert FLAG_UNEXPLAINED in b.flags and FLAG_REBUILT not in b.flags
    assert pf.population == before and sum(b.probabilities) == pytest.approx(1.0)
    assert pf.observe("a").top_goal == "X"


def test_adapted_unknown_symbol_is_uninformative() -> None:
    pf = ParticleFilterRecognizer(kitchen(NOISY), n_particles=300, seed=0, proposal="adapted")
    before = pf.observe("e")
    with pytest.warns(RecognitionWarning, match="not a terminal"):
        b = pf.observe("Hold(unicorn)")
    assert FLAG_UNKNOWN_SYMBOL in b.flags and b.probabilities == before.probabilities
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pf.observe("Hold(unicorn)")
    assert FLAG_UNKNOWN_SYMBOL not in pf.observe("a").flags


def test_adapted_seeding_and_reset_are_reproducible() -> None:
    lib = kitchen(NOISY)
    trace = ["e", "d", "c", "d", "a", "b"]
    for stratified in (True, False):
        a = recognize(
            ParticleFilterRecognizer(lib, n_particles=400, seed=7, proposal="adapted", stratified=stratified), trace
        )
        pf = ParticleFilterRecognizer(lib, n_particles=400, seed=7, proposal="adapted", stratified=stratified)
        b = recognize(pf, trace)
        c = recognize(pf, trace)  # reset() restarts the seeded stream
        assert [x.to_dict() for x in a] == [x.to_dict() for x in b] == [x.to_dict() for x in c]
        d = recognize(
            ParticleFilterRecognizer(lib, n_particles=400, seed=8, proposal="adapted", stratified=stratified), trace
        )
        assert [x.probabilities for x in a] != [x.probabilities for x in d]


def test_adapted_is_the_default() -> None:
    lib = kitchen(NOISY)
    trace = ["e", "d", "c", "d", "a", "b"]
    a = recognize(ParticleFilterRecognizer(lib, n_particles=300, seed=2), trace)
    b = recognize(ParticleFilterRecognizer(lib, n_particles=300, seed=2, proposal="adapted"), trace)
    assert [x.to_dict() for x in a] == [x.to_dict() for x in b]
    assert a[-1].info["proposal"] == "adapted"
    c = recognize(ParticleFilterRecognizer(lib, n_particles=300, seed=2, proposal="bootstrap"), trace)
    assert c[-1].info["proposal"] == "bootstrap"
    with pytest.raises(ValueError, match="proposal"):
        ParticleFilterRecognizer(lib, proposal="optimal")


def test_adapted_sequential_goals_keep_the_filter_alive() -> None:
    lib = two_goals(NoiseModel(mislabeled=0.05, missing=0.05))
    pf = ParticleFilterRecognizer(lib, n_particles=1000, seed=3, sequential_goals=True, proposal="adapted")
    beliefs = recognize(pf, ["a", "b", "b", "c", "a", "b"])
    assert [b.top_goal for b in beliefs] == ["X", "X", "Y", "Y", "X", "X"]
    ex = recognize(ExactRecognizer(lib, sequential_goals=True), ["a", "b", "b", "c", "a", "b"])
    assert max(tv(p.probabilities, q.probabilities) for p, q in zip(beliefs, ex, strict=True)) < 0.05


@pytest.mark.slow
def test_adapted_memory_stays_bounded_on_an_endless_stream() -> None:
    """A recursive library in sequential mode: the tables (and the folded-law memo) are rebuilt."""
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
    pf = ParticleFilterRecognizer(
        lib, n_particles=200, seed=0, sequential_goals=True, max_cached_states=300, proposal="adapted"
    )
    stream = ["pour"] + ["stir"] * 150 + ["sip"]
    peak = memo = 0
    for s in stream * 2:
        b = pf.observe(s)
        peak = max(peak, pf._cm.n_states)
        memo = max(memo, len(pf._fold_ok))
    assert peak < 300 + 200 * 40 and memo < 2 * (300 + 200 * 40)
    assert pf._cm.generation > 0
    assert b.top_goal == "Tea" and sum(b.probabilities) == pytest.approx(1.0)


def test_adapted_time_budget_adapts_the_population() -> None:
    lib = kitchen(NOISY)
    pf = ParticleFilterRecognizer(lib, n_particles=5000, budget_ms=0.001, min_particles=40, seed=0, proposal="adapted")
    for s in ["e", "d", "c", "a"]:
        b = pf.observe(s)
    assert b.info["n_particles"] == 40
    big = ParticleFilterRecognizer(lib, n_particles=300, budget_ms=10_000.0, seed=0, proposal="adapted")
    for s in ["e", "d", "c", "a"]:
        b = big.observe(s)
    assert b.info["n_particles"] == 300


# -- parc recognize: --proposal, INPUT after the options ------------------------------------------------
def _run(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, argv: list[str]) -> tuple[int, str]:
    monkeypatch.setattr("sys.stdin", io.StringIO(""))
    rc = main(argv)
    return rc, capsys.readouterr().out


def test_cli_input_after_options_and_proposal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "obs.txt"
    path.write_text("Hold(red)\nHold(blue)\n", encoding="utf-8")
    rc, out = _run(capsys, monkeypatch, ["recognize", "exp2", "--exact", "--json", str(path)])
    assert rc == 0 and [json.loads(x)["observation"] for x in out.splitlines()] == ["Hold(red)", "Hold(blue)"]
    rc, before = _run(capsys, monkeypatch, ["recognize", "exp2", str(path), "--exact", "--json"])
    assert rc == 0 and before == out
    rc, out = _run(
        capsys, monkeypatch, ["recognize", "exp2", "--json", "--proposal", "adapted", "--seed", "1", str(path)]
    )
    recs = [json.loads(x) for x in out.splitlines()]
    assert rc == 0 and len(recs) == 2 and recs[0]["info"]["proposal"] == "adapted"
    with pytest.raises(SystemExit):
        main(["recognize", "exp2", "--json", str(path), str(path)])
    with pytest.raises(SystemExit):
        main(["recognize", "exp2", "--proposal", "optimal"])


# -- resampling="optimal" (Fearnhead-Clifford): the default of the adapted proposal -------------------------
def test_optimal_resampling_is_closer_to_exact_than_systematic_at_equal_n() -> None:
    """20 noisy scenarios x 3 seeds at N = 20 and 50 (fewer than the distinct successors a step reaches):
    measured mean TV ratio optimal / systematic .30 and .26, every seed of "optimal" below every seed of
    "systematic"; asserted: ratio below .5. Fixed seeds: deterministic."""
    lib = kitchen(NOISY)
    traces = [s.observed for s in sample_scenarios(lib, 20, seed=11)]
    exact = ExactRecognizer(lib)
    ref = [[b.probabilities for b in recognize(exact, t)] for t in traces]
    for n in (20, 50):
        err: dict[str, list[float]] = {}
        for resampling in ("systematic", "optimal"):
            per_seed = []
            for seed in range(3):
                pf = ParticleFilterRecognizer(lib, n_particles=n, seed=seed, resampling=resampling)
                tvs = []
                for t, r in zip(traces, ref, strict=True):
                    tvs += [tv(b.probabilities, q) for b, q in zip(recognize(pf, t), r, strict=True)]
                per_seed.append(float(np.mean(tvs)))
            err[resampling] = per_seed
        assert np.mean(err["optimal"]) < 0.5 * np.mean(err["systematic"]), (n, err)
        assert max(err["optimal"]) < min(err["systematic"]), (n, err)


def test_optimal_resampling_population_is_weighted_distinct_states() -> None:
    lib = kitchen(NOISY)
    trace = ["e", "d", "c", "d", "a", "b"]
    pf = ParticleFilterRecognizer(lib, n_particles=30, seed=4)
    assert pf.resampling == "optimal"
    for s in trace:
        b = pf.observe(s)
        pop = pf.population
        states = [x for x, _ in pop]
        weights = [w for _, w in pop]
        assert len(states) == len(set(states)) <= 30 and sum(weights) == pytest.approx(1.0)
        assert weights == sorted(weights, reverse=True) and min(weights) > 0
        assert b.info["resampling"] == "optimal" and b.info["n_particles"] == 30 and b.info["n_distinct"] == len(pop)
        goal = {g: 0.0 for g in lib.goals}
        for x, w in pop:
            goal[lib.goals[x[0]]] += w
        assert b.as_dict() == pytest.approx(goal)  # P(goal) is the weight share per goal
    a = recognize(ParticleFilterRecognizer(lib, n_particles=30, seed=4), trace)
    c = recognize(pf, trace)  # reset() restarts the seeded stream
    assert [x.to_dict() for x in a] == [x.to_dict() for x in c]
    sys_ = recognize(ParticleFilterRecognizer(lib, n_particles=30, seed=4, resampling="systematic"), trace)
    assert sys_[-1].info["resampling"] == "systematic" and sys_[-1].info["n_particles"] == 30
    with pytest.raises(ValueError, match="resampling"):
        ParticleFilterRecognizer(lib, resampling="residual")
