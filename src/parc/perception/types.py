"""Values passed between perception stages (the frame itself is :class:`parc.frames.Frame`): :class:`Detections`, :class:`Affordance`,
:class:`Observation`, the per-frame degraded-mode flags and :class:`PredictedActions` (what Eq. 2 fusion
needs from goal recognition, without importing it).

Conventions
- ``Frame.color`` is H×W×3 ``uint8`` in **BGR** order (OpenCV's order; sources convert on reading).
- ``Frame.depth`` is H×W, either ``uint16`` raw units with ``depth_scale`` metres per unit (RealSense:
  0.001, TUM: 0.0002) or ``float32`` metres (``depth_scale`` ignored). 0 or NaN means "no reading".
- Timestamps are integer nanoseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from parc.errors import PerceptionError

__all__ = [
    "FLAG_BAD_BOXES",
    "FLAG_DEPTH_ERROR",
    "FLAG_DEPTH_INVALID",
    "FLAG_NO_DEPTH",
    "FLAG_TIME_BACKWARDS",
    "Affordance",
    "Detections",
    "Observation",
    "PredictedActions",
]

# Degraded modes met on one frame (``ActivityUpdate.flags``, ``FrameResult.flags``).
FLAG_NO_DEPTH = "no_depth"  # the frame has no depth stream (or depth is off): colour-only affordances
FLAG_DEPTH_INVALID = "depth_invalid"  # no box got a valid depth reading: colour-only affordances
FLAG_DEPTH_ERROR = "depth_error"  # the depth stage failed on this frame: colour-only affordances
FLAG_BAD_BOXES = "bad_boxes"  # detections with non-finite or empty boxes were dropped
FLAG_TIME_BACKWARDS = "time_backwards"  # the frame's timestamp is before the previous one


def _arr(x: Any, dtype: Any, name: str, shape_tail: tuple[int, ...], n: int | None) -> npt.NDArray[Any]:
    a = np.asarray(x, dtype=dtype)
    if a.size == 0:
        a = a.reshape((0, *shape_tail))
    if a.shape[1:] != shape_tail or (n is not None and a.shape[0] != n):
        want = ("N" if n is None else str(n),) + tuple(str(s) for s in shape_tail)
        msg = f"Detections.{name}: expected shape ({', '.join(want)}), found {a.shape}"
        raise PerceptionError(msg)
    return a


@dataclass(frozen=True, eq=False)
class Detections:
    """Detections in one frame as column arrays (after *supervision*).

    ``xyxy`` (N×4 float32 pixels), ``confidence`` (N), ``class_id`` (N int), ``class_names`` (the
    detector's whole class list, indexed by ``class_id``), ``depth`` (N float32 metres, NaN unknown; set by
    the depth stage). Index with an integer array or a boolean mask.

    Optional hand columns (set by hand detectors such as ``mediapipe``; None when no detector gave them):
    ``keypoints`` (N×K×3 float32, each point ``(x, y, v)`` in pixels with ``v`` > 0 where the point exists;
    rows that have no keypoints, e.g. object boxes, are all zeros, never NaN — :attr:`has_keypoints` masks
    them) and ``handedness`` (N strings: ``"left"``, ``"right"``, or ``""`` for rows that are not hands).

    >>> d = Detections([[0, 0, 10, 10], [5, 5, 9, 9]], [0.9, 0.4], [0, 1], ("hand", "mug"))
    >>> len(d[d.confidence > 0.5]), d.names
    (1, ['hand', 'mug'])
    """

    xyxy: npt.NDArray[np.float32]
    confidence: npt.NDArray[np.float32]
    class_id: npt.NDArray[np.int64]
    class_names: tuple[str, ...] = ()
    depth: npt.NDArray[np.float32] | None = None
    keypoints: npt.NDArray[np.float32] | None = None
    handedness: npt.NDArray[np.str_] | None = None

    def __init__(
        self,
        xyxy: Any,
        confidence: Any,
        class_id: Any,
        class_names: Sequence[str] = (),
        depth: Any = None,
        *,
        keypoints: Any = None,
        handedness: Any = None,
    ) -> None:
        xy = _arr(xyxy, np.float32, "xyxy", (4,), None)
        n = xy.shape[0]
        object.__setattr__(self, "xyxy", xy)
        object.__setattr__(self, "confidence", _arr(confidence, np.float32, "confidence", (), n))
        cid = _arr(class_id, np.int64, "class_id", (), n)
        names = tuple(class_names)
        if names and n and (cid.min() < 0 or cid.max() >= len(names)):
            msg = f"Detections.class_id: expected ids in [0, {len(names)}), found {cid.min()}..{cid.max()}"
            raise PerceptionError(msg)
        object.__setattr__(self, "class_id", cid)
        object.__setattr__(self, "class_names", names)
        object.__setattr__(self, "depth", None if depth is None else _arr(depth, np.float32, "depth", (), n))
        kp = None
        if keypoints is not None:
            kp = np.asarray(keypoints, np.float32)
            if kp.ndim != 3 or kp.shape[0] != n or kp.shape[2] != 3:
                msg = f"Detections.keypoints: expected shape ({n}, K, 3), found {kp.shape}"
                raise PerceptionError(msg)
            if not np.isfinite(kp).all():
                msg = "Detections.keypoints: expected finite values (zeros for rows without keypoints), found NaN/inf"
                raise PerceptionError(msg)
        object.__setattr__(self, "keypoints", kp)
        hd = None if handedness is None else _arr(handedness, np.str_, "handedness", (), n)
        object.__setattr__(self, "handedness", hd)

    @classmethod
    def empty(cls, class_names: Sequence[str] = ()) -> Detections:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64), class_names)

    def __len__(self) -> int:
        return int(self.xyxy.shape[0])

    def __getitem__(self, index: Any) -> Detections:
        idx = np.asarray(index)
        if idx.dtype != bool:
            idx = np.atleast_1d(idx).astype(np.int64)
        d = None if self.depth is None else self.depth[idx]
        kp = None if self.keypoints is None else self.keypoints[idx]
        hd = None if self.handedness is None else self.handedness[idx]
        return Detections(
            self.xyxy[idx], self.confidence[idx], self.class_id[idx], self.class_names, d, keypoints=kp, handedness=hd
        )

    @property
    def names(self) -> list[str]:
        """Class name of each detection."""
        return [self.class_names[i] if self.class_names else str(i) for i in self.class_id.tolist()]

    @property
    def centers(self) -> npt.NDArray[np.float32]:
        """N×2 box centres (x, y)."""
        return np.stack([(self.xyxy[:, 0] + self.xyxy[:, 2]) / 2, (self.xyxy[:, 1] + self.xyxy[:, 3]) / 2], 1)

    @property
    def has_keypoints(self) -> npt.NDArray[np.bool_]:
        """N booleans: the row has at least one keypoint (all False without a keypoints column)."""
        if self.keypoints is None or self.keypoints.shape[1] == 0:
            return np.zeros(len(self), bool)
        return np.asarray((self.keypoints[:, :, 2] > 0).any(axis=1), bool)

    def with_depth(self, depth: Any) -> Detections:
        return Detections(
            self.xyxy,
            self.confidence,
            self.class_id,
            self.class_names,
            depth,
            keypoints=self.keypoints,
            handedness=self.handedness,
        )

    def split(self, hand_classes: Sequence[str]) -> tuple[Detections, Detections]:
        """(hands Hₜ, objects Oₜ) by class name."""
        hands = np.array([n in hand_classes for n in self.names], dtype=bool).reshape(-1)
        return self[hands], self[~hands]


@dataclass(frozen=True, slots=True)
class Observation:
    """An activity sent to goal recognition: a terminal symbol of the plan library over a time span.

    >>> Observation("Hold(mug)", 0, 10**9, 0.8).symbol
    'Hold(mug)'
    """

    symbol: str
    t_start_ns: int
    t_end_ns: int
    confidence: float = 1.0
    frame_start: int = -1
    frame_end: int = -1


@dataclass(frozen=True)
class Affordance:
    """A hand–object affordance: detection indices (into the frame's detections), its probability (Eq. 1)
    and the action symbol it stands for (e.g. ``Hold(mug)``)."""

    hand: int
    obj: int
    probability: float
    action: str = ""


@runtime_checkable
class PredictedActions(Protocol):
    """Anything carrying the goal recognizer's predicted next actions, most probable first, as
    ``(symbol, probability)`` pairs (a goal belief does). Perception reads only this attribute."""

    @property
    def next_actions(self) -> Sequence[tuple[str, float]]: ...
