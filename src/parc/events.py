"""What the pipeline hands to sinks for every frame: :class:`FrameResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from parc.perception.types import Detections, Frame, Observation
from parc.recognition.belief import GoalBelief

__all__ = ["Affordance", "FrameResult"]


@dataclass(frozen=True)
class Affordance:
    """A hand–object affordance: detection indices (into ``FrameResult.detections``), its probability
    (Eq. 1) and the action symbol it stands for (e.g. ``Hold(mug)``)."""

    hand: int
    obj: int
    probability: float
    action: str = ""


@dataclass(frozen=True, eq=False)
class FrameResult:
    """Everything PARC computed on one frame.

    ``activity`` is set on the frame where an activity was emitted (and ``belief`` is then the goal
    belief after it); ``belief`` otherwise carries the latest belief. ``timings_ms`` has one entry per
    stage. ``ground_truth`` is filled by sources that know it (the simulator).
    """

    frame: Frame
    detections: Detections
    affordances: tuple[Affordance, ...] = ()
    activity: Observation | None = None
    belief: GoalBelief | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    ground_truth: dict[str, Any] | None = None
    extras: dict[str, Any] = field(default_factory=dict)
