"""Composite detectors: several detectors run on each frame, merged into one :class:`Detections`.

The usual one is an object detector plus a hand detector — ``darknet+mediapipe`` (the real-camera default:
COCO objects from Yolo-Fastest-XL, hands from MediaPipe), ``onnx+mediapipe``, ``marker+mediapipe``.

Settings scheme (the same in Python, YAML and on the command line)
- each part's settings under its name: ``create_detector("darknet+mediapipe", darknet={"input_size": 320},
  mediapipe={"model": "lite"})``; in YAML ``settings: {darknet: {input_size: 320}, mediapipe: {...}}``;
- or as dotted keys, ``{"darknet.input_size": 320}`` — what ``parc run --detector darknet+mediapipe
  --detector-setting darknet.input_size=320`` passes (both spellings may be mixed; dotted keys win);
- the composite's own settings without a prefix: ``overlap`` (IoU, 0.5), ``hand_regions``, ``hand_class``
  (``hand``), ``inside_hand`` (0.8) and ``parallel`` (False; True: the parts run at once, each in its own
  thread — OpenCV DNN, MediaPipe and LiteRT release the GIL — unless a part searches the others' boxes on
  this frame, as in image mode with ``hand_regions``; merging is the same either way. No gain measured on 2
  shared cores, where OpenCV DNN already uses both; meant for machines with more cores).

Merging: the class list is the parts' class lists joined in order, each name once (``hand`` from the hand
detector is not added again when the object model already has a ``hand`` class; the ids are remapped).
Where two parts report the same class, the **later** part wins: a box of that class from an earlier part
is dropped when it overlaps one of the later part's boxes of that class with IoU > ``overlap``, and kept
otherwise (so a hand the hand detector missed but the object model found still counts). Boxes of different
parts and classes never suppress each other. ``keypoints`` and ``handedness`` are kept for the rows that
have them (zeros / ``""`` for the others).

Parts of a hand seen as objects: an object detector trained without a hand class readily sees curled
fingers as a ``remote`` or a ``cell phone``, right inside the hand. An object box that lies more than
``inside_hand`` (area share) within a ``hand_class`` box and is smaller than that box is dropped as such
(``inside_hand: 1.0`` keeps everything). The price: an object entirely enclosed by the hand's box is lost —
it is then mostly hidden by the hand anyway.

``hand_regions`` (default ``["person"]``): classes of the earlier parts' boxes in which a later part that
can search regions (``mediapipe``) looks once more for hands, on single images only (never in video
tracking): a person far from the camera has hands too small for the palm detector on the whole frame.
``[]`` turns it off.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError
from parc.frames import Frame
from parc.perception.boxes import areas, intersections, iou
from parc.perception.types import Detections

__all__ = ["CompositeDetector", "create_composite", "split_settings"]

OWN_SETTINGS = ("overlap", "hand_regions", "hand_class", "inside_hand", "parallel")


def split_settings(
    parts: Sequence[str], settings: Mapping[str, Any]
) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Per-part settings and the composite's own from nested (``{"darknet": {...}}``) and dotted
    (``{"darknet.input_size": 320}``) keys."""
    per: dict[str, dict[str, Any]] = {p: {} for p in parts}
    own: dict[str, Any] = {}
    dotted: list[tuple[str, str, Any]] = []
    for key, value in settings.items():
        head, dot, rest = key.partition(".")
        if dot:
            if head not in per or not rest:
                msg = f"detector {'+'.join(parts)!r}: setting {key!r}: expected PART.KEY with PART one of {list(parts)}"
                raise ConfigError(msg)
            dotted.append((head, rest, value))
        elif key in per:
            if value is None:
                continue
            if not isinstance(value, Mapping):
                msg = f"detector {'+'.join(parts)!r}: setting {key!r}: expected a mapping of {key}'s settings, found {value!r}"
                raise ConfigError(msg)
            per[key].update({str(k): v for k, v in value.items()})
        elif key in OWN_SETTINGS:
            own[key] = value
        else:
            msg = (
                f"detector {'+'.join(parts)!r}: unknown setting {key!r}; expected one of {list(parts)} "
                f"(a part's settings), PART.KEY, or {list(OWN_SETTINGS)}"
            )
            raise ConfigError(msg)
    for head, rest, value in dotted:
        per[head][rest] = value
    return per, own


def create_composite(spec: str, create: Callable[..., Any], **settings: Any) -> CompositeDetector:
    """Build ``"a+b[+c…]"``, each part made by ``create(name, **its settings)`` (``create_detector``; passed
    in so that this module does not import the registry, which imports it). See the module docstring."""
    parts = [p.strip() for p in spec.split("+")]
    if len(parts) < 2 or any(not p for p in parts):
        msg = f"detector {spec!r}: expected NAME+NAME (e.g. darknet+mediapipe)"
        raise ConfigError(msg)
    if len(set(parts)) != len(parts):
        msg = f"detector {spec!r}: each detector may appear once"
        raise ConfigError(msg)
    per, own = split_settings(parts, settings)
    detectors = [create(p, **per[p]) for p in parts]
    return CompositeDetector(detectors, parts, **own)


class CompositeDetector:
    """Runs ``detectors`` in order and merges their detections (see the module docstring)."""

    def __init__(
        self,
        detectors: Sequence[Any],
        names: Sequence[str] | None = None,
        *,
        overlap: float = 0.5,
        hand_regions: Sequence[str] = ("person",),
        hand_class: str = "hand",
        inside_hand: float = 0.8,
        parallel: bool = False,
    ) -> None:
        if len(detectors) < 1:
            msg = "CompositeDetector: expected at least one detector"
            raise ConfigError(msg)
        if not (isinstance(overlap, int | float) and 0 < overlap <= 1):
            msg = f"composite.overlap: expected a number in (0, 1], found {overlap!r}"
            raise ConfigError(msg)
        if isinstance(hand_regions, str) or not all(isinstance(c, str) for c in hand_regions):
            msg = f"composite.hand_regions: expected a list of class names, found {hand_regions!r}"
            raise ConfigError(msg)
        if not (isinstance(inside_hand, int | float) and 0 < inside_hand <= 1):
            msg = f"composite.inside_hand: expected a number in (0, 1], found {inside_hand!r}"
            raise ConfigError(msg)
        self.parallel = bool(parallel)
        self._pool: Any = None
        self.hand_class = str(hand_class)
        self.inside_hand = float(inside_hand)
        self.detectors = list(detectors)
        self.part_names = list(names) if names is not None else [type(d).__name__ for d in detectors]
        self.overlap = float(overlap)
        self.hand_regions = tuple(hand_regions)
        classes: list[str] = []
        for d in self.detectors:
            for c in d.class_names:
                if c not in classes:
                    classes.append(c)
        self._names = tuple(classes)
        self.part_ms: dict[str, float] = {}  # part name → wall ms summed over the frames (mean_part_ms)
        self.frames_timed = 0
        self._remap = [np.array([classes.index(c) for c in d.class_names], np.int64) for d in self.detectors]

    @property
    def class_names(self) -> tuple[str, ...]:
        return self._names

    def reset(self) -> None:
        for d in self.detectors:
            if hasattr(d, "reset"):
                d.reset()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for d in self.detectors:
            if hasattr(d, "close"):
                d.close()

    def _needs_regions(self, frame: Frame) -> bool:
        """Whether a part will search the earlier parts' boxes on this frame (then the parts run in order)."""
        if not self.hand_regions:
            return False
        for det in self.detectors[1:]:
            if hasattr(det, "detect_regions"):
                tracks = getattr(det, "will_track", None)
                if tracks is None or not tracks(frame):
                    return True
        return False

    def mean_part_ms(self) -> dict[str, float]:
        """Mean wall ms per frame of each part (``{"darknet": …, "mediapipe": …}``) over the frames so far:
        what :func:`parc.pacing.rate_advice` reads to name the slowest part."""
        n = self.frames_timed
        return {k: v / n for k, v in self.part_ms.items()} if n else {}

    def _timed(self, i: int, frame: Frame) -> Detections:
        t = time.perf_counter()
        out: Detections = self.detectors[i].detect(frame)
        name = self.part_names[i]
        self.part_ms[name] = self.part_ms.get(name, 0.0) + (time.perf_counter() - t) * 1000.0
        return out

    def detect(self, frame: Frame) -> Detections:
        if self.parallel and len(self.detectors) > 1 and not self._needs_regions(frame):
            if self._pool is None:
                from concurrent.futures import ThreadPoolExecutor

                self._pool = ThreadPoolExecutor(len(self.detectors) - 1, thread_name_prefix="parc-detector")
            futures = [self._pool.submit(self._timed, i, frame) for i in range(1, len(self.detectors))]
            results = [self._timed(0, frame)] + [f.result() for f in futures]
        else:
            results = []
            for i, det in enumerate(self.detectors):
                regions = self._regions(results) if self.hand_regions and hasattr(det, "detect_regions") else None
                t = time.perf_counter()
                if regions is not None and len(regions):
                    results.append(det.detect_regions(frame, regions))
                else:
                    results.append(det.detect(frame))
                name = self.part_names[i]
                self.part_ms[name] = self.part_ms.get(name, 0.0) + (time.perf_counter() - t) * 1000.0
        self.frames_timed += 1
        for name, det, res in zip(self.part_names, self.detectors, results, strict=True):
            if res.class_names != tuple(det.class_names):
                msg = f"detector {name!r}: its detections' classes differ from its class_names"
                raise ConfigError(msg)
        return self.merge(results)

    def _regions(self, earlier: list[Detections]) -> npt.NDArray[np.float32]:
        boxes = [d.xyxy[np.isin(np.array(d.names, dtype=object), self.hand_regions)] for d in earlier if len(d)]
        return np.concatenate(boxes, 0) if boxes else np.zeros((0, 4), np.float32)

    def _drop_hand_parts(
        self, results: Sequence[Detections], ids: list[npt.NDArray[np.int64]], keep: list[npt.NDArray[np.bool_]]
    ) -> None:
        hid = self._names.index(self.hand_class)
        hands = np.concatenate([r.xyxy[(i == hid) & m] for r, i, m in zip(results, ids, keep, strict=True)], 0)
        if not len(hands):
            return
        h_area = areas(hands)[None]
        for r, i, m in zip(results, ids, keep, strict=True):
            obj = np.flatnonzero((i != hid) & m)
            if not obj.size:
                continue
            o_area = areas(r.xyxy[obj])[:, None]
            inner = intersections(r.xyxy[obj], hands)
            inside = (inner / np.maximum(o_area, 1e-12) > self.inside_hand) & (o_area < h_area)
            m[obj[inside.any(axis=1)]] = False

    def merge(self, results: Sequence[Detections]) -> Detections:
        """One :class:`Detections` over the merged class list from each part's detections (in part order)."""
        ids = [self._remap[i][r.class_id] for i, r in enumerate(results)]
        keep = [np.ones(len(r), bool) for r in results]
        for i, r in enumerate(results):  # a later part wins for a class both report
            for j in range(i + 1, len(results)):
                later = results[j]
                for c in set(ids[i].tolist()) & set(ids[j].tolist()):
                    a = np.flatnonzero(ids[i] == c)
                    b = later.xyxy[ids[j] == c]
                    overlap = iou(r.xyxy[a], b)
                    best = overlap.max(axis=1) if overlap.shape[1] else np.zeros(len(a))
                    keep[i][a[best > self.overlap]] = False
        if self.inside_hand < 1 and self.hand_class in self._names:
            self._drop_hand_parts(results, ids, keep)
        k = max((r.keypoints.shape[1] for r in results if r.keypoints is not None), default=0)
        any_kp = any(r.keypoints is not None for r in results)
        any_hd = any(r.handedness is not None for r in results)
        xyxy, conf, cid, kps, hds = [], [], [], [], []
        for r, m, rid in zip(results, keep, ids, strict=True):
            xyxy.append(r.xyxy[m])
            conf.append(r.confidence[m])
            cid.append(rid[m])
            kp = np.zeros((int(m.sum()), k, 3), np.float32)
            if r.keypoints is not None:
                kp[:, : r.keypoints.shape[1]] = r.keypoints[m]
            kps.append(kp)
            hds.append(r.handedness[m] if r.handedness is not None else np.full(int(m.sum()), "", "<U5"))
        return Detections(
            np.concatenate(xyxy, 0),
            np.concatenate(conf, 0),
            np.concatenate(cid, 0),
            self._names,
            keypoints=np.concatenate(kps, 0) if any_kp else None,
            handedness=np.concatenate(hds, 0) if any_hd else None,
        )
