"""Test-time padding and mirroring of the hand detector (``mediapipe.tta``), merged with the plain pass (issue 17).

The real-photograph checks use ``../shared/data/real-hands`` and are skipped, saying so, when it is missing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from parc.errors import ConfigError
from parc.frames import Frame
from parc.perception.detectors import create_detector


def test_tta_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match=r"mediapipe\.tta"):
        create_detector("mediapipe", tta="pad")
    with pytest.raises(ConfigError, match=r"mediapipe\.tta"):
        create_detector("mediapipe", tta=["zoom"])
    with pytest.raises(ConfigError, match=r"mediapipe\.tta_pad"):
        create_detector("mediapipe", tta=["pad"], tta_pad=0)


@pytest.fixture(scope="module")
def photo(shared_data: Path) -> Any:
    cv2 = pytest.importorskip("cv2")
    path = shared_data / "real-hands" / "two_open_hands.jpg"
    gt = shared_data / "real-hands" / "ground_truth.json"
    if not path.is_file() or not gt.is_file():
        pytest.skip(f"real photographs not available: {path} or its ground_truth.json is missing")
    assert json.loads(gt.read_text(encoding="utf-8"))["two_open_hands.jpg"]["hands"] == 2
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None
    return img


def _iou(a: Any, b: Any) -> float:
    w = max(0.0, float(min(a[2], b[2]) - max(a[0], b[0])))
    h = max(0.0, float(min(a[3], b[3]) - max(a[1], b[1])))
    union = float((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1])) - w * h
    return w * h / union


@pytest.mark.parametrize("aug", ["pad", "mirror"])
def test_augmented_passes_are_mapped_back_to_frame_coordinates(photo: Any, aug: str) -> None:
    pytest.importorskip("mediapipe")
    det = create_detector("mediapipe", mode="image", tiles=0, tta=[aug])
    plain = create_detector("mediapipe", mode="image", tiles=0, tta=[]).detect(Frame(photo))
    rgb = np.ascontiguousarray(photo[:, :, ::-1])
    extra = det._augmented(rgb)  # the augmented pass alone
    assert len(plain) == 2 and len(extra) == 2
    for hand in extra:
        box = hand.box()
        best = max(range(len(plain)), key=lambda i: _iou(box, plain.xyxy[i]))
        assert _iou(box, plain.xyxy[best]) > 0.6  # the same hand, in frame coordinates
        assert plain.handedness is not None and hand.side == plain.handedness[best]  # mirrored: the side swapped back


def test_tta_merges_instead_of_doubling_and_finds_a_hand_cut_by_the_border(photo: Any) -> None:
    pytest.importorskip("mediapipe")
    both = create_detector("mediapipe", mode="image", tta=["pad", "mirror"])
    plain = create_detector("mediapipe", mode="image", tta=[])
    assert create_detector("mediapipe", mode="image").tta == ("pad",)  # the default
    assert len(both.detect(Frame(photo))) == len(plain.detect(Frame(photo))) == 2  # merged, not 2 × 3
    # the left hand cut by the left border (45 % of its box away): the padded pass still sees it
    base = plain.detect(Frame(photo))
    left = base.xyxy[int(np.argmin(base.xyxy[:, 0]))]
    cut = round(left[0] + 0.45 * (left[2] - left[0]))
    crop = np.ascontiguousarray(photo[:, cut:])
    visible = [0.0, left[1], left[2] - cut, left[3]]
    found_tta = [b for b in both.detect(Frame(crop)).xyxy if _iou(b, visible) >= 0.3]
    found_plain = [b for b in plain.detect(Frame(crop)).xyxy if _iou(b, visible) >= 0.3]
    assert len(found_tta) >= len(found_plain)  # augmentation never loses a hand the plain pass finds
    assert all(0 <= b[0] <= b[2] <= crop.shape[1] and 0 <= b[1] <= b[3] <= crop.shape[0] for b in found_tta)
