"""The YAML plan-library format: notation, round trips, and one test per validation error (message and line)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from parc.corpus import list_examples, load_library, save_library
from parc.errors import PlanLibraryError
from parc.plan.io import dump_library, loads_library
from parc.plan.library import PlanLibrary, PlanLibraryWarning, Rule
from parc.plan.noise import NoiseModel, NoiseSpec
from parc.plan.notation import body_order, format_body, parse_body
from parc.synth.scenarios import scenario_from_dict

HEAD = "terminals: [a, b, c]\ngoals: [G]\nrules:\n"


def _err(text: str) -> str:
    with pytest.raises(PlanLibraryError) as info:
        loads_library(text, source="lib.yaml")
    return str(info.value)


# -- notation ----------------------------------------------------------------------------------------
def _children_order(text: str) -> tuple[tuple[str, ...], tuple[tuple[int, int], ...]]:
    from parc.plan.notation import compile_body

    (alt,) = compile_body(parse_body(text), lhs="G").alternatives
    return alt[0], alt[1]


def test_body_notation() -> None:
    assert _children_order("a, b, c") == body_order([["a"], ["b"], ["c"]])
    assert _children_order("<a, b>") == body_order([["a", "b"]])
    assert _children_order("<a, b>, c, <d, e>") == body_order([["a", "b"], ["c"], ["d", "e"]])
    assert _children_order("Pour(water, mug), Hold(x)") == (("Pour(water, mug)", "Hold(x)"), ((0, 1),))
    assert _children_order("<a, <b>>") == (("a", "b"), ())  # groups nest
    for bad in ("a,, b", "<a, b", "a>", "<>", "<a> b", "a(", "a, "):
        with pytest.raises(ValueError):
            parse_body(bad)


def test_mixed_body_gives_the_papers_order() -> None:
    lib = loads_library(HEAD + "  G: <a, b>, c\n")
    r = lib.rules[0]
    assert r.children == ("a", "b", "c") and r.order == ((0, 2), (1, 2))
    lib = loads_library(HEAD + "  G: a, b, c\n")
    assert lib.rules[0].order == ((0, 1), (1, 2))
    lib = loads_library(HEAD + "  G: <a, b, c>\n")
    assert lib.rules[0].order == ()
    lib = loads_library(HEAD + "  G: {body: [a, b, c]}\n")  # a YAML list as body is a sequence
    assert lib.rules[0].order == ((0, 1), (1, 2))


def test_explicit_order_adds_to_the_notation() -> None:
    lib = loads_library(HEAD + "  G:\n    - body: <a, b, c>\n      order: [[0, 2], [1, 2]]\n")
    assert lib.rules[0].order == ((0, 2), (1, 2))
    assert format_body(lib.rules[0].children, lib.rules[0].order) == ("<a, b>, c", ())
    lib = loads_library(HEAD + "  G:\n    - body: a, <b, c>\n      order: [[1, 2]]\n")
    assert lib.rules[0].order == ((0, 1), (0, 2), (1, 2))
    assert format_body(lib.rules[0].children, lib.rules[0].order) == ("<a, b, c>", ((0, 1), (0, 2), (1, 2)))


def test_full_example() -> None:
    text = """
name: kitchen
description: a small kitchen
terminals: [Hold(kettle), Hold(mug), Hold(tea), Hold(milk)]
goals: {Tea: 3, Milk: 1}
rules:
  Tea:
    - {body: "<Hold(tea), Hold(mug), Boil>, Hold(kettle)", probability: 1}
    - {body: "Hold(mug), Hold(tea)", probability: 0.25, label: quick}
  Boil: Hold(kettle)
  Milk: Hold(mug), Hold(milk)
noise:
  mislabeled: 0.2
  missing: 0.05
  extraneous: 0.05
  extraneous_distribution: {Hold(milk): 1, Hold(tea): 3}
  actions:
    Hold(milk): {mislabeled: 0.4, confusion: {Hold(mug): 1}}
"""
    with pytest.warns(PlanLibraryWarning) as rec:
        lib = loads_library(text, source="k.yaml")
    messages = [str(w.message) for w in rec]
    assert any(m.startswith("k.yaml:5: goals: goal priors sum to 4") for m in messages)
    assert any(m.startswith("k.yaml:7: rules for 'Tea': decision probabilities sum to 1.25") for m in messages)
    assert lib.name == "kitchen" and lib.description == "a small kitchen"
    assert lib.goal_priors == pytest.approx((0.75, 0.25))
    assert [r.probability for r in lib.rules_for("Tea")] == pytest.approx([0.8, 0.2])
    assert lib.rules_for("Tea")[1].label == "quick"
    milk = lib.noise.spec("Hold(milk)")
    # per-action overrides inherit the library-wide rates they do not set
    assert (milk.mislabeled, milk.missing, milk.extraneous) == (0.4, 0.05, 0.05)
    assert lib.noise.confusion_for("Hold(milk)", lib.terminals) == {"Hold(mug)": 1.0}
    assert lib.noise.spec("Hold(tea)").mislabeled == 0.2
    assert loads_library(dump_library(lib)) == lib


def test_experiment2_noise_is_one_line() -> None:
    lib = loads_library(HEAD + "  G: a, b, c\nnoise: {mislabeled: 0.3, missing: 0.05, extraneous: 0.05}\n")
    assert lib.noise == NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
    assert "noise: {mislabeled: 0.3, missing: 0.05, extraneous: 0.05}" in dump_library(lib).splitlines()


# -- round trips ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list_examples())
def test_examples_round_trip(name: str, tmp_path: Path) -> None:
    lib = load_library(name)
    text = dump_library(lib)
    assert loads_library(text) == lib
    path = save_library(lib, tmp_path / "lib.yaml")
    assert load_library(path) == lib
    assert all(len(line) <= 120 or "description" in line for line in text.splitlines())
    assert yaml.safe_load(text)["terminals"] == list(lib.terminals)


def test_awkward_names_and_numbers_round_trip() -> None:
    with pytest.warns(PlanLibraryWarning, match="unreachable"):
        lib = _awkward()
    with pytest.warns(PlanLibraryWarning, match="unreachable"):
        back = loads_library(dump_library(lib))
    assert back == lib


def _awkward() -> PlanLibrary:
    return PlanLibrary(
        terminals=("yes", "1.5", "Pour(water, mug)", "a: b", "#x", "null", "<odd>"),
        nonterminals=("G", "H 2"),
        goals=("G", "H 2"),
        rules=(
            Rule("G", ("yes", "1.5", "Pour(water, mug)"), ((0, 2),), 1 / 3),
            Rule("G", ("a: b",), (), 2 / 3, label="x, y"),
            Rule("H 2", ("#x", "null", "yes"), ((0, 1), (1, 2))),
        ),
        goal_priors=(1e-5, 1 - 1e-5),
        noise=NoiseModel(0.1, 1e-7, 0.0, overrides={"null": NoiseSpec(0.0, 0.0, 0.25, confusion={"yes": 2})}),
        name="odd: name",
        description="two\nlines",
    )


def test_uniform_values_are_not_written() -> None:
    text = dump_library(load_library("exp2"))
    assert "probability" not in text and "prior" not in text


# -- validation errors: one test each, message and line --------------------------------------------
def test_undefined_symbol() -> None:
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, x\n")
    assert msg.startswith("lib.yaml:4: rules.G: undefined symbol 'x'")
    assert "expected a terminal action listed in 'terminals' or a non-terminal with rules" in msg


def test_goal_that_is_a_terminal() -> None:
    msg = _err("terminals: [a, b]\ngoals: [G, a]\nrules:\n  G: a, b\n")
    assert msg == "lib.yaml:2: goals[1]: expected a non-terminal, found 'a' (a terminal action)"


def test_goal_without_rules() -> None:
    msg = _err("terminals: [a, b]\ngoals:\n  - G\n  - H\nrules:\n  G: a, b\n")
    assert msg == "lib.yaml:4: goals[1]: expected a non-terminal, found 'H' (undefined)"


def test_rule_for_a_terminal() -> None:
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n  a: b\n")
    assert msg.startswith("lib.yaml:5: rules.a: expected a non-terminal, found terminal action 'a'")


def test_cyclic_order() -> None:
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - body: a, b\n      order: [[1, 0]]\n")
    assert msg.startswith("lib.yaml:6: rules.G[0].order: expected an acyclic partial order for 'G', found a cycle")


def test_out_of_range_order() -> None:
    msg = _err(
        "terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - body: <a, b>\n      order:\n        - [0, 1]\n        - [0, 5]\n"
    )
    assert msg == (
        "lib.yaml:8: rules.G[0].order[1]: order pair out of range: expected child indices in 0..1 for 'G', found [0, 5]"
    )
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - body: <a, b>\n      order: [[1, 1]]\n")
    assert msg == "lib.yaml:6: rules.G[0].order[0]: a child cannot precede itself, found [1, 1]"
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - body: <a, b>\n      order: [[0, one]]\n")
    assert msg.startswith("lib.yaml:6: rules.G[0].order[0]: expected a child index (an integer), found 'one'")


def test_negative_probability() -> None:
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - {body: a, probability: -0.5}\n    - b\n")
    assert msg == "lib.yaml:5: rules.G[0].probability: expected a number >= 0, found -0.5 (negative)"
    msg = _err("terminals: [a, b]\ngoals: {G: -1}\nrules:\n  G: a, b\n")
    assert msg == "lib.yaml:2: goals.G: expected a number >= 0, found -1 (negative)"


def test_all_zero_probabilities() -> None:
    msg = _err(
        "terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - {body: a, probability: 0}\n    - {body: b, probability: 0}\n"
    )
    assert msg.startswith("lib.yaml:5: rules.G[0].probability: the decision probabilities of 'G' are all zero")
    msg = _err("terminals: [a, b]\ngoals: {G: 0}\nrules:\n  G: a, b\n")
    assert msg == "lib.yaml:2: goals: the goal priors are all zero (expected a positive sum)"


def test_some_probabilities_missing() -> None:
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - {body: a, probability: 1}\n    - b\n")
    assert msg.startswith("lib.yaml:6: rules.G[1]: expected a probability, since other rules for 'G' have one")


def test_unnormalised_probabilities_warn_and_normalise() -> None:
    text = "terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - {body: a, probability: 2}\n    - {body: b, probability: 6}\n"
    with pytest.warns(
        PlanLibraryWarning, match=r"^lib\.yaml:4: rules for 'G': decision probabilities sum to 8, normalised"
    ):
        lib = loads_library(text, source="lib.yaml")
    assert [r.probability for r in lib.rules] == [0.25, 0.75]


def test_recursion_without_way_out() -> None:
    msg = _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, S\n  S: b, S\n")
    assert msg.startswith("lib.yaml:5: rules: recursion with no way out: 'S' -> 'S' (expected")
    # with a way out it is fine
    lib = loads_library("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, S\n  S:\n    - b, S\n    - b\n")
    assert lib.is_recursive


def test_duplicate_names() -> None:
    assert _err("terminals: [a, b, a]\ngoals: [G]\nrules:\n  G: a, b\n") == (
        "lib.yaml:1: terminals[2]: duplicate name 'a' (already declared on line 1)"
    )
    assert _err("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n  G: b\n") == (
        "lib.yaml:5: rules: duplicate name 'G' (already given on line 4)"
    )
    assert _err("terminals: [a, b]\ngoals: [G, G]\nrules:\n  G: a, b\n") == "lib.yaml:2: goals[1]: duplicate goal 'G'"
    assert _err("terminals: [a, G]\ngoals: [G]\nrules:\n  G: a\n").startswith(
        "lib.yaml:4: rules.G: expected a non-terminal"
    )


def test_empty_library() -> None:
    for text in ("", "# nothing here\n", "{}\n"):
        assert _err(text).startswith("lib.yaml:1: empty library: expected")
    assert _err("terminals: []\ngoals: [G]\nrules: {}\n").startswith("lib.yaml:")


def test_missing_key() -> None:
    assert _err("terminals: [a]\ngoals: [G]\n") == (
        "lib.yaml:1: rules: missing key 'rules' (expected terminals, goals and rules)"
    )


def test_unknown_keys() -> None:
    assert _err(HEAD + "  G: a\ncolour: red\n") == (
        "lib.yaml:5: colour: unknown key 'colour' (expected one of: name, description, terminals, distractors, goals, goal_prior, rules, noise, "
        "after_end, mode, max_concurrent, start_probability, durations)"
    )
    assert _err(HEAD + "  G: {body: a, prob: 1}\n").startswith("lib.yaml:4: rules.G.prob: unknown key 'prob'")
    assert _err(HEAD + "  G: a\nnoise: {mislabelled: 0.3}\n").startswith(
        "lib.yaml:5: noise.mislabelled: unknown key 'mislabelled' (expected one of: mislabeled,"
    )
    assert _err(HEAD + "  G: a\nnoise:\n  actions:\n    a: {confuse: {b: 1}}\n").startswith(
        "lib.yaml:7: noise.actions.a.confuse: unknown key 'confuse'"
    )


def test_yaml_syntax_error() -> None:
    assert _err("terminals: [a, b\ngoals: [G]\nrules:\n  G: a, b\n").startswith("lib.yaml:2:6: YAML syntax error:")
    assert _err(HEAD + "  G: a\n   x: y\n").startswith(
        "lib.yaml:5:5: YAML syntax error: mapping values are not allowed"
    )


def test_unsafe_tags_are_refused() -> None:
    msg = _err("terminals: !!python/object:os.system [a]\ngoals: [G]\nrules:\n  G: a\n")
    assert msg.startswith("lib.yaml:1: terminals: unsupported YAML tag")
    msg = _err("terminals: [!!python/name:os.system a]\ngoals: [G]\nrules:\n  G: a\n")
    assert msg.startswith("lib.yaml:1: cannot read the value !!python/name:os.system 'a' (could not determine")


def test_unreachable_symbols_warn() -> None:
    with pytest.warns(PlanLibraryWarning, match=r"^lib\.yaml:5: symbols unreachable from any goal: U, c$"):
        loads_library(HEAD + "  G: a, b\n  U: c\n", source="lib.yaml")


def test_distractor_terminal_is_not_unreachable() -> None:
    lib = loads_library(HEAD + "  G: a, b\nnoise: {extraneous: 0.1, extraneous_distribution: {c: 1}}\n")
    assert lib.noise.extraneous_for(lib.terminals) == {"c": 1.0}


def test_malformed_values() -> None:
    assert _err(HEAD + "  G: <a, b\n") == "lib.yaml:4: rules.G: malformed rule body '<a, b': '<' without a matching '>'"
    assert _err(HEAD + "  G: a\nnoise: {mislabeled: 0.7, missing: 0.5}\n") == (
        "lib.yaml:5: noise: expected mislabeled + missing + extraneous <= 1, found 1.2"
    )
    assert _err(HEAD + "  G: a\nnoise: {mislabeled: 1.5}\n").startswith(
        "lib.yaml:5: noise.mislabeled: expected a probability in [0, 1], found 1.5"
    )
    assert _err(HEAD + "  G: a\nnoise:\n  actions:\n    z: {mislabeled: 0.1}\n").startswith(
        "lib.yaml:7: noise.actions.z: undefined terminal action 'z'"
    )
    assert _err(HEAD + "  G: a\nnoise:\n  extraneous_distribution: {a: 1, q: 2}\n").startswith(
        "lib.yaml:6: noise.extraneous_distribution.q: undefined terminal action 'q'"
    )
    assert _err("terminals: a\ngoals: [G]\nrules:\n  G: a\n") == "lib.yaml:1: terminals: expected a list, found 'a'"
    assert _err("- a\n") == "lib.yaml:1: library: expected a mapping, found a list"
    assert _err(HEAD + "  G: []\n") == "lib.yaml:4: rules.G: expected at least one rule body, found an empty list"
    assert _err(HEAD + "  G: 3\n").startswith("lib.yaml:4: rules.G: expected a rule body such as 'a, <b, c>', found 3")


def test_load_library_errors(tmp_path: Path) -> None:
    with pytest.raises(PlanLibraryError, match="unknown example library 'nope'"):
        load_library("nope")
    with pytest.raises(PlanLibraryError, match="cannot read the plan library"):
        load_library(tmp_path / "missing.yaml")
    other = tmp_path / "lib.json"
    other.write_text("{}")
    with pytest.raises(PlanLibraryError, match=r"unsupported plan library format '\.json'"):
        load_library(other)
    bad = tmp_path / "bad.yml"
    bad.write_text(HEAD + "  G: a, zz\n")
    with pytest.raises(PlanLibraryError, match=r"bad\.yml:4: rules\.G: undefined symbol 'zz'"):
        load_library(bad)


def test_documented_example_loads() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "plan-library-format.md").read_text(encoding="utf-8")
    block = doc.split("```yaml\n", 1)[1].split("```", 1)[0]
    lib = loads_library(block, source="doc")
    assert lib.name == "kitchen" and lib.is_recursive
    assert lib.rules_for("Milk")[1].order == ((0, 2),) and lib.rules_for("Milk")[1].label == "milk first"
    assert loads_library(dump_library(lib)) == lib
    line = doc.split("```json\n", 1)[1].split("```", 1)[0]
    assert scenario_from_dict(json.loads(line)).steps[1].noise == "missing"
