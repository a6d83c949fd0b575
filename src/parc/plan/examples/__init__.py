"""Named example plan libraries shipped with PARC (load them with :func:`load_example` or
:func:`parc.plan.io.load_library`).

- ``teadomain``: the paper's kitchen domain (Tea-, Choco- and Coffee-making over its 10 object classes),
  a YAML file in this package;
- ``exp2``: the PARC authors' experiment-2 library in the paper's 5-action form (long and short holds
  of a colour are one action), imported at load time from the shared data file
  ``plan-libraries/parc-pr/bibliotheque_plan.txt`` (GPL-3.0, not copied into PARC), with the paper's
  experiment-2 noise (30 % mislabeled, 5 % missing, 5 % extraneous);
- ``exp2-raw``: the same library with its 10 terminals (short and long holds apart), same noise;
- every generator preset of :data:`parc.synth.generator.PRESETS` (e.g. ``paper-exp2``), generated with seed 0.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

from parc.errors import PlanLibraryError
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel

__all__ = ["EXP2_NOISE", "example_description", "list_examples", "load_example"]

#: The paper's experiment-2 noise setting (§V-B: 30 % mislabeled, 10 % missing/extraneous).
EXP2_NOISE = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)

_FIXED: dict[str, str] = {
    "teadomain": "the paper's kitchen domain: Tea-, Choco- and Coffee-making over its 10 object classes",
    "exp2": "the PARC authors' experiment-2 library, 5-action form (Hold(colour)), paper's noise 30/5/5 %",
    "exp2-raw": "the PARC authors' experiment-2 library, raw 10-action form (HoldShort/HoldLong), noise 30/5/5 %",
}


def _presets() -> dict[str, str]:
    from parc.synth import generator

    return {name: f"generated: {p.describe()} (seed 0)" for name, p in generator.PRESETS.items()}


def list_examples() -> list[str]:
    """Names accepted by :func:`load_example`."""
    return [*_FIXED, *_presets()]


def example_description(name: str) -> str:
    """One line saying what the example ``name`` is."""
    d = {**_FIXED, **_presets()}
    if name not in d:
        raise _unknown(name)
    return d[name]


def _unknown(name: str) -> PlanLibraryError:
    return PlanLibraryError(
        f"unknown example library {name!r} (expected a .yaml/.yml or .txt file, or one of: {', '.join(list_examples())})"
    )


@lru_cache(maxsize=32)
def load_example(name: str) -> PlanLibrary:
    """The example library ``name`` (cached: libraries are immutable)."""
    if name == "teadomain":
        from parc.plan.io import loads_library

        text = resources.files(__name__).joinpath("teadomain.yaml").read_text(encoding="utf-8")
        return loads_library(text, source="<example teadomain>/teadomain.yaml")
    if name in ("exp2", "exp2-raw"):
        from parc.datasets import shared_data
        from parc.plan.importers.parc_pr import load_parc_pr

        path = shared_data("plan-libraries", "parc-pr", "bibliotheque_plan.txt")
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
    from parc.synth import generator

    if name in generator.PRESETS:
        return generator.generate_preset(name, seed=0)
    raise _unknown(name)
