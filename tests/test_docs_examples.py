"""The README's examples work as written, and print what the README says they print.

Every fenced ```bash block of README.md (and of docs/assets.md, docs/evaluation.md and the real-camera openings
of docs/perception.md and docs/io.md) is cut into command lines, and each line runs in ``bash`` with a temporary
folder as its working directory, where ``parc`` is this checkout's ``python -m parc``. A line that needs
hardware, the network or minutes of computing is skipped only when :data:`SKIP` names it, with the reason; every
other line must exit 0. The README's ```python blocks run in the same folder.

A ```text block that follows a code block is what its commands print (stdout and stderr together): every
line of it must appear, in order, among the printed lines. Numbers must be equal as written, or lie within a
range written ``a–b``; on lines that report timings (``ms``, ``fps``, ``… s``) numbers are not compared, since
they depend on the machine (the README says so beside them).

The real-camera examples read ``kitchen.mp4``: the test makes one from the real video
``../shared/data/real-video/sam2_04_coffee.mp4`` (every second frame, 15 fps); a live camera (``realsense://``) cannot run here.
Nothing is copied from the shared data folder (it is found by :func:`parc.datasets.shared_data`), and the asset
registry reads the models from its mirror there (``tests/conftest.py``), so nothing is downloaded.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

import parc

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: Lines that cannot run here, by a substring of the line, and why.
SKIP: dict[str, str] = {
    "scripts/setup": "creates .venv and installs packages (network); test_readme_cli.py and .ci/run check it",
    "scripts/test": "runs this test suite itself",
    "pip install": "installs from the package index (network)",
    "realsense://": "needs a RealSense camera on USB (the same command runs here on kitchen.mp4)",
    "-o ros2": "publishes on the LAN over DDS",
    "parc eval exp2": "minutes on 2 cores (300 traces × pf:1000 and exact); its figures are benchmark output",
    "parc library fit exp2": "10 minutes on 2 cores (53 EM iterations); its figures are benchmark output",
    "parc eval --videos": "the real-camera pipeline on six videos, minutes on 2 cores (tests/test_video_eval.py runs it)",
    "breakfast-train/": "reads ../shared/data relative to the clone (not this temporary folder); minutes on 2 cores, "
    "its figures are benchmark output (docs/benchmarks.md, issue 20)",
    "bench_concurrent.py": "a benchmark script over ../shared/data (minutes on 2 cores; docs/benchmarks.md)",
    "parc-out/merged.jsonl --concurrent": "reads the merged traces the skipped benchmark line writes",
}

#: Only these opening sections of the perception and I/O pages (the rest are API references).
OPENINGS = {"docs/perception.md": "Real camera in one command", "docs/io.md": "Real camera in one command"}

KITCHEN_CLIP = "sam2_04_coffee.mp4"
NUM = r"-?\d+(?:\.\d+)?"
TIMING = re.compile(r"\bms\b|\bfps\b|\d s\b")


@dataclass
class Block:
    lang: str
    text: str
    line: int  # where the block starts in its file
    before: str  # the prose between the previous block and this one
    output: Block | None = field(default=None)  # the ```text block that follows it, if any


def blocks(path: Path, section: str | None = None) -> list[Block]:
    """The fenced blocks of ``path`` (of one ``## section`` only, when named), each code block with its output."""
    text = path.read_text(encoding="utf-8")
    offset = 0
    if section is not None:
        start = text.index(f"## {section}")
        end = text.find("\n## ", start + 1)
        offset = text[:start].count("\n")
        text = text[start : end if end >= 0 else len(text)]
    found: list[Block] = []
    last = 0
    for m in re.finditer(r"^```(\w*)\n(.*?)^```$", text, flags=re.S | re.M):
        blk = Block(m.group(1), m.group(2), offset + text[: m.start()].count("\n") + 1, text[last : m.start()])
        last = m.end()
        if blk.lang == "text" and found and found[-1].lang in ("bash", "python") and found[-1].output is None:
            found[-1].output = blk
        found.append(blk)
    return found


def command_lines(block: Block) -> list[str]:
    """The commands of a bash block: continuations joined; blank and comment-only lines dropped."""
    joined = block.text.replace("\\\n", " ")
    return [ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def skip_reason(line: str) -> str | None:
    return next((why for key, why in SKIP.items() if key in line), None)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(Path(parc.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
    env["PARC_TEST_PYTHON"] = sys.executable
    env.pop("PARC_DEBUG", None)
    return env


PRELUDE = 'set -o pipefail\nparc() { "$PARC_TEST_PYTHON" -m parc "$@"; }\n'


def run_line(line: str, cwd: Path, where: str) -> str:
    """Run one command line in bash; fail with its output unless it exits 0. Returns stdout + stderr."""
    proc = subprocess.run(
        ["bash", "-c", PRELUDE + line],
        cwd=cwd,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, f"{where}: `{line}` exited {proc.returncode}:\n{out[-3000:]}"
    return out


def _line_matches(expected: str, printed: str) -> bool:
    parts = re.split(rf"({NUM}–{NUM}|{NUM})", expected.strip())
    timing = bool(TIMING.search(expected))
    pattern = ""
    checks: list[str] = []
    for i, part in enumerate(parts):
        if i % 2 == 0:
            pattern += r"\s+".join(re.escape(w) for w in re.split(r"\s+", part)) if part.strip() else r"\s*"
        else:
            pattern += f"({NUM})"
            checks.append(part)
    m = re.fullmatch(pattern, printed.strip())
    if m is None:
        return False
    if timing:
        return True
    for want, got in zip(checks, m.groups(), strict=True):
        if "–" in want:
            lo, hi = (float(x) for x in want.split("–"))
            if not lo <= float(got) <= hi:
                return False
        elif want != got:
            return False
    return True


def assert_quoted_output(expected: Block, printed: str, where: str) -> None:
    """Every line of ``expected`` matches a printed line, in order (see the module docstring)."""
    lines = printed.splitlines()
    pos = 0
    for want in (w for w in expected.text.splitlines() if w.strip()):
        hit = next((i for i in range(pos, len(lines)) if _line_matches(want, lines[i])), None)
        assert hit is not None, (
            f"{where} (output block at line {expected.line}): the quoted line\n  {want}\n"
            f"is not printed (in this order); printed:\n" + "\n".join(lines[-60:])
        )
        pos = hit + 1


def _documented_runs(path: Path, section: str | None, cwd: Path, done: set[str]) -> list[str]:
    """Run every code block of ``path`` in ``cwd``; check quoted outputs. Returns what was skipped, with why."""
    rel = path.relative_to(ROOT)
    skipped: list[str] = []
    for blk in blocks(path, section):
        where = f"{rel}:{blk.line}"
        if blk.lang == "yaml":
            saved = re.findall(r"save it as `([^`]+)`", blk.before)
            if saved:
                (cwd / saved[-1]).write_text(blk.text, encoding="utf-8")
            continue
        if blk.lang == "python":
            buf = io.StringIO()
            old = Path.cwd()
            os.chdir(cwd)
            try:
                with contextlib.redirect_stdout(buf):
                    exec(compile(blk.text, where, "exec"), {})
            finally:
                os.chdir(old)
            if blk.output is not None:
                assert_quoted_output(blk.output, buf.getvalue(), where)
            continue
        if blk.lang != "bash":
            continue
        printed: str | None = ""
        for line in command_lines(blk):
            why = skip_reason(line)
            if why is not None:
                skipped.append(f"{where}: {line} ({why})")
                printed = None
                continue
            if line in done:  # the same command in another page: it ran once already, in this folder
                printed = None
                continue
            out = run_line(line, cwd, where)
            printed = None if printed is None else printed + out
            done.add(line)
        if blk.output is not None and printed is not None:
            assert_quoted_output(blk.output, printed, where)
    return skipped


@pytest.fixture
def kitchen_video(tmp_path: Path) -> Path:
    """``kitchen.mp4`` in ``tmp_path``: the real coffee-making video of ``../shared/data/real-video`` (a hand
    holding a mug), every second frame at 15 fps (the README's clip; nothing is copied into the project)."""
    cv2 = pytest.importorskip("cv2")

    from parc.datasets import shared_data_or_none

    root = shared_data_or_none()
    clip = None if root is None else root / "real-video" / KITCHEN_CLIP
    if clip is None or not clip.is_file():
        pytest.skip(f"../shared/data/real-video/{KITCHEN_CLIP} is missing: the real-camera examples cannot run")
    out = tmp_path / "kitchen.mp4"
    cap = cv2.VideoCapture(str(clip))
    writer = None
    i = 0
    while True:
        ok, img = cap.read()
        if not ok:
            break
        if writer is None:
            writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), 15, (img.shape[1], img.shape[0]))
        if i % 2 == 0:
            writer.write(img)
        i += 1
    cap.release()
    assert writer is not None, f"{clip}: no frame could be read"
    writer.release()
    return out


# -- fast checks on the text ----------------------------------------------------------------------
def _all_lines() -> list[tuple[str, str]]:
    pages = [(README, None), *((ROOT / p, s) for p, s in OPENINGS.items())]
    return [(f"{p.name}:{b.line}", ln) for p, s in pages for b in blocks(p, s) if b.lang == "bash" for ln in command_lines(b)]


def test_readme_has_examples_and_every_line_runs_or_says_why_not() -> None:
    lines = _all_lines()
    assert len(lines) >= 15
    ran = [ln for _, ln in lines if skip_reason(ln) is None]
    assert any(ln.startswith("parc demo") for ln in ran)
    assert any("kitchen.mp4" in ln and "kitchen-coco" in ln for ln in ran)
    assert any("realsense://" in ln and "kitchen-coco" in ln for _, ln in lines)  # documented, skipped here


@pytest.mark.parametrize(("where", "line"), _all_lines(), ids=lambda v: str(v)[:60])
def test_every_example_writes_under_parc_out_and_is_valid_shell(where: str, line: str) -> None:
    syntax = subprocess.run(["bash", "-n", "-c", line], capture_output=True, text=True, check=False)
    assert syntax.returncode == 0, f"{where}: `{line}` is not valid shell: {syntax.stderr}"
    if not line.startswith("parc ") and "| parc " not in line:
        return
    tokens = shlex.split(line, comments=True)
    for flag, value in itertools.pairwise(tokens):
        if flag in ("-o", "--out", ">"):
            target = value.split(":", 1)[1] if value.startswith("rerun:") else value
            if value != "ros2":
                assert target.startswith("parc-out/"), f"{where}: `{line}` writes {value} outside parc-out/"


def test_example_outputs_are_ignored_by_git() -> None:
    ignored = (ROOT / ".gitignore").read_text(encoding="utf-8").split()
    assert "parc-out/" in ignored


def test_quoted_output_matching_rules() -> None:
    assert _line_matches("  goal accuracy: 100%", "goal accuracy:   100%")
    assert not _line_matches("goal accuracy: 100%", "goal accuracy: 67%")
    assert _line_matches("P=0.90–1.00 done", "P=0.953 done")
    assert not _line_matches("P=0.90–1.00 done", "P=0.853 done")
    assert _line_matches("mean ms per frame: detect 2.98", "mean ms per frame: detect 7.5")  # timings vary
    assert not _line_matches("t=1 Hold(mug) 0.856", "t=1 Hold(mug) 0.855")


# -- running them ---------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.timeout(600)  # every command of the README, each a fresh process: 300 s was too short at load 8
def test_readme_and_real_camera_examples_run_as_written(tmp_path: Path, kitchen_video: Path) -> None:
    done: set[str] = set()
    skipped = _documented_runs(README, None, tmp_path, done)
    for page, section in OPENINGS.items():
        skipped += _documented_runs(ROOT / page, section, tmp_path, done)
    assert all(skip_reason(s) for s in skipped)
    assert (tmp_path / "parc-out" / "demo" / "events.jsonl").is_file()
    events = (tmp_path / "parc-out" / "kitchen" / "events.jsonl").read_text(encoding="utf-8")
    assert '"Hold(bottle)"' in events  # a real hand holding a real bottle, seen by the real-camera defaults
    left = {p.name for p in tmp_path.iterdir()} - {"parc-out", kitchen_video.name}
    assert not left, f"examples wrote outside parc-out/: {sorted(left)}"


@pytest.mark.slow
@pytest.mark.subprocess
@pytest.mark.parametrize("page", ["docs/assets.md", "docs/evaluation.md"])
def test_docs_examples_run_as_written(page: str, tmp_path: Path) -> None:
    _documented_runs(ROOT / page, None, tmp_path, set())
