"""Same input, same answer (issue 18): one rule for `parc run`'s defaults, printed and saved exactly, and outputs
protected like every other command's. Each test is a case of the issue that PARC 0.2 got wrong."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from parc.cli import main
from parc.config import DetectorConfig, PipelineConfig, load_config

SIM = "sim://teadomain?n=1&width=320&height=240&speed=2"


@pytest.fixture(scope="module")
def video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small real video file (not the simulator): 12 frames at 15 fps."""
    import cv2

    path = tmp_path_factory.mktemp("video") / "kitchen.avi"
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (96, 72))
    rng = np.random.default_rng(0)
    for _ in range(12):
        out.write(rng.integers(0, 255, (72, 96, 3), dtype=np.uint8))
    out.release()
    assert path.stat().st_size > 0
    return path


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as err:
        code = int(err.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def _saved(tmp_path: Path, argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[PipelineConfig, str]:
    target = tmp_path / "saved.yaml"
    code, _, err = _run([*argv, "--save-config", str(target), "--overwrite"], capsys)
    assert code == 0, err
    return load_config(target), err


def _kitchen_coco():  # type: ignore[no-untyped-def]
    from parc.corpus import load_library

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_library("kitchen-coco")


# -- defaults ----------------------------------------------------------------------------------------------------
def test_map_adds_to_the_chosen_mapping(tmp_path: Path, capsys: pytest.CaptureFixture[str], video: Path) -> None:
    """0.2: a no-op --map dropped coco-kitchen, and a false Hold(cell phone) appeared."""
    from parc.perception.mapping_io import resolve_mapping

    base = ["run", "--source", str(video), "--library", "kitchen-coco"]
    plain, _ = _saved(tmp_path, base, capsys)
    mapped, _ = _saved(tmp_path, [*base, "--map", "cup=Hold(cup)"], capsys)
    assert plain.mapping == {"from": "coco-kitchen"}
    assert mapped.mapping == {"from": "coco-kitchen", "actions": {"cup": "Hold(cup)"}}
    assert mapped.detector == plain.detector and mapped.detector.name == "darknet+mediapipe"
    assert "Hold(cell phone)" in _kitchen_coco().terminals
    assert resolve_mapping(mapped.mapping).action_for("cell phone") is None  # coco-kitchen's allow-list holds
    assert resolve_mapping({"actions": {"cup": "Hold(cup)"}}).action_for("cell phone") == "Hold(cell phone)"  # 0.2's


def test_naming_the_real_camera_detector_changes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], video: Path
) -> None:
    """0.2: --detector darknet+mediapipe (the documented default) got no mapping at all."""
    base = ["run", "--source", str(video), "--library", "kitchen-coco"]
    auto, _ = _saved(tmp_path, base, capsys)
    named, err = _saved(tmp_path, [*base, "--detector", "darknet+mediapipe"], capsys)
    assert named == auto and named.mapping == {"from": "coco-kitchen"}
    assert "darknet+mediapipe (given)" in err


def test_a_library_of_other_symbols_on_a_real_video_needs_a_detector(
    capsys: pytest.CaptureFixture[str], video: Path
) -> None:
    """0.2: the simulator's marker detector was picked for a real video, exit 0 with 0 activities."""
    code, _, err = _run(["run", "--source", str(video), "--library", "teadomain", "--no-live"], capsys)
    line = err.strip().splitlines()[-1]
    assert code == 2 and line.startswith("parc: error: ") and "Traceback" not in err
    assert "--detector" in line and "--map" in line and "teadomain" in line and "Hold(mug)" in line


def test_run_requires_a_library(capsys: pytest.CaptureFixture[str], video: Path, tmp_path: Path) -> None:
    """0.2: no --library silently used teadomain and the marker detector."""
    code, _, err = _run(["run", "--source", str(video), "--no-live", "-o", str(tmp_path / "e.jsonl")], capsys)
    assert code == 2 and "--library" in err.strip().splitlines()[-1]
    assert not (tmp_path / "e.jsonl").exists()
    code, _, err = _run(["run", "--source", SIM, "--no-live", "--max-frames", "3"], capsys)  # the simulator's own
    assert code == 0 and "chose detector marker" in err


def test_a_mapped_class_the_detector_lacks_is_a_warning(capsys: pytest.CaptureFixture[str], video: Path) -> None:
    """0.2: --map 'cupp=…' was accepted silently."""
    argv = ["run", "--source", str(video), "--library", "teadomain", "--detector", "marker"]
    argv += ["--detector-setting", "palette=sim", "--map", "cupp=Hold(mug)", "--no-live", "--max-frames", "2"]
    code, _, err = _run(argv, capsys)
    assert code == 0, err
    warning = next(line for line in err.splitlines() if "cupp" in line)
    assert warning.startswith("parc: warning: mapped class 'cupp' is not a class of the detector marker")
    assert "mug" in warning and "teakettle" in warning  # the detector's classes are named


def test_run_prints_one_line_saying_what_it_chose(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["run", "--source", SIM, "--library", "teadomain", "--no-live", "--max-frames", "3"], capsys)
    lines = [line for line in err.splitlines() if line.startswith("parc: chose ")]
    assert code == 0 and len(lines) == 1
    assert "detector marker (auto: a simulated source" in lines[0] and "mapping" in lines[0]


def test_save_config_writes_what_was_chosen_and_reproduces_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], video: Path
) -> None:
    """0.2: --save-config wrote detector auto and an empty mapping."""
    from parc.choices import COCO_DETECTOR, resolve_defaults

    cfg, _ = _saved(tmp_path, ["run", "--source", str(video), "--library", "kitchen-coco"], capsys)
    assert cfg.detector == COCO_DETECTOR and cfg.mapping == {"from": "coco-kitchen"}
    assert cfg.library == "kitchen-coco" and cfg.source == str(video)
    assert resolve_defaults(cfg, _kitchen_coco()) == cfg  # nothing left to choose
    first = (tmp_path / "saved.yaml").read_text(encoding="utf-8")
    again = tmp_path / "again.yaml"
    code, _, _ = _run(["run", "--config", str(tmp_path / "saved.yaml"), "--save-config", str(again)], capsys)
    assert code == 0 and again.read_text(encoding="utf-8") == first


def test_the_rule_is_one_function() -> None:
    from parc.choices import choose_defaults
    from parc.corpus import load_library
    from parc.errors import ConfigError

    lib = _kitchen_coco()
    named = choose_defaults(PipelineConfig(detector=DetectorConfig("darknet+mediapipe")), lib)
    auto = choose_defaults(PipelineConfig(), lib)
    assert named.config == auto.config and "given" in named.reason and "auto" in auto.reason
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tea = load_library("teadomain")
    with pytest.raises(ConfigError, match="--detector"):
        choose_defaults(PipelineConfig(library="teadomain"), tea)
    over = choose_defaults(PipelineConfig(mapping={"actions": {"cup": "Hold(mug)"}}), tea, simulator=True)
    assert over.config.detector.name == "marker" and over.config.mapping == {"actions": {"cup": "Hold(mug)"}}


# -- outputs -----------------------------------------------------------------------------------------------------
def test_an_existing_event_log_is_refused_then_replaced(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """0.2: events.jsonl was appended run after run (two headers, read_observations mixed both)."""
    log = tmp_path / "events.jsonl"
    argv = ["run", "--source", SIM, "--library", "teadomain", "--no-live", "--max-frames", "30", "-o", str(log)]
    assert _run(argv, capsys)[0] == 0
    before = log.read_bytes()
    code, _, err = _run(argv, capsys)
    assert code == 2 and f"{log}: the output file already exists (pass --overwrite" in err
    assert log.read_bytes() == before
    assert _run([*argv, "--overwrite"], capsys)[0] == 0
    types = [json.loads(line)["type"] for line in log.read_text(encoding="utf-8").splitlines()]
    assert types.count("header") == 1 and types[-1] == "end"


def test_an_existing_video_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = tmp_path / "annotated.mp4"
    video.write_bytes(b"an earlier run's video")
    code, _, err = _run(["run", "--source", SIM, "--library", "teadomain", "--no-live", "-o", str(video)], capsys)
    assert code == 2 and "already exists" in err and video.read_bytes() == b"an earlier run's video"


@pytest.mark.parametrize(
    "bad",
    [["--source", "missing.mp4", "--library", "teadomain", "--detector", "marker"], ["--source", SIM, "--library", "nolib"]],
)
def test_a_failed_run_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str], bad: list[str]) -> None:
    """0.2: a bad source or an unknown library still created (or appended) a header."""
    out = tmp_path / "new"
    code, _, err = _run(["run", *bad, "--no-live", "-o", str(out / "events.jsonl"), "-o", str(out / "a.mp4")], capsys)
    assert code == 2 and err.strip().splitlines()[-1].startswith("parc: error: ")
    assert not out.exists()


def test_the_header_records_the_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """0.2: the header's source was always null, and it recorded neither library, detector nor config."""
    import parc
    from parc.corpus import load_library
    from parc.launch import library_digest

    log = tmp_path / "events.jsonl"
    argv = ["run", "--source", SIM, "--library", "teadomain", "--no-live", "--max-frames", "5", "-o", str(log)]
    assert _run([*argv, "--map", "mug=Hold(mug)"], capsys)[0] == 0
    head = json.loads(log.read_text(encoding="utf-8").splitlines()[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib = load_library("teadomain")
    assert head["type"] == "header" and head["parc"] == parc.__version__ and head["source"] == SIM
    assert head["library"] == {"name": "teadomain", "sha256": library_digest(lib)}
    assert head["detector"]["name"] == "marker" and head["mapping"] == {"actions": {"mug": "Hold(mug)"}}
    assert head["choice"].startswith("detector marker")
    again = PipelineConfig.from_dict(head["config"])
    assert again.library == "teadomain" and again.detector.name == "marker" and again.mapping == head["mapping"]
    assert [(s.type, s.path) for s in again.sinks] == [("jsonl", str(log))]  # the outputs too: the whole run


@pytest.mark.subprocess
def test_no_resource_warning_on_any_exit_path(tmp_path: Path) -> None:
    """0.2: `ResourceWarning: unclosed file` reached the user."""
    env = {**os.environ, "PYTHONWARNINGS": "always::ResourceWarning"}
    runs = [
        ["--source", SIM, "--library", "teadomain", "--max-frames", "5", "-o", str(tmp_path / "a" / "e.jsonl")],
        ["--source", SIM, "--library", "nolib", "-o", str(tmp_path / "b" / "e.jsonl")],
        ["--source", SIM, "--library", "teadomain", "-o", str(tmp_path / "a" / "e.jsonl")],  # exists: refused
    ]
    for argv in runs:
        r = subprocess.run(
            [sys.executable, "-X", "dev", "-m", "parc", "run", "--no-live", *argv],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
        )
        assert r.returncode in (0, 2), r.stderr
        assert "ResourceWarning" not in r.stderr and "unclosed" not in r.stderr, r.stderr
        assert "Traceback" not in r.stderr, r.stderr


# -- video at the source's rate ----------------------------------------------------------------------------------
def test_annotated_video_at_the_source_frame_rate(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """0.2: always 30 fps, so a 15 fps source played at 2x."""
    import cv2

    out = tmp_path / "annotated.avi"
    src = "sim://teadomain?n=1&width=160&height=120&fps=15"
    assert _run(["run", "--source", src, "--library", "teadomain", "--no-live", "--max-frames", "20", "-o", str(out)], capsys)[0] == 0
    cap = cv2.VideoCapture(str(out))
    try:
        assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(15.0, abs=0.01)
        assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 20
    finally:
        cap.release()


def test_video_frames_are_placed_by_their_timestamps(tmp_path: Path) -> None:
    from parc.events import FrameResult
    from parc.frames import Frame
    from parc.perception.types import Detections
    from parc.sinks.video import VideoSink

    def result(k: int, t_ms: float) -> FrameResult:
        img = np.full((48, 64, 3), 10 * k, dtype=np.uint8)
        return FrameResult(Frame(img, None, round(t_ms * 1e6), k), Detections.empty(()))

    sink = VideoSink(tmp_path / "v.avi")
    for k, t in enumerate([0.0, 100.0, 200.0, 500.0, 600.0]):  # 10 fps, 2 frames dropped before the 4th
        sink.write(result(k, t))
    sink.close()
    assert sink.fps_used == 10.0 and sink.frames_written == 5 and sink._slots == 7  # the gap filled: real time
    fixed = VideoSink(tmp_path / "w.avi", fps=25)
    fixed.write(result(0, -1))
    fixed.close()
    assert fixed.fps_used == 25
