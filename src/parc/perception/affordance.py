"""Hand–object affordances — the paper's Eq. 1, per frame.

For a hand *i* and an object *j* the per-frame affordance probability is the product of a 2-D proximity
kernel and a depth proximity kernel (Eq. 1 read per pair: ``dist(i, j) · distDepth(i, j)``)::

    gap_ij   = Euclidean distance between the two boxes (0 when they overlap), in pixels
    s_i      = sqrt(w_i · h_i), the hand box's size
    dist     = exp(-½ (gap_ij / (sigma_2d · s_i))²)
    distDepth= exp(-½ ((d_i − d_j) / sigma_depth_m)²)      (d from Algorithm 1, metres)
    P_ij     = dist · distDepth   [· conf_i · conf_j with use_confidence]

With either depth unknown (no depth stream, no valid reading) ``distDepth = unknown_depth`` (default 1:
colour-only mode). The accumulation over the frames of the current segment (Hᵗ, Oᵗ) is done by
:class:`parc.perception.activity.ActivitySegmenter`. Parameters and the reasons behind them are in
``docs/paper-notes.md`` (Activity recognition).

>>> import numpy as np
>>> from parc.perception.types import Detections
>>> d = Detections([[0, 0, 50, 50], [40, 40, 80, 80], [300, 300, 340, 340]], [1, 1, 1], [0, 1, 1], ("hand", "mug"),
...                depth=[1.0, 1.02, 1.0])
>>> p = AffordanceModel().pairs(d[[0]], d[[1, 2]])
>>> [round(float(x), 3) for x in p[0]]
[0.98, 0.0]
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError
from parc.perception.types import Detections

__all__ = ["AffordanceModel"]


@dataclass(frozen=True)
class AffordanceModel:
    """Eq. 1 kernels and their parameters (see the module docstring)."""

    sigma_2d: float = 0.35
    sigma_depth_m: float = 0.10
    unknown_depth: float = 1.0
    use_confidence: bool = False
    min_probability: float = 0.05

    def __post_init__(self) -> None:
        for name in ("sigma_2d", "sigma_depth_m"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and np.isfinite(v)):
                msg = f"affordance.{name}: expected a positive number, found {v!r}"
                raise ConfigError(msg)
        for name in ("unknown_depth", "min_probability"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v <= 1):
                msg = f"affordance.{name}: expected a number in [0, 1], found {v!r}"
                raise ConfigError(msg)

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, where: str = "affordance") -> AffordanceModel:
        allowed = set(asdict(cls()))
        extra = sorted(set(d) - allowed)
        if extra:
            msg = f"{where}: unknown keys {extra}; expected some of {sorted(allowed)}"
            raise ConfigError(msg)
        return cls(**d)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def pairs(self, hands: Detections, objects: Detections) -> npt.NDArray[np.float64]:
        """Nh×No per-frame affordance probabilities."""
        nh, no = len(hands), len(objects)
        if nh == 0 or no == 0:
            return np.zeros((nh, no))
        hb = hands.xyxy.astype(np.float64)
        ob = objects.xyxy.astype(np.float64)
        dx = np.maximum(0.0, np.maximum(ob[None, :, 0] - hb[:, None, 2], hb[:, None, 0] - ob[None, :, 2]))
        dy = np.maximum(0.0, np.maximum(ob[None, :, 1] - hb[:, None, 3], hb[:, None, 1] - ob[None, :, 3]))
        gap = np.hypot(dx, dy)
        size = np.sqrt(np.maximum(hb[:, 2] - hb[:, 0], 1.0) * np.maximum(hb[:, 3] - hb[:, 1], 1.0))
        p = np.exp(-0.5 * (gap / (self.sigma_2d * size[:, None])) ** 2)
        if hands.depth is not None and objects.depth is not None:
            dd = hands.depth.astype(np.float64)[:, None] - objects.depth.astype(np.float64)[None, :]
            kd = np.where(
                np.isfinite(dd), np.exp(-0.5 * (np.nan_to_num(dd) / self.sigma_depth_m) ** 2), self.unknown_depth
            )
        else:
            kd = np.full((nh, no), self.unknown_depth)
        p = p * kd
        if self.use_confidence:
            p = p * hands.confidence.astype(np.float64)[:, None] * objects.confidence.astype(np.float64)[None, :]
        return np.asarray(np.clip(p, 0.0, 1.0), np.float64)
