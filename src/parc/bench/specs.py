"""What a benchmark runs: recognizer specs (``pf:1000``, ``exact``), noise conditions, libraries.

Recognizer specs (``--recognizers auto,pf:1000,exact``): the grammar of
    :mod:`parc.recognition.factory` — ``auto``, ``exact``, ``pf:N[:proposal[:resampling]]``,
    ``module.path:attr`` (any factory ``attr(library, *, seed, **options)``; the module must be
    importable by the workers), options as ``:key=value`` (``pf:1000:budget_ms=2``).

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

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from parc.corpus import load_library
from parc.errors import ConfigError
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition.factory import RecognizerSpec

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
