"""`parc demo --headless` runs the whole system and writes the video, the event log and a correct goal."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("cv2")


@pytest.mark.slow
def test_demo_headless_writes_video_log_and_recognises_the_goal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import cv2

    from parc.cli import main

    out = tmp_path / "demo"
    assert main(["demo", "--headless", "--out", str(out), "-n", "1", "--seed", "0"]) == 0
    text = capsys.readouterr().out
    assert "PARC demo" in text and "goal accuracy: 100%" in text and "fps" in text
    video = out / "annotated.mp4"
    assert video.is_file() and video.stat().st_size > 10_000
    cap = cv2.VideoCapture(str(video))
    ok, img = cap.read()
    n = 1 if ok else 0
    while cap.read()[0]:
        n += 1
    cap.release()
    assert ok and img.shape == (480, 640, 3)
    assert not (out / "annotated.partial.avi").exists() and not (out / ".parc-lock").exists()  # a clean end
    summary = json.loads((out / "summary.json").read_text())
    assert n == summary["frames"]
    (row,) = summary["executions"]
    assert row["true_goal"] == "TeaMaking" and row["recognised_goal"] == "TeaMaking" and row["correct"]
    assert row["observed_actions"] == row["true_actions"]  # an easy, noise-free execution
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    kinds = [e["type"] for e in events]
    assert kinds.count("observation") == len(row["true_actions"])
    assert kinds.count("belief") >= len(row["true_actions"])
    last_belief = [e for e in events if e["type"] == "belief"][-1]
    assert last_belief["top_goal"] == "TeaMaking"
    # the saved configuration runs with `parc run --config` and names the simulator source
    cfg = (out / "pipeline.yaml").read_text()
    assert "sim://teadomain" in cfg and "cycle_goals=true" in cfg
