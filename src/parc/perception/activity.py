"""Activity recognition: per frame depth (Alg. 1) → affordances (Eq. 1) → segmentation → fusion (Eq. 2).

:class:`ActivityRecognizer` is the stage the pipeline calls::

    rec = ActivityRecognizer(mapping, symbols=library.terminals)
    for frame in source:
        dets = detector.detect(frame)
        up = rec.update(frame, dets)             # ActivityUpdate(affordances, observation | None, …)
        if up.observation is not None:
            belief = recognizer.observe(up.observation.symbol, time_ns=up.observation.t_end_ns)
            rec.set_predictions(belief)          # the feedback loop of Eq. 2 (anything with .next_actions)
    last = rec.flush()                            # close a segment still open at the end of the stream

``update`` runs the depth stage itself; a caller that times the stages apart (the pipeline) calls
``m = rec.measure_depth(frame, dets)`` and then ``rec.update(frame, dets, depth=m)``: Algorithm 1 runs once,
with this recognizer's settings, and its flags (``depth_invalid``, …) reach the update.

The parts live in their own modules: Algorithm 1 in :mod:`parc.perception.depth`, Eq. 1 in
:mod:`parc.perception.affordance`, segmentation in :mod:`parc.perception.segmentation`, Eq. 2 in
:mod:`parc.perception.fusion` (their names are re-exported here).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError, PerceptionError
from parc.frames import Frame
from parc.perception.affordance import AffordanceModel
from parc.perception.depth import DepthFeatures, DepthMeasurement, DepthResult, measure_depth
from parc.perception.fusion import Fusion
from parc.perception.holds import HoldEvidence, HoldTracker
from parc.perception.mapping import ActionMapping
from parc.perception.segmentation import ActivitySegmenter, SegmenterConfig
from parc.perception.types import FLAG_TIME_BACKWARDS, Affordance, Detections, Observation, PredictedActions

# the FLAG_* names are perception's types (parc.perception.types), not re-exported here
__all__ = [
    "ActivityRecognizer",
    "ActivitySegmenter",
    "ActivityUpdate",
    "Fusion",
    "HoldEvidence",
    "SegmenterConfig",
]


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
    or a float λ; ``symbols``: when given (the plan library's terminals), only these actions are recognised;
    ``holds``: a :class:`HoldEvidence` or dict (object tracks, class votes, motion agreement, the "no known
    object" outcome: :mod:`parc.perception.holds`; ``False``: the per-frame labels of earlier versions).

    >>> import numpy as np
    >>> from parc.frames import Frame
    >>> from parc.perception.types import Detections
    >>> rec = ActivityRecognizer(ActionMapping(hands=("hand",)))
    >>> img = np.zeros((48, 64, 3), np.uint8)
    >>> near = Detections([[0, 0, 10, 10], [5, 5, 15, 15]], [1, 1], [0, 1], ("hand", "mug"))  # a quarter covered
    >>> far = Detections([[0, 0, 10, 10], [40, 30, 60, 45]], [1, 1], [0, 1], ("hand", "mug"))
    >>> ns = 1_000_000_000 // 30  # 30 frames per second: the segmenter's durations are in seconds
    >>> ups = [rec.update(Frame(img, timestamp_ns=t * ns, index=t), near if 3 <= t < 15 else far) for t in range(30)]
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
        holds: HoldEvidence | Mapping[str, Any] | bool | None = None,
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
        if holds is None or holds is True:
            hold_cfg = HoldEvidence()
        elif holds is False:
            hold_cfg = HoldEvidence(tracking=False)
        elif isinstance(holds, HoldEvidence):
            hold_cfg = holds
        elif isinstance(holds, Mapping):
            hold_cfg = HoldEvidence.from_dict(holds)
        else:
            msg = f"holds: expected HoldEvidence, a mapping of its settings, True or False, found {holds!r}"
            raise ConfigError(msg)
        self.holds = hold_cfg
        self.tracker = HoldTracker(hold_cfg, self.affordance) if hold_cfg.tracking else None
        if self.tracker is not None:
            tracker = self.tracker
            self.segmenter.revote = lambda ids: tracker.action_shares(ids, self._action_of)
        self._class_cache: tuple[tuple[str, ...], npt.NDArray[np.bool_], list[str | None]] | None = None
        self._action_cache: dict[str, str | None] = {}
        self._last_t: int | None = None

    # -- feedback loop -------------------------------------------------------------------------------------
    def set_predictions(
        self, next_actions: PredictedActions | Mapping[str, float] | Iterable[tuple[str, float]] | None
    ) -> None:
        """The goal recognizer's predicted next actions, used by Eq. 2 fusion: a goal belief (anything with
        ``next_actions``), a mapping symbol → probability or ``(symbol, probability)`` pairs."""
        if next_actions is None:
            preds: dict[str, float] = {}
        elif isinstance(next_actions, PredictedActions):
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
        if self.tracker is not None:
            self.tracker.reset()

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

    def _action_of(self, name: str) -> str | None:
        """The library action a class name stands for (None: a hand, unmapped, or not a library symbol)."""
        if name in self._action_cache:
            return self._action_cache[name]
        a = None if self.mapping.is_hand(name) else self.mapping.action_for(name)
        out = None if a is None or (self.symbols is not None and a not in self.symbols) else a
        self._action_cache[name] = out
        return out

    def measure_depth(self, frame: Frame, detections: Detections) -> DepthMeasurement:
        """The depth stage with this recognizer's Algorithm 1 settings (``depth=False``: none); never raises.
        Hand the result to :meth:`update` (``depth=``) to time the stages apart without running it twice."""
        return measure_depth(self.depth, frame, detections)

    def update(self, frame: Frame, detections: Detections, *, depth: DepthMeasurement | None = None) -> ActivityUpdate:
        """Process one frame with its detections (never raises on a bad frame: see ``ActivityUpdate.flags``).

        ``depth``: the depth stage's result on these very ``detections`` (:meth:`measure_depth`); without it
        the depth stage runs here.
        """
        if depth is None:
            depth = self.measure_depth(frame, detections)
        elif depth.input is not detections:
            msg = "ActivityRecognizer.update: expected the depth measured on these detections, found another's"
            raise PerceptionError(msg)
        flags: set[str] = set(depth.flags)
        dets = depth.detections
        dres = depth.result
        if self._last_t is not None and frame.timestamp_ns < self._last_t:
            flags.add(FLAG_TIME_BACKWARDS)
        self._last_t = frame.timestamp_ns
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
        sources: dict[str, int] | None = None
        if self.tracker is not None:  # the evidence of tracks: class votes, motion, no known object (holds.py)
            is_hand = is_hand_cls[dets.class_id] if len(dets) else np.zeros(0, bool)
            probs, _, sources = self.tracker.probabilities(dets, is_hand, self._action_of)
        obs = self.segmenter.step(probs, frame.timestamp_ns, frame.index, observed=seen, sources=sources)
        return ActivityUpdate(
            detections=dets,
            affordances=tuple(affs),
            observation=obs,
            evidence=self.segmenter.evidence,
            candidates=self.segmenter.candidates(),
            depth=dres,
            flags=frozenset(flags),
        )
