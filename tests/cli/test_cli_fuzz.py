"""Fuzzing the real entry point ``parc.cli.main`` (issue 14 item 4): mutated libraries, configurations, option
values, observation streams and image folders end in exit 0, or exit 2 with a location — never exit 1, never
a traceback. The generators and the judge are those of the campaign script ``benchmarks/fuzz_cli.py`` (which
runs thousands of cases with a timeout each); here a seeded, bounded slice runs in-process."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import load_benchmark

fuzz = load_benchmark("fuzz_cli")


def _campaign(tmp_path: Path, counts: dict[str, int], seed: int, budget_s: float) -> tuple[int, list[str]]:
    """Run the cases in-process until done or ``budget_s`` of this process's CPU time is spent (CPU, not wall
    time: the count of cases run must not fall with the machine's load); the failures, each with its command."""
    rng = np.random.default_rng(seed)
    deadline = time.process_time() + budget_s
    ran, failures = 0, []
    for kind, n in counts.items():
        for k, case in enumerate(fuzz.GENERATORS[kind](rng, n)):
            if time.process_time() > deadline:
                break
            d = tmp_path / f"{kind}{k}"
            d.mkdir()
            out = fuzz.run_in_process(case, d)
            ran += 1
            prob = fuzz.problem(out, d)
            if prob is not None:
                failures.append(f"{prob}: parc {' '.join(a[:80] for a in case.argv)}\n{out.stderr[-800:]}")
    return ran, failures


@pytest.fixture(autouse=True)
def _small_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARC_MAX_INPUT_BYTES", "8M")


def test_a_quick_slice_of_every_kind(tmp_path: Path) -> None:
    counts = {"library": 30, "stream": 30, "config": 10, "option": 20, "folder": 4}
    counts |= {"mapping": 6, "uri": 6, "setting": 6, "labelled": 10}
    ran, failures = _campaign(tmp_path, counts, seed=1, budget_s=20)
    assert ran >= 40, ran
    assert not failures, "\n\n".join(failures[:5])


@pytest.mark.slow
def test_a_larger_slice(tmp_path: Path) -> None:
    counts = {"library": 150, "stream": 150, "config": 40, "option": 60, "folder": 10}
    counts |= {"mapping": 20, "uri": 20, "setting": 20, "labelled": 40}
    ran, failures = _campaign(tmp_path, counts, seed=2, budget_s=25)
    assert ran >= 100, ran
    assert not failures, "\n\n".join(failures[:5])


def test_the_judge() -> None:
    d = Path("/tmp/case")
    ok = [
        fuzz.Outcome(0, "", 0.1),
        fuzz.Outcome(2, "parc: error: /tmp/case/lib.yaml:3:1: YAML syntax error", 0.1),
        fuzz.Outcome(2, "parc: error: <stdin>:2: invalid utf-8 at byte 10", 0.1),
        fuzz.Outcome(2, "usage: …\nparc recognize: error: argument --seed: expected a seed", 0.1),
    ]
    bad = [
        fuzz.Outcome(1, "parc: internal error: RecursionError", 0.1),
        fuzz.Outcome(2, "parc: error: something went wrong", 0.1),
        fuzz.Outcome(2, "Traceback (most recent call last):\n  …\nparc: error: /tmp/case/x", 0.1),
        fuzz.Outcome(None, "", 0.1, "RecursionError: deep"),
    ]
    assert [fuzz.problem(o, d) for o in ok] == [None] * len(ok)
    assert all(fuzz.problem(o, d) for o in bad)


def _mutated_library(seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    _, data = fuzz.library_seeds()[0]
    return fuzz.mutate(data, rng)


@pytest.mark.subprocess
def test_real_subprocess_runs(tmp_path: Path) -> None:
    """The ``parc`` command itself, on mutated libraries and garbage on stdin under a strict UTF-8 locale."""
    env = {**os.environ, "LC_ALL": "C.UTF-8", "PYTHONIOENCODING": "utf-8", "PARC_DEBUG": ""}
    rng = np.random.default_rng(3)
    runs = []
    for k in range(2):
        lib = tmp_path / f"lib{k}.yaml"
        lib.write_bytes(_mutated_library(k))
        runs.append(([sys.executable, "-m", "parc", "library", "sample", str(lib), "-n", "2"], b""))
    garbage = rng.integers(0, 256, size=3000, dtype=np.uint8).tobytes()
    runs.append(([sys.executable, "-m", "parc", "recognize", "teadomain", "--json"], garbage))
    runs.append(([sys.executable, "-m", "parc", "recognize", "teadomain"], b"Hold(mug)\n" + b"{" * 5000 + b"\n"))
    for argv, stdin in runs:
        r = subprocess.run(argv, input=stdin, capture_output=True, env=env, timeout=120)
        err = r.stderr.decode("utf-8", "replace")
        assert r.returncode in (0, 2), (argv, err)
        assert "Traceback" not in err and "internal error" not in err, (argv, err)
        if r.returncode == 2:
            line = [ln for ln in err.splitlines() if "error: " in ln][-1]
            assert str(tmp_path) in line or "<stdin>" in line, line
