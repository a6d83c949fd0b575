"""Affordances (Eq. 1), segmentation with hysteresis, fusion (Eq. 2) and the ActivityRecognizer's degraded modes."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from parc.errors import ConfigError, PerceptionError
from parc.events import Affordance
from parc.frames import Frame
from parc.perception.activity import (
    ActivityRecognizer,
    ActivitySegmenter,
    ActivityUpdate,
    Fusion,
    SegmenterConfig,
)
from parc.perception.affordance import AffordanceModel
from parc.perception.depth import DepthFeatures, DepthResult, measure_depth
from parc.perception.mapping import ActionMapping
from parc.perception.types import Detections, Observation, PredictedActions
from parc.recognition.belief import GoalBelief

NAMES = ("hand", "mug", "kettle")
MUG = [200.0, 200.0, 240.0, 250.0]
KETTLE = [400.0, 200.0, 460.0, 260.0]
FAR = [20.0, 400.0, 60.0, 440.0]  # hand resting far from everything
FPS_NS = 33_333_333
IMG = np.zeros((480, 640, 3), np.uint8)


def _near(box: Sequence[float], dx: float = 0.0) -> list[float]:
    """A hand box overlapping the given object box."""
    return [box[0] - 20 + dx, box[1] + 10, box[0] + 20 + dx, box[1] + 50]


def _dets(hands: Sequence[Sequence[float]], depth: Sequence[float] | None = None) -> Detections:
    boxes = [*hands, MUG, KETTLE]
    cid = [0] * len(hands) + [1, 2]
    return Detections(boxes, [0.9] * len(boxes), cid, NAMES, depth)


def _run(
    rec: ActivityRecognizer, seq: Callable[[int], Detections], n: int, *, depth: bool = False
) -> list[ActivityUpdate]:
    out = []
    for t in range(n):
        dm = np.full((480, 640), 1.0, np.float32) if depth else None
        out.append(rec.update(Frame(IMG, dm, timestamp_ns=t * FPS_NS, index=t), seq(t)))
    return out


def _obs(ups: Sequence[ActivityUpdate], rec: ActivityRecognizer | None = None) -> list[Observation]:
    obs = [u.observation for u in ups if u.observation is not None]
    if rec is not None:
        last = rec.flush()
        if last is not None:
            obs.append(last)
    return obs


# ---------------------------------------------------------------------------------------------- Eq. 1


def test_affordance_kernels() -> None:
    model = AffordanceModel(sigma_2d=0.5, sigma_depth_m=0.1, grasp_overlap=0)  # the contact model
    hand = Detections([[0, 0, 40, 40]], [1], [0], NAMES, depth=[1.0])
    # gaps of 0, σ·s (= 20 px) and 2σ·s to the right of the hand; depths 1.0, 1.1, NaN
    objs = Detections(
        [[30, 0, 60, 40], [60, 0, 90, 40], [80, 0, 99, 40]], [1, 1, 1], [1, 1, 1], NAMES, [1.0, 1.1, np.nan]
    )
    p = model.pairs(hand, objs)[0]
    assert p[0] == pytest.approx(1.0)
    assert p[1] == pytest.approx(math.exp(-0.5) * math.exp(-0.5))
    assert p[2] == pytest.approx(math.exp(-2.0))  # unknown depth: colour-only (factor 1)
    assert AffordanceModel(unknown_depth=0.5).pairs(hand, objs[[2]])[0, 0] < p[2]
    assert model.pairs(hand[[]], objs).shape == (0, 3)
    with pytest.raises(ConfigError, match="sigma_2d"):
        AffordanceModel(sigma_2d=0)
    with pytest.raises(ConfigError, match=r"affordance: bad option 'sigma' \(expected sigma_2d"):
        AffordanceModel.from_dict({"sigma": 1})


def test_grasp_model_needs_overlap_and_ignores_scale() -> None:
    model = AffordanceModel()  # grasp_overlap 0.1: half the evidence when a tenth of the smaller box is shared
    hand = Detections([[0, 0, 40, 40]], [1], [0], NAMES)
    # a mug half covered by the hand, one touching its edge, one sharing a 2 px sliver, one 10 px away
    objs = Detections([[20, 0, 60, 40], [40, 0, 80, 40], [38, 0, 78, 40], [50, 0, 90, 40]], [1] * 4, [1] * 4, NAMES)
    p = model.pairs(hand, objs)[0]
    assert p[0] == pytest.approx(0.25 / (0.25 + 0.01))
    assert p[1] == 0 and p[3] == 0 and p[2] == pytest.approx(0.0025 / (0.0025 + 0.01))  # a sliver: 0.2 < enter
    for k in (0.25, 3.0):  # the same scene at another resolution or distance: the same evidence
        scaled = model.pairs(
            Detections(hand.xyxy * k, [1], [0], NAMES), Detections(objs.xyxy * k, [1] * 4, [1] * 4, NAMES)
        )[0]
        assert scaled == pytest.approx(p)
    small = Detections([[10, 10, 20, 20]], [1], [1], NAMES)  # a small object inside the hand: fully covered
    assert model.pairs(hand, small)[0, 0] == pytest.approx(1 / 1.01)
    with pytest.raises(ConfigError, match="grasp_overlap"):
        AffordanceModel(grasp_overlap=1.5)


# ---------------------------------------------------------------------------------------------- segmentation


def test_one_grasp_one_observation_with_span() -> None:
    rec = ActivityRecognizer(ActionMapping())
    ups = _run(rec, lambda t: _dets([_near(MUG)] if 10 <= t < 40 else [FAR]), 60)
    obs = _obs(ups)
    assert [o.symbol for o in obs] == ["Hold(mug)"]
    o = obs[0]
    assert (o.frame_start, o.frame_end) == (10, 39)
    assert (o.t_start_ns, o.t_end_ns) == (10 * FPS_NS, 39 * FPS_NS)
    assert 0.9 < o.confidence <= 1.0
    emitted_at = next(i for i, u in enumerate(ups) if u.observation)
    assert 40 <= emitted_at <= 50  # after the release hysteresis
    during = ups[20]
    grasp = 0.25 / (0.25 + 0.01)  # the hand covers half the mug's box
    assert during.affordances[0] == Affordance(0, 1, pytest.approx(grasp), "Hold(mug)")  # type: ignore[arg-type]
    assert during.candidates == {"Hold(mug)": pytest.approx(1.0)}


def test_flicker_and_missed_detections_do_not_split_a_grasp() -> None:
    rng = np.random.default_rng(1)
    drop = rng.random(100) < 0.25  # a quarter of the frames miss the hand
    drop[30:32] = True  # and two in a row

    def seq(t: int) -> Detections:
        if 10 <= t < 60 and not drop[t]:
            return _dets([_near(MUG)])
        return _dets([]) if 10 <= t < 60 else _dets([FAR])

    rec = ActivityRecognizer(ActionMapping())
    assert [o.symbol for o in _obs(_run(rec, seq, 100), rec)] == ["Hold(mug)"]


def test_brief_touches_are_ignored() -> None:
    rec = ActivityRecognizer(ActionMapping())
    touches = {5, 20, 21, 40}
    ups = _run(rec, lambda t: _dets([_near(MUG)] if t in touches else [FAR]), 60)
    assert _obs(ups, rec) == []


def test_consecutive_grasps_and_regrasp() -> None:
    def seq(t: int) -> Detections:
        if 5 <= t < 25:
            return _dets([_near(MUG)])
        if 27 <= t < 50:  # straight from the mug to the kettle
            return _dets([_near(KETTLE)])
        if 60 <= t < 80:  # the mug again
            return _dets([_near(MUG)])
        return _dets([FAR])

    rec = ActivityRecognizer(ActionMapping())
    obs = _obs(_run(rec, seq, 100), rec)
    assert [o.symbol for o in obs] == ["Hold(mug)", "Hold(kettle)", "Hold(mug)"]
    assert obs[0].frame_end < obs[1].frame_start and obs[1].frame_end < obs[2].frame_start


def test_two_hands_holding_does_not_repeat() -> None:
    def seq(t: int) -> Detections:
        hands = [_near(MUG)] if 5 <= t < 70 else [FAR]  # left hand keeps the mug
        if 30 <= t < 50:
            hands.append(_near(KETTLE))  # right hand takes the kettle meanwhile
        return _dets(hands)

    rec = ActivityRecognizer(ActionMapping())
    ups = _run(rec, seq, 90)
    obs = _obs(ups, rec)
    assert [o.symbol for o in obs] == ["Hold(mug)", "Hold(kettle)"]
    assert obs[0].frame_start == 5 and obs[1].frame_start == 30


def test_flush_emits_open_segment_and_onset_mode() -> None:
    rec = ActivityRecognizer(ActionMapping())
    ups = _run(rec, lambda t: _dets([_near(MUG)] if t >= 10 else [FAR]), 30)
    assert _obs(ups) == []
    last = rec.flush()
    assert last is not None and last.symbol == "Hold(mug)" and last.frame_end == 29
    assert rec.flush() is None
    onset = ActivityRecognizer(ActionMapping(), segmenter={"emit": "onset", "min_frames": 3})
    ups = _run(onset, lambda t: _dets([_near(MUG)] if 10 <= t < 40 else [FAR]), 60)
    emitted = [(i, u.observation) for i, u in enumerate(ups) if u.observation]
    assert len(emitted) == 1 and emitted[0][0] < 16 and emitted[0][1] is not None
    assert emitted[0][1].symbol == "Hold(mug)"
    assert onset.flush() is None


def test_segmenter_config_errors() -> None:
    with pytest.raises(ConfigError, match="exit ≤ enter"):
        SegmenterConfig(enter=0.2, exit=0.4)
    with pytest.raises(ConfigError, match=r"segmenter: bad option 'enter_threshold' \(expected "):
        ActivityRecognizer(segmenter={"enter_threshold": 0.5})
    with pytest.raises(ConfigError, match="emit"):
        SegmenterConfig(emit="later")
    with pytest.raises(ConfigError, match="fusion"):
        ActivityRecognizer(fusion="yes")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------- depth in Eq. 1


def test_depth_separates_a_hand_passing_in_front() -> None:
    # the hand overlaps the mug in the image but is 0.5 m closer to the camera
    def frame(t: int) -> tuple[Frame, Detections]:
        depth = np.full((480, 640), 1.5, np.float32)
        hb = [int(v) for v in _near(MUG)]
        if 10 <= t < 40:
            depth[hb[1] : hb[3], hb[0] : hb[2]] = 1.0
            d = _dets([_near(MUG)])
        else:
            d = _dets([FAR])
        return Frame(IMG, depth, timestamp_ns=t * FPS_NS, index=t), d

    rec = ActivityRecognizer(ActionMapping())
    ups = [rec.update(*frame(t)) for t in range(60)]
    assert _obs(ups, rec) == []
    assert ups[20].detections.depth is not None and ups[20].detections.depth[0] == pytest.approx(1.0)
    colour_only = ActivityRecognizer(ActionMapping(), depth=False)
    ups2 = [colour_only.update(*frame(t)) for t in range(60)]
    assert [o.symbol for o in _obs(ups2, colour_only)] == ["Hold(mug)"]
    assert "no_depth" in ups2[0].flags


# ---------------------------------------------------------------------------------------------- fusion (Eq. 2)


def test_fusion_posterior_bounds() -> None:
    f = Fusion(0.2)
    assert f.posterior({"a": 1.0, "b": 1.0}, {"b": 0.6, "a": 0.1})["b"] > 0.5
    strong = f.posterior({"a": 1.3, "b": 1.0}, {"b": 1.0})  # evidence ratio 1.3 > 1/(1-λ) = 1.25
    assert strong["a"] > strong["b"]
    weak = f.posterior({"a": 1.2, "b": 1.0}, {"b": 1.0})  # 1.2 < 1.25: the prediction breaks the near-tie
    assert weak["b"] > weak["a"]
    assert f.posterior({"a": 1.0}, None) == {"a": 1.0}
    assert f.posterior({}, {"a": 1.0}) == {}
    with pytest.raises(ConfigError, match="λ"):
        Fusion(1.0)


def _between(t: int) -> Detections:
    """A hand exactly between the mug and a second mug-sized kettle, on both: equal evidence for both."""
    if 10 <= t < 40:
        gap_left, gap_right = MUG[2], MUG[2] + 60
        return Detections(
            [[gap_left - 10, 200, gap_right + 10, 250], MUG, [gap_right, 200, gap_right + 40, 250]],
            [0.9] * 3,
            [0, 1, 2],
            NAMES,
        )
    return _dets([FAR])


def test_predictions_break_ties_and_fusion_switch() -> None:
    with_fusion = ActivityRecognizer(ActionMapping())
    with_fusion.set_predictions(GoalBelief(("Tea",), (1.0,), (("Hold(kettle)", 0.7), ("Hold(mug)", 0.2))))
    assert with_fusion.predictions == {"Hold(kettle)": 0.7, "Hold(mug)": 0.2}
    assert [o.symbol for o in _obs(_run(with_fusion, _between, 60), with_fusion)] == ["Hold(kettle)"]
    with_fusion.set_predictions([("Hold(mug)", 0.9)])
    assert [o.symbol for o in _obs(_run(with_fusion, _between, 60), with_fusion)] == ["Hold(mug)"]
    ablation = ActivityRecognizer(ActionMapping(), fusion=False)
    ablation.set_predictions({"Hold(kettle)": 1.0})
    obs = _obs(_run(ablation, _between, 60), ablation)
    assert [o.symbol for o in obs] == ["Hold(kettle)"] or [o.symbol for o in obs] == ["Hold(mug)"]
    assert 0.4 < obs[0].confidence <= 0.5  # a share of 0.5 each without fusion, × the peak evidence ≈ 0.96


def test_predictions_never_override_strong_evidence() -> None:
    rec = ActivityRecognizer(ActionMapping())
    rec.set_predictions({"Hold(kettle)": 1.0})  # the plan expects the kettle, the hand grasps the mug

    def seq(t: int) -> Detections:
        if 10 <= t < 40:  # the hand on the mug, the kettle 15 px away: evidence ≈ 0.56 for it against 1.0
            return Detections([_near(MUG, dx=40), MUG, [275, 200, 315, 250]], [0.9] * 3, [0, 1, 2], NAMES)
        return _dets([FAR])

    assert [o.symbol for o in _obs(_run(rec, seq, 60), rec)] == ["Hold(mug)"]


def test_symbols_filter_to_library_terminals() -> None:
    rec = ActivityRecognizer(ActionMapping(), symbols={"Hold(kettle)"})
    ups = _run(rec, lambda t: _dets([_near(MUG)] if 10 <= t < 40 else [FAR]), 60)
    assert _obs(ups, rec) == [] and ups[20].affordances == ()


# ---------------------------------------------------------------------------------------------- degraded modes


def test_degraded_modes_never_raise() -> None:
    rec = ActivityRecognizer(ActionMapping())
    nan_box = Detections([[np.nan, 0, 10, 10], [5, 5, 5, 9], MUG], [0.9, 0.9, 0.9], [0, 0, 1], NAMES)
    up = rec.update(Frame(IMG, timestamp_ns=0, index=0), nan_box)
    assert "bad_boxes" in up.flags and len(up.detections) == 1
    invalid = np.zeros((480, 640), np.uint16)
    up = rec.update(Frame(IMG, invalid, timestamp_ns=1, index=1), _dets([_near(MUG)]))
    assert "depth_invalid" in up.flags and up.affordances  # colour-only on this frame
    assert up.detections.depth is not None and np.isnan(up.detections.depth).all()
    nan_depth = np.full((480, 640), np.nan, np.float32)
    up = rec.update(Frame(IMG, nan_depth, timestamp_ns=2, index=2), _dets([_near(MUG)]))
    assert "depth_invalid" in up.flags
    up = rec.update(Frame(IMG, timestamp_ns=1, index=3), Detections.empty(NAMES))
    assert "time_backwards" in up.flags and up.affordances == ()
    no_names = Detections([[0, 0, 10, 10]], [0.9], [0])
    assert rec.update(Frame(IMG, timestamp_ns=5, index=4), no_names).affordances == ()

    class Broken:
        def __call__(self, *args: object, **kwargs: object) -> None:
            raise RuntimeError("boom")

    rec.depth = Broken()  # type: ignore[assignment]
    up = rec.update(Frame(IMG, np.ones((480, 640), np.float32), timestamp_ns=6, index=5), _dets([_near(MUG)]))
    assert "depth_error" in up.flags and up.affordances


def test_reset_forgets_everything() -> None:
    rec = ActivityRecognizer(ActionMapping())
    rec.set_predictions({"Hold(mug)": 1.0})
    _run(rec, lambda t: _dets([_near(MUG)]), 12)
    assert rec.segmenter.in_segment
    rec.reset()
    assert not rec.segmenter.in_segment and rec.predictions == {} and rec.flush() is None


def test_segmenter_alone_doctest_like() -> None:
    seg = ActivitySegmenter(SegmenterConfig(min_frames=2, release_frames=2))
    out = [seg.step({"a": 0.9} if t in (3, 4, 5, 7, 8) else {}, t, t) for t in range(15)]
    obs = [o for o in out if o]
    assert len(obs) == 1 and (obs[0].frame_start, obs[0].frame_end) == (3, 8)


def test_hand_missing_for_a_few_frames_holds_the_segment() -> None:
    def seq(t: int) -> Detections:
        if 10 <= t < 60:
            return _dets([]) if 30 <= t < 38 else _dets([_near(MUG)])  # the hand vanishes for 8 frames
        return _dets([FAR])

    rec = ActivityRecognizer(ActionMapping())
    assert [o.symbol for o in _obs(_run(rec, seq, 90), rec)] == ["Hold(mug)"]
    impatient = ActivityRecognizer(ActionMapping(), segmenter={"hold_missing": 0, "release_frames": 3})
    assert [o.symbol for o in _obs(_run(impatient, seq, 90), impatient)] == ["Hold(mug)", "Hold(mug)"]


def test_simulated_tabletop_end_to_end() -> None:
    """Marker detector + ActivityRecognizer on the simulator's rendered RGB-D frames (issue 6's source)."""
    sim = pytest.importorskip("parc.sim")
    from parc.perception.detectors import create_detector

    plan = ["Hold(mug)", "Hold(milk)", "Hold(teabag)"]
    src = sim.SimSource(plans=[plan], goals=["Snack"], seed=0)
    det = create_detector("marker", **src.detector_settings())
    rec = ActivityRecognizer(ActionMapping(actions=src.action_map(), default=None), symbols=src.terminals)
    out = []
    for frame in src:
        up = rec.update(frame, det.detect(frame))
        assert not (up.flags & {"depth_error", "bad_boxes"})
        if up.observation is not None:
            out.append(up.observation)
    last = rec.flush()
    if last is not None:
        out.append(last)
    assert [o.symbol for o in out] == plan
    assert all(a.frame_end < b.frame_start for a, b in itertools.pairwise(out))


# ---------------------------------------------------------------------------------------------- one owner per stage


def test_depth_measured_once_and_handed_to_update() -> None:
    calls = []

    class Counting(DepthFeatures):
        def __call__(self, *args: object, **kwargs: object) -> DepthResult:  # type: ignore[override]
            calls.append(1)
            return super().__call__(*args, **kwargs)  # type: ignore[arg-type]

    rec = ActivityRecognizer(ActionMapping(), depth=Counting())
    invalid = np.zeros((480, 640), np.uint16)
    frame = Frame(IMG, invalid, timestamp_ns=0, index=0)
    dets = _dets([_near(MUG)])
    m = rec.measure_depth(frame, dets)
    up = rec.update(frame, dets, depth=m)
    assert len(calls) == 1 and "depth_invalid" in m.flags and "depth_invalid" in up.flags
    assert up.detections is m.detections and up.affordances  # colour-only affordances on this frame
    with pytest.raises(PerceptionError, match="depth measured on these detections"):
        rec.update(frame, _dets([_near(MUG)]), depth=m)
    off = measure_depth(None, frame, dets)
    assert off.result is None and off.flags == {"no_depth"} and off.detections.depth is None


def test_predictions_from_any_object_with_next_actions() -> None:
    class Belief:
        next_actions = (("Hold(kettle)", 0.7), ("Hold(mug)", 0.0))

    rec = ActivityRecognizer(ActionMapping())
    rec.set_predictions(Belief())
    assert rec.predictions == {"Hold(kettle)": 0.7}
    assert isinstance(GoalBelief(("Tea",), (1.0,), ()), PredictedActions)  # a goal belief is one


def test_perception_imports_nothing_above_itself() -> None:
    import ast
    from pathlib import Path

    import parc.perception

    root = Path(parc.perception.__file__).parent
    above = ("parc.recognition", "parc.pipeline", "parc.events", "parc.sinks", "parc.sources", "parc.cli", "parc.bench")
    found = []
    for py in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(py.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            found += [f"{py.relative_to(root)}: {n}" for n in names if n.startswith(above)]
    assert found == []
    assert Affordance is parc.perception.Affordance  # parc.events re-exports perception's type
