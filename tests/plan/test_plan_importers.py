"""The PARC-PR integer-format importer, on the authors' experiment-2 file and on malformed input."""

from __future__ import annotations

from pathlib import Path

import pytest

from parc.corpus import load_library
from parc.errors import PlanLibraryError
from parc.plan.importers.parc_pr import load_parc_pr, loads_parc_pr
from parc.plan.library import PlanLibraryWarning

COLOURS = ("blue", "red", "orange", "green", "yellow")


def _file(shared_data: Path) -> Path:
    return shared_data / "plan-libraries" / "parc-pr" / "bibliotheque_plan.txt"


def test_raw_form(shared_data: Path) -> None:
    lib = load_parc_pr(_file(shared_data), collapse=False)
    assert lib.goals == ("Goal0", "Goal1", "Goal2", "Goal3", "Goal4")
    assert len(lib.terminals) == 10
    assert set(lib.terminals) == {f"HoldShort({c})" for c in COLOURS} | {f"HoldLong({c})" for c in COLOURS}
    # 35 rules in the file: 5 root rules (-1 → goal) become the uniform prior, 30 rules remain, and the two
    # rules of the unreachable Sub14 are pruned
    assert len(lib.rules) == 28
    assert lib.goal_priors == pytest.approx((0.2,) * 5)
    assert "Sub14" not in lib.nonterminals
    assert len(lib.nonterminals) == 5 + 9
    for nt in lib.nonterminals:
        assert len(lib.rules_for(nt)) == 2  # OR branching 2
        assert all(len(r.children) == 3 for r in lib.rules_for(nt))  # AND branching 3
    # rule 34 of the file: 19(23,21,25),((0,1))
    r34 = next(r for r in lib.rules if r.label == "pr34")
    assert r34.lhs == "Sub19"
    assert r34.children == ("HoldShort(green)", "HoldShort(red)", "HoldLong(blue)")
    assert r34.order == ((0, 1),)
    assert lib.noise.is_clean


def test_collapsed_form(shared_data: Path) -> None:
    lib = load_parc_pr(_file(shared_data))
    assert lib.terminals == tuple(f"Hold({c})" for c in COLOURS)
    assert len(lib.rules) == 28
    r34 = next(r for r in lib.rules if r.label == "pr34")
    assert r34.children == ("Hold(green)", "Hold(red)", "Hold(blue)")


def test_unpruned_keeps_sub14_with_a_warning(shared_data: Path) -> None:
    with pytest.warns(PlanLibraryWarning, match="unreachable from any goal: Sub14"):
        lib = load_parc_pr(_file(shared_data), prune_unreachable=False)
    assert len(lib.rules) == 30


def test_examples() -> None:
    lib = load_library("exp2")
    assert lib.name == "exp2" and len(lib.terminals) == 5
    assert (lib.noise.mislabeled, lib.noise.missing, lib.noise.extraneous) == (0.3, 0.05, 0.05)
    raw = load_library("exp2-raw")
    assert len(raw.terminals) == 10 and raw.noise == lib.noise
    assert load_library("exp2") is lib  # cached


def test_txt_path(shared_data: Path) -> None:
    assert load_library(_file(shared_data)).terminals == load_library("exp2").terminals


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("Goals(0)\nTerminals(5)\nRules(1(0(5,7),()))", r"src:3: rule 1: undefined symbol 7"),
        ("Goals(0)\nTerminals(5)\nRules(1(0(5,5),((0,2))))", r"src:3: rule 1: order pair \(0,2\) out of range"),
        ("Goals(0)\nTerminals(5)\nRules(1(0(5),())\n1(0(5),()))", r"src:4: duplicate rule id 1 \(first on line 3\)"),
        ("Goals(0)\nTerminals(5)\nRules(1(5(5),()))", r"src:3: rule 1 has terminal 5 as its left-hand side"),
        ("Goals(0)\nTerminals(5)\n\nRules(1(0(5),() x", r"src:4: expected '\)', found 'x'"),
        ("Goals(0)\nTerminals(5)\nRules(1(0(5];", r"src:3: unexpected character '\]'"),
        ("Goals(0)\nRules()", r"src:2: missing section Terminals"),
        ("Goals(0)\nTerminals(5)\nFoo(1)", r"src:3: unknown section 'Foo'"),
        ("Goals(5)\nTerminals(5)\nRules()", r"src:1: goal 5 is listed in Terminals"),
    ],
)
def test_errors_name_line(text: str, match: str) -> None:
    with pytest.raises(PlanLibraryError, match=match):
        loads_parc_pr(text, source="src")


def test_root_rules_give_prior() -> None:
    text = "Goals(0,1)\nTerminals(5)\nRules(1(0(5),()) 2(1(5,5),()) 3(-1(0),()) 4(-1(0),()) 5(-1(1),()))"
    lib = loads_parc_pr(text)
    assert lib.goal_priors == pytest.approx((2 / 3, 1 / 3))
    assert lib.terminals == ("Action5",)
