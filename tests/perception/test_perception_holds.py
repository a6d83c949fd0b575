"""Hold recognition from all the evidence (issue 17): tracks, class votes over the segment, motion agreement,
the "no known object" outcome and Eq. 2's prior — on synthetic detections (fast)."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from parc.errors import ConfigError
from parc.frames import Frame
from parc.perception.activity import ActivityRecognizer
from parc.perception.fusion import UNKNOWN_OBJECT, Fusion
from parc.perception.holds import HoldEvidence
from parc.perception.mapping import ActionMapping
from parc.perception.tracking import BoxTracker
from parc.perception.types import Detections, Observation

NAMES = ("hand", "cup", "bottle", "bowl", "diningtable", "hot dog", "knife")
IMG = np.zeros((8, 8, 3), np.uint8)
FPS = 30


def _mapping() -> ActionMapping:
    return ActionMapping(
        hands=("hand",), actions={c: f"Hold({c})" for c in ("cup", "bottle", "bowl", "hot dog", "knife")}, default=None
    )


Row = tuple[str, Sequence[float], float]  # (class, xyxy, confidence)


def _run(
    rows_at: Callable[[int], list[Row]], n: int, *, holds: object = None, predictions: dict[str, float] | None = None
) -> tuple[list[Observation], list[Observation]]:
    rec = ActivityRecognizer(_mapping(), depth=False, holds=holds)  # type: ignore[arg-type]
    if predictions:
        rec.set_predictions(predictions)
    out = []
    for t in range(n):
        rows = rows_at(t)
        dets = Detections(
            np.array([r[1] for r in rows], np.float32).reshape(-1, 4),
            [r[2] for r in rows],
            [NAMES.index(r[0]) for r in rows],
            NAMES,
        )
        up = rec.update(Frame(IMG, timestamp_ns=t * 10**9 // FPS, index=t), dets)
        if up.observation is not None:
            out.append(up.observation)
    last = rec.flush()
    if last is not None:
        out.append(last)
    return out, rec.segmenter.rejected


def _hand_on(x: float, y: float = 100.0) -> list[float]:
    return [x, y, x + 60, y + 60]


# -- tracking ------------------------------------------------------------------------------------------------


def test_a_box_keeps_its_identity_across_frames_labels_and_a_few_misses() -> None:
    tr = BoxTracker(max_missed=3)
    ids = []
    for t in range(20):
        x = 10.0 + 4 * t  # moved by the hand, 4 px a frame
        if t in (8, 9):  # hidden by the fingers for two frames
            tr.update(np.zeros((0, 4)), [], [])
            continue
        label = "bottle" if t % 3 == 0 else "cup"
        ids.append(int(tr.update([[x, 50, x + 40, 110]], [label], [0.7])[0]))
    assert len(set(ids)) == 1
    track = tr.tracks[ids[0]]
    assert track.frames == 18 and max(track.shares(), key=track.shares().get) == "cup"  # type: ignore[arg-type]
    assert track.displacement(4) == pytest.approx((16.0, 0.0))
    for _ in range(4):
        tr.update(np.zeros((0, 4)), [], [])
    assert ids[0] not in tr.tracks  # dropped after max_missed frames unseen


def test_one_box_under_two_labels_is_one_object_and_a_cup_is_never_the_table() -> None:
    tr = BoxTracker()
    ids = tr.update(
        [[0, 0, 40, 60], [1, 0, 41, 60], [0, 0, 400, 300]], ["bottle", "cup", "diningtable"], [0.6, 0.3, 0.9]
    )
    assert ids[0] == ids[1] != ids[2]
    assert tr.tracks[int(ids[0])].shares() == pytest.approx({"bottle": 2 / 3, "cup": 1 / 3})
    # a cup near the table's centre, off its own previous box: it is not associated with the table
    ids2 = tr.update([[180, 130, 220, 190], [0, 0, 400, 300]], ["cup", "diningtable"], [0.8, 0.9])
    assert ids2[1] == ids[2] and ids2[0] not in (ids[0], ids[2])


def test_tracking_settings_are_checked() -> None:
    with pytest.raises(ConfigError, match=r"tracking\.iou"):
        BoxTracker(iou=0)
    with pytest.raises(ConfigError, match=r"holds\.motion_sigma"):
        HoldEvidence(motion_sigma=-1)
    with pytest.raises(ConfigError, match=r"holds\.unknown"):
        HoldEvidence.from_dict({"unknown": 2})
    with pytest.raises(ConfigError, match="holds"):
        ActivityRecognizer(_mapping(), holds="yes")  # type: ignore[arg-type]


# -- segment-level class vote and track continuity --------------------------------------------------------------


def _flicker(t: int) -> list[Row]:
    """A hand holds one object for frames 5–74 that the detector calls bottle for 20 frames, then mostly cup."""
    if not 5 <= t < 75:
        return [("hand", _hand_on(400), 0.9)]
    label = "bottle" if t < 25 else ("cup" if t % 4 else "bottle")
    return [("hand", _hand_on(100), 0.9), (label, [110, 120, 150, 180], 0.7)]


def test_one_grasp_of_a_relabelled_object_is_one_hold_decided_by_the_whole_segment() -> None:
    per_frame, _ = _run(_flicker, 90, holds=False)
    # per-frame labels: the bottle-labelled third of the grasp is lost (or a second hold), never one whole hold
    assert not (len(per_frame) == 1 and per_frame[0].frame_start <= 6)
    tracked, rejected = _run(_flicker, 90)
    assert [o.symbol for o in tracked] == ["Hold(cup)"] and not rejected  # one track, its votes: cup
    assert tracked[0].frame_start <= 6 and tracked[0].frame_end >= 70


def test_a_held_object_missed_for_a_few_frames_stays_held() -> None:
    def rows(t: int) -> list[Row]:
        hand = ("hand", _hand_on(100), 0.9)
        if 5 <= t < 40:
            return [hand] if t % 5 in (1, 2, 3) else [hand, ("cup", [110, 120, 150, 180], 0.8)]  # seen 2 frames in 5
        return [("hand", _hand_on(400), 0.9)]

    per_frame, _ = _run(rows, 55, holds=False)
    tracked, _ = _run(rows, 55)
    assert len(tracked) == 1 and tracked[0].symbol == "Hold(cup)"
    assert tracked[0].frame_end - tracked[0].frame_start >= 30  # the whole grasp
    assert len(per_frame) != 1 or per_frame[0].frame_end - per_frame[0].frame_start < 30


# -- the no-known-object outcome ------------------------------------------------------------------------------


def test_stirring_over_a_bowl_is_no_hold_of_the_bowl() -> None:
    """A hand circles over a bowl that stays put (stirring with a spatula, not a COCO class)."""

    def rows(t: int) -> list[Row]:
        bowl = ("bowl", [80, 80, 280, 200], 0.9)
        if 5 <= t < 65:
            a = 2 * np.pi * t / 20  # a circle every 2/3 s
            return [("hand", _hand_on(150 + 60 * np.cos(a), 110 + 30 * np.sin(a)), 0.9), bowl]
        return [("hand", _hand_on(400), 0.9), bowl]

    per_frame, _ = _run(rows, 80, holds=False)
    assert [o.symbol for o in per_frame] == ["Hold(bowl)"]  # the report
    tracked, rejected = _run(rows, 80)
    assert tracked == [] and [o.symbol for o in rejected] == [UNKNOWN_OBJECT]
    moved, _ = _run(rows, 80, holds={"unknown": 0.0})  # the outcome off: the motion still says "not held"
    assert all(o.symbol == "Hold(bowl)" for o in moved)


def test_carrying_an_object_is_a_hold_the_hand_and_the_object_move_together() -> None:
    def rows(t: int) -> list[Row]:
        x = 100 + 8 * max(0, min(t, 60) - 5)
        return (
            [("hand", _hand_on(x), 0.9), ("cup", [x + 10, 120, x + 50, 180], 0.8)]
            if 5 <= t < 60
            else [("hand", _hand_on(900), 0.9)]
        )

    tracked, rejected = _run(rows, 75)
    assert [o.symbol for o in tracked] == ["Hold(cup)"] and not rejected


def test_an_object_the_detector_does_not_know_is_no_known_hold() -> None:
    """A gooseneck kettle (not COCO) under the hand: low-confidence labels that change every 0.4 s."""
    labels = ("knife", "hot dog", "bottle")

    def rows(t: int) -> list[Row]:
        if 5 <= t < 65:
            return [("hand", _hand_on(100), 0.9), (labels[(t // 12) % 3], [110, 120, 150, 180], 0.3)]
        return [("hand", _hand_on(400), 0.9)]

    per_frame, _ = _run(rows, 80, holds=False)
    assert per_frame and UNKNOWN_OBJECT not in [o.symbol for o in per_frame]  # invented holds
    tracked, rejected = _run(rows, 80)
    assert tracked == [] and [o.symbol for o in rejected] == [UNKNOWN_OBJECT]


def test_another_hands_unknown_object_leaves_a_known_hold_standing() -> None:
    """One hand holds a mug still; the other pours from a kettle the detector does not know, over the mug."""

    def rows(t: int) -> list[Row]:
        x = 200 + 20 * np.sin(t / 3)
        return [
            ("hand", _hand_on(100), 0.9),
            ("cup", [110, 120, 170, 190], 0.85),
            ("hand", _hand_on(x, 60), 0.9),
            ("knife" if t % 2 else "hot dog", [x - 40, 40, x + 40, 150], 0.3),
        ]

    tracked, _ = _run(rows, 90)
    assert [o.symbol for o in tracked] == ["Hold(cup)"]


# -- Eq. 2: the recognizer's predictions as a prior over the segment's class votes -------------------------------


def _ambiguous(t: int) -> list[Row]:
    """One grasp of an object the detector calls bottle and cup about equally (a bit more often bottle)."""
    if 5 <= t < 45:
        label = "bottle" if t % 9 in (0, 2, 4, 6, 8) else "cup"
        return [("hand", _hand_on(100), 0.9), (label, [110, 120, 150, 180], 0.7)]
    return [("hand", _hand_on(400), 0.9)]


def test_predictions_settle_a_near_tie_of_one_tracks_class_votes() -> None:
    alone, _ = _run(_ambiguous, 60)
    assert [o.symbol for o in alone] == ["Hold(bottle)"]
    expected, _ = _run(_ambiguous, 60, predictions={"Hold(cup)": 0.7, "Hold(bottle)": 0.05})
    assert [o.symbol for o in expected] == ["Hold(cup)"]

    # against strong evidence the prior cannot win (a wrong prediction must not confirm itself)
    def clear(t: int) -> list[Row]:
        if 5 <= t < 45:
            return [("hand", _hand_on(100), 0.9), ("bottle" if t % 10 == 0 else "cup", [110, 120, 150, 180], 0.7)]
        return [("hand", _hand_on(400), 0.9)]

    strong, _ = _run(clear, 60, predictions={"Hold(bottle)": 0.9})
    assert [o.symbol for o in strong] == ["Hold(cup)"]


def test_the_unknown_outcome_is_no_symbol_of_the_plan() -> None:
    post = Fusion(0.2).posterior({UNKNOWN_OBJECT: 1.0, "Hold(cup)": 0.9}, {"Hold(cup)": 0.5})
    assert max(post, key=post.get) == "Hold(cup)"  # type: ignore[arg-type]
    post = Fusion(0.2).posterior({UNKNOWN_OBJECT: 2.0, "Hold(cup)": 0.9}, {"Hold(cup)": 0.5})
    assert max(post, key=post.get) == UNKNOWN_OBJECT  # type: ignore[arg-type]


def test_hold_evidence_settings_round_trip() -> None:
    h = HoldEvidence.from_dict({"motion_window": 6, "unknown": 0.5})
    assert HoldEvidence.from_dict(json.loads(json.dumps(h.to_dict()))) == h


def test_the_pipeline_configuration_carries_the_hold_settings() -> None:
    from parc.config import dump_config, loads_config

    cfg = loads_config("holds: {tracking: false}\n")
    assert cfg.holds == {"tracking": False} and loads_config(dump_config(cfg)) == cfg
    rec = ActivityRecognizer(_mapping(), holds=cfg.holds)
    assert rec.tracker is None and not rec.holds.tracking
    assert ActivityRecognizer(_mapping()).tracker is not None  # tracks are the default
    with pytest.raises(ConfigError, match="trackin"):
        ActivityRecognizer(_mapping(), holds={"trackin": False})
