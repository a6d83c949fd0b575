"""Rerun sink: write an .rrd and read it back with rerun's own reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from parc.errors import SinkError
from parc.events import Affordance, FrameResult
from parc.perception.types import Detections, Frame, Observation
from parc.recognition.belief import GoalBelief

pytest.importorskip("rerun")

from parc.sinks.rerun import RerunSink, viewer_config_home


def test_rrd_round_trip(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    path = tmp_path / "run.rrd"
    with RerunSink(str(path), recording_id="test-rec") as sink:
        for i in range(4):
            f = Frame(
                np.full((12, 16, 3), i, np.uint8),
                np.full((12, 16), 800, np.uint16),
                timestamp_ns=2_000_000_000 + i * 50_000_000,
                index=i,
            )
            det = Detections([[1, 1, 5, 5], [8, 2, 12, 6]], [0.9, 0.6], [0, 1], ("hand", "cup"))
            belief = GoalBelief(
                ("Tea", "Coffee"), (0.5 + 0.1 * i, 0.5 - 0.1 * i), (("Hold(cup)", 0.7),), n_observations=i
            )
            act = Observation("Hold(cup)", 0, 1, 0.9) if i == 1 else None
            sink.write(FrameResult(f, det, (Affordance(0, 1, 0.6, "Hold(cup)"),), act, belief, {"detect": 2.0}))
    assert path.stat().st_size > 0
    reader = RrdReader(path)
    recs = reader.recordings()
    assert len(recs) == 1
    chunks = reader.stream().to_chunks()
    entities = {c.entity_path for c in chunks}
    for e in (
        "/camera/image",
        "/camera/depth",
        "/camera/image/detections",
        "/camera/image/affordances",
        "/goals/Tea",
        "/goals/Coffee",
        "/activity",
        "/next_actions",
        "/timings_ms/detect",
    ):
        assert e in entities, e
    tea = [c.to_record_batch() for c in chunks if c.entity_path == "/goals/Tea"]
    frames = [v for rb in tea for v in rb.column("frame").to_pylist()]
    values = [v[0] for rb in tea for v in rb.column("Scalars:scalars").to_pylist()]
    assert frames == [0, 1, 2, 3]
    assert values == pytest.approx([0.5, 0.6, 0.7, 0.8])
    times = [v for rb in tea for v in rb.column("time").cast("int64").to_pylist()]
    assert times == [2_000_000_000 + i * 50_000_000 for i in range(4)]


def test_bad_target_and_private_viewer_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(SinkError, match=r"expected a \.rrd path"):
        RerunSink(str(tmp_path / "x.txt"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    home = viewer_config_home()
    assert '"analytics_enabled": false' in (home / "rerun" / "analytics.json").read_text()
