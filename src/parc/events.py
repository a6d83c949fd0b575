"""What the pipeline hands to sinks for every frame: :class:`FrameResult`.

:class:`Affordance` is defined in :mod:`parc.perception.types` and re-exported here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from parc.frames import Frame
from parc.perception.depth import DepthResult
from parc.perception.types import Affordance, Detections, Observation
from parc.recognition.belief import GoalBelief

__all__ = ["Affordance", "FrameResult"]


@dataclass(frozen=True, eq=False)
class FrameResult:
    """Everything PARC computed on one frame.

    ``activity`` is set on the frame where an activity was emitted (and ``belief`` is then the goal
    belief after it); ``belief`` otherwise carries the latest belief. ``timings_ms`` has one entry per
    stage. ``ground_truth`` is filled by sources that know it (the simulator). The activity stage's
    values: ``evidence`` (smoothed evidence per action), ``candidates`` (the open segment's P(A | ω)),
    ``depth`` (Algorithm 1's cells and kept masks; None without depth), ``flags`` (degraded modes met on
    this frame, sorted: ``no_depth``, ``depth_invalid``…). ``error``: what failed on this frame and was
    worked around (``detector: …``); ``final``: the extra result of an activity flushed at the end of a
    sequence (its frame was already written once).
    """

    frame: Frame
    detections: Detections
    affordances: tuple[Affordance, ...] = ()
    activity: Observation | None = None
    belief: GoalBelief | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    ground_truth: dict[str, Any] | None = None
    evidence: Mapping[str, float] = field(default_factory=dict)
    candidates: Mapping[str, float] = field(default_factory=dict)
    depth: DepthResult | None = None
    flags: tuple[str, ...] = ()
    error: str | None = None
    final: bool = False
