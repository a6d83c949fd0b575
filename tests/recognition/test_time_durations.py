"""Durations and time (issue 20): the log-normal law, the YAML field, the fit, duration evidence, time predictions,
timed traces through the CLI (recognize, library fit, eval)."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from parc.errors import PlanLibraryError, TraceError
from parc.evaluation.timed import (
    TimedObservation,
    TimedTrace,
    fit_durations,
    interleave,
    read_timed_traces,
    write_timed_traces,
)
from parc.plan.durations import DurationModel, LogNormal, fit_lognormal
from parc.plan.io import dump_library, loads_library
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel
from parc.recognition.concurrent import ConcurrentRecognizer

LIB = """
terminals: [a, b, c]
goals: [X, Y]
rules:
  X: "a, b"
  Y: "a, c"
noise: {mislabeled: 0.01, missing: 0.01, extraneous: 0.01}
"""


def test_lognormal_moments_and_remaining() -> None:
    law = LogNormal(median=5.0, sigma=0.6)
    rng = np.random.default_rng(0)
    d = np.exp(rng.normal(math.log(5.0), 0.6, 200_000))
    assert law.mean == pytest.approx(d.mean(), rel=0.01)
    for e in (0.0, 3.0, 8.0):
        left = d[d > e] - e
        assert law.expected_remaining(e) == pytest.approx(left.mean(), rel=0.02)
        assert law.remaining_quantile(e, 0.5) == pytest.approx(float(np.median(left)), rel=0.02)
    assert law.quantile(0.9) == pytest.approx(float(np.quantile(d, 0.9)), rel=0.01)
    fit = fit_lognormal(d[:5000])
    assert fit is not None and fit.median == pytest.approx(5.0, rel=0.03) and fit.sigma == pytest.approx(0.6, rel=0.05)
    gap = fit_lognormal([0, 0, 1.0, 2.0], gap=True)
    assert gap is not None and gap.p_zero == 0.5
    with pytest.raises(ValueError, match="median"):
        LogNormal(median=0, sigma=1)


def test_yaml_round_trip_and_errors() -> None:
    text = LIB + (
        "max_concurrent: 2\nstart_probability: 0.25\n"
        "durations:\n  actions:\n    a: {median: 2, sigma: 0.5, n: 4}\n"
        "  goals:\n    X: {b: {median: 3, sigma: 0.3}}\n  gap: {p_zero: 0.2, median: 1, sigma: 1}\n"
    )
    lib = loads_library(text)
    assert lib.max_concurrent == 2 and lib.start_probability == 0.25
    assert lib.durations is not None and lib.durations.law("b", "X") == LogNormal(3.0, 0.3)
    assert loads_library(dump_library(lib)) == lib
    with pytest.raises(PlanLibraryError, match=r"durations\.goals\.Z.*undefined goal"):
        loads_library(text.replace("X: {b:", "Z: {b:"))
    with pytest.raises(PlanLibraryError, match=r":\d+: .*sigma"):
        loads_library(text.replace("sigma: 0.3", "sigma: -2"))
    with pytest.raises(PlanLibraryError, match="max_concurrent"):
        loads_library(LIB + "max_concurrent: 0\n")


def _lib_with_durations() -> PlanLibrary:
    lib = PlanLibrary(
        ("a", "b", "c"),
        ("X", "Y"),
        ("X", "Y"),
        (Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("a", "c"), ((0, 1),))),
        noise=NoiseModel(mislabeled=0.01, missing=0.01, extraneous=0.01),
    )
    dm = DurationModel(
        actions=(("a", LogNormal(5.0, 0.5)), ("b", LogNormal(3.0, 0.5)), ("c", LogNormal(3.0, 0.5))),
        goals=(("X", "a", LogNormal(2.0, 0.2)), ("Y", "a", LogNormal(10.0, 0.2))),
    )
    return dataclasses.replace(lib, durations=dm)


def test_duration_evidence_moves_the_posterior() -> None:
    lib = _lib_with_durations()
    timed = ConcurrentRecognizer(lib, max_concurrent=1, method="exact")
    plain = ConcurrentRecognizer(lib, max_concurrent=1, method="exact", durations=False)
    assert plain.observe("a", t_start=0.0, t_end=10.0).probability("Y") == pytest.approx(0.5, abs=1e-6)
    assert timed.observe("a", t_start=0.0, t_end=10.0).probability("Y") > 0.99
    # online: the end known later gives the same belief
    online = ConcurrentRecognizer(lib, max_concurrent=1, method="exact")
    online.observe("a", t_start=0.0)
    b = online.end_observation(10.0)
    assert b.probability("Y") == pytest.approx(timed.belief.probability("Y"), abs=1e-9)
    pred = online.predict_times(12.0)
    assert pred is not None and pred.remaining == 0.0
    during = timed.predict_times(4.0, ongoing=True)
    assert during is not None and during.remaining is not None and 4.0 < during.remaining < 8.0


def test_fit_and_interleave() -> None:
    rng = np.random.default_rng(1)
    traces = []
    for i in range(30):
        t = 0.0
        obs = []
        for s, med in (("a", 2.0), ("b", 4.0)):
            d = float(np.exp(rng.normal(math.log(med), 0.3)))
            obs.append(TimedObservation(s, t, t + d, "X"))
            t += d + 1.0
        traces.append(TimedTrace(f"t{i}", tuple(obs), f"P{i % 3}"))
    dm = fit_durations(traces, ("a", "b", "c"), ("X", "Y"))
    law_b = dm.law("b")
    assert law_b is not None and law_b.median == pytest.approx(4.0, rel=0.15)
    assert dm.gap is not None and dm.gap.median == pytest.approx(1.0, rel=0.01)
    y = TimedTrace("y", (TimedObservation("c", 0.0, 1.0, "Y"), TimedObservation("a", 3.0, 4.0, "Y")))
    m = interleave(traces[0], y, rng)
    assert sorted(o.goal for o in m.observations) == ["X", "X", "Y", "Y"]
    assert [o.symbol for o in m.observations if o.goal == "Y"] == ["c", "a"]
    assert all(b.t_start >= a.t_end - 1e-9 for a, b in zip(m.observations, m.observations[1:], strict=False))


def test_timed_files(tmp_path: Path) -> None:
    tr = TimedTrace("one", (TimedObservation("a", 0.0, 1.5, "X"), TimedObservation("b", 2.0, 3.0, "X")))
    p = write_timed_traces([tr], tmp_path / "t.jsonl")
    assert read_timed_traces(p) == [TimedTrace("one", tr.observations)]
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"symbol": "a", "t_start": 2, "t_end": 1}\n', encoding="utf-8")
    with pytest.raises(TraceError, match=r"bad.jsonl:1: .*t_end >= t_start"):
        read_timed_traces(bad)


@pytest.mark.subprocess
def test_cli_recognize_concurrent_timed_and_fit(tmp_path: Path) -> None:
    lib = tmp_path / "lib.yaml"
    lib.write_text(LIB, encoding="utf-8")
    x = TimedTrace("x", (TimedObservation("a", 0.0, 2.0, "X"), TimedObservation("b", 2.5, 5.0, "X")))
    y = TimedTrace("y", (TimedObservation("a", 0.0, 9.0, "Y"), TimedObservation("c", 9.5, 12.0, "Y")))
    train = write_timed_traces([x, y, x, y, x, y], tmp_path / "train.jsonl")
    merged = write_timed_traces([interleave(x, y, np.random.default_rng(0))], tmp_path / "merged.jsonl")
    out = tmp_path / "fitted.yaml"

    def parc(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "parc", *args], capture_output=True, text=True, timeout=300)

    r = parc("library", "fit", str(lib), str(train), "--durations-only", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "durations:" in out.read_text(encoding="utf-8")
    r = parc("recognize", str(out), str(merged), "--concurrent", "2")
    assert r.returncode == 0, r.stderr
    assert "set: {X, Y}" in r.stdout.splitlines()[-2]
    assert "attribution (smoothed)" in r.stdout
    r = parc("recognize", str(out), str(merged), "--concurrent", "2", "--json")
    rows = [json.loads(line) for line in r.stdout.splitlines()]
    assert rows[-1]["attribution_smoothed"] and "times" in rows[-2]["info"]
    r = parc("eval", str(out), str(merged), "--train", str(train), "-o", str(tmp_path / "ev"), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["set_accuracy"] == 1.0
    r = parc("recognize", str(out), str(merged), "--concurrent", "0")
    assert r.returncode == 2 and "error: argument --concurrent" in r.stderr
