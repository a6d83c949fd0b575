"""The plan library formalism of Geib & Goldman (paper Definition 1): ``PL = (A, NT, G, R)``.

- ``A``: terminal actions (``terminals``), atomic symbols such as ``"Hold(mug)"``;
- ``NT``: non-terminals; ``G ⊆ NT``: goals, each with a prior;
- ``R``: rules ``α → S, σ`` (:class:`Rule`): a non-terminal, an ordered tuple of children ``S`` and a
  partial order ``σ`` given as pairs ``(i, j)`` = "child i before child j". Several rules for one ``α``
  are OR alternatives, chosen with the **decision model** probabilities (``Rule.probability``);
- a :class:`~parc.plan.noise.NoiseModel` (paper §III-B).

Everything is immutable, hashable and validated when built; an error names the field path
(``rules[3].order[0]``) and says what was expected and what was found. Problems that are not fatal
(decision probabilities that do not sum to 1, unreachable symbols) are reported as
:class:`PlanLibraryWarning`.

>>> lib = PlanLibrary(
...     terminals=("a", "b"), nonterminals=("G",), goals=("G",),
...     rules=(Rule("G", ("a", "b"), ((0, 1),)),))
>>> lib.rules_for("G")[0].is_ordered(0, 1)
True
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import parc.plan.recursion as recursion
import parc.plan.size as size
from parc.plan.durations import DurationModel
from parc.plan.noise import NoiseModel, normalised
from parc.plan.notation import format_body as _format_body
from parc.plan.problems import LibraryFieldError, PlanLibraryWarning

__all__ = [
    "MODES",
    "ActionSignature",
    "ExecutionMode",
    "LibraryFieldError",
    "PlanLibrary",
    "PlanLibraryWarning",
    "Rule",
    "parse_action",
]

_ACTION_RE = re.compile(r"^\s*([A-Za-z_][\w.\-]*)\s*(?:\(\s*(.*?)\s*\))?\s*$")


ExecutionMode = Literal["authors", "uniform"]
#: The execution models a library may ask for (``docs/plan-library-format.md``, "Execution options").
MODES: tuple[ExecutionMode, ...] = ("authors", "uniform")


@dataclass(frozen=True, slots=True)
class ActionSignature:
    """A terminal action parsed as ``Name(arg, …)``: ``Hold(mug)`` → ``("Hold", ("mug",))``."""

    name: str
    args: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"{self.name}({', '.join(self.args)})" if self.args else self.name


def parse_action(symbol: str) -> ActionSignature:
    """Parse a terminal symbol written ``Name`` or ``Name(arg, …)``.

    >>> parse_action("Hold(mug)")
    ActionSignature(name='Hold', args=('mug',))
    >>> parse_action("Pour(water, mug)").args
    ('water', 'mug')
    >>> parse_action("a").args
    ()
    """
    m = _ACTION_RE.match(symbol)
    if not m:
        return ActionSignature(symbol.strip(), ())
    args = tuple(a.strip() for a in m.group(2).split(",")) if m.group(2) else ()
    return ActionSignature(m.group(1), tuple(a for a in args if a))


def _has_cycle(n: int, pairs: Iterable[tuple[int, int]]) -> bool:
    succ: dict[int, list[int]] = {i: [] for i in range(n)}
    indeg = [0] * n
    for i, j in pairs:
        succ[i].append(j)
        indeg[j] += 1
    queue = [i for i in range(n) if indeg[i] == 0]
    seen = 0
    while queue:
        i = queue.pop()
        seen += 1
        for j in succ[i]:
            indeg[j] -= 1
            if indeg[j] == 0:
                queue.append(j)
    return seen != n


@dataclass(frozen=True)
class Rule:
    """A production ``lhs → children, order`` with its decision-model probability.

    ``order`` holds pairs ``(i, j)`` meaning child ``i`` must be finished before child ``j`` starts.
    ``probability`` is ``None`` for "uniform among the rules of ``lhs``"; the library normalises it.

    >>> Rule("Tea", ("Hold(kettle)", "Hold(mug)"), ((0, 1),)).predecessors(1)
    (0,)
    """

    lhs: str
    children: tuple[str, ...]
    order: tuple[tuple[int, int], ...] = ()
    probability: float | None = None
    label: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "children", tuple(self.children))
        pairs = tuple(sorted({(int(i), int(j)) for i, j in self.order}))
        object.__setattr__(self, "order", pairs)
        self.check()

    def check(self, where: str = "rule") -> None:
        """Raise :class:`PlanLibraryError` (naming ``where``) if the rule is malformed on its own."""
        if not self.lhs:
            raise LibraryFieldError(f"{where}.lhs", "expected a non-terminal name, found an empty string")
        if not self.children:
            detail = f"expected at least one child for {self.lhs!r}, found none"
            raise LibraryFieldError(f"{where}.children", detail)
        n = len(self.children)
        for k, (i, j) in enumerate(self.order):
            if not (0 <= i < n and 0 <= j < n):
                detail = f"expected child indices in 0..{n - 1} for {self.lhs!r}, found ({i}, {j})"
                raise LibraryFieldError(f"{where}.order[{k}]", detail)
            if i == j:
                raise LibraryFieldError(f"{where}.order[{k}]", f"a child cannot precede itself, found ({i}, {j})")
        if _has_cycle(n, self.order):
            detail = f"expected an acyclic partial order for {self.lhs!r}, found a cycle in {list(self.order)}"
            raise LibraryFieldError(f"{where}.order", detail)
        p = self.probability
        if p is not None and (not math.isfinite(p) or p < 0):
            raise LibraryFieldError(f"{where}.probability", f"expected a finite number >= 0, found {p}")

    def predecessors(self, j: int) -> tuple[int, ...]:
        """Children that must be finished before child ``j`` can start."""
        return tuple(i for i, k in self.order if k == j)

    def is_ordered(self, i: int, j: int) -> bool:
        """True when ``(i, j)`` is in the transitive closure of the order."""
        return (i, j) in self.closure

    @cached_property
    def closure(self) -> frozenset[tuple[int, int]]:
        succ: dict[int, list[int]] = {}
        for i, j in self.order:
            succ.setdefault(i, []).append(j)
        reach: set[tuple[int, int]] = set()
        for start in succ:
            stack, seen = list(succ[start]), set[int]()
            while stack:
                k = stack.pop()
                if k not in seen:
                    seen.add(k)
                    reach.add((start, k))
                    stack.extend(succ.get(k, ()))
        return frozenset(reach)

    @cached_property
    def pred_masks(self) -> tuple[int, ...]:
        """For each child, a bit mask of the children that must precede it (for fast execution)."""
        masks = [0] * len(self.children)
        for i, j in self.order:
            masks[j] |= 1 << i
        return tuple(masks)

    def is_sequence(self) -> bool:
        """True when the order is the total order 0 < 1 < … (the notation ``a, b, c``)."""
        n = len(self.children)
        return n == 1 or (all((i, i + 1) in self.closure for i in range(n - 1)) and len(self.order) >= n - 1)

    def is_unordered(self) -> bool:
        """True when there is no order at all (the notation ``<a, b, c>``)."""
        return not self.order


@dataclass(frozen=True)
class PlanLibrary:
    """A validated plan library ``(A, NT, G, R)`` with decision and noise models.

    Build it directly, from YAML with :func:`parc.plan.io.loads_library`, or from a file or a named example with
    :func:`parc.corpus.load_library`. Decision probabilities are normalised per non-terminal and
    goal priors are normalised (uniform by default).
    """

    terminals: tuple[str, ...]
    nonterminals: tuple[str, ...]
    goals: tuple[str, ...]
    rules: tuple[Rule, ...]
    goal_priors: tuple[float, ...] | None = None
    noise: NoiseModel = field(default_factory=NoiseModel)
    name: str = ""
    description: str = ""
    #: Execution options (``docs/plan-library-format.md``): the probability that a finished plan emits one
    #: more observation, and the next-action law; the defaults are the execution model's.
    after_end: float = 0.01
    mode: ExecutionMode = "authors"
    #: Terminals that no plan uses but the observer may see (distractors): no "unreachable" warning.
    distractors: tuple[str, ...] = ()
    #: Concurrent goals (docs/time-and-concurrency.md): how many plans may be under way at once, and the
    #: probability that a new plan starts before an observation while fewer are.
    max_concurrent: int = 1
    start_probability: float = 0.1
    #: Duration laws of the actions and of the gaps between them (``parc.plan.durations``), or None.
    durations: DurationModel | None = None

    def __post_init__(self) -> None:
        for attr in ("terminals", "nonterminals", "goals", "rules", "distractors"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        self._validate()
        self._validate_time()

    # -- validation -----------------------------------------------------------------------------
    def _validate_time(self) -> None:
        """The concurrency and duration fields (issue 20)."""
        k = self.max_concurrent
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise LibraryFieldError("max_concurrent", f"expected a number of plans >= 1, found {k!r}")
        s = self.start_probability
        if not isinstance(s, (int, float)) or not math.isfinite(s) or not 0.0 <= s < 1.0:
            raise LibraryFieldError("start_probability", f"expected a probability in [0, 1), found {s!r}")
        if self.durations is not None:
            self.durations.check(self.terminals, self.goals)

    def _validate(self) -> None:
        if not self.terminals and not self.nonterminals and not self.rules:
            detail = "expected at least one goal, rule and terminal action, found an empty library"
            raise LibraryFieldError("library", detail)
        seen: dict[str, str] = {}
        for kind in ("terminals", "nonterminals"):
            for k, s in enumerate(getattr(self, kind)):
                if not isinstance(s, str) or not s.strip():
                    raise LibraryFieldError(f"{kind}[{k}]", f"expected a non-empty symbol name, found {s!r}")
                if s in seen:
                    detail = f"duplicate name {s!r} (already declared in {seen[s]})"
                    raise LibraryFieldError(f"{kind}[{k}]", detail, symbols=(s,))
                seen[s] = kind
        if not self.goals:
            raise LibraryFieldError("goals", "expected at least one goal, found none")
        if not self.terminals:
            raise LibraryFieldError("terminals", "expected at least one terminal action, found none")
        nts = set(self.nonterminals)
        gs: set[str] = set()
        for k, g in enumerate(self.goals):
            if g in gs:
                raise LibraryFieldError(f"goals[{k}]", f"duplicate goal {g!r}", symbols=(g,))
            gs.add(g)
            if g not in nts:
                what = "a terminal action" if g in seen else "undefined"
                raise LibraryFieldError(f"goals[{k}]", f"expected a non-terminal, found {g!r} ({what})", symbols=(g,))
        for r, rule in enumerate(self.rules):
            rule.check(f"rules[{r}]")
            if rule.lhs not in nts:
                if rule.lhs in seen:
                    detail = f"expected a non-terminal, found terminal action {rule.lhs!r} (terminals have no rules)"
                else:
                    detail = f"undefined symbol {rule.lhs!r} (expected a declared non-terminal)"
                raise LibraryFieldError(f"rules[{r}].lhs", detail, symbols=(rule.lhs,))
            for c, child in enumerate(rule.children):
                if child not in seen:
                    detail = f"undefined symbol {child!r} in the rule for {rule.lhs!r}"
                    raise LibraryFieldError(f"rules[{r}].children[{c}]", detail, symbols=(child,))
        by_lhs: dict[str, list[int]] = {}
        for r, rule in enumerate(self.rules):
            by_lhs.setdefault(rule.lhs, []).append(r)
        for nt in self.nonterminals:
            if nt not in by_lhs:
                detail = f"{nt!r} has no rule (expected at least one rule 'α → S' for it)"
                raise LibraryFieldError("nonterminals", detail, symbols=(nt,))
        self._normalise_decisions(by_lhs)
        self._normalise_priors()
        recursion.check_way_out(self.terminals, self.nonterminals, self.rules, by_lhs)
        for w in recursion.growth_warnings(self.recursive_components, self.rules_for):
            warnings.warn(w, stacklevel=4)
        self.noise.check(self.terminals)
        n = self.noise
        noisy = (n.mislabeled > 0 or n.extraneous > 0 or any(s.mislabeled > 0 or s.extraneous > 0 for _, s in n.overrides))
        mislabeled = n.mislabeled > 0 or any(s.mislabeled > 0 for _, s in n.overrides)
        size.check_size(
            self.terminals,
            self.nonterminals,
            self.goals,
            self.rules,
            self.rules_for,
            self.recursive_components,
            noisy=noisy,
            mislabeled=mislabeled,
        )
        self._check_options(seen)
        self._warn_unreachable(by_lhs)

    def _normalise_decisions(self, by_lhs: Mapping[str, list[int]]) -> None:
        """Decision model: normalise the probabilities of each left-hand side."""
        rules = list(self.rules)
        for lhs, idxs in by_lhs.items():
            ps = [rules[i].probability for i in idxs]
            if all(p is None for p in ps):
                vals = [1.0 / len(idxs)] * len(idxs)
            else:
                if any(p is None for p in ps):
                    bad = idxs[[p is None for p in ps].index(True)]
                    detail = f"expected a probability, since other rules for {lhs!r} have one; found none"
                    raise LibraryFieldError(f"rules[{bad}].probability", detail, symbols=(lhs,))
                fs = [float(p) for p in ps if p is not None]
                shares, total = normalised(fs)
                if total <= 0:
                    detail = f"the decision probabilities of {lhs!r} are all zero (expected a positive sum)"
                    raise LibraryFieldError(f"rules[{idxs[0]}].probability", detail, symbols=(lhs,))
                if abs(total - 1.0) > 1e-6:
                    warnings.warn(
                        PlanLibraryWarning(
                            f"rules for {lhs!r}: decision probabilities sum to {_shown_sum(total)}, normalised to 1",
                            symbols=(lhs,),
                        ),
                        stacklevel=5,
                    )
                # values that already sum to 1 (up to rounding) are kept as given, so that normalising is
                # idempotent and a library written to a file and read back is equal to the original
                vals = shares if abs(total - 1.0) > 1e-12 else fs
            for i, v in zip(idxs, vals, strict=True):
                if rules[i].probability != v:
                    rules[i] = Rule(rules[i].lhs, rules[i].children, rules[i].order, v, rules[i].label)
        object.__setattr__(self, "rules", tuple(rules))

    def _normalise_priors(self) -> None:
        if self.goal_priors is None:
            pri = tuple(1.0 / len(self.goals) for _ in self.goals)
        else:
            pri = tuple(float(p) for p in self.goal_priors)
            if len(pri) != len(self.goals):
                detail = f"expected {len(self.goals)} values (one per goal), found {len(pri)}"
                raise LibraryFieldError("goal_priors", detail)
            for k, p in enumerate(pri):
                if not math.isfinite(p) or p < 0:
                    raise LibraryFieldError(f"goals[{k}].prior", f"expected a number >= 0, found {p}")
            shares, total = normalised(pri)
            if total <= 0:
                raise LibraryFieldError("goals", "the goal priors are all zero (expected a positive sum)")
            if abs(total - 1.0) > 1e-6:
                warnings.warn(
                    PlanLibraryWarning(f"goal priors sum to {_shown_sum(total)}, normalised to 1", field="goals"),
                    stacklevel=5,
                )
            if abs(total - 1.0) > 1e-12:  # idempotent, as for the decision probabilities
                pri = tuple(shares)
        object.__setattr__(self, "goal_priors", pri)

    def _check_options(self, declared: Mapping[str, str]) -> None:
        if not isinstance(self.after_end, int | float) or not 0.0 <= float(self.after_end) <= 1.0:
            raise LibraryFieldError("after_end", f"expected a probability in [0, 1], found {self.after_end!r}")
        if self.mode not in MODES:
            detail = f"expected one of {', '.join(map(repr, MODES))}, found {self.mode!r}"
            raise LibraryFieldError("mode", detail)
        for k, d in enumerate(self.distractors):
            if declared.get(d) != "terminals":
                detail = f"expected a terminal action of the library, found {d!r}"
                raise LibraryFieldError(f"distractors[{k}]", detail, symbols=(d,))

    def _warn_unreachable(self, by_lhs: Mapping[str, list[int]]) -> None:
        reach = set(self.goals)
        stack = list(self.goals)
        while stack:
            sym = stack.pop()
            for i in by_lhs.get(sym, []):
                for child_sym in self.rules[i].children:
                    if child_sym not in reach:
                        reach.add(child_sym)
                        stack.append(child_sym)
        # a terminal named as a distractor or in an explicit extraneous distribution is an object the observer
        # may see although no plan uses it, not an unreachable symbol
        distractors = {s for s, p in (self.noise.extraneous_distribution or ()) if p > 0} | set(self.distractors)
        unreachable = [u for u in (*self.nonterminals, *self.terminals) if u not in reach and u not in distractors]
        if unreachable:
            warnings.warn(
                PlanLibraryWarning(
                    f"symbols unreachable from any goal: {', '.join(unreachable)}", symbols=tuple(unreachable)
                ),
                stacklevel=5,
            )

    # -- queries --------------------------------------------------------------------------------
    @cached_property
    def _rules_by_lhs(self) -> Mapping[str, tuple[Rule, ...]]:
        out: dict[str, list[Rule]] = {}
        for rule in self.rules:
            out.setdefault(rule.lhs, []).append(rule)
        return {k: tuple(v) for k, v in out.items()}

    def rules_for(self, symbol: str) -> tuple[Rule, ...]:
        """The OR alternatives of ``symbol`` (empty for a terminal)."""
        return self._rules_by_lhs.get(symbol, ())

    def is_terminal(self, symbol: str) -> bool:
        return symbol in self._terminal_set

    @cached_property
    def _terminal_set(self) -> frozenset[str]:
        return frozenset(self.terminals)

    @cached_property
    def terminal_index(self) -> Mapping[str, int]:
        return {s: i for i, s in enumerate(self.terminals)}

    def prior(self, goal: str) -> float:
        assert self.goal_priors is not None
        return self.goal_priors[self.goals.index(goal)]

    @cached_property
    def is_recursive(self) -> bool:
        """True when some symbol can derive itself (loops such as "stir again"); linear in the library size."""
        return bool(self.recursive_components)

    @cached_property
    def recursive_symbols(self) -> frozenset[str]:
        """The non-terminals on a derivation cycle."""
        return frozenset(s for comp in self.recursive_components for s in comp)

    @cached_property
    def recursive_components(self) -> tuple[tuple[str, ...], ...]:
        """Sets of mutually recursive non-terminals, each in declaration order (:mod:`parc.plan.recursion`)."""
        return recursion.recursive_components(self.nonterminals, self.rules_for)

    def action_signatures(self) -> dict[str, ActionSignature]:
        """Each terminal parsed as ``Name(arg, …)``."""
        return {t: parse_action(t) for t in self.terminals}

    def with_noise(self, noise: NoiseModel) -> PlanLibrary:
        """The same library with another noise model."""
        return dataclasses.replace(self, noise=noise)

    def __hash__(self) -> int:
        return hash(
            (
                self.terminals,
                self.nonterminals,
                self.goals,
                self.rules,
                self.goal_priors,
                self.noise,
                self.after_end,
                self.mode,
                self.distractors,
            )
        )

    def summary(self) -> str:
        """A human-readable multi-line description."""
        lines = [
            f"plan library {self.name or '(unnamed)'}: {len(self.goals)} goals, {len(self.nonterminals)} non-terminals, "
            f"{len(self.terminals)} terminal actions, {len(self.rules)} rules",
        ]
        if self.description:
            lines.append(self.description)
        assert self.goal_priors is not None
        lines.append("goals: " + ", ".join(f"{g} ({p:.3g})" for g, p in zip(self.goals, self.goal_priors, strict=True)))
        lines.append("terminals: " + ", ".join(self.terminals))
        lines.append(f"noise: {self.noise.describe()}")
        if self.distractors:
            lines.append("distractors: " + ", ".join(self.distractors))
        if (self.after_end, self.mode) != (0.01, "authors"):
            lines.append(f"execution: mode {self.mode}, after_end {self.after_end:g}")
        lines.append("rules:")
        for rule in self.rules:
            lines.append(f"  {rule.lhs} -> {format_body(rule)}   [p={rule.probability:.3g}]")
        return "\n".join(lines)


def format_body(rule: Rule) -> str:
    """Rule body in the paper's notation (``a, b`` / ``<a, b>, c``), with ``order`` pairs when it has none."""
    text, pairs = _format_body(rule.children, rule.order)
    return text + (" order " + ", ".join(f"{i}<{j}" for i, j in pairs) if pairs else "")


def _shown_sum(total: float) -> str:
    return f"{total:g}" if math.isfinite(total) else "more than the largest float (1.8e308)"


def uniform(symbols: Sequence[str]) -> dict[str, float]:
    return {s: 1.0 / len(symbols) for s in symbols} if symbols else {}
