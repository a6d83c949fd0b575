"""ActionMapping: class → action, checks against a plan library, dict round trip; --map, mapping files, coco-kitchen."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from parc.errors import ConfigError
from parc.perception.mapping import ActionMapping
from parc.perception.mapping_io import (
    COCO_KITCHEN_CLASSES,
    load_mapping_file,
    mapping_config,
    named_mapping,
    parse_map_item,
    resolve_mapping,
)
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


# ---------------------------------------------------------------------------------------------- mappings from
# the command line, files and by name


def _kitchen() -> PlanLibrary:
    return PlanLibrary(
        terminals=("Hold(cup)", "Hold(bottle)", "Hold(wine glass)"),
        nonterminals=("Drink",),
        goals=("Drink",),
        rules=(Rule("Drink", ("Hold(bottle)", "Hold(cup)", "Hold(wine glass)"), ((0, 1),)),),
    )


def test_coco_kitchen_uses_exact_coco_names(shared_data: Path) -> None:
    coco = (shared_data / "models" / "coco.names").read_text().splitlines()
    m = named_mapping("coco-kitchen")
    assert set(COCO_KITCHEN_CLASSES) <= set(coco)
    assert {"cup", "bottle", "wine glass", "bowl", "spoon", "knife", "fork", "banana", "apple", "orange"} <= set(
        COCO_KITCHEN_CLASSES
    )
    assert m.symbols_for(coco) == {c: f"Hold({c})" for c in COCO_KITCHEN_CLASSES}  # nothing else maps
    assert m.hands == ("hand",) and m.action_for("person") is None
    assert load_mapping_file("coco-kitchen") == m


def test_map_items_and_mapping_config() -> None:
    assert parse_map_item(" wine glass = Hold(wine glass) ") == ("wine glass", "Hold(wine glass)")
    for bad in ("cup", "=Hold(cup)", "cup="):
        with pytest.raises(ConfigError, match=r"--map: expected CLASS=ACTION"):
            parse_map_item(bad)
    cfg = mapping_config({"hands": ["glove"]}, items=["cup=Hold(mug)", "jar=Hold(jar)"])
    assert cfg == {"hands": ["glove"], "actions": {"cup": "Hold(mug)", "jar": "Hold(jar)"}}
    m = resolve_mapping(mapping_config({}, file="coco-kitchen", items=["cup=Hold(mug)"]))
    assert m.action_for("cup") == "Hold(mug)" and m.action_for("bottle") == "Hold(bottle)"
    assert m.origins == {"cup": "mapping.actions or --map"}
    # the shipped mapping is an allow-list: a library without Hold(broccoli) …  is fine, a typo in --map is not
    assert named_mapping("coco-kitchen").check(_kitchen()).symbols == {
        "bottle": "Hold(bottle)",
        "cup": "Hold(cup)",
        "wine glass": "Hold(wine glass)",
    }
    with pytest.raises(ConfigError, match=r"unknown \['cup → Hold\(mug\) \(mapping\.actions or --map\)'\]"):
        m.check(_kitchen())
    with pytest.raises(ConfigError, match=r"'nope' is neither a mapping file nor a shipped mapping.*coco-kitchen"):
        resolve_mapping("nope")


def test_mapping_files_lines_and_yaml(tmp_path: Path) -> None:
    lines = tmp_path / "kitchen.map"
    lines.write_text("# detector class = library action\ncup = Hold(cup)\n\nwine glass = Hold(wine glass)  # tall\n")
    m = load_mapping_file(lines)
    assert m.actions == {"cup": "Hold(cup)", "wine glass": "Hold(wine glass)"} and m.default is None
    assert m.origins["wine glass"] == f"{lines}:4"
    flat = tmp_path / "flat.yaml"
    flat.write_text("cup: Hold(cup)\nbottle: Hold(bottle)\n")
    assert load_mapping_file(flat).actions == {"cup": "Hold(cup)", "bottle": "Hold(bottle)"}
    full = tmp_path / "full.yml"
    full.write_text("hands: [glove]\nactions:\n  cup: Hold(cup)\n  mug: Hold(cup)\nignore: [person]\n")
    fm = load_mapping_file(full)
    assert fm.hands == ("glove",) and fm.default == "Hold({class})" and fm.origins["mug"] == f"{full}:4"
    # a symbol that is not a terminal is reported where it was written
    bad = tmp_path / "bad.map"
    bad.write_text("cup = Hold(cup)\nbottle = Hold(botle)\n")
    with pytest.raises(ConfigError, match=rf"bottle → Hold\(botle\) \({bad}:2\).*terminals are"):
        load_mapping_file(bad).check(_kitchen())


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("a.map", "cup = Hold(cup)\ncup: Hold(cup)\n", r"a\.map:2: expected a line 'class = action'"),
        ("a.map", "cup = Hold(cup)\n\ncup = Hold(mug)\n", r"a\.map:3: class 'cup' mapped twice \(first at .*a\.map:1\)"),
        ("a.map", "# nothing\n", r"a\.map: expected at least one line"),
        ("a.yaml", "cup: Hold(cup)\nbottle: [1, 2]\n", r"a\.yaml:2: class 'bottle': expected an action symbol"),
        ("a.yaml", "hands: [hand]\nactons: {}\n", r"a\.yaml:2: unknown key 'actons'"),
        ("a.yaml", "cup: [unclosed\n", r"a\.yaml:\d+: invalid YAML"),
        ("a.yaml", "- cup\n", r"a\.yaml: expected a mapping"),
    ],
)
def test_mapping_file_errors_name_file_and_line(tmp_path: Path, name: str, text: str, match: str) -> None:
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_mapping_file(p)


def test_pipeline_config_mapping_by_name_or_file(tmp_path: Path) -> None:
    from parc.config import load_config, loads_config

    assert loads_config("mapping: coco-kitchen\n").mapping == {"from": "coco-kitchen"}
    (tmp_path / "my.map").write_text("cup = Hold(cup)\n")
    cfg_file = tmp_path / "p.yaml"
    cfg_file.write_text("library: teadomain\nmapping: {from: my.map, actions: {bottle: Hold(bottle)}}\n")
    cfg = load_config(cfg_file)  # the file is found beside the configuration
    m = resolve_mapping(cfg.mapping)
    assert m.actions == {"cup": "Hold(cup)", "bottle": "Hold(bottle)"}
    cfg_file.write_text("library: teadomain\nmapping: missing.map\n")
    with pytest.raises(ConfigError, match=r"'missing\.map' is neither a mapping file"):
        load_config(cfg_file)


def test_run_command_line_map_flags(tmp_path: Path) -> None:
    from parc.cli import build_parser
    from parc.cli.run import effective_config

    args = build_parser().parse_args(
        ["run", "--source", "x.mp4", "--map-file", "coco-kitchen", "--map", "cup=Hold(mug)", "--map", "jar=Hold(jar)"]
    )
    cfg = effective_config(args)
    assert cfg.mapping == {"from": "coco-kitchen", "actions": {"cup": "Hold(mug)", "jar": "Hold(jar)"}}
    args = build_parser().parse_args(["run", "--source", "x.mp4", "--map", "cup=Hold(cup)"])
    assert resolve_mapping(effective_config(args).mapping).actions == {"cup": "Hold(cup)"}


def test_module_examples() -> None:
    import doctest

    import parc.perception.diagnostics
    import parc.perception.fusion
    import parc.perception.mapping_io
    import parc.perception.segmentation

    for mod in (parc.perception.mapping_io, parc.perception.diagnostics, parc.perception.fusion):
        failed, tried = doctest.testmod(mod, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert failed == 0 and tried > 0, mod.__name__
    assert doctest.testmod(parc.perception.segmentation).failed == 0
