"""`parc sim` writes image folders and bags that PARC's sources read back, with a runnable configuration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cv2")


@pytest.mark.slow
def test_parc_sim_folder_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from parc.cli import main
    from parc.config import load_config
    from parc.sim import SimSource
    from parc.sources.registry import open_source

    out = tmp_path / "sim"
    assert main(["sim", "exp2", "-n", "1", "--out", str(out), "--speed", "3", "--seed", "2"]) == 0
    seq = out / "seq_000"
    rec = json.loads((seq / "sequence.json").read_text())
    assert rec["library"] == "exp2" and rec["plan"] and rec["marker_classes"]
    n = len(list((seq / "color").glob("*.png")))
    assert n == rec["n_frames"] == len(list((seq / "depth").glob("*.png"))) == len(list((seq / "gt").glob("*.json")))
    ref = list(SimSource("exp2", 1, seed=2, speed=3.0))
    with open_source(seq) as src:
        frames = list(src)
    assert len(frames) == n
    k = n // 2
    assert np.array_equal(frames[k].color, ref[k].color)
    assert frames[k].depth is not None and np.array_equal(frames[k].depth, ref[k].depth)
    assert frames[k].depth_scale == pytest.approx(0.001)
    gt = json.loads((seq / "gt" / f"{k:06d}.json").read_text())
    assert gt == json.loads(json.dumps(ref[k].ground_truth))
    cfg = load_config(out / "pipeline.yaml")
    assert cfg.source == "." and cfg.detector.settings == {"palette": "sim"}  # the folder: every execution
    assert main(["sim", "exp2", "-n", "1", "--out", str(out)]) == 2  # refuses to overwrite without --overwrite
    assert "already exists" in capsys.readouterr().err


@pytest.mark.slow
def test_parc_sim_bag_keeps_ground_truth(tmp_path: Path) -> None:
    pytest.importorskip("rosbags")
    from parc.cli import main
    from parc.sources.registry import open_source

    bag = tmp_path / "run.mcap"
    assert main(["sim", "teadomain", "-n", "2", "--out", str(bag), "--speed", "3"]) == 0
    assert bag.is_file() and (tmp_path / "run.mcap.pipeline.yaml").is_file()
    with open_source(bag) as src:
        frames = list(src)
    starts = [f.meta.get("sequence_start") for f in frames]
    assert sum(bool(s) for s in starts) == 2
    assert frames[0].ground_truth["goal"]


@pytest.mark.slow
def test_parc_sim_folder_replays_every_execution_with_its_true_goal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from parc.cli import main
    from parc.sim import SimRecordingSource
    from parc.sinks.jsonl import read_event_log
    from parc.sources.registry import open_source

    out = tmp_path / "sim"
    args = ["sim", "teadomain", "-n", "2", "--cycle-goals", "--out", str(out), "--speed", "3", "--png-compression", "1"]
    assert main(args) == 0
    capsys.readouterr()
    src = open_source(out)  # the folder itself is a source: every execution in turn
    assert isinstance(src, SimRecordingSource) and src.goals == ["TeaMaking", "ChocoMaking"]
    frames = list(src)
    assert len(frames) == src.length and [f.index for f in frames] == list(range(len(frames)))
    starts = [f for f in frames if f.meta["sequence_start"]]
    assert [f.ground_truth["goal"] for f in starts] == ["TeaMaking", "ChocoMaking"]
    assert all(f.ground_truth["goal"] == src.goals[f.meta["sequence"]] for f in frames)
    # the written configuration replays both executions, each scored against its own goal
    log = tmp_path / "events.jsonl"
    assert main(["run", "--config", str(out / "pipeline.yaml"), "--sink", str(log), "--no-live"]) == 0
    text = capsys.readouterr().out
    assert "sequence 0: recognised TeaMaking" in text and "(true goal TeaMaking: correct)" in text
    assert "sequence 1: recognised ChocoMaking" in text and "(true goal ChocoMaking: correct)" in text
    assert len(read_event_log(log).of_type("observation")) >= 6
    # and so does --source DIR, with no library named (the recording knows it)
    assert main(["run", "--source", str(out), "--no-live", "--max-frames", "5"]) == 0


@pytest.mark.slow
def test_sim_bag_carries_the_marker_colours(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The README command works as written on a recording of `parc sim` (no --detector-setting palette=sim)."""
    pytest.importorskip("rosbags")
    from parc.cli import main
    from parc.sim.recording import read_sidecar, sidecar_path
    from parc.sinks.jsonl import read_event_log

    bag = tmp_path / "run.mcap"
    assert main(["sim", "teadomain", "-n", "1", "--out", str(bag), "--speed", "3"]) == 0
    side = read_sidecar(bag)
    assert side is not None and sidecar_path(bag).name == "run.mcap.parc.yaml"
    assert side["library"] == "teadomain" and side["detector"]["settings"]["classes"]
    log = tmp_path / "events.jsonl"
    capsys.readouterr()
    cmd = ["run", "--source", str(bag), "--library", "teadomain", "--detector", "marker", "--sink", str(log)]
    assert main([*cmd, "--no-live"]) == 0
    captured = capsys.readouterr()
    assert "the simulator's colours from" in captured.err and "run.mcap.parc.yaml" in captured.err  # the choice line
    observed = [e["symbol"] for e in read_event_log(log).of_type("observation")]
    assert len(observed) >= 3 and "0 activities observed" not in captured.out
