"""The exact Bayesian goal recognizer: forward filtering over the distinct plan-execution states.

Under the library's generative model (execution model, decision model, noise model — the one
:class:`~parc.plan.execution.ExecutionModel` defines and the sampler and the particle filter follow),
the belief after ``o_1..o_t`` is a distribution over the states ``x_t`` reached right after emitting
``o_t``. One observation is one exact Bayes step::

    c_{t-1}(x) = Σ_k S^k b_{t-1}(x)               (silent moves folded: missing actions, goal hand-over)
    b_t(x')    ∝ Σ_x c_{t-1}(x) · P(emit o_t, go to x' | x)

``P(goal | o_1..o_t)`` sums ``b_t`` per goal; the next observed symbols and the true actions behind them
come from ``c_t``. Identical states are merged (they are interned), every table is memoised.

State-space bound
    Before the first observation the recognizer explores every reachable state (goal, partial plan
    tree, pending action) with :meth:`ExecutionModel.next_steps`, stopping as soon as more than
    ``max_states`` are found, and then raises :class:`~parc.errors.StateSpaceTooLarge`. Libraries with
    a recursion reachable from a goal (an unbounded state space) are refused at once, naming the cycle;
    large ones in the time the exploration of ``max_states`` states takes (a few seconds per 100,000 states). After that, filtering can never meet a new state, so
    memory is bounded by the tables of at most ``max_states`` states, however long the stream.

Over the bound, canonical states
    Where a finite state space exceeds ``max_states`` and the execution model given does not reduce symmetry, the
    states are counted again over canonical states (``large_symmetry``, default ``"residual"``: one state per class
    of states equal up to interchangeable and done children, :mod:`parc.plan.symmetry`); where those fit, the
    recognizer runs over them — the same goal posteriors and predictions to rounding (tested to 1e-12), from
    fewer states (234,384 → 50,816 on the 234k-state library of docs/benchmarks.md) — and :attr:`ExactRecognizer.reason`
    says so. Libraries within the bound are unchanged, bit for bit. ``large_symmetry=False`` refuses instead.

>>> from parc.plan.library import PlanLibrary, Rule
>>> lib = PlanLibrary(("a", "b", "c"), ("X", "Y"), ("X", "Y"),
...                   (Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("a", "c"), ((0, 1),))))
>>> rec = ExactRecognizer(lib)
>>> rec.observe("a").as_dict()
{'X': 0.5, 'Y': 0.5}
>>> rec.observe("c").top_goal
'Y'

Size: one recognizer with its two paths — numpy's step and the compiled one (live, block and column outputs) —
which must give the same beliefs bit for bit and so share one class (about 510 lines).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from parc.errors import StateSpaceTooLarge
from parc.plan.execution import DONE, ExecState, ExecutionModel, Symmetry
from parc.plan.library import PlanLibrary
from parc.recognition import exact_kernel
from parc.recognition.belief import FLAG_FINISHED, FLAG_TRUNCATED, BeliefBlock, GoalBelief, PlanHypothesis
from parc.recognition.belief import fast_belief as _fast_belief
from parc.recognition.belief import fast_hypothesis as _fast_hypothesis
from parc.recognition.compiled import (
    FLAG_UNEXPLAINED,
    CompiledModel,
    make_belief,
    resolve_execution,
    unknown_symbol_belief,
)
from parc.recognition.exact_kernel import ExactTables, KernelCall
from parc.recognition.gc_pause import gc_paused
from parc.recognition.state_bound import state_lower_bound

__all__ = ["ExactRecognizer", "count_reduced", "count_states"]

_UNEXPLAINED = frozenset({FLAG_UNEXPLAINED})
_FINISHED = frozenset({FLAG_FINISHED})
_TRUNCATED = frozenset({FLAG_TRUNCATED})


def _pairs(terms: tuple[str, ...], idx: list[int], val: list[float]) -> tuple[tuple[str, float], ...]:
    """The kernel's top (index, value) row as (name, value) pairs (-1: fewer than k positive masses). (Three pairs,
    the default ``top_k``, unpacked: a fifth of the cost of ``zip``.)"""
    if len(idx) == 3 and idx[2] >= 0:
        i, j, k = idx
        x, y, z = val
        return ((terms[i], x), (terms[j], y), (terms[k], z))
    return tuple([(terms[i], v) for i, v in zip(idx, val, strict=True) if i >= 0])


def exact_numba_module() -> Any:
    """The compiled step's module (only called where :func:`parc.recognition.exact_kernel.enabled`)."""
    return exact_kernel.kernel()

_add_reduce = np.add.reduce  # ndarray.sum of a 1-D array without its Python wrapper (the same sum)


def count_states(execution: ExecutionModel, max_states: int) -> int:
    """Number of reachable execution states; :class:`StateSpaceTooLarge` as soon as it exceeds ``max_states``.

    A state is (goal, partial plan tree, pending action): every tree reachable by the execution model,
    plus, for each action with an extraneous rate, the tree right after it with the action pending. A library
    whose grammar alone proves more than ``max_states`` states
    (:func:`~parc.recognition.state_bound.state_lower_bound`, milliseconds) is refused without enumerating any.
    """
    lib = execution.library
    name = f" {lib.name!r}" if lib.name else ""
    cycle = _reachable_cycle(lib)
    if cycle:
        msg = (
            f"plan library{name}: the exact recognizer needs a finite state space, but {' -> '.join(cycle)} is a "
            f"recursion reachable from a goal, so the execution states are unbounded (bound max_states={max_states}): "
            "use ParticleFilterRecognizer"
        )
        raise StateSpaceTooLarge(msg, recursive=True)
    # a library far over the bound is refused from its grammar, without enumerating the bound's states first
    lower = state_lower_bound(execution)
    if lower is not None and lower > max_states:
        msg = (
            f"plan library{name}: the exact recognizer needs more than {max_states} reachable execution states "
            f"(at least {lower}, counted from the grammar) before filtering (bound max_states={max_states}): "
            "use ParticleFilterRecognizer, or raise max_states"
        )
        raise StateSpaceTooLarge(msg, lower_bound=lower)
    with gc_paused():  # millions of tuples, no cycle: the collector's traversals were ~40 % of the time
        try:
            return _enumerate(execution, max_states, name)
        except StateSpaceTooLarge as err:
            err.lower_bound = lower
            raise


def count_reduced(execution: ExecutionModel, max_states: int, symmetry: Symmetry) -> tuple[ExecutionModel, int] | None:
    """``execution`` over canonical states under ``symmetry`` and their count, where they fit ``max_states`` (the
    exact recognizer's and ``auto``'s way past their bound); None where ``symmetry`` is off, ``execution`` already
    reduces symmetry, or the canonical states do not fit either."""
    if not symmetry or execution.symmetry:
        return None
    reduced = execution.with_symmetry(symmetry)
    try:
        return reduced, count_states(reduced, max_states)
    except StateSpaceTooLarge:
        return None


def _enumerate(execution: ExecutionModel, max_states: int, name: str) -> int:
    lib = execution.library
    rows = [lib.noise.spec(a).extraneous > 0 for a in lib.terminals]
    seen: set[tuple[int, object]] = set()
    pending: set[tuple[int, object, int]] = set()
    stack = [(s[0], s[1]) for _, s in execution.initial_states()]
    for gn in stack:
        seen.add(gn)
    while stack:
        g, node = stack.pop()
        if node == DONE:
            continue
        state: ExecState = (g, node, -1)  # type: ignore[assignment]
        for step in execution.next_steps(state):
            nxt = (g, step.node)
            if rows[step.action]:
                pending.add((g, step.node, step.action))
            n_seen = len(seen)
            seen.add(nxt)  # one hash of the (nested) tree, not two
            if len(seen) != n_seen:
                stack.append(nxt)
            if len(seen) + len(pending) > max_states:
                msg = (
                    f"plan library{name}: the exact recognizer explored more than {max_states} reachable "
                    f"execution states ({len(seen)} partial plan trees, {len(pending)} with a pending action) "
                    f"before filtering and stopped (bound max_states={max_states}): "
                    "use ParticleFilterRecognizer, or raise max_states"
                )
                raise StateSpaceTooLarge(msg)
    return len(seen) + len(pending)


def _reachable_cycle(lib: PlanLibrary) -> list[str]:
    """A recursion ``A -> … -> A`` through rules of positive probability reachable from a goal, or [].

    Iterative depth-first search (a chain of thousands of rules does not reach Python's recursion limit)."""
    nts = set(lib.nonterminals)
    succ = {
        nt: sorted({c for r in lib.rules_for(nt) if (r.probability or 0) > 0 for c in r.children if c in nts})
        for nt in lib.nonterminals
    }
    color: dict[str, int] = {}
    for g in lib.goals:
        if g in color:
            continue
        path: list[str] = [g]
        color[g] = 1
        work = [iter(succ[g])]
        while work:
            v = next(work[-1], None)
            if v is None:
                work.pop()
                color[path.pop()] = 2
                continue
            if color.get(v) == 1:
                return [*path[path.index(v) :], v]
            if v not in color:
                color[v] = 1
                path.append(v)
                work.append(iter(succ[v]))
    return []


class ExactRecognizer:
    """Exact ``P(goal | o_1..o_t)`` and next-action prediction by forward filtering (see the module doc).

    Parameters
        ``execution``: the execution model (default ``ExecutionModel(library,
        sequential_goals=sequential_goals)``); ``max_states``: the state-space bound (refused up front
        with :class:`StateSpaceTooLarge`); ``top_k``: how many next actions / symbols the belief lists;
        ``explain_k``: how many partial plan trees explain it; ``tol``: relative silent mass below which
        chains of missing actions are truncated (the folded model truncates at 64 actions); ``n_reachable``:
        the reachable state count of ``execution`` within ``max_states``, when the caller has just counted it
        (:func:`count_states`), so that it is not counted twice; ``large_symmetry``: the symmetry reduction tried
        where the unreduced states exceed ``max_states`` (module doc, "Over the bound"; ``False``: refuse).

    Observations that are not terminals of the library are uninformative (belief carried over, flag
    ``unknown_symbol``, one :class:`~parc.recognition.compiled.RecognitionWarning` per symbol). An
    observation of probability 0 under every state (only possible without noise) leaves the belief as
    it was, flagged ``unexplained``.
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        execution: ExecutionModel | None = None,
        max_states: int = 200_000,
        top_k: int = 3,
        explain_k: int = 3,
        sequential_goals: bool = False,
        tol: float = 1e-10,
        n_reachable: int | None = None,
        large_symmetry: Symmetry = "residual",
    ) -> None:
        execution = resolve_execution(library, execution, sequential_goals, "ExactRecognizer")
        if max_states < 1:
            msg = f"max_states: expected a positive bound, found {max_states}"
            raise ValueError(msg)
        self.library = library
        self.top_k = top_k
        self.explain_k = explain_k
        self.tol = tol
        self.max_states = max_states
        #: a sentence where the recognizer runs over canonical states (past ``max_states`` unreduced), else None
        self.reason: str | None = None
        # a caller that has just counted the same execution's states within the same bound (AutoRecognizer)
        # passes the count: counting again would cost as much as the first count
        if n_reachable is not None and 0 < n_reachable <= max_states:
            self.n_reachable = n_reachable
        else:
            try:
                self.n_reachable = count_states(execution, max_states)
            except StateSpaceTooLarge as err:
                if err.recursive or not large_symmetry or execution.symmetry:
                    raise
                found = count_reduced(execution, max_states, large_symmetry)
                if found is None:
                    msg = f"{err}; its canonical states (symmetry {large_symmetry}) exceed the bound too"
                    raise StateSpaceTooLarge(msg, lower_bound=err.lower_bound) from err
                execution, self.n_reachable = found
                self.reason = (
                    f"exact recognizer over {self.n_reachable} canonical states (symmetry reduced: "
                    f"{execution.symmetry}): more than {max_states} reachable states unreduced; the same goal "
                    "posteriors to rounding"
                )
        self.execution = execution
        self._cm = CompiledModel(execution, max_states=max_states + 1)
        self._cm.compile_all()
        self._sp = self._cm.matrices()
        self._unknown: set[str] = set()
        self._tables: ExactTables | None = None
        self._seen = 0  # observations filtered since construction (resets included): when the compiled step pays
        self._obs1 = np.zeros(1, dtype=np.int64)  # one observation's symbol id, for the compiled step
        self._call: KernelCall | None = None  # the compiled step's arguments for _obs1 (ExactTables.call_one)
        self._t0: float | None = None  # when the first observation came (monotonic): how long-lived the stream is
        self._described: dict[int, tuple[str, str, tuple[str, ...]]] = {}
        self.reset()

    def reset(self) -> None:
        cm = self._cm
        ids, p = cm.initial()
        self._b = np.zeros(cm.n_states, dtype=np.float64)
        np.add.at(self._b, ids, p / p.sum())
        self._occ = self._sp.closure(self._b, self.tol, cm.max_chain)
        self._n = 0
        self.log_evidence = 0.0
        self._belief = self._make(None, frozenset())

    @property
    def belief(self) -> GoalBelief:
        return self._belief

    @property
    def stats(self) -> dict[str, int]:
        """Sizes of the compiled tables (:attr:`CompiledModel.stats`) and the reachable state count."""
        return {"n_reachable": self.n_reachable, **self._cm.stats}

    def state_distribution(self) -> list[tuple[ExecState, float]]:
        """The current belief over execution states, most probable first."""
        ids = np.flatnonzero(self._b)
        order = np.argsort(-self._b[ids], kind="stable")
        return [(self._cm.state_of(int(ids[j])), float(self._b[ids[j]])) for j in order.tolist()]

    def _make(self, time_ns: int | None, flags: frozenset[str]) -> GoalBelief:
        ids = np.flatnonzero(self._b)
        return make_belief(
            self._cm,
            ids,
            self._b[ids],
            self._sp.predict(self._occ),
            n_observations=self._n,
            time_ns=time_ns,
            flags=flags,
            info={"recognizer": "exact", "n_states": len(ids), "log_evidence": self.log_evidence},
            top_k=self.top_k,
            explain_k=self.explain_k,
        )

    def _kernel_tables(self) -> ExactTables | None:
        """The compiled step's tables (built on first use), or None where the numpy path runs: without the
        kernel (:func:`parc.recognition.exact_kernel.enabled`), without the dense prediction matrix (very large
        state spaces), and on a short stream over a small library (:func:`parc.recognition.exact_kernel.wanted`:
        loading the compiled step would cost more than it saves). With explanations the kernel also finds the
        heaviest states (:meth:`_explanations`: make_belief's, bit for bit)."""
        if self._tables is not None and exact_kernel.ready():  # (the live path: loaded, not switched off)
            return self._tables
        if self._t0 is None:
            self._t0 = time.monotonic()
        age = time.monotonic() - self._t0
        if getattr(self._sp, "_dense", None) is None or not exact_kernel.wanted(self._seen, self.n_reachable, age):
            return None
        if self._tables is None:
            cm = self._cm
            self._tables = ExactTables(self._sp, cm.goal, cm.finished, cm.n_goals, self.top_k, self.explain_k)
        return self._tables

    def _explanations(self, tables: ExactTables, j: int, rows: tuple[list[float], list[int]] | None = None) -> tuple[PlanHypothesis, ...]:
        """Row ``j``'s explanations, as :func:`~parc.recognition.compiled.make_belief` gives them: the kernel's
        heaviest states, or, where states tie at the edge of the ``explain_k`` kept (``top_n``), numpy's choice
        among them made as make_belief makes it, from the belief (so only for the last row of a block); ``rows``:
        row ``j`` of ``fout`` and ``iout`` as lists, where the caller has them."""
        cm, lib = self._cm, self.library
        ek = tables.ek
        fr, ir = rows if rows is not None else (tables.fout[j].tolist(), tables.iout[j].tolist())
        total = fr[3]
        if ir[2] > ek:
            ids = np.flatnonzero(self._b)
            w = self._b[ids]
            k = min(ek, len(ids))
            top = np.argpartition(-w, k - 1)[:k] if len(ids) > k else np.arange(len(ids))
            top = top[np.lexsort((ids[top], -w[top]))]
            pairs = [(int(ids[i]), float(w[i])) for i in top.tolist()]
        else:
            f0, i0 = tables.f_top, tables.i_top
            pairs = []
            for q in range(ek):  # (-1 past the positive entries)
                i = ir[i0 + q]
                if i < 0:
                    break
                pairs.append((i, fr[f0 + q]))
        described = self._described  # per state: its goal's name, tree and actions done (cm.explain's, memoised)
        hyps = []
        for sid, v in pairs:
            d = described.get(sid)
            if d is None:
                d = described[sid] = (lib.goals[int(cm.goal[sid])], *cm.explain(sid))
            hyps.append(_fast_hypothesis(d[0], v / total, d[1], d[2]))
        return tuple(hyps)

    def observe_many(self, symbols: Sequence[str], *, extra_info: Mapping[str, Any] | None = None,
                     time_ns: int | None = None) -> list[GoalBelief]:  # fmt: skip
        """:meth:`observe` of each symbol in turn, the beliefs in a list: the same beliefs (bit for bit), in one
        call of the compiled step where it runs. ``extra_info``: entries appended to every belief's ``info``
        (the ``auto`` recognizer's tags), as ``dataclasses.replace`` of each would; ``time_ns``: every belief's."""
        out = self.observe_block(symbols, extra_info=extra_info, time_ns=time_ns)
        return out if isinstance(out, list) else list(out)

    def observe_block(self, symbols: Sequence[str], *, extra_info: Mapping[str, Any] | None = None,
                      time_ns: int | None = None) -> Sequence[GoalBelief]:  # fmt: skip
        """:meth:`observe_many`, the beliefs as a :class:`~parc.recognition.belief.BeliefBlock` where the compiled
        step ran and every symbol was a terminal (the columns of the step; each belief built when read, so a writer
        of lines builds none: :func:`parc.events.block_lines`), else a list."""
        tables = self._kernel_tables()
        if tables is None:
            out = [self._observe_numpy(s, time_ns) for s in symbols]
            if extra_info:
                out = [b.with_info({**b.info, **extra_info}) for b in out]
                self._belief = out[-1] if out else self._belief
            return out
        if self.explain_k > 0:  # one observation a call: a tie at the edge of the explanations reads the belief
            return [self._beliefs((sym,), tables, self._run(tables, (sym,)), extra_info, time_ns)[0] for sym in symbols]
        m = self._run(tables, symbols)
        status = tables.status[:m]
        if m and not (status == 2).any():
            block = self._block(tables, m, status, extra_info, time_ns)
            self._belief = block[m - 1]
            return block
        return self._beliefs(symbols, tables, m, extra_info, time_ns)

    def _run(self, tables: ExactTables, symbols: Sequence[str]) -> int:
        """The compiled step over ``symbols`` (the belief and its closure updated in place); the rows filled."""
        self._seen += len(symbols)
        cm = self._cm
        ids = cm.symbol_index
        obs = np.fromiter((ids.get(s, -1) for s in symbols), dtype=np.int64, count=len(symbols))
        return tables.run(exact_numba_module(), obs, self._b, self._occ, self.tol, cm.max_chain)

    def _block(
        self, tables: ExactTables, m: int, status: Any, extra_info: Mapping[str, Any] | None, time_ns: int | None
    ) -> BeliefBlock:
        """The block's beliefs as columns (no unknown symbol among them); the evidence summed as :meth:`_beliefs` does."""
        log_ev, log = self.log_evidence, math.log
        evid = []
        for st, z in zip(status.tolist(), tables.z[:m].tolist(), strict=True):
            if st == 0:
                log_ev += log(z)
            evid.append(log_ev)
        n0 = self._n
        self._n = n0 + m
        self.log_evidence = log_ev
        k = tables.k
        return BeliefBlock(
            goals=self.library.goals, terminals=self.library.terminals, recognizer="exact", n0=n0, time_ns=time_ns,
            truncated=self._cm.em.n_truncated > 0, info_extra=dict(extra_info) if extra_info else {},
            g=tables.g[:m].copy(), act_idx=tables.act_idx[:m, :k].copy(), act_val=tables.act_val[:m, :k].copy(),
            sym_idx=tables.sym_idx[:m, :k].copy(), sym_val=tables.sym_val[:m, :k].copy(), unexplained=status != 0,
            finished=tables.fin[:m] > 0.5, n_states=tables.nsup[:m].copy(), p_finished=tables.fin[:m].copy(),
            p_end=tables.pend[:m].copy(), log_evidence=evid,
        )  # fmt: skip

    def _beliefs(self, symbols: Sequence[str], tables: ExactTables, m: int, extra_info: Mapping[str, Any] | None,
                 time_ns: int | None) -> list[GoalBelief]:  # fmt: skip
        """The block's beliefs built one by one (a block with an unknown symbol: its belief is the one before)."""
        cm, lib = self._cm, self.library
        goals, terms, k = lib.goals, lib.terminals, tables.k
        truncated = cm.em.n_truncated > 0
        status, z = tables.status[:m].tolist(), tables.z[:m].tolist()
        g, fin, nsup, pend = tables.g[:m].tolist(), tables.fin[:m].tolist(), tables.nsup[:m].tolist(), tables.pend[:m].tolist()
        ai, av = tables.act_idx[:m].tolist(), tables.act_val[:m].tolist()
        si, sv = tables.sym_idx[:m].tolist(), tables.sym_val[:m].tolist()
        extra = dict(extra_info) if extra_info else {}
        out = []
        belief = self._belief
        none: frozenset[str] = frozenset()
        n0 = self._n
        log_ev = self.log_evidence
        log = math.log
        for j in range(m):
            st = status[j]
            if st == 2:
                self.log_evidence = log_ev
                belief = unknown_symbol_belief(belief, symbols[j], self._unknown, lib.name, n0 + j + 1, time_ns)
                if extra:
                    belief = belief.with_info({**belief.info, **extra})
                out.append(belief)
                continue
            if st == 0:
                log_ev += log(z[j])
                flags = none
            else:
                flags = _UNEXPLAINED
            f = fin[j]
            if f > 0.5:
                flags = flags | _FINISHED
            if truncated:
                flags = flags | _TRUNCATED
            acts: tuple[tuple[str, float], ...] = ()
            syms: tuple[tuple[str, float], ...] = ()
            if k > 0:  # (the kernel's -1: fewer than k positive masses)
                acts, syms = _pairs(terms, ai[j], av[j]), _pairs(terms, si[j], sv[j])
            info = {"recognizer": "exact", "n_states": nsup[j], "log_evidence": log_ev,
                    "p_finished": f, "p_end": pend[j], **extra}  # fmt: skip
            expl = self._explanations(tables, j) if tables.ek > 0 else ()
            belief = GoalBelief(goals, tuple(g[j]), acts, n0 + j + 1, syms, time_ns, flags, expl, info)
            out.append(belief)
        self._n = n0 + m
        self.log_evidence = log_ev
        self._belief = belief
        return out

    def observe(
        self, symbol: str, *, time_ns: int | None = None, extra_info: Mapping[str, Any] | None = None
    ) -> GoalBelief:
        """One Bayes step; ``extra_info``: entries appended to the belief's ``info`` (as :meth:`observe_many`)."""
        tables = self._kernel_tables()
        if tables is None:
            belief = self._observe_numpy(symbol, time_ns)
            if extra_info:
                belief = belief.with_info({**belief.info, **extra_info})
                self._belief = belief
            return belief
        self._seen += 1
        obs = self._obs1
        obs[0] = self._cm.symbol_index.get(symbol, -1)
        call = self._call  # the compiled step's arguments for one observation, kept while they are the same
        if call is None or not call.fits(self._b, self._occ, self.tol, tables):
            call = self._call = tables.call_one(obs, self._b, self._occ, self.tol, self._cm.max_chain)
        exact_numba_module().run_block(*call.args)
        if tables.iout[0, 0] == 2:
            return self._beliefs((symbol,), tables, 1, extra_info, time_ns)[0]
        return self._belief_one(tables, extra_info, time_ns)

    def _belief_one(self, tables: ExactTables, extra_info: Mapping[str, Any] | None, time_ns: int | None) -> GoalBelief:
        """:meth:`_beliefs` of a block of one terminal (the live path), the same belief in fewer steps (the row read
        as two lists, the belief and its explanations built as ``belief.fast_belief`` builds them)."""
        lib = self.library
        fr, ir = tables.fout[0].tolist(), tables.iout[0].tolist()
        if ir[0] == 0:
            self.log_evidence += math.log(fr[0])
            flags: frozenset[str] = frozenset()
        else:
            flags = _UNEXPLAINED
        f = fr[1]
        if f > 0.5:
            flags = flags | _FINISHED
        if self._cm.em.n_truncated > 0:
            flags = flags | _TRUNCATED
        acts: tuple[tuple[str, float], ...] = ()
        syms: tuple[tuple[str, float], ...] = ()
        k = tables.k
        if k > 0:
            terms = lib.terminals
            fa, fs, ia, is_ = tables.f_act, tables.f_sym, tables.i_act, tables.i_sym
            acts = _pairs(terms, ir[ia : ia + k], fr[fa : fa + k])
            syms = _pairs(terms, ir[is_ : is_ + k], fr[fs : fs + k])
        self._n += 1
        info = {"recognizer": "exact", "n_states": ir[1], "log_evidence": self.log_evidence, "p_finished": f, "p_end": fr[2]}
        info.update(extra_info or ())
        expl = self._explanations(tables, 0, (fr, ir)) if tables.ek > 0 else ()
        g = tables.n_goals
        belief = _fast_belief(lib.goals, tuple(fr[4 : 4 + g]), acts, self._n, syms, time_ns, flags, expl, info)
        self._belief = belief
        return belief

    def _observe_numpy(self, symbol: str, time_ns: int | None) -> GoalBelief:
        self._seen += 1
        cm = self._cm
        self._n += 1
        o = cm.symbol_id(symbol)
        if o is None:
            self._belief = unknown_symbol_belief(self._belief, symbol, self._unknown, self.library.name, self._n, time_ns)
            return self._belief
        w = self._sp.emit(self._occ, o)
        z = float(_add_reduce(w))
        if z <= 0 or not math.isfinite(z):
            self._belief = self._make(time_ns, frozenset({FLAG_UNEXPLAINED}))
            return self._belief
        self.log_evidence += math.log(z)
        self._b = w / z
        self._occ = self._sp.closure(self._b, self.tol, cm.max_chain)
        self._belief = self._make(time_ns, frozenset())
        return self._belief
