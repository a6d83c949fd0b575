"""The named corpus of plan libraries shipped with PARC or generated on demand (``parc library list``).

- ``teadomain``: the paper's kitchen domain (Tea-, Choco- and Coffee-making over its 10 object classes),
  a YAML file in this package;
- ``kitchen-coco``: everyday kitchen goals over COCO object classes (``Hold(cup)``, ``Hold(wine glass)``…),
  the classes an off-the-shelf COCO detector reports, a YAML file in this package;
- ``exp2``: the PARC authors' experiment-2 library in the paper's 5-action form (long and short holds
  of a colour are one action), imported at load time from the authors' file ``bibliotheque_plan.txt``
  (GPL-3.0, never shipped with PARC: the asset ``parc-pr-exp2`` of :mod:`parc.assets`, fetched on first use),
  with the paper's experiment-2 noise (30 % mislabeled, 5 % missing, 5 % extraneous);
- ``exp2-raw``: the same library with its 10 terminals (short and long holds apart), same noise;
- every generator preset of :data:`parc.synth.generator.PRESETS` (e.g. ``paper-exp2``), generated with seed 0.

This package sits above :mod:`parc.plan` and :mod:`parc.synth` and imports both; neither imports it.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from importlib import resources

from parc.errors import PlanLibraryError
from parc.plan.importers.parc_pr import load_parc_pr
from parc.plan.io import loads_library
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.synth import generator

__all__ = ["EXP2_NOISE", "SHIPPED", "example_description", "list_examples", "load_example", "required_asset"]

#: The paper's experiment-2 noise setting (§V-B: 30 % mislabeled, 10 % missing/extraneous).
EXP2_NOISE = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)

#: Libraries shipped as YAML files of this package: name -> one-line description.
SHIPPED: dict[str, str] = {
    "teadomain": "the paper's kitchen domain: Tea-, Choco- and Coffee-making over its 10 object classes",
    "kitchen-coco": "everyday kitchen goals (drink, cereal, fruit, table, sandwich) over COCO object classes",
}

_IMPORTED: dict[str, str] = {
    "exp2": "the PARC authors' experiment-2 library, 5-action form (Hold(colour)), paper's noise 30/5/5 %",
    "exp2-raw": "the PARC authors' experiment-2 library, raw 10-action form (HoldShort/HoldLong), noise 30/5/5 %",
}


#: Libraries built from a downloaded asset: name -> asset name (:mod:`parc.assets`).
_ASSET_OF: dict[str, str] = {"exp2": "parc-pr-exp2", "exp2-raw": "parc-pr-exp2"}


def required_asset(name: str) -> str | None:
    """The asset the example ``name`` is built from (None for shipped and generated libraries)."""
    return _ASSET_OF.get(name)


def _presets() -> dict[str, str]:
    return {name: f"generated: {p.describe()} (seed 0)" for name, p in generator.PRESETS.items()}


def _descriptions() -> dict[str, str]:
    return {**SHIPPED, **_IMPORTED, **_presets()}


def list_examples() -> list[str]:
    """Names accepted by :func:`load_example`."""
    return list(_descriptions())


def example_description(name: str) -> str:
    """One line saying what the example ``name`` is."""
    d = _descriptions()
    if name not in d:
        raise unknown_example(name)
    return d[name]


def unknown_example(name: str) -> PlanLibraryError:
    return PlanLibraryError(
        f"unknown example library {name!r} (expected a .yaml/.yml or .txt file, or one of: {', '.join(list_examples())})"
    )


def _shipped(name: str) -> PlanLibrary:
    text = resources.files(__package__ or "parc.corpus").joinpath(f"{name}.yaml").read_text(encoding="utf-8")
    return loads_library(text, source=f"<example {name}>/{name}.yaml")


def _exp2(name: str) -> PlanLibrary:
    from parc.assets import fetch_file

    path = fetch_file(_ASSET_OF[name], "bibliotheque_plan.txt")
    raw = name == "exp2-raw"
    return load_parc_pr(
        path,
        collapse=not raw,
        name=name,
        noise=EXP2_NOISE,
        description=(
            "The PARC authors' experiment-2 library (jean-massardi/PARC-PR Plans/bibliotheque_plan.txt), "
            + (
                "raw 10-action form: short and long holds of a colour apart"
                if raw
                else "the paper's 5-action form: short and long holds of a colour are one action"
            )
            + "; noise of the paper's experiment 2."
        ),
    )


def _loader(name: str) -> Callable[[str], PlanLibrary] | None:
    if name in SHIPPED:
        return _shipped
    if name in _IMPORTED:
        return _exp2
    if name in generator.PRESETS:
        return lambda n: generator.generate_preset(n, seed=0)
    return None


@lru_cache(maxsize=32)
def load_example(name: str) -> PlanLibrary:
    """The example library ``name`` (cached: libraries are immutable)."""
    load = _loader(name)
    if load is None:
        raise unknown_example(name)
    return load(name)
