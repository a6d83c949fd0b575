"""The ``auto`` recognizer (the default everywhere): exact where it is fast, the particle filter otherwise.

Choice, made once per library before the first observation
    The reachable execution states are counted (:func:`~parc.recognition.exact.count_states`) up to
    ``max_states`` (default :data:`AUTO_MAX_STATES`, measured: ``benchmarks/bench_recognition.py
    --auto-bound``, ``docs/benchmarks.md``); a library whose grammar alone proves more
    (:mod:`~parc.recognition.state_bound`) is not enumerated: the same choice, deterministic, in milliseconds. At most that many, and no recursion: the
    :class:`~parc.recognition.exact.ExactRecognizer`. A larger finite state space is counted again over canonical
    states (``large_symmetry``, below); where they fit the bound, the exact recognizer over them (its exact or pruned
    step chosen as below the bound; or4: 234,384 states, 50,816 canonical). Else the bounded
    recognizer (:class:`~parc.recognition.bounded.BoundedRecognizer`, issue 21) with ``threshold``
    (default :data:`AUTO_THRESHOLD_FITS` where the grammar's lower bound shows that every state a stream meets fits
    in its tables, else :data:`AUTO_THRESHOLD`; over canonical states :data:`AUTO_THRESHOLD_SYMMETRY_FITS` and
    :data:`AUTO_THRESHOLD_SYMMETRY`) and ``max_support``, run over one canonical state per class of states equal up
    to interchangeable and done children (``large_symmetry``, default ``"residual"``; ``"twins"``, ``False``: the
    execution model's symmetry reduction, :mod:`parc.plan.symmetry`; 4.6× / 4.1× fewer states at 234k / 1.2M), each
    goal's dropped mass given back to its kept states (``goal_mass``, default True since round 8: a cut does not move
    the goal posterior; TV to exact .029 → .008 at 1.2M states, 30 scenarios, docs/benchmarks.md); its
    cost follows the posterior's support, not the library, and every belief carries its error bound. A recursion reachable from a goal (unbounded
    state space): the default :class:`~parc.recognition.particle.ParticleFilterRecognizer` (adapted
    proposal, optimal resampling) with ``n_particles``.

Switch while running
    With ``budget_ms``, an exact step slower than the budget ``patience`` times in a row (default 2)
    hands over to the particle filter, started from the exact belief over execution states (resampled
    down to ``N`` states), for the rest of the stream; :meth:`reset` goes back to the exact recognizer.
    The bounded recognizer takes the budget itself: it raises its threshold when a step is slower than
    the budget and lowers it again when steps are fast (never below ``threshold``).

Every belief's ``info`` holds ``auto`` (``"exact"``, ``"bounded"`` or ``"particle"``), ``auto_reason`` (a
sentence) and ``auto_bound`` (an upper bound on the total-variation distance of this belief to the exact
posterior: 0 for exact, the bounded recognizer's ``error_bound``, None for the particle filter, whose
error is statistical); :attr:`AutoRecognizer.reason` is the sentence, for a caller to print once.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from parc.defaults import PARTICLES
from parc.errors import StateSpaceTooLarge
from parc.plan.execution import ExecutionModel, Symmetry
from parc.plan.library import PlanLibrary
from parc.recognition import pruned
from parc.recognition.belief import GoalBelief
from parc.recognition.bounded import BoundedRecognizer
from parc.recognition.exact import ExactRecognizer, count_reduced, count_states
from parc.recognition.particle import ParticleFilterRecognizer
from parc.recognition.pruned import PrunedRecognizer, probe_streams, probe_work

__all__ = ["AUTO_MAX_STATES", "AutoRecognizer"]

#: Largest reachable state space for which ``auto`` picks the exact recognizer. Measured on 2 loaded cores
#: (docs/benchmarks.md, "Recognition (issue 11)", ``--study auto-bound``): the exact recognizer's steps cost
#: no more than the default filter's at N = 1000 up to 66k states (and far less below 20k), and it is
#: exact; what grows is its one-off set-up (2.6 s at 18.7k states, 15 s at 66k on the loaded machine). The
#: bound keeps that set-up to seconds and covers every shipped library (the largest, icaps-100 with the paper's
#: noise, has 50,716 states).
AUTO_MAX_STATES = 60_000
#: The bounded recognizer's threshold above that bound (normalised mass below which a state is dropped),
#: measured with ``benchmarks/bench_scale.py`` (docs/benchmarks.md, "Recognition at scale (issue 21)"), where the
#: grammar's lower bound on the states (:func:`~parc.recognition.state_bound.state_lower_bound`) is over
#: :data:`AUTO_FITS_BELOW`: the states a stream meets at a smaller threshold outgrow the tables (1e-7 at
#: 1,224,050 states: discarded .058 but more than 10^6 states held, and rebuilt).
AUTO_THRESHOLD = 1e-6
#: The threshold where that lower bound is at most :data:`AUTO_FITS_BELOW` (every state the stream meets fits in
#: the tables, so a smaller threshold costs only its step): at 234,384 states (lower bound 123,295) 1e-6 lost the
#: exact recognizer's final top-1 in one scenario of ten and reported up to .112 discarded; 5e-8 has exact's top-1,
#: TV .002 and reports at most .0115, at 27.9 against 12.3 ms CPU (round 4, docs/benchmarks.md); 1e-7 (round 6)
#: keeps exact's top-1 in 30 scenarios of 30 at TV .003 (reported discarded at most .022), 1.3–1.6× faster than
#: 5e-8 (11.3 against 18.2 ms CPU at load ≈ 1; docs/benchmarks.md, "Round 6").
AUTO_THRESHOLD_FITS = 1e-7
#: The grammar's lower bound up to which the bounded recognizer's tables hold every state a stream meets.
AUTO_FITS_BELOW = 150_000
#: The bounded recognizer's thresholds when it runs over canonical states (``large_symmetry``, ``"residual"`` by
#: default since round 7: interchangeable and done children reduced, :mod:`parc.plan.symmetry`), where the grammar's
#: lower bound is at most :data:`AUTO_FITS_BELOW` and above it. At 234,384 states (50,816 canonical; 30 scenarios,
#: docs/benchmarks.md "Round 7 (helper h29a)") 3e-7 has TV .0015 to exact, exact's final top-1 and reports at most
#: .014 discarded in 2.4 ms CPU (1e-6: TV .0039, .040, 1.8 ms; 1e-7: .0005, 3.4 ms); at 1,224,050 states 1e-6 takes
#: 3.8 ms and reports ≤ .148 (3e-7: 5.4 ms, .066), in 245 MB. Round 8 measured its TV to exact there (30 scenarios,
#: docs/benchmarks.md "Round 8 (helper h30a)"): .029 with a plain cut, .0078 with ``goal_mass`` (auto's default: each
#: goal's dropped mass given back to it), exact's final top-1, 1.05–1.2× the time; 2e-6 / 3e-6 with it: TV .011 / .014 in
#: 0.80× / 0.65× the plain cut's time, one scenario's top-1 of 30 off exact's.
AUTO_THRESHOLD_SYMMETRY_FITS = 3e-7
AUTO_THRESHOLD_SYMMETRY = 1e-6
#: Over canonical states past :data:`AUTO_FITS_BELOW` (the 10^6-state libraries), since round 12: the unbiased cut
#: (``roulette``: the states below the threshold kept by a systematic sample at its mass, the closure's floor
#: :data:`AUTO_CHAIN_FLOOR` × the threshold) at this threshold, in place of the plain cut at
#: :data:`AUTO_THRESHOLD_SYMMETRY`. At 1,224,050 states, 100 scenarios (docs/benchmarks.md, "Round 12"): half the
#: states held (5,730 against 11,539), 1.43× faster warm, mean TV of P(goal) to exact .0040 against .0072, .0107 against
#: .0255 at the last observation (largest .049 against .146), the final answer exact's in 96 against 92 scenarios; the
#: same on the held-out libraries of seeds 2 and 3 (1,733,940 and 812,251 states, 30 scenarios each).
AUTO_ROULETTE_THRESHOLD = 2e-5
AUTO_CHAIN_FLOOR = 0.1
#: With ``auto:roulette=true`` the pruned step (10^4–10^5 states) runs the unbiased cut too, at this factor times the
#: threshold the budget chose from the plain cut's estimates (1e-6 → 3.3e-6, 3e-6 → 1e-5), the closure's floor at the
#: threshold: 1.27× the plain step's time (same-run, exp2 and or4) for about half its mean TV and a third of its TV at
#: the last observation, the final answer exact's in every scenario (30 scenarios on exp2, or3, or4, seeds 0 and 2;
#: docs/benchmarks.md, "Round 12"). Not the default: at 27,064 states that time would take the default under 5× the
#: authors' C++ (Intel-equivalent), and the plain cut's error there is already small (mean TV ≤ .008).
AUTO_PRUNE_ROULETTE_FACTOR = 10 / 3
#: The per-observation time budget ``auto`` chooses against when none is given (``budget_ms``), in ms of CPU: below
#: the 1 ms of issue 21 by the margin a loaded machine needs (the estimate is within 5 % of the measured step at
#: 75,095 states, 15–35 % over at 27,064; at 1 ms the 27,064-state library took 3e-7 and ran at 0.99–1.2 ms under
#: load 3–5, at 0.8 ms it takes 1e-6: 0.56–0.86 ms, TV to exact .003; docs/benchmarks.md, "Round 5"). Round 6: the
#: pruned step over blocks of forward-equivalent states is ≈ 3× cheaper, and the budget is 0.35 ms, a fifth of the
#: authors' C++ (issue 21: the default ≥ 5× faster than it): 27,064 states take 1e-6 (TV .001), 75,095 take 3e-6
#: (TV .006), 0.32 / 0.61 ms CPU (median of 4 runs at load ≈ 1); at 0.8 ms they took 1e-8 / 3e-7 at 0.41–0.67 ms (docs/benchmarks.md,
#: "Round 6, merged"). Libraries of at most :data:`AUTO_EXACT_STATES` states are not concerned (exact, always).
AUTO_BUDGET_MS = 0.35
#: Largest reachable state space ``auto`` compiles eagerly where the pruned step can run (numba): up to it the
#: exact recognizer's tables are built (4–13 s and ≈ 500 MB at 75,095 states) and the step is exact or pruned
#: (:mod:`~parc.recognition.pruned`); above it (or without numba, above ``max_states``) the lazy bounded one.
AUTO_EAGER_MAX_STATES = 120_000
#: At most this many states, the exact recognizer is taken without estimating its step (≈ 0.8 ms of CPU per
#: observation at most there: the compiled step at 7,981–8,997 states, docs/benchmarks.md), whatever the
#: budget (a smaller one is then the switch to the filter's business, as before), and no compiled code is
#: loaded for an estimate. Every shipped library is below.
AUTO_EXACT_STATES = 10_000
#: The thresholds the pruned step may use, smallest first: ``auto`` takes the smallest whose estimated step fits
#: the budget, the largest where none does (TV to exact .008 mean at 3e-6 on the 27,064-state library).
AUTO_PRUNE_THRESHOLDS = (1e-8, 3e-8, 1e-7, 3e-7, 1e-6, 3e-6)
#: The estimate: a fixed cost per observation (the belief object, the calls) plus a cost per table entry or
#: state the step visits (:func:`~parc.recognition.pruned.probe_work`, counted, not timed: the choice does not
#: depend on the machine's load). Measured on the 2 cores of docs/benchmarks.md ("Round 4 (helper h26a)").
AUTO_STEP_FIXED_MS = 0.12
AUTO_STEP_NS_PER_ENTRY = 5.0
#: The probe: this many streams sampled from the model with this seed, of at most this many observations.
AUTO_PROBE = (3, 20261224, 16)


class AutoRecognizer:
    """Exact or particle filter, chosen by the size of the state space (see the module docstring).

    ``pf_options`` go to the particle filter (``proposal``, ``resampling``, ``stratified``, ...).
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        execution: ExecutionModel | None = None,
        max_states: int | None = None,
        n_particles: int = PARTICLES,
        budget_ms: float | None = None,
        patience: int = 2,
        seed: int | np.random.Generator | None = None,
        top_k: int = 3,
        explain_k: int = 3,
        sequential_goals: bool = False,
        threshold: float | None = None,
        max_support: int | None = None,
        large_symmetry: Symmetry = "residual",
        goal_mass: bool = True,
        roulette: bool | None = None,
        **pf_options: Any,
    ) -> None:
        if max_states is None:  # the default: eager to AUTO_EAGER_MAX_STATES where the pruned step can run
            max_states = AUTO_MAX_STATES
            eager = AUTO_EAGER_MAX_STATES if pruned.installed() else AUTO_MAX_STATES
        else:
            eager = max_states
        self.library = library
        self.execution = (
            execution if execution is not None else ExecutionModel(library, sequential_goals=sequential_goals)
        )
        self.max_states = max_states
        self.budget_ms = budget_ms
        self.patience = patience
        self._pf_kw: dict[str, Any] = {
            "n_particles": n_particles,
            "seed": seed,
            "top_k": top_k,
            "explain_k": explain_k,
            "execution": self.execution,
            "sequential_goals": sequential_goals,
            **pf_options,
        }
        self._exact: ExactRecognizer | None = None
        self._pf: ParticleFilterRecognizer | None = None
        self._roulette = roulette  # (None: auto's choice, the unbiased cut where it was measured)
        self._bounded: BoundedRecognizer | None = None
        self._pruned: PrunedRecognizer | None = None
        self.estimates: dict[str, float] = {}  # estimated ms per observation: "exact", and per threshold tried
        try:
            n = count_states(self.execution, eager)
        except StateSpaceTooLarge as err:
            reduced = None if err.recursive else self._count_reduced(eager, large_symmetry)
            if reduced is not None:  # over the bound, but its canonical states fit: the eager tables over them
                n = reduced
                level = self.execution.symmetry
                self._start_exact(n, max_states, top_k, explain_k, sequential_goals, budget_ms,
                                  f", symmetry reduced: {level}, more than {eager} states unreduced")  # fmt: skip
            elif err.recursive:
                self.initial_choice = "particle"
                self._initial_reason = f"particle filter (N = {n_particles}): {_short(str(err))}"
            else:
                self.initial_choice = "bounded"
                if roulette is None:  # auto's choice: the unbiased cut where it was measured (10^6 states, canonical)
                    roulette = threshold is None and _roulette(err.lower_bound, bool(large_symmetry))
                if threshold is None:
                    plain = _bounded_threshold(err.lower_bound, bool(large_symmetry))
                    threshold = AUTO_ROULETTE_THRESHOLD if roulette else plain
                floor = AUTO_CHAIN_FLOOR if roulette else 1.0
                self._bounded = BoundedRecognizer(
                    library,
                    execution=self.execution,
                    threshold=threshold,
                    max_support=max_support,
                    budget_ms=budget_ms,
                    top_k=top_k,
                    explain_k=explain_k,
                    sequential_goals=sequential_goals,
                    symmetry=large_symmetry,
                    goal_mass=goal_mass,
                    roulette=roulette,
                    chain_floor=floor,
                    **({"max_cached_states": pf_options["max_cached_states"]} if "max_cached_states" in pf_options else {}),
                )
                support = "" if max_support is None else f", at most {max_support} states"
                level = self._bounded.symmetry  # the execution model's own name of the level
                support += f", symmetry reduced: {level}" if level else ""
                if roulette:
                    support += f", unbiased cut: the lighter states kept by a systematic sample, chain floor {threshold * floor:g}"
                    support += ", chain mass dropped given back per goal" if goal_mass else ""
                else:
                    support += ", dropped mass given back per goal" if goal_mass else ""
                self._initial_reason = (
                    f"bounded exact recognizer (threshold {threshold:g}{support}"
                    f"{'' if budget_ms is None else f', budget {budget_ms:g} ms'}): more than {eager} "
                    f"reachable states (auto bound{_proof(err, eager)})"
                )
        else:
            self._start_exact(n, max_states, top_k, explain_k, sequential_goals, budget_ms, "")
        self.reset()

    def _count_reduced(self, eager: int, symmetry: Symmetry) -> int | None:
        """The canonical states of this library under ``symmetry`` where they fit ``eager`` (then the execution
        model becomes the reduced one, for every recognizer ``auto`` may run), else None."""
        found = count_reduced(self.execution, eager, symmetry)
        if found is None:
            return None
        reduced, n = found
        self.execution = reduced
        self._pf_kw["execution"] = reduced
        return n

    def _start_exact(self, n: int, max_states: int, top_k: int, explain_k: int, sequential_goals: bool,
                     budget_ms: float | None, note: str) -> None:  # fmt: skip
        """The exact recognizer's tables over the ``n`` reachable states, and its step (exact or pruned)."""
        self.initial_choice = "exact"
        self._initial_reason = f"exact recognizer: {n} reachable states <= auto bound {max_states}{note}"
        self._exact = ExactRecognizer(
            self.library,
            execution=self.execution,
            max_states=max(n, max_states),
            top_k=top_k,
            explain_k=explain_k,
            sequential_goals=sequential_goals,
            n_reachable=n,
        )
        budget = AUTO_BUDGET_MS if budget_ms is None else budget_ms
        if n > AUTO_EXACT_STATES and pruned.available():
            self._choose_step(n, budget, top_k, explain_k, max_states, note)
        elif n > max_states:
            self._initial_reason = (f"exact recognizer: {n} reachable states{note} (pruned step unavailable: "
                                    f"{pruned.why_not()})")  # fmt: skip

    def _choose_step(self, n: int, budget: float, top_k: int, explain_k: int, max_states: int, note: str = "") -> None:
        """Exact or pruned, from the estimated cost of a step (:data:`AUTO_STEP_NS_PER_ENTRY`) on a few sampled
        streams: the exact step where it fits ``budget``, else the pruned one with the smallest threshold of
        :data:`AUTO_PRUNE_THRESHOLDS` that fits (the largest where none does)."""
        assert self._exact is not None
        rec = PrunedRecognizer(self.library, execution=self.execution, base=self._exact, threshold=0.0,
                               top_k=top_k, explain_k=explain_k)  # fmt: skip
        streams = probe_streams(rec, *AUTO_PROBE)
        ths = (0.0, *AUTO_PRUNE_THRESHOLDS)
        work = probe_work(rec, streams, ths)
        work[0] *= len(rec.tables.block) / max(rec.tables.n, 1)  # the exact step runs over states, not blocks
        est = {th: AUTO_STEP_FIXED_MS + AUTO_STEP_NS_PER_ENTRY * w * 1e-6 for th, w in zip(ths, work, strict=True)}
        self.estimates = {"exact": est[0.0], **{f"{th:g}": est[th] for th in AUTO_PRUNE_THRESHOLDS}}
        if est[0.0] <= budget:
            if n > max_states:
                self._initial_reason = (f"exact recognizer: {n} reachable states{note}, its step estimated at "
                                        f"{est[0.0]:.2f} ms <= budget {budget:g} ms")  # fmt: skip
            return
        fits = [th for th in AUTO_PRUNE_THRESHOLDS if est[th] <= budget]
        th = fits[0] if fits else AUTO_PRUNE_THRESHOLDS[-1]
        unbiased = self._roulette is True  # (asked for: the unbiased cut at AUTO_PRUNE_ROULETTE_FACTOR × the choice)
        rec.threshold = th * AUTO_PRUNE_ROULETTE_FACTOR if unbiased else th
        rec.roulette = unbiased
        rec.reset()
        self._pruned = rec
        self.initial_choice = "pruned"
        cut = f"unbiased cut at {rec.threshold:.2g} for " if unbiased else ""
        self._initial_reason = (
            f"pruned exact step ({cut}threshold {th:g}, estimated {est[th]:.2f} ms "
            f"{'<=' if fits else '>'} budget {budget:g} ms; the exact step {est[0.0]:.2f} ms): {n} reachable states{note}"
        )

    @property
    def choice(self) -> str:
        """``"exact"``, ``"bounded"`` or ``"particle"``: the recognizer in use now."""
        return self._choice

    @property
    def reason(self) -> str:
        """Why: one sentence (printed once by the CLI)."""
        return self._reason

    @property
    def recognizer(self) -> ExactRecognizer | ParticleFilterRecognizer | BoundedRecognizer | PrunedRecognizer:
        """The recognizer in use now."""
        rec: ExactRecognizer | ParticleFilterRecognizer | BoundedRecognizer | PrunedRecognizer | None
        rec = {"exact": self._exact, "bounded": self._bounded, "pruned": self._pruned}.get(self._choice, self._pf)
        assert rec is not None
        return rec

    def reset(self) -> None:
        self._choice = self.initial_choice
        self._reason = self._initial_reason
        self._slow = 0
        if self._choice == "exact":
            assert self._exact is not None
            self._exact.reset()
        elif self._choice == "bounded":
            assert self._bounded is not None
            self._bounded.reset()
        elif self._choice == "pruned":
            assert self._pruned is not None
            self._pruned.reset()
        else:
            self._pf = self._pf or ParticleFilterRecognizer(self.library, budget_ms=self.budget_ms, **self._pf_kw)
            self._pf.reset()
        self._belief = self._tag(self.recognizer.belief)

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        if self._choice == "bounded":
            assert self._bounded is not None
            self._belief = self._tag(self._bounded.observe(symbol, time_ns=time_ns))
            return self._belief
        if self._choice == "pruned":
            assert self._pruned is not None
            self._belief = self._tag(self._pruned.observe(symbol, time_ns=time_ns))
            return self._belief
        if self._choice == "particle":
            assert self._pf is not None
            self._belief = self._tag(self._pf.observe(symbol, time_ns=time_ns))
            return self._belief
        assert self._exact is not None
        tags = {"auto": "exact", "auto_reason": self._reason, "auto_bound": 0.0}
        if self.budget_ms is None:  # the tags added by the step itself: no copy of the belief
            self._belief = self._exact.observe(symbol, time_ns=time_ns, extra_info=tags)
            return self._belief
        t0 = time.perf_counter()
        b = self._exact.observe(symbol, time_ns=time_ns, extra_info=tags)
        ms = (time.perf_counter() - t0) * 1000.0
        if ms > self.budget_ms:
            self._slow += 1
            if self._slow >= self.patience:
                self._switch(b, ms)
                return self._belief
        else:
            self._slow = 0
        self._belief = b
        return self._belief

    def observe_many(self, symbols: list[str] | tuple[str, ...]) -> list[GoalBelief]:
        """:meth:`observe` of each symbol in turn (the same beliefs); the exact recognizer's compiled block step
        where it runs and no budget is set (a budget times each step)."""
        out = self.observe_block(symbols)
        return out if isinstance(out, list) else list(out)

    def observe_block(self, symbols: list[str] | tuple[str, ...]) -> Sequence[GoalBelief]:
        """:meth:`observe_many`, as the exact recognizer's :meth:`~parc.recognition.exact.ExactRecognizer.observe_block`
        where it runs (a :class:`~parc.recognition.belief.BeliefBlock`: the beliefs built when read), else a list."""
        if self._choice == "exact" and self.budget_ms is None and self._exact is not None:
            tags = {"auto": "exact", "auto_reason": self._reason, "auto_bound": 0.0}
            out = self._exact.observe_block(symbols, extra_info=tags)
            if len(out):
                self._belief = out[-1]
            return out
        return [self.observe(s) for s in symbols]

    def _switch(self, b: GoalBelief, ms: float) -> None:
        assert self._exact is not None
        kw = {**self._pf_kw, "proposal": "adapted"}
        self._pf = ParticleFilterRecognizer(self.library, budget_ms=self.budget_ms, **kw)
        self._pf.start_from(self._exact.state_distribution(), n_observations=b.n_observations)
        self._choice = "particle"
        self._reason = (
            f"switched to the particle filter after observation {b.n_observations}: exact steps took "
            f"{ms:.1f} ms > budget {self.budget_ms:g} ms {self.patience} times in a row"
        )
        # this observation's belief is the exact one (so tagged); the filter continues from it
        info = {**b.info, "auto": "exact", "auto_reason": self._reason, "auto_bound": 0.0}
        self._belief = dataclasses.replace(b, info=info)

    def _tag(self, b: GoalBelief) -> GoalBelief:
        bound = {"exact": 0.0, "bounded": b.info.get("error_bound"), "pruned": b.info.get("error_bound")}.get(self._choice)
        return b.with_info({**b.info, "auto": self._choice, "auto_reason": self._reason, "auto_bound": bound})


def _short(text: str) -> str:
    """The gist of a StateSpaceTooLarge message (without the advice meant for direct callers)."""
    head = text.split(": use ParticleFilterRecognizer")[0]
    return head.replace("the exact recognizer", "exact recognition")


def _proof(err: StateSpaceTooLarge, max_states: int) -> str:
    """How the bound was found to be exceeded: the grammar's lower bound (no enumeration), or nothing."""
    lower = err.lower_bound
    return f"; at least {lower} counted from the grammar" if lower is not None and lower > max_states else ""


def _roulette(lower: int | None, symmetry: bool) -> bool:
    """Whether ``auto``'s bounded recognizer takes the unbiased cut (:data:`AUTO_ROULETTE_THRESHOLD`): over canonical
    states where the grammar's lower bound is past :data:`AUTO_FITS_BELOW` (or unknown), where it was measured; the
    other cases keep their plain thresholds (not measured with it)."""
    return symmetry and not (lower is not None and lower <= AUTO_FITS_BELOW)


def _bounded_threshold(lower: int | None, symmetry: bool = False) -> float:
    """The bounded recognizer's threshold for ``auto`` (:data:`AUTO_THRESHOLD_FITS` or :data:`AUTO_THRESHOLD`), from
    the grammar's lower bound on the states that :func:`~parc.recognition.exact.count_states` computed."""
    if lower is not None and lower <= AUTO_FITS_BELOW:
        return AUTO_THRESHOLD_SYMMETRY_FITS if symmetry else AUTO_THRESHOLD_FITS
    return AUTO_THRESHOLD_SYMMETRY if symmetry else AUTO_THRESHOLD
