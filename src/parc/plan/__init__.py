"""The plan library formalism (paper Definition 1), its notation, noise and execution models, and YAML I/O.

Named example libraries and loading by file suffix live above this package, in :mod:`parc.corpus`.
"""

from parc.plan.execution import ExecutionModel
from parc.plan.library import ActionSignature, LibraryFieldError, PlanLibrary, PlanLibraryWarning, Rule, parse_action
from parc.plan.noise import NoiseModel, NoiseSpec

__all__ = [
    "ActionSignature",
    "ExecutionModel",
    "LibraryFieldError",
    "NoiseModel",
    "NoiseSpec",
    "PlanLibrary",
    "PlanLibraryWarning",
    "Rule",
    "parse_action",
]
