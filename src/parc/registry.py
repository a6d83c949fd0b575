"""One way from a name to a plug-in: :class:`Registry`, a small table ``kind → factory`` (or a lazy
``"module:attribute"`` path, imported on first use), which checks the options against the factory's signature
once and names the valid kinds when a kind is unknown.

Every plug-in kind of PARC is one: the sources (:data:`parc.sources.registry.SOURCES`), the sinks
(:data:`parc.sinks.registry.SINKS`), the detectors (:data:`parc.perception.detectors.base.DETECTORS`), the
recognizers (:data:`parc.recognition.factory.RECOGNIZERS`), the particle filter's proposals and resamplings
(:data:`parc.recognition.particle.PROPOSALS`, :data:`parc.recognition.resampling.RESAMPLINGS`) and the plan
library formats (:data:`parc.corpus.load.FORMATS`). The verb is ``create`` (``create_source``, ``create_sink``,
``create_detector``, ``create_recognizer``), the name of the kind field is ``kind``; docs/plugins.md shows how a
package adds its own.

Options are checked once, before the factory runs (:func:`check_options`): a keyword the factory does not take
is refused naming the ones it does, and a value that cannot be a numeric parameter (``"abc"``, ``nan``,
``1e309``, ``2.5`` for an ``int``, ``None`` where no ``None`` is allowed, a negative ``seed``) is refused naming
the option. The settings dataclasses of the perception stages are built by the same check
(:func:`create_settings`).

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
>>> shapes.create("square", side="wide")
Traceback (most recent call last):
...
ValueError: shape 'square': option side='wide': expected a number
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import re
from collections.abc import Callable, Iterator, Mapping
from typing import Any, TypeVar, is_typeddict

from parc.errors import ConfigError, ParcError

__all__ = ["Registry", "check_options", "create_settings", "parameters"]

T = TypeVar("T")
#: ``(annotation words, default)`` of one keyword option
Parameter = tuple[frozenset[str], Any]
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _words(annotation: Any) -> frozenset[str]:
    if annotation is inspect.Parameter.empty or annotation is dataclasses.MISSING:
        return frozenset()
    text = annotation.__name__ if isinstance(annotation, type) else str(annotation)
    return frozenset(_WORD.findall(str(text)))


def _load(path: str) -> Any:
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)


def _typed_dict(fn: Callable[..., Any], annotation: Any) -> Any:
    """The ``TypedDict`` of a ``**kwargs: Unpack[Options]`` parameter of ``fn`` (None if it is not one)."""
    text = annotation if isinstance(annotation, str) else repr(annotation)
    found = re.search(r"Unpack\[([A-Za-z_][A-Za-z0-9_.]*)\]", text)
    if found is None:
        return None
    target = getattr(fn, "__init__", fn) if isinstance(fn, type) else fn
    scope = getattr(target, "__globals__", {})
    value: Any = scope.get(found.group(1).split(".")[0])
    for part in found.group(1).split(".")[1:]:
        value = getattr(value, part, None)
    return value if is_typeddict(value) else None


def parameters(fn: Any, extra: Any = None) -> tuple[dict[str, Parameter], bool] | None:
    """The keyword options ``fn`` takes, ``{name: (annotation words, default)}``, and whether it takes any other
    keyword besides those (a ``**kwargs`` that is not ``**kwargs: Unpack[SomeTypedDict]``, whose keys count).
    ``extra``: what ``fn`` takes through its ``**kwargs`` (a dataclass: its fields; a ``TypedDict``: its keys; a
    callable: its own options); then they count as ``fn``'s options and no other keyword is taken. None when
    ``fn`` has no signature."""
    out: dict[str, Parameter] = {}
    open_ended = False
    if is_typeddict(fn):  # its keys, none with a default
        return {name: (_words(ann), None) for name, ann in fn.__annotations__.items()}, False
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):  # a builtin without a signature: let the call decide
        return None
    for p in params:
        if p.kind is p.VAR_KEYWORD:
            unpacked = _typed_dict(fn, p.annotation)
            if unpacked is None:
                open_ended = True
            else:
                out.update({k: v for k, v in (parameters(unpacked) or ({}, False))[0].items() if k not in out})
        elif p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            out[p.name] = (_words(p.annotation), p.default)
    if extra is not None and open_ended:
        more = parameters(extra)
        if more is not None:
            out.update({k: v for k, v in more[0].items() if k not in out})
            open_ended = more[1]
    return out, open_ended


def _expected_value(key: str, value: Any, words: frozenset[str], default: Any) -> str:
    """What a numeric option's ``value`` should have been (empty when it is fine or the option is not numeric)."""
    if words & {"str", "Any", "object"} or isinstance(value, list | tuple | dict):
        return ""
    if (isinstance(value, bool) and "bool" in words) or (isinstance(value, str) and "Path" in words):
        return ""
    flag = ("bool" in words and words <= {"bool", "None", "Optional"}) or (not words and isinstance(default, bool))
    if flag:  # a switch: true or false, or 1 / 0 (a spec's "maybe" was taken as a true string before)
        if (value is None and words & {"None", "Optional"}) or (isinstance(value, int) and value in (0, 1)):
            return ""
        return "true or false"
    if words:
        numeric = bool(words & {"int", "float"})
        whole = "int" in words and "float" not in words
    else:
        numeric = isinstance(default, int | float) and not isinstance(default, bool)
        whole = isinstance(default, int)
    if not numeric:
        return ""
    if value is None:
        return "" if default is None or words & {"None", "Optional"} else "a number"
    if isinstance(value, str | bool):
        return "a number"
    if isinstance(value, float) and not math.isfinite(value):
        return "a finite number"
    if whole and isinstance(value, float):
        return "a whole number"
    if key == "seed" and isinstance(value, int | float) and value < 0:
        return "a seed >= 0"
    return ""


def check_options(
    fn: Callable[..., Any],
    what: str,
    options: Mapping[str, Any],
    *,
    error: type[Exception] = ConfigError,
    extra: Any = None,
    values: bool = True,
    positional: int = 0,
    also: tuple[str, ...] = (),
) -> None:
    """Raise ``error`` naming ``what`` when ``fn`` takes no keyword named like one of ``options`` or (``values``)
    when a value cannot be the numeric parameter it is given for; ``extra`` as in :func:`parameters`;
    ``positional``: how many leading parameters the caller fills by position (not options, not listed);
    ``also``: options the caller itself reads before calling ``fn`` (listed among the valid ones, never refused).

    >>> def camera(width: int = 640, fps: float = 30.0, name: str = "cam") -> None: ...
    >>> check_options(camera, "camera", {"width": 64.5})
    Traceback (most recent call last):
    ...
    parc.errors.ConfigError: camera: option width=64.5: expected a whole number
    """
    found = parameters(fn, extra)
    if found is None:
        return
    params, open_ended = found
    for name in list(params)[:positional]:
        del params[name]
    if not open_ended:
        for key in options:
            if key not in params and key not in also:
                names = [*params, *(n for n in also if n not in params)]
                valid = ", ".join(n for n in names if not n.startswith("_")) or "none"
                msg = f"{what}: bad option {key!r} (expected {valid})"
                raise error(msg)
    if not values:
        return
    for key, value in options.items():
        if key in params:
            expected = _expected_value(key, value, *params[key])
            if expected:
                msg = f"{what}: option {key}={value!r}: expected {expected}"
                raise error(msg)


def create_settings(cls: type[T], d: Any, where: str, *, error: type[Exception] = ConfigError) -> T:
    """``cls(**d)`` for a settings dataclass ``cls`` whose every field has a default (the perception stages'
    :class:`~parc.perception.affordance.AffordanceModel`, :class:`~parc.perception.segmentation.SegmenterConfig`,
    …): a key that is not a field is refused by :func:`check_options` (``where: bad option 'k' (expected …)``),
    a ``d`` that is not a mapping by its type; the values are the dataclass's own to check."""
    if not isinstance(d, Mapping):
        msg = f"{where}: expected a mapping, found {type(d).__name__}"
        raise error(msg)
    check_options(cls, where, d, error=error, values=False)
    return cls(**d)


class Registry(Mapping[str, Callable[..., T]]):
    """Plug-ins of one kind (``what``: "sink", "resampling" …), by name; errors are ``error`` (a
    :class:`~parc.errors.ParcError` by default: :class:`~parc.errors.ConfigError`).

    A read-only mapping ``kind → factory`` too (``registry["kind"]``, ``.items()``; a missing kind is a
    ``KeyError`` there, as for any mapping), so a plain dict of plug-ins can become a registry unchanged."""

    def __init__(self, what: str, *, error: type[Exception] = ConfigError) -> None:
        self.what = what
        self.error = error
        self._entries: dict[str, Callable[..., T] | str] = {}
        self._extra: dict[str, Any] = {}

    def register(self, kind: str, factory: Callable[..., T] | str, *, options: Any = None) -> None:
        """Add (or replace) ``kind``: a callable, or ``"package.module:attribute"`` imported on first use.
        ``options``: what the factory takes through its ``**kwargs`` (or the ``"module:attribute"`` path of it): a
        dataclass (the simulator's :class:`~parc.sim.SimConfig`), a ``TypedDict`` or a callable whose options they
        are (the ``auto`` recognizer's, passed on to the particle filter); they are checked like its own keywords
        (a ``**kwargs: Unpack[SomeTypedDict]`` needs no declaring: its keys are read from the signature)."""
        self._entries[kind.lower()] = factory
        self._extra.pop(kind.lower(), None)
        if options is not None:
            self._extra[kind.lower()] = options

    def unregister(self, kind: str) -> None:
        """Remove ``kind`` (a plug-in's tests undo their registering so); an unknown kind is an error."""
        if kind not in self:
            raise self.unknown(kind)
        del self._entries[kind.lower()]
        self._extra.pop(kind.lower(), None)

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

    def _resolve(self, kind: str, entry: Any) -> Any:
        if not isinstance(entry, str):
            return entry
        try:
            return _load(entry)
        except ParcError:
            raise
        except (ImportError, AttributeError) as err:
            msg = f"{self.what} {kind!r}: cannot load {entry} ({err})"
            raise self.error(msg) from err

    def factory(self, kind: str) -> Callable[..., T]:
        """The factory of ``kind`` (imported now if it was registered lazily)."""
        key = kind.lower()
        entry = self._entries.get(key)
        if entry is None:
            raise self.unknown(kind)
        fn: Callable[..., T] = self._resolve(kind, entry)
        self._entries[key] = fn
        return fn

    def options(self, kind: str) -> Any:
        """What ``kind``'s factory takes through ``**kwargs``, as registered (None: nothing declared)."""
        key = kind.lower()
        entry = self._extra.get(key)
        if entry is None:
            return None
        cls: Any = self._resolve(kind, entry)
        self._extra[key] = cls
        return cls

    def check(
        self,
        kind: str,
        options: Mapping[str, Any],
        what: str | None = None,
        *,
        positional: int = 0,
        also: tuple[str, ...] = (),
    ) -> Callable[..., T]:
        """The factory of ``kind``, once ``options`` are known to be keywords it takes, with values it can take
        (``positional``, ``also``: as for :func:`check_options`)."""
        fn = self.factory(kind)
        where = what or f"{self.what} {kind!r}"
        extra = self.options(kind)
        check_options(fn, where, options, error=self.error, extra=extra, positional=positional, also=also)
        return fn

    def create(self, kind: str, *args: Any, what: str | None = None, **options: Any) -> T:
        """``factory(*args, **options)`` for ``kind``; a bad option value's ``TypeError`` names ``what``."""
        fn = self.check(kind, options, what, positional=len(args))
        try:
            return fn(*args, **options)
        except TypeError as err:  # a missing argument, a value the factory refuses by type
            msg = f"{what or f'{self.what} {kind!r}'}: bad option ({err})"
            raise self.error(msg) from err
