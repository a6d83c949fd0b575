"""PARC: a Plan and Activity Recognition Component for assistive robots.

RGB-D frames in; observed activities, goal probabilities and the next likely actions out.
The public API is re-exported here lazily, so ``import parc`` stays light (numpy and PyYAML only).

>>> import parc
>>> lib = parc.load_example("teadomain")
>>> "TeaMaking" in lib.goals
True
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.2.0"

_EXPORTS: dict[str, str] = {
    # errors
    "ParcError": "parc.errors",
    "PlanLibraryError": "parc.errors",
    # plan library
    "PlanLibrary": "parc.plan.library",
    "Rule": "parc.plan.library",
    "parse_action": "parc.plan.library",
    "NoiseModel": "parc.plan.noise",
    "NoiseSpec": "parc.plan.noise",
    "ExecutionModel": "parc.plan.execution",
    "load_library": "parc.corpus",
    "dump_library": "parc.plan.io",
    "load_example": "parc.corpus",
    # recognition
    "GoalBelief": "parc.recognition.belief",
    "GoalRecognizer": "parc.recognition.base",
    "ParticleFilterRecognizer": "parc.recognition.particle",
    "ExactRecognizer": "parc.recognition.exact",
    # perception
    "Frame": "parc.perception.types",
    "Detections": "parc.perception.types",
    "Observation": "parc.perception.types",
    # pipeline
    "Pipeline": "parc.pipeline",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    mod = _EXPORTS.get(name)
    if mod is None:
        msg = f"module 'parc' has no attribute {name!r}"
        raise AttributeError(msg)
    return getattr(importlib.import_module(mod), name)


def __dir__() -> list[str]:
    return list(__all__)
