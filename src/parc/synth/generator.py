"""Random plan libraries from the literature's parameters (seeded).

``family="massardi"`` — the generator of Massardi, Gravel and Beaudry (ICAPS 2019), also used for the
PARC paper's experiment 2:

- levels: the root (which chooses a goal), ``n_goals`` goals, ``depth - 3`` levels of ``n_actions``
  sub-goals each, and ``n_actions`` terminal actions. ``depth`` counts the root, goal, sub-goal and action
  levels, as the papers do: ``depth=4`` has one sub-goal level and plans of ``and_branching ** 2`` (9)
  actions; ``depth=3`` has goals directly over actions;
- every goal and sub-goal gets ``or_branching`` rules (OR alternatives, uniform decision model); each rule
  has ``and_branching`` children drawn uniformly **with replacement** from the next level;
- every pair of children ``i < j`` of a rule is ordered (``i`` before ``j``) with probability
  ``order_probability`` (1/3 in the papers).

Children drawn with replacement leave some sub-goals (and actions) unused; the unreachable sub-goals and
their rules are dropped (this does not change any plan's probability). Actions no plan uses stay in the
library (``n_actions`` is the observation alphabet, as in the papers) and are declared observable
distractors by an explicit uniform ``extraneous_distribution`` — the same law as the default one — so the
library validates without an unreachable-symbol warning, also when written and read back. With
``keep_unused_actions=False`` they are dropped instead.

``family="alternating"`` — the alternating AND/OR trees of the SLIM/PHATT (DOPLAR-style) benchmarks: each
goal is an AND node (one rule with ``and_branching`` children, sibling pairs ordered with
``order_probability``), its children are OR nodes (``or_branching`` rules with one child each), then AND
nodes again, and so on; the last level of non-terminals chooses among terminal actions drawn uniformly
with replacement from ``n_actions``. Non-terminals are not shared (each node is a fresh symbol). With an
even ``depth`` (4, 6, …) the leaves are ORs over terminals, as in those benchmarks.

Names: goals ``G0``…, sub-goals ``S0``… (``S<level>_<k>`` with several levels; ``And…``/``Or…`` in the
alternating family), actions ``a0``….

>>> lib = generate_preset("paper-exp2", seed=0)
>>> len(lib.goals), len(lib.rules_for("G0")), [len(r.children) for r in lib.rules_for("G0")]
(5, 2, [3, 3])
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np

from parc.errors import ConfigError
from parc.plan.library import PlanLibrary, PlanLibraryWarning, Rule
from parc.plan.noise import NoiseModel

__all__ = ["PRESETS", "Family", "GeneratorParams", "generate_library", "generate_preset"]

Family = Literal["massardi", "alternating"]


@dataclass(frozen=True)
class GeneratorParams:
    """The parameters of :func:`generate_library` (a preset is one of these)."""

    n_actions: int
    n_goals: int
    depth: int = 4
    and_branching: int = 3
    or_branching: int = 2
    order_probability: float = 1 / 3
    family: Family = "massardi"
    noise: NoiseModel = field(default_factory=NoiseModel)
    keep_unused_actions: bool = True

    def describe(self) -> str:
        return (
            f"{self.family}, {self.n_actions} actions, {self.n_goals} goals, depth {self.depth}, "
            f"AND {self.and_branching}, OR {self.or_branching}, ordering {self.order_probability:.3g}"
            + ("" if self.noise.is_clean else f", noise {self.noise.describe()}")
        )


#: Named parameter sets; each is also an example library name (seed 0) for :func:`parc.corpus.load_library`.
PRESETS: dict[str, GeneratorParams] = {
    # PARC paper, experiment 2: "five low-level actions, five goals, a depth of 4, a branching factor of 3
    # for AND rules, 2 for OR rules and a partial order at 33 %", with the experiment's noise
    "paper-exp2": GeneratorParams(
        5, 5, 4, 3, 2, 1 / 3, "massardi", NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
    ),
    # the size the PARC authors' experiment-2 library was generated with (then collapsed to 5 colours)
    "paper-exp2-size10": GeneratorParams(10, 5, 4, 3, 2, 1 / 3, "massardi"),
    # Massardi et al. (ICAPS 2019): 100 actions, 5 goals, depth 4, AND 3, OR 2, 33 % ordering
    "icaps-100": GeneratorParams(100, 5, 4, 3, 2, 1 / 3, "massardi"),
    # the SLIM/PHATT-style alternating AND/OR trees: goal AND, OR, AND, OR over terminals
    "alternating-6": GeneratorParams(10, 5, 6, 3, 2, 1 / 3, "alternating"),
}


def _rng(seed: int | np.random.Generator | None) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _order(rng: np.random.Generator, n: int, p: float) -> tuple[tuple[int, int], ...]:
    return tuple((i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < p)


def _check(n_actions: int, n_goals: int, depth: int, and_b: int, or_b: int, p: float, family: str) -> None:
    for name, v, lo in (
        ("n_actions", n_actions, 1),
        ("n_goals", n_goals, 1),
        ("depth", depth, 3),
        ("and_branching", and_b, 1),
        ("or_branching", or_b, 1),
    ):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            msg = f"generate_library: {name}: expected an integer >= {lo}, found {v!r}"
            raise ConfigError(msg)
    if not 0.0 <= p <= 1.0:
        msg = f"generate_library: order_probability: expected a probability in [0, 1], found {p!r}"
        raise ConfigError(msg)
    if family not in ("massardi", "alternating"):
        msg = f"generate_library: family: expected 'massardi' or 'alternating', found {family!r}"
        raise ConfigError(msg)
    if and_b > MAX_AND_BRANCHING:
        msg = f"generate_library: and_branching: expected at most {MAX_AND_BRANCHING} children per rule, found {and_b}"
        raise ConfigError(msg)
    size = _size(n_actions, n_goals, depth, and_b, or_b, family)
    if size > MAX_GENERATED_SYMBOLS:
        msg = (
            f"generate_library: the library would hold more than {MAX_GENERATED_SYMBOLS:,} rule children "
            f"(n_actions={n_actions}, n_goals={n_goals}, depth={depth}, and_branching={and_b}, "
            f"or_branching={or_b}); expected a smaller library"
        )
        raise ConfigError(msg)


#: Bounds of :func:`generate_library` (a larger request would run for hours or exhaust memory).
MAX_AND_BRANCHING = 64
MAX_GENERATED_SYMBOLS = 2_000_000


def _size(n_actions: int, n_goals: int, depth: int, and_b: int, or_b: int, family: str) -> int:
    """Rule children the library would hold (stops counting past :data:`MAX_GENERATED_SYMBOLS`)."""
    if family == "massardi":
        return (n_goals + max(depth - 3, 0) * n_actions) * or_b * and_b
    total, frontier = 0, n_goals
    for lvl in range(depth - 2):
        frontier_children = frontier * (and_b if lvl % 2 == 0 else or_b)
        total += frontier_children
        frontier = frontier_children
        if total > MAX_GENERATED_SYMBOLS:
            break
    return total


def generate_library(
    *,
    n_actions: int,
    n_goals: int,
    depth: int = 4,
    and_branching: int = 3,
    or_branching: int = 2,
    order_probability: float = 1 / 3,
    family: Family = "massardi",
    seed: int | np.random.Generator | None = None,
    noise: NoiseModel | None = None,
    keep_unused_actions: bool = True,
    name: str = "",
) -> PlanLibrary:
    """A random plan library (see the module docstring for the two families); validated, no warnings."""
    _check(n_actions, n_goals, depth, and_branching, or_branching, order_probability, family)
    rng = _rng(seed)
    actions = [f"a{k}" for k in range(n_actions)]
    goals = [f"G{k}" for k in range(n_goals)]
    rules: list[Rule] = []
    nonterminals: list[str] = list(goals)
    if family == "massardi":
        n_sub = depth - 3
        levels: list[list[str]] = [goals]
        for lvl in range(n_sub):
            levels.append([f"S{k}" if n_sub == 1 else f"S{lvl + 1}_{k}" for k in range(n_actions)])
        levels.append(actions)
        for lvl in range(len(levels) - 1):
            below = levels[lvl + 1]
            for sym in levels[lvl]:
                for _ in range(or_branching):
                    kids = tuple(below[int(i)] for i in rng.integers(0, len(below), size=and_branching))
                    rules.append(Rule(sym, kids, _order(rng, and_branching, order_probability)))
        nonterminals.extend(s for lvl in levels[1:-1] for s in lvl)
    else:
        counter = {"And": 0, "Or": 0}

        def fresh(kind: str) -> str:
            counter[kind] += 1
            return f"{kind}{counter[kind] - 1}"

        # breadth-first so that rules come grouped level by level; levels: goal = 1 … depth - 2
        frontier: list[tuple[str, str]] = [(g, "and") for g in goals]
        internal = depth - 2
        by_sym: dict[str, list[Rule]] = {}
        order_syms: list[str] = []
        for lvl in range(1, internal + 1):
            last = lvl == internal
            nxt: list[tuple[str, str]] = []
            for sym, kind in frontier:
                order_syms.append(sym)
                if kind == "and":
                    if last:
                        kids = tuple(actions[int(i)] for i in rng.integers(0, n_actions, size=and_branching))
                    else:
                        kids = tuple(fresh("Or") for _ in range(and_branching))
                        nxt.extend((k, "or") for k in kids)
                    by_sym[sym] = [Rule(sym, kids, _order(rng, and_branching, order_probability))]
                else:
                    alts = []
                    for _ in range(or_branching):
                        if last:
                            child = actions[int(rng.integers(0, n_actions))]
                        else:
                            child = fresh("And")
                            nxt.append((child, "and"))
                        alts.append(Rule(sym, (child,)))
                    by_sym[sym] = alts
            frontier = nxt
        nonterminals = order_syms
        rules = [r for s in order_syms for r in by_sym[s]]
    # drop what no goal reaches (children drawn with replacement)
    reach, stack = set(goals), list(goals)
    by_lhs: dict[str, list[Rule]] = {}
    for r in rules:
        by_lhs.setdefault(r.lhs, []).append(r)
    while stack:
        s = stack.pop()
        for r in by_lhs.get(s, ()):
            for c in r.children:
                if c not in reach:
                    reach.add(c)
                    stack.append(c)
    nonterminals = [s for s in nonterminals if s in reach]
    rules = [r for r in rules if r.lhs in reach]
    terminals = actions if keep_unused_actions else [a for a in actions if a in reach]
    if not name:
        name = f"generated-{family}"
    description = (
        f"generated ({family}): {n_actions} actions, {n_goals} goals, depth {depth}, AND {and_branching}, "
        f"OR {or_branching}, ordering {order_probability:.6g}"
        + (f", seed {seed}" if isinstance(seed, int) and not isinstance(seed, bool) else "")
    )
    nm = noise if noise is not None else NoiseModel()
    unused = [a for a in terminals if a not in reach]
    if unused and nm.extraneous_distribution is None:
        # declare the unused actions as distractors: an explicit uniform extraneous distribution is the same
        # law as the default one, and it tells validation that these actions are observable on purpose
        nm = NoiseModel(nm.mislabeled, nm.missing, nm.extraneous, dict.fromkeys(terminals, 1.0), nm.overrides)
    with warnings.catch_warnings():
        # unused actions with a user-given extraneous distribution that omits them are kept on purpose
        warnings.simplefilter("ignore", PlanLibraryWarning)
        return PlanLibrary(
            terminals=tuple(terminals),
            nonterminals=tuple(nonterminals),
            goals=tuple(goals),
            rules=tuple(rules),
            noise=nm,
            name=name,
            description=description,
        )


def generate_preset(preset: str, *, seed: int | np.random.Generator | None = 0, **overrides: object) -> PlanLibrary:
    """A library from a named preset (:data:`PRESETS`); keyword overrides replace preset parameters."""
    if preset not in PRESETS:
        msg = f"unknown generator preset {preset!r} (expected one of: {', '.join(PRESETS)})"
        raise ConfigError(msg)
    base = PRESETS[preset]
    params = {f.name: getattr(base, f.name) for f in fields(base)} | overrides
    return generate_library(seed=seed, name=preset, **params)  # type: ignore[arg-type]
