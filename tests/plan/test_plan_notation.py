"""Rule-body notation beyond the paper's (issue 11 item 7): optional and repeated steps, nested groups, hints."""

from __future__ import annotations

import warnings

import pytest

from parc.corpus import load_library
from parc.errors import PlanLibraryError
from parc.plan.execution import ExecutionModel
from parc.plan.io import dump_library, loads_library
from parc.plan.library import PlanLibrary, PlanLibraryWarning
from parc.plan.notation import REPEAT_BOUND, compile_body, parse_body
from parc.recognition.exact import ExactRecognizer
from parc.synth.scenarios import sample_scenarios

HEAD = "terminals: [a, b, c, x]\ngoals: [G]\nrules:\n"


def _lib(rules: str) -> PlanLibrary:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlanLibraryWarning)  # the tests use some of a, b, c, x each
        return loads_library(HEAD + rules, source="lib.yaml")


def _plans(lib: PlanLibrary, goal: str = "G") -> dict[tuple[str, ...], float]:
    """Every complete action sequence of ``goal`` (uniform mode: exact path probabilities) with its probability."""
    em = ExecutionModel(lib, mode="uniform")
    out: dict[tuple[str, ...], float] = {}
    stack = [(em.initial_state(lib.goals.index(goal)), (), 1.0)]
    while stack:
        state, seq, p = stack.pop()
        if em.is_finished(state):
            out[seq] = out.get(seq, 0.0) + p
            continue
        for s in em.next_steps(state):
            stack.append(((state[0], s.node, -1), (*seq, lib.terminals[s.action]), p * s.probability))
    return out


def _err(text: str) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlanLibraryWarning)
        with pytest.raises(PlanLibraryError) as info:
            loads_library(text, source="lib.yaml")
    return str(info.value)


def test_optional_step_is_two_alternatives_that_keep_the_order() -> None:
    lib = _lib("  G: a, [x], b\n")
    assert [(r.children, r.order, r.probability) for r in lib.rules] == [
        (("a", "x", "b"), ((0, 1), (1, 2)), 0.5),
        (("a", "b"), ((0, 1),), 0.5),
    ]
    assert _plans(lib) == pytest.approx({("a", "x", "b"): 0.5, ("a", "b"): 0.5})


def test_optional_inside_alternatives_splits_their_probability() -> None:
    lib = _lib("  G:\n    - {body: 'a, [x]', probability: 0.8}\n    - {body: b, probability: 0.2}\n")
    assert [r.probability for r in lib.rules] == pytest.approx([0.4, 0.4, 0.2])
    lib = _lib("  G:\n    - a, [x]\n    - b\n")  # no probabilities given: each written rule keeps 1/2
    assert [r.probability for r in lib.rules] == pytest.approx([0.25, 0.25, 0.5])


def test_repeated_step_is_a_generated_or_rule() -> None:
    lib = _lib("  G: a, x+, b\n")
    assert "x+" in lib.nonterminals
    assert [r.children for r in lib.rules_for("x+")] == [("x",) * k for k in range(1, REPEAT_BOUND + 1)]
    plans = _plans(lib)
    assert plans == pytest.approx({("a", *("x",) * k, "b"): 1 / REPEAT_BOUND for k in range(1, REPEAT_BOUND + 1)})
    star = _plans(_lib("  G: a, x*\n"))
    assert star[("a",)] == pytest.approx(0.5) and sum(star.values()) == pytest.approx(1.0)
    counted = _plans(_lib("  G: x{2,4}\n"))
    assert sorted(len(p) for p in counted) == [2, 3, 4]


def test_nested_groups() -> None:
    lib = _lib("  G: <a, (b, c)>, x\n")
    assert lib.rules[0].children == ("a", "b", "c", "x") and lib.rules[0].order == ((0, 3), (1, 2), (2, 3))
    assert set(_plans(lib)) == {("a", "b", "c", "x"), ("b", "a", "c", "x"), ("b", "c", "a", "x")}
    assert _lib("  G: <a, <b, c>>\n").rules[0].order == ()
    group = _lib("  G: (a, [b])+\n")
    assert "(a, [b])" in group.nonterminals and "(a, [b])+" in group.nonterminals


def test_written_out_library_reads_back_equal() -> None:
    for rules in ("  G: a, [x], b+\n", "  G: <a, (b, c)>, x*\n", "  G: (a, [b]){2,3}, c\n"):
        lib = _lib(rules)
        assert _lib(dump_library(lib).split("rules:\n", 1)[1]) == lib


def test_every_recognizer_runs_on_compiled_rules() -> None:
    lib = loads_library(
        "terminals: [a, b, c, x]\ngoals: [G, H]\nrules:\n  G: a, [x], b+\n  H: <b, c>, [x]\nnoise: {mislabeled: 0.1}\n"
    )
    belief = ExactRecognizer(lib).observe("a")
    assert belief.probability("G") > 0.9
    assert all(len(s.actions) >= 2 for s in sample_scenarios(lib, 20, seed=0))


def test_notation_errors_and_hints() -> None:
    assert "the body's commas split this { } mapping: quote the body" in _err(
        HEAD + "  G: {body: <a, b>, probability: 1}\n"
    )
    assert "a rule body that starts with '[', '{', '*', '&' or '!' must be quoted" in _err(HEAD + "  G: [x], a\n")
    msg = _err(HEAD + "  G: {body: [a, b], order: [[1, 0]]}\n")
    assert msg.startswith("lib.yaml:4: rules.G.order: a list body is already a sequence")
    assert _err(HEAD + "  G: '[a], [b]'\n").startswith(
        "lib.yaml:4: rules.G: malformed rule body '[a], [b]': every item"
    )
    assert "expected at most 20 repetitions" in _err(HEAD + "  G: a{1,50}\n")
    assert "'order:' cannot be combined with optional items" in _err(HEAD + "  G: {body: 'a, [b]', order: [[0, 1]]}\n")
    with pytest.raises(ValueError, match=r"expected .,. between items"):
        parse_body("<a>+ b")
    with pytest.raises(ValueError, match=r"more than 256 alternatives"):
        compile_body(parse_body(", ".join(f"[t{k}]" for k in range(9)) + ", a"), lhs="G")


def test_a_declared_symbol_with_operator_characters_is_taken_literally() -> None:
    lib = loads_library("terminals: ['C++', a]\ngoals: [G]\nrules:\n  G: a, C++\n")
    assert lib.rules[0].children == ("a", "C++")


def test_distractors_goal_prior_and_execution_options() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlanLibraryWarning)  # a distractor is not "unreachable"
        lib = loads_library(
            "terminals: [a, b, c]\ndistractors: [x, noise]\ngoals: [G, H]\ngoal_prior: {G: 0.75, H: 0.25}\n"
            "rules:\n  G: a, b\n  H: c\nafter_end: 0\nmode: uniform\n"
        )
    assert lib.distractors == ("x", "noise") and lib.terminals[-2:] == ("x", "noise")
    assert lib.goal_priors == pytest.approx((0.75, 0.25))
    assert (lib.after_end, lib.mode) == (0.0, "uniform")
    assert loads_library(dump_library(lib)) == lib
    assert _err(HEAD + "  G: a\nmode: fast\n").startswith("lib.yaml:5: mode: expected one of: authors, uniform")
    assert _err(HEAD + "  G: a\nafter_end: 2\n").startswith("lib.yaml:5: after_end: expected a probability in [0, 1]")
    assert _err("terminals: [a]\ngoals: [G, H]\ngoal_prior: {G: 1}\nrules:\n  G: a\n  H: a\n").startswith(
        "lib.yaml:3: goal_prior: missing prior for 'H'"
    )
    assert _err("terminals: [a]\ngoals: {G: 1}\ngoal_prior: {G: 1}\nrules:\n  G: a\n").startswith(
        "lib.yaml:3: goal_prior:"
    )


def test_kitchen_coco_is_shipped() -> None:
    lib = load_library("kitchen-coco")
    assert {"MakeDrink", "EatCereal", "PrepareFruit", "SetTable", "PackLunch"} <= set(lib.goals)
    assert "Hold(wine glass)" in lib.terminals and "Hold(cell phone)" in lib.distractors
    assert sum(lib.goal_priors or ()) == pytest.approx(1.0)
    assert lib.noise.spec("Hold(spoon)").mislabeled == 0.2
    belief = ExactRecognizer(lib).observe("Hold(wine glass)")
    assert belief.top_goal == "MakeDrink"
