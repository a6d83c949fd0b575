"""Tests of the core model: PlanLibrary validation, NoiseModel, ExecutionModel semantics."""

from __future__ import annotations

import math

import pytest

from parc.errors import PlanLibraryError
from parc.plan.execution import DONE, ExecutionModel
from parc.plan.library import PlanLibrary, PlanLibraryWarning, Rule, parse_action
from parc.plan.noise import NoiseModel, NoiseSpec


def tiny(noise: NoiseModel | None = None) -> PlanLibrary:
    return PlanLibrary(
        terminals=("a", "b", "c"),
        nonterminals=("G", "H", "B"),
        goals=("G", "H"),
        rules=(
            Rule("G", ("a", "B"), ((0, 1),)),
            Rule("H", ("c", "a")),
            Rule("B", ("b", "c"), probability=3.0),
            Rule("B", ("c",), probability=1.0),
        ),
        goal_priors=(0.75, 0.25),
        noise=noise or NoiseModel(),
    )


def test_decision_probabilities_are_normalised_with_a_warning() -> None:
    with pytest.warns(PlanLibraryWarning, match="sum to 4"):
        lib = tiny()
    assert [r.probability for r in lib.rules_for("B")] == [0.75, 0.25]
    assert lib.prior("G") == 0.75


def test_libraries_are_hashable_and_equal_by_value() -> None:
    with pytest.warns(PlanLibraryWarning):
        a, b = tiny(), tiny()
    assert a == b and hash(a) == hash(b)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"goals": ("a",)}, r"goals\[0\]: expected a non-terminal, found 'a'"),
        ({"rules": (Rule("G", ("z",)),)}, r"undefined symbol 'z'"),
        ({"rules": (Rule("G", ("a",)), Rule("a", ("a",)))}, r"terminals have no rules"),
        ({"terminals": ("a", "a")}, r"duplicate name 'a'"),
        ({"rules": (Rule("G", ("G",)),)}, r"recursion with no way out"),
    ],
)
def test_validation_messages_name_the_field(kwargs: dict[str, object], match: str) -> None:
    base: dict[str, object] = {
        "terminals": ("a",),
        "nonterminals": ("G",),
        "goals": ("G",),
        "rules": (Rule("G", ("a",)),),
    }
    base.update(kwargs)
    with pytest.raises(PlanLibraryError, match=match):
        PlanLibrary(**base)  # type: ignore[arg-type]


def test_rule_order_errors() -> None:
    with pytest.raises(PlanLibraryError, match=r"order\[0\]: expected child indices in 0..1"):
        Rule("G", ("a", "b"), ((0, 2),))
    with pytest.raises(PlanLibraryError, match="cycle"):
        Rule("G", ("a", "b"), ((0, 1), (1, 0)))


def test_recursion_with_a_way_out_is_accepted() -> None:
    lib = PlanLibrary(
        ("stir", "pour"),
        ("Tea", "Stir"),
        ("Tea",),
        (Rule("Tea", ("pour", "Stir"), ((0, 1),)), Rule("Stir", ("stir", "Stir"), ((0, 1),)), Rule("Stir", ("stir",))),
    )
    assert lib.is_recursive


def test_parse_action() -> None:
    assert parse_action("Hold(mug)").name == "Hold"
    assert parse_action("Pour(water, mug)").args == ("water", "mug")
    assert str(parse_action("Pour(water,mug)")) == "Pour(water, mug)"


def test_noise_model_one_line_and_overrides() -> None:
    nm = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05, overrides={"b": NoiseSpec(0.1, confusion={"a": 1})})
    assert math.isclose(nm.spec("a").correct, 0.6)
    assert nm.confusion_for("b", ("a", "b", "c")) == {"a": 1.0}
    assert nm.extraneous_for(("a", "b")) == {"a": 0.5, "b": 0.5}
    with pytest.raises(PlanLibraryError, match=r"noise.actions\[z\]"):
        NoiseModel(overrides={"z": NoiseSpec()}).check(("a",))
    with pytest.raises(PlanLibraryError, match=r"noise.mislabeled: expected a probability"):
        NoiseModel(mislabeled=1.5).check(("a",))


def test_execution_respects_order_and_interleaves() -> None:
    lib = PlanLibrary(
        ("a", "b", "c", "d"),
        ("G", "X", "Y"),
        ("G",),
        (Rule("G", ("X", "Y")), Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("c", "d"), ((0, 1),))),
    )
    em = ExecutionModel(lib)
    first = {lib.terminals[s.action]: s.probability for s in em.next_steps(em.initial_state(0))}
    assert first == {"a": 0.5, "c": 0.5}
    # after "a", X is started but unfinished: X and Y both stay candidates (interleaving)
    after_a = next(s for s in em.next_steps(em.initial_state(0)) if lib.terminals[s.action] == "a")
    nxt = {lib.terminals[s.action]: s.probability for s in em.next_steps((0, after_a.node, -1))}
    assert nxt == {"b": 0.5, "c": 0.5}


def test_outcomes_sum_to_one_and_fold_missing() -> None:
    with pytest.warns(PlanLibraryWarning):
        lib = tiny(NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05))
    em = ExecutionModel(lib)
    for _, s0 in em.initial_states():
        outs = em.outcomes(s0)
        assert math.isclose(sum(o.probability for o in outs), 1.0, rel_tol=1e-9)
        assert any(o.kind == "extraneous" and o.state[2] >= 0 for o in outs)
        assert any(o.missed == 1 for o in outs)


def test_finished_plan_after_end_and_sequential_goals() -> None:
    lib = PlanLibrary(("a",), ("G",), ("G",), (Rule("G", ("a",)),))
    em = ExecutionModel(lib, after_end=0.1)
    (step,) = em.next_steps(em.initial_state(0))
    assert step.node == DONE
    end = (0, DONE, -1)
    assert em.is_finished(end)
    outs = {(o.symbol, o.kind): o.probability for o in em.outcomes(end)}
    assert math.isclose(outs[(0, "after_end")], 0.1) and math.isclose(outs[(-1, "after_end")], 0.9)
    seq = ExecutionModel(lib, sequential_goals=True)
    assert [(o.symbol, o.kind) for o in seq.outcomes(end)] == [(0, "correct")]


def test_uniform_mode_weights_paths_by_decision_model() -> None:
    lib = PlanLibrary(("a", "b", "c"), ("G", "X"), ("G",), (Rule("G", ("a", "X")), Rule("X", ("b", "c"))))
    em = ExecutionModel(lib, mode="uniform")
    probs = {lib.terminals[s.action]: s.probability for s in em.next_steps(em.initial_state(0))}
    assert probs == pytest.approx({"a": 1 / 3, "b": 1 / 3, "c": 1 / 3})
    authors = ExecutionModel(lib)
    probs = {lib.terminals[s.action]: s.probability for s in authors.next_steps(authors.initial_state(0))}
    assert probs == pytest.approx({"a": 0.5, "b": 0.25, "c": 0.25})


def test_next_paths_are_next_steps_without_the_state_memo() -> None:
    """next_paths (the bounded recognizer's tables) gives next_steps' actions, floats, nodes and truncation
    flags, on an ordinary, a right-recursive and a left-recursive (truncated) library, without memoising states."""
    from parc.synth.generator import generate_library

    libs = [
        generate_library(n_actions=5, n_goals=3, depth=3, and_branching=3, order_probability=0.4, seed=0),
        PlanLibrary(
            ("stir", "pour"),
            ("Tea", "Stir"),
            ("Tea",),
            (
                Rule("Tea", ("pour", "Stir"), ((0, 1),)),
                Rule("Stir", ("stir", "Stir"), ((0, 1),)),
                Rule("Stir", ("stir",)),
            ),
        ),
        PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("G", "a"), ((0, 1),)), Rule("G", ("b",)))),
    ]
    for lib in libs:
        ref, em = ExecutionModel(lib, max_recursion=3), ExecutionModel(lib, max_recursion=3)
        todo = [s for _, s in ref.initial_states()]
        seen = set(todo)
        while todo and len(seen) < 300:
            st = todo.pop()
            want = [(s.action, s.probability, s.node) for s in ref.next_steps(st)]
            assert em.next_paths(st) == want
            assert em.is_truncated(st) == ref.is_truncated(st)
            for _, _, nn in want:
                nx = (st[0], nn, -1)
                if nx not in seen:
                    seen.add(nx)
                    todo.append(nx)
        assert not em._steps_cache and em.n_truncated == ref.n_truncated
    assert em.n_truncated > 0  # the left recursion was cut: the flags were compared where they matter
