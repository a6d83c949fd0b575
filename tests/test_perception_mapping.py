"""ActionMapping: class → action, checks against a plan library, dict round trip."""

from __future__ import annotations

import pytest
import yaml

from parc.errors import ConfigError
from parc.perception.mapping import ActionMapping
from parc.plan.library import PlanLibrary, Rule


def _lib() -> PlanLibrary:
    return PlanLibrary(
        terminals=("Hold(mug)", "Hold(kettle)", "Pour(water)"),
        nonterminals=("Tea",),
        goals=("Tea",),
        rules=(Rule("Tea", ("Hold(kettle)", "Pour(water)", "Hold(mug)"), ((0, 1), (1, 2))),),
    )


def test_action_for_default_explicit_hands_ignore() -> None:
    m = ActionMapping(hands=("hand", "glove"), actions={"cup": "Hold(mug)"}, ignore=("person",))
    assert m.action_for("cup") == "Hold(mug)"
    assert m.action_for("kettle") == "Hold(kettle)"
    assert m.action_for("glove") is None and m.is_hand("glove")
    assert m.action_for("person") is None
    only = ActionMapping(actions={"cup": "Hold(mug)"}, default=None)
    assert only.action_for("kettle") is None
    assert only.symbols_for(["cup", "kettle", "hand"]) == {"cup": "Hold(mug)"}


def test_check_against_library() -> None:
    lib = _lib()
    rep = ActionMapping(actions={"cup": "Hold(mug)"}).check(lib)
    assert rep.symbols == {"cup": "Hold(mug)", "kettle": "Hold(kettle)", "mug": "Hold(mug)"}
    assert rep.unmapped == ("Pour(water)",)
    with pytest.raises(ConfigError, match=r"unknown \['cup → Hold\(cup\)', 'jar → Grab\(jar\)'\].*terminals are"):
        ActionMapping(actions={"cup": "Hold(cup)", "jar": "Grab(jar)"}).check(lib)
    with pytest.raises(ConfigError, match=r"unmapped terminals \['Pour\(water\)'\]"):
        ActionMapping().check(lib, require_all=True)
    rep2 = ActionMapping(actions={"water_bottle": "Pour(water)"}).check(
        lib, classes=["hand", "mug", "kettle", "water_bottle", "chair"], require_all=True
    )
    assert rep2.ignored == ("chair",) and rep2.unmapped == ()
    with pytest.raises(ConfigError, match="hand"):
        ActionMapping().check(lib, classes=["person", "mug"])
    assert ActionMapping().check(["Hold(mug)"]).symbols == {"mug": "Hold(mug)"}


def test_dict_round_trip_and_errors() -> None:
    m = ActionMapping(hands=("hand",), actions={"cup": "Hold(mug)"}, default="Take({class})", ignore=("chair",))
    text = yaml.safe_dump(m.to_dict())
    assert ActionMapping.from_dict(yaml.safe_load(text)) == m
    assert ActionMapping.from_dict({"hands": "glove"}).hands == ("glove",)
    with pytest.raises(ConfigError, match=r"perception\.mapping: unknown keys \['hand'\]"):
        ActionMapping.from_dict({"hand": ["x"]}, where="perception.mapping")
    with pytest.raises(ConfigError, match=r"mapping\.actions"):
        ActionMapping.from_dict({"actions": ["cup"]})
    with pytest.raises(ConfigError, match=r"\{class\}"):
        ActionMapping(default="Hold")
    with pytest.raises(ConfigError, match="listed as hands"):
        ActionMapping(hands=("hand",), actions={"hand": "Hold(hand)"})
