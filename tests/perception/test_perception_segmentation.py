"""Segmentation thresholds are durations (seconds on the frames' timestamps), not frame counts."""

from __future__ import annotations

import pytest

from parc.errors import ConfigError
from parc.perception.segmentation import ActivitySegmenter, SegmenterConfig
from parc.perception.types import Observation

# One physical scene, in seconds: the hand holds the mug from 1.0 s to 2.5 s, with a 0.2 s dropout of the
# affordance at 1.6-1.8 s (shorter than release_s = 0.27 s); a 0.2 s blip near the kettle at 3.2-3.4 s
# (shorter than min_duration_s = 0.33 s); then the hand is gone for 0.3 s at 4.0-4.3 s (no hand detected;
# shorter than hold_missing_s) in the middle of a second, long grasp of the kettle (3.8-5.0 s).


def _scene(t: float) -> tuple[dict[str, float], bool]:
    if 1.0 <= t < 2.5 and not 1.6 <= t < 1.8:
        return {"Hold(mug)": 0.9}, True
    if 3.2 <= t < 3.4:
        return {"Hold(kettle)": 0.9}, True
    if 4.0 <= t < 4.3:
        return {}, False  # the hand is not detected
    if 3.8 <= t < 5.0:
        return {"Hold(kettle)": 0.9}, True
    return {}, True


def _run(fps: float, *, timestamps: bool = True, config: SegmenterConfig | None = None) -> list[Observation]:
    seg = ActivitySegmenter(config)
    out: list[Observation] = []
    for k in range(int(6.0 * fps)):
        t = k / fps
        probs, observed = _scene(t)
        o = seg.step(probs, round(t * 1e9) if timestamps else 0, k, observed=observed)
        if o is not None:
            out.append(o)
    last = seg.flush()
    return out + ([last] if last is not None else [])


@pytest.mark.parametrize("fps", [15.0, 30.0, 60.0])
def test_the_same_grasp_gives_the_same_activities_at_any_frame_rate(fps: float) -> None:
    obs = _run(fps)
    assert [o.symbol for o in obs] == ["Hold(mug)", "Hold(kettle)"]
    mug, kettle = obs
    frame = 1e9 / fps
    assert abs(mug.t_start_ns - 1.0e9) <= frame and abs(mug.t_end_ns - 2.5e9) <= 2 * frame
    assert abs(kettle.t_start_ns - 3.8e9) <= frame and abs(kettle.t_end_ns - 5.0e9) <= 2 * frame


def test_frame_counts_would_not_have_been_frame_rate_independent() -> None:
    """The old meaning (10 / 8 / 10 frames) at 60 fps is 0.17 s to start: the 0.2 s kettle blip becomes an
    activity and the 0.2 s dropout splits the mug grasp; the durations in seconds do neither."""
    per_frame = SegmenterConfig(min_frames=10, release_frames=8, merge_frames=5, hold_missing=10, fps=60.0)
    assert len(_run(60.0, config=per_frame)) > 2
    assert len(_run(60.0)) == 2


@pytest.mark.parametrize("fps", [15.0, 60.0])
def test_missing_timestamps_fall_back_to_the_declared_fps(fps: float) -> None:
    timed = _run(fps)
    untimed = _run(fps, timestamps=False, config=SegmenterConfig(fps=fps))
    assert [(o.symbol, o.frame_start, o.frame_end) for o in untimed] == [
        (o.symbol, o.frame_start, o.frame_end) for o in timed
    ]


def test_frame_counter_timestamps_fall_back_to_the_declared_fps() -> None:
    """Timestamps that step by 1 ns (a frame counter) are not a clock: frames last 1 / fps."""
    seg = ActivitySegmenter(SegmenterConfig(min_frames=2, release_frames=2))
    out = [seg.step({"a": 0.9} if t in (3, 4, 5, 7, 8) else {}, t, t) for t in range(15)]
    obs = [o for o in out if o]
    assert [(o.frame_start, o.frame_end) for o in obs] == [(3, 8)]
    assert seg.frame_interval_s == pytest.approx(1 / 30)


def test_frame_interval_is_measured_from_timestamps() -> None:
    seg = ActivitySegmenter()
    for k in range(20):
        seg.step({}, k * 66_666_667, k)
    assert seg.frame_interval_s == pytest.approx(1 / 15, rel=1e-6)


def test_legacy_frame_keys_are_frames_at_fps() -> None:
    assert SegmenterConfig().min_duration_s == pytest.approx(10 / 30)
    assert SegmenterConfig(min_frames=10).min_duration_s == pytest.approx(1 / 3)
    assert SegmenterConfig(release_frames=6, fps=15.0).release_s == pytest.approx(0.4)
    cfg = SegmenterConfig.from_dict({"hold_missing": 0, "merge_frames": 3})
    assert cfg.hold_missing_s == 0.0 and cfg.merge_s == pytest.approx(0.1)
    assert SegmenterConfig.from_dict({"min_duration_s": 0.5}).min_duration_s == 0.5


@pytest.mark.parametrize(
    ("settings", "needle"),
    [
        ({"min_frames": 10, "min_duration_s": 0.5}, "not both"),
        ({"min_frames": 0}, "segmenter.min_frames: expected an integer ≥ 1"),
        ({"release_s": 0.0}, "segmenter.release_s: expected a duration > 0 s"),
        ({"hold_missing_s": -1.0}, "segmenter.hold_missing_s: expected a duration ≥ 0 s"),
        ({"fps": 0}, "segmenter.fps: expected a positive frame rate"),
    ],
)
def test_bad_durations_are_config_errors(settings: dict[str, float], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        SegmenterConfig.from_dict(settings)


def test_a_gap_in_the_stream_does_not_make_one_frame_a_grasp() -> None:
    """After a 2 s pause, a single frame near the mug lasts 3 frame intervals, not 2 s: no activity."""
    seg = ActivitySegmenter()
    out = [seg.step({}, k * 33_333_333, k) for k in range(30)]
    t = 30 * 33_333_333 + 2_000_000_000
    out.append(seg.step({"Hold(mug)": 1.0}, t, 30))
    out += [seg.step({}, t + j * 33_333_333, 30 + j) for j in range(1, 30)]
    out.append(seg.flush())
    assert [o for o in out if o is not None] == []
    assert seg.frame_interval_s == pytest.approx(1 / 30, rel=1e-6)
