"""The slow-stream warning: below the camera rate, the slowest stage and the setting that cuts it (issue 17)."""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from parc.frames import Frame
from parc.pacing import camera_rate, declared_fps, rate_advice
from parc.perception.detectors.composite import CompositeDetector
from parc.perception.types import Detections


def test_no_advice_when_the_stream_keeps_up_or_the_rate_is_unknown() -> None:
    assert rate_advice({"detect": 25.0, "depth": 2.0, "total": 28.0}, 30.0) is None  # 28 ms < 33.3 ms
    assert rate_advice({"detect": 33.5, "total": 34.0}, 30.0) is None  # within the 5 % margin
    assert rate_advice({"detect": 90.0, "total": 90.0}, None) is None
    assert rate_advice({}, 30.0) is None


def test_the_slowest_stage_is_named_with_its_settings() -> None:
    a = rate_advice({"source": 5.0, "detect": 10.0, "depth": 40.0, "activity": 1.0, "total": 51.0}, 30.0)
    assert a is not None
    assert a.stage == "depth" and a.part is None
    assert a.frame_ms == pytest.approx(56.0) and a.pipeline_fps == pytest.approx(1000 / 56)
    assert a.settings[0].startswith("depth.grid")
    text = a.message()
    assert "below the camera's 30.0 fps" in text and "slowest stage is depth" in text and "depth.grid" in text
    rec = rate_advice({"detect": 1.0, "recognize": 80.0, "total": 81.0}, 30.0)
    assert rec is not None and rec.stage == "recognize" and "--particles" in rec.settings[0]


def _composite(backend: str = "mediapipe", palm_every: int = 1) -> CompositeDetector:
    dark = SimpleNamespace(class_names=("person", "cup"), input_size=(320, 320))
    hands = SimpleNamespace(class_names=("hand",), backend=backend, palm_every=palm_every, model="lite", mode="auto")
    return CompositeDetector([dark, hands], ["darknet", "mediapipe"])


def test_a_composite_detector_names_its_slowest_part() -> None:
    det = _composite()
    mean = {"detect": 120.0, "depth": 2.0, "total": 125.0}
    hands = rate_advice(mean, 30.0, detector=det, part_ms={"darknet": 40.0, "mediapipe": 80.0})
    assert hands is not None and hands.stage == "detect" and hands.part == "mediapipe" and hands.stage_ms == 80.0
    assert "mediapipe.backend: litert" in hands.settings[0] and "palm_every" in hands.settings[0]
    assert any(s.startswith("parallel: true") for s in hands.settings)
    litert = rate_advice(mean, 30.0, detector=_composite("litert", 2), part_ms={"darknet": 40.0, "mediapipe": 80.0})
    assert litert is not None and "mediapipe.palm_every (the hand-detection stride, now 2)" in litert.settings[0]
    objects = rate_advice(mean, 30.0, detector=det, part_ms={"darknet": 90.0, "mediapipe": 30.0})
    assert objects is not None and objects.part == "darknet"
    assert objects.settings[0].startswith("darknet.input_size (now 320)")
    det.parallel = True
    again = rate_advice(mean, 30.0, detector=det, part_ms={"darknet": 90.0, "mediapipe": 30.0})
    assert again is not None and not any(s.startswith("parallel") for s in again.settings)


def test_composite_times_its_parts() -> None:
    class Slow:
        class_names = ("hand",)

        def detect(self, frame: Frame) -> Detections:
            time.sleep(0.02)
            return Detections.empty(self.class_names)

    class Fast:
        class_names = ("cup",)

        def detect(self, frame: Frame) -> Detections:
            return Detections.empty(self.class_names)

    frame = Frame(np.zeros((8, 8, 3), np.uint8))
    for parallel in (False, True):
        det = CompositeDetector([Fast(), Slow()], ["fast", "slow"], parallel=parallel, hand_regions=())
        for _ in range(3):
            det.detect(frame)
        ms = det.mean_part_ms()
        det.close()
        assert set(ms) == {"fast", "slow"} and ms["slow"] >= 15.0 > ms["fast"]


def test_camera_rate_from_the_source_or_the_timestamps() -> None:
    assert camera_rate(25.0, [0, 10**9]) == 25.0
    # a live camera at 30 fps whose frames PARC could not all take: the later intervals are stretched
    ts = [0, 33_333_333, 66_666_667, 100_000_000] + [100_000_000 + k * 133_333_333 for k in range(1, 6)]
    rate = camera_rate(None, ts)
    assert rate is not None and rate == pytest.approx(30.0, rel=0.01)
    assert camera_rate(None, [0, 1, 2, 3]) is None  # frame counters, not a clock
    assert declared_fps(SimpleNamespace(fps=29.97)) == 29.97
    assert declared_fps(SimpleNamespace(config=SimpleNamespace(fps=15.0))) == 15.0
    assert declared_fps(object()) is None


def test_pipeline_and_parc_run_warn_when_below_the_camera_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cv2 = pytest.importorskip("cv2")
    from parc.cli import main

    path = tmp_path / "fast.avi"  # declared 10^6 fps: 1 µs a frame, which no pipeline keeps up with on any machine
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 500.0, (64, 48))
    assert w.isOpened()
    for i in range(20):
        w.write(np.full((48, 64, 3), 10 * i, np.uint8))
    w.release()
    code = main(["run", "--source", f"{path}?fps=1000000", "--library", "teadomain", "--detector", "marker", "--no-live"])
    _, err = capsys.readouterr()
    assert code == 0
    line = next(x for x in err.splitlines() if "below the camera" in x)
    assert line.startswith("parc: warning: the pipeline runs at") and "1000000.0 fps" in line and "to cut it:" in line
