"""Colour-marker detection in HSV — the embedded detector (no weights), as in the paper's coloured-ball experiment.

Each class is an HSV range (OpenCV's 8-bit convention: H in 0..179, S and V in 0..255; a range whose
``hsv_low`` hue is above its ``hsv_high`` hue wraps around red). The colour image is subsampled by
``downscale`` (every n-th pixel of every n-th row), converted to HSV, thresholded per class, and split into
8-connected components; components smaller than ``min_area`` (full-resolution pixels) are dropped and the
boxes are scaled back to full resolution. ``confidence`` is the share of the box's pixels inside the
colour range (1 for a solid axis-aligned rectangle, ≈0.79 for a disc).

Uses OpenCV when installed (``backend="auto"``), otherwise a pure-numpy path with the same results.

>>> import numpy as np
>>> from parc.frames import Frame
>>> img = np.zeros((480, 640, 3), np.uint8); img[100:200, 300:380] = (0, 0, 255)  # a red square (BGR)
>>> det = MarkerDetector.from_colors({"ball": (0, 0, 255)})
>>> d = det.detect(Frame(img))
>>> d.names, d.xyxy.tolist()
(['ball'], [[300.0, 100.0, 380.0, 200.0]])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError
from parc.frames import Frame
from parc.perception.detectors.base import register_detector
from parc.perception.types import Detections

__all__ = ["DEFAULT_MARKERS", "MarkerClass", "MarkerDetector", "bgr_to_hsv"]

HSV = tuple[int, int, int]


def bgr_to_hsv(bgr: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """BGR uint8 (…×3) → HSV uint8 in OpenCV's 8-bit convention (H 0..179), pure numpy."""
    a = bgr.astype(np.float32)
    b, g, r = a[..., 0], a[..., 1], a[..., 2]
    v = np.maximum(np.maximum(r, g), b)
    mn = np.minimum(np.minimum(r, g), b)
    diff = v - mn
    s = np.where(v > 0, diff * 255.0 / np.maximum(v, 1e-6), 0.0)
    dz = np.maximum(diff, 1e-6)
    h = np.where(
        v == r, 60.0 * (g - b) / dz, np.where(v == g, 120.0 + 60.0 * (b - r) / dz, 240.0 + 60.0 * (r - g) / dz)
    )
    h = np.where(diff == 0, 0.0, h)
    h = np.where(h < 0, h + 360.0, h)
    out = np.empty(bgr.shape, np.uint8)
    out[..., 0] = np.rint(h / 2.0).astype(np.int32) % 180
    out[..., 1] = np.clip(np.rint(s), 0, 255)
    out[..., 2] = v
    return out


@dataclass(frozen=True)
class MarkerClass:
    """One marker colour: class ``name``, inclusive HSV range, minimum area in full-resolution pixels."""

    name: str
    hsv_low: HSV
    hsv_high: HSV
    min_area: int = 150

    def __post_init__(self) -> None:
        for field_name in ("hsv_low", "hsv_high"):
            v = tuple(int(x) for x in getattr(self, field_name))
            ok = len(v) == 3 and 0 <= v[0] <= 179 and all(0 <= x <= 255 for x in v[1:])
            if not ok:
                msg = f"MarkerClass {self.name!r}.{field_name}: expected (H 0..179, S 0..255, V 0..255), found {getattr(self, field_name)!r}"
                raise ConfigError(msg)
            object.__setattr__(self, field_name, v)
        for i, ch in ((1, "S"), (2, "V")):
            if self.hsv_low[i] > self.hsv_high[i]:
                msg = f"MarkerClass {self.name!r}: expected hsv_low {ch} ≤ hsv_high {ch}, found {self.hsv_low[i]} > {self.hsv_high[i]}"
                raise ConfigError(msg)
        if self.min_area < 1:
            msg = f"MarkerClass {self.name!r}.min_area: expected ≥ 1 pixel, found {self.min_area}"
            raise ConfigError(msg)

    @classmethod
    def from_bgr(
        cls, name: str, bgr: Sequence[int], *, tolerance: int | Sequence[int] = (10, 70, 70), min_area: int = 150
    ) -> MarkerClass:
        """The HSV range around a drawn BGR colour, ± ``tolerance`` (H, S, V; one int = the same for all three,
        hue then capped at 15). Colours with little saturation (grey, white, black: S < 40) accept any hue."""
        tol = _tolerance(tolerance)
        px = np.asarray(bgr, dtype=np.int64).reshape(-1)
        if px.size != 3 or px.min() < 0 or px.max() > 255:
            msg = f"marker colour {name!r}: expected a (B, G, R) triple of 0..255, found {bgr!r}"
            raise ConfigError(msg)
        h, s, v = (int(x) for x in bgr_to_hsv(px.astype(np.uint8).reshape(1, 1, 3))[0, 0])
        if s < 40:
            lo_h, hi_h = 0, 179
        else:
            lo_h, hi_h = (h - tol[0]) % 180, (h + tol[0]) % 180
        lo = (lo_h, max(0, s - tol[1]), max(0, v - tol[2]))
        hi = (hi_h, min(255, s + tol[1]), min(255, v + tol[2]))
        return cls(name, lo, hi, min_area)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, where: str = "marker") -> MarkerClass:
        try:
            if "bgr" in d or "color" in d:
                tol = d.get("tolerance", (10, 70, 70))
                return cls.from_bgr(
                    str(d["name"]), d.get("bgr", d.get("color")), tolerance=tol, min_area=int(d.get("min_area", 150))
                )
            return cls(str(d["name"]), tuple(d["hsv_low"]), tuple(d["hsv_high"]), int(d.get("min_area", 150)))  # type: ignore[arg-type]
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, ConfigError):
                raise
            msg = f"{where}: expected {{name, hsv_low, hsv_high[, min_area]}} or {{name, bgr[, tolerance, min_area]}}, found {dict(d)!r}"
            raise ConfigError(msg) from err

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "hsv_low": list(self.hsv_low),
            "hsv_high": list(self.hsv_high),
            "min_area": self.min_area,
        }


def _tolerance(t: int | Sequence[int]) -> tuple[int, int, int]:
    if isinstance(t, int | np.integer):
        return (min(int(t), 15), int(t), int(t))
    vals = tuple(int(x) for x in t)
    if len(vals) != 3 or min(vals) < 0:
        msg = f"marker tolerance: expected an int or (H, S, V) non-negative ints, found {t!r}"
        raise ConfigError(msg)
    return vals  # type: ignore[return-value]


# The paper's coloured-ball experiment (blue, red, orange, green, yellow balls) and a skin-tone hand.
DEFAULT_MARKERS: tuple[MarkerClass, ...] = (
    MarkerClass("blue", (100, 120, 60), (125, 255, 255)),
    MarkerClass("red", (172, 130, 70), (5, 255, 255)),
    MarkerClass("orange", (8, 150, 120), (18, 255, 255)),
    MarkerClass("green", (40, 90, 50), (80, 255, 255)),
    MarkerClass("yellow", (22, 120, 120), (34, 255, 255)),
    MarkerClass("hand", (0, 40, 80), (20, 160, 255), min_area=600),
)


def _runs_components(mask: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.int64], int, npt.NDArray[np.int64]]:
    """8-connected components by row runs + union-find. Returns (stats N×5 [x0, y0, x1, y1, count], n, _)."""
    rows_any = mask.any(axis=1)
    if not rows_any.any():
        return np.zeros((0, 5), np.int64), 0, np.zeros(0, np.int64)
    ry = np.flatnonzero(rows_any)
    cx = np.flatnonzero(mask[ry[0] : ry[-1] + 1].any(axis=0))
    y_off, x_off = int(ry[0]), int(cx[0])
    crop = mask[ry[0] : ry[-1] + 1, cx[0] : cx[-1] + 1]  # work on the bounding box of the mask only
    h, w = crop.shape
    padded = np.zeros((h, w + 2), np.int8)
    padded[:, 1:-1] = crop
    d = np.diff(padded, axis=1)
    flat = np.flatnonzero(d)
    sign = d.reshape(-1)[flat]
    sr, sc = np.divmod(flat[sign == 1], w + 1)
    ec = flat[sign == -1] % (w + 1)  # same row-major order as the starts
    nruns = int(sr.size)
    parent = list(range(nruns))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    rows = sr.tolist()
    starts = sc.tolist()
    ends = ec.tolist()  # exclusive
    row_begin = np.searchsorted(sr, np.arange(h + 1)).tolist()
    for r in sorted(set(rows)):  # only rows with runs whose previous row has runs too
        if r == 0 or row_begin[r - 1] == row_begin[r]:
            continue
        a0, a1 = row_begin[r - 1], row_begin[r]
        b0, b1 = row_begin[r], row_begin[r + 1]
        i, j = a0, b0
        while i < a1 and j < b1:
            # 8-connectivity: runs touch if [s, e) ranges overlap when widened by one pixel
            if starts[i] <= ends[j] and starts[j] <= ends[i]:
                ri, rj = find(i), find(j)
                if ri != rj:
                    parent[rj] = ri
            if ends[i] < ends[j]:
                i += 1
            else:
                j += 1
    roots = np.fromiter((find(k) for k in range(nruns)), np.int64, nruns)
    uniq, lab = np.unique(roots, return_inverse=True)
    n = int(uniq.size)
    r_arr = np.asarray(rows, np.int64)
    s_arr = np.asarray(starts, np.int64)
    e_arr = np.asarray(ends, np.int64)
    stats = np.empty((n, 5), np.int64)
    stats[:, 0] = np.iinfo(np.int64).max
    stats[:, 1] = np.iinfo(np.int64).max
    stats[:, 2] = -1
    stats[:, 3] = -1
    np.minimum.at(stats[:, 0], lab, s_arr)
    np.minimum.at(stats[:, 1], lab, r_arr)
    np.maximum.at(stats[:, 2], lab, e_arr)  # exclusive
    np.maximum.at(stats[:, 3], lab, r_arr + 1)  # exclusive
    stats[:, 4] = np.bincount(lab, weights=(e_arr - s_arr), minlength=n).astype(np.int64)
    stats[:, [0, 2]] += x_off
    stats[:, [1, 3]] += y_off
    return stats, n, lab


@register_detector("marker")
class MarkerDetector:
    """HSV colour-marker detector (see the module docstring).

    ``classes``: :class:`MarkerClass` entries (or dicts, see :meth:`MarkerClass.from_dict`); ``colors``: a
    ``{class: (B, G, R)}`` mapping turned into classes with ``tolerance`` (both may be given; default:
    :data:`DEFAULT_MARKERS`). ``downscale``: subsampling step (4 → 160×120 for 640×480). ``max_per_class``:
    keep only the largest components of each class. ``backend``: ``auto`` | ``cv2`` | ``numpy``.
    """

    def __init__(
        self,
        classes: Sequence[MarkerClass | Mapping[str, Any]] | None = None,
        *,
        colors: Mapping[str, Sequence[int]] | None = None,
        tolerance: int | Sequence[int] = (10, 70, 70),
        min_area: int | None = None,
        downscale: int = 4,
        max_per_class: int | None = None,
        confidence_threshold: float = 0.0,
        backend: str = "auto",
    ) -> None:
        cls_list: list[MarkerClass] = []
        for i, c in enumerate(classes or ()):
            cls_list.append(c if isinstance(c, MarkerClass) else MarkerClass.from_dict(c, where=f"marker.classes[{i}]"))
        for name, bgr in (colors or {}).items():
            cls_list.append(MarkerClass.from_bgr(name, bgr, tolerance=tolerance, min_area=min_area or 150))
        if classes is None and colors is None:
            cls_list = list(DEFAULT_MARKERS)
        if not cls_list:
            msg = "marker detector: expected at least one marker class, found none"
            raise ConfigError(msg)
        if min_area is not None:
            cls_list = [MarkerClass(c.name, c.hsv_low, c.hsv_high, int(min_area)) for c in cls_list]
        if int(downscale) < 1:
            msg = f"marker detector.downscale: expected an integer ≥ 1, found {downscale!r}"
            raise ConfigError(msg)
        if backend not in ("auto", "cv2", "numpy"):
            msg = f"marker detector.backend: expected 'auto', 'cv2' or 'numpy', found {backend!r}"
            raise ConfigError(msg)
        self.markers: tuple[MarkerClass, ...] = tuple(cls_list)
        names: list[str] = []
        for c in cls_list:  # several ranges may share one class name (e.g. a two-tone glove)
            if c.name not in names:
                names.append(c.name)
        self._names = tuple(names)
        self._cid = [names.index(c.name) for c in cls_list]
        self.downscale = int(downscale)
        self.max_per_class = None if max_per_class is None else int(max_per_class)  # a count (TypeError otherwise)
        self.confidence_threshold = float(confidence_threshold)
        self._cv2: Any = None
        if backend in ("auto", "cv2"):
            try:
                import cv2

                self._cv2 = cv2
            except ImportError:
                if backend == "cv2":
                    from parc.errors import require

                    require("cv2", "vision")
        self.backend = "cv2" if self._cv2 is not None else "numpy"
        # numpy path: one bit per marker range in three lookup tables (H, S, V), so one pass masks all classes
        if len(self.markers) <= 64:
            lut = tuple(np.zeros(n, np.uint64) for n in (180, 256, 256))
            for k, m in enumerate(self.markers):
                bit = np.uint64(1) << np.uint64(k)
                lo, hi = m.hsv_low, m.hsv_high
                hue = np.zeros(180, bool)
                if lo[0] <= hi[0]:
                    hue[lo[0] : hi[0] + 1] = True
                else:
                    hue[lo[0] :] = True
                    hue[: hi[0] + 1] = True
                lut[0][hue] |= bit
                lut[1][lo[1] : hi[1] + 1] |= bit
                lut[2][lo[2] : hi[2] + 1] |= bit
            self._lut: tuple[npt.NDArray[np.uint64], ...] | None = lut
        else:
            self._lut = None

    @classmethod
    def from_colors(
        cls,
        colors: Mapping[str, Sequence[int]],
        *,
        tolerance: int | Sequence[int] = (10, 70, 70),
        min_area: int = 150,
        **settings: Any,
    ) -> MarkerDetector:
        """A detector for solid colours drawn as BGR triples: ``{"mug": (b, g, r), "hand": (…)}``."""
        return cls(colors=colors, tolerance=tolerance, min_area=min_area, **settings)

    @property
    def class_names(self) -> tuple[str, ...]:
        return self._names

    def to_dict(self) -> dict[str, Any]:
        return {
            "classes": [c.to_dict() for c in self.markers],
            "downscale": self.downscale,
            "max_per_class": self.max_per_class,
        }

    def _mask(self, hsv: npt.NDArray[np.uint8], m: MarkerClass) -> npt.NDArray[np.bool_]:
        h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
        ok = (s >= m.hsv_low[1]) & (s <= m.hsv_high[1]) & (v >= m.hsv_low[2]) & (v <= m.hsv_high[2])
        lo, hi = m.hsv_low[0], m.hsv_high[0]
        if lo <= hi:
            if lo > 0 or hi < 179:
                ok &= (h >= lo) & (h <= hi)
        else:
            ok &= (h >= lo) | (h <= hi)
        return ok

    def detect(self, frame: Frame) -> Detections:
        step = self.downscale
        small = frame.color[::step, ::step]
        height, width = frame.color.shape[:2]
        cv2 = self._cv2
        boxes: list[npt.NDArray[np.float32]] = []
        confs: list[npt.NDArray[np.float32]] = []
        cids: list[npt.NDArray[np.int64]] = []
        hsv = cv2.cvtColor(np.ascontiguousarray(small), cv2.COLOR_BGR2HSV) if cv2 is not None else bgr_to_hsv(small)
        bits = None
        if cv2 is None and self._lut is not None:
            bits = self._lut[0][hsv[..., 0]] & self._lut[1][hsv[..., 1]] & self._lut[2][hsv[..., 2]]
        for k, (m, cid) in enumerate(zip(self.markers, self._cid, strict=True)):
            if cv2 is not None:
                lo, hi = m.hsv_low, m.hsv_high
                if lo[0] <= hi[0]:
                    mask = cv2.inRange(hsv, lo, hi)
                else:
                    mask = cv2.inRange(hsv, lo, (179, hi[1], hi[2])) | cv2.inRange(hsv, (0, lo[1], lo[2]), hi)
                n, _, st, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
                st = st[1:n].astype(np.int64)
                stats = np.stack([st[:, 0], st[:, 1], st[:, 0] + st[:, 2], st[:, 1] + st[:, 3], st[:, 4]], 1)
            else:
                mask = self._mask(hsv, m) if bits is None else (bits & (np.uint64(1) << np.uint64(k))) != 0
                if not mask.any():
                    continue
                stats, _, _ = _runs_components(mask)
            if stats.shape[0] == 0:
                continue
            area = stats[:, 4] * step * step
            stats = stats[area >= m.min_area]
            if stats.shape[0] == 0:
                continue
            if self.max_per_class is not None:
                stats = stats[np.argsort(-stats[:, 4], kind="stable")[: self.max_per_class]]
            cells = (stats[:, 2] - stats[:, 0]) * (stats[:, 3] - stats[:, 1])
            conf = (stats[:, 4] / np.maximum(cells, 1)).astype(np.float32)
            xyxy = np.stack(
                [
                    stats[:, 0] * step,
                    stats[:, 1] * step,
                    np.minimum(stats[:, 2] * step, width),
                    np.minimum(stats[:, 3] * step, height),
                ],
                1,
            ).astype(np.float32)
            boxes.append(xyxy)
            confs.append(conf)
            cids.append(np.full(len(conf), cid, np.int64))
        if not boxes:
            return Detections.empty(self._names)
        det = Detections(np.concatenate(boxes), np.concatenate(confs), np.concatenate(cids), self._names)
        if self.confidence_threshold > 0:
            det = det[det.confidence >= self.confidence_threshold]
        return det
