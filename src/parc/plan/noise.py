"""The observation noise model of a plan library (paper §III-B; Massardi et al.).

When the observed person performs the true action ``a``, the observer sees:

- ``a`` itself with probability ``correct = 1 − mislabeled − missing − extraneous``;
- **mislabeled**: another terminal ``b`` drawn from the confusion distribution of ``a`` (uniform over
  the other terminals by default, or given per action);
- **missing**: nothing — ``a`` happens unobserved and the next action follows;
- **extraneous**: a symbol drawn from the extraneous emission distribution (uniform over all terminals
  by default) while ``a`` stays pending, to be emitted (again subject to noise) at the next step.

Library-wide rates apply to every action unless an action has an override. The paper's experiment-2
setting is one line: ``NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)``.

>>> nm = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
>>> round(nm.spec("a").correct, 2)
0.6
>>> nm.confusion_for("a", ("a", "b", "c"))
{'b': 0.5, 'c': 0.5}
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from parc.plan.problems import LibraryFieldError

__all__ = ["NoiseModel", "NoiseSpec", "normalised"]


def normalised(weights: Sequence[float]) -> tuple[list[float], float]:
    """``(weights / their sum, the sum)``, exact even when the sum overflows (weights of 1.7e308 each).

    The weights are scaled by their largest value first, so the shares stay right; the sum returned may be
    ``inf`` (for messages only). All-zero weights give zeros and a sum of 0.

    >>> normalised([1.7e308, 1.7e308])
    ([0.5, 0.5], inf)
    """
    top = max(weights, default=0.0)
    if not top > 0:
        return [0.0 for _ in weights], 0.0
    scaled = [w / top for w in weights]
    total = math.fsum(scaled)
    with_scale = total * top
    return [w / total for w in scaled], with_scale


def _pairs(
    d: Mapping[str, float] | Sequence[tuple[str, float]] | None,
) -> tuple[tuple[str, float], ...] | None:
    if d is None:
        return None
    items = d.items() if isinstance(d, Mapping) else d
    return tuple((str(k), float(v)) for k, v in items)


def _check_rate(where: str, value: float) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise LibraryFieldError(where, f"expected a probability in [0, 1], found {value!r}")


def _check_dist(where: str, pairs: tuple[tuple[str, float], ...], terminals: Sequence[str]) -> None:
    known = set(terminals)
    total = 0.0
    for k, (s, p) in enumerate(pairs):
        if s not in known:
            detail = f"undefined terminal action {s!r} (expected one of the library's terminals)"
            raise LibraryFieldError(f"{where}[{k}]", detail)
        if not math.isfinite(p) or p < 0:
            raise LibraryFieldError(f"{where}[{s}]", f"expected a probability >= 0, found {p}")
        total = max(total, p)
    if pairs and total <= 0:
        raise LibraryFieldError(where, "expected probabilities with a positive sum, found all zero")


@dataclass(frozen=True)
class _Rates:
    """The three noise rates (``correct`` is what is left), stored as floats."""

    mislabeled: float = 0.0
    missing: float = 0.0
    extraneous: float = 0.0

    def _set_rates(self, mislabeled: float, missing: float, extraneous: float) -> None:
        object.__setattr__(self, "mislabeled", float(mislabeled))
        object.__setattr__(self, "missing", float(missing))
        object.__setattr__(self, "extraneous", float(extraneous))


@dataclass(frozen=True)
class NoiseSpec(_Rates):
    """Noise rates for one action (``correct`` is what is left)."""

    confusion: tuple[tuple[str, float], ...] | None = None

    def __init__(
        self,
        mislabeled: float = 0.0,
        missing: float = 0.0,
        extraneous: float = 0.0,
        confusion: Mapping[str, float] | Sequence[tuple[str, float]] | None = None,
    ) -> None:
        self._set_rates(mislabeled, missing, extraneous)
        object.__setattr__(self, "confusion", _pairs(confusion))

    @property
    def correct(self) -> float:
        return max(0.0, 1.0 - self.mislabeled - self.missing - self.extraneous)

    @property
    def is_clean(self) -> bool:
        return self.mislabeled == 0 and self.missing == 0 and self.extraneous == 0

    def check(self, where: str, terminals: Sequence[str]) -> None:
        for name in ("mislabeled", "missing", "extraneous"):
            _check_rate(f"{where}.{name}", getattr(self, name))
        total = self.mislabeled + self.missing + self.extraneous
        if total > 1.0 + 1e-9:
            raise LibraryFieldError(where, f"expected mislabeled + missing + extraneous <= 1, found {total:g}")
        if self.missing >= 1.0:
            detail = f"expected < 1 (an action that is never observed cannot be recognised), found {self.missing}"
            raise LibraryFieldError(f"{where}.missing", detail)
        if self.confusion is not None:
            _check_dist(f"{where}.confusion", self.confusion, terminals)


@dataclass(frozen=True)
class NoiseModel(_Rates):
    """Library-wide noise rates, per-action overrides and the extraneous emission distribution."""

    extraneous_distribution: tuple[tuple[str, float], ...] | None = None
    overrides: tuple[tuple[str, NoiseSpec], ...] = field(default=())

    def __init__(
        self,
        mislabeled: float = 0.0,
        missing: float = 0.0,
        extraneous: float = 0.0,
        extraneous_distribution: Mapping[str, float] | Sequence[tuple[str, float]] | None = None,
        overrides: Mapping[str, NoiseSpec] | Sequence[tuple[str, NoiseSpec]] = (),
    ) -> None:
        self._set_rates(mislabeled, missing, extraneous)
        object.__setattr__(self, "extraneous_distribution", _pairs(extraneous_distribution))
        items: Any = overrides.items() if isinstance(overrides, Mapping) else overrides
        object.__setattr__(self, "overrides", tuple((str(k), v) for k, v in items))

    @property
    def default(self) -> NoiseSpec:
        return NoiseSpec(self.mislabeled, self.missing, self.extraneous)

    @property
    def is_clean(self) -> bool:
        return self.default.is_clean and all(s.is_clean for _, s in self.overrides)

    def spec(self, action: str) -> NoiseSpec:
        """The noise rates that apply to ``action``."""
        for name, s in self.overrides:
            if name == action:
                return s
        return self.default

    def confusion_for(self, action: str, terminals: Sequence[str]) -> dict[str, float]:
        """Normalised distribution of the symbol seen instead of ``action`` when it is mislabeled; empty when
        ``action`` is never mislabeled (its rate is 0: no table over the terminals is built, so a clean library
        of 10^5 terminals costs no 10^10 entries)."""
        s = self.spec(action)
        if s.mislabeled <= 0:
            return {}
        if s.confusion is not None:
            pairs = [(k, p) for k, p in s.confusion if p > 0]
        else:
            others = [t for t in terminals if t != action]
            pairs = [(t, 1.0) for t in others]
        shares, total = normalised([p for _, p in pairs])
        return {k: q for (k, _), q in zip(pairs, shares, strict=True)} if total > 0 else {}

    def extraneous_for(self, terminals: Sequence[str]) -> dict[str, float]:
        """Normalised distribution of an extraneous symbol."""
        pairs = list(self.extraneous_distribution) if self.extraneous_distribution else [(t, 1.0) for t in terminals]
        shares, _ = normalised([p for _, p in pairs])
        return {k: q for (k, p), q in zip(pairs, shares, strict=True) if p > 0}

    def check(self, terminals: Sequence[str]) -> None:
        """Raise :class:`~parc.plan.problems.LibraryFieldError` (``field``: the ``noise…`` path) if the model is inconsistent with ``terminals``."""
        self.default.check("noise", terminals)
        overridden = {name for name, _ in self.overrides}
        if self.mislabeled > 0 and len(set(terminals)) < 2 and any(t not in overridden for t in terminals):
            detail = (
                f"mislabeled = {self.mislabeled:g} but the library has one terminal action only, so there is no "
                "other action to mislabel it as (expected mislabeled: 0, or more terminal actions)"
            )
            raise LibraryFieldError("noise.mislabeled", detail)
        if self.extraneous_distribution is not None:
            _check_dist("noise.extraneous_distribution", self.extraneous_distribution, terminals)
        known = set(terminals)
        seen: set[str] = set()
        for name, s in self.overrides:
            if name not in known:
                detail = f"undefined terminal action {name!r} (expected one of the library's terminals)"
                raise LibraryFieldError(f"noise.actions[{name}]", detail)
            if name in seen:
                raise LibraryFieldError(f"noise.actions[{name}]", "duplicate override")
            seen.add(name)
            s.check(f"noise.actions[{name}]", terminals)
            if s.mislabeled > 0 and not self.confusion_for(name, terminals):
                detail = "mislabeled > 0 needs at least one other symbol to confuse it with"
                raise LibraryFieldError(f"noise.actions[{name}].confusion", detail)

    def describe(self) -> str:
        if self.is_clean:
            return "none (perfect observations)"
        d = self.default
        text = (
            f"mislabeled {d.mislabeled:g}, missing {d.missing:g}, extraneous {d.extraneous:g} (correct {d.correct:g})"
        )
        if self.overrides:
            text += f"; {len(self.overrides)} per-action overrides"
        return text
