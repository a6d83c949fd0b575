"""Activity recognition: per frame depth (Alg. 1) → affordances (Eq. 1) → segmentation → fusion (Eq. 2).

:class:`ActivityRecognizer` is the stage the pipeline calls::

    rec = ActivityRecognizer(mapping, symbols=library.terminals)
    for frame in source:
        dets = detector.detect(frame)
        up = rec.update(frame, dets)             # ActivityUpdate(affordances, observation | None, …)
        if up.observation is not None:
            belief = recognizer.observe(up.observation.symbol, time_ns=up.observation.t_end_ns)
            rec.set_predictions(belief.next_actions)   # the feedback loop of Eq. 2
    last = rec.flush()                            # close a segment still open at the end of the stream

Segmentation (:class:`ActivitySegmenter`): each action's per-frame probability (the best hand–object pair
of that action) is smoothed, ``e ← (1−α)·e + α·p``. An action turns *on* after ``min_frames`` consecutive
frames with ``e ≥ enter`` and *off* after ``release_frames`` consecutive frames with ``e < exit``
(hysteresis: flicker and a few missed detections neither end nor start a segment; defaults for 30 fps:
0.33 s to start, 0.27 s to end). Frames without any hand detection carry no evidence either way: for up to
``hold_missing`` of them in a row the state is held. A segment starts when an
action turns on (a new affordance); actions that turn on within ``merge_frames`` of the segment's start
compete inside it (a hand between two objects), a later one closes it and starts the next segment. The
segment ends when all its actions are off; one grasp gives one :class:`Observation`. An action still on
when its segment was closed is *latched*: it cannot start a segment again before it has turned off.

Fusion (Eq. 2, :class:`Fusion`): over the segment's candidate actions, ``P(A|OA) ∝ Σ_frames p_a`` (the
accumulated Eq. 1 evidence); the emitted action maximises ``P(A|OA) · (1 − λ + λ·q_a / max_b q_b)`` where
``q`` are the goal recognizer's predicted next actions. The factor lies in [1 − λ, 1]: predictions can only
flip a decision when the evidence ratio of the two actions is below 1 / (1 − λ) (λ = 0.2: 1.25), so they
break ties but never override strong evidence. ``fusion=False`` turns it off (ablation).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Collection, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError
from parc.events import Affordance
from parc.perception.affordance import AffordanceModel
from parc.perception.depth import DepthFeatures, DepthResult
from parc.perception.mapping import ActionMapping
from parc.perception.types import Detections, Frame, Observation
from parc.recognition.belief import GoalBelief

__all__ = [
    "ActivityRecognizer",
    "ActivitySegmenter",
    "ActivityUpdate",
    "Fusion",
    "SegmenterConfig",
]

FLAG_NO_DEPTH = "no_depth"  # the frame has no depth stream: colour-only affordances
FLAG_DEPTH_INVALID = "depth_invalid"  # no box got a valid depth reading: colour-only affordances
FLAG_DEPTH_ERROR = "depth_error"  # the depth stage failed on this frame: colour-only affordances
FLAG_BAD_BOXES = "bad_boxes"  # detections with non-finite or empty boxes were dropped
FLAG_TIME_BACKWARDS = "time_backwards"  # the frame's timestamp is before the previous one


@dataclass(frozen=True)
class SegmenterConfig:
    """Hysteresis settings of :class:`ActivitySegmenter` (frames are camera frames)."""

    enter: float = 0.5
    exit: float = 0.25
    min_frames: int = 10
    release_frames: int = 8
    alpha: float = 0.5
    merge_frames: int = 5
    hold_missing: int = 10
    emit: str = "release"  # "release": when the segment ends (full span); "onset": as soon as it is stable

    def __post_init__(self) -> None:
        if not (0 < self.exit <= self.enter <= 1):
            msg = f"segmenter: expected 0 < exit ≤ enter ≤ 1, found exit={self.exit!r}, enter={self.enter!r}"
            raise ConfigError(msg)
        for name in ("min_frames", "release_frames"):
            if int(getattr(self, name)) < 1:
                msg = f"segmenter.{name}: expected an integer ≥ 1, found {getattr(self, name)!r}"
                raise ConfigError(msg)
        for name in ("merge_frames", "hold_missing"):
            if int(getattr(self, name)) < 0:
                msg = f"segmenter.{name}: expected an integer ≥ 0, found {getattr(self, name)!r}"
                raise ConfigError(msg)
        if not (0 < self.alpha <= 1):
            msg = f"segmenter.alpha: expected a smoothing weight in (0, 1], found {self.alpha!r}"
            raise ConfigError(msg)
        if self.emit not in ("release", "onset"):
            msg = f"segmenter.emit: expected 'release' or 'onset', found {self.emit!r}"
            raise ConfigError(msg)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, where: str = "segmenter") -> SegmenterConfig:
        out: SegmenterConfig = _from_dict(cls, d, where)
        return out


@dataclass(frozen=True)
class Fusion:
    """Eq. 2 mixture: ``weight`` λ in [0, 1) (0 = evidence only); see the module docstring."""

    weight: float = 0.2

    def __post_init__(self) -> None:
        if not (0 <= self.weight < 1):
            msg = f"fusion.weight: expected λ in [0, 1), found {self.weight!r}"
            raise ConfigError(msg)

    def posterior(self, evidence: Mapping[str, float], predictions: Mapping[str, float] | None) -> dict[str, float]:
        """Normalised P(A | ω) over the candidates of ``evidence`` (accumulated Eq. 1 evidence per action)."""
        total = sum(v for v in evidence.values() if v > 0)
        if total <= 0:
            return {}
        p_obs = {a: v / total for a, v in evidence.items() if v > 0}
        if not predictions or self.weight == 0:
            return p_obs
        q = {a: max(0.0, float(predictions.get(a, 0.0))) for a in p_obs}
        qmax = max(q.values())
        if qmax <= 0:
            return p_obs
        lam = self.weight
        fused = {a: p * (1.0 - lam + lam * q[a] / qmax) for a, p in p_obs.items()}
        z = sum(fused.values())
        return {a: v / z for a, v in fused.items()}


def _from_dict(cls: Any, d: Mapping[str, Any], where: str) -> Any:
    if not isinstance(d, Mapping):
        msg = f"{where}: expected a mapping, found {type(d).__name__}"
        raise ConfigError(msg)
    allowed = set(asdict(cls()))
    extra = sorted(set(d) - allowed)
    if extra:
        msg = f"{where}: unknown keys {extra}; expected some of {sorted(allowed)}"
        raise ConfigError(msg)
    return cls(**d)


@dataclass
class _ActionState:
    evidence: float = 0.0
    on: bool = False
    above: int = 0
    below: int = 0
    latched: bool = False
    run_start: tuple[int, int] | None = None  # (t_ns, frame) where the raw probability first reached `exit`
    last_active: tuple[int, int] | None = None  # last (t_ns, frame) with raw probability ≥ exit
    recent: deque[tuple[int, float]] = field(default_factory=deque)  # (frame, p) of the last frames


@dataclass
class _Segment:
    start: tuple[int, int]  # (t_ns, frame) of the first affordance
    on_frame: int  # frame at which the segment became stable
    members: set[str] = field(default_factory=set)
    sums: dict[str, float] = field(default_factory=dict)
    peak: dict[str, float] = field(default_factory=dict)
    first: dict[str, tuple[int, int]] = field(default_factory=dict)
    last: dict[str, tuple[int, int]] = field(default_factory=dict)
    n_frames: int = 0
    emitted: bool = False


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
        self.reset()

    def reset(self) -> None:
        self._states: dict[str, _ActionState] = {}
        self._segment: _Segment | None = None
        self._last: tuple[int, int] | None = None
        self._missing = 0
        self.last_posterior: dict[str, float] = {}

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

    def candidates(self) -> dict[str, float]:
        """The open segment's current P(A | ω) (fused when fusion is on); empty without a segment."""
        if self._segment is None:
            return {}
        return self._posterior(self._segment)

    def _posterior(self, seg: _Segment) -> dict[str, float]:
        if self.fusion is None:
            return Fusion(0.0).posterior(seg.sums, None)
        return self.fusion.posterior(seg.sums, self.predictions)

    def _emit(self, seg: _Segment, now: tuple[int, int]) -> Observation | None:
        post = self._posterior(seg)
        if not post:
            return None
        best = max(sorted(post), key=lambda a: (post[a], seg.sums.get(a, 0.0), a in seg.members))
        self.last_posterior = post
        start = seg.first.get(best, seg.start)
        end = seg.last.get(best, now)
        conf = post[best] * seg.peak.get(best, 0.0)
        return Observation(best, int(start[0]), int(end[0]), float(conf), int(start[1]), int(end[1]))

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
        self, probabilities: Mapping[str, float], t_ns: int, frame: int, *, observed: bool = True
    ) -> Observation | None:
        """Feed one frame's action probabilities; returns an observation when one is emitted.

        ``observed=False`` says the frame could not show an affordance (no hand detected): for up to
        ``hold_missing`` such frames in a row the state is held unchanged instead of decaying.
        """
        cfg = self.config
        now = (int(t_ns), int(frame))
        self._last = now
        if not observed and self._missing < cfg.hold_missing:
            self._missing += 1
            return None
        if observed:
            self._missing = 0
        for a in probabilities:
            if a not in self._states:
                self._states[a] = _ActionState(
                    recent=deque(maxlen=2 * cfg.min_frames + cfg.merge_frames + cfg.hold_missing)
                )
        newly_on: list[str] = []
        drop: list[str] = []
        for a, st in self._states.items():
            p = float(probabilities.get(a, 0.0))
            if not math.isfinite(p):
                p = 0.0
            st.evidence = (1.0 - cfg.alpha) * st.evidence + cfg.alpha * p
            st.recent.append((int(frame), p))
            if p >= cfg.exit:
                if st.run_start is None:
                    st.run_start = now
                st.last_active = now
            if not st.on:
                st.above = st.above + 1 if st.evidence >= cfg.enter else 0
                if st.evidence < cfg.exit and p < cfg.exit:
                    st.run_start = None
                if st.above >= cfg.min_frames:
                    st.on, st.below = True, 0
                    if not st.latched:
                        newly_on.append(a)
            else:
                st.below = st.below + 1 if st.evidence < cfg.exit else 0
                if st.below >= cfg.release_frames:
                    st.on, st.above, st.latched, st.run_start = False, 0, False, None
            if not st.on and st.evidence < 1e-3 and p == 0.0 and st.run_start is None:
                drop.append(a)
        out: Observation | None = None
        fresh = False
        if newly_on:
            seg = self._segment
            if seg is not None and frame - seg.on_frame > cfg.merge_frames and not set(newly_on) <= seg.members:
                out = self._close(now)
                seg = None
            if seg is None:
                starts = [self._states[a].run_start or now for a in newly_on]
                seg = _Segment(start=min(starts), on_frame=frame)
                self._segment = seg
                seg.members.update(newly_on)
                self._seed(seg)  # the evidence since the segment's first affordance, this frame included
                if cfg.emit == "onset":
                    seg.emitted = True
                    return self._emit(seg, now)  # the previous segment was emitted at its onset
                fresh = True
            seg.members.update(newly_on)
        seg = self._segment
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
            for f, p in st.recent:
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


@dataclass(frozen=True, eq=False)
class ActivityUpdate:
    """What :meth:`ActivityRecognizer.update` found on one frame.

    ``detections``: the input with Algorithm 1's depth filled in (indices unchanged, except rows dropped
    for ``bad_boxes``); ``affordances``: hand–object pairs with probability ≥ ``min_probability``, best first,
    indices into ``detections``; ``observation``: the activity emitted on this frame, if any; ``evidence``:
    smoothed evidence per action; ``candidates``: the open segment's P(A | ω); ``depth``: Algorithm 1's
    per-box cells and kept masks (None without depth); ``flags``: degraded modes met on this frame
    (``no_depth``, ``depth_invalid``, ``depth_error``, ``bad_boxes``, ``time_backwards``).
    """

    detections: Detections
    affordances: tuple[Affordance, ...] = ()
    observation: Observation | None = None
    evidence: Mapping[str, float] = field(default_factory=dict)
    candidates: Mapping[str, float] = field(default_factory=dict)
    depth: DepthResult | None = None
    flags: frozenset[str] = field(default_factory=frozenset)


class ActivityRecognizer:
    """Per frame: depth (Alg. 1) → affordances (Eq. 1) → segmentation → fusion (Eq. 2). See the module docstring.

    ``mapping``: hands and class → action; ``depth``: a :class:`DepthFeatures`, a dict of its settings, or
    ``False`` to ignore depth (colour-only); ``affordance``: an :class:`AffordanceModel` or dict;
    ``segmenter``: a :class:`SegmenterConfig` or dict; ``fusion``: True (λ = 0.2), False, a :class:`Fusion`
    or a float λ; ``symbols``: when given (the plan library's terminals), only these actions are recognised.

    >>> import numpy as np
    >>> from parc.perception.types import Detections, Frame
    >>> rec = ActivityRecognizer(ActionMapping(hands=("hand",)))
    >>> img = np.zeros((48, 64, 3), np.uint8)
    >>> near = Detections([[0, 0, 10, 10], [8, 8, 20, 20]], [1, 1], [0, 1], ("hand", "mug"))
    >>> far = Detections([[0, 0, 10, 10], [40, 30, 60, 45]], [1, 1], [0, 1], ("hand", "mug"))
    >>> ups = [rec.update(Frame(img, timestamp_ns=t, index=t), near if 3 <= t < 15 else far) for t in range(30)]
    >>> [u.observation.symbol for u in ups if u.observation]
    ['Hold(mug)']
    """

    def __init__(
        self,
        mapping: ActionMapping | Mapping[str, Any] | None = None,
        *,
        depth: DepthFeatures | Mapping[str, Any] | bool | None = None,
        affordance: AffordanceModel | Mapping[str, Any] | None = None,
        segmenter: SegmenterConfig | Mapping[str, Any] | None = None,
        fusion: bool | float | Fusion = True,
        symbols: Collection[str] | None = None,
    ) -> None:
        if mapping is None:
            mapping = ActionMapping()
        self.mapping = mapping if isinstance(mapping, ActionMapping) else ActionMapping.from_dict(mapping)
        if depth is None or depth is True:
            self.depth: DepthFeatures | None = DepthFeatures()
        elif depth is False:
            self.depth = None
        elif isinstance(depth, DepthFeatures):
            self.depth = depth
        elif isinstance(depth, Mapping):
            try:
                self.depth = DepthFeatures(**dict(depth))
            except TypeError as err:
                msg = f"depth: {err}; expected settings among ['grid', 'threshold_m', 'samples_per_cell']"
                raise ConfigError(msg) from err
        else:
            msg = f"depth: expected DepthFeatures, a mapping of its settings, True or False, found {depth!r}"
            raise ConfigError(msg)
        if affordance is None:
            self.affordance = AffordanceModel()
        elif isinstance(affordance, AffordanceModel):
            self.affordance = affordance
        else:
            self.affordance = AffordanceModel.from_dict(dict(affordance))
        if segmenter is None:
            seg_cfg = SegmenterConfig()
        elif isinstance(segmenter, SegmenterConfig):
            seg_cfg = segmenter
        else:
            seg_cfg = SegmenterConfig.from_dict(segmenter)
        if isinstance(fusion, Fusion):
            fus: Fusion | None = fusion
        elif fusion is True:
            fus = Fusion()
        elif fusion is False or fusion is None:
            fus = None
        elif isinstance(fusion, int | float):
            fus = Fusion(float(fusion))
        else:
            msg = f"fusion: expected True, False, a weight λ in [0, 1) or a Fusion, found {fusion!r}"
            raise ConfigError(msg)
        self.fusion = fus
        self.symbols = None if symbols is None else frozenset(symbols)
        self.segmenter = ActivitySegmenter(seg_cfg, fusion=fus)
        self._class_cache: tuple[tuple[str, ...], npt.NDArray[np.bool_], list[str | None]] | None = None
        self._last_t: int | None = None

    # -- feedback loop -------------------------------------------------------------------------------------
    def set_predictions(
        self, next_actions: GoalBelief | Mapping[str, float] | Iterable[tuple[str, float]] | None
    ) -> None:
        """The goal recognizer's predicted next actions (``GoalBelief.next_actions``), used by Eq. 2 fusion."""
        if next_actions is None:
            preds: dict[str, float] = {}
        elif isinstance(next_actions, GoalBelief):
            preds = {s: float(p) for s, p in next_actions.next_actions}
        elif isinstance(next_actions, Mapping):
            preds = {str(s): float(p) for s, p in next_actions.items()}
        else:
            preds = {str(s): float(p) for s, p in next_actions}
        self.segmenter.predictions = {s: p for s, p in preds.items() if math.isfinite(p) and p > 0}

    @property
    def predictions(self) -> dict[str, float]:
        return dict(self.segmenter.predictions)

    def reset(self) -> None:
        """Forget segments, evidence and predictions (a new episode)."""
        self.segmenter.reset()
        self.segmenter.predictions = {}
        self._last_t = None

    def flush(self) -> Observation | None:
        """End of stream: emit the activity of a segment still open."""
        return self.segmenter.flush()

    # -- per frame -----------------------------------------------------------------------------------------
    def _classes(self, names: tuple[str, ...]) -> tuple[npt.NDArray[np.bool_], list[str | None]]:
        cache = self._class_cache
        if cache is None or cache[0] != names:
            is_hand = np.array([self.mapping.is_hand(n) for n in names], dtype=bool)
            actions: list[str | None] = []
            for n in names:
                a = self.mapping.action_for(n)
                if a is not None and self.symbols is not None and a not in self.symbols:
                    a = None
                actions.append(a)
            cache = (names, is_hand, actions)
            self._class_cache = cache
        return cache[1], cache[2]

    def update(self, frame: Frame, detections: Detections) -> ActivityUpdate:
        """Process one frame with its detections (never raises on a bad frame: see ``ActivityUpdate.flags``)."""
        flags: set[str] = set()
        dets = detections
        if len(dets):
            b = dets.xyxy
            good = np.isfinite(b).all(axis=1) & (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])
            if not good.all():
                flags.add(FLAG_BAD_BOXES)
                dets = dets[good]
        if self._last_t is not None and frame.timestamp_ns < self._last_t:
            flags.add(FLAG_TIME_BACKWARDS)
        self._last_t = frame.timestamp_ns
        dres: DepthResult | None = None
        if self.depth is not None and frame.depth is not None and len(dets):
            try:
                dres = self.depth(frame, dets)
                dets = dets.with_depth(dres.depth)
                if not dres.known.any():
                    flags.add(FLAG_DEPTH_INVALID)
            except Exception:  # degrade to colour-only on this frame, never die on one bad frame
                flags.add(FLAG_DEPTH_ERROR)
                dres = None
        elif frame.depth is None or self.depth is None:
            flags.add(FLAG_NO_DEPTH)
        names = dets.class_names or tuple(str(i) for i in range(int(dets.class_id.max()) + 1 if len(dets) else 0))
        is_hand_cls, actions = self._classes(names)
        affs: list[Affordance] = []
        probs: dict[str, float] = {}
        if len(dets):
            cid = dets.class_id
            hand_idx = np.nonzero(is_hand_cls[cid])[0]
            obj_mask = np.array([actions[c] is not None for c in cid.tolist()], dtype=bool) & ~is_hand_cls[cid]
            obj_idx = np.nonzero(obj_mask)[0]
            if hand_idx.size and obj_idx.size:
                p = self.affordance.pairs(dets[hand_idx], dets[obj_idx])
                hi, oi = np.nonzero(p >= self.affordance.min_probability)
                vals = p[hi, oi]
                order = np.argsort(-vals, kind="stable")
                for k in order.tolist():
                    h, o = int(hand_idx[hi[k]]), int(obj_idx[oi[k]])
                    a = actions[int(cid[o])]
                    assert a is not None
                    pv = float(vals[k])
                    affs.append(Affordance(h, o, pv, a))
                    if pv > probs.get(a, 0.0):
                        probs[a] = pv
        seen = bool(len(dets)) and bool(is_hand_cls[dets.class_id].any())
        obs = self.segmenter.step(probs, frame.timestamp_ns, frame.index, observed=seen)
        return ActivityUpdate(
            detections=dets,
            affordances=tuple(affs),
            observation=obs,
            evidence=self.segmenter.evidence,
            candidates=self.segmenter.candidates(),
            depth=dres,
            flags=frozenset(flags),
        )
