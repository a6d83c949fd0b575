"""Plan libraries by file suffix or example name: :func:`load_library` and :func:`save_library`.

The suffix table :data:`FORMATS` maps a file suffix to its reader and writer: YAML (``.yaml``/``.yml``,
:mod:`parc.plan.io`) and the PARC authors' integer format (``.txt``, :mod:`parc.plan.importers.parc_pr`).
Anything else that is not an existing file is looked up in the named corpus (:mod:`parc.corpus.named`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from parc.corpus.named import list_examples, load_example
from parc.errors import PlanLibraryError, SinkError
from parc.plan.importers.parc_pr import dumps_parc_pr, load_parc_pr
from parc.plan.io import read_library
from parc.plan.library import PlanLibrary
from parc.plan.writer import dump_library

__all__ = ["FORMATS", "PARC_PR_SUFFIXES", "YAML_SUFFIXES", "LibraryFormat", "load_library", "save_library"]


@dataclass(frozen=True)
class LibraryFormat:
    """A plan library file format: its name, how to read a file and how to write a library as text."""

    name: str
    read: Callable[[Path], PlanLibrary]
    dumps: Callable[[PlanLibrary], str]


def _read_parc_pr(path: Path) -> PlanLibrary:
    return load_parc_pr(path)


YAML_SUFFIXES = (".yaml", ".yml")
PARC_PR_SUFFIXES = (".txt",)
_YAML = LibraryFormat("YAML", read_library, dump_library)
_PARC_PR = LibraryFormat("PARC-PR integer format", _read_parc_pr, dumps_parc_pr)
#: File suffix -> format.
FORMATS: dict[str, LibraryFormat] = {
    **dict.fromkeys(YAML_SUFFIXES, _YAML),
    **dict.fromkeys(PARC_PR_SUFFIXES, _PARC_PR),
}


def _expected() -> str:
    names = list(FORMATS)
    return ", ".join(names[:-1]) + " or " + names[-1]


def load_library(spec: str | Path | PlanLibrary) -> PlanLibrary:
    """Load a plan library from a file (by its suffix, :data:`FORMATS`) or an example name.

    A :class:`PlanLibrary` is returned as is. Errors name the file and line.
    """
    if isinstance(spec, PlanLibrary):
        return spec
    text = str(spec)
    path = Path(text)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is not None:
        return fmt.read(path)
    if text in list_examples():
        return load_example(text)
    if path.is_file():
        msg = f"{path}: unsupported plan library format {path.suffix or '(no extension)'!r} (expected {_expected()})"
        raise PlanLibraryError(msg)
    return load_example(text)


def save_library(lib: PlanLibrary, path: str | Path) -> Path:
    """Write ``lib`` to ``path`` in the format its suffix names (:data:`FORMATS`)."""
    p = Path(path)
    fmt = FORMATS.get(p.suffix.lower())
    if fmt is None:
        msg = f"{p}: unsupported output format {p.suffix or '(no extension)'!r} (expected {_expected()})"
        raise PlanLibraryError(msg)
    text = fmt.dumps(lib)
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as err:
        msg = f"{p}: cannot write the plan library ({err.strerror or err})"
        raise SinkError(msg) from err
    return p
