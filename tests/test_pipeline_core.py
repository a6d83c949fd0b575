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

    from parc.plan.io import load_library
    from parc.sources.sim import SimSource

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
    with pytest.raises(ConfigError, match=r"bad\.yaml:3: field sinks\.1\.type"):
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
    from parc.perception.types import Frame
    from parc.pipeline import Pipeline

    src = _src()
    pipe = Pipeline.for_simulator(src)
    f = next(iter(src))
    r = pipe.update(Frame(f.color, None, timestamp_ns=0, index=0))
    assert "no_depth" in r.extras.get("flags", [])
    r2 = pipe.update(Frame(np.zeros((480, 640, 3), np.uint8), timestamp_ns=1, index=1))
    assert len(r2.detections) == 0
