"""GoalBelief.with_info: the same belief as dataclasses.replace(b, info=...), the original untouched."""

from __future__ import annotations

import dataclasses

from parc.recognition.belief import GoalBelief, PlanHypothesis


def test_with_info_equals_replace_and_keeps_the_original() -> None:
    b = GoalBelief(
        ("Tea", "Coffee"),
        (0.75, 0.25),
        (("Hold(mug)", 0.5),),
        n_observations=2,
        next_symbols=(("Hold(mug)", 0.4),),
        time_ns=7,
        flags=frozenset({"finished"}),
        explanations=(PlanHypothesis("Tea", 0.75, "Tea(...)"),),
        info={"recognizer": "exact"},
    )
    info = {**b.info, "auto": "exact"}
    new = b.with_info(info)
    assert new == dataclasses.replace(b, info=info)
    assert new.info == {"recognizer": "exact", "auto": "exact"}
    assert b.info == {"recognizer": "exact"}
    assert new.top_goal == "Tea" and new.to_dict() == dataclasses.replace(b, info=info).to_dict()
