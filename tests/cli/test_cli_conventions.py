"""One CLI convention across every command (docs/cli.md), checked command by command.

``-o/--out`` for outputs, ``--overwrite`` to replace one, ``--json`` wherever results are printed, messages
and progress on stderr (progress only on a terminal), data on stdout, exit 2 for bad input without a
traceback. The table below must list every command the parser has: a new command fails
:func:`test_the_table_lists_every_command` until it is added (and so checked).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import pytest

from parc.cli import build_parser, main


@dataclass(frozen=True)
class Conv:
    out: bool = False  # writes files: -o/--out and --overwrite
    json: bool = False  # prints results: --json
    bad: tuple[str, ...] = ()  # arguments that are bad input (exit 2); "{tmp}" is a fresh folder


COMMANDS: dict[str, Conv] = {
    "demo": Conv(out=True, json=True, bad=("--library", "no-such-lib", "--headless", "-o", "{tmp}/d")),
    "run": Conv(out=True, json=True, bad=("--source", "sim://teadomain?n=abc", "--max-frames", "2")),
    "recognize": Conv(json=True, bad=("no-such-lib",)),
    "eval": Conv(out=True, json=True, bad=("teadomain", "{tmp}/missing.txt", "-o", "{tmp}/e")),
    "library fit": Conv(out=True, json=True, bad=("teadomain", "{tmp}/missing.txt", "-o", "{tmp}/f.yaml")),
    "library show": Conv(json=True, bad=("no-such-lib",)),
    "library validate": Conv(json=True, bad=("{tmp}/missing.yaml",)),
    "library draw": Conv(out=True, bad=("no-such-lib", "-o", "{tmp}/x.dot")),
    "library convert": Conv(out=True, bad=("no-such-lib", "-o", "{tmp}/x.yaml")),
    "library sample": Conv(out=True, json=True, bad=("teadomain", "-n", "abc")),
    "library generate": Conv(out=True, json=True, bad=("--goals", "x")),
    "library list": Conv(json=True, bad=("--no-such-option",)),
    "models list": Conv(json=True, bad=("--no-such-option",)),
    "models fetch": Conv(json=True, bad=("no-such-asset",)),
    "models path": Conv(json=True, bad=("no-such-asset",)),
    "sim": Conv(out=True, json=True, bad=("teadomain", "-n", "0", "-o", "{tmp}/s")),
    "bench fig7": Conv(out=True, json=True, bad=("--trials", "0")),
    "bench accuracy": Conv(out=True, json=True, bad=("--noise", "mislabeled=2", "-o", "{tmp}/a")),
    "bench cost": Conv(out=True, json=True, bad=("--recognizers", "pf:zero", "-o", "{tmp}/c")),
    "bench ceiling": Conv(out=True, json=True, bad=("--library", "no-such-lib", "-o", "{tmp}/e")),
    "bench video-exp1": Conv(out=True, json=True, bad=("--conditions", "sideways", "-o", "{tmp}/v1")),
    "bench video-exp2": Conv(out=True, json=True, bad=("--speed", "-1")),
}


def _leaves(parser: argparse.ArgumentParser, prefix: str = "") -> dict[str, argparse.ArgumentParser]:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]  # argparse's own API
    if not subs:
        return {prefix.strip(): parser}
    out: dict[str, argparse.ArgumentParser] = {}
    for name, sp in subs[0].choices.items():
        out.update(_leaves(sp, f"{prefix} {name}"))
    return out


LEAVES = _leaves(build_parser())


def _options(cmd: str) -> set[str]:
    return {s for a in LEAVES[cmd]._actions for s in a.option_strings}


def _code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors and --help
        return int(exc.code or 0)


def test_the_table_lists_every_command() -> None:
    assert set(LEAVES) == set(COMMANDS)


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_help_on_stdout_exit_0(cmd: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert _code([*cmd.split(), "--help"]) == 0
    assert f"usage: parc {cmd}" in capsys.readouterr().out


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_options_follow_the_convention(cmd: str) -> None:
    conv, opts = COMMANDS[cmd], _options(cmd)
    if conv.out:
        assert {"-o", "--out", "--overwrite"} <= opts, cmd
    else:
        assert "--out" not in opts
    assert ("--json" in opts) == conv.json, cmd
    if cmd.startswith("bench ") and not cmd.startswith("bench video"):
        assert "--resume" in opts


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_bad_input_exits_2_with_one_message(cmd: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [*cmd.split(), *(a.replace("{tmp}", str(tmp_path)) for a in COMMANDS[cmd].bad)]
    assert _code(argv) == 2
    cap = capsys.readouterr()
    assert "error:" in cap.err and "Traceback" not in cap.err + cap.out
    assert cap.out == ""  # nothing on stdout: it is for data


# -- behaviour, command by command ----------------------------------------------------------------
def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = _code(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _refused_then_overwritten(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(argv, capsys)
    assert code == 2 and "--overwrite" in err and out == ""
    assert _run([*argv, "--overwrite"], capsys)[0] == 0


@pytest.mark.parametrize(
    ("cmd", "target"),
    [("draw", "lib.dot"), ("convert", "lib.txt"), ("sample", "s.jsonl"), ("generate", "g.yaml")],
)
def test_library_outputs_messages_on_stderr(
    cmd: str, target: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / target
    argv = ["library", cmd, *(["--preset", "paper-exp2"] if cmd == "generate" else ["teadomain"]), "-o", str(out)]
    code, stdout, stderr = _run(argv, capsys)
    assert code == 0 and out.is_file()
    assert stdout == "" and "wrote" in stderr
    _refused_then_overwritten(argv, capsys)


def test_convert_positional_output_is_a_deprecated_alias(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(["library", "convert", "teadomain", str(tmp_path / "a.yaml")], capsys)
    assert code == 0 and (tmp_path / "a.yaml").is_file() and "deprecated" in err and out == ""
    both = ["library", "convert", "teadomain", str(tmp_path / "b.yaml"), "-o", str(tmp_path / "c.yaml")]
    assert _run(both, capsys)[0] == 2


@pytest.mark.parametrize(
    "argv",
    [
        ["library", "show", "teadomain", "--json"],
        ["library", "validate", "teadomain", "exp2", "--json"],
        ["library", "list", "--json"],
        ["library", "generate", "--preset", "paper-exp2", "--json"],
        ["library", "sample", "teadomain", "-n", "3", "--json"],
    ],
)
def test_library_json_is_json(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(argv, capsys)
    assert code == 0
    docs = [json.loads(line) for line in out.splitlines()]
    assert docs and all(isinstance(d, dict | list) for d in docs)
    if argv[1] == "validate":
        assert [d["ok"] for d in docs] == [True, True] and docs[0]["goals"] == 3


def test_bench_json_refuses_a_named_folder_and_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "fig7", "--recognizers", "test_bench_support:toy", "--trials", "3", "--workers", "1"]
    argv += ["--no-plots", "-o", str(tmp_path / "b")]
    code, out, err = _run([*argv, "--json"], capsys)
    assert code == 0 and "fig7 trials" not in err  # no progress bar off a terminal
    doc = json.loads(out)
    assert doc["experiment"] == "fig7" and doc["tables"]["fig7_summary"][0]["trials"] == 3
    code, out, err = _run(argv, capsys)
    assert code == 2 and "--overwrite" in err and "--resume" in err
    code, out, err = _run([*argv, "--resume", "--json"], capsys)
    assert code == 0 and json.loads(out)["resumed"] == 6  # 3 trials × 2 noise conditions
    assert _run([*argv, "--overwrite", "--quiet"], capsys)[:2] == (0, "")


def test_run_save_config_is_protected(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "p.yaml"
    argv = ["run", "--source", "sim://teadomain", "--library", "teadomain", "--save-config", str(cfg)]
    code, out, err = _run(argv, capsys)
    assert code == 0 and cfg.is_file() and out == "" and "wrote" in err
    _refused_then_overwritten(argv, capsys)


@pytest.mark.slow
def test_sim_json_and_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["sim", "teadomain", "-n", "1", "--width", "64", "--height", "48", "-o", str(tmp_path / "s")]
    code, out, err = _run([*argv, "--json"], capsys)
    assert code == 0 and "wrote" in err and "frames" not in err.split("wrote")[0]  # no progress lines when piped
    doc = json.loads(out)
    assert doc["frames"] > 0 and len(doc["executions"]) == 1 and Path(doc["config"]).is_file()
    _refused_then_overwritten(argv, capsys)


def test_run_json_lines_on_stdout_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "--source", "sim://teadomain?n=1&width=320&height=240&speed=2", "--library", "teadomain", "--json"]
    code, out, err = _run(argv, capsys)
    assert code == 0
    lines = [json.loads(line) for line in out.splitlines()]
    assert lines[0]["type"] == "header" and lines[-1]["type"] == "end"  # the event records (docs/schema)
    assert all(d["type"] in ("header", "observation", "belief", "end") for d in lines)
    assert any(d["type"] == "observation" and "symbol" in d for d in lines)
    assert "frames in" in err  # the closing figures are messages when stdout carries JSON


@pytest.mark.slow
def test_demo_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["demo", "--headless", "--no-video", "-n", "1", "-o", str(tmp_path / "d"), "--json"]
    code, out, err = _run(argv, capsys)
    assert code == 0 and "simulated execution" in err
    doc = json.loads(out)
    assert doc["executions"][0]["true_goal"] and (tmp_path / "d" / "summary.json").is_file()
    _refused_then_overwritten(argv, capsys)
