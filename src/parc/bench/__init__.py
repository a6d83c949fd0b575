"""The benchmark harness (``parc bench``): the paper's plan-recognition experiments, seeded and scalable.

One module per experiment, over the shared :class:`~parc.bench.runner.Runner` and executor:

- :func:`run_fig7` (:mod:`.fig7`) — rank / top-1 / P(true goal) by observation and by completion (Fig. 7);
- :func:`run_accuracy` (:mod:`.accuracy`) — final and per-step top-1, ranked first by step k, next-action
  hit rates, mean rank, with optional noise and particle sweeps;
- :func:`run_cost` (:mod:`.cost`) — time per observation, initialisation time, peak memory (Table I's row);
- :func:`run_ceiling` (:mod:`.ceiling`) — the gap between particle filters and the exact recognizer;
- :mod:`.video` — the two experiments on simulated video.

Tables are defined in :mod:`.tables`, plots in :mod:`.plots`, files in :mod:`.report`. All take a
:class:`BenchConfig` and return an :class:`ExperimentResult`; see docs/bench.md.
"""

from __future__ import annotations

from parc.bench.accuracy import run_accuracy
from parc.bench.ceiling import run_ceiling
from parc.bench.config import BenchConfig, ExperimentResult
from parc.bench.cost import run_cost
from parc.bench.fig7 import run_fig7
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
