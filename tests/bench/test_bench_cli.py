"""``parc bench`` on the command line: help everywhere, runs that write files, clear errors (exit 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from parc.cli import main


@pytest.mark.parametrize(
    "argv", [["bench", "--help"], *[["bench", e, "--help"] for e in ("fig7", "accuracy", "cost", "ceiling")]]
)
def test_help(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: parc bench" in out


def test_bench_without_experiment(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench"]) == 2
    assert "fig7" in capsys.readouterr().err


def test_fig7_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fig7"
    code = main(
        [
            "bench", "fig7", "--library", "exp2", "--recognizers", "test_bench_support:toy", "--trials", "4",
            "--workers", "1", "--out", str(out), "--no-plots", "--seed", "2",
        ]
    )  # fmt: skip
    assert code == 0
    captured = capsys.readouterr()
    assert "# parc bench fig7" in captured.out
    assert "wrote" in captured.err and "fig7 trials" not in captured.err  # no progress bar off a terminal
    assert (out / "fig7_by_completion.csv").is_file() and (out / "summary.md").is_file()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--recognizers", "pf:zero"], "expected pf:N"),
        (["--recognizers", "nosuchmodule_xyz:factory"], "cannot import module"),
        (["--noise", "mislabeled=2"], "probability"),
        (["--library", "no-such-library"], "no-such-library"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "give one"),
    ],
)
def test_errors_exit_2(extra: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "fig7", "--trials", "2", "--out", str(tmp_path), "--no-progress", "--quiet"]
    if "--recognizers" not in extra:
        argv += ["--recognizers", "test_bench_support:toy"]
    assert main(argv + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith("parc: error:") and message in err


def test_bad_option_value_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["bench", "fig7", "--trials", "0"])
    assert exc.value.code == 2
    assert "expected a number >= 1" in capsys.readouterr().err


def test_library_file_and_two_libraries(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from conftest import TOY
    from parc.corpus import save_library

    lib_file = save_library(TOY, tmp_path / "toy-lib.yaml")
    out = tmp_path / "acc"
    argv = [
        "bench",
        "accuracy",
        "--library",
        str(lib_file),
        "--library",
        "exp2",
        "--recognizers",
        "test_bench_support:toy",
    ]
    argv += ["--noise", "m=0.2,x=0.05", "--trials", "3", "--workers", "1", "--out", str(out), "--no-plots", "--quiet"]
    assert main(argv) == 0
    text = (out / "accuracy.csv").read_text(encoding="utf-8")
    assert "toy-lib," in text and "exp2," in text and "mislabeled=0.2,extraneous=0.05" in text
