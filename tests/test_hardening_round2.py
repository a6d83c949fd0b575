"""Issue 22 (hardening, round 2): each case the independent campaign found on PARC 0.2, as a one-line reproducer.

Every test runs the real entry point ``parc.cli.main`` (or the public reader) on the case and checks the answer:
exit 2 with a located ``parc: error: FILE:LINE: …`` message, or the right result, quickly.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import sys
import time
import warnings
from pathlib import Path

import pytest

from conftest import tiny_tmpfs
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
    belief = next(r for r in map(json.loads, out.splitlines()) if r.get("type") == "belief")
    assert belief["goals"]["G"] == pytest.approx(1.0)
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
    records = [json.loads(x) for x in out.splitlines()]
    assert [r["symbol"] for r in records if r["type"] == "observation"] == ["a", "b"]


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


# -- 2. internal errors ------------------------------------------------------------------------------------
def _nested(kind: str, n: int) -> str:
    pairs = {"()": ["()"], "<>": ["<>"], "[]": ["[]"], "mixed": ["()", "<>", "[]"]}[kind]
    opens = "".join(pairs[k % len(pairs)][0] for k in range(n))
    closes = "".join(pairs[k % len(pairs)][1] for k in reversed(range(n)))
    return opens + "a" + closes


@pytest.mark.parametrize("kind", ["()", "<>", "[]", "mixed"])
@pytest.mark.parametrize("command", [["library", "validate"], ["recognize"], ["sim", "-n", "1"]])
def test_deeply_nested_bodies_are_refused_with_the_line(
    kind: str, command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lib = _lib(tmp_path, f'terminals: [a, b]\ngoals: [G]\nrules:\n  G: "{_nested(kind, 450)}, b"\n')
    argv = [*command, lib] + (["-o", str(tmp_path / "out")] if command[0] == "sim" else [])
    code, _, err = _cli(argv, capsys, stdin=b"a\n")
    assert code == 2, err
    assert "lib.yaml:4: rules.G: malformed rule body" in err and "nested more than 32 levels" in err
    assert len(err) < 2000  # the body is not printed whole


def test_nesting_within_the_limit_still_reads() -> None:
    from parc.plan.notation import MAX_NESTING, parse_body

    assert parse_body(_nested("mixed", MAX_NESTING) + ", b").body_text().endswith("a]]]]]]]]]], b")
    with pytest.raises(ValueError, match="nested more than"):
        parse_body(_nested("mixed", MAX_NESTING + 1) + ", b")


def _png_header(w: int, h: int) -> bytes:
    import struct
    import zlib

    def chunk(t: bytes, d: bytes) -> bytes:
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def _jpeg_header(w: int, h: int) -> bytes:
    import struct

    app0 = b"\xff\xe0" + struct.pack(">H", 16) + b"JFIF\0\x01\x01\0\0\x01\0\x01\0\0"
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, h, w, 1) + b"\x01\x11\x00"
    return b"\xff\xd8" + app0 + sof + b"\xff\xd9"


def test_image_size_is_read_from_the_header() -> None:
    from parc.safeimage import image_size

    cv2 = pytest.importorskip("cv2")
    import numpy as np

    for ext in (".png", ".jpg", ".bmp", ".tiff", ".webp", ".ppm"):
        ok, buf = cv2.imencode(ext, np.zeros((37, 53, 3), np.uint8))
        if ok:
            assert image_size(buf.tobytes()) == (53, 37), ext
    assert image_size(_png_header(65535, 65535)) == (65535, 65535)
    assert image_size(_jpeg_header(65535, 65535)) == (65535, 65535)
    assert image_size(b"\x89PNG") is None and image_size(b"") is None


@pytest.mark.parametrize("header", [_png_header, _jpeg_header])
def test_image_folder_with_a_huge_header_is_skipped_with_the_file(
    header: object, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cv2 = pytest.importorskip("cv2")
    import numpy as np

    from parc.sources.folder import open_folder

    calls: list[int] = []
    real = cv2.imdecode
    monkeypatch.setattr(cv2, "imdecode", lambda *a: calls.append(len(a[0])) or real(*a))
    monkeypatch.setattr(cv2, "imread", lambda *a: pytest.fail("cv2.imread must not run on an unchecked file"))
    ok = cv2.imencode(".png", np.zeros((24, 32, 3), np.uint8))[1].tobytes()
    depth = cv2.imencode(".png", np.zeros((24, 32), np.uint16))[1].tobytes()
    ext = ".png" if header is _png_header else ".jpg"
    for k in range(3):
        (tmp_path / f"color_{k:06d}{ext}").write_bytes(header(65535, 65535) if k == 1 else ok)  # type: ignore[operator]
        (tmp_path / f"depth_{k:06d}.png").write_bytes(depth)
    src = open_folder(tmp_path)
    frames = list(src)
    assert len(frames) == 2
    assert any("65535×65535" in s and f"color_000001{ext}" in s for s in src.skipped)
    assert len(calls) == 4  # the huge one never reached the decoder


def test_huge_compressed_ros_image_is_refused() -> None:
    pytest.importorskip("cv2")
    from types import SimpleNamespace

    from parc.errors import SourceError
    from parc.ros.images import compressed_image_to_bgr

    with pytest.raises(SourceError, match=r"^/cam: the image header claims 65535×65535"):
        compressed_image_to_bgr(SimpleNamespace(data=_png_header(65535, 65535), format="png"), where="/cam")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("parc_recording: 1\nx: " + "[" * 100_000 + "]" * 100_000 + "\n", r"run\.mcap\.parc\.yaml:2: YAML document refused: nested"),
        ("parc_recording: 1\nx: " + "7" * 5000 + "\n", r"run\.mcap\.parc\.yaml:2: cannot read the value"),
        ("parc_recording: 1\nx: &a [*a]\n", r"run\.mcap\.parc\.yaml:2: YAML document refused"),
        ("parc_recording: 1\nx: [\n", r"run\.mcap\.parc\.yaml:\d+: invalid YAML"),
        ("parc_recording: 1\nx: \xff\n", None),
    ],
)
def test_sidecars_are_read_through_safeyaml(text: str, expected: str | None, tmp_path: Path) -> None:
    from parc.errors import SourceError
    from parc.sim.recording import read_sidecar, recorded_detector_settings

    bag = tmp_path / "run.mcap"
    bag.write_bytes(b"")
    side = tmp_path / "run.mcap.parc.yaml"
    if expected is None:
        side.write_bytes(text.encode("latin-1"))
        expected = r"run\.mcap\.parc\.yaml:2: invalid UTF-8"
    else:
        side.write_text(text, encoding="utf-8")
    t0 = time.process_time()
    with pytest.raises(SourceError, match=expected):
        read_sidecar(bag)
    with pytest.raises(SourceError, match=expected):
        recorded_detector_settings(str(bag))
    assert time.process_time() - t0 < 5


def test_sim_index_with_hostile_json_is_a_located_error(tmp_path: Path) -> None:
    from parc.errors import SourceError
    from parc.sim.recording import SimRecordingSource

    (tmp_path / "sequences.jsonl").write_text("[" * 100_000 + "]" * 100_000 + "\n", encoding="utf-8")
    with pytest.raises(SourceError, match=r"sequences\.jsonl:1: .*expected one JSON object"):
        SimRecordingSource(tmp_path)
    (tmp_path / "sequences.jsonl").write_text('{"folder": ' + "9" * 5000 + "}\n", encoding="utf-8")
    with pytest.raises(SourceError, match=r"sequences\.jsonl:1: .*expected one JSON object"):
        SimRecordingSource(tmp_path)


# -- 3. hangs and memory: sizes estimated at validation ------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        # a goal repeated inside its own body: the recursion branches at each of its levels
        ('terminals: [a, b]\ngoals: [G0, G1]\nrules:\n  G0: ["G0{1,3}", a]\n  G1: b\n', r"^lib\.yaml:4: rules: .*'G0'.*next actions \(recursion through"),
        ('terminals: [Boil, Tea]\ngoals: [TeaMaking]\nrules:\n  TeaMaking: ["((TeaMaking{2})+)", "Boil, Tea"]\n', r"^lib\.yaml:4: rules: .*recursion through 'TeaMaking'"),
        ('terminals: [a, b]\ngoals: [G0, G2]\nrules:\n  G0: ["((G0{1,3}), G2?)", a]\n  G2: b\n', r"^lib\.yaml:4: rules: .*recursion through 'G0'"),
        # expansion size computed before expanding
        ('terminals: [a]\ngoals: [G]\nrules:\n  G: "((a{20}){20}){20}"\n', r"^lib\.yaml:4: rules: a plan of 'G' can have 8,000 steps"),
        ("terminals: [a]\ngoals: [G]\nrules:\n  G: \"" + ", ".join(["a"] * 3000) + "\"\n", r"^lib\.yaml:4: rules: a plan of 'G' can have 3,000 steps"),
        # a 5,000-item any-order body
        (
            "terminals: [" + ", ".join(f"t{k}" for k in range(5000)) + "]\ngoals: [G]\nrules:\n  G: \"<"
            + ", ".join(f"t{k}" for k in range(5000)) + ">\"\n",
            r"^lib\.yaml:4: rules: a plan of 'G' can have 5,000 steps",
        ),
        (
            "terminals: [" + ", ".join(f"t{k}" for k in range(100)) + "]\ngoals: [G]\nrules:\n  G: \"<"
            + ", ".join(f"<t{k}, t{k + 1}>" for k in range(0, 100, 2)) + ">\"\n",
            None,  # 100 steps, 100 next actions from the start: within every limit
        ),
        # round 2: a 500-item any-order body validated, then took 11 CPU s and 1.1 GB to sample
        (
            "terminals: [" + ", ".join(f"t{k}" for k in range(500)) + "]\ngoals: [G]\nrules:\n  G: \"<"
            + ", ".join(f"t{k}" for k in range(500)) + ">\"\n",
            r"^lib\.yaml:4: rules: one execution state of 'G' can have up to 500 next actions .*62,500",
        ),
        # round 2: 4,000 terminals with mislabeled noise took 65 CPU s and 3.3 GB to recognize
        (
            "terminals: [" + ", ".join(f"t{k}" for k in range(4000)) + "]\ngoals: [G]\nrules:\n  G: t0, t1\n"
            "noise: {mislabeled: 0.1}\n",
            r"^lib\.yaml:1: terminals: 4,000 terminal actions with mislabeled noise.*at most 1,000",
        ),
        # round 2: 10^5 clean terminals took 18 CPU s to build a recognizer
        (
            "terminals: [" + ", ".join(f"t{k}" for k in range(100_000)) + "]\ngoals: [G]\nrules:\n  G: t0, t1\n",
            r"^lib\.yaml:1: terminals: 100,000 terminal actions \(expected at most 30,000",
        ),
        # noise over 10^4 terminals: square tables
        (
            "terminals: [" + ", ".join(f"t{k}" for k in range(10_000)) + "]\ngoals: [G]\nrules:\n  G: t0, t1\n"
            "noise: {extraneous: 0.1}\n",
            r"^lib\.yaml:1: terminals: 10,000 terminal actions with mislabeled or extraneous noise",
        ),
    ],
)
def test_sizes_are_bounded_at_validation(text: str, expected: str | None) -> None:
    t0 = time.process_time()
    if expected is None:
        _load(text)
    else:
        with pytest.raises(PlanLibraryError, match=expected):
            _load(text)
    assert time.process_time() - t0 < 10


def test_linear_recursion_and_repetition_still_validate_and_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (
        "terminals: [Boil, Tea, Hold(mug)]\ngoals: [G0]\nrules:\n"
        '  G0: ["((Boil*, Tea)+, <Hold(mug)>*)", "(G0, Tea)"]\n'
    )
    lib = _lib(tmp_path, text)
    t0 = time.monotonic()
    code, out, err = _cli(["recognize", "--json", lib], capsys, stdin=b"Boil\nTea\nHold(mug)\nTea\n" * 5)
    assert code == 0, err
    assert sum(json.loads(x)["type"] == "belief" for x in out.splitlines()) == 20
    assert time.monotonic() - t0 < 60  # generous on a loaded machine; seconds when quiet


def test_clean_library_with_many_terminals_builds_no_square_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import tracemalloc

    from parc.plan.execution import ExecutionModel

    ts = [f"t{k}" for k in range(20_000)]
    lib = _load("terminals: [" + ", ".join(ts) + "]\ngoals: [G, H]\nrules:\n  G: t0, t1\n  H: t2, t3\n")
    tracemalloc.start()
    ExecutionModel(lib)  # type: ignore[arg-type]
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 200e6  # 0.2 built 20,000 × 20,000 confusion entries


@pytest.mark.parametrize(
    "text",
    [
        # one 2 kB body aliased by 10,000 rules; a 100k-character name aliased 5,000 times; a 1 MB label x 2,000
        "terminals: [a]\ngoals: [R0]\nrules:\n  R0: &b \"" + ", ".join(["a"] * 700) + "\"\n"
        + "".join(f"  R{k}: *b\n" for k in range(1, 10_000)),
        "terminals: [&n " + "x" * 100_000 + "]\ngoals: [G]\nrules:\n  G: {body: a, label: *n}\n"
        + "".join(f"  G{k}: {{body: *n}}\n" for k in range(5000)),
        "terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - {body: a, label: &l " + "y" * 1_000_000 + "}\n"
        + "    - {body: b, label: *l}\n" * 2000,
    ],
)
def test_alias_fan_out_is_bounded_by_the_text_it_stands_for(text: str) -> None:
    t0 = time.process_time()
    with pytest.raises(PlanLibraryError, match=r"^lib\.yaml:\d+:\d+: YAML document refused: the aliases of this document expand to more than 250,000 characters"):
        _load(text)
    assert time.process_time() - t0 < 10


# -- 6. outputs: locks on the resolved file, folders owned by a command, dangling links, full disks --------------
def test_a_symlink_or_hard_link_to_a_locked_file_is_refused(tmp_path: Path) -> None:
    import os

    from parc.runtime import OutputLock, OutputLockedError

    log = tmp_path / "events.jsonl"
    log.write_text("")
    other = tmp_path / "other"
    other.mkdir()
    (other / "sym.jsonl").symlink_to(log)
    os.link(log, other / "hard.jsonl")
    with OutputLock(log, folder=False):
        for alias in (other / "sym.jsonl", other / "hard.jsonl", tmp_path / "x" / ".." / "events.jsonl"):
            with pytest.raises(OutputLockedError, match="another PARC run is writing"):
                OutputLock(alias, folder=False).acquire()
    with OutputLock(other / "hard.jsonl", folder=False):  # released: free again
        pass
    assert not list(tmp_path.glob(".*.parc-lock")) and not (tmp_path / ".parc-lock").exists()


@pytest.mark.parametrize("written", ["out.mp4", ".out.mp4.writing.mp4", "out.partial.avi", "run.rrd", "events.jsonl"])
def test_a_hard_link_to_a_file_created_after_the_lock_is_refused(tmp_path: Path, written: str) -> None:
    """Round 2: run A locks a NEW output (no inode to lock yet), its sink creates the file (or, for a video, the
    hidden MP4 and the crash-safe copy it writes meanwhile); a hard link to that file is then the output of run B."""
    import os

    from parc.runtime import OutputLock, OutputLockedError

    target = tmp_path / ("out.mp4" if written.endswith((".mp4", ".avi")) else written)
    other = tmp_path / "other"
    other.mkdir()
    with OutputLock(target, folder=False):
        (tmp_path / written).write_bytes(b"frames")  # what the sink creates once the run has started
        os.link(tmp_path / written, other / ("link" + Path(written).suffix))
        with pytest.raises(OutputLockedError, match=r"same file \(hard link or other path: .*" + re.escape(written)):
            OutputLock(other / ("link" + Path(written).suffix), folder=False).acquire()
        with OutputLock(other / "unrelated.mp4", folder=False):  # an unrelated output is not refused
            pass
    with OutputLock(other / ("link" + Path(written).suffix), folder=False):  # A ended: free again
        pass


def test_a_hard_link_to_a_video_being_written_is_refused_from_the_cli(tmp_path: Path) -> None:
    """End to end: ``parc run -o a.mp4`` runs; ``ln a-file link.mp4``; ``parc run -o link.mp4 --overwrite`` is
    refused with exit 2 (it would have truncated the first run's video)."""
    pytest.importorskip("cv2")
    import os
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    first = subprocess.Popen(
        [sys.executable, "-m", "parc", "run", "--source", "sim://teadomain?n=8&width=64&height=48", "-o",
         str(tmp_path / "a.mp4"), "--no-live"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
    )
    try:
        written: list[Path] = []
        deadline = time.monotonic() + 120
        while not written and time.monotonic() < deadline and first.poll() is None:
            written = [p for p in tmp_path.iterdir() if p.suffix in (".mp4", ".avi") and p.stat().st_size > 0]
            time.sleep(0.2)
        if not written:
            pytest.skip(f"the first run wrote no video in time (exit {first.poll()})")
        os.link(written[0], tmp_path / "link.mp4")
        second = subprocess.run(
            [sys.executable, "-m", "parc", "run", "--source", "sim://teadomain?n=1&width=64&height=48", "-o",
             str(tmp_path / "link.mp4"), "--overwrite", "--no-live", "--max-frames", "3"],
            capture_output=True, text=True, env=env, timeout=300,
        )
        assert first.poll() is None, "the first run ended before the second started: nothing was tested"
        assert second.returncode == 2, second.stderr[-2000:]
        assert "another PARC run is writing into the same file" in second.stderr
    finally:
        first.terminate()
        first.communicate(timeout=120)


def test_event_log_through_a_hard_link_is_refused_by_the_open_file_lock(tmp_path: Path) -> None:
    import os

    from parc.errors import SinkError
    from parc.sinks.jsonl import JsonlSink

    first = JsonlSink(tmp_path / "a.jsonl")
    os.link(tmp_path / "a.jsonl", tmp_path / "b.jsonl")
    with pytest.raises(SinkError, match="another process is writing this event log"):
        JsonlSink(tmp_path / "b.jsonl", truncate=True)
    first.close()
    lines = (tmp_path / "a.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["type"] == "header" and json.loads(lines[-1])["type"] == "end"  # nothing lost


def test_a_folder_owned_by_a_command_excludes_a_file_run_in_it(tmp_path: Path) -> None:
    from parc.runtime import OutputLock, OutputLockedError

    d = tmp_path / "demo"
    with OutputLock(d, folder=True), pytest.raises(OutputLockedError, match="its folder"):  # parc demo --out demo
        OutputLock(d / "events.jsonl", folder=False).acquire()  # parc run --sink demo/events.jsonl
    with OutputLock(d / "events.jsonl", folder=False):
        with pytest.raises(OutputLockedError):
            OutputLock(d, folder=True).acquire()
        with OutputLock(d / "other.jsonl", folder=False):  # two files in one folder are fine
            pass


@pytest.mark.parametrize("command", [["eval", "teadomain", "{t}", "--no-plots"], ["bench", "cost", "--trials", "1", "--no-plots"]])
def test_eval_and_bench_report_folders_are_locked(tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str]) -> None:
    """Round 2: ``parc eval -o D`` / ``parc bench … -o D`` own D (their CSV and JSON reports): a second run into D
    while one writes it is refused, before it writes anything; a refused run leaves no folder behind."""
    from parc.runtime import OutputLock

    trace = tmp_path / "t.txt"
    trace.write_text("Hold(waterpitcher) Hold(teakettle) | TeaMaking\n", encoding="utf-8")
    argv = [a.replace("{t}", str(trace)) for a in command]
    d = tmp_path / "reports"
    with OutputLock(d, folder=True):  # another run writing D
        code, _, err = _cli([*argv, "-o", str(d)], capsys)
    assert code == 2 and "another PARC run is writing into this output folder" in err, err
    assert not [q.name for q in d.iterdir()]  # nothing written
    with OutputLock(d / "summary.csv", folder=False):  # a run writing one file inside D excludes it too
        code, _, err = _cli([*argv, "-o", str(d)], capsys)
    assert code == 2 and "another PARC run" in err, err
    new = tmp_path / "new"
    trace.write_text("Hold(nothing) | NoSuchGoal\n", encoding="utf-8")
    if argv[0] == "eval":  # refused after the lock (an unknown goal): the folder the lock made is removed
        code, _, err = _cli([*argv, "-o", str(new)], capsys)
        assert code == 2 and not new.exists(), err


def test_outputs_through_a_dangling_symlink_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "elsewhere").mkdir()
    link = tmp_path / "events.jsonl"
    link.symlink_to(tmp_path / "elsewhere" / "missing.jsonl")
    code, _, err = _cli(["run", "--source", "sim://teadomain?n=1", "--sink", str(link), "--no-live", "--max-frames", "2"], capsys)
    assert code == 2 and "dangling symbolic link" in err and str(link) in err
    assert not (tmp_path / "elsewhere" / "missing.jsonl").exists()


def test_rerun_file_on_a_full_disk_is_an_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("rerun")
    import shutil
    from collections import namedtuple

    from parc.errors import SinkError
    from parc.sinks.rerun import RerunSink

    sink = RerunSink(str(tmp_path / "run.rrd"))
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9, 0))  # what a full disk reports
    with pytest.raises(SinkError, match=r"run\.rrd: cannot write the Rerun recording: the disk is full"):
        sink.close()


def test_rerun_file_on_a_real_full_tmpfs_exits_2(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    import subprocess

    with tiny_tmpfs(tmp_path / "small", "200k") as mnt:
        env = {**__import__("os").environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
        proc = subprocess.run(
            [sys.executable, "-m", "parc", "run", "--source", "sim://teadomain?n=1", "--sink", f"rerun:{mnt}/run.rrd",
             "--no-live", "--max-frames", "60"],
            capture_output=True, text=True, env=env, timeout=300,
        )
        assert proc.returncode == 2, proc.stderr[-2000:]
        assert "run.rrd" in proc.stderr and "Traceback" not in proc.stderr


_FULL_DISK_COMMANDS = {
    "event log": ["run", "--source", "sim://teadomain?n=1&width=64&height=48", "--sink", "{m}/events.jsonl", "--no-live"],
    "sim folder": ["sim", "teadomain", "-o", "{m}/sim", "--width", "64", "--height", "48", "--fps", "5"],
    "sim bag": ["sim", "teadomain", "-o", "{m}/run.mcap", "--width", "64", "--height", "48", "--fps", "5"],
    "eval report": ["eval", "teadomain", "{t}", "--no-plots", "-o", "{m}/ev"],
    "sampled scenarios": ["library", "sample", "teadomain", "-n", "3000", "-o", "{m}/s.jsonl"],
    "converted library": ["library", "convert", "kitchen-coco", "-o", "{m}/lib.yaml"],
}


@pytest.mark.parametrize("sink", sorted(_FULL_DISK_COMMANDS))
def test_every_sink_reports_a_full_disk_with_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], sink: str) -> None:
    """Round 2: a full disk (a 64 kB tmpfs filled up) is exit 2 with the path for every sink and report, never exit 0
    or a traceback (the Rerun recording has its own tests above; the MP4/AVI video, tests/test_reliability.py)."""
    import os

    if sink == "sim bag":
        pytest.importorskip("rosbags")
    trace = tmp_path / "t.txt"
    trace.write_text("TeaMaking : Hold(waterpitcher) Hold(teakettle)\n" * 20, encoding="utf-8")
    with tiny_tmpfs(tmp_path / "full", "64k") as mnt:
        fd = os.open(mnt / "filler", os.O_WRONLY | os.O_CREAT)
        with contextlib.suppress(OSError):
            for _ in range(64):
                os.write(fd, b"\0" * 4096)
        os.close(fd)
        argv = [a.replace("{m}", str(mnt)).replace("{t}", str(trace)) for a in _FULL_DISK_COMMANDS[sink]]
        code, _, err = _cli(argv, capsys)
    assert code == 2, err[-2000:]
    assert "Traceback" not in err and "internal error" not in err, err[-2000:]
    assert str(mnt) in err and re.search(r"no space left|disk is full", err, re.IGNORECASE), err[-2000:]


def test_sim_refuses_a_long_execution_before_rendering(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Round 2: ``((a){8}){19}`` (152 actions, about 12,000 frames at 30 fps) rendered every frame for tens of
    seconds; an execution over ``--max-frames`` (default 2,000) is refused before anything is opened or written,
    naming its length and the option; a higher ``--max-frames`` renders it."""
    lib = _lib(tmp_path, 'terminals: [a, b]\ngoals: [G]\nrules:\n  G: "((a){8}){19}"\n')
    out = tmp_path / "out"
    t0 = time.process_time()
    code, _, err = _cli(["sim", lib, "-o", str(out), "--width", "64", "--height", "48"], capsys)
    assert code == 2 and time.process_time() - t0 < 10
    assert re.search(r"execution 0 \(G, 152 actions\) has [\d,]+ frames at 30 fps, over --max-frames 2,000", err), err
    assert "pass --max-frames" in err and not out.exists()
    small = _lib(tmp_path, 'terminals: [a, b]\ngoals: [G]\nrules:\n  G: "(a){3}"\n', "small.yaml")
    code, _, err = _cli(["sim", small, "-o", str(out), "--width", "64", "--height", "48", "--fps", "5", "--max-frames", "10"], capsys)
    assert code == 2 and "over --max-frames 10" in err, err
    n = int(re.search(r"has ([\d,]+) frames", err).group(1).replace(",", ""))  # type: ignore[union-attr]
    code, _, err = _cli(["sim", small, "-o", str(out), "--width", "64", "--height", "48", "--fps", "5",
                         "--max-frames", str(n)], capsys)
    assert code == 0 and f"wrote {n} frames" in err, err


def test_sim_bag_into_a_new_folder_is_readable_by_the_printed_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("rosbags")
    out = tmp_path / "newbag"
    for extra in ([], ["--overwrite"]):
        code, _, err = _cli(["sim", "teadomain", "-o", str(out), "--format", "bag", "-n", "1", "--width", "64",
                             "--height", "48", "--fps", "3", *extra], capsys)
        assert code == 0, err
        cmd = err.split("run PARC on it with: parc ", 1)[1].split("\n")[0].split()
        code, _, err = _cli([*cmd, "--max-frames", "3", "--no-live"], capsys)
        assert code == 0, err


# -- 4. long inputs: a progress line on a terminal ---------------------------------------------------------------
def test_recognize_progress_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    import itertools

    from parc.cli import recognize

    trace = tmp_path / "t.txt"
    trace.write_bytes(b"a\n" * 1024)
    clock = itertools.count(0.0, 1.0)
    monkeypatch.setattr(time, "monotonic", lambda: next(clock))
    with trace.open("rb") as fh:
        bar = recognize._Progress(fh, str(trace))
        for _ in range(1024):
            fh.readline()
            bar.tick()
        bar.finish()
    err = capsys.readouterr().err
    assert "parc recognize: 1,024 observations, 100% of" in err and err.endswith("\n")
