"""Synthetic plan libraries (:mod:`parc.synth.generator`) and sampled scenarios (:mod:`parc.synth.scenarios`)."""

from parc.synth.scenarios import (
    Scenario,
    ScenarioStep,
    load_scenarios,
    sample_scenario,
    sample_scenarios,
    save_scenarios,
)

__all__ = [
    "Scenario",
    "ScenarioStep",
    "load_scenarios",
    "sample_scenario",
    "sample_scenarios",
    "save_scenarios",
]
