"""The adapted filter (the default): exact where it fits, the issue-11 reproducers, long noisy traces on
generated libraries against the exact recognizer, the resampling table, start_from; CLI."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from conftest import NOISY, kitchen, tv, two_goals
from parc.cli import main
from parc.plan.library import PlanLibrary, PlanLibraryWarning, Rule
from parc.plan.noise import NoiseModel
from parc.recognition import (
    FLAG_REBUILT,
    FLAG_UNEXPLAINED,
    ExactRecognizer,
    GoalRecognizer,
    ParticleFilterRecognizer,
    recognize,
)
from parc.synth.scenarios import sample_scenarios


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
            pop = pf.population  # N = 1 state, or one per goal the history keeps (per-goal resampling)
            assert 1 <= len(pop) <= len(lib.goals)
            for state, _ in pop:
                assert ex.belief.probability(lib.goals[state[0]]) > 0  # consistent with the history
        ex.reset()


def test_adapted_impossible_observation_keeps_the_population() -> None:
    pf = ParticleFilterRecognizer(two_goals(), n_particles=100, seed=0, proposal="adapted")
    before = pf.population
    b = pf.observe("c")
    assert FLAG_UNEXPLAINED in b.flags and FLAG_REBUILT not in b.flags
    assert pf.population == before and sum(b.probabilities) == pytest.approx(1.0)
    assert pf.observe("a").top_goal == "X"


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
    obs = [r["symbol"] for x in out.splitlines() if (r := json.loads(x))["type"] == "observation"]
    assert rc == 0 and obs == ["Hold(red)", "Hold(blue)"]
    rc, before = _run(capsys, monkeypatch, ["recognize", "exp2", str(path), "--exact", "--json"])
    assert rc == 0 and before.splitlines()[1:] == out.splitlines()[1:]  # the same records (the header's time aside)
    rc, out = _run(
        capsys, monkeypatch, ["recognize", "exp2", "--json", "--proposal", "adapted", "--seed", "1", str(path)]
    )
    recs = [r for x in out.splitlines() if (r := json.loads(x))["type"] == "belief"]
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


# -- exact wherever it fits (issue 11) ----------------------------------------------------------------------
def six() -> PlanLibrary:
    """The issue's 6-terminal reproducer (``y`` only as noise)."""
    with pytest.warns(PlanLibraryWarning, match="unreachable"):
        return PlanLibrary(
            ("a", "b", "c", "d", "x", "y"),
            ("G1", "G2"),
            ("G1", "G2"),
            (Rule("G1", ("a", "b", "c", "d"), ((0, 1), (1, 2), (2, 3))), Rule("G2", ("a", "x", "d"), ((0, 1), (1, 2)))),
            noise=NoiseModel(mislabeled=0.05, missing=0.2, extraneous=0.05),
            name="six",
        )


def test_missing_chains_are_enumerated_so_a_small_step_is_exact() -> None:
    """The issue's reproducer: after a, d the exact posterior is [.2407, .7593] (16 states); the old default
    gave .2448 / .2378 with seeds 1 / 2 at N = 1000 (chains of missing actions were sampled)."""
    lib = six()
    ex = recognize(ExactRecognizer(lib), ["a", "d"])[-1]
    assert ex.probabilities[0] == pytest.approx(0.2407, abs=5e-5)
    for seed in (0, 1, 2):
        b = recognize(ParticleFilterRecognizer(lib, n_particles=1000, seed=seed), ["a", "d"])[-1]
        assert b.probabilities == pytest.approx(ex.probabilities, abs=1e-12)
        assert b.info["exact_step"] and b.info["n_sampled"] == 0
        assert b.info["log_evidence"] == pytest.approx(ex.info["log_evidence"], abs=1e-9)


def _generated(noise: NoiseModel, **params: object) -> PlanLibrary:
    from parc.synth.generator import generate_library

    return generate_library(noise=noise, **params)  # type: ignore[arg-type]


HIGH_X = NoiseModel(mislabeled=0.04, missing=0.02, extraneous=0.19)  # the real-data noise
HEAVY = NoiseModel(mislabeled=0.1, missing=0.1, extraneous=0.2)


def test_default_filter_is_the_exact_recognizer_on_a_library_of_at_most_n_states() -> None:
    """431 reachable states, N = 1000, 4 traces of ~25 observations at 19-20 % extraneous noise: every step
    exact (same posterior and evidence as the exact recognizer, to rounding)."""
    for noise in (HIGH_X, HEAVY):
        lib = _generated(noise, n_actions=8, n_goals=4, depth=3, and_branching=22, order_probability=0.9, seed=0)
        ex = ExactRecognizer(lib)
        assert ex.n_reachable <= 1000
        pf = ParticleFilterRecognizer(lib, n_particles=1000, seed=0)
        for s in sample_scenarios(lib, 4, seed=1):
            assert len(s.observed) >= 18
            for a, b in zip(recognize(ex, s.observed), recognize(pf, s.observed), strict=True):
                assert tv(a.probabilities, b.probabilities) < 1e-9 and b.info["exact_step"]
                assert b.info["log_evidence"] == pytest.approx(a.info["log_evidence"], abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("params", "noise"),
    [
        ({"and_branching": 5, "order_probability": 0.85, "seed": 1}, HIGH_X),  # 3,352 states
        ({"and_branching": 5, "order_probability": 0.85, "seed": 1}, HEAVY),
        ({"and_branching": 5, "order_probability": 0.9, "seed": 0}, HIGH_X),  # 9,587 states
    ],
)
def test_default_filter_stays_close_to_exact_on_long_noisy_traces(params: dict[str, object], noise: NoiseModel) -> None:
    """Issue 11's target: TV <= .02 at N = 1000 on libraries of <= 10k states, traces of >= 25
    observations with high extraneous rates (the study over 9 libraries x 3 noise settings:
    ``benchmarks/bench_recognition.py --study tv``, docs/benchmarks.md)."""
    lib = _generated(noise, n_actions=8, n_goals=5, depth=4, **params)
    ex = ExactRecognizer(lib)
    assert 1000 < ex.n_reachable <= 10_000
    pf = ParticleFilterRecognizer(lib, n_particles=1000, seed=1)
    worst = 0.0
    for s in sample_scenarios(lib, 4, seed=1):
        assert len(s.observed) >= 20
        for a, b in zip(recognize(ex, s.observed), recognize(pf, s.observed), strict=True):
            worst = max(worst, tv(a.probabilities, b.probabilities))
    assert worst <= 0.02


def test_optimal_resampling_never_loses_a_goal() -> None:
    """Per-goal resampling keeps each goal's mass exactly: a goal the exact posterior keeps is kept
    (the bootstrap filter loses goals for good, the paper's behaviour)."""
    lib = kitchen(NOISY)
    ex = ExactRecognizer(lib)
    for s in sample_scenarios(lib, 10, seed=5):
        pf = ParticleFilterRecognizer(lib, n_particles=3, seed=0)
        for a, b in zip(recognize(ex, s.observed), recognize(pf, s.observed), strict=True):
            assert all((p > 0) == (q > 0) for p, q in zip(a.probabilities, b.probabilities, strict=True))


def test_start_from_a_weighted_belief() -> None:
    lib = kitchen(NOISY)
    ex = ExactRecognizer(lib)
    recognize(ex, ["e", "c"])
    pf = ParticleFilterRecognizer(lib, n_particles=1000, seed=0)
    b = pf.start_from(ex.state_distribution(), n_observations=2)
    assert b.n_observations == 2 and b.probabilities == pytest.approx(ex.belief.probabilities)
    assert pf.observe("d").probabilities == pytest.approx(ex.observe("d").probabilities)
    with pytest.raises(ValueError, match="adapted"):
        ParticleFilterRecognizer(lib, proposal="bootstrap").start_from(ex.state_distribution())


# -- the resampling table ------------------------------------------------------------------------------
def test_resampling_schemes_are_unbiased_pure_functions() -> None:
    from parc.recognition.resampling import RESAMPLINGS, resampler

    rng = np.random.default_rng(0)
    w = rng.random(60) ** 3
    w /= w.sum()
    strata = np.sort(rng.integers(0, 4, 60))
    for name, fn in RESAMPLINGS.items():
        assert resampler(name) is fn
        acc = np.zeros(len(w))
        reps = 3000
        for _ in range(reps):
            idx, wt = fn(w, 20, rng, strata)
            assert wt.sum() == pytest.approx(1.0) and len(idx) <= 20
            np.add.at(acc, idx, wt)
        # unbiased: mean new weight = w (5 standard errors of a 1/20-weight Bernoulli mean, at worst)
        assert np.abs(acc / reps - w).max() < 5 * np.sqrt(w.max() / 20 / reps) + 1e-3, name
    idx, wt = RESAMPLINGS["optimal"](w, 20, rng, strata)
    assert len(set(idx.tolist())) == len(idx)  # distinct entries
    for g in range(4):  # every stratum keeps its mass exactly
        assert wt[strata[idx] == g].sum() == pytest.approx(w[strata == g].sum())
    with pytest.raises(ValueError, match="'systematic', 'multinomial', 'optimal'"):
        resampler("residual")
