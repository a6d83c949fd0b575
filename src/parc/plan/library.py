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

import math
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

from parc.errors import PlanLibraryError
from parc.plan.noise import NoiseModel

__all__ = [
    "ActionSignature",
    "PlanLibrary",
    "PlanLibraryWarning",
    "Rule",
    "parse_action",
]

_ACTION_RE = re.compile(r"^\s*([A-Za-z_][\w.\-]*)\s*(?:\(\s*(.*?)\s*\))?\s*$")


class PlanLibraryWarning(UserWarning):
    """A plan library problem that is not fatal (normalised probabilities, unreachable symbols)."""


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
            msg = f"{where}.lhs: expected a non-terminal name, found an empty string"
            raise PlanLibraryError(msg)
        if not self.children:
            msg = f"{where}.children: expected at least one child for {self.lhs!r}, found none"
            raise PlanLibraryError(msg)
        n = len(self.children)
        for k, (i, j) in enumerate(self.order):
            if not (0 <= i < n and 0 <= j < n):
                msg = f"{where}.order[{k}]: expected child indices in 0..{n - 1} for {self.lhs!r}, found ({i}, {j})"
                raise PlanLibraryError(msg)
            if i == j:
                msg = f"{where}.order[{k}]: a child cannot precede itself, found ({i}, {j})"
                raise PlanLibraryError(msg)
        if _has_cycle(n, self.order):
            msg = f"{where}.order: expected an acyclic partial order for {self.lhs!r}, found a cycle in {list(self.order)}"
            raise PlanLibraryError(msg)
        p = self.probability
        if p is not None and (not math.isfinite(p) or p < 0):
            msg = f"{where}.probability: expected a finite number >= 0, found {p}"
            raise PlanLibraryError(msg)

    def predecessors(self, j: int) -> tuple[int, ...]:
        """Children that must be finished before child ``j`` can start."""
        return tuple(i for i, k in self.order if k == j)

    def is_ordered(self, i: int, j: int) -> bool:
        """True when ``(i, j)`` is in the transitive closure of the order."""
        return (i, j) in self.closure

    @cached_property
    def closure(self) -> frozenset[tuple[int, int]]:
        reach = {(i, j) for i, j in self.order}
        changed = True
        while changed:
            changed = False
            for i, j in list(reach):
                for k, m in list(reach):
                    if j == k and (i, m) not in reach:
                        reach.add((i, m))
                        changed = True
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

    Build it directly, with :func:`parc.plan.io.load_library` from YAML, or from a named example with
    :func:`parc.plan.examples.load_example`. Decision probabilities are normalised per non-terminal and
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

    def __post_init__(self) -> None:
        for attr in ("terminals", "nonterminals", "goals", "rules"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        self._validate()

    # -- validation -----------------------------------------------------------------------------
    def _validate(self) -> None:
        if not self.terminals and not self.nonterminals and not self.rules:
            msg = "library: expected at least one goal, rule and terminal action, found an empty library"
            raise PlanLibraryError(msg)
        seen: dict[str, str] = {}
        for kind in ("terminals", "nonterminals"):
            for k, s in enumerate(getattr(self, kind)):
                if not isinstance(s, str) or not s.strip():
                    msg = f"{kind}[{k}]: expected a non-empty symbol name, found {s!r}"
                    raise PlanLibraryError(msg)
                if s in seen:
                    msg = f"{kind}[{k}]: duplicate name {s!r} (already declared in {seen[s]})"
                    raise PlanLibraryError(msg)
                seen[s] = kind
        if not self.goals:
            msg = "goals: expected at least one goal, found none"
            raise PlanLibraryError(msg)
        if not self.terminals:
            msg = "terminals: expected at least one terminal action, found none"
            raise PlanLibraryError(msg)
        nts = set(self.nonterminals)
        gs: set[str] = set()
        for k, g in enumerate(self.goals):
            if g in gs:
                msg = f"goals[{k}]: duplicate goal {g!r}"
                raise PlanLibraryError(msg)
            gs.add(g)
            if g not in nts:
                what = "a terminal action" if g in seen else "undefined"
                msg = f"goals[{k}]: expected a non-terminal, found {g!r} ({what})"
                raise PlanLibraryError(msg)
        symbols = set(seen)
        for r, rule in enumerate(self.rules):
            rule.check(f"rules[{r}]")
            if rule.lhs not in nts:
                if rule.lhs in seen:
                    msg = f"rules[{r}].lhs: expected a non-terminal, found terminal action {rule.lhs!r} (terminals have no rules)"
                else:
                    msg = f"rules[{r}].lhs: undefined symbol {rule.lhs!r} (expected a declared non-terminal)"
                raise PlanLibraryError(msg)
            for c, child in enumerate(rule.children):
                if child not in symbols:
                    msg = f"rules[{r}].children[{c}]: undefined symbol {child!r} in the rule for {rule.lhs!r}"
                    raise PlanLibraryError(msg)
        by_lhs: dict[str, list[int]] = {}
        for r, rule in enumerate(self.rules):
            by_lhs.setdefault(rule.lhs, []).append(r)
        for nt in self.nonterminals:
            if nt not in by_lhs:
                msg = f"nonterminals: {nt!r} has no rule (expected at least one rule 'α → S' for it)"
                raise PlanLibraryError(msg)
        # decision model: normalise per lhs
        rules = list(self.rules)
        for lhs, idxs in by_lhs.items():
            ps = [rules[i].probability for i in idxs]
            if all(p is None for p in ps):
                vals = [1.0 / len(idxs)] * len(idxs)
            else:
                if any(p is None for p in ps):
                    bad = idxs[[p is None for p in ps].index(True)]
                    msg = f"rules[{bad}].probability: expected a probability, since other rules for {lhs!r} have one; found none"
                    raise PlanLibraryError(msg)
                fs = [float(p) for p in ps if p is not None]
                total = sum(fs)
                if total <= 0:
                    msg = f"rules[{idxs[0]}].probability: the decision probabilities of {lhs!r} are all zero (expected a positive sum)"
                    raise PlanLibraryError(msg)
                if abs(total - 1.0) > 1e-6:
                    warnings.warn(
                        f"rules for {lhs!r}: decision probabilities sum to {total:g}, normalised to 1",
                        PlanLibraryWarning,
                        stacklevel=4,
                    )
                # values that already sum to 1 (up to rounding) are kept as given, so that normalising is
                # idempotent and a library written to a file and read back is equal to the original
                vals = [f / total for f in fs] if abs(total - 1.0) > 1e-12 else fs
            for i, v in zip(idxs, vals, strict=True):
                if rules[i].probability != v:
                    rules[i] = Rule(rules[i].lhs, rules[i].children, rules[i].order, v, rules[i].label)
        object.__setattr__(self, "rules", tuple(rules))
        # goal priors
        if self.goal_priors is None:
            pri = tuple(1.0 / len(self.goals) for _ in self.goals)
        else:
            pri = tuple(float(p) for p in self.goal_priors)
            if len(pri) != len(self.goals):
                msg = f"goal_priors: expected {len(self.goals)} values (one per goal), found {len(pri)}"
                raise PlanLibraryError(msg)
            for k, p in enumerate(pri):
                if not math.isfinite(p) or p < 0:
                    msg = f"goals[{k}].prior: expected a number >= 0, found {p}"
                    raise PlanLibraryError(msg)
            total = sum(pri)
            if total <= 0:
                msg = "goals: the goal priors are all zero (expected a positive sum)"
                raise PlanLibraryError(msg)
            if abs(total - 1.0) > 1e-6:
                warnings.warn(
                    f"goal priors sum to {total:g}, normalised to 1",
                    PlanLibraryWarning,
                    stacklevel=4,
                )
            if abs(total - 1.0) > 1e-12:  # idempotent, as for the decision probabilities
                pri = tuple(p / total for p in pri)
        object.__setattr__(self, "goal_priors", pri)
        # recursion needs a way out: every non-terminal must derive a finite plan
        productive = set(self.terminals)
        changed = True
        while changed:
            changed = False
            for rule in self.rules:
                if rule.lhs not in productive and all(c in productive for c in rule.children):
                    productive.add(rule.lhs)
                    changed = True
        stuck = [nt for nt in self.nonterminals if nt not in productive]
        if stuck:
            msg = (
                f"rules: recursion with no way out for {', '.join(map(repr, stuck))} "
                "(expected every recursive symbol to have an alternative that terminates)"
            )
            raise PlanLibraryError(msg)
        self.noise.check(self.terminals)
        # unreachable symbols are a warning
        reach = set(self.goals)
        stack = list(self.goals)
        while stack:
            sym = stack.pop()
            for i in by_lhs.get(sym, []):
                for child_sym in self.rules[i].children:
                    if child_sym not in reach:
                        reach.add(child_sym)
                        stack.append(child_sym)
        # a terminal named in an explicit extraneous distribution is a declared distractor (an object the
        # observer may see although no plan uses it), not an unreachable symbol
        distractors = {s for s, p in (self.noise.extraneous_distribution or ()) if p > 0}
        unreachable = [u for u in (*self.nonterminals, *self.terminals) if u not in reach and u not in distractors]
        if unreachable:
            warnings.warn(
                f"symbols unreachable from any goal: {', '.join(unreachable)}",
                PlanLibraryWarning,
                stacklevel=4,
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
        """True when some symbol can derive itself (loops such as "stir again")."""
        graph = {
            nt: {c for r in self.rules_for(nt) for c in r.children if c in self.nonterminals}
            for nt in self.nonterminals
        }
        for start in self.nonterminals:
            stack, seen = list(graph[start]), set()
            while stack:
                s = stack.pop()
                if s == start:
                    return True
                if s not in seen:
                    seen.add(s)
                    stack.extend(graph[s])
        return False

    def action_signatures(self) -> dict[str, ActionSignature]:
        """Each terminal parsed as ``Name(arg, …)``."""
        return {t: parse_action(t) for t in self.terminals}

    def with_noise(self, noise: NoiseModel) -> PlanLibrary:
        """The same library with another noise model."""
        return PlanLibrary(
            self.terminals,
            self.nonterminals,
            self.goals,
            self.rules,
            self.goal_priors,
            noise,
            self.name,
            self.description,
        )

    def __hash__(self) -> int:
        return hash(
            (
                self.terminals,
                self.nonterminals,
                self.goals,
                self.rules,
                self.goal_priors,
                self.noise,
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
        lines.append("rules:")
        for rule in self.rules:
            lines.append(f"  {rule.lhs} -> {format_body(rule)}   [p={rule.probability:.3g}]")
        return "\n".join(lines)


def format_body(rule: Rule) -> str:
    """Rule body in the paper's notation when it has one (``a, b`` / ``<a, b>``), else with ``order``."""
    kids = ", ".join(rule.children)
    if len(rule.children) == 1 or (rule.is_sequence() and len(rule.order) == len(rule.children) - 1):
        return kids
    if rule.is_unordered():
        return f"<{kids}>"
    pairs = ", ".join(f"{i}<{j}" for i, j in rule.order)
    return f"<{kids}> order {pairs}"


def uniform(symbols: Sequence[str]) -> dict[str, float]:
    return {s: 1.0 / len(symbols) for s in symbols} if symbols else {}
