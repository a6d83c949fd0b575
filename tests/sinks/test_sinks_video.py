"""Annotated video: readable labels, nothing cut off, crash-safe MP4 (a playable copy while running), write errors."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from parc.errors import SinkError
from parc.events import Affordance, FrameResult
from parc.frames import Frame
from parc.perception.types import Detections, Observation
from parc.recognition.belief import GoalBelief

cv2 = pytest.importorskip("cv2")

from parc.sinks.video import VideoSink, annotate, find_ffmpeg, partial_path, wrap_text  # noqa: E402
from parc.sinks.video_files import count_frames  # noqa: E402

LONG = (("Hold(waterpitcher)", 0.4), ("Hold(coffeemaker)", 0.3), ("Hold(chocolate)", 0.2))


def _result(i: int = 0, *, color: tuple[int, int, int] = (255, 255, 0), noise: bool = False) -> FrameResult:
    img = np.zeros((240, 320, 3), np.uint8)
    img[:] = color  # a cyan scene: the old thin cyan/green labels vanished on it
    if noise:  # a textured scene (real video): the encoder's output reaches the file at once
        img[120:] = np.random.default_rng(i).integers(0, 256, (120, 320, 3), dtype=np.uint8)
    f = Frame(img, np.full((240, 320), 900, np.uint16), timestamp_ns=i * 33_333_333, index=i)
    det = Detections([[100, 100, 160, 170], [200, 2, 318, 60]], [0.9, 0.8], [0, 1], ("hand", "mug"))
    belief = GoalBelief(("TeaMaking", "CoffeeMaking"), (0.7, 0.3), LONG, n_observations=1)
    act = Observation("Hold(mug)", 0, 1, 0.9) if i == 0 else None
    return FrameResult(f, det, (Affordance(0, 1, 0.6, "Hold(mug)"),), act, belief, {})


def test_labels_have_a_filled_background_in_the_box_colour() -> None:
    img = annotate(_result(), bars=False, cells=False, ground_truth=False)
    # the 'mug' box touches the top edge: its label moves inside the image, on a filled green background
    patch = img[5:20, 203:240].reshape(-1, 3)
    green = np.all(patch == (60, 200, 60), axis=1).mean()
    dark = (patch.sum(axis=1) < 60).mean()  # black text: the contrasting colour on green
    assert green > 0.4 and dark > 0.05


def test_next_actions_are_wrapped_not_cut() -> None:
    lines = wrap_text([s for s, _ in LONG], "next: ", 200, 0.4)
    assert len(lines) >= 2
    assert "".join(lines).replace(" ", "").replace(",", "") == "next:" + "".join(s for s, _ in LONG)
    for line in lines:
        assert cv2.getTextSize(line, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)[0][0] <= 200


def test_mp4_keeps_a_playable_copy_until_closed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARC_FFMPEG", str(tmp_path / "no-ffmpeg"))  # force the OpenCV path
    monkeypatch.setenv("PATH", "")
    out = tmp_path / "v.mp4"
    sink = VideoSink(out, fps=10)
    with pytest.warns(UserWarning, match="mp4v|H.264"):
        for i in range(40):
            sink.write(_result(i, noise=True))
    assert sink.partial == partial_path(out) and sink.partial.is_file()
    assert not out.exists()  # the MP4 is only put in place once it is complete
    # while running, the copy already plays (what a killed run leaves behind)
    assert count_frames(sink.partial) > 0
    sink.close()
    assert out.is_file() and not partial_path(out).exists()
    assert count_frames(out) == 40 and sink.codec_used in ("mp4v", "h264 (opencv)")


@pytest.mark.skipif(find_ffmpeg() is None, reason="no ffmpeg binary installed (PARC_FFMPEG, PATH or imageio-ffmpeg)")
def test_ffmpeg_writes_fragmented_h264(tmp_path: Path) -> None:
    out = tmp_path / "v.mp4"
    with VideoSink(out, fps=10) as sink:
        for i in range(25):
            sink.write(_result(i))
        assert out.is_file()  # written in place: fragments are readable while running
    assert sink.codec_used is not None and sink.codec_used.startswith("h264")
    assert count_frames(out) == 25


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_refused(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(SinkError, match="not writable"):
            VideoSink(ro / "v.mp4")
    finally:
        ro.chmod(0o755)


def _hand_keypoints() -> np.ndarray:
    """A synthetic open hand: the wrist at (160, 210), five fingers fanning upward, 4 joints each 22 px apart."""
    kp = np.zeros((21, 3), np.float32)
    kp[0] = (160, 210, 1)
    for f, angle in enumerate(np.deg2rad([-150, -115, -90, -65, -35])):
        for j in range(4):
            r = 40 + 22 * j
            kp[1 + 4 * f + j] = (160 + r * np.cos(angle), 210 + r * np.sin(angle), 1)
    return kp


def _hand_result(kp: np.ndarray) -> FrameResult:
    f = Frame(np.zeros((240, 320, 3), np.uint8), np.full((240, 320), 900, np.uint16), timestamp_ns=0, index=0)
    keypoints = np.stack([kp, np.zeros_like(kp)])  # the mug row has no keypoints (all zeros)
    det = Detections(
        [[40, 40, 280, 235], [290, 200, 318, 238]], [0.9, 0.8], [0, 1], ("hand", "mug"), keypoints=keypoints
    )
    return FrameResult(f, det, (), None, None, {})


def test_hand_keypoints_are_drawn_as_dots_and_skeleton() -> None:
    kp = _hand_keypoints()
    kp[20, 2] = 0.0  # the little fingertip is not visible: neither its dot nor its bone is drawn
    img = annotate(_hand_result(kp), bars=False, cells=False, ground_truth=False)
    plain = annotate(_hand_result(kp), bars=False, cells=False, ground_truth=False, keypoints=False)
    for k in range(20):  # a white dot on every visible landmark
        x, y = (round(float(v)) for v in kp[k, :2])
        assert tuple(img[y, x]) == (255, 255, 255), k
        assert tuple(plain[y, x]) == (0, 0, 0), k
    x, y = (round(float(v)) for v in kp[20, :2])
    assert tuple(img[y, x]) == (0, 0, 0)  # the hidden tip
    for a, b in ((5, 6), (0, 17), (9, 13)):  # bones: a finger, from the wrist, across the palm
        mx, my = (round(float(v)) for v in (kp[a, :2] + kp[b, :2]) / 2)
        patch = img[my - 1 : my + 2, mx - 1 : mx + 2].reshape(-1, 3).astype(int)
        assert (np.abs(patch - (230, 120, 240)).sum(axis=1) < 150).any(), (a, b)
        assert not plain[my - 1 : my + 2, mx - 1 : mx + 2].any()
    mx, my = (round(float(v)) for v in (kp[19, :2] + kp[20, :2]) / 2)
    assert not img[my - 1 : my + 2, mx - 1 : mx + 2].any()  # no bone to the hidden tip
    assert not img[0:3, 0:3].any()  # the mug row's zero keypoints draw nothing at (0, 0)
