"""What the pipeline hands to sinks for every frame: :class:`FrameResult`.

:class:`Affordance` is defined in :mod:`parc.perception.types` and re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from parc.frames import Frame
from parc.perception.types import Affordance, Detections, Observation
from parc.recognition.belief import GoalBelief

__all__ = ["Affordance", "FrameResult"]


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
