"""Box tracks across frames: the same object (or hand) keeps its identity while it stays in view.

:class:`BoxTracker` associates each frame's boxes with the tracks of the previous frames, greedily by IoU
(best first; a pair counts when IoU ≥ ``iou``, or when the centres lie within ``centre`` × the smaller box's
size and the sizes differ by less than 2× — a small object moved fast by the hand overlaps its previous box
little, but a cup near the middle of a table is not the table). Association ignores the
class label: an object detector that calls the same red cup ``bottle`` on one frame and ``cup`` on the next
still sees one track. Boxes of one frame that overlap with IoU > ``same_box`` are one object seen under
several labels (class-aware NMS keeps both): they join one track with their scores summed per class.

Each track accumulates its **class votes** — the detector's confidence per class name, summed over the
frames it was seen (:meth:`Track.shares` normalises them) — and keeps its last centres (``window`` frames)
so that its recent motion can be compared with a hand's (:meth:`Track.displacement`). A track not matched
for more than ``max_missed`` frames in a row is dropped; while it is missed it *coasts* (its last box is
kept, :attr:`Track.missed` counts the frames).

>>> tr = BoxTracker()
>>> a = tr.update([[0, 0, 10, 10]], ["bottle"], [0.6])
>>> b = tr.update([[1, 0, 11, 10]], ["cup"], [0.9])
>>> int(a[0]) == int(b[0]), {k: round(v, 2) for k, v in tr.tracks[int(b[0])].shares().items()}
(True, {'bottle': 0.4, 'cup': 0.6})
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError

__all__ = ["BoxTracker", "Track", "iou_matrix"]


def iou_matrix(a: npt.NDArray[Any], b: npt.NDArray[Any]) -> npt.NDArray[np.float64]:
    """Na×Nb intersection over union of two sets of xyxy boxes."""
    a = np.asarray(a, np.float64).reshape(-1, 4)
    b = np.asarray(b, np.float64).reshape(-1, 4)
    iw = np.maximum(0.0, np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]))
    ih = np.maximum(0.0, np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]))
    inter = iw * ih
    aa = np.maximum(a[:, 2] - a[:, 0], 0) * np.maximum(a[:, 3] - a[:, 1], 0)
    ab = np.maximum(b[:, 2] - b[:, 0], 0) * np.maximum(b[:, 3] - b[:, 1], 0)
    union = aa[:, None] + ab[None, :] - inter
    return np.asarray(np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0), np.float64)


@dataclass
class Track:
    """One tracked box: its identity, last box, class votes and recent centres."""

    id: int
    box: npt.NDArray[np.float64]
    votes: dict[str, float] = field(default_factory=dict)  # class name → summed confidence
    frames: int = 0  # frames seen
    missed: int = 0  # frames in a row not seen (coasting)
    centres: deque[tuple[float, float]] = field(default_factory=lambda: deque(maxlen=8))

    @property
    def size(self) -> float:
        """√(w·h) of the last box (pixels)."""
        b = self.box
        return float(np.sqrt(max(b[2] - b[0], 1.0) * max(b[3] - b[1], 1.0)))

    def shares(self) -> dict[str, float]:
        """The class votes normalised to sum to 1 (the track's class distribution)."""
        total = sum(self.votes.values())
        return {c: v / total for c, v in self.votes.items()} if total > 0 else {}

    def displacement(self, frames: int) -> tuple[float, float] | None:
        """The centre's motion over the last ``frames`` frames seen (None with a shorter history)."""
        if frames < 1 or len(self.centres) <= frames:
            return None
        x1, y1 = self.centres[-1]
        x0, y0 = self.centres[-1 - frames]
        return x1 - x0, y1 - y0


class BoxTracker:
    """Greedy IoU / centre tracking of boxes, class-agnostic (see the module docstring)."""

    def __init__(
        self,
        *,
        iou: float = 0.3,
        centre: float = 0.5,
        same_box: float = 0.7,
        max_missed: int = 10,
        window: int = 8,
    ) -> None:
        for name, v in (("iou", iou), ("same_box", same_box)):
            if not (isinstance(v, int | float) and 0 < v <= 1):
                msg = f"tracking.{name}: expected a number in (0, 1], found {v!r}"
                raise ConfigError(msg)
        if not (isinstance(centre, int | float) and centre >= 0):
            msg = f"tracking.centre: expected a number ≥ 0 (box sizes), found {centre!r}"
            raise ConfigError(msg)
        for name, n in (("max_missed", max_missed), ("window", window)):
            if isinstance(n, bool) or not isinstance(n, int) or n < (0 if name == "max_missed" else 1):
                msg = f"tracking.{name}: expected a whole number ≥ {0 if name == 'max_missed' else 1}, found {n!r}"
                raise ConfigError(msg)
        self.iou = float(iou)
        self.centre = float(centre)
        self.same_box = float(same_box)
        self.max_missed = int(max_missed)
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self.tracks: dict[int, Track] = {}
        self._next = 0

    def _groups(self, xyxy: npt.NDArray[np.float64], conf: npt.NDArray[np.float64]) -> list[list[int]]:
        """Rows of one frame that are one object (IoU > same_box), the most confident row first."""
        if len(xyxy) == 1:
            return [[0]]
        order = np.argsort(-conf, kind="stable").tolist()
        ious = iou_matrix(xyxy, xyxy)
        taken: set[int] = set()
        groups: list[list[int]] = []
        for i in order:
            if i in taken:
                continue
            same = np.nonzero(ious[i] > self.same_box)[0].tolist()
            g = [i] + [j for j in same if j not in taken and j != i]
            taken.update(g)
            groups.append(g)
        return groups

    def update(self, xyxy: Any, names: Sequence[str], confidence: Any) -> npt.NDArray[np.int64]:
        """Associate this frame's boxes with the tracks; returns each row's track id."""
        boxes = np.asarray(xyxy, np.float64).reshape(-1, 4)
        conf = np.asarray(confidence, np.float64).reshape(-1)
        ids = np.full(len(boxes), -1, np.int64)
        groups = self._groups(boxes, conf) if len(boxes) else []
        heads = np.array([boxes[g[0]] for g in groups]).reshape(-1, 4)
        live = list(self.tracks.values())
        pairs: list[tuple[float, int, int]] = []
        if live and groups:
            tb = np.stack([t.box for t in live])
            ious = iou_matrix(heads, tb)
            hc = np.stack([(heads[:, 0] + heads[:, 2]) / 2, (heads[:, 1] + heads[:, 3]) / 2], 1)
            tc = np.stack([(tb[:, 0] + tb[:, 2]) / 2, (tb[:, 1] + tb[:, 3]) / 2], 1)
            dist = np.hypot(hc[:, None, 0] - tc[None, :, 0], hc[:, None, 1] - tc[None, :, 1])
            sizes = np.array([t.size for t in live])
            hs = np.sqrt(np.maximum(heads[:, 2] - heads[:, 0], 1.0) * np.maximum(heads[:, 3] - heads[:, 1], 1.0))
            ratio = hs[:, None] / sizes[None, :]
            # centres within `centre` × the smaller size, of boxes of similar size (a cup is never a table)
            near = (dist < self.centre * np.minimum(hs[:, None], sizes[None, :])) & (ratio > 0.5) & (ratio < 2.0)
            # IoU first; centre-only matches rank below any overlap, nearer first
            score = np.where(ious > 0, ious, -dist / np.maximum(sizes[None, :], 1.0) - 1.0)
            gis, tis = np.nonzero((ious >= self.iou) | near)
            pairs = [(float(score[g, t]), int(g), int(t)) for g, t in zip(gis.tolist(), tis.tolist(), strict=True)]
        pairs.sort(key=lambda p: -p[0])
        used_g: set[int] = set()
        used_t: set[int] = set()
        matched: dict[int, Track] = {}
        for _, gi, ti in pairs:
            if gi in used_g or ti in used_t:
                continue
            used_g.add(gi)
            used_t.add(ti)
            matched[gi] = live[ti]
        for gi, g in enumerate(groups):
            track = matched.get(gi)
            if track is None:
                track = Track(self._next, heads[gi].copy(), centres=deque(maxlen=self.window + 1))
                self.tracks[self._next] = track
                self._next += 1
            track.box = heads[gi].copy()
            track.missed = 0
            track.frames += 1
            per_class: dict[str, float] = {}
            for r in g:
                name = str(names[r])
                per_class[name] = max(per_class.get(name, 0.0), float(conf[r]))
            for name, c in per_class.items():
                track.votes[name] = track.votes.get(name, 0.0) + c
            b = track.box
            track.centres.append((float(b[0] + b[2]) / 2, float(b[1] + b[3]) / 2))
            ids[g] = track.id
        seen = {int(i) for i in ids.tolist() if i >= 0}
        for tid in list(self.tracks):
            if tid in seen:
                continue
            t = self.tracks[tid]
            t.missed += 1
            if t.missed > self.max_missed:
                del self.tracks[tid]
        return ids
