"""Reading labelled traces: plain lines, the sampler's JSON lines, CSV; errors name file:line."""

from __future__ import annotations

from pathlib import Path

import pytest

from parc.corpus import load_library
from parc.errors import TraceError
from parc.evaluation.traces import LabelledTrace, check_goals, load_traces, save_plain, split_symbols
from parc.synth.scenarios import sample_scenarios, save_scenarios


def test_split_symbols_keeps_parenthesised_arguments_together() -> None:
    assert split_symbols("Hold(mug)  Pour(water, mug) b") == ["Hold(mug)", "Pour(water, mug)", "b"]


def test_plain_format(tmp_path: Path) -> None:
    p = tmp_path / "t.txt"
    p.write_text("# comment\n\nGoal1 : Hold(red) Hold(blue)\nGoal2 :\n", encoding="utf-8")
    tr = load_traces(p)
    assert [(t.goal, t.observed) for t in tr] == [("Goal1", ("Hold(red)", "Hold(blue)")), ("Goal2", ())]
    assert tr[0].where == f"{p}:3"


def test_plain_without_colon_names_file_and_line(tmp_path: Path) -> None:
    p = tmp_path / "t.txt"
    p.write_text("G : a\nG a b\n", encoding="utf-8")
    with pytest.raises(TraceError, match=r"t\.txt:2: expected 'goal : action"):
        load_traces(p)


def test_jsonl_round_trip_keeps_true_actions(tmp_path: Path) -> None:
    lib = load_library("exp2")
    sc = sample_scenarios(lib, 5, seed=0)
    p = tmp_path / "s.jsonl"
    save_scenarios(p, sc)
    tr = load_traces(p)
    assert [t.observed for t in tr] == [s.observed for s in sc]
    assert [t.actions for t in tr] == [s.actions for s in sc]
    # detected by content too (no .jsonl suffix)
    q = tmp_path / "s.txt"
    q.write_text(p.read_text(encoding="utf-8"), encoding="utf-8")
    assert [t.goal for t in load_traces(q)] == [s.goal for s in sc]


def test_jsonl_error_names_line(tmp_path: Path) -> None:
    p = tmp_path / "s.jsonl"
    p.write_text('{"goal": "G"}\n', encoding="utf-8")
    with pytest.raises(TraceError, match=r"s\.jsonl:1: missing field"):
        load_traces(p)


def test_csv_groups_rows_by_sequence(tmp_path: Path) -> None:
    p = tmp_path / "t.csv"
    p.write_text("sequence,goal,action\n1,G1,a\n2,G2,x\n1,G1,b\n", encoding="utf-8")
    tr = load_traces(p)
    assert [(t.goal, t.observed) for t in tr] == [("G1", ("a", "b")), ("G2", ("x",))]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1,G1,a\n1,G2,b\n", r"t\.csv:2: sequence '1' has goal 'G2', but 'G1' at .*t\.csv:1"),
        ("1,G1\n", r"t\.csv:1: expected 3 columns"),
        ("1,,a\n", r"t\.csv:1: expected a non-empty goal"),
    ],
)
def test_csv_errors(tmp_path: Path, text: str, expected: str) -> None:
    p = tmp_path / "t.csv"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(TraceError, match=expected):
        load_traces(p)


def test_unknown_goal_names_the_trace(tmp_path: Path) -> None:
    p = tmp_path / "t.txt"
    p.write_text("Goal1 : Hold(red)\nTea : Hold(red)\n", encoding="utf-8")
    with pytest.raises(TraceError, match=r"t\.txt:2: goal 'Tea' is not a goal"):
        check_goals(load_traces(p), load_library("exp2"))
    with pytest.raises(TraceError, match=r"t\.txt:2: goal 'Tea' is not a goal"):
        load_traces(p, library=load_library("exp2"))
    assert [t.goal for t in load_traces(p)] == ["Goal1", "Tea"]  # no library: no check


def test_save_plain_round_trip(tmp_path: Path) -> None:
    tr = load_traces_text(tmp_path, "Goal1 : Hold(red) Pour(a, b)\n")
    p = save_plain(tmp_path / "back.txt", tr)
    assert [(t.goal, t.observed) for t in load_traces(p)] == [("Goal1", ("Hold(red)", "Pour(a, b)"))]


def load_traces_text(tmp_path: Path, text: str) -> list[LabelledTrace]:
    p = tmp_path / "src.txt"
    p.write_text(text, encoding="utf-8")
    return load_traces(p)
