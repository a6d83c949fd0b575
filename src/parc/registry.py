"""One way from a name to a plug-in: :class:`Registry`, a small table ``kind → factory`` (or a lazy
``"module:attribute"`` path, imported on first use), which checks the options against the factory's signature
once and names the valid kinds when a kind is unknown.

Used by the sinks (:data:`parc.sinks.registry.SINKS`), the recognizers
(:data:`parc.recognition.factory.RECOGNIZERS`), the particle filter's proposals and resamplings
(:data:`parc.recognition.particle.PROPOSALS`, :data:`parc.recognition.resampling.RESAMPLINGS`); the verb is
``create`` and the name of the kind field is ``kind``.

>>> shapes = Registry("shape", error=ValueError)
>>> shapes.register("square", lambda side=1.0: side * side)
>>> shapes.register("fraction", "fractions:Fraction")  # lazy: imported when first created
>>> shapes.create("square", side=3.0), shapes.create("fraction", 3, 4)
(9.0, Fraction(3, 4))
>>> shapes.create("circle")
Traceback (most recent call last):
...
ValueError: shape 'circle': unknown kind; expected one of fraction, square
>>> shapes.create("square", edge=2)
Traceback (most recent call last):
...
ValueError: shape 'square': bad option 'edge' (expected side)
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Iterator, Mapping
from typing import Any, TypeVar

from parc.errors import ConfigError, ParcError

__all__ = ["Registry", "check_options"]

T = TypeVar("T")


def check_options(fn: Callable[..., Any], what: str, options: Mapping[str, Any], *, error: type[Exception]) -> None:
    """Raise ``error`` naming ``what`` when ``fn`` takes no keyword named like one of ``options``."""
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: let the call decide
        return
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return
    names = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    for key in options:
        if key not in names:
            valid = ", ".join(n for n in names if not n.startswith("_")) or "none"
            msg = f"{what}: bad option {key!r} (expected {valid})"
            raise error(msg)


class Registry(Mapping[str, Callable[..., T]]):
    """Plug-ins of one kind (``what``: "sink", "resampling" …), by name; errors are ``error`` (a
    :class:`~parc.errors.ParcError` by default: :class:`~parc.errors.ConfigError`).

    A read-only mapping ``kind → factory`` too (``registry["kind"]``, ``.items()``; a missing kind is a
    ``KeyError`` there, as for any mapping), so a plain dict of plug-ins can become a registry unchanged."""

    def __init__(self, what: str, *, error: type[Exception] = ConfigError) -> None:
        self.what = what
        self.error = error
        self._entries: dict[str, Callable[..., T] | str] = {}

    def register(self, kind: str, factory: Callable[..., T] | str) -> None:
        """Add (or replace) ``kind``: a callable, or ``"package.module:attribute"`` imported on first use."""
        self._entries[kind.lower()] = factory

    def __contains__(self, kind: object) -> bool:
        return isinstance(kind, str) and kind.lower() in self._entries

    def __getitem__(self, kind: str) -> Callable[..., T]:
        if kind not in self:
            raise KeyError(kind)
        return self.factory(kind)

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def kinds(self) -> tuple[str, ...]:
        """The registered kinds, in registration order."""
        return tuple(self._entries)

    def unknown(self, kind: str) -> Exception:
        """The error for an unknown ``kind``, naming the valid ones."""
        return self.error(f"{self.what} {kind!r}: unknown kind; expected one of {', '.join(sorted(self._entries))}")

    def factory(self, kind: str) -> Callable[..., T]:
        """The factory of ``kind`` (imported now if it was registered lazily)."""
        entry = self._entries.get(kind.lower())
        if entry is None:
            raise self.unknown(kind)
        if isinstance(entry, str):
            module, _, attr = entry.partition(":")
            try:
                fn = getattr(importlib.import_module(module), attr)
            except ParcError:
                raise
            except (ImportError, AttributeError) as err:
                msg = f"{self.what} {kind!r}: cannot load {entry} ({err})"
                raise self.error(msg) from err
            self._entries[kind.lower()] = entry = fn
        return entry

    def check(self, kind: str, options: Mapping[str, Any], what: str | None = None) -> Callable[..., T]:
        """The factory of ``kind``, once ``options`` are known to be keywords it takes."""
        fn = self.factory(kind)
        check_options(fn, what or f"{self.what} {kind!r}", options, error=self.error)
        return fn

    def create(self, kind: str, *args: Any, what: str | None = None, **options: Any) -> T:
        """``factory(*args, **options)`` for ``kind``; a bad option value's ``TypeError`` names ``what``."""
        fn = self.check(kind, options, what)
        try:
            return fn(*args, **options)
        except TypeError as err:  # a missing argument, a value the factory refuses by type
            msg = f"{what or f'{self.what} {kind!r}'}: bad option ({err})"
            raise self.error(msg) from err
