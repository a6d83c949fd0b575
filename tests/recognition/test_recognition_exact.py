"""Exact recognizer: hand-computed posteriors, the compiled law against ExecutionModel.outcomes, bounds."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from conftest import NOISY, kitchen, two_goals
from parc.errors import StateSpaceTooLarge
from parc.plan.execution import ExecState, ExecutionModel
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel
from parc.recognition import (
    FLAG_UNEXPLAINED,
    FLAG_UNKNOWN_SYMBOL,
    ExactRecognizer,
    GoalRecognizer,
    RecognitionWarning,
    recognize,
)
from parc.recognition.compiled import SILENT, CompiledModel


def test_hand_computed_posterior_with_mislabel_and_missing() -> None:
    lib = two_goals(NoiseModel(mislabeled=0.2, missing=0.1))
    rec = ExactRecognizer(lib, execution=ExecutionModel(lib, after_end=0.0))
    assert isinstance(rec, GoalRecognizer)
    b0 = rec.belief
    assert b0.n_observations == 0 and b0.as_dict() == pytest.approx({"X": 0.5, "Y": 0.5})
    # first true actions: a (X) or b (Y); the next observation's true action is the first one unless missed
    b = rec.observe("b")
    # P(b|X) = 0.2·½ (a mislabeled) + 0.1·0.7 (a missed, b correct) = 0.17; P(b|Y) = 0.7 + 0.1·0.2·½ = 0.71
    assert b.probability("X") == pytest.approx(0.17 / 0.88, abs=1e-12)
    assert b.probability("Y") == pytest.approx(0.71 / 0.88, abs=1e-12)
    # next true action behind the next observation: b from X[a done] (0.1), c from Y[b done] (0.7)
    acts = dict(b.next_actions)
    assert acts["b"] == pytest.approx(0.125, abs=1e-9) and acts["c"] == pytest.approx(0.875, abs=1e-9)
    assert b.next_actions[0][0] == "c"
    top = b.explanations[0]
    assert top.goal == "Y" and top.performed == ("b",) and top.probability == pytest.approx(0.7 / 0.88)


def test_clean_library_posterior_and_finished_flag() -> None:
    rec = ExactRecognizer(two_goals())
    assert rec.observe("a").as_dict() == {"X": 1.0, "Y": 0.0}
    b = rec.observe("b")
    assert b.top_goal == "X" and "finished" in b.flags
    assert b.info["p_end"] == pytest.approx(0.99)


def _fold(cm: CompiledModel, sid: int, w: float, acc: dict[tuple[int, int, ExecState], float], depth: int) -> None:
    cm.ensure(np.array([sid]))
    for k in cm.segment(sid):
        s, a, n, p = int(cm.sym[k]), int(cm.act[k]), int(cm.nxt[k]), float(cm.prob[k])
        if s == SILENT:
            if depth < 64:
                _fold(cm, n, w * p, acc, depth + 1)
        else:
            key = (s, a, cm.states[n])
            acc[key] = acc.get(key, 0.0) + w * p


@pytest.mark.parametrize("sequential", [False, True])
def test_compiled_law_equals_execution_model_outcomes(sequential: bool) -> None:
    """The step-wise tables folded over silent moves are exactly ExecutionModel.outcomes, state by state."""
    lib = kitchen(NOISY)
    em = ExecutionModel(lib, sequential_goals=sequential)
    cm = CompiledModel(em)
    cm.compile_all()
    assert cm.n_states >= 50
    for sid, state in enumerate(list(cm.states)):
        mine: dict[tuple[int, int, ExecState], float] = {}
        _fold(cm, sid, 1.0, mine, 0)
        ref: dict[tuple[int, int, ExecState], float] = {}
        for o in em.outcomes(state):
            key = (o.symbol, o.action, o.state)
            ref[key] = ref.get(key, 0.0) + o.probability
        assert set(mine) == set(ref), state
        for k, v in ref.items():
            assert mine[k] == pytest.approx(v, rel=1e-9, abs=1e-15)


def test_exact_matches_brute_force_enumeration() -> None:
    """Forward filtering = Σ over every hidden path, computed from ExecutionModel.outcomes directly."""
    lib = kitchen(NOISY)
    em = ExecutionModel(lib)
    trace = ["d", "e", "a", "b", "e"]
    belief: dict[ExecState, float] = {s: p for p, s in em.initial_states()}
    rec = ExactRecognizer(lib)
    for o in trace:
        new: dict[ExecState, float] = {}
        k = lib.terminals.index(o)
        for x, px in belief.items():
            for out in em.outcomes(x):
                if out.symbol == k:
                    new[out.state] = new.get(out.state, 0.0) + px * out.probability
        z = sum(new.values())
        belief = {x: p / z for x, p in new.items()}
        goals = dict.fromkeys(lib.goals, 0.0)
        for x, p in belief.items():
            goals[lib.goals[x[0]]] += p
        got = rec.observe(o).as_dict()
        for g in lib.goals:
            assert got[g] == pytest.approx(goals[g], abs=1e-10)
    dist = dict(rec.state_distribution())
    for x, p in belief.items():
        assert dist.get(x, 0.0) == pytest.approx(p, abs=1e-10)


def test_unknown_symbol_warns_once_and_is_uninformative() -> None:
    rec = ExactRecognizer(two_goals(NoiseModel(mislabeled=0.1)))
    before = rec.observe("a")
    with pytest.warns(RecognitionWarning, match="'zzz' is not a terminal"):
        b = rec.observe("zzz")
    assert FLAG_UNKNOWN_SYMBOL in b.flags and b.probabilities == before.probabilities
    assert b.n_observations == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = rec.observe("zzz")  # no second warning for the same symbol
    assert FLAG_UNKNOWN_SYMBOL in again.flags
    assert FLAG_UNKNOWN_SYMBOL not in rec.observe("b").flags


def test_impossible_observation_is_flagged_not_fatal() -> None:
    rec = ExactRecognizer(two_goals())
    b = rec.observe("c")  # no plan starts with c, and there is no noise
    assert FLAG_UNEXPLAINED in b.flags
    assert sum(b.probabilities) == pytest.approx(1.0) and b.as_dict() == pytest.approx({"X": 0.5, "Y": 0.5})
    assert rec.observe("b").top_goal == "Y"


def test_state_space_bound_is_checked_up_front() -> None:
    with pytest.raises(StateSpaceTooLarge, match=r"more than 5 reachable .*max_states=5"):
        ExactRecognizer(kitchen(NOISY), max_states=5)
    stir = PlanLibrary(
        ("stir", "pour"),
        ("Tea", "Stir"),
        ("Tea",),
        (Rule("Tea", ("pour", "Stir"), ((0, 1),)), Rule("Stir", ("stir", "Stir"), ((0, 1),)), Rule("Stir", ("stir",))),
    )
    with pytest.raises(StateSpaceTooLarge, match="Stir -> Stir is a recursion"):
        ExactRecognizer(stir, max_states=1000)
    rec = ExactRecognizer(kitchen(NOISY))
    assert rec.n_reachable == rec.stats["n_states"]


def test_sequential_goals_keep_recognising_after_a_plan() -> None:
    lib = two_goals(NoiseModel(mislabeled=0.05))
    rec = ExactRecognizer(lib, sequential_goals=True)
    beliefs = recognize(rec, ["a", "b", "b", "c"])
    assert [b.top_goal for b in beliefs] == ["X", "X", "Y", "Y"]
    assert not any(FLAG_UNEXPLAINED in b.flags for b in beliefs)
    assert beliefs[-1].probability("Y") > 0.9
    # the default execution model instead treats observations after the end as after-end noise
    plain = recognize(ExactRecognizer(lib), ["a", "b", "b", "c"])
    assert plain[-1].probability("Y") < beliefs[-1].probability("Y")


def test_reset_and_batch_are_repeatable() -> None:
    rec = ExactRecognizer(kitchen(NOISY))
    a = [b.probabilities for b in recognize(rec, ["e", "d", "a"])]
    b = [b.probabilities for b in recognize(rec, ["e", "d", "a"])]
    assert a == b
    rec.reset()
    assert rec.belief.n_observations == 0 and rec.belief.probabilities == pytest.approx((0.5, 0.3, 0.2))


def test_sampler_follows_the_law_the_recognizers_invert() -> None:
    """The scenario sampler's first observation (and the true action behind it) has the distribution the
    exact recognizer predicts before any observation. 3,000 samples: the standard error of each frequency
    is ≤ 0.009, so a total variation above 0.04 would be a real disagreement."""
    from parc.synth.scenarios import sample_scenarios

    lib = kitchen(NOISY)
    rec = ExactRecognizer(lib, top_k=len(lib.terminals))
    scs = sample_scenarios(lib, 3000, seed=11)
    first = [s.observed[0] for s in scs if s.observed]
    emp = {t: first.count(t) / len(first) for t in lib.terminals}
    pred = dict(rec.belief.next_symbols)
    assert 0.5 * sum(abs(emp[t] - pred.get(t, 0.0)) for t in lib.terminals) < 0.04
    behind = []
    for s in scs:
        k = next((i for i, x in enumerate(s.steps) if x.observed is not None), None)
        if k is not None:  # the action behind the first observation (the pending one for an extraneous symbol)
            behind.append(s.steps[k].action or next(x.action for x in s.steps[k:] if x.action is not None))
    emp_a = {t: behind.count(t) / len(behind) for t in lib.terminals}
    pred_a = dict(rec.belief.next_actions)
    assert 0.5 * sum(abs(emp_a[t] - pred_a.get(t, 0.0)) for t in lib.terminals) < 0.04
