"""Fusion — the paper's Eq. 2: the segment's accumulated affordance evidence fused with the plan's predictions.

Over the candidate actions of an activity segment, ``P(A|OA) ∝ Σ_frames p_a`` (the accumulated Eq. 1
evidence, summed by :class:`parc.perception.segmentation.ActivitySegmenter`); the emitted action maximises
``P(A|OA) · (1 − λ + λ·q_a / max_b q_b)`` where ``q`` are the goal recognizer's predicted next actions. The
factor lies in [1 − λ, 1]: predictions can only flip a decision when the evidence ratio of the two actions
is below 1 / (1 − λ) (λ = 0.2: 1.25), so they break ties but never override strong evidence.

The candidates may include :data:`UNKNOWN_OBJECT` (∅, "the hand holds something no known class explains",
from :mod:`parc.perception.holds`): no plan predicts it, so with predictions its factor is ``1 − λ`` — the
plan's expectations act as a prior over the library's symbols, and a near tie between ∅ and a predicted
symbol goes to the symbol; against strong ∅ evidence (stirring with a spatula over a bowl) they cannot win.

>>> post = Fusion(0.2).posterior({"Hold(mug)": 1.0, "Hold(kettle)": 1.0}, {"Hold(kettle)": 0.6})
>>> max(post, key=post.get)
'Hold(kettle)'
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from parc.defaults import FUSION_WEIGHT
from parc.errors import ConfigError

__all__ = ["UNKNOWN_OBJECT", "Fusion"]

#: the pseudo-action "the hand holds something no known class explains" (never sent to goal recognition)
UNKNOWN_OBJECT = "Hold(?)"


@dataclass(frozen=True)
class Fusion:
    """Eq. 2 mixture: ``weight`` λ in [0, 1) (0 = evidence only); see the module docstring."""

    weight: float = FUSION_WEIGHT

    def __post_init__(self) -> None:
        if not (0 <= self.weight < 1):
            msg = f"fusion.weight: expected λ in [0, 1), found {self.weight!r}"
            raise ConfigError(msg)

    def posterior(self, evidence: Mapping[str, float], predictions: Mapping[str, float] | None) -> dict[str, float]:
        """Normalised P(A | ω) over the candidates of ``evidence`` (accumulated Eq. 1 evidence per action)."""
        total = sum(v for v in evidence.values() if v > 0)
        if total <= 0:
            return {}
        p_obs = {a: v / total for a, v in evidence.items() if v > 0}
        if not predictions or self.weight == 0:
            return p_obs
        q = {a: max(0.0, float(predictions.get(a, 0.0))) for a in p_obs}
        qmax = max(q.values())
        if qmax <= 0:
            return p_obs
        lam = self.weight
        fused = {a: p * (1.0 - lam + lam * q[a] / qmax) for a, p in p_obs.items()}
        z = sum(fused.values())
        return {a: v / z for a, v in fused.items()}
