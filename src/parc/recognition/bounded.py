"""Exact recognition without enumerating the state space: lazy, and bounded-approximate beyond a budget.

:class:`~parc.recognition.exact.ExactRecognizer` explores and compiles every reachable execution state
before the first observation (16 s and 1 GB at 234k states, minutes at 10^6), then moves dense vectors
over all of them. :class:`BoundedRecognizer` runs the same Bayes step over the states the stream
reaches only: the belief is a sparse set of (state, mass), each state's next steps are compiled the
first time it carries mass (:class:`~parc.recognition.step_tables.StepTables`: one row per next true action,
the noise expanded when a row is read, with the event tables' own floats), so the cost of a step follows the
posterior's support, not the library's size.

Per observation ``o`` (as the exact recognizer)::

    c(x)  = Σ_k S^k b(x)                      (missing actions folded in; same layers, same tolerance)
    b'(x') ∝ Σ_x c(x) · P(emit o, go to x' | x)

With ``threshold = 0`` (``exact:lazy=true``) nothing is dropped: the belief is the exact recognizer's to
rounding (tested to 1e-12), on libraries of any size and without counting them first (recursive ones
included, where the support stays finite along a stream).

Bounded (``threshold > 0``, and/or ``max_support``)
    After each step the states of normalised mass below ``threshold`` are dropped (and, with
    ``max_support``, all but the ``max_support`` heaviest), the rest renormalised. The belief reports
    ``info["discarded_mass"]`` (mass dropped at this step), ``info["discarded_total"]`` (the share of the
    mass dropped over the whole stream, ``1 - Π (1 - dropped share)``, chain states dropped in the closure
    included: an *estimate* of the error, exact if the states dropped would have explained the later
    observations exactly as well as those kept — not a bound) and ``info["error_bound"]``, an **upper bound
    on the total-variation distance between this belief over execution states and the exact one** (hence
    also on P(goal)'s): with ``μ̃`` the unnormalised mass kept and ``δ ≥ 0`` the exact mass it lacks
    (every dropped state's mass, carried forward by the model), ``TV ≤ |δ| / (|μ̃| + |δ|)``. ``|δ|`` is
    bounded by the *ghost* ``G``: each step multiplies it by ``M[o]`` = the largest probability any
    state can give to ``o`` (:meth:`StepTables.emission_bound`, from the noise model alone) and adds
    the mass dropped at that step, so ``G ≥ |δ|`` always and ``error_bound = G / (|μ̃| + G)`` never
    under-reports (tested against the exact recognizer on small libraries). It is pessimistic: the
    dropped states would have to explain every later observation as well as the best state could.

    ``mass_cut=ε`` (a relative cut, round 6) drops instead, after each step, the lightest states holding at most
    ``ε`` of the mass (:mod:`parc.recognition.mass_cut`; with a ``threshold`` too, the larger floor of the two),
    reported as ``info["cut"]``; the ledger is the same. Measured at 234k states it gives the absolute
    threshold's time / accuracy trade-off, not a better one (docs/benchmarks.md).

    ``goal_mass=True`` (``auto``'s choice since round 8) gives each goal's dropped mass back to that goal's kept
    states (their masses scaled by ``(kept + dropped) / kept`` per goal; a goal with no state kept loses its mass),
    so that a cut does not move the goal posterior: only the dropped states' own futures are lost. At 1,224,050
    states (threshold 1e-6 over canonical states, 30 scenarios) the mean TV of P(goal) to exact falls from .029 to
    .0078, for 4.5 % more states held (docs/benchmarks.md, "Round 8 (helper h30a)"). ``discarded_mass`` and
    ``discarded_total`` still report the mass dropped; ``error_bound`` adds a second ghost for the mass given back
    (:class:`~parc.recognition.drop_ledger.DropLedger`: ``G / (1 + G) + G⁺``), so it still never under-reports
    (tested against exact).

    ``roulette=True`` (``auto``'s choice at 10^6 states since round 12) makes the cut unbiased: after each emission
    the states below ``threshold`` are not all dropped, a systematic sample of them is kept at mass ``threshold``
    (walked in the belief's order, the running sum ``u + Σ w / threshold`` keeps the state at which it passes an
    integer, ``u`` uniform in [0, 1) from a :class:`numpy.random.Generator` of fixed seed :data:`~parc.recognition.drop_ledger.ROULETTE_SEED`,
    seeded again by :meth:`reset`): each light state survives with probability ``w / threshold``, so its expected
    mass is its mass and the belief's expectation is the exact step's (Fearnhead and Clifford's optimal resampling
    with a fixed threshold; the "Russian roulette" of particle transport). A dropped state's future is then
    carried by the light states that survive, where a plain cut loses it (``goal_mass`` only moves it to the goal's
    other states); nothing is given back at the emission. The output is a function of the stream alone, as
    exact's (no seed to give; the same beliefs after :meth:`reset`). ``chain_floor`` (a share of the threshold,
    default 1) is the closure's floor: the chain states lighter than ``chain_floor × threshold`` are dropped
    (with ``goal_mass``, given back). At 1,224,050 states, 100 scenarios (docs/benchmarks.md, "Round 12"):
    ``threshold=2e-5, roulette, chain_floor=0.1`` holds half the states of the plain cut at 1e-6 (5,730 against
    11,539 a step) with a lower error on every count: mean TV of P(goal) to exact .0040 against .0072, at the last
    observation .0107 against .0255 (largest .049 against .146), the final answer exact's in 96 against 92 of 100.
    ``discarded_mass`` reports the light states not kept; ``error_bound`` counts the survivors' added mass as mass
    held in excess (the ledger's second ghost), so it still never under-reports (tested against exact).

    ``budget_ms`` lets the recognizer choose the threshold from a time budget: a step slower than the
    budget multiplies the threshold by 4 (from ``1e-8`` when it was 0), one faster than a quarter of it
    halves it again (never below the ``threshold`` given). Timing makes such runs non-reproducible;
    without a budget the recognizer is deterministic.

Symmetry reduction (``symmetry=True`` / ``"twins"`` or ``"residual"``, ``exact:lazy=true:symmetry=…``; ``auto`` runs ``"residual"``)
    Two children of a rule are *twins* when they have the same symbol and swapping them is an automorphism of
    the rule's order (:func:`~parc.plan.symmetry.twin_classes`); a method with several identical steps in any
    order then reaches one state per choice of which ones were done (``▸S4[✓a2 ·a2 ·a2]``,
    ``▸S4[·a2 ✓a2 ·a2]``), and the next-step law, the noise and the goal do not tell them apart. With
    ``symmetry`` the execution model (:meth:`~parc.plan.execution.ExecutionModel.with_symmetry`) writes every
    new node with each twin class's children sorted, so the recognizer runs the same forward filter over one
    canonical state per class (the chain is lumpable: every class member moves into each class with the same
    mass): the goal posteriors, ``p_finished`` and the next actions are the unreduced filter's to rounding
    (threshold 0; tested to 1e-12), from 2.6–3× fewer states on the generated libraries (234,384 → 89,026,
    1,224,050 → 419,832); with a threshold, a canonical state carries its class's summed mass, so fewer states
    are dropped for the same threshold. ``error_bound`` and ``discarded_total`` are the same quantities over the
    classes (the ledger is unchanged; tested against the exact recognizer). Explanations and
    :meth:`state_distribution` show one representative per class (its twins' children in sorted order) with the
    class's mass. ``"residual"`` also leaves a started node's done children out (the rule replaced by the residual
    rule of the children left, :class:`~parc.plan.symmetry.Reduction`): 234,384 → 50,816 and 1,224,050 → 298,414
    states; its representative shows what is left of the plan only.

Memory: ``max_cached_states`` bounds the interned states of the tables (default 1,250,000: ~240 bytes a
state with its rows, three in four of them *held* states numbered without a Python object,
:class:`~parc.recognition.state_index.HeldIndex`); past it they are rebuilt keeping the states
still in use and the most recently used ones (:meth:`StepTables.compact`), between observations.

Same input, same output, whatever the tables held before: a rebuild renumbers the states, and a sum
taken in id order would then run in another order (other last bits, and a state on the threshold's edge
kept in one run, dropped in the other). The belief is therefore kept in an order that is a function of the
stream alone: the initial states by goal, then every result in the order its states are first met when the
rows of the states before it are read in order (each state's rows in an order of its own;
:meth:`StepTables.aggregate`), and every sum runs over it: two runs give bit-identical posteriors whatever
the cache bound, the rebuilds or the scenarios run before (tested). (Until issue 21's fourth round this order
was a sort by a hash of each state, re-sorted at every layer: the same guarantee, at the cost of the sorts.)
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from parc.plan.execution import ExecState, ExecutionModel, Symmetry
from parc.plan.library import PlanLibrary
from parc.recognition.belief import GoalBelief
from parc.recognition.compiled import (
    FLAG_UNEXPLAINED,
    FloatArray,
    IntArray,
    make_belief,
    resolve_execution,
    unknown_symbol_belief,
)
from parc.recognition.drop_ledger import ROULETTE_SEED, DropLedger
from parc.recognition.step_tables import StepTables

__all__ = ["BoundedRecognizer"]

#: the bound on the interned states of the step tables: ~240 bytes each on average (a plain state's plan tree and
#: index entry, ~600 bytes; a held state's table slot and per-state arrays, ~100; the rows of the compiled ones), so
#: ~300 MB at the bound, ~460 MB with numba and the library; every state of the 1,224,050 of and4 fits
#: (docs/benchmarks.md, "Recognition at scale", round 5 (helper h27c); 800,000 in round 4, ~380 bytes a state)
DEFAULT_CACHED_STATES = 1_250_000
#: the threshold a time budget starts from when the recognizer was built exact (threshold 0)
BUDGET_START_THRESHOLD = 1e-8
#: the largest threshold a time budget may choose
BUDGET_MAX_THRESHOLD = 1e-2


class BoundedRecognizer:
    """Lazy exact forward filtering over the states the stream reaches; bounded beyond a threshold.

    Parameters
        ``threshold``: normalised mass below which a state is dropped after a step (0: exact);
        ``max_support``: keep at most that many states (the heaviest); ``symmetry``: run over one canonical
        state per class of states equal up to interchangeable steps (see the module docstring); ``goal_mass``: give
        each goal's dropped mass back to its kept states (see the module docstring); ``mass_cut``: drop the lightest states
        holding at most that share of the mass after each step (a relative cut); ``roulette``: the states below
        the threshold kept by a systematic sample at the threshold's mass instead of all dropped (an unbiased cut);
        ``chain_floor``: the closure's floor as a share of the threshold (see the module docstring for both);
        ``budget_ms``: adapt the threshold
        to a time budget per observation (see the module docstring); ``max_cached_states``: bound on the
        compiled tables; ``tol``: as :class:`~parc.recognition.exact.ExactRecognizer`'s. ``top_k``,
        ``explain_k``, ``sequential_goals``, ``execution``: as every recognizer's.
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        execution: ExecutionModel | None = None,
        threshold: float = 0.0,
        max_support: int | None = None,
        mass_cut: float | None = None,
        budget_ms: float | None = None,
        max_cached_states: int = DEFAULT_CACHED_STATES,
        top_k: int = 3,
        explain_k: int = 3,
        sequential_goals: bool = False,
        tol: float = 1e-10,
        symmetry: Symmetry = False,
        goal_mass: bool = False,
        roulette: bool = False,
        chain_floor: float = 1.0,
    ) -> None:
        if not 0.0 <= threshold < 1.0:
            msg = f"threshold: expected a mass in [0, 1), found {threshold}"
            raise ValueError(msg)
        if max_support is not None and max_support < 1:
            msg = f"max_support: expected a positive number of states, found {max_support}"
            raise ValueError(msg)
        if mass_cut is not None and not 0.0 < mass_cut < 1.0:
            msg = f"mass_cut: expected a share of the mass in (0, 1), found {mass_cut}"
            raise ValueError(msg)
        if not 0.0 < chain_floor <= 1.0:
            msg = f"chain_floor: expected a share of the threshold in (0, 1], found {chain_floor}"
            raise ValueError(msg)
        if budget_ms is not None and not budget_ms > 0:
            msg = f"budget_ms: expected a positive time budget in milliseconds, found {budget_ms}"
            raise ValueError(msg)
        self.library = library
        self.execution = resolve_execution(library, execution, sequential_goals, "BoundedRecognizer")
        if symmetry:  # interchangeable steps reduced: one canonical state per symmetry class (module docstring)
            self.execution = self.execution.with_symmetry(symmetry)
        self.symmetry = self.execution.symmetry
        self.base_threshold = threshold
        self.threshold = threshold
        self.max_support = max_support
        self.mass_cut = mass_cut
        self.cut = threshold  # the floor of the last step's cut: the threshold, or the relative cut's floor above it
        self.budget_ms = budget_ms
        self.goal_mass = goal_mass
        self.roulette = roulette
        self.chain_floor = chain_floor
        self.top_k = top_k
        self.explain_k = explain_k
        self.tol = tol
        self._cm = StepTables(self.execution, max_states=max_cached_states)
        self._bound = self._cm.emission_bound()
        self._ledger = DropLedger()
        self._unknown: set[str] = set()
        self.reset()

    @property
    def exact(self) -> bool:
        """Whether the recognizer never drops mass (threshold 0, no support bound, no budget)."""
        return (
            self.base_threshold == 0 and self.max_support is None and self.budget_ms is None and self.mass_cut is None
        )

    def reset(self) -> None:
        cm = self._cm
        ids, p = cm.initial()
        self._ids, self._w = cm.aggregate(ids, np.asarray(p, dtype=np.float64) / float(np.sum(p)))
        self._ledger.reset()
        self.cut = self.threshold
        self._rng = np.random.default_rng(ROULETTE_SEED)
        self._n = 0
        self.log_evidence = 0.0  # log of the evidence of the mass kept (exact when nothing was dropped)
        self._close()
        self._belief = self._make(None, frozenset())

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    @property
    def error_bound(self) -> float:
        """Upper bound on the total-variation distance of the current belief to the exact one."""
        return self._ledger.error_bound

    @property
    def stats(self) -> dict[str, Any]:
        return {"n_support": len(self._ids), "threshold": self.threshold, **self._cm.stats}

    def state_distribution(self) -> list[tuple[ExecState, float]]:
        """The current belief over execution states, most probable first."""
        order = np.lexsort((self._cm.canonical_keys(self._ids), -self._w))
        return [(self._cm.state_of(int(self._ids[j])), float(self._w[j])) for j in order.tolist()]

    def observe(self, symbol: str, *, time_ns: int | None = None) -> GoalBelief:
        t0 = time.perf_counter()
        cm = self._cm
        self._n += 1
        cm.tick()
        o = cm.symbol_id(symbol)
        if o is None:
            self._belief = unknown_symbol_belief(
                self._belief, symbol, self._unknown, self.library.name, self._n, time_ns
            )
            return self._belief
        # (in the order of first appearance: the sums below do not depend on the state ids)
        # the plain threshold is cut in the emission's own pass (the same floats as w / z, then split)
        cut = self.threshold if self.max_support is None and self.mass_cut is None else 0.0
        u = float(self._rng.random()) if self.roulette and cut > 0 else None  # (roulette: the sample's offset)
        # the emission's mass per goal (goal_mass; with roulette nothing is given back: the cut is unbiased)
        gd = np.zeros(cm.n_goals) if self.goal_mass and cut > 0 and u is None else None
        nxt, w, dw, z = cm.emit_split(*self._occ, o, cut, gd, u)
        if not z > 0 or not math.isfinite(z):
            self._ledger.unexplained(self._ghost_pending)
            self._belief = self._make(time_ns, frozenset({FLAG_UNEXPLAINED}))
            return self._belief
        self.log_evidence += math.log(z)
        if cut > 0 and len(nxt):
            self.cut = cut
            d = min(float(dw.sum()), 1.0 - 1e-300) if len(dw) else 0.0
            if gd is not None:
                gd = gd / z  # (normalised: what each goal held before the cut; _give_back takes the kept part off)
            totals = True
        else:  # (no plain threshold, or it dropped every state: the whole emission, then _prune)
            if cut > 0:
                nxt, w, dw, z = cm.emit_split(*self._occ, o, 0.0)
            nxt, w, d, gd = self._prune(nxt, w)
            totals = False
        added = 0.0
        if u is not None and totals:  # roulette: the survivors raised to the cut hold mass the exact belief lacks
            added = max(float(w.sum()) - (1.0 - d), 0.0)
        if d > 0 and gd is not None:  # each goal's dropped mass given back to its kept states (goal_mass)
            w, added = self._give_back(nxt, w, gd, total=totals)
        self._ledger.step(z, d, self._ghost_pending, float(self._bound[o]), added, self._pending_back)
        if d > 0 or added > 0:
            self.log_evidence += math.log1p(-(d - added))
            w = w / w.sum()
        if cm.over_capacity():
            nxt = cm.compact(nxt)
        self._ids, self._w = nxt, w
        self._close()
        self._belief = self._make(time_ns, frozenset())
        if self.budget_ms is not None:
            self._adapt((time.perf_counter() - t0) * 1000.0)
        return self._belief

    # -- internals ------------------------------------------------------------------------------
    def _close(self) -> None:
        """The occupancy of the belief (missing chains folded in); with a threshold, the chain states
        lighter than it are dropped too, their mass added to the ghost (it can emit at most ``max M``); with
        ``goal_mass``, given back to their goal's states of the occupancy (the ledger's second ghost)."""
        mass: list[FloatArray] = []
        gd = np.zeros(self._cm.n_goals) if self.goal_mass and self.cut > 0 else None
        occ_i, occ_w, v = self._cm.closure(self._ids, self._w, self.tol, self.cut * self.chain_floor, mass, gd)
        self._pending_back = 0.0  # (goal_mass) the chain mass dropped and given back to the goal's occupancy
        if v > 0 and gd is not None:
            occ_w, self._pending_back = self._give_back(occ_i, occ_w, gd)
        self._occ: tuple[IntArray, FloatArray] = (occ_i, occ_w)
        self._ghost_pending = v
        m = mass[0]
        for x in mass[1:]:
            m = m + x
        self._mass = m  # the occupancy's mass by action, summed layer by layer (for the prediction)

    def _give_back(self, ids: IntArray, w: FloatArray, gd: FloatArray, total: bool = False) -> tuple[FloatArray, float]:
        """``goal_mass``: the kept masses ``w`` of each goal scaled so that the goal holds what it held before the
        drop (``gd``: the mass dropped per goal, or with ``total`` what each goal held before the drop; a goal with
        no state kept loses its mass), and the share given back."""
        w, back = self._cm.give_back(ids, w, gd, total)
        return w, min(float(back.sum()), 1.0 - 1e-300)

    def _prune(self, ids: IntArray, w: FloatArray) -> tuple[IntArray, FloatArray, float, FloatArray | None]:
        """Drop the states below the threshold (and beyond ``max_support``); returns the mass dropped, and with
        ``goal_mass`` that mass per goal (else None)."""
        self.cut = self.threshold
        if self.mass_cut is not None:
            self.cut = max(self.cut, self._cm.mass_floor(w, self.mass_cut))
        if self.max_support is None and self.cut > 0:
            gd = np.zeros(self._cm.n_goals) if self.goal_mass else None
            ki, kw, dw = self._cm.split(ids, w, self.cut) if gd is None else self._cm.split_goals(ids, w, self.cut, gd)
            if len(dw) == 0:
                return ids, w, 0.0, None
            if len(ki):  # (else: keep the heaviest, below)
                return ki, kw, min(float(dw.sum()), 1.0 - 1e-300), gd
        keep = w >= self.cut if self.cut > 0 else None
        if self.max_support is not None and len(w) > self.max_support:
            k = self.max_support
            top = np.zeros(len(w), dtype=bool)
            top[np.argpartition(-w, k - 1)[:k]] = True
            keep = top if keep is None else keep & top
        if keep is None or keep.all():
            return ids, w, 0.0, None
        if not keep.any():  # never drop everything: keep the heaviest state
            keep[int(np.argmax(w))] = True
        d = float(w[~keep].sum())
        gd = None
        if self.goal_mass:
            gd = np.bincount(self._cm.goal[ids[~keep]], weights=w[~keep], minlength=self._cm.n_goals).astype(np.float64)
        return ids[keep], w[keep], min(d, 1.0 - 1e-300), gd

    def _adapt(self, ms: float) -> None:
        assert self.budget_ms is not None
        if ms > self.budget_ms:
            self.threshold = min(BUDGET_MAX_THRESHOLD, max(self.threshold * 4.0, BUDGET_START_THRESHOLD))
        elif ms < self.budget_ms / 4 and self.threshold > self.base_threshold:
            t = self.threshold / 2.0
            self.threshold = self.base_threshold if t < max(self.base_threshold, BUDGET_START_THRESHOLD) else t

    def _prediction(self) -> tuple[FloatArray, FloatArray, float]:
        """Next symbols and actions from the occupancy's mass by action, which the closure took layer by layer
        while it read their rows (round 6; before, one more pass over the occupancy's rows, from its states
        heavier than a hundredth of the cut: with a cut, every state of the occupancy is at least the cut, so
        those are the same states, summed in another order)."""
        return self._cm.predict_from(self._mass)

    def _make(self, time_ns: int | None, flags: frozenset[str]) -> GoalBelief:
        cm = self._cm
        return make_belief(
            cm,
            self._ids,
            self._w,
            self._prediction(),
            sums=cm.belief_sums(self._ids, self._w, self.explain_k),
            n_observations=self._n,
            time_ns=time_ns,
            flags=flags,
            info={
                "recognizer": "exact" if self.exact else "bounded",
                "n_states": len(self._ids),
                "n_enumerated": len(self._occ[0]),
                "log_evidence": self.log_evidence,
                "threshold": self.threshold,
                **({"cut": self.cut} if self.mass_cut is not None else {}),
                **self._ledger.info(),
            },
            top_k=self.top_k,
            explain_k=self.explain_k,
        )
