"""The pipeline: push and pull give the same results, timings on every frame, sequences reset; the YAML
configuration round-trips and reports unknown keys with file:line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from parc.config import (
    DetectorConfig,
    PipelineConfig,
    RecognizerConfig,
    SinkConfig,
    dump_config,
    load_config,
    loads_config,
    save_config,
)
from parc.errors import ConfigError

pytest.importorskip("cv2")

PLANS = [["Hold(mug)", "Hold(milk)", "Hold(chocolate)"], ["Hold(waterpitcher)", "Hold(teakettle)", "Hold(mug)"]]


def _src():  # type: ignore[no-untyped-def]
    import warnings

    from parc.corpus import load_library
    from parc.sim import SimSource

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib = load_library("teadomain")
    return SimSource(lib, plans=PLANS, goals=["ChocoMaking", "ChocoMaking"], seed=4, speed=2.2)


def test_config_round_trip(tmp_path: Path) -> None:
    cfg = PipelineConfig(
        library="exp2",
        source="sim://exp2?n=2",
        detector=DetectorConfig(
            "marker", {"classes": [{"name": "hand", "hsv_low": [140, 100, 90], "hsv_high": [160, 255, 255]}]}
        ),
        mapping={"hands": ["hand"], "actions": {"cup": "Hold(blue)"}},
        depth={"grid": 4, "threshold_m": 0.3},
        affordance={"sigma_2d": 0.4},
        segmenter={"min_frames": 4},
        fusion=False,
        recognizer=RecognizerConfig("exact", None, {"top_k": 5}),
        reset_on_sequence=False,
        sinks=(SinkConfig("jsonl", "out/e.jsonl", {"truncate": True}), SinkConfig("ros2")),
    )
    assert loads_config(dump_config(cfg)) == cfg
    p = save_config(cfg, tmp_path / "sub" / "p.yaml")
    assert load_config(p) == cfg
    assert loads_config(dump_config(PipelineConfig())) == PipelineConfig()
    assert loads_config("depth: false\nfusion: true\n") == PipelineConfig(depth=False, fusion=0.2)


def test_config_errors_name_file_line_and_field(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("library: teadomain\nrecognizer:\n  type: particle\n  sttings: {n_particles: 5}\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:4: field recognizer\.sttings: unknown key 'sttings'"):
        load_config(p)
    p.write_text("library: teadomain\ndetecter: marker\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:2: field detecter"):
        load_config(p)
    p.write_text("fusion: 3\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:1: field fusion: expected false or a weight"):
        load_config(p)
    p.write_text("sinks:\n  - {type: jsonl}\n  - {path: x}\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:3: field sinks\.1\.kind"):
        load_config(p)
    p.write_text("library: [unclosed\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:\d+: invalid YAML"):
        load_config(p)
    with pytest.raises(ConfigError, match=r"recognizer\.type"):
        loads_config("recognizer: {type: magic}")


@pytest.mark.slow
def test_push_and_pull_agree_and_time_every_stage() -> None:
    from parc.pipeline import Pipeline

    src = _src()
    pull = Pipeline.for_simulator(src)
    results = pull.process(src)
    push = Pipeline.for_simulator(src)
    pushed = [push.update(f) for f in src]
    final = push.finish()
    if final is not None:
        pushed.append(final)
    assert len(results) == len(pushed)
    acts_pull = [r.activity.symbol for r in results if r.activity]
    acts_push = [r.activity.symbol for r in pushed if r.activity]
    assert acts_pull == acts_push and len(acts_pull) >= 4
    assert results[-1].belief is not None and pushed[-1].belief is not None
    assert results[-1].belief.probabilities == pushed[-1].belief.probabilities
    for r in results[:-1]:
        assert {"source", "detect", "depth", "activity", "recognize", "sinks", "total"} <= set(r.timings_ms)
        assert all(v >= 0 for v in r.timings_ms.values())
        assert r.ground_truth is not None
    assert {"detect", "depth", "activity", "recognize", "sinks", "total"} <= set(pushed[0].timings_ms)
    # one summary per sequence; recognition restarted at the second sequence
    assert [s.true_goal for s in pull.sequences] == ["ChocoMaking", "ChocoMaking"]
    assert [o.symbol for o in pull.sequences[0].observations] == PLANS[0]
    assert [o.symbol for o in pull.sequences[1].observations] == PLANS[1]
    assert pull.sequences[0].correct
    assert pull.stats.frames == src.length and pull.stats.observations == 6


def test_feedback_sets_the_predictions() -> None:
    from parc.pipeline import Pipeline

    src = _src()
    pipe = Pipeline.for_simulator(src)
    prior = pipe.activity.predictions
    assert prior  # the prior's first actions are already fed back
    for r in pipe.run(src, max_frames=120):
        if r.activity is not None:
            assert r.belief is not None
            assert pipe.activity.predictions == {s: p for s, p in r.belief.next_actions if p > 0}
            break
    else:
        pytest.fail("no activity in the first frames")


def test_pipeline_never_dies_on_a_frame_without_depth() -> None:
    from parc.frames import Frame
    from parc.pipeline import Pipeline

    src = _src()
    pipe = Pipeline.for_simulator(src)
    f = next(iter(src))
    r = pipe.update(Frame(f.color, None, timestamp_ns=0, index=0))
    assert "no_depth" in r.flags
    r2 = pipe.update(Frame(np.zeros((480, 640, 3), np.uint8), timestamp_ns=1, index=1))
    assert len(r2.detections) == 0


def test_pipeline_keeps_the_depth_flags_and_runs_depth_once() -> None:
    from parc.frames import Frame
    from parc.pipeline import Pipeline

    src = _src()
    pipe = Pipeline.for_simulator(src)
    depth_stage = pipe.activity.depth
    assert depth_stage is not None  # the pipeline leaves the activity stage's Algorithm 1 in place
    f = next(iter(src))
    r = pipe.update(Frame(f.color, np.zeros(f.color.shape[:2], np.uint16), timestamp_ns=0, index=0))
    assert len(r.detections) and "depth_invalid" in r.flags
    assert r.detections.depth is not None and np.isnan(r.detections.depth).all()
    r = pipe.update(Frame(f.color, f.depth, timestamp_ns=1, index=1))
    assert not r.flags and r.depth is not None and r.depth.known.all() and pipe.activity.depth is depth_stage


def test_no_silent_nothing_warnings(capsys: pytest.CaptureFixture[str]) -> None:
    from parc.cli import main
    from parc.pipeline import Pipeline

    src = _src()
    good = Pipeline.for_simulator(src)
    good.process(src)
    assert good.warnings == [] and good.stats.classes_seen["hand"] > 0
    cfg = PipelineConfig(library="teadomain", mapping={"from": "coco-kitchen"})  # COCO names: no sim class maps
    pipe = Pipeline.for_simulator(src, config=cfg)
    (built,) = pipe.warnings
    assert "no class of the detector maps to a terminal" in built
    assert "'mug'" in built and "Hold(mug)" in built and "--map teakettle=Hold(teakettle)" in built
    pipe.process(src, max_frames=40)
    assert pipe.warnings[0] == built
    ended = pipe.warnings[1]
    assert ended.startswith("no activity observed in 40 frames: no detected object maps to a terminal")
    assert "mug ×40 (no terminal)" in ended and "(hand)" in ended and "Hold(teakettle)" in ended
    rc = main(["run", "--source", "sim://teadomain?n=1&seed=0", "--map-file", "coco-kitchen", "--no-live",
               "--max-frames", "5"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 0
    assert err.count("parc: warning: no class of the detector maps") == 1
    assert "parc: warning: no activity observed in 5 frames" in err


# ---------------------------------------------------------------------------------------------- real-camera defaults

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "kitchen-coco.yaml"


def _coco_lib():  # type: ignore[no-untyped-def]
    from parc.plan.library import PlanLibrary, Rule

    return PlanLibrary(
        terminals=("Hold(bottle)", "Hold(cup)", "Hold(bowl)", "Hold(spoon)"),
        nonterminals=("Drink", "Cereal"),
        goals=("Drink", "Cereal"),
        rules=(
            Rule("Drink", ("Hold(bottle)", "Hold(cup)"), ((0, 1),)),
            Rule("Cereal", ("Hold(bowl)", "Hold(spoon)"), ((0, 1),)),
        ),
    )


def test_real_camera_defaults_are_chosen_by_library_and_source() -> None:
    import warnings

    from parc.corpus import load_library
    from parc.errors import ConfigError
    from parc.pipeline import COCO_DETECTOR, resolve_defaults

    lib = _coco_lib()
    auto = resolve_defaults(PipelineConfig(source="realsense://"), lib)
    assert auto.detector == COCO_DETECTOR and auto.mapping == {"from": "coco-kitchen"}
    assert COCO_DETECTOR.name == "darknet+mediapipe"
    assert COCO_DETECTOR.settings == {"darknet": {"model": "yolo-fastest-1.1-xl", "input_size": 320}}
    tuned = resolve_defaults(
        PipelineConfig(detector=DetectorConfig("auto", {"darknet.confidence": 0.3}), mapping={"hands": ["glove"]}), lib
    )
    assert tuned.detector.settings == {**COCO_DETECTOR.settings, "darknet.confidence": 0.3}
    assert tuned.mapping == {"hands": ["glove"], "from": "coco-kitchen"}  # laid over coco-kitchen
    assert resolve_defaults(PipelineConfig(), lib, simulator=True).detector == DetectorConfig("marker")
    explicit = PipelineConfig(detector=DetectorConfig("onnx", {"model": "m.onnx"}))
    assert resolve_defaults(explicit, lib) == explicit
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tea = load_library("teadomain")  # Hold(mug), Hold(teakettle), …: not COCO objects
    assert resolve_defaults(PipelineConfig(), tea, simulator=True).detector == DetectorConfig("marker")
    with pytest.raises(ConfigError, match="--detector"):
        resolve_defaults(PipelineConfig(), tea)  # a real source, no detector: an error, not the marker detector
    assert PipelineConfig().detector.name == "auto" and loads_config("detector: {settings: {}}").detector.name == "auto"


def test_shipped_example_config_is_the_real_camera_default() -> None:
    from parc.pipeline import COCO_DETECTOR, resolve_defaults

    cfg = load_config(EXAMPLE)
    assert cfg.source == "realsense://" and cfg.library == "kitchen-coco"
    auto = resolve_defaults(PipelineConfig(library="kitchen-coco", source="realsense://"), _coco_lib())
    assert cfg.detector == COCO_DETECTOR == auto.detector and cfg.mapping == auto.mapping


def test_coco_defaults_end_to_end_with_a_stand_in_detector(monkeypatch: pytest.MonkeyPatch) -> None:
    """The wiring of the defaults (auto detector → COCO_DETECTOR, coco-kitchen mapping) on simulated frames of a
    library over COCO objects, with the marker detector standing in for darknet+mediapipe."""
    import parc.choices
    from parc.pipeline import Pipeline
    from parc.sim import SimSource

    lib = _coco_lib()
    src = SimSource(lib, plans=[["Hold(bottle)", "Hold(cup)"]], goals=["Drink"], seed=1, speed=2.0)
    stand_in = DetectorConfig("marker", src.detector_settings())
    monkeypatch.setattr(parc.choices, "COCO_DETECTOR", stand_in)

    class Camera:  # a real camera: no simulator settings, frames only
        def __iter__(self):  # type: ignore[no-untyped-def]
            return iter(src)

    pipe = Pipeline.from_config(PipelineConfig(), library=lib, source=Camera())
    assert pipe.activity.mapping.only is not None and "wine glass" in pipe.activity.mapping.only  # coco-kitchen
    obs = [r.activity.symbol for r in pipe.run(Camera()) if r.activity is not None]
    assert obs == ["Hold(bottle)", "Hold(cup)"] and pipe.warnings == []
    assert pipe.belief is not None and pipe.belief.top_goal == "Drink"
