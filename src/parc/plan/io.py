"""Reading and writing plan libraries.

:func:`load_library` accepts a YAML file (``.yaml``/``.yml``, the format of
``docs/plan-library-format.md``), a PARC-PR integer file (``.txt``,
:mod:`parc.plan.importers.parc_pr`) or the name of an example (:func:`list_examples`).
"""

from __future__ import annotations

from pathlib import Path

from parc.errors import PlanLibraryError
from parc.plan.examples import example_description, list_examples, load_example
from parc.plan.library import PlanLibrary

__all__ = [
    "example_description",
    "list_examples",
    "load_library",
]

YAML_SUFFIXES = (".yaml", ".yml")
PARC_PR_SUFFIXES = (".txt",)


def load_library(spec: str | Path | PlanLibrary) -> PlanLibrary:
    """Load a plan library from a file path or an example name (a :class:`PlanLibrary` is returned as is)."""
    if isinstance(spec, PlanLibrary):
        return spec
    text = str(spec)
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix in PARC_PR_SUFFIXES:
        from parc.plan.importers.parc_pr import load_parc_pr

        return load_parc_pr(path)
    if suffix in YAML_SUFFIXES:
        msg = f"{path}: YAML plan libraries are not supported yet"
        raise PlanLibraryError(msg)
    if path.exists():
        msg = f"{path}: unsupported plan library format {suffix or '(no extension)'!r} (expected .yaml, .yml or .txt)"
        raise PlanLibraryError(msg)
    return load_example(text)
