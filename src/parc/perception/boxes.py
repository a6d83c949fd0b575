"""Box geometry, written once: areas, pairwise intersections, IoU and the share of the smaller box covered.

Boxes are ``N×4`` arrays ``[x1, y1, x2, y2]`` in pixels (any numeric dtype; results are float64). Used by the
detectors' non-maximum suppression, the composite detector's merge and the affordance model (Eq. 1).

>>> import numpy as np
>>> a = np.array([[0, 0, 10, 10]]); b = np.array([[5, 5, 15, 15], [20, 20, 30, 30]])
>>> areas(a).tolist(), intersections(a, b).tolist()
([100.0], [[25.0, 0.0]])
>>> np.round(iou(a, b), 4).tolist(), covered(a, b).tolist()
([[0.1429, 0.0]], [[0.25, 0.0]])
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["areas", "covered", "intersections", "iou"]

Boxes = npt.NDArray[Any]
Floats = npt.NDArray[np.float64]


def areas(boxes: Boxes, *, floor: float = 0.0) -> Floats:
    """Area of each box; width and height below ``floor`` count as ``floor`` (0: empty boxes have area 0)."""
    b = np.asarray(boxes, np.float64)
    return np.asarray(np.maximum(b[:, 2] - b[:, 0], floor) * np.maximum(b[:, 3] - b[:, 1], floor), np.float64)


def intersections(a: Boxes, b: Boxes) -> Floats:
    """``len(a)×len(b)`` areas of the pairwise intersections (0 where boxes do not overlap)."""
    p = np.asarray(a, np.float64)[:, None]
    q = np.asarray(b, np.float64)[None]
    w = np.maximum(np.minimum(p[..., 2], q[..., 2]) - np.maximum(p[..., 0], q[..., 0]), 0.0)
    h = np.maximum(np.minimum(p[..., 3], q[..., 3]) - np.maximum(p[..., 1], q[..., 1]), 0.0)
    return np.asarray(w * h, np.float64)


def iou(a: Boxes, b: Boxes) -> Floats:
    """``len(a)×len(b)`` intersection over union."""
    inter = intersections(a, b)
    union = areas(a)[:, None] + areas(b)[None, :] - inter
    return np.asarray(inter / np.maximum(union, 1e-12), np.float64)


def covered(a: Boxes, b: Boxes, *, floor: float = 1e-9) -> Floats:
    """``len(a)×len(b)`` share of the smaller box of each pair covered by the other (sides floored at ``floor``)."""
    inter = intersections(a, b)
    return np.asarray(inter / np.minimum(areas(a, floor=floor)[:, None], areas(b, floor=floor)[None, :]), np.float64)
