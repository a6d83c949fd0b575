"""One Registry for every plug-in kind (issue 19): each kind's registry lists its names, an unknown name lists the
valid ones, bad options are refused once, before the factory runs, with a message that says where; the examples
of docs/plugins.md run as written."""

from __future__ import annotations

import contextlib
import re
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from parc.corpus.load import FORMATS
from parc.errors import ConfigError, PlanLibraryError, SourceError
from parc.perception.detectors import DETECTORS, create_detector
from parc.recognition.factory import RECOGNIZERS, create_recognizer
from parc.recognition.particle import PROPOSALS
from parc.recognition.resampling import RESAMPLINGS
from parc.registry import Registry, check_options, create_settings
from parc.sinks.registry import SINKS, create_sink
from parc.sources.registry import SOURCES, create_source

ROOT = Path(__file__).resolve().parents[1]

#: every plug-in kind and the names it ships with
BUILT_IN: dict[str, tuple[Registry[Any], set[str]]] = {
    "source": (SOURCES, {"bag", "tum", "folder", "video", "realsense", "ros2", "sim", "sim-recording"}),
    "sink": (SINKS, {"jsonl", "rerun", "ros2", "video"}),
    "detector": (DETECTORS, {"marker", "darknet", "onnx", "mediapipe"}),
    "recognizer": (RECOGNIZERS, {"exact", "pf", "auto", "bounded"}),
    "proposal": (PROPOSALS, {"adapted", "bootstrap"}),
    "resampling": (RESAMPLINGS, {"systematic", "multinomial", "optimal"}),
    "plan library format": (FORMATS, {"yaml", "parc-pr"}),
}


@pytest.mark.parametrize("what", list(BUILT_IN))
def test_each_kind_is_a_registry_listing_its_names(what: str) -> None:
    reg, names = BUILT_IN[what]
    assert isinstance(reg, Registry) and reg.what == what
    assert names <= set(reg) and set(reg.kinds()) == set(reg)
    err = reg.unknown("nonsense")
    assert str(err) == f"{what} 'nonsense': unknown kind; expected one of {', '.join(sorted(reg))}"


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: create_detector("yolo9"), "detector 'yolo9': unknown kind; expected one of darknet, marker"),
        (lambda: create_sink("nonsense:x"), "sink 'nonsense': unknown kind; expected one of jsonl, rerun, ros2"),
        (lambda: RECOGNIZERS.factory("magic"), "recognizer 'magic': unknown kind; expected one of auto, bounded"),
        (lambda: FORMATS.factory("json"), "plan library format 'json': unknown kind; expected one of parc-pr, yaml"),
        (
            lambda: create_source("nowhere://x"),
            "unknown source scheme 'nowhere'; expected one of realsense://, ros2://",
        ),
    ],
)
def test_unknown_names_list_the_valid_ones(call: Any, message: str) -> None:
    with pytest.raises((ConfigError, PlanLibraryError, SourceError)) as info:
        call()
    assert message in str(info.value), str(info.value)


def test_bad_options_are_refused_before_the_factory_runs() -> None:
    calls: list[dict[str, Any]] = []

    def camera(target: str, *, width: int = 640, fps: float = 30.0, name: str = "cam", seed: int | None = None) -> Any:
        calls.append({"target": target, "width": width})
        return calls[-1]

    reg: Registry[Any] = Registry("camera")
    reg.register("cam", camera)
    for options, message in [
        ({"widht": 3}, "camera 'cam': bad option 'widht' (expected width, fps, name, seed)"),
        ({"width": "wide"}, "camera 'cam': option width='wide': expected a number"),
        ({"width": 64.5}, "camera 'cam': option width=64.5: expected a whole number"),
        ({"width": None}, "camera 'cam': option width=None: expected a number"),
        ({"fps": float("nan")}, "camera 'cam': option fps=nan: expected a finite number"),
        ({"fps": True}, "camera 'cam': option fps=True: expected a number"),
        ({"seed": -1}, "camera 'cam': option seed=-1: expected a seed >= 0"),
    ]:
        with pytest.raises(ConfigError) as info:
            reg.create("cam", "x", **options)
        assert str(info.value) == message
    assert calls == []  # refused once, up front: the factory never ran
    assert reg.create("cam", "x", width=64, fps=15, name="left", seed=None) == {"target": "x", "width": 64}
    reg.unregister("cam")
    assert "cam" not in reg


def test_declared_and_unpacked_keyword_options_are_checked() -> None:
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Extra:
        speed: float = 1.0

    def sim(target: str, **settings: Any) -> dict[str, Any]:
        return settings

    reg: Registry[Any] = Registry("thing")
    reg.register("sim", sim, options=Extra)
    assert reg.create("sim", "x", speed=2.0) == {"speed": 2.0}
    with pytest.raises(ConfigError, match=r"thing 'sim': bad option 'sped' \(expected speed\)"):
        reg.create("sim", "x", sped=2.0)
    # the particle filter's **options: Unpack[FilterOptions] are read from its signature
    from parc.recognition.particle import ParticleFilterRecognizer

    with pytest.raises(ConfigError, match=r"bad option 'n_particle' \(expected proposal, .*n_particles"):
        check_options(ParticleFilterRecognizer, "pf", {"n_particle": 3}, positional=1)


def test_every_kind_refuses_bad_options_with_a_located_message(tmp_path: Path) -> None:
    from parc.corpus import load_library
    from parc.perception.affordance import AffordanceModel

    cases = [
        (lambda: create_source("realsense://?colour=1"), "realsense://?colour=1: bad option 'colour' (expected width"),
        (lambda: create_source("sim://teadomain?n=abc"), "sim://teadomain: option n='abc': expected a number"),
        (lambda: create_sink("x.jsonl?nonsense=1"), "sink jsonl:x.jsonl: bad option 'nonsense' (expected "),
        (lambda: create_detector("marker", colour=1), "detector 'marker': bad option 'colour' (expected classes"),
        (lambda: create_detector("marker", min_area=float("nan")), "detector 'marker': option min_area=nan"),
        (lambda: AffordanceModel.from_dict({"sigma": 1}), "affordance: bad option 'sigma' (expected sigma_2d"),
        (lambda: create_settings(AffordanceModel, [1], "affordance"), "affordance: expected a mapping, found list"),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib = load_library("teadomain")
    cases += [
        (lambda: create_recognizer(lib, "exact", n_particles=5), "recognizer 'exact': bad option 'n_particles'"),
        (lambda: create_recognizer(lib, "pf:10:budget_ms=abc"), "recognizer 'pf:10:budget_ms=abc': option budget_ms="),
        (lambda: create_recognizer(lib, "auto", bogus=1), "recognizer 'auto': bad option 'bogus' (expected execution"),
        (  # a switch takes true or false (a string was taken as true before)
            lambda: create_recognizer(lib, "exact:threshold=1e-3:goal_mass=maybe"),
            "option goal_mass='maybe': expected true or false",
        ),
    ]
    for call, message in cases:
        with pytest.raises(ConfigError) as info:
            call()
        assert message in str(info.value), (message, str(info.value))


def test_the_config_holds_checked_specs_named_by_kind(tmp_path: Path) -> None:
    from parc.config import PipelineConfig, RecognizerConfig, load_config, loads_config

    cfg = loads_config(
        "recognizer: {kind: 'pf:300', settings: {budget_ms: 2}}\ndetector: {kind: marker}\n"
        "sinks: [{kind: jsonl, path: e.jsonl}]\n"
    )
    assert cfg.recognizer.spec.n_particles == 300 and cfg.recognizer.kind == cfg.recognizer.type == "pf:300"
    assert cfg.detector.kind == cfg.detector.name == "marker" and cfg.sinks[0].kind == cfg.sinks[0].type == "jsonl"
    old = loads_config(
        "recognizer: {type: 'pf:300', settings: {budget_ms: 2}}\ndetector: {name: marker}\n"
        "sinks: [{type: jsonl, path: e.jsonl}]\n"
    )
    assert old == cfg  # files written before issue 19 read the same
    d = cfg.to_dict()
    assert (
        d["recognizer"]["kind"] == "pf:300" and d["detector"]["kind"] == "marker" and d["sinks"][0]["kind"] == "jsonl"
    )
    assert PipelineConfig.from_dict(d) == cfg and isinstance(RecognizerConfig().spec.kind, str)
    p = tmp_path / "p.yaml"
    p.write_text("library: teadomain\nrecognizer:\n  kind: exact\n  settings: {n_particles: 5}\n")
    with pytest.raises(
        ConfigError, match=re.escape(f"{p}:4: field recognizer.settings: recognizer 'exact': bad option")
    ):
        load_config(p)
    p.write_text("recognizer:\n  kind: exact\n  type: pf\n")
    with pytest.raises(ConfigError, match=re.escape(f"{p}:3: field recognizer.type: give kind or type")):
        load_config(p)


def test_every_source_kind_is_reachable_by_name(tmp_path: Path) -> None:
    pytest.importorskip("cv2")
    import cv2
    import numpy as np

    from parc.sources.folder import PairFolderSource

    pairs = tmp_path / "pairs"
    pairs.mkdir()
    cv2.imwrite(str(pairs / "color_1.png"), np.zeros((4, 6, 3), np.uint8))
    assert isinstance(create_source(f"folder:{pairs}"), PairFolderSource)
    assert isinstance(create_source(f"folder://{pairs}"), PairFolderSource)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert type(create_source("sim:teadomain?n=1&width=64&height=48")).__name__ == "SimSource"


@contextlib.contextmanager
def _restored(*registries: Registry[Any]) -> Iterator[None]:
    before = [set(r) for r in registries]
    try:
        yield
    finally:
        for reg, kinds in zip(registries, before, strict=True):
            for kind in set(reg) - kinds:
                reg.unregister(kind)


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), re.S)


def test_the_plug_in_examples_of_the_docs_run(capsys: pytest.CaptureFixture[str]) -> None:
    blocks = _python_blocks(ROOT / "docs" / "plugins.md")
    assert len(blocks) >= 4
    pytest.importorskip("cv2")
    with _restored(DETECTORS, SOURCES, SINKS, FORMATS):
        for block in blocks:
            exec(compile(block, "docs/plugins.md", "exec"), {"__name__": "docs_plugins"})
    out = capsys.readouterr().out
    assert "detector 'centre-box': option size='big': expected a number" in out
    assert "grey://3?widht=32: bad option 'widht' (expected width, height)" in out
    assert "centre-box" not in DETECTORS and "grey" not in SOURCES  # undone
