"""Hand detection (``mediapipe``) on real photographs, composite detectors, the keypoints column.

Real photographs come from ``../shared/data/real-hands`` (ground truth in its ``ground_truth.json``); when
that folder is missing or empty the tests that need it are skipped, saying so.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from parc.errors import ConfigError, PerceptionError
from parc.frames import Frame
from parc.perception.detectors import create_detector, register_detector
from parc.perception.detectors.composite import CompositeDetector, split_settings
from parc.perception.types import Detections

# ---------------------------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="session")
def real_hands(shared_data: Path) -> tuple[Path, dict[str, Any]]:
    root = shared_data / "real-hands"
    gt_file = root / "ground_truth.json"
    if not root.is_dir() or not any(root.glob("*.jpg")) or not gt_file.is_file():
        pytest.skip(f"real photographs not available: {root} is missing or has no images / ground_truth.json")
    return root, json.loads(gt_file.read_text(encoding="utf-8"))


def _read(path: Path) -> Any:
    cv2 = pytest.importorskip("cv2")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None, path
    return img


@pytest.fixture(scope="module")
def hands_image_mode() -> Any:
    pytest.importorskip("mediapipe")
    return create_detector("mediapipe", mode="image")


def _iou(a: Any, b: Any) -> float:
    w = max(0.0, float(min(a[2], b[2]) - max(a[0], b[0])))
    h = max(0.0, float(min(a[3], b[3]) - max(a[1], b[1])))
    union = float((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1])) - w * h
    return w * h / union


# ---------------------------------------------------------------------------------------------- keypoints column


def test_keypoints_column_indexing_and_checks() -> None:
    kp = np.zeros((3, 21, 3), np.float32)
    kp[0, :, :2] = 5.0
    kp[0, :, 2] = 1.0
    d = Detections(
        [[0, 0, 10, 10], [20, 20, 30, 30], [1, 1, 2, 2]],
        [0.9, 0.8, 0.7],
        [0, 1, 1],
        ("hand", "cup"),
        keypoints=kp,
        handedness=["right", "", ""],
    )
    assert d.has_keypoints.tolist() == [True, False, False]
    sub = d[d.confidence > 0.75]
    assert sub.keypoints is not None and sub.keypoints.shape == (2, 21, 3)
    assert sub.handedness is not None and sub.handedness.tolist() == ["right", ""]
    deep = d.with_depth([1.0, 2.0, 3.0])
    assert deep.keypoints is not None and np.array_equal(deep.keypoints, kp)
    assert Detections.empty(("hand",)).has_keypoints.shape == (0,)
    with pytest.raises(PerceptionError, match=r"keypoints: expected shape \(3, K, 3\)"):
        Detections(d.xyxy, d.confidence, d.class_id, d.class_names, keypoints=np.zeros((2, 21, 3)))
    bad = kp.copy()
    bad[1, 0, 0] = np.nan
    with pytest.raises(PerceptionError, match="finite"):
        Detections(d.xyxy, d.confidence, d.class_id, d.class_names, keypoints=bad)
    with pytest.raises(PerceptionError, match="handedness"):
        Detections(d.xyxy, d.confidence, d.class_id, d.class_names, handedness=["left"])


# ---------------------------------------------------------------------------------------------- mediapipe


def test_mediapipe_settings_are_checked() -> None:
    pytest.importorskip("mediapipe")
    with pytest.raises(ConfigError, match=r"mediapipe\.model"):
        create_detector("mediapipe", model="huge")
    with pytest.raises(ConfigError, match=r"mediapipe\.mode"):
        create_detector("mediapipe", mode="stream")
    with pytest.raises(ConfigError, match="bad option 'treshold'"):
        create_detector("mediapipe", treshold=0.3)


def test_real_hand_found_with_landmarks(real_hands: tuple[Path, dict[str, Any]], hands_image_mode: Any) -> None:
    root, gt = real_hands
    assert gt["thumb_up.jpg"]["hands"] == 1
    img = _read(root / "thumb_up.jpg")
    d = hands_image_mode.detect(Frame(img))
    assert len(d) == 1
    assert d.names == ["hand"]
    assert d.keypoints is not None and d.keypoints.shape == (1, 21, 3) and d.keypoints.dtype == np.float32
    assert np.isfinite(d.keypoints).all() and d.has_keypoints.all()
    x1, y1, x2, y2 = d.xyxy[0].tolist()
    pts = d.keypoints[0, :, :2]
    assert (pts[:, 0] >= x1).all() and (pts[:, 0] <= x2).all() and (pts[:, 1] >= y1).all() and (pts[:, 1] <= y2).all()
    w = img.shape[1]
    assert 0.1 * w < x2 - x1 < 0.9 * w  # a hand-sized box, not the whole photograph
    assert d.handedness is not None and d.handedness[0] in ("left", "right")
    assert 0 < float(d.confidence[0]) <= 1


def test_two_real_hands_found(real_hands: tuple[Path, dict[str, Any]], hands_image_mode: Any) -> None:
    root, gt = real_hands
    assert gt["two_open_hands.jpg"]["hands"] == 2
    d = hands_image_mode.detect(Frame(_read(root / "two_open_hands.jpg")))
    assert len(d) == 2
    assert d.handedness is not None and set(d.handedness.tolist()) <= {"left", "right"}
    assert _iou(d.xyxy[0], d.xyxy[1]) < 0.1  # two hands side by side, not one found twice


def test_hand_free_images_give_no_hand(real_hands: tuple[Path, dict[str, Any]], hands_image_mode: Any) -> None:
    root, gt = real_hands
    free = sorted(name for name, g in gt.items() if g["hands"] == 0)
    assert len(free) >= 2
    for name in free:
        d = hands_image_mode.detect(Frame(_read(root / name)))
        assert len(d) == 0, name
        assert d.keypoints is not None and d.keypoints.shape == (0, 21, 3)


def test_auto_mode_tracks_a_stream_and_restarts_on_a_new_sequence(real_hands: tuple[Path, dict[str, Any]]) -> None:
    pytest.importorskip("mediapipe")
    root, _ = real_hands
    img = _read(root / "two_open_hands.jpg")
    det = create_detector("mediapipe", tiles=0)
    counts = []
    for k in range(6):
        meta = {"sequence_start": True} if k == 3 else {}
        counts.append(len(det.detect(Frame(img, timestamp_ns=k * 10**7, index=k, meta=meta))))
    assert det.frames_image == 2 and det.frames_video == 4  # frames 0 and 3 start a stream
    assert counts == [2] * 6
    det.detect(Frame(img, timestamp_ns=0, index=0))  # a lone image (the index does not continue)
    assert det.frames_image == 3
    assert not det.continues_stream(Frame(img[:100], timestamp_ns=10**9, index=1))  # another size


# ---------------------------------------------------------------------------------------------- composite


class _Fixed:
    """A detector giving fixed detections (for merging tests)."""

    def __init__(self, *, names: tuple[str, ...] = ("cup",), boxes: Any = (), ids: Any = (), scores: Any = ()) -> None:
        self._names = tuple(names)
        self.boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
        self.ids = np.asarray(ids, np.int64)
        self.scores = np.asarray(scores, np.float32) if len(scores) else np.ones(len(self.ids), np.float32)

    @property
    def class_names(self) -> tuple[str, ...]:
        return self._names

    def detect(self, frame: Frame) -> Detections:
        return Detections(self.boxes, self.scores, self.ids, self._names)


class _FixedHands(_Fixed):
    def detect(self, frame: Frame) -> Detections:
        n = len(self.ids)
        kp = np.ones((n, 21, 3), np.float32)
        kp[:, :, :2] = self.boxes[:, None, :2] + 1
        return Detections(self.boxes, self.scores, self.ids, self._names, keypoints=kp, handedness=["left"] * n)


register_detector("test-objects")(_Fixed)
register_detector("test-hands")(_FixedHands)

FRAME = Frame(np.zeros((240, 320, 3), np.uint8))


def test_composite_merges_classes_and_columns() -> None:
    det = create_detector(
        "test-objects+test-hands",
        **{
            "test-objects": {"names": ["person", "cup"], "boxes": [[0, 0, 50, 50], [100, 100, 120, 130]], "ids": [0, 1]}
        },
        **{"test-hands.names": ["hand"], "test-hands.boxes": [[90, 90, 110, 110]], "test-hands.ids": [0]},
    )
    assert isinstance(det, CompositeDetector)
    assert det.class_names == ("person", "cup", "hand")
    d = det.detect(FRAME)
    assert d.names == ["person", "cup", "hand"]
    assert d.keypoints is not None and d.keypoints.shape == (3, 21, 3)
    assert d.has_keypoints.tolist() == [False, False, True]
    assert d.handedness is not None and d.handedness.tolist() == ["", "", "left"]


def test_composite_parts_in_parallel_give_the_same_detections() -> None:
    objects = _Fixed(names=("cup", "person"), boxes=[[100, 100, 120, 130], [0, 0, 200, 200]], ids=[0, 1])
    hands = _FixedHands(names=("hand",), boxes=[[90, 90, 110, 110]], ids=[0])
    both = [CompositeDetector([objects, hands], parallel=p) for p in (True, False)]
    a, b = (c.detect(FRAME) for c in both)
    assert a.names == b.names == ["cup", "person", "hand"]
    assert np.array_equal(a.xyxy, b.xyxy) and a.keypoints is not None and b.keypoints is not None
    assert np.array_equal(a.keypoints, b.keypoints)
    for c in both:
        c.close()


def test_composite_does_not_duplicate_a_hand_class() -> None:
    objects = _Fixed(
        names=("hand", "cup"), boxes=[[10, 10, 40, 40], [200, 10, 230, 40], [100, 100, 150, 150]], ids=[0, 0, 1]
    )
    hands = _FixedHands(names=("hand",), boxes=[[12, 11, 41, 42]], ids=[0])
    d = CompositeDetector([objects, hands], ["objects", "hands"]).detect(FRAME)
    assert d.class_names == ("hand", "cup")
    # the object model's hand at (10, 10) is the hand detector's: one box (with keypoints); its other hand stays
    assert sorted(map(tuple, d.xyxy[np.array(d.names) == "hand"].tolist())) == [(12, 11, 41, 42), (200, 10, 230, 40)]
    assert d.has_keypoints.sum() == 1


def test_composite_drops_hand_parts_seen_as_objects() -> None:
    objects = _Fixed(names=("remote", "cup"), boxes=[[20, 20, 40, 40], [45, 10, 90, 60]], ids=[0, 1])
    hands = _FixedHands(names=("hand",), boxes=[[10, 10, 50, 50]], ids=[0])
    d = CompositeDetector([objects, hands]).detect(FRAME)
    assert d.names == ["cup", "hand"]  # the remote inside the hand is the hand's fingers; the cup only touches it
    d = CompositeDetector([objects, hands], inside_hand=1.0).detect(FRAME)
    assert d.names == ["remote", "cup", "hand"]


def test_composite_settings_scheme_and_errors() -> None:
    per, own = split_settings(
        ["darknet", "mediapipe"], {"darknet": {"input_size": 416}, "darknet.input_size": 320, "overlap": 0.4}
    )
    assert per == {"darknet": {"input_size": 320}, "mediapipe": {}} and own == {"overlap": 0.4}
    with pytest.raises(ConfigError, match=r"unknown setting 'input_size'.*PART.KEY"):
        create_detector("test-objects+test-hands", input_size=320)
    with pytest.raises(ConfigError, match=r"PART\.KEY"):
        create_detector("test-objects+test-hands", **{"yolo.input_size": 320})
    with pytest.raises(ConfigError, match="once"):
        create_detector("test-objects+test-objects")
    with pytest.raises(ConfigError, match=r"detector 'test-objects': bad option 'colour'"):
        create_detector("test-objects+test-hands", **{"test-objects.colour": 1})
    with pytest.raises(ConfigError, match="detector 'nothing': unknown kind"):
        create_detector("test-objects+nothing")


def test_cli_detector_settings_reach_a_composite(tmp_path: Path) -> None:
    from parc.cli import main
    from parc.config import load_config

    out = tmp_path / "cfg.yaml"
    rc = main(
        [
            "run",
            "--source",
            "video.mp4",
            "--library",
            "teadomain",
            "--detector",
            "test-objects+test-hands",
            "--detector-setting",
            "test-objects.names=[cup]",
            "--detector-setting",
            "test-hands.names=[hand]",
            "--save-config",
            str(out),
        ]
    )
    assert rc == 0
    cfg = load_config(out)
    assert cfg.detector.name == "test-objects+test-hands"
    det = create_detector(cfg.detector.name, **cfg.detector.settings)
    assert det.class_names == ("cup", "hand")


@pytest.mark.slow
def test_darknet_plus_mediapipe_on_a_real_photograph(real_hands: tuple[Path, dict[str, Any]]) -> None:
    pytest.importorskip("mediapipe")
    root, gt = real_hands
    assert gt["man_beer_bottle.jpg"]["held"] == ["bottle"]
    det = create_detector(
        "darknet+mediapipe",
        darknet={"model": "yolo-fastest-1.1-xl"},
        **{"darknet.input_size": 320, "mediapipe.mode": "image"},
    )
    assert len(det.class_names) == 81 and det.class_names[-1] == "hand"
    d = det.detect(Frame(_read(root / "man_beer_bottle.jpg")))
    names = d.names
    assert names.count("hand") == 1 and "bottle" in names
    hand = d.xyxy[names.index("hand")]
    bottle = d.xyxy[names.index("bottle")]
    gap_x = max(0.0, float(max(bottle[0] - hand[2], hand[0] - bottle[2])))
    gap_y = max(0.0, float(max(bottle[1] - hand[3], hand[1] - bottle[3])))
    assert gap_x == 0.0 and gap_y == 0.0  # the hand holding the bottle touches it


def test_litert_backend_gives_mediapipes_boxes(real_hands: tuple[Path, dict[str, Any]]) -> None:
    pytest.importorskip("mediapipe")
    pytest.importorskip("ai_edge_litert")
    root, _ = real_hands
    img = _read(root / "two_open_hands.jpg")
    a = create_detector("mediapipe", mode="image", tiles=0).detect(Frame(img))
    lt = create_detector("mediapipe", mode="image", tiles=0, backend="litert", threads=1)
    b = lt.detect(Frame(img))
    assert len(a) == len(b) == 2
    for box in a.xyxy:
        assert max(_iou(box, other) for other in b.xyxy) > 0.85
    assert b.handedness is not None and set(b.handedness.tolist()) <= {"left", "right"}
    assert ((b.confidence >= 0.5) & (b.confidence <= 1)).all()  # the hand-presence score
    # video mode follows the hands from frame to frame
    video = create_detector("mediapipe", tiles=0, backend="litert", threads=1)
    counts = [len(video.detect(Frame(img, timestamp_ns=k, index=k))) for k in range(4)]
    assert counts == [2, 2, 2, 2] and video.frames_image == 1 and video.frames_video == 3
    with pytest.raises(ConfigError, match="backend: litert"):
        create_detector("mediapipe", threads=2)


def test_litert_palm_every_keeps_tracked_hands(real_hands: tuple[Path, dict[str, Any]]) -> None:
    pytest.importorskip("ai_edge_litert")
    root, _ = real_hands
    img = _read(root / "two_open_hands.jpg")
    det = create_detector("mediapipe", tiles=0, backend="litert", palm_every=4, threads=1)
    counts = [len(det.detect(Frame(img, timestamp_ns=k, index=k))) for k in range(6)]
    assert counts == [2] * 6 and det.frames_video == 5
    with pytest.raises(ConfigError, match="palm_every"):
        create_detector("mediapipe", backend="litert", palm_every=0)
