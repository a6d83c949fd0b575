"""What the pipeline hands to sinks for every frame (:class:`FrameResult`), and the JSON records of its events
(:func:`header_record`, :func:`observation_record`, :func:`belief_record`): one shape on `parc run --json`,
in `events.jsonl` and from `parc recognize --json`, published as `docs/schema/events.schema.json`.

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

__all__ = ["SCHEMA_VERSION", "Affordance", "FrameResult", "belief_record", "header_record", "observation_record"]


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



# -- the event records: one JSON shape per kind, whoever writes it (docs/schema/events.schema.json) ----------
#: Version of the event records (``header.schema``); 2 since PARC 0.3 (one shape on stdout and in files).
SCHEMA_VERSION = 2


def header_record(**fields: Any) -> dict[str, Any]:
    """The first record of a stream: ``schema``, ``parc`` (version), ``started_ns``, then ``fields`` (``source``,
    ``library`` {name, sha256}, ``detector``, ``mapping``, ``config``, ``choice``, … as the writer knows them)."""
    import time

    from parc import __version__

    return {"type": "header", "schema": SCHEMA_VERSION, "parc": __version__, "started_ns": time.time_ns(), **fields}


def observation_record(
    symbol: str, *, frame: int | None = None, t_ns: int | None = None, obs: Observation | None = None, **extra: Any
) -> dict[str, Any]:
    """An observed activity; from the pipeline (``obs``: its span and confidence) or a bare symbol (``parc
    recognize``: the span fields are null). ``extra``: ``scenario``, ``true_goal`` where known."""
    return {
        "type": "observation",
        "frame": frame,
        "t_ns": t_ns,
        "symbol": symbol,
        "confidence": obs.confidence if obs is not None else None,
        "t_start_ns": obs.t_start_ns if obs is not None else None,
        "t_end_ns": obs.t_end_ns if obs is not None else None,
        "frame_start": obs.frame_start if obs is not None else None,
        "frame_end": obs.frame_end if obs is not None else None,
        **extra,
    }


def belief_record(belief: GoalBelief, *, frame: int | None = None, t_ns: int | None = None, **extra: Any) -> dict[str, Any]:
    """A new goal belief (:meth:`GoalBelief.to_dict`) with the frame and time it was reached."""
    return {"type": "belief", "frame": frame, "t_ns": t_ns, **belief.to_dict(), **extra}
