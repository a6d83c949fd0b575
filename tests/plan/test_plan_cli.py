"""``parc library …`` through parc.cli.main: outputs, files written, exit codes and file:line messages."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import pytest

from parc.cli import main
from parc.corpus import load_library
from parc.synth.scenarios import load_scenarios


def test_list_and_show(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["library", "list"]) == 0
    out = capsys.readouterr().out
    for name in ("teadomain", "exp2", "exp2-raw", "paper-exp2"):
        assert name in out
    assert main(["library", "show", "teadomain"]) == 0
    out = capsys.readouterr().out
    assert "3 goals" in out and "TeaMaking -> " in out
    assert main(["library", "show", "exp2", "--yaml"]) == 0
    assert "terminals: [Hold(blue), Hold(red)" in capsys.readouterr().out
    assert main(["library", "show", "kitchen-coco"]) == 0
    out = capsys.readouterr().out
    assert "plan library kitchen-coco: 5 goals" in out and "Hold(wine glass)" in out


def test_hostile_inputs_exit_2_with_a_location(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"terminals: [a]\ngoals: [G]\nrules:\n  G: a, \xff\n")
    assert main(["library", "validate", str(bad)]) == 2
    assert f"{bad}:4: invalid UTF-8 at byte 41" in capsys.readouterr().err
    bomb = tmp_path / "bomb.yaml"
    lines = ["terminals: [a]", "goals: [G]", "rules:", "  G: a", "  L0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"  L{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]" for k in range(1, 9)]
    bomb.write_text("\n".join([*lines, "  ? *l8", "  : a", ""]))
    assert main(["library", "show", str(bomb)]) == 2
    assert "YAML document refused: the aliases of this document expand" in capsys.readouterr().err
    assert main(["run", "--source", "sim:teadomain?n=1", "--detector-setting", "x=[a", "--max-frames", "1"]) == 2
    assert "--detector-setting x:1: invalid YAML" in capsys.readouterr().err


def test_help_everywhere(capsys: pytest.CaptureFixture[str]) -> None:
    for cmd in ([], ["show"], ["validate"], ["draw"], ["convert"], ["sample"], ["generate"], ["list"]):
        with pytest.raises(SystemExit) as info:
            main(["library", *cmd, "--help"])
        assert info.value.code == 0
        assert "usage: parc library" in capsys.readouterr().out
    assert main(["library"]) == 2


def test_validate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "good.yaml"
    good.write_text("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n")
    assert main(["library", "validate", str(good)]) == 0
    assert "good.yaml: ok (1 goals" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, <b\n")
    assert main(["library", "validate", str(good), str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"parc: error: {bad}:4: rules.G: malformed rule body" in err
    assert "Traceback" not in err
    warn = tmp_path / "warn.yaml"
    warn.write_text("terminals: [a, b, c]\ngoals: [G]\nrules:\n  G: a, b\n")
    assert main(["library", "validate", str(warn)]) == 0
    assert f"parc: warning: {warn}:1: symbols unreachable from any goal: c" in capsys.readouterr().err
    assert main(["library", "validate", "--strict", str(warn)]) == 2


def test_bad_library_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["library", "show", "no-such-library"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("parc: error: unknown example library 'no-such-library'") and "Traceback" not in err


def test_convert_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "tea.yaml"
    assert main(["library", "convert", "teadomain", str(out)]) == 0
    assert load_library(out) == load_library("teadomain")
    txt = tmp_path / "exp2.txt"
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        assert main(["library", "convert", "exp2", str(txt)]) == 0
    assert "parc: warning: PARC-PR integer format: the noise model not written" in capsys.readouterr().err
    assert load_library(txt).rules == load_library("exp2").rules
    assert main(["library", "convert", "exp2", str(tmp_path / "x.json")]) == 2


def test_sample(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["library", "sample", "exp2", "-n", "3", "--seed", "4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3
    rec = json.loads(lines[0])
    assert rec["library"] == "exp2" and rec["seed"] == 4 and len(rec["actions"]) == 9
    out = tmp_path / "s.jsonl"
    assert main(["library", "sample", "teadomain", "-n", "5", "--clean", "-o", str(out)]) == 0
    scen = load_scenarios(out)
    assert len(scen) == 5 and all(s.actions == s.observed for s in scen)
    assert main(["library", "sample", "exp2", "-n", "2", "--mode", "uniform"]) == 0


def test_generate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "g.yaml"
    assert main(["library", "generate", "--preset", "paper-exp2", "--seed", "3", "-o", str(out)]) == 0
    lib = load_library(out)
    assert lib.name == "paper-exp2" and len(lib.goals) == 5
    assert (
        main(["library", "generate", "--actions", "4", "--goals", "2", "--depth", "3", "--family", "alternating"]) == 0
    )
    assert "goals: [G0, G1]" in capsys.readouterr().out
    assert main(["library", "generate", "--actions", "4"]) == 2
    assert "expected --preset or both --actions and --goals; missing --goals" in capsys.readouterr().err
    assert main(["library", "generate", "--actions", "0", "--goals", "2"]) == 2
    assert "n_actions: expected an integer >= 1, found 0" in capsys.readouterr().err


def test_draw(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dot = tmp_path / "tea.dot"
    assert main(["library", "draw", "teadomain", "-o", str(dot)]) == 0
    assert dot.read_text().startswith('digraph "teadomain"')
    svg = tmp_path / "tea.svg"
    code = main(["library", "draw", "teadomain", "-o", str(svg)])
    assert (tmp_path / "tea.dot").exists()
    if shutil.which("dot"):
        assert code == 0 and "<svg" in svg.read_text()
    else:  # pragma: no cover - Graphviz absent
        assert code == 2 and "needs the Graphviz program 'dot'" in capsys.readouterr().err
