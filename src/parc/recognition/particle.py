"""The Massardi particle filter (paper §III-B; Massardi, Gravel & Beaudry, ICAPS 2019): one entry point.

:class:`ParticleFilterRecognizer` runs one of two filters of the same generative model (the execution
model with delayed commitment, eq. 3, and the noise model inside the particles):

- ``proposal="adapted"`` (**the default**), ``resampling="optimal"`` (**the default**):
  :class:`~parc.recognition.adapted.AdaptedFilter` — weighted distinct states, the missing-action chains
  and the emission enumerated exactly wherever they fit, Fearnhead-Clifford resampling down to ``N``
  states. Exact on libraries of at most ``N`` reachable states; checked against the exact recognizer
  (total variation ≤ .02 at N = 1000 on generated libraries of ≤ 10k states, long noisy traces).
  ``resampling="systematic"`` / ``"multinomial"`` keep ``N`` equally weighted particles instead.
- ``proposal="bootstrap"``: :class:`~parc.recognition.bootstrap.BootstrapFilter` — the paper's scheme
  (keep the particles whose drawn emission matches the observation, refill by copying survivors). It
  can lose a goal for good (all its particles miss one unusual observation); kept as the paper's filter.

Unknown symbols (not terminals of the library) are uninformative: the belief is carried over, flagged
``unknown_symbol``, with one :class:`~parc.recognition.compiled.RecognitionWarning` per symbol. On a
recursive library whose expansion was cut by the execution model's bounds the belief is flagged
``truncated``. ``budget_ms`` adapts the population to a time budget (see
:mod:`parc.recognition.filtering`).

>>> from parc.plan.library import PlanLibrary, Rule
>>> lib = PlanLibrary(("a", "b", "c"), ("X", "Y"), ("X", "Y"),
...                   (Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("a", "c"), ((0, 1),))))
>>> pf = ParticleFilterRecognizer(lib, n_particles=500, seed=1)
>>> pf.observe("a").next_actions[0][1] > 0.3
True
>>> pf.observe("c").top_goal
'Y'
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Unpack

from parc.plan.execution import ExecState, ExecutionModel, Symmetry
from parc.plan.library import PlanLibrary
from parc.recognition.adapted import DEFAULT_RESAMPLING, DEFAULT_ROW_TOL, DEFAULT_THIN, AdaptedFilter
from parc.recognition.belief import GoalBelief
from parc.recognition.bootstrap import BootstrapFilter
from parc.recognition.emission_memo import DEFAULT_MAX_MEMO_MB
from parc.recognition.filtering import FilterOptions, ParticleFilterBase
from parc.recognition.resampling import RESAMPLINGS
from parc.registry import Registry

__all__ = [
    "DEFAULT_PROPOSAL",
    "DEFAULT_RESAMPLING",
    "DEFAULT_SYMMETRY",
    "PROPOSALS",
    "RESAMPLINGS",
    "ParticleFilterRecognizer",
    "filter_symmetry",
]

#: the particle-filter proposals by name (a :class:`parc.registry.Registry`)
PROPOSALS: Registry[ParticleFilterBase] = Registry("proposal", error=ValueError)
PROPOSALS.register("adapted", AdaptedFilter)
PROPOSALS.register("bootstrap", BootstrapFilter)
# "adapted" measured better at equal N and within the time targets (docs/recognition.md, docs/benchmarks.md)
DEFAULT_PROPOSAL = "adapted"
#: The symmetry reduction the filters run with by default (:mod:`parc.plan.symmetry`): one particle state per class
#: of states equal up to interchangeable and done children, the same posterior to rounding over fewer states, so a
#: population of ``N`` covers more of it. Measured (docs/benchmarks.md, "Round 7, merged"): exp2 (27,064 states,
#: 8,484 canonical) ``pf:1000`` TV to exact .0112 -> .0052 at 1.17 -> 0.85 ms CPU; or4 (234,384 -> 50,816) TV .0189
#: -> .0123, 967 -> 483 MB (10 scenarios, same run). Off on a library with a recursion (untested there).
DEFAULT_SYMMETRY: Symmetry = "residual"


def filter_symmetry(library: PlanLibrary, symmetry: Symmetry | None = None) -> Symmetry:
    """The symmetry reduction a filter runs with: ``symmetry`` if given, else :data:`DEFAULT_SYMMETRY` on a library
    without recursion (none on one with)."""
    if symmetry is not None:
        return symmetry
    return False if library.recursive_symbols else DEFAULT_SYMMETRY


class ParticleFilterRecognizer:
    """Online goal recognition with the Massardi particle filter (see the module docstring).

    Parameters
        ``n_particles``: population size (the maximum with ``budget_ms``; with ``resampling="optimal"``
        the bound on distinct weighted states); ``budget_ms``: per-observation time budget that adapts
        the population; ``min_particles``: the floor of that adaptation; ``seed``: an int, a
        :class:`numpy.random.Generator` or None (with an int, :meth:`reset` restarts the same random
        stream, so ``recognize`` twice gives the same beliefs); ``execution``: the execution model
        (default ``ExecutionModel(library, sequential_goals=sequential_goals, symmetry=filter_symmetry(library,
        symmetry))``: over canonical states, :data:`DEFAULT_SYMMETRY`, unless ``symmetry`` says otherwise or the
        library has a recursion); ``top_k``,
        ``explain_k``: next actions / plan trees listed in the belief; ``max_cached_states``: bound on
        the compiled state tables (default 400,000; rebuilt with the live states when exceeded, so memory stays flat on
        endless streams); ``max_table_mb``: the same tables' bound in MB (default
        :data:`~parc.recognition.filtering.DEFAULT_MAX_TABLE_MB`; None: none); ``max_memo_mb``: the adapted filter's
        memo of emission rows, in MB (default :data:`~parc.recognition.emission_memo.DEFAULT_MAX_MEMO_MB`: dropped and
        built again past it, the same floats); ``stratified`` (default True): stratified / systematic draws (False: the
        plain independent draws, and multinomial resampling); ``proposal``: ``"adapted"`` (default) or
        ``"bootstrap"`` (the paper's); ``resampling``: ``"optimal"`` (default), ``"systematic"`` or
        ``"multinomial"`` (adapted proposal only); ``max_enumerated``, ``row_tol``, ``thin``: see
        :class:`~parc.recognition.adapted.AdaptedFilter`.
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        proposal: str = DEFAULT_PROPOSAL,
        resampling: str = DEFAULT_RESAMPLING,
        max_enumerated: int | None = None,
        row_tol: float | None = None,
        thin: float | None = None,
        max_memo_mb: float | None = DEFAULT_MAX_MEMO_MB,
        symmetry: Symmetry | None = None,
        **options: Unpack[FilterOptions],
    ) -> None:
        cls = PROPOSALS.get(proposal)
        if cls is None or not isinstance(proposal, str):
            msg = f"proposal: expected one of {', '.join(map(repr, PROPOSALS))}, found {proposal!r}"
            raise ValueError(msg)
        if resampling not in RESAMPLINGS:
            msg = f"resampling: expected one of {', '.join(map(repr, RESAMPLINGS))}, found {resampling!r}"
            raise ValueError(msg)
        if options.get("execution") is None:
            sequential = bool(options.get("sequential_goals", False))
            options["execution"] = ExecutionModel(
                library, sequential_goals=sequential, symmetry=filter_symmetry(library, symmetry)
            )
        elif symmetry is not None:
            msg = "symmetry: give it on the ExecutionModel or as an option, not both"
            raise ValueError(msg)
        self.filter: ParticleFilterBase
        if cls is AdaptedFilter:
            self.filter = AdaptedFilter(
                library,
                resampling=resampling,
                max_enumerated=max_enumerated,
                row_tol=DEFAULT_ROW_TOL if row_tol is None else row_tol,
                thin=DEFAULT_THIN if thin is None else thin,
                max_memo_mb=max_memo_mb,
                **options,
            )
        else:
            self.filter = BootstrapFilter(library, **options)
        self.library = library
        self.proposal = proposal
        self.resampling = getattr(self.filter, "resampling", resampling)

    # -- delegation -----------------------------------------------------------------------------
    @property
    def execution(self) -> ExecutionModel:
        return self.filter.execution

    @property
    def n_particles(self) -> int:
        return self.filter.n_particles

    @property
    def budget_ms(self) -> float | None:
        return self.filter.budget_ms

    @property
    def belief(self) -> GoalBelief:
        return self.filter.belief

    @property
    def population(self) -> list[tuple[ExecState, float]]:
        """Distinct states of the population, largest first: particle counts (bootstrap) or weights
        summing to 1 (adapted)."""
        return self.filter.population

    @property
    def stats(self) -> dict[str, Any]:
        """Public counters (population size, compiled states, folded laws, table rebuilds)."""
        return self.filter.stats

    @property
    def log_evidence(self) -> float:
        """Estimated ``log P(o_1..o_t)`` (adapted proposal; exact when every step was)."""
        return self.filter.log_evidence

    def reset(self) -> None:
        self.filter.reset()

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        return self.filter.observe(symbol, time_ns=time_ns)

    def start_from(self, states: Sequence[tuple[ExecState, float]], *, n_observations: int = 0) -> GoalBelief:
        """Continue from a belief over execution states (adapted proposal only)."""
        if not isinstance(self.filter, AdaptedFilter):
            msg = "start_from: only the adapted proposal can start from a weighted belief"
            raise ValueError(msg)
        return self.filter.start_from(states, n_observations=n_observations)
