"""parc library fit: the exact forward-backward and EM on the execution model."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from parc.cli import main
from parc.corpus import load_library
from parc.evaluation.fit import FitStructure, fit_library, log_likelihood, uniform_start
from parc.evaluation.traces import LabelledTrace
from parc.plan.io import dump_library, loads_library
from parc.recognition.exact import ExactRecognizer
from parc.synth.scenarios import sample_scenarios, save_scenarios

KNOWN = """
name: known
terminals: [a, b, c, d, e, f]
goals: {G1: 0.5, G2: 0.3, G3: 0.2}
rules:
  G1:
    - {body: "a, X", probability: 0.7}
    - {body: "b, X", probability: 0.3}
  G2: "X, f"
  G3:
    - {body: "<e, f>, Y", probability: 0.25}
    - {body: "f, c", probability: 0.75}
  X:
    - {body: "c, d", probability: 0.6}
    - {body: "<d, e>", probability: 0.4}
  Y:
    - {body: "a", probability: 0.8}
    - {body: "b", probability: 0.2}
noise: {mislabeled: 0.1, missing: 0.05, extraneous: 0.08}
"""


def _traces(lib, n: int, seed: int) -> list[LabelledTrace]:  # type: ignore[no-untyped-def]
    return [LabelledTrace(s.goal, s.observed) for s in sample_scenarios(lib, n, seed=seed)]


def _probs(lib) -> dict[str, float]:  # type: ignore[no-untyped-def]
    out = {
        f"{r.lhs}:{k}": float(r.probability or 0) for nt in lib.nonterminals for k, r in enumerate(lib.rules_for(nt))
    }
    out.update({f"prior:{g}": p for g, p in zip(lib.goals, lib.goal_priors, strict=True)})
    d = lib.noise.default
    out.update(mislabeled=d.mislabeled, missing=d.missing, extraneous=d.extraneous)
    return out


def test_prefix_likelihood_is_the_exact_recognizers_evidence() -> None:
    lib = load_library("exp2").with_noise(load_library("exp2").noise.__class__(0.3, 0.05, 0.05))
    traces = _traces(lib, 10, seed=3)
    rec = ExactRecognizer(lib)
    total = 0.0
    for t in traces:
        rec.reset()
        for o in t.observed:
            rec.observe(o)
        total += rec.log_evidence
    ll, n, bad = log_likelihood(lib, traces)
    assert ll == pytest.approx(total, rel=1e-9)
    assert n == sum(len(t.observed) for t in traces) and bad == 0
    assert FitStructure(lib).n_states == rec.n_reachable


def test_complete_likelihood_sums_to_one_over_all_traces() -> None:
    lib = loads_library(
        """
terminals: [a, b]
goals: {G: 0.6, H: 0.4}
rules:
  G: [{body: "a, b", probability: 0.7}, {body: "b", probability: 0.3}]
  H: "<a, b>"
noise: {mislabeled: 0.1, missing: 0.1, extraneous: 0.1}
"""
    )
    st = FitStructure(lib)
    total = 0.0
    for n in range(0, 9):  # the mass of traces longer than 8 is below 1e-3 with these rates
        for seq in itertools.product(lib.terminals, repeat=n):
            ll, _, bad = log_likelihood(lib, [LabelledTrace("G", seq)], likelihood="complete", structure=st)
            if not bad:
                total += math.exp(ll)
    assert total == pytest.approx(1.0, abs=2e-3)
    assert total <= 1.0


def test_em_never_decreases_the_likelihood_and_writes_a_valid_library(tmp_path: Path) -> None:
    lib = loads_library(KNOWN)
    res = fit_library(uniform_start(lib), _traces(lib, 300, seed=7), likelihood="complete", max_iter=15, tol=1e-9)
    assert all(b >= a - 1e-6 for a, b in itertools.pairwise(res.log_likelihood))
    back = loads_library(dump_library(res.library))
    for k, v in _probs(res.library).items():
        assert _probs(back)[k] == pytest.approx(v, abs=1e-9)


@pytest.mark.slow
def test_fit_recovers_known_probabilities() -> None:
    """2,000 traces of a library with known probabilities, EM from uniform (complete likelihood).

    Tolerance: 4 standard deviations of the estimator, measured by refitting 8 independent samples of 2,000
    traces (seeds 100-107: sd .023 for G1's and G3's OR choice, .019 for X's, .058 for Y's, .008-.009 for the
    priors, .0047 / .0012 / .0040 for mislabeled / missing / extraneous; the means were within .01 of the truth,
    i.e. no visible bias). A 4-sd band fails by chance with probability < 1e-4 per parameter.
    """
    lib = loads_library(KNOWN)
    train = _traces(lib, 2000, seed=1)
    res = fit_library(uniform_start(lib), train, likelihood="complete", max_iter=200, tol=1e-7)
    sd = {"G1": 0.023, "G3": 0.023, "X": 0.019, "Y": 0.058, "prior": 0.0094}
    sd.update(mislabeled=0.0047, missing=0.0012, extraneous=0.0040)
    truth, got = _probs(lib), _probs(res.library)
    for key, v in truth.items():
        s = sd.get(key.split(":")[0], 0.0)
        if key.startswith("G2"):
            continue  # one rule: probability 1
        assert abs(got[key] - v) <= 4 * s, (key, got[key], v)
    assert res.converged
    test = _traces(lib, 500, seed=2)
    before, _, _ = log_likelihood(uniform_start(lib), test, likelihood="complete")
    after, _, _ = log_likelihood(res.library, test, likelihood="complete")
    assert after >= before


def test_fit_confusion_and_extraneous_distribution() -> None:
    lib = loads_library(
        KNOWN.replace(
            "noise: {mislabeled: 0.1, missing: 0.05, extraneous: 0.08}",
            "noise:\n  mislabeled: 0.1\n  missing: 0.05\n  extraneous: 0.08\n"
            "  extraneous_distribution: {a: 0.7, f: 0.3}\n"
            "  actions:\n    c: {confusion: {d: 1.0}}\n",
        )
    )
    start = uniform_start(lib)
    res = fit_library(start, _traces(lib, 400, seed=9), confusion=True, extraneous_distribution=True, max_iter=30)
    nm = res.library.noise
    dist = dict(nm.extraneous_distribution or ())
    assert set(dist) <= {"a", "f"} and dist["a"] > dist["f"]
    conf_c = dict(nm.spec("c").confusion or ())
    assert conf_c == pytest.approx({"d": 1.0})  # a zero stays zero, the one symbol keeps everything
    loads_library(dump_library(res.library))  # valid YAML


def test_cli_fit_with_held_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib_path = tmp_path / "known.yaml"
    lib_path.write_text(KNOWN, encoding="utf-8")
    lib = loads_library(KNOWN)
    save_scenarios(tmp_path / "train.jsonl", sample_scenarios(lib, 150, seed=11))
    save_scenarios(tmp_path / "test.jsonl", sample_scenarios(lib, 40, seed=12))
    out = tmp_path / "fitted.yaml"
    rc = main(
        ["library", "fit", str(lib_path), str(tmp_path / "train.jsonl"), "-o", str(out), "--init", "uniform"]
        + ["--test", str(tmp_path / "test.jsonl"), "--workers", "1", "--max-iter", "20"]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "held-out (40 traces)" in text and "log-likelihood / obs" in text
    fitted = load_library(out)
    assert fitted.goals == lib.goals
    assert np.isclose(sum(fitted.goal_priors or ()), 1.0)


def test_cli_fit_rejects_a_non_yaml_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "t.txt"
    p.write_text("Goal1 : Hold(red)\n", encoding="utf-8")
    assert main(["library", "fit", "exp2", str(p), "-o", str(tmp_path / "x.txt")]) == 2
    assert "expected a .yaml or .yml file" in capsys.readouterr().err


def test_fit_on_worker_processes_gives_the_same_fit() -> None:
    lib = loads_library(KNOWN)
    tr = _traces(lib, 120, seed=13)
    one = fit_library(uniform_start(lib), tr, likelihood="complete", max_iter=4, workers=1)
    two = fit_library(uniform_start(lib), tr, likelihood="complete", max_iter=4, workers=2)
    assert two.log_likelihood == pytest.approx(one.log_likelihood, rel=1e-12)
    assert _probs(two.library) == pytest.approx(_probs(one.library), abs=1e-12)
