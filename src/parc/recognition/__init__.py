"""Goal recognition (paper §III-B): the Massardi particle filter and the exact Bayesian recognizer.

Both invert the generative model of :class:`parc.plan.execution.ExecutionModel` (decision model, execution
model, noise model) and produce a :class:`GoalBelief` per observation. See ``docs/recognition.md``.
"""

from parc.recognition.base import GoalRecognizer, recognize
from parc.recognition.belief import FLAG_FINISHED, FLAG_REBUILT, FLAG_UNKNOWN_SYMBOL, GoalBelief, PlanHypothesis
from parc.recognition.compiled import FLAG_UNEXPLAINED, RecognitionWarning
from parc.recognition.exact import ExactRecognizer
from parc.recognition.particle import ParticleFilterRecognizer

__all__ = [
    "FLAG_FINISHED",
    "FLAG_REBUILT",
    "FLAG_UNEXPLAINED",
    "FLAG_UNKNOWN_SYMBOL",
    "ExactRecognizer",
    "GoalBelief",
    "GoalRecognizer",
    "ParticleFilterRecognizer",
    "PlanHypothesis",
    "RecognitionWarning",
    "recognize",
]
