"""Segmentation: per-frame action probabilities → activity segments → one :class:`Observation` per grasp.

:class:`ActivitySegmenter`: each action's per-frame probability (the best hand–object pair of that action)
is smoothed, ``e ← (1−α)·e + α·p`` (``alpha`` is the weight of one frame at 30 fps; a frame that lasts ``dt``
weighs ``1 − (1−α)^(30·dt)``, so the smoothing has the same time constant at any frame rate). An action
turns *on* once ``e ≥ enter`` has held for ``min_duration_s`` and *off* once ``e < exit`` has held for
``release_s`` (hysteresis: flicker and a few missed detections neither end nor start a segment; defaults
0.33 s to start, 0.27 s to end — 10 and 8 frames at 30 fps). Frames without any hand detection carry no
evidence either way: for up to ``hold_missing_s`` of them in a row the state is held. A segment starts
when an action turns on (a new affordance, the paper's "timespan of frames passed between detections of new
human-object affordance"); actions that turn on within ``merge_s`` of the segment's start compete inside it
(a hand between two objects), a later one closes it and starts the next segment. The segment ends when all
its actions are off; one grasp gives one :class:`Observation`. An action still on when its segment was
closed is *latched*: it cannot start a segment again before it has turned off. The emitted action is chosen
by Eq. 2 (:mod:`parc.perception.fusion`) over the evidence accumulated in the segment; a segment won by
``UNKNOWN_OBJECT`` (the hand holds something no known class explains, :mod:`parc.perception.holds`) emits
nothing and is recorded in :attr:`ActivitySegmenter.rejected`.

Durations are measured on the frames' ``timestamp_ns``: a frame lasts the time since the previous frame;
when timestamps are missing, constant, go backwards or step by less than 1 ms (frame counters, not clocks), a
frame lasts ``1 / fps`` (the declared rate, default 30); a step longer than 3 typical intervals (a gap in the
stream) counts as 3 intervals, so that one frame after a pause does not start or end an action. A duration is reached by ``n`` frames when ``n·dt ≥ duration − dt/4`` (so timestamp jitter
does not add a frame). The frame-count keys of earlier versions (``min_frames``, ``release_frames``,
``merge_frames``, ``hold_missing``) are still accepted: they are frames at ``fps`` and are converted to
seconds (``min_frames=10`` with ``fps=30`` is ``min_duration_s=1/3``); give one of a pair, not both.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from typing import Any

from parc.errors import ConfigError
from parc.perception.fusion import UNKNOWN_OBJECT, Fusion
from parc.perception.types import Observation
from parc.registry import create_settings

__all__ = ["LEGACY_FRAME_KEYS", "REFERENCE_FPS", "ActivitySegmenter", "SegmenterConfig"]


MIN_STEP_NS = 1_000_000  #: timestamp steps under 1 ms (> 1000 fps: frame counters, not clocks) are not used
GAP_FACTOR = 3.0  #: a frame lasts at most this many typical frame intervals (longer steps are gaps)
MAX_FIRST_STEP_S = 1.0  #: before any interval is known, a frame lasts at most this long
REFERENCE_FPS = 30.0  #: the frame rate at which ``alpha`` is the weight of one frame
#: the legacy frame-count keys and the duration keys (seconds) they stand for
LEGACY_FRAME_KEYS = {
    "min_frames": "min_duration_s",
    "release_frames": "release_s",
    "merge_frames": "merge_s",
    "hold_missing": "hold_missing_s",
}


@dataclass(frozen=True)
class SegmenterConfig:
    """Hysteresis settings of :class:`ActivitySegmenter`: durations in seconds (see the module docstring).

    ``fps``: the frame rate assumed when the frames' timestamps are missing or constant, and the unit of the
    legacy frame-count keys (``min_frames`` etc., ``None`` unless given; converted to the ``*_s`` fields).
    """

    enter: float = 0.5
    exit: float = 0.25
    min_duration_s: float = 10 / 30
    release_s: float = 8 / 30
    alpha: float = 0.5
    merge_s: float = 5 / 30
    hold_missing_s: float = 10 / 30
    emit: str = "release"  # "release": when the segment ends (full span); "onset": as soon as it is stable
    fps: float = REFERENCE_FPS
    min_frames: int | None = None
    release_frames: int | None = None
    merge_frames: int | None = None
    hold_missing: int | None = None

    def __post_init__(self) -> None:
        if not (0 < self.exit <= self.enter <= 1):
            msg = f"segmenter: expected 0 < exit ≤ enter ≤ 1, found exit={self.exit!r}, enter={self.enter!r}"
            raise ConfigError(msg)
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and self.fps > 0):
            msg = f"segmenter.fps: expected a positive frame rate, found {self.fps!r}"
            raise ConfigError(msg)
        defaults = {f.name: f.default for f in fields(SegmenterConfig)}
        for old, new in LEGACY_FRAME_KEYS.items():
            frames = getattr(self, old)
            if frames is None:
                continue
            lowest = 1 if old in ("min_frames", "release_frames") else 0
            if isinstance(frames, bool) or not isinstance(frames, int) or frames < lowest:
                msg = f"segmenter.{old}: expected an integer ≥ {lowest} (frames at fps={self.fps:g}), found {frames!r}"
                raise ConfigError(msg)
            if getattr(self, new) != defaults[new]:
                msg = f"segmenter: give {old} (frames) or {new} (seconds), not both"
                raise ConfigError(msg)
            object.__setattr__(self, new, frames / float(self.fps))
        for name in ("min_duration_s", "release_s", "merge_s", "hold_missing_s"):
            v = getattr(self, name)
            positive = name in ("min_duration_s", "release_s")
            if (
                isinstance(v, bool)
                or not isinstance(v, int | float)
                or not math.isfinite(v)
                or v < 0
                or (positive and v == 0)
            ):
                want = "a duration > 0 s" if positive else "a duration ≥ 0 s"
                msg = f"segmenter.{name}: expected {want}, found {v!r}"
                raise ConfigError(msg)
        if not (0 < self.alpha <= 1):
            msg = f"segmenter.alpha: expected a smoothing weight in (0, 1], found {self.alpha!r}"
            raise ConfigError(msg)
        if self.emit not in ("release", "onset"):
            msg = f"segmenter.emit: expected 'release' or 'onset', found {self.emit!r}"
            raise ConfigError(msg)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, where: str = "segmenter") -> SegmenterConfig:
        return create_settings(cls, d, where)

    def weight(self, dt: float) -> float:
        """The smoothing weight of a frame that lasts ``dt`` seconds (``alpha`` at 30 fps)."""
        if self.alpha >= 1.0:
            return 1.0
        return 1.0 - float((1.0 - self.alpha) ** (dt * REFERENCE_FPS))

    @property
    def window_s(self) -> float:
        """How far back the per-frame probabilities are kept (to seed a segment with its first frames)."""
        return 2 * self.min_duration_s + self.merge_s + self.hold_missing_s


def _reached(elapsed: float, duration: float, dt: float) -> bool:
    """Whether frames summing to ``elapsed`` seconds (the last one ``dt`` long) have lasted ``duration``."""
    return elapsed >= duration - 0.25 * dt


@dataclass
class _ActionState:
    evidence: float = 0.0
    on: bool = False
    above: float = 0.0  # seconds in a row with evidence ≥ enter (while off)
    below: float = 0.0  # seconds in a row with evidence < exit (while on)
    latched: bool = False
    run_start: tuple[int, int] | None = None  # (t_ns, frame) where the raw probability first reached `exit`
    last_active: tuple[int, int] | None = None  # last (t_ns, frame) with raw probability ≥ exit
    recent: deque[tuple[int, float, float]] = field(default_factory=deque)  # (frame, p, clock) of the last frames


@dataclass
class _Segment:
    start: tuple[int, int]  # (t_ns, frame) of the first affordance
    on_clock: float  # the segmenter's clock (s) when the segment became stable
    members: set[str] = field(default_factory=set)
    sums: dict[str, float] = field(default_factory=dict)
    peak: dict[str, float] = field(default_factory=dict)
    first: dict[str, tuple[int, int]] = field(default_factory=dict)
    last: dict[str, tuple[int, int]] = field(default_factory=dict)
    n_frames: int = 0
    emitted: bool = False
    tracks: set[int] = field(default_factory=set)  # object tracks behind its members (when told)


class ActivitySegmenter:
    """Turns per-frame action probabilities into activities (see the module docstring).

    >>> seg = ActivitySegmenter()
    >>> out = [seg.step({"Hold(mug)": 0.9} if 2 <= t < 30 else {}, t * 10**8, t) for t in range(45)]
    >>> [(o.symbol, o.frame_start, o.frame_end) for o in out if o is not None]
    [('Hold(mug)', 2, 29)]
    """

    def __init__(self, config: SegmenterConfig | None = None, *, fusion: Fusion | None = None) -> None:
        self.config = config or SegmenterConfig()
        self.fusion = fusion
        self.predictions: dict[str, float] = {}
        #: track ids → per track, action → class-vote share relative to its best (set by the activity stage)
        self.revote: Callable[[set[int]], list[dict[str, float]]] | None = None
        self.reset()

    def reset(self) -> None:
        self._states: dict[str, _ActionState] = {}
        self._segment: _Segment | None = None
        self._last: tuple[int, int] | None = None
        self._missing = 0.0  # seconds of frames in a row without a hand
        self._clock = 0.0  # seconds since the first frame (sum of the frames' durations)
        self._prev_ns: int | None = None
        self._intervals: deque[float] = deque(maxlen=9)
        self.last_posterior: dict[str, float] = {}
        self.rejected: list[Observation] = []  # segments won by UNKNOWN_OBJECT (no observation emitted)

    @property
    def evidence(self) -> dict[str, float]:
        """Smoothed evidence per tracked action."""
        return {a: s.evidence for a, s in self._states.items()}

    @property
    def active(self) -> tuple[str, ...]:
        """Actions currently on."""
        return tuple(a for a, s in self._states.items() if s.on)

    @property
    def in_segment(self) -> bool:
        return self._segment is not None

    @property
    def frame_interval_s(self) -> float:
        """The typical frame interval: the median of the last positive timestamp steps, else ``1 / fps``."""
        if not self._intervals:
            return 1.0 / self.config.fps
        return float(sorted(self._intervals)[len(self._intervals) // 2])

    def _tick(self, t_ns: int) -> float:
        """Advance the clock by this frame's duration (the step since the previous timestamp)."""
        prev, self._prev_ns = self._prev_ns, t_ns
        if prev is not None and t_ns - prev >= MIN_STEP_NS:
            dt = (t_ns - prev) / 1e9
            cap = GAP_FACTOR * self.frame_interval_s if self._intervals else MAX_FIRST_STEP_S
            if dt > cap:  # a gap in the stream (dropped frames, a pause): one frame does not last it all
                dt = cap
            else:
                self._intervals.append(dt)
        else:  # first frame, or missing / constant / backwards timestamps, or frame counters (< 1 ms a step)
            dt = self.frame_interval_s
        self._clock += dt
        return dt

    def candidates(self) -> dict[str, float]:
        """The open segment's current P(A | ω) (fused when fusion is on); empty without a segment."""
        if self._segment is None:
            return {}
        return self._posterior(self._segment)

    def _posterior(self, seg: _Segment) -> dict[str, float]:
        evidence = seg.sums
        if self.revote is not None and seg.tracks:  # the class votes of the segment's object tracks decide
            revoted: dict[str, float] = {}
            for shares in self.revote(seg.tracks):  # one track: its hold's mass spread by its votes
                mass = max(seg.sums.get(a, 0.0) for a in shares)
                for a, r in shares.items():
                    revoted[a] = max(revoted.get(a, 0.0), mass * r)
            if revoted:
                evidence = {**seg.sums, **revoted}
        if self.fusion is None:
            return Fusion(0.0).posterior(evidence, None)
        return self.fusion.posterior(evidence, self.predictions)

    def _emit(self, seg: _Segment, now: tuple[int, int]) -> Observation | None:
        post = self._posterior(seg)
        if not post:
            return None
        best = max(sorted(post), key=lambda a: (post[a], seg.sums.get(a, 0.0), a in seg.members))
        self.last_posterior = post
        start = seg.first.get(best, seg.start)
        end = seg.last.get(best, now)
        conf = post[best] * seg.peak.get(best, 0.0)
        if self.revote is not None and seg.tracks:  # one object under several labels: the span of them all
            same = [a for shares in self.revote(seg.tracks) if best in shares for a in shares if a in seg.sums]
            if best in same:
                start = min((seg.first[a] for a in same if a in seg.first), default=start, key=lambda x: x[1])
                end = max((seg.last[a] for a in same if a in seg.last), default=end, key=lambda x: x[1])
                conf = post[best] * max(seg.peak.get(a, 0.0) for a in same)
        obs = Observation(best, int(start[0]), int(end[0]), float(conf), int(start[1]), int(end[1]))
        if best == UNKNOWN_OBJECT:  # the hand held something no known class explains: nothing to recognise
            self.rejected.append(obs)
            return None
        return obs

    def _close(self, now: tuple[int, int]) -> Observation | None:
        seg = self._segment
        self._segment = None
        if seg is None:
            return None
        for a, st in self._states.items():
            if st.on and (a in seg.members or a in seg.sums):
                st.latched = True
        if seg.emitted:
            return None
        return self._emit(seg, now)

    def step(
        self,
        probabilities: Mapping[str, float],
        t_ns: int,
        frame: int,
        *,
        observed: bool = True,
        sources: Mapping[str, int] | None = None,
    ) -> Observation | None:
        """Feed one frame's action probabilities; returns an observation when one is emitted.

        ``observed=False`` says the frame could not show an affordance (no hand detected): for up to
        ``hold_missing`` such frames in a row the state is held unchanged instead of decaying. ``sources``:
        per action, the object track that gave its probability (:mod:`parc.perception.holds`): an action that
        turns on late but comes from a track of the open segment's actions (the same box under the hand,
        whose class vote changed its mind) joins that segment instead of starting a new one.
        """
        cfg = self.config
        now = (int(t_ns), int(frame))
        self._last = now
        dt = self._tick(int(t_ns))
        if not observed:
            self._missing += dt
            if cfg.hold_missing_s > 0 and self._missing <= cfg.hold_missing_s + 0.25 * dt:
                return None  # held: up to hold_missing_s of frames without a hand
        else:
            self._missing = 0.0
        weight = cfg.weight(dt)
        for a in probabilities:
            if a not in self._states:
                self._states[a] = _ActionState()
        newly_on: list[str] = []
        drop: list[str] = []
        horizon = self._clock - cfg.window_s + 0.5 * dt  # the last window_s of frames (45 at 30 fps)
        for a, st in self._states.items():
            p = float(probabilities.get(a, 0.0))
            if not math.isfinite(p):
                p = 0.0
            st.evidence = (1.0 - weight) * st.evidence + weight * p
            st.recent.append((int(frame), p, self._clock))
            while st.recent and (st.recent[0][2] < horizon or len(st.recent) > 100_000):
                st.recent.popleft()
            if p >= cfg.exit:
                if st.run_start is None:
                    st.run_start = now
                st.last_active = now
            if not st.on:
                st.above = st.above + dt if st.evidence >= cfg.enter else 0.0
                if st.evidence < cfg.exit and p < cfg.exit:
                    st.run_start = None
                if st.above > 0 and _reached(st.above, cfg.min_duration_s, dt):
                    st.on, st.below = True, 0.0
                    if not st.latched:
                        newly_on.append(a)
            else:
                st.below = st.below + dt if st.evidence < cfg.exit else 0.0
                if st.below > 0 and _reached(st.below, cfg.release_s, dt):
                    st.on, st.above, st.latched, st.run_start = False, 0.0, False, None
            if not st.on and st.evidence < 1e-3 and p == 0.0 and st.run_start is None:
                drop.append(a)
        out: Observation | None = None
        fresh = False
        if newly_on:
            seg = self._segment
            late = not _reached(cfg.merge_s, self._clock - seg.on_clock, dt) if seg is not None else False
            known = set(newly_on) - {UNKNOWN_OBJECT}  # ∅ competes inside a segment, never closes one
            if seg is not None and sources:  # the same object track as the segment's: the same hold
                known = {a for a in known if sources.get(a, -1) not in seg.tracks}
            if seg is not None and late and known and not known <= seg.members:
                out = self._close(now)
                seg = None
            if seg is None:
                starts = [self._states[a].run_start or now for a in newly_on]
                seg = _Segment(start=min(starts), on_clock=self._clock)
                self._segment = seg
                seg.members.update(newly_on)
                self._seed(seg)  # the evidence since the segment's first affordance, this frame included
                if cfg.emit == "onset":
                    seg.emitted = True
                    return self._emit(seg, now)  # the previous segment was emitted at its onset
                fresh = True
            seg.members.update(newly_on)
        seg = self._segment
        if seg is not None and sources:
            seg.tracks.update(sources[a] for a in seg.members if a in sources and a != UNKNOWN_OBJECT)
        if seg is not None:
            if not fresh:
                self._accumulate(seg, probabilities, now)
            if not any(self._states[a].on for a in seg.members if a in self._states):
                closed = self._close(now)
                out = closed if out is None else out
        for a in drop:
            if not (self._segment is not None and a in self._segment.sums):
                del self._states[a]
        return out

    def _seed(self, seg: _Segment) -> None:
        """A new segment starts with the evidence of the frames since its first affordance (Eq. 2's Σ)."""
        first_frame = seg.start[1]
        for a, st in self._states.items():
            if st.latched and a not in seg.members:
                continue
            total = 0.0
            for f, p, _ in st.recent:
                if f >= first_frame and p > 0:
                    total += p
            if total > 0:
                seg.sums[a] = total
                seg.peak[a] = st.evidence
                if st.run_start is not None:
                    seg.first[a] = st.run_start if st.run_start[1] >= first_frame else seg.start
                if st.last_active is not None and st.last_active[1] >= first_frame:
                    seg.last[a] = st.last_active
        seg.n_frames = 1

    def _accumulate(self, seg: _Segment, probabilities: Mapping[str, float], now: tuple[int, int]) -> None:
        seg.n_frames += 1
        for a, p in probabilities.items():
            st = self._states.get(a)
            if st is None or (st.latched and a not in seg.members) or not (p > 0) or not math.isfinite(p):
                continue
            seg.sums[a] = seg.sums.get(a, 0.0) + float(p)
            seg.peak[a] = max(seg.peak.get(a, 0.0), st.evidence)
            if p >= self.config.exit:
                seg.first.setdefault(a, st.run_start or now)
                seg.last[a] = now

    def flush(self) -> Observation | None:
        """End of stream: close the open segment (if any) and return its observation."""
        if self._segment is None or self._last is None:
            return None
        return self._close(self._last)
