"""What the two particle filters share: settings, seeding, the anytime budget, unknown symbols, stats.

:class:`~parc.recognition.bootstrap.BootstrapFilter` (the paper's) and
:class:`~parc.recognition.adapted.AdaptedFilter` (the default) subclass :class:`ParticleFilterBase`;
:class:`~parc.recognition.particle.ParticleFilterRecognizer` picks one by its ``proposal``.

Anytime
    With ``budget_ms``, ``n_particles`` is the maximum population and the filter starts with
    ``min(n_particles, 1000)``. After every observation it measures the wall time of that step and sets
    the population for the next one to ``clamp(N · 0.8 · budget / elapsed, min_particles, n_particles)``
    (at most doubling per step); the adapted size is kept across :meth:`reset`. Timing makes such runs
    non-reproducible; without ``budget_ms`` a seeded run is reproducible exactly.
"""

from __future__ import annotations

import time
from typing import Any, TypedDict

import numpy as np

from parc.defaults import PARTICLES
from parc.plan.execution import ExecState, ExecutionModel
from parc.plan.library import PlanLibrary
from parc.recognition.belief import GoalBelief
from parc.recognition.compiled import (
    CompiledModel,
    FloatArray,
    IntArray,
    make_belief,
    resolve_execution,
    unknown_symbol_belief,
)

__all__ = ["DEFAULT_MAX_TABLE_MB", "FilterOptions", "ParticleFilterBase", "check_mb"]

#: the filters' compiled tables' bound in bytes (``max_table_mb``; with ``max_cached_states``): past it they are
#: rebuilt between two observations, as past the state bound (issue 21, round 8: docs/recognition.md, "Memory").
#: Above what the curve's libraries reach in bench_scale's runs (and4, 1.2M states: ~150 MB), so that their steps
#: and posteriors do not change; a bound for endless or recursive streams.
DEFAULT_MAX_TABLE_MB = 384.0


def check_mb(name: str, value: float | None) -> float | None:
    """``value`` as a size in MB (None: unbounded), or a ValueError naming ``name`` and what was expected."""
    if value is None or (isinstance(value, float) and value == float("inf")):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 or value != value:
        msg = f"{name}: expected a positive size in MB (a number), found {value!r}"
        raise ValueError(msg)
    return float(value)


class FilterOptions(TypedDict, total=False):
    """The keyword options every particle filter takes (:class:`ParticleFilterBase`'s, with its defaults);
    :class:`~parc.recognition.particle.ParticleFilterRecognizer` passes them on unchanged."""

    n_particles: int
    budget_ms: float | None
    seed: int | np.random.Generator | None
    execution: ExecutionModel | None
    top_k: int
    explain_k: int
    sequential_goals: bool
    min_particles: int
    max_cached_states: int
    max_table_mb: float | None
    stratified: bool


class ParticleFilterBase:
    """Common state of the particle filters; subclasses implement :meth:`_start` and :meth:`_step`."""

    proposal = ""

    def __init__(
        self,
        library: PlanLibrary,
        *,
        n_particles: int = PARTICLES,
        budget_ms: float | None = None,
        seed: int | np.random.Generator | None = None,
        execution: ExecutionModel | None = None,
        top_k: int = 3,
        explain_k: int = 3,
        sequential_goals: bool = False,
        min_particles: int = 50,
        max_cached_states: int = 400_000,
        max_table_mb: float | None = DEFAULT_MAX_TABLE_MB,
        stratified: bool = True,
    ) -> None:
        if n_particles < 1:
            msg = f"n_particles: expected at least 1 particle, found {n_particles}"
            raise ValueError(msg)
        if budget_ms is not None and not budget_ms > 0:
            msg = f"budget_ms: expected a positive time budget in milliseconds, found {budget_ms}"
            raise ValueError(msg)
        execution = resolve_execution(library, execution, sequential_goals, "ParticleFilterRecognizer")
        self.library = library
        self.execution = execution
        self.n_particles = n_particles
        self.budget_ms = budget_ms
        self.min_particles = max(1, min(min_particles, n_particles))
        self.top_k = top_k
        self.explain_k = explain_k
        self.stratified = stratified
        mb = check_mb("max_table_mb", max_table_mb)
        self.max_table_mb = mb
        self.model = CompiledModel(
            execution, max_states=max_cached_states, compact=True, max_bytes=None if mb is None else int(mb * 2**20)
        )
        self._seed = seed
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._unknown: set[str] = set()
        self._n = 0
        self.log_evidence = 0.0
        # with a budget, start from a modest population and let the measured step time adapt it; the
        # adapted size survives reset() (it is a property of the machine, not of the observed person)
        self._n_target = n_particles if budget_ms is None else min(n_particles, max(self.min_particles, 1000))
        self._belief: GoalBelief

    # -- public API -----------------------------------------------------------------------------
    def reset(self) -> None:
        if not isinstance(self._seed, np.random.Generator):
            self._rng = np.random.default_rng(self._seed)
        self._n = 0
        self.log_evidence = 0.0
        self._belief = self._start()

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    @property
    def population(self) -> list[tuple[ExecState, float]]:
        raise NotImplementedError

    @property
    def stats(self) -> dict[str, Any]:
        """Public counters: the population size in use, and the compiled tables' sizes
        (:attr:`CompiledModel.stats`)."""
        return {"n_particles": self._n_target, "n_observations": self._n, **self.model.stats}

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        t0 = time.perf_counter()
        self._n += 1
        self.model.tick()
        o = self.model.symbol_id(symbol)
        if o is None:
            self._belief = unknown_symbol_belief(
                self._belief, symbol, self._unknown, self.library.name, self._n, time_ns
            )
            return self._belief
        self._belief = self._step(o, time_ns)
        if self.budget_ms is not None:
            self._adapt(time.perf_counter() - t0)
        return self._belief

    # -- subclasses -----------------------------------------------------------------------------
    def _start(self) -> GoalBelief:
        raise NotImplementedError

    def _step(self, o: int, time_ns: int | None) -> GoalBelief:
        raise NotImplementedError

    def _belief_of(
        self,
        ids: IntArray,
        w: FloatArray,
        prediction: tuple[FloatArray, FloatArray, float],
        time_ns: int | None,
        flags: frozenset[str],
        info: dict[str, Any],
        sums: tuple[float, FloatArray, float, IntArray] | None = None,
    ) -> GoalBelief:
        """The belief of the weighted states ``(ids, w)``: :func:`make_belief` with this filter's settings,
        ``info`` after the keys every particle filter reports (``recognizer``, ``proposal``); ``sums``: its
        reductions, where already taken."""
        return make_belief(
            self.model,
            ids,
            w,
            prediction,
            n_observations=self._n,
            time_ns=time_ns,
            flags=flags,
            info={"recognizer": "particle", "proposal": self.proposal, **info},
            top_k=self.top_k,
            explain_k=self.explain_k,
            sums=sums,
        )

    def _adapt(self, elapsed_s: float) -> None:
        assert self.budget_ms is not None
        n = self._n_target
        target = n * 0.8 * (self.budget_ms / 1000.0) / max(elapsed_s, 1e-9)
        self._n_target = int(max(self.min_particles, min(self.n_particles, 2 * n, target)))
