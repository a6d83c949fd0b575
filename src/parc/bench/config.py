"""What every experiment takes and gives: :class:`BenchConfig` (the CLI's options) and :class:`ExperimentResult`.

>>> BenchConfig(trials=10).trials
10
"""

from __future__ import annotations

import shlex
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from parc.bench.specs import NoiseCondition, RecognizerSpec, parse_noise_list, parse_recognizers
from parc.errors import ConfigError
from parc.plan.library import PlanLibrary

__all__ = ["DEFAULT_PARTICLES", "BenchConfig", "ExperimentResult", "command_line"]

DEFAULT_PARTICLES = (50, 100, 200, 500, 1000, 2000, 5000, 10000, 100000)


@dataclass
class BenchConfig:
    """Settings shared by the experiments (the CLI's options).

    ``progress``: show a progress bar (drawn only when stderr is a terminal). ``resume``: reuse the trials
    a previous run with the same settings saved in ``out`` (``trials_*.jsonl``) and run only the rest.
    """

    libraries: Sequence[str | Path | PlanLibrary] = ("exp2",)
    recognizers: Sequence[str | RecognizerSpec] = ("auto", "pf:1000", "exact")
    noise: Sequence[str | NoiseCondition] = ("clean", "paper")
    trials: int = 100
    seed: int = 0
    out: str | Path | None = None
    workers: int | None = None
    scheduler: str | None = None
    progress: bool = True
    plots: bool = True
    command: str | None = None
    resume: bool = False
    # accuracy
    noise_sweep: bool = False
    particle_sweep: bool = False
    levels: Sequence[float] = (0.0, 0.1, 0.2, 0.3, 0.4)
    particles: Sequence[int] = DEFAULT_PARTICLES
    sweep_trials: int | None = None
    # cost
    repeats: int = 5
    # the machine and code version, recorded when the experiment starts (filled in by the experiments)
    machine: dict[str, Any] | None = None

    def specs(self) -> list[RecognizerSpec]:
        out: list[RecognizerSpec] = []
        for r in self.recognizers:
            out.extend([r] if isinstance(r, RecognizerSpec) else parse_recognizers(str(r)))
        labels = [s.label for s in out]
        dup = sorted({x for x in labels if labels.count(x) > 1})
        if dup or not out:
            msg = f"--recognizers: {', '.join(dup)} given more than once" if dup else "--recognizers: none given"
            raise ConfigError(msg)
        return out

    def conditions(self) -> list[NoiseCondition]:
        conds = [c for c in self.noise if isinstance(c, NoiseCondition)]
        return conds + parse_noise_list([str(c) for c in self.noise if not isinstance(c, NoiseCondition)] or None)

    def check(self) -> None:
        if self.trials < 1:
            msg = f"--trials: expected at least 1 trial, found {self.trials}"
            raise ConfigError(msg)
        if self.repeats < 1:
            msg = f"--repeats: expected at least 1, found {self.repeats}"
            raise ConfigError(msg)
        if self.sweep_trials is not None and self.sweep_trials < 1:
            msg = f"--sweep-trials: expected at least 1, found {self.sweep_trials}"
            raise ConfigError(msg)
        if any(not 0.0 <= x < 1.0 for x in self.levels):
            msg = f"--levels: expected noise rates in [0, 1), found {list(self.levels)}"
            raise ConfigError(msg)
        if any(int(n) < 1 for n in self.particles):
            msg = f"--particles: expected positive particle counts, found {list(self.particles)}"
            raise ConfigError(msg)
        if self.resume and self.out is None:
            msg = "--resume: expected an output folder (--out) holding the previous run's trials"
            raise ConfigError(msg)


@dataclass
class ExperimentResult:
    """What an experiment produced: its tables (lists of row dicts), files written, Markdown summary."""

    name: str
    out: Path | None
    tables: dict[str, list[dict[str, Any]]]
    summary: str
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    resumed: int = 0  # trials reused from a previous run (--resume)


def command_line(argv: Sequence[str]) -> str:
    """The command as a user would retype it."""
    return "parc " + " ".join(shlex.quote(a) for a in argv)
