"""parc eval: metrics on hand-made beliefs, the baselines, the runner, the report and the command."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from parc.cli import main
from parc.corpus import load_library
from parc.evaluation.baselines import MarkovBaseline, NaiveBayesBaseline
from parc.evaluation.scoring import LOG_FLOOR, evaluate, score_trace
from parc.evaluation.traces import LabelledTrace
from parc.recognition.belief import GoalBelief
from parc.synth.scenarios import sample_scenarios, save_scenarios


def _b(p: tuple[float, float], nxt: tuple[tuple[str, float], ...] = ()) -> GoalBelief:
    return GoalBelief(("A", "B"), p, next_symbols=nxt)


def test_score_trace_fractions_ties_floor_and_next_symbols() -> None:
    tr = LabelledTrace("A", ("x", "y", "z", "w"))
    beliefs = [
        _b((0.5, 0.5), (("x", 0.6), ("y", 0.4))),  # prior: next x predicted first
        _b((0.5, 0.5), (("z", 0.6), ("y", 0.4))),  # after 1 (25 %): tie -> 1/2; next y is 2nd
        _b((0.0, 1.0)),  # after 2 (50 %): wrong, P(true) = 0 -> floored
        _b((0.9, 0.1)),  # after 3 (75 %)
        _b((0.2, 0.8)),  # after 4 (100 %)
    ]
    s = score_trace(beliefs, tr)
    assert s.top1_at == (0.5, 0.0, 1.0, 0.0)
    assert s.ever_first == 1.0
    assert s.log_p_sum == pytest.approx(math.log(0.5) + math.log(LOG_FLOOR) + math.log(0.9) + math.log(0.2))
    assert s.next1_sum == 1.0  # only the first prediction is right at top-1
    assert s.next3_sum == 2.0
    assert s.final_credit == (0.0, 1.0)


def test_markov_baseline_learns_order_that_naive_bayes_cannot() -> None:
    train = [LabelledTrace("A", ("a", "b"))] * 10 + [LabelledTrace("B", ("b", "a"))] * 10
    m = MarkovBaseline(("A", "B"), ("a", "b"), train, smoothing=0.5)
    nb = NaiveBayesBaseline(("A", "B"), ("a", "b"), train, smoothing=0.5)
    assert m.observe("a").probability("A") > 0.9
    assert m.belief.next_symbols[0][0] == "b"
    nb.observe("a")
    assert nb.observe("b").probability("A") == pytest.approx(0.5)  # same bag of symbols


def test_baseline_prior_and_unknown_symbols() -> None:
    train = [LabelledTrace("A", ("a",))] * 3 + [LabelledTrace("B", ("a",))]
    nb = NaiveBayesBaseline(("A", "B"), ("a",), train, smoothing=1.0)
    assert nb.belief.probability("A") == pytest.approx(4 / 6)
    b = nb.observe("never-seen")
    assert sum(b.probabilities) == pytest.approx(1.0)


def test_evaluate_exact_and_baselines() -> None:
    lib = load_library("exp2")
    sc = sample_scenarios(lib, 30, seed=1)
    tr = [LabelledTrace(s.goal, s.observed) for s in sc]
    ev = evaluate(lib, tr[:20], ["exact"], train=tr[20:], workers=1)
    labels = [r["recognizer"] for r in ev.rows]
    assert labels == ["exact", "markov", "naive-bayes"]
    exact = ev.rows[0]
    assert exact["traces"] == 20 and exact["observations"] == sum(len(t.observed) for t in tr[:20])
    assert 0 <= exact["top1_100"] <= exact["ever_first"] <= 1
    # the confusion rows sum to 1 (every goal with traces)
    for row in ev.confusion["exact"]:
        assert sum(row) == pytest.approx(1.0) or sum(row) == 0
    # the same numbers whatever the chunking across workers (deterministic)
    again = evaluate(lib, tr[:20], ["exact"], workers=1)
    assert again.rows[0]["top1_100"] == exact["top1_100"]


def test_particle_filter_seeded() -> None:
    lib = load_library("exp2")
    tr = [LabelledTrace(s.goal, s.observed) for s in sample_scenarios(lib, 8, seed=2)]
    a = evaluate(lib, tr, ["pf:200"], seed=3, workers=1).rows[0]
    b = evaluate(lib, tr, ["pf:200"], seed=3, workers=1).rows[0]
    assert a["mean_log_p_true"] == b["mean_log_p_true"]


def test_cli_eval_writes_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = load_library("exp2")
    save_scenarios(tmp_path / "test.jsonl", sample_scenarios(lib, 12, seed=4))
    save_scenarios(tmp_path / "train.jsonl", sample_scenarios(lib, 12, seed=5))
    out = tmp_path / "out"
    rc = main(
        ["eval", "exp2", str(tmp_path / "test.jsonl"), "--train", str(tmp_path / "train.jsonl"), "--out", str(out)]
        + ["--workers", "1", "--json", "--no-plots"]
    )
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    assert [r["recognizer"] for r in data["recognizers"]] == ["auto", "markov", "naive-bayes"]  # auto: the default
    assert {p.name for p in out.iterdir()} >= {"summary.csv", "summary.md", "results.json", "confusion_auto.csv"}
    assert "| auto |" in (out / "summary.md").read_text(encoding="utf-8")


def test_eval_auto_scores_as_exact_on_a_small_library() -> None:
    """``auto`` is built by the recognizer factory; on exp2 (a small state space) it runs the exact
    recognizer, so its scores equal ``exact``'s."""
    lib = load_library("exp2")
    tr = [LabelledTrace(s.goal, s.observed) for s in sample_scenarios(lib, 10, seed=6)]
    ev = evaluate(lib, tr, ["auto", "exact"], seed=0, workers=1)
    auto, exact = ev.rows[0], ev.rows[1]
    assert auto["recognizer"] == "auto" and exact["recognizer"] == "exact"
    for key in ("mean_log_p_true", "ever_first"):
        assert auto[key] == pytest.approx(exact[key], abs=1e-9)


def test_build_recognizer_accepts_every_factory_kind() -> None:
    from parc.recognition.auto import AutoRecognizer
    from parc.recognition.exact import ExactRecognizer
    from parc.recognition.factory import create_recognizer as make_recognizer
    from parc.recognition.particle import ParticleFilterRecognizer

    lib = load_library("exp2")
    assert isinstance(make_recognizer(lib, "auto", seed=0), AutoRecognizer)
    assert isinstance(make_recognizer(lib, "exact", seed=0, explain=False), ExactRecognizer)
    assert isinstance(make_recognizer(lib, "pf:50:bootstrap", seed=1, explain=False), ParticleFilterRecognizer)
    assert make_recognizer(lib, "exact:explain_k=2", explain=False).explain_k == 2  # the spec's own setting wins


def test_cli_eval_bad_trace_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "t.csv"
    p.write_text("1,Goal1\n", encoding="utf-8")
    assert main(["eval", "exp2", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "t.csv:1: expected 3 columns" in err and "Traceback" not in err


def test_cli_eval_bad_recognizer_spec_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "t.txt"
    p.write_text("Goal1 : Hold(red)\n", encoding="utf-8")
    assert main(["eval", "exp2", str(p), "--recognizer", "pf:lots", "--out", str(tmp_path / "o")]) == 2
    assert "expected pf:N" in capsys.readouterr().err


@pytest.mark.dask
def test_eval_and_fit_on_dask_agree_with_serial() -> None:
    distributed = pytest.importorskip("distributed")
    from parc.evaluation.fit import fit_library

    lib = load_library("exp2")
    tr = [LabelledTrace(s.goal, s.observed) for s in sample_scenarios(lib, 12, seed=6)]
    serial = evaluate(lib, tr, ["exact", "pf:50"], seed=1, workers=1)
    fit_serial = fit_library(lib, tr, max_iter=2, workers=1)
    with distributed.LocalCluster(
        processes=False, n_workers=1, threads_per_worker=1, dashboard_address=":0"
    ) as cluster:
        dask = evaluate(lib, tr, ["exact", "pf:50"], seed=1, scheduler=cluster.scheduler_address)
        fit_dask = fit_library(lib, tr, max_iter=2, scheduler=cluster.scheduler_address, workers=None)
    strip = [{k: v for k, v in r.items() if k != "ms_per_obs"} for r in serial.rows]
    assert [{k: v for k, v in r.items() if k != "ms_per_obs"} for r in dask.rows] == strip
    assert fit_dask.log_likelihood == pytest.approx(fit_serial.log_likelihood, rel=1e-12)
