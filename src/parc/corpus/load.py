"""Plan libraries by file suffix or example name: :func:`load_library` and :func:`save_library`.

The library formats are a :class:`~parc.registry.Registry`, :data:`FORMATS` (kind → :class:`LibraryFormat`: its
name, suffixes, reader and writer): YAML (``yaml``: ``.yaml``/``.yml``, :mod:`parc.plan.io`) and the PARC authors'
integer format (``parc-pr``: ``.txt``, :mod:`parc.plan.importers.parc_pr`). A file's suffix picks its format
(:func:`format_for`), or ``kind=`` names one; anything else that is not an existing file is looked up in the
named corpus (:mod:`parc.corpus.named`). Other packages add formats with :func:`register_format`
(docs/plugins.md).

>>> sorted(FORMATS), format_for("lib.yml").name
(['parc-pr', 'yaml'], 'YAML')
>>> load_library("lib.txt", kind="json")
Traceback (most recent call last):
...
parc.errors.PlanLibraryError: plan library format 'json': unknown kind; expected one of parc-pr, yaml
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
from parc.registry import Registry

__all__ = [
    "FORMATS",
    "PARC_PR_SUFFIXES",
    "YAML_SUFFIXES",
    "LibraryFormat",
    "format_for",
    "load_library",
    "register_format",
    "save_library",
]


@dataclass(frozen=True)
class LibraryFormat:
    """A plan library file format: its name, how to read a file, how to write a library as text and the file
    suffixes it is chosen by. Called with a path, it reads the library there (the registry's factory)."""

    name: str
    read: Callable[[Path], PlanLibrary]
    dumps: Callable[[PlanLibrary], str]
    suffixes: tuple[str, ...] = ()

    def __call__(self, path: str | Path) -> PlanLibrary:
        return self.read(Path(path))


def _read_parc_pr(path: Path) -> PlanLibrary:
    return load_parc_pr(path)


YAML_SUFFIXES = (".yaml", ".yml")
PARC_PR_SUFFIXES = (".txt",)
#: the plan library formats by kind; a format's ``suffixes`` choose it for a file
FORMATS: Registry[PlanLibrary] = Registry("plan library format", error=PlanLibraryError)
FORMATS.register("yaml", LibraryFormat("YAML", read_library, dump_library, YAML_SUFFIXES))
FORMATS.register("parc-pr", LibraryFormat("PARC-PR integer format", _read_parc_pr, dumps_parc_pr, PARC_PR_SUFFIXES))


def register_format(kind: str, fmt: LibraryFormat | str) -> None:
    """Add a plan library format (a :class:`LibraryFormat` with its suffixes, or the ``"module:attribute"``
    path of one, imported when a suffix is looked up): ``load_library`` / ``save_library`` then use it for
    files with those suffixes, or when ``kind=`` names it."""
    FORMATS.register(kind, fmt)


def _formats() -> list[LibraryFormat]:
    out = []
    for kind in FORMATS:
        fmt = FORMATS.factory(kind)
        if isinstance(fmt, LibraryFormat):
            out.append(fmt)
    return out


def format_for(path: str | Path) -> LibraryFormat | None:
    """The format whose suffixes include ``path``'s (None when none does)."""
    suffix = Path(path).suffix.lower()
    return next((f for f in _formats() if suffix in f.suffixes), None)


def _by_kind(kind: str) -> LibraryFormat:
    fmt = FORMATS.factory(kind)
    if not isinstance(fmt, LibraryFormat):
        msg = f"plan library format {kind!r}: expected a LibraryFormat, found {type(fmt).__name__}"
        raise PlanLibraryError(msg)
    return fmt


def _expected() -> str:
    names = [s for f in _formats() for s in f.suffixes]
    return ", ".join(names[:-1]) + " or " + names[-1]


def load_library(spec: str | Path | PlanLibrary, *, kind: str | None = None) -> PlanLibrary:
    """Load a plan library from a file (by its suffix, or the format ``kind`` names: :data:`FORMATS`) or an
    example name.

    A :class:`PlanLibrary` is returned as is. Errors name the file and line.
    """
    if isinstance(spec, PlanLibrary):
        return spec
    text = str(spec)
    path = Path(text)
    fmt = _by_kind(kind) if kind is not None else format_for(path)
    if fmt is not None:
        return fmt(path)
    if text in list_examples():
        return load_example(text)
    if path.is_file():
        msg = f"{path}: unsupported plan library format {path.suffix or '(no extension)'!r} (expected {_expected()})"
        raise PlanLibraryError(msg)
    return load_example(text)


def save_library(lib: PlanLibrary, path: str | Path, *, kind: str | None = None) -> Path:
    """Write ``lib`` to ``path`` in the format its suffix (or ``kind``) names (:data:`FORMATS`)."""
    p = Path(path)
    fmt = _by_kind(kind) if kind is not None else format_for(p)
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
