"""Every input error is exit 2 with a location (issue 14 item 4): traces and stdin, option values, outputs the
system refuses, the JSON and text files of image folders, the sampler's scenario files."""

from __future__ import annotations

import errno
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from parc.cli import main
from parc.errors import ParcError, SourceError, TraceError
from parc.sources.folder import open_folder
from parc.synth.scenarios import load_scenarios
from parc.traces import MAX_SYMBOL_CHARS, read_observations

TRACE = "Hold(waterpitcher)\nHold(teakettle)\nHold(teabag)\n"


def _code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors
        return int(exc.code or 0)


def _error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    """The error line of a command that must exit 2 (never 1, never a traceback)."""
    code = _code(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "internal error" not in err and "Traceback" not in err
    lines = [ln for ln in err.splitlines() if "error: " in ln]
    assert lines, err
    return lines[-1]


def _stdin(monkeypatch: pytest.MonkeyPatch, data: bytes) -> None:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data), encoding="utf-8", errors="strict"))


# -- observation traces and standard input ------------------------------------------------------------
def test_invalid_utf8_in_a_trace_file_names_line_and_byte(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "obs.txt"
    f.write_bytes(b"Hold(mug)\n\xff\xfeabc\n")
    line = _error(capsys, ["recognize", "teadomain", str(f)])
    assert f"{f}:2: invalid utf-8 at byte 10" in line and "--encoding" in line


def test_invalid_utf8_on_stdin_names_stdin_and_byte(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    _stdin(monkeypatch, b"Hold(mug)\nHold(teabag)\n\xc3(\n")
    line = _error(capsys, ["recognize", "teadomain", "--json"])
    assert "<stdin>:3: invalid utf-8 at byte 23" in line
    assert len(capsys.readouterr().out.splitlines()) == 0  # what came before was already printed (and captured)


@pytest.mark.subprocess
def test_invalid_utf8_on_stdin_under_a_strict_utf8_locale() -> None:
    env = {**os.environ, "LC_ALL": "C.UTF-8", "PYTHONIOENCODING": "utf-8"}
    r = subprocess.run(
        [sys.executable, "-m", "parc", "recognize", "teadomain"],
        input=b"Hold(mug)\n\xff\n",
        capture_output=True,
        env=env,
        timeout=120,
    )
    err = r.stderr.decode()
    assert r.returncode == 2, err
    assert "<stdin>:2: invalid utf-8 at byte 10" in err and "Traceback" not in err
    assert r.stdout.decode().startswith("t=1  Hold(mug)")


def test_encoding_option(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "latin.txt"
    f.write_bytes("Hold(mug)\nHold(th\u00e9)\n".encode("latin-1"))
    assert _code(["recognize", "teadomain", str(f), "--encoding", "latin-1", "--json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["symbol"] for r in rows if r["type"] == "observation"] == ["Hold(mug)", "Hold(th\u00e9)"]
    _stdin(monkeypatch, TRACE.encode("utf-16"))
    assert _code(["recognize", "teadomain", "--encoding", "utf-16", "--json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert len([r for r in rows if r["type"] == "belief"]) == 3 and rows[0]["type"] == "header"
    assert "argument --encoding: expected a text encoding" in _error(capsys, ["recognize", "teadomain", "--encoding", "nope"])
    assert "found the codec 'hex'" in _error(capsys, ["recognize", "teadomain", "--encoding", "hex"])


def test_size_limits_for_files_and_stream_lines(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("PARC_MAX_INPUT_BYTES", "64")
    f = tmp_path / "big.txt"
    f.write_text(TRACE * 3)
    assert f"{f}: the observations are larger than the input limit of 64 bytes" in _error(
        capsys, ["recognize", "teadomain", str(f)]
    )
    _stdin(monkeypatch, TRACE.encode() + b"Hold(" + b"x" * 100 + b")\n")
    assert "<stdin>:4: a line larger than the input limit of 64 bytes" in _error(capsys, ["recognize", "teadomain"])


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ('{"goal": ' + "[" * 5000, "JSON nested too deeply"),
        ('{"goal": "TeaMaking", "seed": ' + "9" * 5000 + "}", "unreadable JSON value: Exceeds the limit (4300 digits)"),
        ('{"library": "t", "goal": "TeaMaking", "actions": [], "observed": ["\\ud800"], "steps": []}', "lone surrogate"),
        ('{"library": "t", "goal": NaN, "actions": [], "observed": [], "steps": []}', ".goal: expected a string"),
        ('{"goal": "TeaMaking",', "invalid JSON at column"),
    ],
)
def test_hostile_json_lines_name_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], line: str, expected: str
) -> None:
    good = '{"library": "t", "goal": "TeaMaking", "actions": [], "observed": ["Hold(mug)"], "steps": []}'
    f = tmp_path / "s.jsonl"
    f.write_text(good + "\n" + line + "\n")
    msg = _error(capsys, ["recognize", "teadomain", str(f)])
    assert f"{f}:2" in msg and expected in msg, msg


def test_a_line_that_is_not_a_symbol(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    _stdin(monkeypatch, b"Hold(mug)\n" + b"[" * (MAX_SYMBOL_CHARS + 1) + b"\n")
    assert "<stdin>:2: a line of 4,097 characters is not an observed symbol" in _error(capsys, ["recognize", "teadomain"])


def test_read_observations_reads_text_and_bytes() -> None:
    text = list(read_observations(io.StringIO(TRACE), "t"))
    data = list(read_observations(io.BytesIO(("\ufeff" + TRACE).encode()), "b"))
    assert text == data and len(text) == 3
    with pytest.raises(TraceError, match=r"^b:1: invalid utf-8 at byte 0"):
        list(read_observations(io.BytesIO(b"\x80\n"), "b"))


# -- option values ------------------------------------------------------------------------------------
SEEDED = [
    ["recognize", "teadomain"],
    ["library", "sample", "teadomain"],
    ["library", "generate", "--actions", "4", "--goals", "2"],
    ["demo", "--headless"],
    ["run", "--source", "sim://teadomain"],
    ["sim", "teadomain", "-o", "x"],
    ["bench", "fig7"],
    ["bench", "video-exp1"],
    ["eval", "teadomain", "t.txt"],
]


@pytest.mark.parametrize("argv", SEEDED, ids=lambda a: " ".join(a[:2]))
@pytest.mark.parametrize("value", ["-1", "9" * 5000, "nan", "1.5", "18446744073709551616"])
def test_bad_seeds_are_refused_everywhere(argv: list[str], value: str, capsys: pytest.CaptureFixture[str]) -> None:
    line = _error(capsys, [*argv, f"--seed={value}"])
    assert "argument --seed: expected a seed" in line and len(line) < 300, line


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["recognize", "teadomain", "--particles"], "--particles"),
        (["recognize", "teadomain", "--top"], "--top"),
        (["recognize", "teadomain", "--budget-ms"], "--budget-ms"),
        (["library", "sample", "teadomain", "-n"], "-n"),
        (["library", "generate", "--goals", "2", "--actions"], "--actions"),
        (["library", "generate", "--goals", "2", "--actions", "3", "--order-probability"], "--order-probability"),
        (["run", "--source", "sim://teadomain", "--max-frames"], "--max-frames"),
        (["run", "--source", "sim://teadomain", "--particles"], "--particles"),
        (["demo", "--egomotion"], "--egomotion"),
        (["sim", "teadomain", "-o", "x", "--fps"], "--fps"),
        (["sim", "teadomain", "-o", "x", "--speed"], "--speed"),
        (["sim", "teadomain", "-o", "x", "--width"], "--width"),
        (["bench", "video-exp2", "--egomotion"], "--egomotion"),
    ],
)
@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e309", "9" * 5000, "-1", "abc", "--"])
def test_bad_numbers_are_refused_with_the_option(
    argv: list[str], option: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    arg = f"{argv[-1]}={value}" if argv[-1].startswith("--") else f"{argv[-1]}{value}"
    line = _error(capsys, [*argv[:-1], arg])
    assert f"argument {option}" in line and len(line) < 300, line


# -- outputs the system refuses ------------------------------------------------------------------------
class _FullDisk(io.StringIO):
    def write(self, s: str) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")


def test_stdout_on_a_full_disk_is_exit_2(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    monkeypatch.setattr(sys, "stdout", _FullDisk())
    code = main(["library", "show", "teadomain"])
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert code == 2 and "<stdout>: cannot write the output (No space left on device)" in err, err


@pytest.mark.subprocess
@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_stdout_to_dev_full_and_a_closed_pipe() -> None:
    with Path("/dev/full").open("wb") as full:
        r = subprocess.run(
            [sys.executable, "-m", "parc", "library", "show", "teadomain"], stdout=full, stderr=subprocess.PIPE, timeout=120
        )
    err = r.stderr.decode()
    assert r.returncode == 2 and "<stdout>: cannot write the output" in err and "Exception ignored" not in err, err
    with subprocess.Popen(
        [sys.executable, "-m", "parc", "library", "sample", "teadomain", "-n", "20000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    ) as p:
        assert p.stdout is not None and p.stderr is not None
        p.stdout.read(10)
        p.stdout.close()  # the reader goes away (`| head -c 10`)
        err = p.stderr.read().decode()
        assert p.wait(120) == 0 and "Exception ignored" not in err and "Traceback" not in err, err


def test_unwritable_outputs_name_the_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    afile = tmp_path / "file"
    afile.write_text("x")
    assert f"{afile}/s.jsonl: cannot write scenarios (Not a directory)" in _error(
        capsys, ["library", "sample", "teadomain", "-o", str(afile / "s.jsonl")]
    )
    assert f"{afile}/out.yaml" in _error(capsys, ["library", "convert", "teadomain", "-o", str(afile / "out.yaml")])
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):  # root ignores the mode: use a folder no one may create files in
            ro = Path("/sys/kernel")
            if not ro.is_dir() or _writable(ro):
                pytest.skip("no read-only folder available")
        line = _error(capsys, ["library", "sample", "teadomain", "-o", str(ro / "s.jsonl")])
        assert f"{ro}/s.jsonl: cannot write scenarios (" in line, line
    finally:
        (tmp_path / "ro").chmod(0o755)


def _writable(folder: Path) -> bool:
    try:
        (folder / ".parc-probe").write_text("")
    except OSError:
        return False
    (folder / ".parc-probe").unlink()
    return True


# -- image folders: intrinsics.json, timestamps.txt, rgb.txt -------------------------------------------
def _pair_folder(d: Path) -> Path:
    d.mkdir()
    np.save(d / "depth_000000.npy", np.ones((4, 6), np.float32))
    cv2 = pytest.importorskip("cv2")
    cv2.imwrite(str(d / "color_000000.png"), np.zeros((4, 6, 3), np.uint8))
    return d


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b'{"width": ' + b"[" * 100_000, "JSON nested too deeply"),
        (b"[1, 2]", "expected a JSON object"),
        (b'{"width": 6, "height": 4, "fx": NaN, "fy": 1, "cx": 3, "cy": 2}', "field 'fx': expected a positive number"),
        (b'{"width": "6", "height": 4, "fx": 1, "fy": 1, "cx": 3, "cy": 2}', "field 'width'"),
        (b'{"width": 6.5, "height": 4, "fx": 1, "fy": 1, "cx": 3, "cy": 2}', "field 'width'"),
        (b'{"width": ' + b"9" * 5000 + b"}", "unreadable JSON value"),
        (b'{"width": 6, "height": 4, "fx": 1, "fy": 1, "cx": 3, "cy": 2, "depth_scale": -1}', "'depth_scale'"),
        (b'{"width": 6, "height": 4, "fx": 1e999, "fy": 1, "cx": 3, "cy": 2}', "field 'fx'"),
        (b'{"width": 6,\n "height": }', ":2: invalid JSON at column 12"),
        (b'{"width": 6, "x": "\xff"}', ":1: invalid UTF-8 at byte 19"),
    ],
)
def test_hostile_intrinsics_json_names_the_file(tmp_path: Path, data: bytes, expected: str) -> None:
    d = _pair_folder(tmp_path / "f")
    (d / "intrinsics.json").write_bytes(data)
    with pytest.raises(SourceError) as info:
        open_folder(d)
    assert str(info.value).startswith(str(d / "intrinsics.json")) and expected in str(info.value), str(info.value)


def test_timestamps_and_lists_name_file_and_line(tmp_path: Path) -> None:
    d = _pair_folder(tmp_path / "f")
    for bad in ("0 nan", "0 inf", "0 1e400", "99999999999999999999999 1.0", "0"):
        (d / "timestamps.txt").write_text(f"# number time\n{bad}\n")
        with pytest.raises(SourceError, match=rf"^{d / 'timestamps.txt'}:2: expected 'number timestamp_s'"):
            open_folder(d)
    (d / "timestamps.txt").write_bytes(b"0 0.0\n\xff\n")
    with pytest.raises(SourceError, match=r"timestamps.txt:2: invalid UTF-8 at byte 6"):
        open_folder(d)
    tum = tmp_path / "tum"
    (tum / "rgb").mkdir(parents=True)
    (tum / "depth").mkdir()
    (tum / "rgb.txt").write_text("1.0 rgb/1.png\ninf rgb/2.png\n")
    with pytest.raises(SourceError, match=r"rgb.txt:2: expected 'timestamp filename' \(a finite time"):
        open_folder(tum)


def test_hostile_intrinsics_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = _pair_folder(tmp_path / "f")
    (d / "intrinsics.json").write_bytes(b"[" * 200_000)
    line = _error(capsys, ["run", "--source", str(d), "--library", "teadomain", "--max-frames", "1", "--no-live"])
    assert f"{d / 'intrinsics.json'}: JSON nested too deeply" in line, line


# -- the sampler's scenario files ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"\xff\n", ":1: invalid UTF-8 at byte 0"),
        (b"[" * 100_000 + b"\n", ":1: JSON nested too deeply"),
        (b'{"seed": ' + b"1" * 5000 + b"}\n", ":1: unreadable JSON value: Exceeds the limit"),
    ],
)
def test_load_scenarios_names_file_and_line(tmp_path: Path, data: bytes, expected: str) -> None:
    f = tmp_path / "s.jsonl"
    f.write_bytes(data)
    with pytest.raises(ParcError) as info:
        load_scenarios(f)
    assert str(info.value).startswith(str(f)) and expected in str(info.value), str(info.value)


# -- other files and values the fuzzer reached ----------------------------------------------------------
def test_an_alias_bomb_in_a_mapping_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parts = ["&l0 [a, a, a, a, a, a, a, a, a, a]"] + [
        f"&l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]" for k in range(1, 9)
    ]
    f = tmp_path / "m.yaml"
    f.write_text("actions: {cup: Hold(mug)}\nignore: [" + ", ".join(parts) + "]\n")
    argv = ["run", "--source", "sim://teadomain?n=1&width=64&height=48&fps=5", "--library", "teadomain"]
    line = _error(capsys, [*argv, "--map-file", str(f), "--max-frames", "2", "--no-live"])
    assert f"{f}:2: YAML document refused: the aliases of this document expand to more than" in line, line


@pytest.mark.parametrize(
    ("query", "expected"),
    [
        ("fps=1e309", "option fps=inf: expected a finite number"),
        ("width=none", "option width=None: expected a number"),
        ("n=nan", "option n=nan: expected a finite number"),
        ("width=64.5", "option width=64.5: expected a whole number"),
        ("seed=-1", "option seed=-1: expected a seed >= 0"),
        ("egomotion=true", "option egomotion=True: expected a number"),
    ],
)
def test_hostile_uri_options_name_the_option(query: str, expected: str, capsys: pytest.CaptureFixture[str]) -> None:
    line = _error(capsys, ["run", "--source", f"sim://teadomain?n=1&{query}", "--max-frames", "2", "--no-live"])
    assert "sim://teadomain" in line and expected in line, line


@pytest.mark.parametrize("setting", ["max_per_class={}", "downscale=[]", "confidence_threshold=[1]", "min_area=nan"])
def test_detector_settings_of_the_wrong_type(setting: str, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["run", "--source", "sim://teadomain?n=1&width=64&height=48&fps=5", "--library", "teadomain"]
    line = _error(capsys, [*argv, "--detector", "marker", "--detector-setting", setting, "--max-frames", "2", "--no-live"])
    assert "detector 'marker'" in line or "marker detector" in line, line


@pytest.mark.parametrize(
    ("name", "data", "expected"),
    [
        ("t.txt", b"TeaMaking : Hold(mug)\n\xff\n", "t.txt:2: invalid UTF-8 at byte 22"),
        ("t.jsonl", b'{"goal": ' + b"[" * 5000 + b"\n", "t.jsonl:1: JSON nested too deeply"),
        ("t.jsonl", b'{"seed": ' + b"7" * 5000 + b"}\n", "t.jsonl:1: unreadable JSON value: Exceeds the limit"),
        ("t.csv", b'sequence,goal,action\n1,Tea,"' + b"x" * 200_000 + b'"\n', "t.csv:2: unreadable CSV row"),
    ],
)
def test_labelled_traces_of_eval_and_fit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, data: bytes, expected: str
) -> None:
    f = tmp_path / name
    f.write_bytes(data)
    line = _error(capsys, ["eval", "teadomain", str(f), "--workers", "1", "--no-plots", "-o", str(tmp_path / "ev")])
    assert expected in line, line
    line = _error(capsys, ["library", "fit", "teadomain", str(f), "-o", str(tmp_path / "f.yaml"), "--workers", "1"])
    assert expected in line, line


@pytest.mark.parametrize("value", ["inf", "1e309", "9" * 5000, "nan", "2025-13-45"])
def test_sim_start_time(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    line = _error(capsys, ["sim", "teadomain", "-o", "x.mcap", f"--start-time={value}"])
    assert "argument --start-time: expected" in line and len(line) < 300, line
