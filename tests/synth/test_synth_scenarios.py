"""The scenario sampler follows ExecutionModel's law; JSON lines round trip; errors name path:line."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from parc.errors import TraceError
from parc.plan.execution import ExecutionModel
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel, NoiseSpec
from parc.synth.scenarios import (
    Scenario,
    ScenarioStep,
    load_scenarios,
    sample_scenario,
    sample_scenarios,
    save_scenarios,
)


def _noisy_library() -> PlanLibrary:
    """Two goals, an OR choice, an unordered group, and noise with a per-action override."""
    return PlanLibrary(
        terminals=("a", "b", "c", "d"),
        nonterminals=("G1", "G2", "S"),
        goals=("G1", "G2"),
        rules=(
            Rule("G1", ("a", "S"), ((0, 1),)),
            Rule("G2", ("S", "d")),
            Rule("S", ("b", "c"), ((0, 1),), probability=0.7),
            Rule("S", ("c",), probability=0.3),
        ),
        goal_priors=(0.4, 0.6),
        noise=NoiseModel(
            mislabeled=0.2,
            missing=0.1,
            extraneous=0.1,
            extraneous_distribution={"a": 1.0, "d": 3.0},
            overrides={"d": NoiseSpec(mislabeled=0.5, confusion={"a": 1.0})},
        ),
        name="noisy",
    )


def _tolerance(p: float, n: int) -> float:
    # 4.5 binomial standard deviations: with ~6 outcomes compared, a false failure has probability < 1e-4
    # for a correct sampler; the seed is fixed, so the test is deterministic anyway.
    return 4.5 * math.sqrt(max(p * (1 - p), 1e-4) / n)


def test_first_observation_matches_execution_outcomes() -> None:
    lib = _noisy_library()
    em = ExecutionModel(lib, after_end=0.0)
    expected: dict[str | None, float] = {}
    for prior, st in em.initial_states():
        for o in em.outcomes(st):
            sym = None if o.symbol < 0 else lib.terminals[o.symbol]
            expected[sym] = expected.get(sym, 0.0) + prior * o.probability
    assert math.isclose(sum(expected.values()), 1.0, abs_tol=1e-9)
    n = 6000
    scen = sample_scenarios(lib, n, seed=123, execution=em)
    counts = Counter(s.observed[0] if s.observed else None for s in scen)
    for sym in set(expected) | set(counts):
        p = expected.get(sym, 0.0)
        assert abs(counts[sym] / n - p) <= _tolerance(p, n), (sym, counts[sym] / n, p)


def test_second_observation_matches_outcomes_conditionally() -> None:
    """Walk two steps of the law: P(first, second observed) from outcomes() vs the sampler."""
    lib = _noisy_library()
    em = ExecutionModel(lib, after_end=0.0)
    expected: Counter[tuple[str | None, str | None]] = Counter()
    for prior, st in em.initial_states():
        for o in em.outcomes(st):
            first = None if o.symbol < 0 else lib.terminals[o.symbol]
            if o.symbol < 0:
                expected[(None, None)] += prior * o.probability
                continue
            for o2 in em.outcomes(o.state):
                second = None if o2.symbol < 0 else lib.terminals[o2.symbol]
                expected[(first, second)] += prior * o.probability * o2.probability
    n = 6000
    scen = sample_scenarios(lib, n, seed=7, execution=em)
    counts = Counter(
        (s.observed[0] if s.observed else None, s.observed[1] if len(s.observed) > 1 else None) for s in scen
    )
    for key in set(expected) | set(counts):
        p = expected.get(key, 0.0)
        assert abs(counts[key] / n - p) <= _tolerance(p, n), (key, counts[key] / n, p)


def test_steps_are_consistent_with_actions_and_observations() -> None:
    lib = _noisy_library()
    for s in sample_scenarios(lib, 300, seed=1):
        assert s.actions == tuple(st.action for st in s.steps if st.action is not None)
        assert s.observed == tuple(st.observed for st in s.steps if st.observed is not None)
        for st in s.steps:
            if st.noise == "correct":
                assert st.action == st.observed
            elif st.noise == "missing":
                assert st.observed is None and st.action is not None
            elif st.noise == "extraneous":
                assert st.action is None and st.observed in ("a", "d")
            else:
                assert st.action != st.observed
                if st.action == "d":
                    assert st.observed == "a"
        # the true plan: G1 = a then S, G2 = S and d unordered; S = b then c, or c
        if s.goal == "G1":
            assert s.actions in (("a", "b", "c"), ("a", "c"))
        else:
            assert sorted(s.actions) in (["b", "c", "d"], ["c", "d"])
            if "b" in s.actions:
                assert s.actions.index("b") < s.actions.index("c")


def test_seeded_and_prefix_stable() -> None:
    lib = _noisy_library()
    a = sample_scenarios(lib, 20, seed=5)
    assert a == sample_scenarios(lib, 20, seed=5)
    assert a[:7] == sample_scenarios(lib, 7, seed=5)
    assert a != sample_scenarios(lib, 20, seed=6)
    assert all(s.seed == 5 and s.index == i for i, s in enumerate(a))
    one = sample_scenario(lib, np.random.default_rng(3))
    assert isinstance(one, Scenario) and one.library == "noisy"


def test_clean_library_has_no_noise() -> None:
    lib = _noisy_library().with_noise(NoiseModel())
    for s in sample_scenarios(lib, 50, seed=0):
        assert s.actions == s.observed
        assert s.noise_counts["correct"] == len(s.steps)


def test_jsonl_round_trip(tmp_path: Path) -> None:
    lib = _noisy_library()
    scen = sample_scenarios(lib, 25, seed=9)
    path = tmp_path / "s.jsonl"
    assert save_scenarios(path, scen) == 25
    assert load_scenarios(path) == scen


def test_load_errors_name_path_and_line(tmp_path: Path) -> None:
    good = Scenario("x", "G", ("a",), ("a",), (ScenarioStep("a", "correct", "a"),))
    path = tmp_path / "bad.jsonl"
    save_scenarios(path, [good])
    path.write_text(path.read_text() + "\n{not json\n")
    with pytest.raises(TraceError, match=r"bad\.jsonl:3: invalid JSON"):
        load_scenarios(path)
    path.write_text(
        '{"goal": "G", "actions": [], "observed": [], "steps": [{"action": null, "noise": "oops", "observed": null}]}\n'
    )
    with pytest.raises(TraceError, match=r"bad\.jsonl:1\.steps\[0\]\.noise: expected one of .* found 'oops'"):
        load_scenarios(path)
    path.write_text('{"goal": "G", "observed": [], "steps": []}\n')
    with pytest.raises(TraceError, match=r"bad\.jsonl:1: missing field 'actions'"):
        load_scenarios(path)


def test_one_action_library_cannot_be_mislabeled() -> None:
    """Mislabel noise needs another action to mislabel to: a one-action library refuses it (issue 22; PARC 0.2
    accepted it and silently never mislabeled), and without it samples as before."""
    from parc.errors import LibraryFieldError

    with pytest.raises(LibraryFieldError, match=r"noise\.mislabeled"):
        PlanLibrary(("a",), ("G",), ("G",), (Rule("G", ("a", "a")),), noise=NoiseModel(mislabeled=0.5, missing=0.1))
    lib = PlanLibrary(("a",), ("G",), ("G",), (Rule("G", ("a", "a")),), noise=NoiseModel(missing=0.1))
    for s in sample_scenarios(lib, 50, seed=0):
        assert s.noise_counts["mislabeled"] == 0 and s.actions == ("a", "a")
