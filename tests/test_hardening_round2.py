"""Issue 22 (hardening, round 2): each case the independent campaign found on PARC 0.2, as a one-line reproducer.

Every test runs the real entry point ``parc.cli.main`` (or the public reader) on the case and checks the answer:
exit 2 with a located ``parc: error: FILE:LINE: …`` message, or the right result, quickly.
"""

from __future__ import annotations

import io
import json
import sys
import time
import warnings
from pathlib import Path

import pytest

from parc.cli import main
from parc.errors import PlanLibraryError
from parc.plan.io import loads_library
from parc.plan.library import PlanLibraryWarning


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str], stdin: bytes | None = None) -> tuple[int, str, str]:
    if stdin is not None:
        old = sys.stdin
        sys.stdin = io.TextIOWrapper(io.BytesIO(stdin))
        try:
            code = main(argv)
        finally:
            sys.stdin = old
    else:
        code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _lib(tmp_path: Path, text: str, name: str = "lib.yaml") -> str:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def _load(text: str) -> object:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlanLibraryWarning)
        return loads_library(text, source="lib.yaml")


# -- 1. wrong answers with exit 0 -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "line"),
    [
        ('terminals: [a, b]\ngoals: [G, H]\ngoal_prior: {G: 1, "G ": 0, H: 1}\nrules:\n  G: a\n  H: b\n', 3),
        ('terminals: [a, b]\ngoals: {G: 1, " G": 2}\nrules:\n  G: a\n', 2),
        ('terminals: [a, b]\ngoals: [G]\nrules:\n  G: a\n  "G ": b\n', 5),
        (
            'terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n'
            'noise:\n  mislabeled: 0.1\n  actions:\n    a: {confusion: {b: 1, "b ": 2}}\n',
            8,
        ),
        ('terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\nnoise:\n  extraneous_distribution: {a: 1, " a": 5}\n', 6),
        ('terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\nnoise:\n  actions: {a: {missing: 0.1}, "a ": {missing: 0.5}}\n', 6),
    ],
)
def test_names_are_normalised_before_duplicates_are_checked(text: str, line: int) -> None:
    with pytest.raises(PlanLibraryError, match=rf"^lib\.yaml:{line}: .*duplicate name"):
        _load(text)


def test_space_padded_goal_prior_does_not_silently_zero_a_goal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = _lib(tmp_path, 'terminals: [a, b]\ngoals: [G, H]\ngoal_prior: {G: 1, "G ": 0, H: 1}\nrules:\n  G: a\n  H: b\n')
    code, out, err = _cli(["recognize", lib], capsys, stdin=b"a\n")
    assert code == 2 and "lib.yaml:3: goal_prior: duplicate name 'G'" in err and out == ""


def test_mislabeled_noise_needs_another_action(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = _lib(tmp_path, "terminals: [a]\ngoals: [G]\nrules:\n  G: a\nnoise: {mislabeled: 1.0}\n")
    code, _, err = _cli(["library", "validate", lib], capsys)
    assert code == 2 and "lib.yaml:5: noise.mislabeled" in err and "no other action" in err
    # with two actions it is fine
    lib2 = _lib(tmp_path, "terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\nnoise: {mislabeled: 1.0}\n", "l2.yaml")
    assert _cli(["library", "validate", lib2], capsys)[0] == 0


@pytest.mark.parametrize(
    "text",
    [
        "terminals: [a, b]\ngoals: {G: 1.7e+308, H: 1.7e+308}\nrules:\n  G: a\n  H: b\n",
        "terminals: [a, b]\ngoals: [G, H]\ngoal_prior: {G: 1.7e+308, H: 1.7e+308}\nrules:\n  G: a\n  H: b\n",
    ],
)
def test_overflowing_priors_are_normalised_exactly(text: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = _load(text)
    assert lib.goal_priors == (0.5, 0.5)  # type: ignore[attr-defined]
    path = _lib(tmp_path, text)
    code, out, err = _cli(["recognize", "--json", path], capsys, stdin=b"a\n")
    assert code == 0, err
    assert json.loads(out.splitlines()[0])["goals"]["G"] == pytest.approx(1.0)
    code, out, _ = _cli(["library", "sample", path, "-n", "200", "--seed", "1"], capsys)
    goals = {json.loads(x)["goal"] for x in out.splitlines()}
    assert code == 0 and goals == {"G", "H"}  # 0.2 drew one goal only


def test_overflowing_or_probabilities_are_normalised_exactly(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (
        "terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - {body: a, probability: 1.7e+308}\n"
        "    - {body: b, probability: 1.7e+308}\nnoise:\n  mislabeled: 0.1\n"
        "  extraneous_distribution: {a: 1.7e+308, b: 1.7e+308}\n"
    )
    lib = _load(text)
    assert [r.probability for r in lib.rules] == [0.5, 0.5]  # type: ignore[attr-defined]
    assert lib.noise.extraneous_for(lib.terminals) == {"a": 0.5, "b": 0.5}  # type: ignore[attr-defined]
    code, _, err = _cli(["recognize", _lib(tmp_path, text)], capsys, stdin=b"a\n")
    assert code == 0, err


@pytest.mark.parametrize("data", [b"a\rb\r", b"a\rb", b"a\r\nb\r\n", b"# c\ra\r\rb\r"])
def test_cr_only_line_ends_are_line_ends(data: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = _lib(tmp_path, "terminals: [a, b]\ngoals: [G, H]\nrules:\n  G: a, b\n  H: b\n")
    trace = tmp_path / "t.txt"
    trace.write_bytes(data)
    code, out, err = _cli(["recognize", "--json", lib, str(trace)], capsys)
    assert code == 0, err
    assert [json.loads(x)["observation"] for x in out.splitlines()] == ["a", "b"]


@pytest.mark.parametrize("encoding", ["punycode", "idna", "utf-7", "raw_unicode_escape", "unicode_escape"])
@pytest.mark.parametrize("data", [b"a\n", b"a\xff\n", b"\\N{x}\n", b"+\xff-\n"])
def test_any_codec_error_is_a_located_input_error(
    encoding: str, data: bytes, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lib = _lib(tmp_path, "terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n")
    for stdin in (True, False):
        if stdin:
            code, _, err = _cli(["recognize", "--encoding", encoding, lib], capsys, stdin=data)
        else:
            (tmp_path / "t.txt").write_bytes(data)
            code, _, err = _cli(["recognize", "--encoding", encoding, lib, str(tmp_path / "t.txt")], capsys)
        assert code in (0, 2), err
        if code == 2:
            errors = [x for x in err.splitlines() if x.startswith("parc: error:")]
            assert len(errors) == 1 and ":1:" in errors[0] and "internal" not in err, err


def test_quick() -> None:  # the cases above are each a fraction of a second
    t0 = time.process_time()
    _load("terminals: [a, b]\ngoals: {G: 1.7e+308, H: 1.7e+308}\nrules:\n  G: a\n  H: b\n")
    assert time.process_time() - t0 < 2
