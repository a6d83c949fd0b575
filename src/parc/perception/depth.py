"""Depth features — the paper's Algorithm 1 ("depth mean clustering").

For every box: split the box's depth into a ``grid`` of cells, take the centre cell as reference, drop every
cell whose depth differs from the reference by more than ``threshold_m`` **metres**, ignore cells without
readings, and return the mean depth of the readings in the kept cells (with the kept-cell mask, for
visualisation). A box without any valid reading gets NaN ("unknown"), never 0.

Vectorised over all boxes at once: each box is sampled on a regular lattice of ``grid × samples_per_cell``
points per axis (the nearest pixel of each lattice point; boxes smaller than the lattice are sampled at every
pixel, repeats included), so the cost does not depend on the box sizes. A cell's depth is the median of its
valid samples (robust for cells straddling an object's edge); the box's depth is the mean of the kept
cells' depths weighted by their numbers of valid samples. Boxes partly outside the frame are clipped; boxes entirely outside get NaN.

Per frame, :func:`measure_depth` is the depth *stage*: it drops unusable boxes, runs Algorithm 1 and records
the degraded modes met (``bad_boxes``, ``no_depth``, ``depth_invalid``, ``depth_error``) in a
:class:`DepthMeasurement` that the activity stage consumes as is (the pipeline times the two stages apart).

Readings: ``uint16`` depth × ``depth_scale`` (0 = no reading) or float metres (0, negative or NaN = no
reading). When the centre cell has no valid reading, the reference is the median of the box's valid cells.

>>> import numpy as np
>>> from parc.frames import Frame
>>> from parc.perception.types import Detections
>>> depth = np.full((100, 100), 2.5, np.float32); depth[40:60, 40:60] = 1.0   # object in front of a wall
>>> f = Frame(np.zeros((100, 100, 3), np.uint8), depth)
>>> r = depth_features(f, Detections([[30, 30, 70, 70]], [1.0], [0]))
>>> round(float(r.depth[0]), 3)
1.0
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError, PerceptionError
from parc.frames import Frame
from parc.perception.types import FLAG_BAD_BOXES, FLAG_DEPTH_ERROR, FLAG_DEPTH_INVALID, FLAG_NO_DEPTH, Detections

__all__ = ["DepthFeatures", "DepthMeasurement", "DepthResult", "depth_features", "measure_depth"]


@dataclass(frozen=True, eq=False)
class DepthResult:
    """Per box: ``depth`` (N, metres, NaN = unknown), ``cell_depth`` (N×gy×gx, NaN = no reading),
    ``kept`` (N×gy×gx cells used for the mean), ``reference`` (N, the reference cell's depth) and the
    clipped integer ``boxes`` (N×4, xyxy) the cells were taken from."""

    depth: npt.NDArray[np.float32]
    cell_depth: npt.NDArray[np.float32]
    kept: npt.NDArray[np.bool_]
    reference: npt.NDArray[np.float32]
    boxes: npt.NDArray[np.int64]

    @property
    def known(self) -> npt.NDArray[np.bool_]:
        return np.isfinite(self.depth)

    def cell_boxes(self) -> npt.NDArray[np.float32]:
        """N×gy×gx×4 pixel rectangles (xyxy) of every cell, for drawing the kept / dropped cells."""
        n, gy, gx = self.kept.shape
        b = self.boxes.astype(np.float32)
        fy = np.arange(gy + 1, dtype=np.float32) / gy
        fx = np.arange(gx + 1, dtype=np.float32) / gx
        ys = b[:, 1, None] + (b[:, 3] - b[:, 1])[:, None] * fy[None, :]  # N×(gy+1)
        xs = b[:, 0, None] + (b[:, 2] - b[:, 0])[:, None] * fx[None, :]  # N×(gx+1)
        out = np.empty((n, gy, gx, 4), np.float32)
        out[..., 0] = xs[:, None, :-1]
        out[..., 1] = ys[:, :-1, None]
        out[..., 2] = xs[:, None, 1:]
        out[..., 3] = ys[:, 1:, None]
        return out


class DepthFeatures:
    """Algorithm 1 with its settings fixed once (see the module docstring).

    ``grid``: cells per axis (int or (rows, cols); paper: unspecified, default 5×5); ``threshold_m``: the
    maximal depth difference to the centre cell, in metres (paper: 0.5); ``samples_per_cell``: lattice points
    per cell and axis.
    """

    def __init__(self, *, grid: int | tuple[int, int] = 5, threshold_m: float = 0.5, samples_per_cell: int = 4) -> None:
        gy, gx = (grid, grid) if isinstance(grid, int) else (int(grid[0]), int(grid[1]))
        if gy < 1 or gx < 1:
            msg = f"depth.grid: expected ≥ 1 cells per axis, found {grid!r}"
            raise ConfigError(msg)
        if not (threshold_m > 0) or not np.isfinite(threshold_m):
            msg = f"depth.threshold_m: expected a positive number of metres, found {threshold_m!r}"
            raise ConfigError(msg)
        if samples_per_cell < 1:
            msg = f"depth.samples_per_cell: expected ≥ 1, found {samples_per_cell!r}"
            raise ConfigError(msg)
        self.grid = (gy, gx)
        self.threshold_m = float(threshold_m)
        self.samples_per_cell = int(samples_per_cell)

    def __repr__(self) -> str:
        return (
            f"DepthFeatures(grid={self.grid}, threshold_m={self.threshold_m}, samples_per_cell={self.samples_per_cell})"
        )

    def __call__(
        self,
        frame: Frame | npt.NDArray[Any] | None,
        boxes: Detections | npt.NDArray[Any],
        *,
        depth_scale: float | None = None,
    ) -> DepthResult:
        """Depth of every box. ``frame``: a :class:`Frame` or an H×W depth array (uint16 with ``depth_scale``,
        default 0.001, or float metres); ``boxes``: :class:`Detections` or an N×4 xyxy array."""
        xyxy = boxes.xyxy if isinstance(boxes, Detections) else np.asarray(boxes, np.float32).reshape(-1, 4)
        if isinstance(frame, Frame):
            depth = frame.depth
            scale = frame.depth_scale if depth_scale is None else depth_scale
        else:
            depth = frame
            scale = 0.001 if depth_scale is None else depth_scale
        gy, gx = self.grid
        n = int(xyxy.shape[0])
        if depth is None or n == 0:
            nan = np.full(n, np.nan, np.float32)
            return DepthResult(
                nan,
                np.full((n, gy, gx), np.nan, np.float32),
                np.zeros((n, gy, gx), bool),
                nan.copy(),
                np.zeros((n, 4), np.int64),
            )
        if not isinstance(depth, np.ndarray) or depth.ndim != 2:
            msg = f"depth: expected an H×W array, found {getattr(depth, 'shape', type(depth).__name__)}"
            raise PerceptionError(msg)
        if depth.dtype not in (np.uint16, np.float32, np.float64):
            msg = f"depth: expected dtype uint16 (with a scale) or float metres, found {depth.dtype}"
            raise PerceptionError(msg)
        h, w = depth.shape
        k = self.samples_per_cell
        sy, sx = gy * k, gx * k
        finite: npt.NDArray[np.bool_] = np.asarray(np.isfinite(xyxy).all(axis=1))
        b = np.where(finite[:, None], xyxy, 0.0).astype(np.float64)
        x0 = np.clip(np.floor(b[:, 0]), 0, w).astype(np.int64)
        y0 = np.clip(np.floor(b[:, 1]), 0, h).astype(np.int64)
        x1 = np.clip(np.ceil(b[:, 2]), 0, w).astype(np.int64)
        y1 = np.clip(np.ceil(b[:, 3]), 0, h).astype(np.int64)
        inside = finite & (x1 > x0) & (y1 > y0)
        bw = np.maximum(x1 - x0, 1)
        bh = np.maximum(y1 - y0, 1)
        ys = (y0[:, None] + ((np.arange(sy) + 0.5)[None, :] * bh[:, None] / sy)).astype(np.int64)
        xs = (x0[:, None] + ((np.arange(sx) + 0.5)[None, :] * bw[:, None] / sx)).astype(np.int64)
        ys = np.clip(ys, 0, h - 1)
        xs = np.clip(xs, 0, w - 1)
        raw = depth[ys[:, :, None], xs[:, None, :]]  # N×sy×sx
        if raw.dtype == np.uint16:
            valid = raw > 0
            vals = raw.astype(np.float32) * np.float32(scale)
        else:
            vals = raw.astype(np.float32)
            valid = np.isfinite(vals) & (vals > 0)
            vals = np.where(valid, vals, np.float32(0))
        valid &= inside[:, None, None]
        cells = (
            np.where(valid, vals, np.float32(np.inf))
            .reshape(n, gy, k, gx, k)
            .transpose(0, 1, 3, 2, 4)
            .reshape(n, gy, gx, k * k)
        )
        ccount = valid.reshape(n, gy, k, gx, k).sum(axis=(2, 4))
        cell = _median_finite(cells, ccount)  # N×gy×gx, NaN where the cell has no reading
        has = ccount > 0
        ref = cell[:, gy // 2, gx // 2].copy()
        missing = ~np.isfinite(ref)
        if missing.any():  # centre cell without reading: median of the box's valid cells
            med = _median_finite(np.where(has, cell, np.inf).reshape(n, -1), has.reshape(n, -1).sum(axis=1))
            ref = np.where(missing, med, ref)
        kept = has & (np.abs(cell - ref[:, None, None]) <= self.threshold_m)
        ksum = (np.where(kept, cell, 0.0) * ccount).sum(axis=(1, 2))
        kcount = (ccount * kept).sum(axis=(1, 2))
        mean = np.full(n, np.nan, np.float64)
        np.divide(ksum, kcount, out=mean, where=kcount > 0)
        boxes_out = np.stack([x0, y0, x1, y1], 1)
        return DepthResult(mean.astype(np.float32), cell.astype(np.float32), kept, ref.astype(np.float32), boxes_out)


def _median_finite(values: npt.NDArray[Any], count: npt.NDArray[Any]) -> npt.NDArray[np.float64]:
    """Median over the last axis of ``values`` whose invalid entries are +inf and whose valid count is ``count``."""
    srt = np.sort(values.astype(np.float64), axis=-1)
    c = np.maximum(count, 1)[..., None]
    lo = np.take_along_axis(srt, (c - 1) // 2, axis=-1)[..., 0]
    hi = np.take_along_axis(srt, c // 2, axis=-1)[..., 0]
    hi = np.where(np.isfinite(hi), hi, lo)
    out = (lo + hi) / 2
    return np.where(count > 0, out, np.nan)


def depth_features(
    frame: Frame | npt.NDArray[Any] | None,
    detections: Detections | npt.NDArray[Any],
    *,
    grid: int | tuple[int, int] = 5,
    threshold_m: float = 0.5,
    samples_per_cell: int = 4,
    depth_scale: float | None = None,
) -> DepthResult:
    """Algorithm 1 in one call (see :class:`DepthFeatures`)."""
    return DepthFeatures(grid=grid, threshold_m=threshold_m, samples_per_cell=samples_per_cell)(
        frame, detections, depth_scale=depth_scale
    )


@dataclass(frozen=True, eq=False)
class DepthMeasurement:
    """The depth stage's output on one frame (see :func:`measure_depth`).

    ``input``: the detections it was given; ``detections``: those with usable boxes, with Algorithm 1's
    depth filled in when measured; ``result``: Algorithm 1's per-box cells (None when depth was not
    measured); ``flags``: degraded modes met.
    """

    input: Detections
    detections: Detections
    result: DepthResult | None
    flags: frozenset[str]


def measure_depth(
    features: Callable[[Frame, Detections], DepthResult] | None, frame: Frame, detections: Detections
) -> DepthMeasurement:
    """The per-frame depth stage; never raises on a bad frame.

    Boxes that are non-finite or empty are dropped (``bad_boxes``); without a depth stream or with
    ``features=None`` (depth off) the boxes keep no depth (``no_depth``); when no box gets a valid reading
    the frame is colour-only (``depth_invalid``); an exception inside Algorithm 1 degrades this frame to
    colour-only (``depth_error``).
    """
    flags: set[str] = set()
    dets = detections
    if len(dets):
        b = dets.xyxy
        good = np.isfinite(b).all(axis=1) & (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])
        if not good.all():
            flags.add(FLAG_BAD_BOXES)
            dets = dets[good]
    result: DepthResult | None = None
    if features is not None and frame.depth is not None and len(dets):
        try:
            result = features(frame, dets)
            dets = dets.with_depth(result.depth)
            if not result.known.any():
                flags.add(FLAG_DEPTH_INVALID)
        except Exception:  # degrade to colour-only on this frame, never die on one bad frame
            flags.add(FLAG_DEPTH_ERROR)
            result = None
    elif frame.depth is None or features is None:
        flags.add(FLAG_NO_DEPTH)
    return DepthMeasurement(detections, dets, result, frozenset(flags))
