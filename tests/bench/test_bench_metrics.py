"""Metrics of the benchmark harness on hand-made beliefs, scenarios and trial results."""

from __future__ import annotations

import math

import pytest

from parc.bench import aggregate
from parc.bench.trials import TrialResult, align_scenario, score_beliefs, trial_seed
from parc.recognition.belief import GoalBelief
from parc.scoring.metrics import (
    expected_rank,
    kl_divergence,
    mean_and_se,
    next_action_hit,
    percentile,
    top1_credit,
    total_variation,
)
from parc.synth.scenarios import Scenario, ScenarioStep

G = ("A", "B", "C", "D")


def belief(*p: float, nxt: tuple[tuple[str, float], ...] = ()) -> GoalBelief:
    return GoalBelief(G, p, nxt)


def test_rank_and_top1_with_ties() -> None:
    b = belief(0.4, 0.4, 0.1, 0.1)
    assert expected_rank(b, "A") == 1.5 and expected_rank(b, "B") == 1.5
    assert expected_rank(b, "C") == 3.5
    assert top1_credit(b, "A") == 0.5 and top1_credit(b, "C") == 0.0
    u = belief(0.25, 0.25, 0.25, 0.25)
    assert expected_rank(u, "D") == 2.5
    assert top1_credit(u, "D") == 0.25
    s = belief(0.1, 0.7, 0.15, 0.05)
    assert expected_rank(s, "B") == 1.0 and top1_credit(s, "B") == 1.0
    assert expected_rank(s, "D") == 4.0


def test_next_action_hit() -> None:
    pred = (("x", 0.5), ("y", 0.2), ("z", 0.2), ("w", 0.1))
    assert next_action_hit(pred, "x", 1) == 1.0
    assert next_action_hit(pred, "y", 1) == 0.0
    assert next_action_hit(pred, "y", 2) == 0.5  # tied with z for the one slot left
    assert next_action_hit(pred, "z", 3) == 1.0
    assert next_action_hit(pred, "w", 3) == 0.0
    assert next_action_hit(pred, "missing", 3) == 0.0
    assert next_action_hit((), "x", 3) == 0.0


def test_divergences() -> None:
    assert kl_divergence((0.5, 0.5), (0.5, 0.5)) == pytest.approx(0.0, abs=1e-12)
    assert kl_divergence((1.0, 0.0), (0.0, 1.0)) > 5  # finite thanks to smoothing, but large
    assert math.isfinite(kl_divergence((1.0, 0.0), (0.0, 1.0)))
    assert kl_divergence((0.5, 0.5), (0.9, 0.1), eps=0) == pytest.approx(0.5 * math.log(0.5 / 0.9) + 0.5 * math.log(5))
    assert total_variation((1.0, 0.0), (0.0, 1.0)) == 1.0
    assert total_variation((0.5, 0.5), (0.7, 0.3)) == pytest.approx(0.2)
    with pytest.raises(ValueError, match="same goals"):
        kl_divergence((1.0,), (0.5, 0.5))


def test_mean_se_percentile() -> None:
    m, se, n = mean_and_se([1.0, 0.0, 1.0, 0.0, math.nan])
    assert (m, n) == (0.5, 4)
    assert se == pytest.approx(math.sqrt(1 / 3) / 2)
    assert math.isnan(mean_and_se([])[0])
    assert percentile([1.0, 2.0, 3.0, 4.0, 5.0], 50) == 3.0
    assert math.isnan(percentile([], 95))


# a noisy scenario: a (correct), b (missing), extraneous d, c (mislabeled as a), end
SCEN = Scenario(
    library="toy",
    goal="B",
    actions=("a", "b", "c"),
    observed=("a", "d", "a"),
    steps=(
        ScenarioStep("a", "correct", "a"),
        ScenarioStep("b", "missing", None),
        ScenarioStep(None, "extraneous", "d"),
        ScenarioStep("c", "mislabeled", "a"),
    ),
)


def test_align_scenario() -> None:
    completion, nxt = align_scenario(SCEN)
    assert completion == [0.0, 1 / 3, 2 / 3, 1.0]
    # after the prior: a; after obs 1 (a): b (performed unobserved); after the extraneous d: c; then the end
    assert nxt == ["a", "b", "c", None]


def test_score_beliefs() -> None:
    bs = [
        belief(0.25, 0.25, 0.25, 0.25, nxt=(("a", 0.6), ("b", 0.4))),
        belief(0.1, 0.6, 0.2, 0.1, nxt=(("c", 0.5), ("b", 0.3))),
        belief(0.3, 0.3, 0.3, 0.1, nxt=(("c", 1.0),)),
        belief(0.0, 1.0, 0.0, 0.0),
    ]
    rank, top1, p_true, n1, n3, comp = score_beliefs(bs, SCEN)
    assert rank == [2.5, 1.0, 2.0, 1.0]
    assert top1 == [0.25, 1.0, 1 / 3, 1.0]
    assert p_true == [0.25, 0.6, 0.3, 1.0]
    assert n1[:3] == [1.0, 0.0, 1.0] and math.isnan(n1[3])
    assert n3[:3] == [1.0, 1.0, 1.0]
    assert comp[-1] == 1.0
    with pytest.raises(ValueError, match="expected 4 beliefs"):
        score_beliefs(bs[:2], SCEN)


def test_trial_seed_is_a_pure_function_of_identity() -> None:
    a = trial_seed(0, "exp2", "clean", "pf:100", 3)
    assert a == trial_seed(0, "exp2", "clean", "pf:100", 3)
    assert a != trial_seed(0, "exp2", "clean", "pf:100", 4)
    assert a != trial_seed(1, "exp2", "clean", "pf:100", 3)
    assert a != trial_seed(0, "exp2", "paper", "pf:100", 3)
    assert 0 <= a < 2**63


def _result(index: int, top1: tuple[float, ...], completion: tuple[float, ...], rec: str = "r") -> TrialResult:
    n = len(top1)
    return TrialResult(
        index=index,
        library="toy",
        recognizer=rec,
        noise="clean",
        scenario=index,
        goal="A",
        n_actions=n - 1,
        rank=tuple(1.0 if t == 1 else 2.0 for t in top1),
        top1=top1,
        p_true=top1,
        next1=(math.nan,) * n,
        next3=(1.0,) * (n - 1) + (math.nan,),
        completion=completion,
        elapsed_ns=1000,
    )


def test_aggregates() -> None:
    r1 = _result(0, (0.0, 1.0, 0.0, 1.0), (0.0, 1 / 3, 2 / 3, 1.0))
    r2 = _result(1, (0.0, 0.0, 1.0), (0.0, 0.5, 1.0))
    assert r1.ever_first_by(1) == 1.0 and r2.ever_first_by(1) == 0.0 and r2.ever_first_by(2) == 1.0
    summ = aggregate.summary([r2, r1])
    assert len(summ) == 1
    s = summ[0]
    assert s["trials"] == 2 and s["final_top1"] == 1.0 and s["ever_first"] == 1.0
    assert s["per_step_top1"] == pytest.approx((2 / 3 + 1 / 2) / 2)
    assert s["mean_observations"] == 2.5
    assert math.isnan(s["next1"]) and s["next3"] == 1.0
    obs = aggregate.by_observation([r1, r2])
    assert [r["n"] for r in obs] == [2, 2, 2, 1]
    assert obs[3]["top1"] == 1.0
    comp = {r["completion_pct"]: r for r in aggregate.by_completion([r1, r2])}
    assert comp[0]["top1"] == 0.0  # both priors
    assert comp[40]["top1"] == 0.5  # r1 after obs 1 (33 %), r2 still at its prior
    assert comp[50]["top1"] == 0.5  # r2 after obs 1 (50 %): 0
    assert comp[100]["top1"] == 1.0
    frf = aggregate.first_ranked_first([r1, r2])
    assert [r["ever_first"] for r in frf] == [0.5, 1.0, 1.0]


def test_docstring_examples() -> None:
    import doctest

    import parc.bench.config
    import parc.bench.specs
    import parc.bench.tables
    import parc.scoring.executor
    import parc.scoring.metrics
    import parc.scoring.progress

    mods = (parc.scoring.metrics, parc.bench.specs, parc.scoring.progress, parc.scoring.executor, parc.bench.config)
    for mod in (*mods, parc.bench.tables):
        failed, _ = doctest.testmod(mod)
        assert failed == 0, mod.__name__
