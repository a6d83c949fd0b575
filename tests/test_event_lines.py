"""The fast JSON lines of :mod:`parc.events` are the text ``json.dumps`` gives for the same records (issue 22:
``parc recognize --json`` writes a belief per observation of a 10^6-observation trace)."""

from __future__ import annotations

import math
import warnings

import pytest

from parc.corpus import load_library
from parc.events import belief_line, belief_record, observation_line, observation_record, record_line
from parc.recognition.belief import GoalBelief, PlanHypothesis
from parc.recognition.factory import create_recognizer
from parc.synth.scenarios import sample_scenarios


def _beliefs(spec: str, lib_name: str = "teadomain") -> list[GoalBelief]:
    lib = load_library(lib_name)
    rec = create_recognizer(lib, spec, seed=1)
    out = [rec.belief]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for sc in sample_scenarios(lib, 2, seed=4):
            rec.reset()
            out += [rec.observe(s) for s in (*sc.observed, "NotAnAction")]
    return out


@pytest.mark.parametrize("spec", ["exact", "auto", "pf:50"])
def test_belief_and_observation_lines_equal_json_dumps(spec: str) -> None:
    for k, b in enumerate(_beliefs(spec)):
        for kw in ({}, {"frame": k, "t_ns": 10**18 + k}, {"scenario": k, "true_goal": "TeaMaking"}, {"true_goal": None}):
            assert belief_line(b, **kw) == record_line(belief_record(b, **kw))  # type: ignore[arg-type]
            d = belief_record(b, **kw)  # type: ignore[arg-type]
            d["explanations"] = []
            assert belief_line(b, explanations=False, **kw) == record_line(d)  # type: ignore[arg-type]
        sym = b.next_actions[0][0] if b.next_actions else "Hold(é\"\\\n)"
        assert observation_line(sym, scenario=k, true_goal="T") == record_line(observation_record(sym, scenario=k, true_goal="T"))
        assert observation_line(sym, frame=k, t_ns=5) == record_line(observation_record(sym, frame=k, t_ns=5))


def test_unusual_values_take_the_encoder_and_non_finite_numbers_are_refused() -> None:
    b = GoalBelief(
        ("A \u2028 \"x\"", "B\x00"),
        (0.5, 0.5),
        (("a", 1e-320),),
        info={"nested": {"k": [1, 2.5, None, True]}, "flag": False, "big": 10**30, "f": -0.0},
        flags=frozenset({"z", "a"}),
        explanations=(PlanHypothesis("A", 1.0, "A(a)", ("a",)),),
    )
    assert belief_line(b) == record_line(belief_record(b))
    # a key of the record itself in the extras: the generic path, the same result as the record
    assert belief_line(b, goals=1) == record_line(belief_record(b, goals=1))
    bad = GoalBelief(("A",), (math.nan,))
    with pytest.raises(ValueError, match="JSON"):
        belief_line(bad)
    with pytest.raises(ValueError, match="JSON"):
        record_line(belief_record(bad))


def test_the_template_path_writes_what_json_dumps_writes() -> None:
    # names with '%' and quotes, info values of every templated type, flags, fewer pairs than usual, ties
    for b in (
        GoalBelief(("G%d", 'H"%s'), (0.5, 0.5), (("a%", 0.25),), 3, (), None, frozenset({"finished", "x%"}),
                   (), {"n": 7, "s": "r%s", "none": None, "f": 1e-300, "g": -0.0}),
        GoalBelief(("A", "B", "C"), (0.1, 0.7, 0.2), (("a", 0.5), ("b", 0.5)), 1, (("c", 1.0),), info={}),
        GoalBelief(("A",), (1.0,), (), 10**20, (), info={"big": 10**40}),
    ):
        for _ in range(2):  # the template is built, then reused
            assert belief_line(b) == record_line(belief_record(b))
            assert belief_line(b, explanations=False) == record_line({**belief_record(b), "explanations": []})
    assert belief_line(GoalBelief(("A",), (1.0,), info={"b": True})) == record_line(belief_record(GoalBelief(("A",), (1.0,), info={"b": True})))
    with pytest.raises(ValueError, match="JSON"):
        belief_line(GoalBelief(("A", "B"), (0.5, 0.5), info={"x": math.inf}))
