"""Hold evidence from tracks: the per-frame action probabilities that the segmenter accumulates (Eq. 2's Σ).

Without tracks (``HoldEvidence(tracking=False)``, the behaviour before issue 17) a frame's probability of
``Hold(c)`` is the best Eq. 1 probability of a hand with a box *labelled* ``c`` on that frame: one label
decides, and a cup that the detector calls ``bottle`` on half the frames splits its evidence between two
actions. With tracks (the default), :class:`HoldTracker` follows object boxes and hands across frames
(:class:`parc.perception.tracking.BoxTracker`) and, for each hand *h* and object track *o* under it:

- ``P = P_ho(Eq. 1) · w``, the pair's affordance, with ``w = coast_decay^missed`` for a track the detector
  missed on this frame (for up to ``coast`` frames its last box still stands under the hand: a cup hidden
  by the fingers for a few frames is still held);
- **class vote**: the track's class distribution ``s_c`` (its detector confidences summed per class over
  every frame it was seen) gives ``p(Hold(c)) = P · m · k · s_c / max_c' s_c'`` — the track's majority class
  gets the whole evidence (so the segmenter's thresholds act as before), the others in proportion; when the
  segment is decided, the segmenter re-weighs the actions of its tracks by their class votes over the
  tracks' whole lives (:meth:`HoldTracker.action_shares`): a cup called ``bottle`` for its first second
  and ``cup`` for the next two is one ``Hold(cup)``, and Eq. 2's predictions can settle a near tie between
  two classes of the same track;
- **known-ness** ``k = min(1, κ / known_confidence)``, κ the track's top class's mean confidence over
  every frame it was seen (a frame without that label counts 0): an object the detector knows is called the
  same with confidence on most frames (a mug: κ ≈ 0.85); one it does not know gets scattered low labels
  (a gooseneck kettle: ``knife`` 0.3, ``hot dog`` 0.35, ``cell phone`` 0.3 in turn, κ ≈ 0.2).
  ``known_confidence`` (0.5, twice the detectors' usual 0.25 threshold) is the κ at which a track counts as
  fully known; the known evidence is multiplied by ``k``. It needs a stream: ``k = 1`` on the first
  ``motion_window`` frames after a reset (a photograph is one frame: its decision is Eq. 1's alone); later,
  a new track is judged from its first frame;
- **motion agreement** ``m = exp(−½ (|Δh − Δo| / (motion_sigma · size_h))²)`` over the last
  ``motion_window`` frames (Δ: the centre's displacement; size: √(w·h) of the hand box): a held object moves
  with the hand; a hand that stirs, wipes or gestures over an object that stays put does not hold it.
  ``m = 1`` while either history is shorter (the first frames of a track) or the track coasts;
- **no known object**: ``p(∅) = unknown · P · min(1, (1 − m) + m·(1 − k) + m·k·u / max_c s_c)``, with
  ``u`` the share of the track's votes for classes that map to no action of the library: the part of the
  pair's evidence that no known object explains (the hand moves apart from the box, the detector does not
  know the box, or calls it something the library has no action for). ∅ (:data:`UNKNOWN_OBJECT`) competes with
  the actions inside the segment like any action, on the same scale (both are Eq. 1 probabilities times a
  share), so it wins exactly when the evidence is better explained by "the hand holds or handles something
  the detector does not know" than by any known object; a segment won by ∅ emits no observation
  (``ActivitySegmenter.rejected`` records it). ``unknown: 0`` turns the outcome off. ∅ is a hand's own
  outcome: it counts on a frame only for a hand whose ∅ evidence exceeds its best known-object evidence (one
  hand pours from a kettle, not a COCO class, while the other holds a mug: the mug's hold stands), and it
  competes inside a segment but never closes one (it is no new affordance of a known object).

Only tracks that have at least one vote for a class that maps to an action are candidates (a hand on a
table or on a person's sleeve is no evidence of anything).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError
from parc.perception.affordance import AffordanceModel
from parc.perception.fusion import UNKNOWN_OBJECT
from parc.perception.tracking import BoxTracker, Track
from parc.perception.types import Detections
from parc.registry import create_settings

__all__ = ["UNKNOWN_OBJECT", "HoldEvidence", "HoldTracker"]


@dataclass(frozen=True)
class HoldEvidence:
    """Settings of :class:`HoldTracker` (see the module docstring); ``tracking=False``: per-frame labels."""

    tracking: bool = True
    motion_window: int = 8
    motion_sigma: float = 0.5
    unknown: float = 1.0
    coast: int = 10
    coast_decay: float = 0.8
    iou: float = 0.3
    known_confidence: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.tracking, bool):
            msg = f"holds.tracking: expected true or false, found {self.tracking!r}"
            raise ConfigError(msg)
        for name in ("motion_window", "coast"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "motion_window" else 0):
                msg = f"holds.{name}: expected a whole number of frames ≥ {1 if name == 'motion_window' else 0}, found {v!r}"
                raise ConfigError(msg)
        if not (
            isinstance(self.motion_sigma, int | float) and self.motion_sigma > 0 and math.isfinite(self.motion_sigma)
        ):
            msg = f"holds.motion_sigma: expected a positive number (hand sizes), found {self.motion_sigma!r}"
            raise ConfigError(msg)
        for name in ("unknown", "coast_decay", "iou", "known_confidence"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v <= 1):
                msg = f"holds.{name}: expected a number in [0, 1], found {v!r}"
                raise ConfigError(msg)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, where: str = "holds") -> HoldEvidence:
        return create_settings(cls, d, where)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class HoldTracker:
    """Per-frame hold probabilities from object and hand tracks (see the module docstring)."""

    def __init__(self, settings: HoldEvidence, affordance: AffordanceModel) -> None:
        self.settings = settings
        self.affordance = affordance
        self.objects = BoxTracker(iou=settings.iou, max_missed=settings.coast, window=settings.motion_window)
        self.hands = BoxTracker(iou=settings.iou, max_missed=2, window=settings.motion_window)
        self._gone: dict[int, Track] = {}  # the last object tracks dropped (a segment may end after its track)
        self.frames = 0  # frames since the last reset

    def reset(self) -> None:
        self.objects.reset()
        self.hands.reset()
        self._gone = {}
        self.frames = 0

    def action_shares(
        self, track_ids: Collection[int], action_of: Callable[[str], str | None]
    ) -> list[dict[str, float]]:
        """Per object track, its class votes (summed over its whole life so far) per action, relative to its
        best action (which is 1): the segment-level vote the segmenter applies when it decides."""
        out: list[dict[str, float]] = []
        for tid in sorted(track_ids):
            t = self.objects.tracks.get(tid) or self._gone.get(tid)
            if t is None:
                continue
            votes: dict[str, float] = {}
            for c, v in t.votes.items():
                a = action_of(c)
                if a is not None:
                    votes[a] = votes.get(a, 0.0) + v
            top = max(votes.values(), default=0.0)
            if top > 0:
                out.append({a: v / top for a, v in votes.items()})
        return out

    def _agreement(self, hand: Track | None, obj: Track) -> float:
        k = self.settings.motion_window
        if hand is None or obj.missed:
            return 1.0
        dh, do = hand.displacement(k), obj.displacement(k)
        if dh is None or do is None:
            return 1.0
        rel = math.hypot(dh[0] - do[0], dh[1] - do[1]) / max(hand.size, 1.0)
        return math.exp(-0.5 * (rel / self.settings.motion_sigma) ** 2)

    def probabilities(
        self,
        dets: Detections,
        is_hand: npt.NDArray[np.bool_],
        action_of: Callable[[str], str | None],
    ) -> tuple[dict[str, float], npt.NDArray[np.int64], dict[str, int]]:
        """This frame's action probabilities (``UNKNOWN_OBJECT`` included), each row's object track id (−1 for
        hands and rows of no track) and, per action, the track that gave its probability. ``is_hand``: per row;
        ``action_of``: class name → action or None."""
        names = dets.names
        rows = np.arange(len(dets))
        hand_rows = rows[is_hand] if len(dets) else rows
        obj_rows = rows[~is_hand] if len(dets) else rows
        self.frames += 1
        track_of = np.full(len(dets), -1, np.int64)
        before = dict(self.objects.tracks)
        if len(obj_rows):
            track_of[obj_rows] = self.objects.update(
                dets.xyxy[obj_rows], [names[i] for i in obj_rows.tolist()], dets.confidence[obj_rows]
            )
        else:
            self.objects.update(np.zeros((0, 4)), [], np.zeros(0))
        for tid in set(before) - set(self.objects.tracks):
            self._gone[tid] = before[tid]
        while len(self._gone) > 64:
            del self._gone[next(iter(self._gone))]
        hand_ids = self.hands.update(dets.xyxy[hand_rows], ["hand"] * len(hand_rows), dets.confidence[hand_rows])
        probs: dict[str, float] = {}
        source: dict[str, int] = {}
        if not len(hand_rows):
            return probs, track_of, source
        cand: list[tuple[Track, npt.NDArray[np.float32], float]] = []  # (track, box, depth)
        for t in self.objects.tracks.values():
            shares = t.shares()
            if not any(action_of(c) is not None for c in shares):
                continue
            row = np.nonzero(track_of == t.id)[0]
            if len(row):
                r = int(row[0])
                d = float(dets.depth[r]) if dets.depth is not None else math.nan
                cand.append((t, dets.xyxy[r], d))
            elif t.missed <= self.settings.coast:
                cand.append((t, t.box.astype(np.float32), math.nan))
        if not cand:
            return probs, track_of, source
        objs = Detections(
            np.stack([c[1] for c in cand]),
            np.ones(len(cand)),
            np.zeros(len(cand), np.int64),
            ("object",),
            np.array([c[2] for c in cand], np.float32),
        )
        hands = dets[hand_rows]
        if hands.depth is None:
            hands = hands.with_depth(np.full(len(hands), np.nan, np.float32))
        pairs = self.affordance.pairs(hands, objs)
        s = self.settings
        unknown = 0.0
        for hi in range(len(hand_rows)):
            hand = self.hands.tracks.get(int(hand_ids[hi]))
            known_h = 0.0  # this hand's best known-object evidence
            unknown_h = 0.0  # and its no-known-object evidence
            for oi, (track, _, _) in enumerate(cand):
                p = float(pairs[hi, oi]) * (s.coast_decay**track.missed)
                if p < self.affordance.min_probability:
                    continue
                m = self._agreement(hand, track)
                shares = track.shares()
                top = max(shares.values())
                # how well the detector knows this track: its top class's mean confidence over the frames seen
                known = 1.0  # a stream too young to judge the detector by (a single photograph: one frame)
                if self.frames > s.motion_window:
                    known = min(1.0, max(track.votes.values()) / track.frames / s.known_confidence)
                unmapped = 0.0
                for c, share in shares.items():
                    a = action_of(c)
                    if a is None:
                        unmapped += share
                        continue
                    v = p * m * known * share / top
                    known_h = max(known_h, v)
                    if v > probs.get(a, 0.0):
                        probs[a] = v
                        source[a] = track.id
                if s.unknown > 0:
                    unexplained = (1.0 - m) + m * (1.0 - known) + m * known * unmapped / top
                    unknown_h = max(unknown_h, s.unknown * p * min(unexplained, 1.0))
            if unknown_h > known_h:  # ∅ is this hand's best explanation (another hand's hold is its own)
                unknown = max(unknown, unknown_h)
        if unknown > 0:
            probs[UNKNOWN_OBJECT] = min(unknown, 1.0)
        return probs, track_of, source
