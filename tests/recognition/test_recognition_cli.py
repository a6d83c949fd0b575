"""``parc recognize``: plain and JSON lines input, JSON output, unknown symbols, empty input, errors."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from parc.cli import main
from parc.corpus import load_library
from parc.plan.io import dump_library
from parc.plan.library import PlanLibrary, Rule
from parc.synth.scenarios import sample_scenarios, save_scenarios


def _run(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, argv: list[str], stdin: str = ""
) -> tuple[int, str, str]:
    monkeypatch.setattr("sys.stdin", io.StringIO(stdin))
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_plain_lines_one_per_observation(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    rc, out, err = _run(
        capsys, monkeypatch, ["recognize", "exp2", "--seed", "1"], "Hold(red)\n\n# comment\nHold(blue)\n"
    )
    # the default recognizer is auto: its choice is said once, on stderr
    assert rc == 0 and err.count("auto recognizer: exact recognizer: 7981 reachable states") == 1
    assert err.count("\n") == 1
    lines = out.splitlines()
    assert len(lines) == 2 and lines[0].startswith("t=1  Hold(red)  goals: Goal") and "next: Hold(" in lines[0]


@pytest.mark.filterwarnings("always::parc.recognition.compiled.RecognitionWarning")
def test_json_output_and_unknown_symbol(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    rc, out, err = _run(
        capsys, monkeypatch, ["recognize", "exp2", "--exact", "--json", "--top", "2"], "Hold(red)\nHold(purple)\n"
    )
    assert rc == 0
    lines = [json.loads(line) for line in out.splitlines()]
    assert lines[0]["type"] == "header" and lines[0]["library"]["name"] == "exp2"
    assert [r["symbol"] for r in lines if r["type"] == "observation"] == ["Hold(red)", "Hold(purple)"]
    recs = [r for r in lines if r["type"] == "belief"]
    assert len(recs[0]["goals"]) == 5 and abs(sum(recs[0]["goals"].values()) - 1) < 1e-9
    assert len(recs[0]["next_actions"]) == 2 and recs[0]["info"]["recognizer"] == "exact"
    assert recs[1]["flags"] == ["unknown_symbol"] and recs[1]["goals"] == recs[0]["goals"]
    assert "Hold(purple)" in err and "warning" in err


def test_empty_input_is_fine(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    rc, out, _ = _run(capsys, monkeypatch, ["recognize", "teadomain", "--json"], "")
    assert rc == 0 and [json.loads(x)["type"] for x in out.splitlines()] == ["header"]


def test_scenario_file_resets_per_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    lib = load_library("teadomain")
    scs = sample_scenarios(lib, 3, seed=2)
    path = tmp_path / "s.jsonl"
    save_scenarios(path, scs)
    rc, out, _ = _run(capsys, monkeypatch, ["recognize", "teadomain", str(path), "--json", "--seed", "0", "-n", "300"])
    assert rc == 0
    recs = [r for line in out.splitlines() if (r := json.loads(line))["type"] == "belief"]
    assert len(recs) == sum(max(1, len(s.observed)) for s in scs)
    for k, s in enumerate(scs):
        mine = [r for r in recs if r["scenario"] == k]
        assert [r["n_observations"] for r in mine] == list(range(1, len(s.observed) + 1))
        assert all(r["true_goal"] == s.goal for r in mine)
    rc, out, _ = _run(capsys, monkeypatch, ["recognize", "teadomain", str(path), "--exact", "--explain"])
    assert rc == 0 and "(true " in out and "▸" in out


def test_errors_exit_2_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    rc, _, err = _run(capsys, monkeypatch, ["recognize", "exp2", str(tmp_path / "missing.txt")])
    assert rc == 2 and "cannot read the observations" in err
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"goal": "x"\n', encoding="utf-8")
    rc, _, err = _run(capsys, monkeypatch, ["recognize", "exp2", str(bad)])
    assert rc == 2 and "bad.jsonl:1" in err
    stir = PlanLibrary(
        ("stir", "pour"),
        ("Tea", "Stir"),
        ("Tea",),
        (Rule("Tea", ("pour", "Stir"), ((0, 1),)), Rule("Stir", ("stir", "Stir"), ((0, 1),)), Rule("Stir", ("stir",))),
        name="stir",
    )
    lib_path = tmp_path / "stir.yaml"
    lib_path.write_text(dump_library(stir), encoding="utf-8")
    rc, _, err = _run(capsys, monkeypatch, ["recognize", str(lib_path), "--exact"], "pour\n")
    assert rc == 2 and "max_states" in err and "recursion" in err
    rc, out, _ = _run(capsys, monkeypatch, ["recognize", str(lib_path), "--budget-ms", "5"], "pour\nstir\n")
    assert rc == 0 and out.count("Tea") == 2


def test_read_observations_is_a_library_function(tmp_path: Path) -> None:
    import doctest

    import parc.traces
    from parc.errors import TraceError
    from parc.traces import read_observations

    assert doctest.testmod(parc.traces).failed == 0
    scen = sample_scenarios(load_library("teadomain"), 3, seed=1)
    path = tmp_path / "s.jsonl"
    save_scenarios(path, scen)
    with path.open(encoding="utf-8") as fh:
        got = list(read_observations(fh, str(path)))
    want = []
    for i, s in enumerate(scen):
        want += [(i, s.goal, o) for o in s.observed] or [(i, s.goal, "")]
    assert got == want
    with pytest.raises(TraceError, match=r"<x>:2: invalid JSON"):
        list(read_observations(io.StringIO(path.read_text(encoding="utf-8").splitlines()[0] + "\n{oops\n"), "<x>"))
