"""The execution model: how a plan of the library unfolds one terminal action at a time.

This is the one generative model shared by the scenario sampler (:mod:`parc.synth.scenarios`), the
particle filter and the exact recognizer (:mod:`parc.recognition`).

Plan state
    A partial plan tree is encoded as hashable tuples. A node of a non-terminal is ``NOT_STARTED`` (0),
    ``DONE`` (1), or ``(rule_id, children)`` where ``rule_id`` indexes ``library.rules`` (the OR choice,
    drawn from the decision model when the node is first expanded — paper eq. 3, delayed commitment) and
    ``children`` holds one node per child of the rule. Terminal children go from 0 to 1 when performed.
    A whole execution is an :data:`ExecState` ``(goal_index, root_node, pending)``; ``pending`` is the
    index of a terminal that was performed but not yet emitted (after an extraneous observation), or -1.

Next action (``mode="authors"``, the default, as the PARC authors' code)
    At a started node, the *candidates* are the children that are not finished and whose predecessors
    (by the rule's order pairs) are all finished — a started but unfinished child stays a candidate, so
    unordered sub-plans interleave. One candidate is chosen uniformly and the choice descends into it
    (drawing its rule first if it was not started) until a terminal is reached: one terminal per step.
    A node is finished when all its children are finished.

Next action (``mode="uniform"``)
    Uniform over the allowed next terminals, with the decision model honoured: at a started node every
    candidate child weighs as many units as it has next terminals (a not-started child: the *expected*
    number ``Σ_r q_r · n_r`` over its rules), and a not-started node gives each rule ``r`` exactly the
    share ``q_r`` of its weight (split evenly over that rule's next terminals). So a rule's probability is
    never split by its number of first actions: with ``G -> a (0.5) | <b, c> (0.5)``, ``P(a first) = 1/2``,
    ``P(b first) = P(c first) = 1/4``. With one rule per node this is plain "uniform over the next terminals".

Observation (noise model, :mod:`parc.plan.noise`)
    From a state, the next true action ``a`` is the pending one if any, else drawn as above. Then, with
    the rates of ``a``: correct → emit ``a``; mislabeled → emit ``b`` from ``a``'s confusion distribution;
    missing → emit nothing and draw again from the new state; extraneous → emit a symbol of the
    extraneous distribution and keep ``a`` pending (it is emitted, again with noise, next time).

Recursive libraries (bounds, never a RecursionError)
    A recursion with a way out (``G: ["G, a", b]``, ``G -> a G | b``, unit, mutual or unordered) has
    infinitely many plans. Two documented bounds keep every expansion finite: ``max_recursion`` (default
    8) — a not-started *recursive* non-terminal (one on a cycle of the grammar) is expanded at most that
    many times inside its own expansion (left, unit, mutual, unordered recursion); the deeper nestings,
    of probability at most ``q^max_recursion`` for a recursive alternative of probability ``q``, are cut
    and their mass goes to the alternatives left; ``max_depth`` (default 120) — an expansion that is not
    memoised does not descend more than that many tree levels (a plan tree that deep and not
    self-similar). Right recursion ("stir again") needs neither: its expansions are memoised, so a plan may
    repeat any number of times. A state whose expansion was cut is *truncated*
    (:meth:`ExecutionModel.is_truncated`, :attr:`ExecutionModel.n_truncated`); once any was, the
    recognizers flag their beliefs ``truncated``. Results cut by ``max_recursion`` are memoised per
    context (the open recursive expansions are part of the memo key). The sampler stops with a clear
    error after ``max_steps`` steps (:func:`parc.synth.scenarios.sample_scenario`).

Symmetry reduction (``symmetry=True`` / ``"twins"``, ``"residual"``; off by default): one canonical state per
    class of states equal up to interchangeable (and done) children, the same posteriors (:mod:`parc.plan.symmetry`).

After the end of a plan
    Without ``sequential_goals`` a finished execution emits another observation only with probability
    ``after_end`` (default 0.01, drawn from the extraneous distribution): the recogniser keeps finished
    hypotheses but weighs them down if the person goes on. With ``sequential_goals`` a finished execution
    starts a new goal drawn from the priors.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal, TypeAlias

from parc.plan.library import PlanLibrary
from parc.plan.symmetry import Reduction

__all__ = [
    "DONE",
    "NOT_STARTED",
    "ExecState",
    "ExecutionModel",
    "Node",
    "Outcome",
    "Step",
    "Symmetry",
]

NOT_STARTED = 0
DONE = 1
Node: TypeAlias = int | tuple[int, tuple["Node", ...]]
ExecState: TypeAlias = tuple[int, Node, int]
Mode = Literal["authors", "uniform"]
Symmetry = bool | Literal["twins", "residual"]
NoiseKind = Literal["correct", "mislabeled", "extraneous", "after_end"]
_SETTINGS = ("mode", "sequential_goals", "after_end", "max_missing_chain", "cache_size", "max_recursion", "max_depth")


@dataclass(frozen=True, slots=True)
class Step:
    """One possible next true action: its probability, terminal index, and the new root node."""

    probability: float
    action: int
    node: Node


@dataclass(frozen=True, slots=True)
class Outcome:
    """One possible next emission from an :data:`ExecState` (missing actions folded in).

    ``symbol`` is the emitted terminal index, or -1 for "the stream ends" (after the end of a plan).
    ``action`` is the true action behind it (-1 when it is an after-end emission). ``missed`` counts the
    actions performed unobserved before it.
    """

    probability: float
    symbol: int
    action: int
    kind: NoiseKind
    state: ExecState
    missed: int = 0


def _add(
    acc: dict[tuple[int, int, str, ExecState], list[float]],
    key: tuple[int, int, str, ExecState],
    p: float,
    missed: int,
) -> None:
    """Merge identical outcomes; keep the smallest number of missed actions behind them."""
    v = acc.get(key)
    if v is None:
        acc[key] = [p, float(missed)]
    else:
        v[0] += p
        v[1] = min(v[1], float(missed))


class ExecutionModel:
    """The library compiled for execution: next-step enumeration with memoisation.

    >>> from parc.plan.library import PlanLibrary, Rule
    >>> lib = PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("a", "b")),))
    >>> em = ExecutionModel(lib)
    >>> sorted((round(s.probability, 2), lib.terminals[s.action]) for s in em.next_steps(em.initial_state(0)))
    [(0.5, 'a'), (0.5, 'b')]
    """

    def __init__(
        self,
        library: PlanLibrary,
        *,
        mode: Mode = "authors",
        sequential_goals: bool = False,
        after_end: float = 0.01,
        max_missing_chain: int = 64,
        cache_size: int = 200_000,
        max_recursion: int = 8,
        max_depth: int = 120,
        symmetry: Symmetry = False,
    ) -> None:
        if mode not in ("authors", "uniform"):
            msg = f"execution mode: expected 'authors' or 'uniform', found {mode!r}"
            raise ValueError(msg)
        if not 0.0 <= after_end <= 1.0:
            msg = f"after_end: expected a probability in [0, 1], found {after_end}"
            raise ValueError(msg)
        self.library = library
        self.mode: Mode = mode
        self.sequential_goals = sequential_goals
        self.after_end = after_end
        self.max_missing_chain = max_missing_chain
        self.cache_size = cache_size
        if max_recursion < 1 or max_depth < 2:
            msg = f"max_recursion, max_depth: expected >= 1 and >= 2, found {max_recursion}, {max_depth}"
            raise ValueError(msg)
        self.max_recursion = max_recursion
        self.max_depth = max_depth
        self._recursive = library.recursive_symbols  # non-terminals on a cycle of the grammar
        self._open: dict[str, int] = {}  # not-started expansions in progress, per recursive symbol
        self._open_key: tuple[tuple[str, int], ...] = ()  # the same, hashable: part of the memo key
        self._cuts = 0  # expansions cut by max_depth so far (taints the enclosing results: not memoised)
        self._truncations = 0  # expansions cut by max_recursion so far (memoised: see _cut_keys)
        self._cut_keys: set[tuple[str, Node, tuple[tuple[str, int], ...]]] = set()
        self._truncated: set[ExecState] = set()
        lib = library
        self.terminals = lib.terminals
        self.n_terminals = len(lib.terminals)
        sym_index = {s: i for i, s in enumerate(lib.terminals)}
        self._term_index = sym_index
        rid = {id(r): k for k, r in enumerate(lib.rules)}
        self._rules_of: dict[str, tuple[tuple[int, float], ...]] = {
            nt: tuple((rid[id(r)], float(r.probability or 0.0)) for r in lib.rules_for(nt)) for nt in lib.nonterminals
        }
        self._children = [r.children for r in lib.rules]
        self._preds = [r.pred_masks for r in lib.rules]
        self._lhs = [r.lhs for r in lib.rules]
        if not (isinstance(symmetry, bool) or symmetry in ("twins", "residual")):
            msg = f"symmetry: expected true, false, 'twins' or 'residual', found {symmetry!r}"
            raise ValueError(msg)
        self.symmetry: Literal[False, "twins", "residual"] = "twins" if symmetry is True else symmetry  # type: ignore[assignment]
        self._reduction = (
            Reduction(self._children, self._preds, self._lhs, residual=symmetry == "residual") if symmetry else None
        )
        assert lib.goal_priors is not None
        self.goal_priors = lib.goal_priors
        self._expand_cache: dict[
            tuple[str, Node, tuple[tuple[str, int], ...]], tuple[tuple[float, int, Node], ...]
        ] = {}
        self._steps_cache: dict[ExecState, tuple[Step, ...]] = {}
        self._outcome_cache: dict[ExecState, tuple[Outcome, ...]] = {}
        self._noise_rows = self._compile_noise()

    def with_symmetry(self, symmetry: Symmetry = True) -> ExecutionModel:
        """This model (same library and settings) with symmetry reduction on or off; ``self`` if it has it."""
        if ("twins" if symmetry is True else symmetry) == self.symmetry:
            return self
        return ExecutionModel(self.library, symmetry=symmetry, **{k: getattr(self, k) for k in _SETTINGS})

    def canonical_state(self, state: ExecState) -> ExecState:
        """``state``'s class representative (:meth:`~parc.plan.symmetry.Reduction.canonical`): the state a model with
        symmetry reaches for it (``state`` itself without symmetry reduction)."""
        return state if self._reduction is None else (state[0], self._reduction.canonical(state[1]), state[2])

    # -- states ---------------------------------------------------------------------------------
    def initial_state(self, goal: int) -> ExecState:
        return (goal, NOT_STARTED, -1)

    def initial_states(self) -> list[tuple[float, ExecState]]:
        """(prior, state) for every goal."""
        return [(p, self.initial_state(g)) for g, p in enumerate(self.goal_priors) if p > 0]

    @staticmethod
    def is_finished(state: ExecState) -> bool:
        return state[1] == DONE and state[2] < 0

    def goal_name(self, state: ExecState) -> str:
        return self.library.goals[state[0]]

    # -- next true action -----------------------------------------------------------------------
    def _expand(self, symbol: str, node: Node, depth: int = 0) -> tuple[tuple[float, int, Node], ...]:
        """Paths from ``node`` of ``symbol`` to its next terminal: (weight, terminal, new node).

        Weights sum to 1 in ``mode="authors"``; in ``mode="uniform"`` to the node's number of next
        terminals (expected over its rules when not started). ``depth``: tree level (``max_depth`` bound)."""
        # the result depends on (symbol, node) and, in a recursive library, on how many expansions of
        # each recursive symbol are open around it (the max_recursion bound): both are in the memo key
        key = (symbol, node, self._open_key)
        hit = self._expand_cache.get(key)
        if hit is not None:
            if key in self._cut_keys:  # a memoised result that max_recursion cut: still a cut
                self._truncations += 1
            return hit
        cuts, truncations = self._cuts, self._truncations
        if symbol in self._term_index:
            res: tuple[tuple[float, int, Node], ...] = ((1.0, self._term_index[symbol], DONE),)
        elif node == DONE:
            res = ()
        elif depth >= self.max_depth:
            self._cuts += 1
            return ()
        elif node == NOT_STARTED and self._open.get(symbol, 0) >= self.max_recursion:
            self._truncations += 1
            res = ()
        elif node == NOT_STARTED:
            outer = self._open_key
            if symbol in self._recursive:
                self._open[symbol] = self._open.get(symbol, 0) + 1
                self._open_key = tuple(sorted((k, v) for k, v in self._open.items() if v > 0))
            try:
                per_rule = []
                for r, q in self._rules_of[symbol]:
                    if q <= 0:
                        continue
                    start: Node = (r, (NOT_STARTED,) * len(self._children[r]))
                    paths = self._expand_started(start, depth)
                    n_r = sum(w for w, _, _ in paths)
                    if n_r > 0:
                        per_rule.append((q, n_r, paths))
            finally:
                if symbol in self._recursive:
                    self._open[symbol] -= 1
                    self._open_key = outer
            # the node weighs Σ q_r·n_r units; rule r gets the share q_r of them (see the module docstring)
            size = sum(q * n_r for q, n_r, _ in per_rule)
            q_tot = sum(q for q, _, _ in per_rule)
            acc: dict[tuple[int, Node], float] = {}
            for q, n_r, paths in per_rule:
                f = size * q / (q_tot * n_r)
                for w, a, nn in paths:
                    acc[(a, nn)] = acc.get((a, nn), 0.0) + f * w
            res = tuple((w, a, nn) for (a, nn), w in acc.items())
        else:
            res = self._expand_started(node, depth)
        if self._cuts != cuts:
            return res  # cut by max_depth somewhere below: depends on the depth here, not memoised
        if len(self._expand_cache) >= self.cache_size:
            self._expand_cache.clear()
            self._cut_keys.clear()
        if self._truncations != truncations:
            self._cut_keys.add(key)
        self._expand_cache[key] = res
        return res

    @staticmethod
    def candidate_children(kids: Sequence[Node], pred_masks: Sequence[int]) -> list[int]:
        """The children of a started node that may act next: not done, and every child ordered before
        them done (``pred_masks``: :attr:`parc.plan.library.Rule.pred_masks` of the node's rule)."""
        done = 0
        for i, c in enumerate(kids):
            if c == DONE:
                done |= 1 << i
        return [i for i, c in enumerate(kids) if c != DONE and (pred_masks[i] & done) == pred_masks[i]]

    def _expand_started(self, node: Node, depth: int = 0) -> tuple[tuple[float, int, Node], ...]:
        assert isinstance(node, tuple)
        r, kids = node
        cands = self.candidate_children(kids, self._preds[r])
        syms = self._children[r]
        per_cand = [(i, self._expand(syms[i], kids[i], depth + 1)) for i in cands]
        live = [(i, paths) for i, paths in per_cand if paths]
        share = 1.0 / len(live) if self.mode == "authors" and live else 1.0
        # the node is done when the child moved is done and it was the only one left (a candidate is not done).
        # No two paths give the same (terminal, node): a child's own paths are distinct, a step always changes
        # the child it moves (a terminal goes from 0 to 1 inside it), and paths through different children
        # differ in both. So nothing is merged (this was a dict of sums with one term each: the same floats)
        # and no nested tuple is hashed here.
        last = kids.count(DONE) == len(kids) - 1
        if self._reduction is not None and self._reduction.acts(r):  # each new node canonical, paths merged there
            return self._reduction.expand(r, kids, live, share, last)
        res: list[tuple[float, int, Node]] = []
        for i, paths in live:
            head, tail = kids[:i], kids[i + 1 :]
            for w, a, child in paths:
                res.append((share * w, a, DONE if last and child == DONE else (r, (*head, child, *tail))))
        return tuple(res)

    def next_steps(self, state: ExecState) -> tuple[Step, ...]:
        """Every possible next true action from ``state`` (ignoring ``pending`` and the end of plan).

        Empty when the plan is finished (the caller decides what happens then).
        """
        key = (state[0], state[1], -1)
        hit = self._steps_cache.get(key)
        if hit is not None:
            return hit
        goal = self.library.goals[state[0]]
        cuts = self._cuts + self._truncations
        paths = self._expand(goal, state[1]) if state[1] != DONE else ()
        if self._cuts + self._truncations != cuts:
            self._truncated.add(key)
        total = sum(w for w, _, _ in paths)
        steps = tuple(Step(w / total, a, nn) for w, a, nn in paths) if total > 0 else ()
        if len(self._steps_cache) >= self.cache_size:
            self._steps_cache.clear()
        self._steps_cache[key] = steps
        return steps

    def next_paths(self, state: ExecState) -> list[tuple[int, float, Node]]:
        """:meth:`next_steps` as ``(action, probability, new root node)``, the same floats in the same order,
        without memoising the whole state's result (the sub-trees' expansions below the root are memoised as
        always): for a caller that compiles each state once and keeps the result itself (the bounded
        recognizer's tables), the memo of whole states would only hold a second copy of every state's steps."""
        node = state[1]
        if node == DONE:
            return []
        goal = self.library.goals[state[0]]
        cuts = self._cuts + self._truncations
        if isinstance(node, tuple) and goal not in self._term_index:
            paths = self._expand_started(node, 0)  # what _expand(goal, node) computes for a started root
        else:
            paths = self._expand(goal, node)
        if self._cuts + self._truncations != cuts:
            self._truncated.add((state[0], node, -1))
        total = sum(w for w, _, _ in paths)
        return [(a, w / total, nn) for w, a, nn in paths] if total > 0 else []

    def is_truncated(self, state: ExecState) -> bool:
        """Whether the next steps of ``state`` were cut by ``max_recursion`` / ``max_depth`` (recursive
        libraries only; see the module docstring). Known once :meth:`next_steps` has run on it."""
        return (state[0], state[1], -1) in self._truncated

    @property
    def n_truncated(self) -> int:
        """How many distinct states had their next steps cut by a recursion bound so far."""
        return len(self._truncated)

    # -- emissions (noise model folded in) ------------------------------------------------------
    def _compile_noise(
        self,
    ) -> list[tuple[float, float, float, float, tuple[tuple[int, float], ...]]]:
        lib, nm = self.library, self.library.noise
        rows = []
        for a in lib.terminals:
            s = nm.spec(a)
            conf = tuple((self._term_index[b], p) for b, p in nm.confusion_for(a, lib.terminals).items())
            if conf or s.mislabeled == 0:
                rows.append((s.correct, s.mislabeled, s.missing, s.extraneous, conf))
            else:  # nothing to confuse ``a`` with: the other kinds keep their relative rates (as the sampler)
                k = 1.0 / (1.0 - s.mislabeled) if s.mislabeled < 1 else 0.0
                rows.append((s.correct * k, 0.0, s.missing * k, s.extraneous * k, conf))
        self._extraneous = tuple((self._term_index[b], p) for b, p in nm.extraneous_for(lib.terminals).items())
        return rows

    def outcomes(self, state: ExecState) -> tuple[Outcome, ...]:
        """The distribution of the next emission from ``state``: missing actions folded in, identical
        (symbol, action, kind, state) outcomes merged. Probabilities sum to 1 (an after-end
        "stream ends" outcome has ``symbol == -1``).

        This is the reference form of the law (the tests' oracle). Folding every chain of missed actions
        makes it large on noisy libraries (tens of thousands of outcomes per state on ``exp2``), so the
        recognizers compile the same law step by step instead (:mod:`parc.recognition.compiled`, checked
        against this method state by state)."""
        hit = self._outcome_cache.get(state)
        if hit is not None:
            return hit
        acc: dict[tuple[int, int, str, ExecState], list[float]] = {}
        self._emit(state, 1.0, 0, acc)
        res = tuple(
            Outcome(v[0], s, a, k, st, int(v[1]))  # type: ignore[arg-type]
            for (s, a, k, st), v in acc.items()
            if v[0] > 0
        )
        if len(self._outcome_cache) >= self.cache_size:
            self._outcome_cache.clear()
        self._outcome_cache[state] = res
        return res

    def _emit(
        self,
        state: ExecState,
        weight: float,
        missed: int,
        acc: dict[tuple[int, int, str, ExecState], list[float]],
    ) -> None:
        goal, node, pending = state
        if pending >= 0:
            actions: Iterator[tuple[float, int, ExecState]] = iter([(1.0, pending, (goal, node, -1))])
        elif node == DONE:
            if self.sequential_goals:
                for p, s0 in self.initial_states():
                    self._emit(s0, weight * p, missed, acc)
                return
            if self.after_end > 0:
                for b, q in self._extraneous:
                    _add(acc, (b, -1, "after_end", state), weight * self.after_end * q, missed)
            if self.after_end < 1:
                _add(acc, (-1, -1, "after_end", state), weight * (1.0 - self.after_end), missed)
            return
        else:
            actions = ((s.probability, s.action, (goal, s.node, -1)) for s in self.next_steps(state))
        for p, a, nxt in actions:
            w = weight * p
            correct, mislabeled, missing, extraneous, conf = self._noise_rows[a]
            if correct > 0:
                _add(acc, (a, a, "correct", nxt), w * correct, missed)
            if mislabeled > 0:
                for b, q in conf:
                    _add(acc, (b, a, "mislabeled", nxt), w * mislabeled * q, missed)
            if extraneous > 0:
                held = (nxt[0], nxt[1], a)
                for b, q in self._extraneous:
                    _add(acc, (b, a, "extraneous", held), w * extraneous * q, missed)
            if missing > 0:
                if missed + 1 >= self.max_missing_chain:
                    continue  # truncated: mass below missing**max_missing_chain is dropped
                self._emit(nxt, w * missing, missed + 1, acc)

    # -- explanation ----------------------------------------------------------------------------
    def describe(self, state: ExecState) -> str:
        """A one-line partial plan tree: ``Tea[✓Hold(kettle) ▸Boil[…] ·Hold(mug)]``.

        ✓ finished, ▸ started, · not started; a pending (performed, not yet observed) action is shown last.
        """
        goal, node, pending = state
        text = self._describe(self.library.goals[goal], node)
        if pending >= 0:
            text += f" (pending {self.terminals[pending]})"
        return text

    def _describe(self, symbol: str, node: Node) -> str:
        if node == DONE:
            return f"✓{symbol}"
        if node == NOT_STARTED:
            return f"·{symbol}"
        assert isinstance(node, tuple)
        r, kids = node
        inner = " ".join(self._describe(c, k) for c, k in zip(self._children[r], kids, strict=True))
        return f"▸{symbol}[{inner}]"

    def performed(self, state: ExecState) -> list[str]:
        """Symbols of the finished terminal actions in a state's tree (in tree order)."""
        out: list[str] = []

        def walk(symbol: str, node: Node) -> None:
            if node == DONE and symbol in self._term_index:
                out.append(symbol)
            elif isinstance(node, tuple):
                r, kids = node
                for c, k in zip(self._children[r], kids, strict=True):
                    walk(c, k)

        walk(self.library.goals[state[0]], state[1])
        return out
