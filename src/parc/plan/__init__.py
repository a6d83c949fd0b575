"""The plan library formalism (paper Definition 1), its noise and execution models, I/O and examples."""

from parc.plan.execution import ExecutionModel
from parc.plan.library import ActionSignature, PlanLibrary, PlanLibraryWarning, Rule, parse_action
from parc.plan.noise import NoiseModel, NoiseSpec

__all__ = [
    "ActionSignature",
    "ExecutionModel",
    "NoiseModel",
    "NoiseSpec",
    "PlanLibrary",
    "PlanLibraryWarning",
    "Rule",
    "parse_action",
]
