"""The benchmark harness (``parc bench``): the paper's plan-recognition experiments, seeded and scalable.

- :func:`run_fig7` — rank / top-1 / P(true goal) by observation and by scenario completion (Fig. 7);
- :func:`run_accuracy` — final and per-step top-1, ranked first by step k, next-action hit rates, mean
  rank, with optional noise and particle sweeps;
- :func:`run_cost` — time per observation, initialisation time, peak memory (Table I's row);
- :func:`run_ceiling` — the gap between particle filters and the exact recognizer.

All take a :class:`BenchConfig` and return an :class:`ExperimentResult`; see docs/bench.md.
"""

from __future__ import annotations

from parc.bench.experiments import BenchConfig, ExperimentResult, run_accuracy, run_ceiling, run_cost, run_fig7
from parc.bench.specs import PAPER_NOISE, NoiseCondition, RecognizerSpec

__all__ = [
    "PAPER_NOISE",
    "BenchConfig",
    "ExperimentResult",
    "NoiseCondition",
    "RecognizerSpec",
    "run_accuracy",
    "run_ceiling",
    "run_cost",
    "run_fig7",
]
