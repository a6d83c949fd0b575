"""Goal recognition (paper §III-B): the Massardi particle filter, the exact Bayesian recognizer, and the
``auto`` recognizer that picks one (the default), all built from a spec by :func:`create_recognizer`.

They invert the generative model of :class:`parc.plan.execution.ExecutionModel` (decision model, execution
model, noise model) and produce a :class:`GoalBelief` per observation. See ``docs/recognition.md``.
"""

from parc.recognition.auto import AutoRecognizer
from parc.recognition.base import GoalRecognizer, recognize
from parc.recognition.belief import (
    FLAG_FINISHED,
    FLAG_REBUILT,
    FLAG_TRUNCATED,
    FLAG_UNKNOWN_SYMBOL,
    GoalBelief,
    PlanHypothesis,
)
from parc.recognition.compiled import FLAG_UNEXPLAINED, RecognitionWarning
from parc.recognition.exact import ExactRecognizer
from parc.recognition.factory import build_recognizer, create_recognizer, parse_spec
from parc.recognition.particle import ParticleFilterRecognizer

__all__ = [
    "FLAG_FINISHED",
    "FLAG_REBUILT",
    "FLAG_TRUNCATED",
    "FLAG_UNEXPLAINED",
    "FLAG_UNKNOWN_SYMBOL",
    "AutoRecognizer",
    "ExactRecognizer",
    "GoalBelief",
    "GoalRecognizer",
    "ParticleFilterRecognizer",
    "PlanHypothesis",
    "RecognitionWarning",
    "build_recognizer",
    "create_recognizer",
    "parse_spec",
    "recognize",
]
