"""The random library generator: structure (Massardi et al.'s and the alternating family), presets, seeds."""

from __future__ import annotations

import pytest

from parc.corpus import load_library
from parc.errors import ConfigError
from parc.plan.io import dump_library, loads_library
from parc.plan.noise import NoiseModel
from parc.synth.generator import PRESETS, generate_library, generate_preset
from parc.synth.scenarios import sample_scenarios


def test_paper_exp2_preset() -> None:
    lib = generate_preset("paper-exp2", seed=0)
    assert lib.name == "paper-exp2"
    assert len(lib.terminals) == 5 and len(lib.goals) == 5
    assert (lib.noise.mislabeled, lib.noise.missing, lib.noise.extraneous) == (0.3, 0.05, 0.05)
    for nt in lib.nonterminals:
        alts = lib.rules_for(nt)
        assert len(alts) == 2  # OR branching
        assert all(len(r.children) == 3 for r in alts)  # AND branching
    for g in lib.goals:  # goals over sub-goals over actions
        assert all(not lib.is_terminal(c) for r in lib.rules_for(g) for c in r.children)
    for s in set(lib.nonterminals) - set(lib.goals):
        assert all(lib.is_terminal(c) for r in lib.rules_for(s) for c in r.children)
    # "depth 4" = root, goal, sub-goal, action: plans are 3 x 3 = 9 actions
    assert {len(s.actions) for s in sample_scenarios(lib.with_noise(NoiseModel()), 50, seed=0)} == {9}
    assert load_library("paper-exp2") == lib


def test_depths() -> None:
    lib = generate_library(n_actions=4, n_goals=2, depth=3, seed=1)
    assert all(lib.is_terminal(c) for r in lib.rules for c in r.children)
    assert {len(s.actions) for s in sample_scenarios(lib, 20, seed=0)} == {3}
    lib = generate_library(n_actions=4, n_goals=2, depth=5, and_branching=2, seed=1)
    assert {len(s.actions) for s in sample_scenarios(lib, 20, seed=0)} == {8}
    assert any(s.startswith("S2_") for s in lib.nonterminals)


def test_ordering_probability_extremes() -> None:
    never = generate_library(n_actions=5, n_goals=3, order_probability=0.0, seed=2)
    assert all(r.order == () for r in never.rules)
    always = generate_library(n_actions=5, n_goals=3, order_probability=1.0, seed=2)
    assert all(r.order == ((0, 1), (0, 2), (1, 2)) for r in always.rules)


def test_ordering_rate_is_about_a_third() -> None:
    lib = generate_preset("icaps-100", seed=0)
    pairs = sum(len(r.order) for r in lib.rules)
    # 52 rules x 3 sibling pairs = 156 Bernoulli(1/3) draws: mean 52, sd 5.9; 4 sd either way
    assert 52 - 24 <= pairs <= 52 + 24


def test_seeded() -> None:
    a = generate_library(n_actions=6, n_goals=3, seed=11)
    assert a == generate_library(n_actions=6, n_goals=3, seed=11)
    assert a != generate_library(n_actions=6, n_goals=3, seed=12)


def test_unused_actions_and_subgoals() -> None:
    lib = generate_preset("icaps-100", seed=0)
    assert len(lib.terminals) == 100  # the observation alphabet of "100 actions"
    assert len(lib.nonterminals) < 5 + 100  # unreachable sub-goals are dropped
    assert lib.noise.extraneous_for(lib.terminals) == {a: 0.01 for a in lib.terminals}
    assert loads_library(dump_library(lib)) == lib  # and no warning on the way
    pruned = generate_preset("icaps-100", seed=0, keep_unused_actions=False)
    assert len(pruned.terminals) < 100 and pruned.noise.extraneous_distribution is None


def test_alternating_family() -> None:
    lib = generate_library(n_actions=6, n_goals=2, depth=4, family="alternating", seed=4)
    for g in lib.goals:
        (rule,) = lib.rules_for(g)  # a goal is an AND node
        assert len(rule.children) == 3 and all(c.startswith("Or") for c in rule.children)
    for nt in lib.nonterminals:
        if nt.startswith("Or"):
            alts = lib.rules_for(nt)
            assert len(alts) == 2 and all(len(r.children) == 1 and lib.is_terminal(r.children[0]) for r in alts)
    deep = generate_preset("alternating-6", seed=0)
    assert {len(s.actions) for s in sample_scenarios(deep, 20, seed=0)} == {9}
    assert all(len(deep.rules_for(s)) == 1 for s in deep.nonterminals if s.startswith("And"))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_actions": 0}, "n_actions: expected an integer >= 1, found 0"),
        ({"depth": 2}, "depth: expected an integer >= 3, found 2"),
        ({"order_probability": 1.5}, r"order_probability: expected a probability in \[0, 1\], found 1.5"),
        ({"family": "slim"}, "family: expected 'massardi' or 'alternating', found 'slim'"),
    ],
)
def test_bad_parameters(kwargs: dict[str, object], match: str) -> None:
    params: dict[str, object] = {"n_actions": 3, "n_goals": 2, "seed": 0, **kwargs}
    with pytest.raises(ConfigError, match=match):
        generate_library(**params)  # type: ignore[arg-type]


def test_presets_are_examples() -> None:
    for name in PRESETS:
        assert load_library(name).name == name
    with pytest.raises(ConfigError, match="unknown generator preset 'x'"):
        generate_preset("x")
