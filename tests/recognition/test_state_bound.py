"""The grammar's lower bound on the reachable states (``parc.recognition.state_bound``) against the enumeration
(``count_states``): never above it, equal to the trees' count, and what lets ``auto`` decide without enumerating."""

from __future__ import annotations

import warnings

import pytest
from hypothesis import HealthCheck, assume, given, settings

from conftest import load_benchmark
from parc.errors import ParcError, StateSpaceTooLarge
from parc.plan.execution import DONE, ExecutionModel
from parc.plan.io import loads_library
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel
from parc.recognition import AutoRecognizer
from parc.recognition.exact import count_states
from parc.recognition.state_bound import state_lower_bound, tree_state_lower_bound
from parc.synth.generator import generate_preset

fg = load_benchmark("fuzz_grammar")


def _trees(em: ExecutionModel) -> int:
    """The (goal, tree) pairs count_states enumerates, without the pending ones (the same walk)."""
    seen = {(s[0], s[1]) for _, s in em.initial_states()}
    stack = list(seen)
    while stack:
        g, node = stack.pop()
        if node == DONE:
            continue
        for step in em.next_steps((g, node, -1)):
            if (g, step.node) not in seen:
                seen.add((g, step.node))
                stack.append((g, step.node))
    return len(seen)


@settings(max_examples=20, deadline=None, database=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(fg.grammar_library(recursive=False))  # type: ignore[attr-defined]
def test_bound_is_the_tree_count_and_never_above_the_enumeration(lib_text: tuple[str, list[str], list[str]]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            lib = loads_library(lib_text[0])
        except (ParcError, ValueError, RecursionError):
            assume(False)
            return
    em = ExecutionModel(lib)
    try:
        n = count_states(ExecutionModel(lib), 2000)
    except StateSpaceTooLarge:
        return  # over the bound (possibly from the grammar): nothing to compare within the test's budget
    trees = tree_state_lower_bound(em)
    lower = state_lower_bound(em)
    if trees is not None:
        assert trees == _trees(ExecutionModel(lib))
        assert lower is not None and trees <= lower <= n


def test_generated_libraries_of_the_scale_benchmark() -> None:
    noise = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.5).with_noise(noise)
    em = ExecutionModel(lib)
    lower = state_lower_bound(em)
    assert tree_state_lower_bound(em) == _trees(ExecutionModel(lib))
    assert lower is not None and lower <= count_states(ExecutionModel(lib), 10_000) == 5241


def _unordered(k: int) -> PlanLibrary:
    terms = tuple(f"t{i}" for i in range(k))
    return PlanLibrary(terms, ("G", "H"), ("G", "H"), (Rule("G", terms), Rule("H", ("t0", "t1"), ((0, 1),))))


def test_over_the_bound_is_refused_without_enumerating() -> None:
    lib = _unordered(12)  # G: 2^12 trees
    em = ExecutionModel(lib)
    assert tree_state_lower_bound(em) == 2**12 + 3  # H: not started, after t0, done
    with pytest.raises(StateSpaceTooLarge, match=r"at least 4099, counted from the grammar"):
        count_states(em, 400)
    assert not em._steps_cache  # nothing enumerated
    auto = AutoRecognizer(lib, max_states=400)
    assert auto.choice == "bounded" and "at least 4099 counted from the grammar" in auto.reason
    assert count_states(ExecutionModel(lib), 5000) == 2**12 + 3


def test_conditions_that_give_no_bound() -> None:
    rec = PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("a", "G")), Rule("G", ("b",))))
    assert tree_state_lower_bound(ExecutionModel(rec)) is None  # recursion: count_states names the cycle
    deep_rules = [Rule(f"N{i}", (f"N{i + 1}",)) for i in range(130)] + [Rule("N130", ("a",))]
    deep = PlanLibrary(("a",), tuple(f"N{i}" for i in range(131)), ("N0",), tuple(deep_rules))
    assert tree_state_lower_bound(ExecutionModel(deep)) is None  # past max_depth: expansions are cut there
    assert tree_state_lower_bound(ExecutionModel(deep, max_depth=200)) == _trees(ExecutionModel(deep, max_depth=200))
