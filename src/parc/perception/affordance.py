"""Hand–object affordances — the paper's Eq. 1, per frame.

For a hand *i* and an object *j* the per-frame affordance probability is the product of a 2-D proximity
term and a depth proximity kernel (Eq. 1 read per pair: ``dist(i, j) · distDepth(i, j)``)::

    ov_ij    = area(box_i ∩ box_j) / min(area(box_i), area(box_j))   (the share of the smaller box covered)
    dist     = ov_ij² / (ov_ij² + grasp_overlap²)                    (grasp model, the default)
    distDepth= exp(-½ ((d_i − d_j) / sigma_depth_m)²)      (d from Algorithm 1, metres)
    P_ij     = dist · distDepth   [· conf_i · conf_j with use_confidence]

The grasp model: a hand that holds an object covers part of it, so the two boxes share a real part of the
smaller one (a fist around a bottle: the bottle's width over the hand's height; a donut in the hand: most
of the donut); a hand that merely touches or hovers at an object's edge (a plate under a hand holding a
fork, a mug beside a writing hand) shares a sliver. ``grasp_overlap`` is the share at which the evidence is
one half (0.10: 5 % → 0.20, 10 % → 0.50, 20 % → 0.80, 30 % → 0.90, 50 % → 0.96); boxes that do not overlap
give 0. Why 0.10 and what it changes on real photographs and on the simulator: ``docs/paper-notes.md``
(Eq. 1 on real hands). Both
terms are ratios of the boxes themselves, so the result does not depend on the image's resolution or on
the distance to the camera.

``grasp_overlap=0`` selects the contact model (the simulator's tuning until the real-photograph review,
kept for comparison)::

    gap_ij   = Euclidean distance between the two boxes (0 when they overlap), in pixels
    s_i      = sqrt(w_i · h_i), the hand box's size
    dist     = exp(-½ (gap_ij / (sigma_2d · s_i))²)          (touching or overlapping → 1)

With either depth unknown (no depth stream, no valid reading) ``distDepth = unknown_depth`` (default 1:
colour-only mode). The accumulation over the frames of the current segment (Hᵗ, Oᵗ) is done by
:class:`parc.perception.activity.ActivitySegmenter`. Parameters and the reasons behind them are in
``docs/paper-notes.md`` (Activity recognition).

>>> import numpy as np
>>> from parc.perception.types import Detections
>>> d = Detections([[0, 0, 50, 50], [30, 20, 60, 60], [48, 48, 90, 90], [300, 300, 340, 340]], [1] * 4,
...                [0, 1, 1, 1], ("hand", "mug"), depth=[1.0, 1.02, 1.0, 1.0])
>>> p = AffordanceModel().pairs(d[[0]], d[[1, 2, 3]])   # grasped (50 % of the mug covered), touching, far
>>> [round(float(x), 3) for x in p[0]]
[0.942, 0.001, 0.0]
>>> [round(float(x), 3) for x in AffordanceModel(grasp_overlap=0).pairs(d[[0]], d[[1, 2, 3]])[0]]
[0.98, 1.0, 0.0]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError
from parc.perception.boxes import covered
from parc.perception.types import Detections
from parc.registry import create_settings

__all__ = ["AffordanceModel"]


@dataclass(frozen=True)
class AffordanceModel:
    """Eq. 1 kernels and their parameters (see the module docstring)."""

    sigma_2d: float = 0.35
    sigma_depth_m: float = 0.10
    grasp_overlap: float = 0.10
    unknown_depth: float = 1.0
    use_confidence: bool = False
    min_probability: float = 0.05

    def __post_init__(self) -> None:
        for name in ("sigma_2d", "sigma_depth_m"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and np.isfinite(v)):
                msg = f"affordance.{name}: expected a positive number, found {v!r}"
                raise ConfigError(msg)
        for name in ("unknown_depth", "min_probability", "grasp_overlap"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0 <= v <= 1):
                msg = f"affordance.{name}: expected a number in [0, 1], found {v!r}"
                raise ConfigError(msg)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, where: str = "affordance") -> AffordanceModel:
        return create_settings(cls, d, where)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def pairs(self, hands: Detections, objects: Detections) -> npt.NDArray[np.float64]:
        """Nh×No per-frame affordance probabilities."""
        nh, no = len(hands), len(objects)
        if nh == 0 or no == 0:
            return np.zeros((nh, no))
        hb = hands.xyxy.astype(np.float64)
        ob = objects.xyxy.astype(np.float64)
        if self.grasp_overlap > 0:
            p = self._grasp(hb, ob)
        else:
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

    def _grasp(self, hb: npt.NDArray[np.float64], ob: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Nh×No grasp term: the share of the smaller box covered by the other, through the Hill curve."""
        ov = covered(hb, ob)
        g2 = self.grasp_overlap**2
        return np.asarray(ov**2 / (ov**2 + g2), np.float64)
