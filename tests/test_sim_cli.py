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
    from parc.sources.registry import open_source
    from parc.sources.sim import SimSource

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
    assert gt == json.loads(json.dumps(ref[k].meta["ground_truth"]))
    cfg = load_config(out / "pipeline.yaml")
    assert cfg.source == "seq_000" and cfg.detector.settings == {"palette": "sim"}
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
    assert frames[0].meta["ground_truth"]["goal"]
