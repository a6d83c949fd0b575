"""The simulator: its ground truth agrees with its images, it is seeded, and it follows the plan."""

from __future__ import annotations

import numpy as np
import pytest

from parc.frames import Frame
from parc.sim import HAND_CLASS, SimConfig, SimSource
from parc.sources.base import Source

pytest.importorskip("cv2")

PLANS = [["Hold(mug)", "Hold(kettle)", "Hold(teabag)"], ["Hold(milk)", "Hold(mug)"]]


def _frames(src: SimSource, seq: int = 0) -> list[Frame]:
    return list(src.frames(src.sequences[seq]))


@pytest.fixture(scope="module")
def static_src() -> SimSource:
    return SimSource(plans=PLANS, goals=["Tea", "Milk"], seed=3, distractors=2)


@pytest.fixture(scope="module")
def static_frames(static_src: SimSource) -> list[Frame]:
    return _frames(static_src)


def test_is_a_source_with_length(static_src: SimSource) -> None:
    assert isinstance(static_src, Source)
    assert static_src.length == sum(s.n_frames for s in static_src.sequences)
    assert static_src.skipped == []
    with static_src as s:
        first = next(iter(s))
    assert first.meta["sequence_start"] and first.meta["sequence"] == 0
    assert first.color.shape == (480, 640, 3) and first.depth is not None and first.depth.dtype == np.uint16
    assert first.depth_scale == 0.001 and first.intrinsics is not None


def _colour_mask(frame: Frame, bgr: tuple[int, int, int], tol: int = 40) -> np.ndarray:
    diff = np.abs(frame.color.astype(np.int16) - np.array(bgr, np.int16)).max(axis=2)
    return diff <= tol


def test_boxes_are_where_the_objects_are_drawn(static_src: SimSource, static_frames: list[Frame]) -> None:
    frame = static_frames[0]  # no hand yet: nothing occluded by it
    gt = frame.ground_truth
    checked = 0
    for obj in static_src.objects:
        if gt["visible"].get(obj.name, 0.0) < 0.95:
            continue
        x1, y1, x2, y2 = gt["boxes"][obj.name]
        mask = _colour_mask(frame, obj.bgr, tol=70)
        ys, xs = np.nonzero(mask)
        assert xs.size > 100, obj.name
        # the drawn pixels of this colour lie in the box (within rounding) and fill most of it
        assert xs.min() >= x1 - 2 and xs.max() <= x2 + 2 and ys.min() >= y1 - 2 and ys.max() <= y2 + 2, obj.name
        assert abs(xs.min() - x1) <= 3 and abs(xs.max() + 1 - x2) <= 3, obj.name
        assert abs(ys.min() - y1) <= 3 and abs(ys.max() + 1 - y2) <= 3, obj.name
        inside = mask[round(y1) : round(y2), round(x1) : round(x2)].mean()
        assert inside > 0.6, obj.name
        checked += 1
    assert checked >= 2


def test_depth_inside_box_is_the_objects_depth(static_src: SimSource, static_frames: list[Frame]) -> None:
    frame = static_frames[0]
    gt = frame.ground_truth
    depth = frame.depth_m()
    assert depth is not None
    for obj in static_src.objects:
        if gt["visible"].get(obj.name, 0.0) < 0.95:
            continue
        mask = _colour_mask(frame, obj.bgr, tol=70) & np.isfinite(depth)
        z = float(np.median(depth[mask]))
        want = gt["depths"][obj.name]
        sigma = 0.0025 * want * want
        assert abs(z - want) <= 3 * sigma + 0.002, (obj.name, z, want)
        # and it differs from the table behind it
        x1, _, x2, y2 = (round(v) for v in gt["boxes"][obj.name])
        assert np.nanmedian(depth[y2 + 3 : y2 + 8, x1:x2]) > want + 0.01


def test_hand_reaches_lifts_and_puts_back_in_plan_order(static_src: SimSource, static_frames: list[Frame]) -> None:
    seq = static_src.sequences[0]
    gts = [f.ground_truth for f in static_frames]
    held = [g["held"] for g in gts]
    order: list[str] = []
    for h in held:
        if h is not None and (not order or order[-1] != h):
            order.append(h)
    assert order == ["mug", "kettle", "teabag"]
    assert [e.kind for e in seq.episodes] == ["grasp"] * 3
    for e in seq.episodes:
        lifted = gts[(e.contact + e.release) // 2]
        rest = gts[0]["boxes"][e.obj]
        assert lifted["held"] == e.obj and lifted["action"] == e.action and lifted["performed"] == e.action
        assert lifted["boxes"][e.obj][3] < rest[3] - 5  # lifted: higher in the image
        assert HAND_CLASS in lifted["boxes"]
        hb, ob = lifted["boxes"][HAND_CLASS], lifted["boxes"][e.obj]
        assert hb[0] < ob[2] + 5 and ob[0] < hb[2] + 5  # the hand touches the object
        assert abs(lifted["depths"][HAND_CLASS] - lifted["depths"][e.obj]) < 0.08
    assert gts[-1]["held"] is None and HAND_CLASS not in gts[-1]["boxes"]
    assert all(g["goal"] == "Tea" for g in gts)


def test_seeded_and_reproducible() -> None:
    from itertools import islice

    def frame30(src: SimSource) -> Frame:
        return list(islice(iter(src), 31))[30]

    a = SimSource(plans=PLANS[:1], seed=5)
    b = SimSource(plans=PLANS[:1], seed=5)
    c = SimSource(plans=PLANS[:1], seed=6)
    fa, fb, fc = (frame30(s) for s in (a, b, c))
    assert np.array_equal(fa.color, fb.color) and np.array_equal(fa.depth, fb.depth)  # type: ignore[arg-type]
    assert not np.array_equal(fa.color, fc.color)
    # iterating twice gives the same frames
    again = frame30(a)
    assert np.array_equal(fa.color, again.color)


@pytest.mark.slow
def test_egomotion_moves_the_boxes_and_blurs() -> None:
    src = SimSource(plans=[["Hold(mug)", "Hold(kettle)"]], seed=1, egomotion=1.0, depth_noise=False)
    assert src.sequences[0].egomotion
    frames = list(src)
    offs = np.array([f.ground_truth["camera_offset"] for f in frames])
    assert np.abs(offs).max() > 10
    k = int(np.argmax(np.abs(offs[:, 0])))
    still = list(SimSource(plans=[["Hold(mug)", "Hold(kettle)"]], seed=1, egomotion=0.0, depth_noise=False))
    assert len(still) == len(frames)  # same script, same layout: only the camera moves
    moved, fixed = frames[k].ground_truth["boxes"], still[k].ground_truth["boxes"]
    n = 0
    for name, b in fixed.items():
        m = moved.get(name)
        if m is None or min(b[0], m[0]) <= 0 or max(b[2], m[2]) >= 640:
            continue  # clipped at the border
        assert abs((m[0] - b[0]) - offs[k, 0]) < 1.0 and abs((m[1] - b[1]) - offs[k, 1]) < 1.0, name
        n += 1
    assert n >= 1

    # motion blur: the moving frame has fewer sharp edges than the static one
    def sharpness(img: np.ndarray) -> float:
        g = img.astype(np.float32).mean(axis=2)
        return float(np.abs(np.diff(g, axis=1)).mean())

    assert sharpness(frames[k].color) < sharpness(still[k].color)


def test_egomotion_share_is_spread_over_sequences() -> None:
    src = SimSource(plans=[["Hold(mug)"]] * 4, seed=0, egomotion=0.5)
    assert [s.egomotion for s in src.sequences] == [False, True, False, True]
    assert [s.subject.name for s in src.sequences] == ["subject-1", "subject-2", "subject-3", "subject-4"]


def test_noise_kinds_become_episodes() -> None:
    from parc.synth.scenarios import Scenario, ScenarioStep

    scen = Scenario(
        library="toy",
        goal="G",
        actions=("Hold(mug)", "Hold(kettle)", "Hold(milk)"),
        observed=("Hold(teabag)", "Hold(milk)", "Hold(milk)"),
        steps=(
            ScenarioStep("Hold(mug)", "mislabeled", "Hold(teabag)"),
            ScenarioStep("Hold(kettle)", "missing", None),
            ScenarioStep(None, "extraneous", "Hold(milk)"),
            ScenarioStep("Hold(milk)", "correct", "Hold(milk)"),
        ),
    )
    src = SimSource(scenarios=[scen], seed=2)
    eps = src.sequences[0].episodes
    assert eps[0].kind == "wrong_grasp" and eps[0].obj == "teabag" and eps[0].action == "Hold(mug)"
    assert eps[1].kind.startswith("missed") and not eps[1].observable
    assert eps[2].kind == "extra_grasp" and eps[2].action is None and eps[2].obj == "milk"
    assert eps[3].kind == "grasp"
    assert src.sequences[0].plan == scen.actions


def test_marker_detector_finds_the_objects(static_src: SimSource, static_frames: list[Frame]) -> None:
    from parc.perception.detectors.base import create_detector

    det = create_detector("marker", **static_src.detector_settings())
    names = set(det.class_names)
    assert {o.name for o in static_src.objects} | {HAND_CLASS} <= names
    seq = static_src.sequences[0]
    e = seq.episodes[0]
    frame = static_frames[(e.contact + e.release) // 2]
    gt = frame.ground_truth
    d = det.detect(frame)
    found = dict(zip(d.names, d.xyxy.tolist(), strict=True))
    assert HAND_CLASS in found and e.obj in found
    for name in (HAND_CLASS, e.obj):
        a, b = np.array(found[name]), np.array(gt["boxes"][name])
        inter = np.clip(np.minimum(a[2:], b[2:]) - np.maximum(a[:2], b[:2]), 0, None).prod()
        union = np.prod(a[2:] - a[:2]) + np.prod(b[2:] - b[:2]) - inter
        assert inter / union > 0.5, (name, a, b)


def test_config_rejects_bad_settings() -> None:
    from parc.errors import ConfigError

    with pytest.raises(ConfigError, match="egomotion"):
        SimConfig(egomotion=2.0)
    with pytest.raises(ConfigError, match="unknown simulator setting"):
        SimConfig.from_dict({"colour": 1})
    with pytest.raises(ConfigError, match="plan library"):
        SimSource()
