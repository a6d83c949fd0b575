"""One place that builds goal recognizers from a spec: used by ``parc recognize``, the pipeline (YAML
config) and the bench.

Specs (case-insensitive head)
    ``auto`` (the default) — :class:`~parc.recognition.auto.AutoRecognizer`: exact when the reachable
    state space is small, the particle filter otherwise;
    ``exact`` — :class:`~parc.recognition.exact.ExactRecognizer`; ``exact:lazy=true`` (lazy, nothing
    counted up front) and ``exact:threshold=T`` / ``exact:max_support=K`` (bounded, with an error bound on
    every belief) — :class:`~parc.recognition.bounded.BoundedRecognizer`; ``exact:pruned=true:threshold=T``
    (the eager tables, each step pushed from the states kept; numba) — :class:`~parc.recognition.pruned.PrunedRecognizer`;
    ``pf:N[:proposal[:resampling]]`` — :class:`~parc.recognition.particle.ParticleFilterRecognizer` with
    ``N`` particles (``pf`` alone: 1000; ``particle`` is an alias of ``pf``), e.g. ``pf:1000``,
    ``pf:1000:bootstrap``, ``pf:500:adapted:systematic``;
    ``module.path:attr`` — any callable ``attr(library, **options)`` returning a
    :class:`~parc.recognition.base.GoalRecognizer` (it receives ``seed`` and the options given).
    Options may follow as ``:key=value`` (``pf:1000:budget_ms=2``, ``exact:max_states=500000``,
    ``auto:max_states=10000``; values read by :func:`parc.uri.parse_value`: numbers, ``true``/``false``
    (also ``yes``/``no``, ``on``/``off``), ``none``, else text); they override the keyword options of
    :func:`create_recognizer`.

Options every built-in kind takes
    ``seed`` (ignored by ``exact``), ``after_end`` and ``mode`` (the execution model's; default: the
    library's own fields when it has them, else 0.01 and ``"authors"``), ``sequential_goals``,
    ``top_k``, ``explain_k``, ``symmetry`` (``true`` / ``twins``, ``residual``: the execution model's symmetry
    reduction, one canonical state per class of states equal up to interchangeable (and done) children — the
    same goal posteriors from fewer states, :mod:`parc.plan.symmetry`; default off, except for ``pf`` (``residual``,
    :func:`~parc.recognition.particle.filter_symmetry`) and ``auto`` above its eager bound (``large_symmetry``)), ``execution`` (a ready :class:`~parc.plan.execution.ExecutionModel`;
    then ``after_end``/``mode``/``symmetry`` must be left out). ``budget_ms`` applies to ``pf`` and ``auto``. Others per kind:
    the keywords of its class in :data:`RECOGNIZERS`. Options are checked once, against the class's
    signature, before anything is built: unknown options and bad values raise
    :class:`~parc.errors.ConfigError` naming the valid ones.

>>> parse_spec("pf:500:bootstrap").options
(('n_particles', 500), ('proposal', 'bootstrap'))
>>> parse_spec("auto").kind
'auto'
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from parc.defaults import PARTICLES, RECOGNIZER
from parc.errors import ConfigError, ParcError
from parc.plan.execution import ExecutionModel
from parc.plan.library import PlanLibrary
from parc.recognition.base import GoalRecognizer
from parc.registry import Registry, check_options
from parc.uri import parse_value

__all__ = [
    "DEFAULT_SPEC",
    "RECOGNIZERS",
    "RecognizerSpec",
    "build_recognizer",
    "choice_message",
    "create_recognizer",
    "parse_spec",
]

DEFAULT_SPEC = RECOGNIZER
#: options :func:`create_recognizer` itself reads (the execution model's, the concurrent recognizer's) and does
#: not pass on; every other option is checked against the chosen factory's signature (:data:`RECOGNIZERS`)
_OWN = ("after_end", "mode", "symmetry", "concurrent", "durations", "start_probability")
#: the built-in recognizer kinds, each a class called as ``cls(library, **options)`` (imported on first use)
RECOGNIZERS: Registry[GoalRecognizer] = Registry("recognizer")
RECOGNIZERS.register("exact", "parc.recognition.exact:ExactRecognizer")
RECOGNIZERS.register("pf", "parc.recognition.particle:ParticleFilterRecognizer")
# auto passes its **pf_options on to the particle filter: they are checked as the filter's options
RECOGNIZERS.register(
    "auto", "parc.recognition.auto:AutoRecognizer", options="parc.recognition.particle:ParticleFilterRecognizer"
)
RECOGNIZERS.register("bounded", "parc.recognition.bounded:BoundedRecognizer")  # exact: lazy / bounded options
RECOGNIZERS.register("pruned", "parc.recognition.pruned:PrunedRecognizer")  # exact:pruned=true (eager tables)
_ALIASES = {"pf": "pf", "particle": "pf", "particles": "pf", "exact": "exact", "auto": "auto"}


@dataclass(frozen=True)
class RecognizerSpec:
    """A parsed spec: ``kind`` (``auto``, ``exact``, ``pf`` or ``custom``), options, the factory path
    of a custom kind, and the text it came from (its ``label`` in tables and reports). The one spec type of
    the CLI, the configuration, the pipeline, ``parc eval`` and the bench: parsed once, built many times (:meth:`create`)."""

    text: str
    kind: str
    options: tuple[tuple[str, Any], ...] = ()
    factory: str | None = None

    @classmethod
    def parse(cls, text: str) -> RecognizerSpec:
        """:func:`parse_spec`."""
        return parse_spec(text)

    @property
    def label(self) -> str:
        """The spec as written (``pf:1000``): what tables, reports and result files call the recognizer."""
        return self.text

    @property
    def deterministic(self) -> bool:
        """Whether the output does not depend on a seed (``exact``)."""
        return self.kind == "exact"

    @property
    def n_particles(self) -> int | None:
        """The particles of a ``pf`` (the default when the spec gives none) or ``auto`` spec, else None."""
        if self.kind not in ("pf", "auto"):
            return None
        n = dict(self.options).get("n_particles")
        return PARTICLES if n is None and self.kind == "pf" else n

    def check(self, **options: Any) -> None:
        """Refuse (:class:`ConfigError`) options this spec's recognizer does not take, as
        :func:`create_recognizer` would, without a library (the configuration checks its settings so). The
        concurrent recognizer's options (``concurrent``, ``durations``, ``window``, ``start_probability``) and
        a custom factory's are left to :func:`create_recognizer`, which knows the library."""
        if self.kind == "custom" or {"concurrent", "durations", "window", "start_probability"} & set(options):
            return
        _checked(self, {**options, **dict(self.options)})

    def create(
        self, library: PlanLibrary, seed: int | np.random.Generator | None = None, **options: Any
    ) -> GoalRecognizer:
        """A new recognizer for ``library`` (:func:`create_recognizer`); ``seed`` is ignored by ``exact``."""
        return create_recognizer(library, self, seed=seed, **options)

    def build(
        self, library: PlanLibrary, seed: int | np.random.Generator | None = None, **options: Any
    ) -> GoalRecognizer:
        """The older name of :meth:`create`."""
        return self.create(library, seed, **options)


def parse_spec(text: str) -> RecognizerSpec:
    """Parse a spec (see the module docstring); :class:`ConfigError` with the grammar otherwise."""
    raw = text.strip()
    parts = [p.strip() for p in raw.split(":")]
    head = parts[0].lower()
    rest = parts[1:]
    opts: list[tuple[str, Any]] = []
    kind = _ALIASES.get(head)
    factory: str | None = None
    grammar = "auto, exact, pf:N[:proposal[:resampling]] or module.path:factory, options as :key=value"
    if kind == "pf":
        if rest and "=" not in rest[0]:
            if not rest[0].isdigit() or int(rest[0]) < 1:
                msg = f"recognizer {raw!r}: expected pf:N with N a positive number of particles (e.g. pf:1000)"
                raise ConfigError(msg)
            opts.append(("n_particles", int(rest[0])))
            rest = rest[1:]
        for key in ("proposal", "resampling"):  # bare words after N, in this order
            if rest and "=" not in rest[0]:
                opts.append((key, rest[0].lower()))
                rest = rest[1:]
    elif kind is None:
        if parts[0].replace(".", "").replace("_", "").isalnum() and rest and rest[0].isidentifier():
            kind, factory, rest = "custom", f"{parts[0]}:{rest[0]}", rest[1:]
        else:
            msg = f"recognizer {raw!r}: expected {grammar}"
            raise ConfigError(msg)
    for opt in rest:
        key, sep, val = opt.partition("=")
        if not sep or not key.strip().isidentifier():
            msg = f"recognizer {raw!r}: option {opt!r} is not key=value (e.g. pf:1000:budget_ms=2); grammar: {grammar}"
            raise ConfigError(msg)
        opts.append((key.strip(), parse_value(val.strip())))
    return RecognizerSpec(raw, kind, tuple(opts), factory)


def _custom(spec: RecognizerSpec) -> Callable[..., Any]:
    assert spec.factory is not None
    mod_name, _, attr = spec.factory.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as err:
        msg = f"recognizer {spec.text!r}: cannot import module {mod_name!r} ({err})"
        raise ConfigError(msg) from err
    fn = getattr(mod, attr, None)
    if not callable(fn):
        msg = f"recognizer {spec.text!r}: module {mod_name!r} has no callable {attr!r}"
        raise ConfigError(msg)
    return fn  # type: ignore[no-any-return]


def create_recognizer(
    library: PlanLibrary,
    spec: str | RecognizerSpec = DEFAULT_SPEC,
    *,
    seed: int | np.random.Generator | None = None,
    budget_ms: float | None = None,
    after_end: float | None = None,
    mode: str | None = None,
    sequential_goals: bool = False,
    explain: bool = True,
    **options: Any,
) -> GoalRecognizer:
    """A new recognizer for ``library`` from ``spec`` (a string or a parsed :class:`RecognizerSpec`).

    ``None`` keyword values mean "the default". Options in the spec string override the keywords.
    ``explain=False``: no partial-plan explanations (``explain_k=0``, for scoring, which does not read
    them) unless the spec sets ``explain_k`` itself; a custom factory is given no such option. The ``auto``
    recognizer's choice is logged once (logger ``parc``, level INFO).
    """
    sp = parse_spec(spec) if isinstance(spec, str) else spec
    if sp.kind != "custom":
        conc = _concurrent(library, sp, seed, {**options, **dict(sp.options)})
        if conc is not None:
            return conc
    options.pop("concurrent", None)
    options.pop("durations", None)
    if not explain and sp.kind != "custom":
        options.setdefault("explain_k", 0)
    merged: dict[str, Any] = {
        "seed": seed,
        "budget_ms": budget_ms,
        "after_end": after_end,
        "mode": mode,
        "sequential_goals": sequential_goals,
        **options,
        **dict(sp.options),
    }
    if sp.kind == "custom":
        kw = {k: v for k, v in merged.items() if v is not None and not (k == "sequential_goals" and v is False)}
        fn = _custom(sp)
        check_options(fn, f"recognizer {sp.text!r}", kw, positional=1)
        return _call(sp, fn, library, kw)
    kind, given = _checked(sp, merged)  # options checked once, before any work
    kw = {**given, "execution": _execution(library, sp, merged)}
    if kind in ("exact", "pruned") and merged.get("symmetry") is not None:
        kw.setdefault("large_symmetry", False)  # the symmetry asked for, also past max_states
    rec = _call(sp, RECOGNIZERS.factory(kind), library, kw)
    message = choice_message(rec)
    if message:
        logging.getLogger("parc").info("%s", message)
    return rec


def choice_message(rec: GoalRecognizer) -> str | None:
    """The line that says how ``rec`` recognizes, where it says (``reason``: ``auto``'s choice, prefixed
    ``auto recognizer:``; exact over canonical states, the concurrent recognizer's: as they are), else None."""
    reason = getattr(rec, "reason", None)
    if not reason:
        return None
    from parc.recognition.auto import AutoRecognizer

    return f"auto recognizer: {reason}" if isinstance(rec, AutoRecognizer) else str(reason)


def _checked(sp: RecognizerSpec, merged: Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    """The kind a built-in spec builds (``exact`` with ``lazy``/``threshold``/``max_support``: ``bounded``) and
    the options it is given, checked against that kind's signature."""
    given = {k: v for k, v in merged.items() if v is not None and k not in _OWN}
    kind = sp.kind
    if kind == "exact":
        given.pop("seed", None)
        if given.pop("pruned", False):
            kind = "pruned"  # the eager tables, the step pushed from the kept states: recognition/pruned.py
        elif given.pop("lazy", False) or any(k in given for k in ("threshold", "max_support", "mass_cut")):
            # lazy exact (threshold 0) or bounded: recognition/bounded.py (no max_states: nothing is counted)
            kind = "bounded"
            given.pop("max_states", None)
    routed = ("seed", "lazy", "threshold", "max_support", "pruned") if sp.kind == "exact" else ()
    RECOGNIZERS.check(kind, given, f"recognizer {sp.text!r}", positional=1, also=(*_OWN, *routed))
    return kind, given


def build_recognizer(library: PlanLibrary, spec: str | RecognizerSpec = DEFAULT_SPEC, **options: Any) -> GoalRecognizer:
    """The older name of :func:`create_recognizer` (kept for existing code; new code calls ``create_recognizer``)."""
    return create_recognizer(library, spec, **options)


def _concurrent(
    library: PlanLibrary, sp: RecognizerSpec, seed: int | np.random.Generator | None, opts: dict[str, Any]
) -> GoalRecognizer | None:
    """The concurrent-goals recognizer (issue 20) when ``concurrent`` (or the library's ``max_concurrent``) is
    above 1 or ``durations`` is asked for; None otherwise (today's recognizers)."""
    k = opts.get("concurrent")
    k = library.max_concurrent if k is None else k
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        msg = f"recognizer {sp.text!r}: concurrent: expected a number of plans >= 1, found {k!r}"
        raise ConfigError(msg)
    dur = opts.get("durations")
    if k == 1 and not dur:
        return None
    from parc.recognition.concurrent import ConcurrentRecognizer

    method = {"exact": "exact", "pf": "filter", "auto": "auto"}[sp.kind]
    kw: dict[str, Any] = {"max_concurrent": k, "method": method, "seed": seed}
    allowed = {"top_k", "explain_k", "n_particles", "max_states", "tol", "start_probability", "window"}
    kw.update({key: v for key, v in opts.items() if key in allowed and v is not None})
    if dur is not None:
        kw["durations"] = bool(dur)
    return _call(sp, ConcurrentRecognizer, library, kw)


def _execution(library: PlanLibrary, sp: RecognizerSpec, kw: Mapping[str, Any]) -> ExecutionModel:
    """The execution model: the one given, or one with ``after_end``/``mode`` from the options, else
    from the library's fields (when it has them), else the defaults."""
    given = kw.get("execution")
    if given is not None:
        if kw.get("after_end") is not None or kw.get("mode") is not None or kw.get("symmetry") is not None:
            msg = (
                f"recognizer {sp.text!r}: give after_end/mode/symmetry either on the ExecutionModel or as options, "
                "not both"
            )
            raise ConfigError(msg)
        if not isinstance(given, ExecutionModel):
            msg = f"recognizer {sp.text!r}: execution must be an ExecutionModel, found {type(given).__name__}"
            raise ConfigError(msg)
        return given
    after_end = kw.get("after_end")
    if after_end is None:
        after_end = getattr(library, "after_end", None)
    mode = kw.get("mode")
    if mode is None:
        mode = getattr(library, "mode", None)
    settings: dict[str, Any] = {"sequential_goals": bool(kw.get("sequential_goals"))}
    if after_end is not None:
        settings["after_end"] = after_end
    if mode is not None:
        settings["mode"] = mode
    symmetry = kw.get("symmetry")
    if symmetry is None and sp.kind == "pf":  # the filters' default (ParticleFilterRecognizer's own)
        from parc.recognition.particle import filter_symmetry

        symmetry = filter_symmetry(library)
    if symmetry is not None:  # checked by the execution model (its ValueError named with the spec below)
        settings["symmetry"] = symmetry
    try:
        return ExecutionModel(library, **settings)
    except (TypeError, ValueError) as err:
        msg = f"recognizer {sp.text!r}: {err}"
        raise ConfigError(msg) from err


def _call(sp: RecognizerSpec, fn: Callable[..., Any], library: PlanLibrary, kw: dict[str, Any]) -> GoalRecognizer:
    try:
        rec = fn(library, **kw)
    except ParcError:
        raise
    except (TypeError, ValueError) as err:
        shown = {k: v for k, v in kw.items() if k != "execution"}
        msg = f"recognizer {sp.text!r}: bad options {shown} ({err})"
        raise ConfigError(msg) from err
    return rec  # type: ignore[no-any-return]
