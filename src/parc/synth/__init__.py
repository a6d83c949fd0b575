"""Synthetic plan libraries (:mod:`parc.synth.generator`) and sampled scenarios (:mod:`parc.synth.scenarios`)."""

from parc.synth.generator import PRESETS, GeneratorParams, generate_library, generate_preset
from parc.synth.scenarios import (
    Scenario,
    ScenarioStep,
    load_scenarios,
    sample_scenario,
    sample_scenarios,
    save_scenarios,
)

__all__ = [
    "PRESETS",
    "GeneratorParams",
    "Scenario",
    "ScenarioStep",
    "generate_library",
    "generate_preset",
    "load_scenarios",
    "sample_scenario",
    "sample_scenarios",
    "save_scenarios",
]
