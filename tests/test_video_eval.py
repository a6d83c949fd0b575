"""``parc eval --videos`` end to end on the shared real videos (../shared/data/real-video): the real-camera
pipeline (COCO objects + hands from the asset mirror, nothing downloaded) on each labelled video, scored, with
every report file written. The default test runs two short videos cut to one second; the whole set is slow."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from parc.cli import main
from parc.datasets import shared_data_or_none
from parc.evaluation.video_scoring import THRESHOLDS, f1, observed_segment, score_video, true_segment

ROOT = shared_data_or_none()
VIDEOS = None if ROOT is None else ROOT / "real-video"
pytestmark = pytest.mark.skipif(
    VIDEOS is None or not (VIDEOS / "ground_truth.json").is_file(),
    reason="../shared/data/real-video not found (set PARC_SHARED_DATA): the video evaluation needs its videos",
)


def _labels(tmp: Path, names: list[str]) -> Path:
    """A label file in PARC's own form for some of the shared videos, holds copied from ground_truth.json."""
    assert VIDEOS is not None
    gt = json.loads((VIDEOS / "ground_truth.json").read_text(encoding="utf-8"))
    videos = [{"video": str(VIDEOS / n), "holds": gt[n]["holds"]} for n in names]
    videos[-1]["goal"] = "MakeDrink"
    p = tmp / "labels.json"
    p.write_text(json.dumps({"library": "kitchen-coco", "videos": videos}), encoding="utf-8")
    return p


def test_eval_videos_on_two_shared_videos(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    labels = _labels(tmp_path, ["intel_asl_eat.mkv", "sam2_04_coffee.mp4"])
    out = tmp_path / "out"
    rc = main(["eval", "--videos", str(labels), "--max-seconds", "1", "--out", str(out), "--no-progress", "--json"])
    assert rc == 0, capsys.readouterr().err
    data = json.loads(capsys.readouterr().out)
    for name in ("videos.csv", "holds.csv", "confusion.csv", "results.json", "summary.md"):
        assert (out / name).is_file(), name
    for stem in ("intel_asl_eat", "sam2_04_coffee"):
        png = out / f"timeline_{stem}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["info"]["detector"] == "darknet+mediapipe" and data["info"]["library"] == "kitchen-coco"
    eat, coffee = data["videos"]
    # cut at one second: ~30 frames each, the coffee hold [0, 9.58] cut to the frames processed
    for v in (eat, coffee):
        assert 25 <= v["run"]["frames"] <= 31 and v["error"] is None
        assert 0.9 <= v["duration_s"] <= 1.05
        for s in v["observed"]:
            assert -1e-9 <= s["start_s"] < s["end_s"] <= v["duration_s"] + 1e-6
    assert eat["hold_free"] and eat["true_holds"] == 0
    assert eat["false_holds"] == eat["observed_holds"]
    assert coffee["true"] == [
        {"start_s": 0.0, "end_s": coffee["duration_s"], "label": "cup", "keys": ["Hold(cup)", "cup"]}
    ]
    # the figures are the pure scorer's on the segments the run reported
    for v in (eat, coffee):
        truth = [true_segment(s["start_s"], s["end_s"], s["label"], None, v["run"]["aliases"]) for s in v["true"]]
        obs = [observed_segment(s["start_s"], s["end_s"], s["label"]) for s in v["observed"]]
        again = score_video(v["video"], truth, obs, v["duration_s"]).to_dict()
        for tau in THRESHOLDS:
            tag = round(100 * tau)
            assert again[f"f1@{tag}"] == v[f"f1@{tag}"] and again[f"tp@{tag}"] == v[f"tp@{tag}"]
        assert again["edit"] == v["edit"]
    # the total sums the counts of the videos
    for tau in THRESHOLDS:
        tag = round(100 * tau)
        tp, fp, fn = (sum(v[f"{k}@{tag}"] for v in (eat, coffee)) for k in ("tp", "fp", "fn"))
        assert (data["total"][f"tp@{tag}"], data["total"][f"fp@{tag}"], data["total"][f"fn@{tag}"]) == (tp, fp, fn)
        want = f1(tp, fp, fn)[2]
        assert data["total"][f"f1@{tag}"] == (None if want != want else round(want, 4))
    assert coffee["goal"] == "MakeDrink" and 0.0 <= coffee["goal_top1"] <= 1.0 and eat["goal_top1"] is None
    csv_text = (out / "videos.csv").read_text(encoding="utf-8")
    assert csv_text.splitlines()[0].startswith("video,") and "total (2 videos)" in csv_text


@pytest.mark.slow
def test_eval_videos_on_the_shared_six(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert VIDEOS is not None
    out = tmp_path / "out"
    # the first 4 s of each video (the whole set is benchmarks/bench_video_eval.py's; CI is near its time cap)
    argv = ["eval", "--videos", str(VIDEOS / "ground_truth.json"), "--out", str(out), "--workers", "2", "--max-seconds", "4"]
    rc = main(argv)
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    lines = captured.out.splitlines()
    assert lines[0].split()[:2] == ["video", "s"] and lines[-1].startswith("total (6 videos)")
    data = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert [v["video"] for v in data["videos"]] == [
        "sam2_02_cups.mp4",
        "sam2_04_coffee.mp4",
        "sam2_03_blocks.mp4",
        "mediapipe_samples_laptop_phone.mp4",
        "intel_asl_eat.mkv",
        "dexretarget_human_hand_video.mp4",
    ]
    # holds that start within 4 s: two of sam2_02_cups (0.0 and 1.6 s), one of sam2_04_coffee
    assert data["total"]["true_holds"] == 3 and all(v["error"] is None for v in data["videos"])
    assert all(v["duration_s"] <= 4.1 for v in data["videos"])
    assert len(list(out.glob("timeline_*.png"))) == 6


def test_python_api_ignores_sinks_and_cuts_at_max_seconds(tmp_path: Path) -> None:
    from parc.config import PipelineConfig, SinkConfig
    from parc.evaluation.video_labels import load_video_labels
    from parc.video_eval import evaluate_videos

    labels = load_video_labels(_labels(tmp_path, ["intel_asl_eat.mkv"]))
    events = tmp_path / "events.jsonl"
    cfg = PipelineConfig(library="kitchen-coco", sinks=(SinkConfig("jsonl", str(events)),))
    rep = evaluate_videos(labels, cfg, max_seconds=0.2)
    assert not events.exists() and any("sink(s) are not used" in n for n in rep.notes)
    (r,) = rep.results
    assert r.error is None and r.score is not None and 5 <= r.info["frames"] <= 7
    assert rep.info["detector"] == "darknet+mediapipe" and rep.total.videos == 1
