"""What a source produces and every later stage reads: :class:`Frame` (one RGB-D frame) and
:class:`CameraIntrinsics` (its pinhole camera). A neutral module (numpy and :mod:`parc.errors` only), so
sources, perception, the ROS wing and the sinks share these values without importing each other.

Conventions
- ``Frame.color`` is H×W×3 ``uint8`` in **BGR** order (OpenCV's order; sources convert on reading).
- ``Frame.depth`` is H×W, either ``uint16`` raw units with ``depth_scale`` metres per unit (RealSense:
  0.001, TUM: 0.0002) or ``float32`` metres (``depth_scale`` ignored). 0 or NaN means "no reading".
- Timestamps are integer nanoseconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import PerceptionError

__all__ = ["CameraIntrinsics", "Frame"]


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (``fx``, ``fy`` focal lengths; ``cx``, ``cy`` principal point)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def default(cls, width: int = 640, height: int = 480) -> CameraIntrinsics:
        """Intrinsics close to a RealSense D435 colour stream scaled to ``width``×``height``."""
        f = 615.0 * width / 640.0
        return cls(width, height, f, f * (height / 480.0) / (width / 640.0), width / 2, height / 2)


@dataclass(frozen=True, eq=False)
class Frame:
    """One RGB-D frame.

    >>> import numpy as np
    >>> f = Frame(np.zeros((4, 6, 3), np.uint8), np.zeros((4, 6), np.uint16), timestamp_ns=0, index=0)
    >>> f.size, f.has_depth
    ((6, 4), True)
    """

    color: npt.NDArray[np.uint8]
    depth: npt.NDArray[Any] | None = None
    timestamp_ns: int = 0
    index: int = 0
    depth_scale: float = 0.001
    intrinsics: CameraIntrinsics | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    ground_truth: dict[str, Any] | None = None
    """What the frame truly shows, set by a source that knows it (the simulator and its recordings): the true
    goal, action, boxes… (the keys of ``docs/formats.md``'s ``gt/*.json``); None from any other source.

    >>> Frame(np.zeros((2, 2, 3), np.uint8), ground_truth={"goal": "Tea"}).ground_truth
    {'goal': 'Tea'}
    """

    def __post_init__(self) -> None:
        c = self.color
        if not isinstance(c, np.ndarray):
            msg = f"Frame.color: expected a numpy array, found {type(c).__name__}"
            raise PerceptionError(msg)
        if c.ndim != 3 or c.shape[2] != 3 or c.shape[0] == 0 or c.shape[1] == 0:
            msg = f"Frame.color: expected shape H×W×3 with H, W > 0, found {c.shape}"
            raise PerceptionError(msg)
        if c.dtype != np.uint8:
            msg = f"Frame.color: expected dtype uint8, found {c.dtype}"
            raise PerceptionError(msg)
        d = self.depth
        if d is not None:
            if not isinstance(d, np.ndarray) or d.ndim != 2:
                found = getattr(d, "shape", type(d).__name__)
                msg = f"Frame.depth: expected an H×W array, found {found}"
                raise PerceptionError(msg)
            if d.shape != c.shape[:2]:
                msg = f"Frame.depth: expected the colour's size {c.shape[:2]}, found {d.shape}"
                raise PerceptionError(msg)
            if d.dtype not in (np.uint16, np.float32, np.float64):
                msg = f"Frame.depth: expected dtype uint16 or float32 metres, found {d.dtype}"
                raise PerceptionError(msg)

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return int(self.color.shape[1]), int(self.color.shape[0])

    @property
    def has_depth(self) -> bool:
        return self.depth is not None

    def depth_m(self) -> npt.NDArray[np.float32] | None:
        """Depth in metres as float32 with NaN where there is no reading (None without depth)."""
        if self.depth is None:
            return None
        if self.depth.dtype == np.uint16:
            out = self.depth.astype(np.float32) * np.float32(self.depth_scale)
            out[self.depth == 0] = np.nan
            return out
        out = self.depth.astype(np.float32, copy=True)
        out[~(out > 0)] = np.nan
        return out
