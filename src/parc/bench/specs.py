"""What a benchmark runs: recognizer specs (``pf:1000``, ``exact``), noise conditions, libraries.

Recognizer specs (``--recognizers pf:100,pf:1000,exact``)
    ``pf:N`` — :class:`parc.recognition.particle.ParticleFilterRecognizer` with ``N`` particles;
    ``exact`` — :class:`parc.recognition.exact.ExactRecognizer`;
    ``module.path:attr`` — any factory ``attr(library, *, seed, **options)`` returning a
    :class:`~parc.recognition.base.GoalRecognizer` (the module must be importable by the workers).
    Options follow as ``:key=value`` (``pf:1000:budget_ms=2``, ``exact:max_states=200000``); a bare word
    after ``pf:N`` is the particle filter's proposal (``pf:1000:adapted`` = ``pf:1000:proposal=adapted``).

Noise conditions (``--noise clean --noise paper --noise mislabeled=0.2,missing=0.1``)
    ``clean`` (perfect observations), ``paper`` (30 % mislabeled, 5 % missing, 5 % extraneous — the
    paper's experiment 2), ``library`` (the library's own noise model), or ``key=value`` pairs with keys
    ``mislabeled``/``m``, ``missing``/``s``, ``extraneous``/``x``. The condition is both how the scenarios
    are corrupted and the noise model the recognizers are given (a matched model).

>>> RecognizerSpec.parse("pf:1000").n_particles
1000
>>> NoiseCondition.parse("paper").model.mislabeled
0.3
>>> NoiseCondition.parse("m=0.2,x=0.05").label
'mislabeled=0.2,extraneous=0.05'
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from parc.corpus import load_library
from parc.errors import ConfigError, ParcError
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition.base import GoalRecognizer
from parc.uri import parse_value

__all__ = [
    "PAPER_NOISE",
    "NoiseCondition",
    "RecognizerSpec",
    "parse_noise_list",
    "parse_recognizers",
    "resolve_library",
]

PAPER_NOISE = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
_NOISE_KEYS = {
    "mislabeled": "mislabeled",
    "m": "mislabeled",
    "missing": "missing",
    "s": "missing",
    "extraneous": "extraneous",
    "x": "extraneous",
}


@dataclass(frozen=True)
class RecognizerSpec:
    """A recognizer to benchmark: its label, kind (``pf``, ``exact`` or ``custom``) and settings."""

    label: str
    kind: str
    n_particles: int | None = None
    options: tuple[tuple[str, Any], ...] = ()
    factory: str | None = None

    @classmethod
    def parse(cls, text: str) -> RecognizerSpec:
        """Parse ``pf:N[:k=v…]``, ``exact[:k=v…]`` or ``module.path:attr[:k=v…]``."""
        raw = text.strip()
        parts = [p.strip() for p in raw.split(":")]
        head = parts[0].lower()
        rest = parts[1:]
        n: int | None = None
        factory: str | None = None
        if head in ("pf", "particle", "particles"):
            if not rest or not rest[0].isdigit() or int(rest[0]) < 1:
                msg = f"recognizer {raw!r}: expected pf:N with N a positive number of particles (e.g. pf:1000)"
                raise ConfigError(msg)
            n = int(rest[0])
            kind, rest = "pf", rest[1:]
        elif head == "exact":
            kind = "exact"
        elif parts[0].replace(".", "").replace("_", "").isalnum() and rest and rest[0].isidentifier():
            kind, factory, rest = "custom", f"{parts[0]}:{rest[0]}", rest[1:]
        else:
            msg = f"recognizer {raw!r}: expected pf:N, exact or module.path:factory (e.g. pf:100,pf:1000,exact)"
            raise ConfigError(msg)
        options = []
        for opt in rest:
            if kind == "pf" and opt.isidentifier():  # pf:1000:adapted is pf:1000:proposal=adapted
                opt = f"proposal={opt}"
            key, sep, val = opt.partition("=")
            if not sep or not key.isidentifier():
                msg = f"recognizer {raw!r}: option {opt!r} is not key=value (e.g. pf:1000:budget_ms=2)"
                raise ConfigError(msg)
            options.append((key, parse_value(val)))
        return cls(raw, kind, n, tuple(options), factory)

    @property
    def deterministic(self) -> bool:
        """Whether the recognizer's output does not depend on a seed (the exact recognizer)."""
        return self.kind == "exact"

    def _factory(self) -> Callable[..., Any]:
        if self.kind == "pf":
            from parc.recognition.particle import ParticleFilterRecognizer

            return ParticleFilterRecognizer
        if self.kind == "exact":
            from parc.recognition.exact import ExactRecognizer

            return ExactRecognizer
        assert self.factory is not None
        mod_name, _, attr = self.factory.partition(":")
        try:
            mod = importlib.import_module(mod_name)
        except ImportError as err:
            msg = f"recognizer {self.label!r}: cannot import module {mod_name!r} ({err})"
            raise ConfigError(msg) from err
        fn = getattr(mod, attr, None)
        if not callable(fn):
            msg = f"recognizer {self.label!r}: module {mod_name!r} has no callable {attr!r}"
            raise ConfigError(msg)
        return fn  # type: ignore[no-any-return]

    def build(self, library: PlanLibrary, seed: int | np.random.Generator | None) -> GoalRecognizer:
        """A new recognizer for ``library`` seeded with ``seed`` (ignored by the exact recognizer).

        A :class:`numpy.random.Generator` is passed as is (the particle filter then draws from it).
        """
        fn = self._factory()
        kwargs: dict[str, Any] = dict(self.options)
        if self.kind == "pf":
            kwargs["n_particles"] = self.n_particles
        if self.kind != "exact":
            kwargs["seed"] = seed
        try:
            rec = fn(library, **kwargs)
        except ParcError:
            raise
        except TypeError as err:
            msg = f"recognizer {self.label!r}: bad options {dict(self.options)} ({err})"
            raise ConfigError(msg) from err
        return rec  # type: ignore[no-any-return]


def resettable_with_seed(recognizer: GoalRecognizer) -> bool:
    """Whether ``recognizer.reset`` accepts a ``seed`` keyword (so one instance can serve many trials)."""
    try:
        return "seed" in inspect.signature(recognizer.reset).parameters
    except (TypeError, ValueError):
        return False


def parse_recognizers(text: str | Sequence[str]) -> list[RecognizerSpec]:
    """``"pf:100,pf:1000,exact"`` (or a list of such strings) → specs; duplicates are an error."""
    items = [text] if isinstance(text, str) else list(text)
    specs = [RecognizerSpec.parse(p) for item in items for p in item.split(",") if p.strip()]
    if not specs:
        msg = "--recognizers: expected at least one recognizer (e.g. pf:1000,exact)"
        raise ConfigError(msg)
    _refuse_repeats("--recognizers", [s.label for s in specs])
    return specs


@dataclass(frozen=True)
class NoiseCondition:
    """A named noise setting: ``model`` None means "keep the library's own noise model"."""

    label: str
    model: NoiseModel | None

    @classmethod
    def parse(cls, text: str) -> NoiseCondition:
        raw = text.strip()
        low = raw.lower()
        if low in ("clean", "none", "perfect", "0"):
            return cls("clean", NoiseModel())
        if low == "paper":
            return cls("paper", PAPER_NOISE)
        if low == "library":
            return cls("library", None)
        rates = {"mislabeled": 0.0, "missing": 0.0, "extraneous": 0.0}
        for part in raw.split(","):
            key, sep, val = part.strip().partition("=")
            name = _NOISE_KEYS.get(key.strip().lower())
            if not sep or name is None:
                msg = (
                    f"noise {raw!r}: expected clean, paper, library or key=value pairs with keys "
                    f"mislabeled (m), missing (s), extraneous (x), found {part.strip()!r}"
                )
                raise ConfigError(msg)
            try:
                rates[name] = float(val)
            except ValueError as err:
                msg = f"noise {raw!r}: {key}={val!r} is not a number"
                raise ConfigError(msg) from err
            if not 0.0 <= rates[name] <= 1.0:
                msg = f"noise {raw!r}: {name} must be a probability in [0, 1], found {rates[name]}"
                raise ConfigError(msg)
        if sum(rates.values()) > 1.0 + 1e-9:
            msg = f"noise {raw!r}: mislabeled + missing + extraneous must be <= 1, found {sum(rates.values()):g}"
            raise ConfigError(msg)
        if rates["missing"] >= 1.0:
            msg = f"noise {raw!r}: missing must be < 1"
            raise ConfigError(msg)
        label = ",".join(f"{k}={v:g}" for k, v in rates.items() if v > 0) or "clean"
        return cls(label, NoiseModel(rates["mislabeled"], rates["missing"], rates["extraneous"]))

    @classmethod
    def of(cls, label: str, model: NoiseModel) -> NoiseCondition:
        return cls(label, model)

    def apply(self, library: PlanLibrary) -> PlanLibrary:
        """``library`` with this noise model (the library itself for ``library``)."""
        return library if self.model is None else library.with_noise(self.model)


def parse_noise_list(items: Sequence[str] | None, default: Sequence[str] = ("clean", "paper")) -> list[NoiseCondition]:
    conds = [NoiseCondition.parse(x) for x in (items or default)]
    _refuse_repeats("--noise", [c.label for c in conds])
    return conds


def _refuse_repeats(option: str, labels: Sequence[str]) -> None:
    """A ``ConfigError`` naming ``option`` and the labels that stand in ``labels`` more than once."""
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        msg = f"{option}: {', '.join(dup)} given more than once"
        raise ConfigError(msg)


def resolve_library(spec: str | Path | PlanLibrary) -> PlanLibrary:
    """A library object from a name (``exp2``, ``paper-exp2``, any name ``parc.corpus`` knows) or a path."""
    if isinstance(spec, PlanLibrary):
        return spec
    return load_library(str(spec))
