"""How big running a plan library can get, estimated before anything is expanded (linear in the library size).

A small file can stand for an enormous computation: ``((a{20}){20}){20}`` is a plan of 8,000 steps, a body of
5,000 items in any order has 5,000 next actions from each of its 2^5,000 states (each a 5,000-wide node), a goal
repeated inside its own body (``G0{1,3}`` as a body of ``G0``) branches three ways at each of the recursion
bound's levels. Every recognizer, the sampler and the simulator expand such plans step by step, so the
library is refused at validation when one of these estimates is over its limit
(:class:`~parc.plan.problems.LibraryFieldError` naming the rule's symbol, so the message has its line):

- :func:`longest_plan`: the most terminal actions one plan can have without recursion (a recursive
  alternative counts once); at most :data:`MAX_PLAN_STEPS`;
- :func:`step_width`: an upper bound on the next-step alternatives of one execution state (the widest layer of
  each rule's order, summed over the OR alternatives, recursion unrolled ``max_recursion`` times as the
  execution model does); at most :data:`MAX_STEP_WIDTH`, and its product with the widest rule (the size of
  the node each alternative copies) at most :data:`MAX_STEP_CELLS`;
- the confusion and extraneous distributions of a noisy library are tables over the terminals: with extraneous
  noise at most :data:`MAX_NOISY_TERMINALS` terminals, with mislabeled noise (the recognizers' confusion
  tables, square in the terminals) at most :data:`MAX_MISLABELED_TERMINALS`; any library at most
  :data:`MAX_TERMINALS`.

The limits are far above hand-written libraries (the shipped ones: plans of at most 30 steps, widths under 40,
tens of terminals) and keep one step of any recognizer within a few hundred megabytes. They were set (issue 22,
round 2) from measured costs so that building the recognizers and the sampler of a library at a limit takes a
few CPU seconds, not minutes: 4,000 terminals with mislabeled noise took 65 CPU s and 3.3 GB to recognize and
54 s to sample (1,000: 4.7 s, 250 MB); a 500-item any-order body 11 s and 1.1 GB to sample (250 items: 2.4 s);
10^5 clean terminals 18 s to recognize (3·10^4: 5 s).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

from parc.plan.problems import LibraryFieldError

__all__ = [
    "MAX_MISLABELED_TERMINALS",
    "MAX_NOISY_TERMINALS",
    "MAX_PLAN_STEPS",
    "MAX_RECURSIVE_WIDTH",
    "MAX_STEP_CELLS",
    "MAX_STEP_WIDTH",
    "MAX_TERMINALS",
    "check_size",
    "longest_plan",
    "step_width",
]

#: Most terminal actions in one plan (without recursion); the sampler's bound with recursion is 10,000.
MAX_PLAN_STEPS = 2_000
#: Most next-step alternatives from one execution state.
MAX_STEP_WIDTH = 20_000
#: Most next-step alternatives from one state when recursion contributes to them: a recursion that branches
#: (a goal repeated inside its own body, ``G0{1,3}``) multiplies them at each of the ``max_recursion`` levels.
MAX_RECURSIVE_WIDTH = 1_000
#: Most (alternative × node width) cells one step may build (a 250-item any-order body is 62,500).
MAX_STEP_CELLS = 62_500
#: Most terminal actions of a library with extraneous noise (the extraneous distribution is a table over them).
MAX_NOISY_TERMINALS = 4_000
#: Most terminal actions of a library with mislabeled noise (the confusion tables are square in them).
MAX_MISLABELED_TERMINALS = 1_000
#: Most terminal actions of any library (every recognizer builds per-terminal tables).
MAX_TERMINALS = 30_000

_CAP = 1e30


class Rule(Protocol):
    @property
    def lhs(self) -> str: ...

    @property
    def children(self) -> tuple[str, ...]: ...

    @property
    def order(self) -> tuple[tuple[int, int], ...]: ...


def _layers(rule: Rule) -> list[list[int]]:
    """The children of a rule grouped by their longest chain of predecessors (the blocks of ``<a, b>, c``)."""
    n = len(rule.children)
    preds: list[list[int]] = [[] for _ in range(n)]
    succ: list[list[int]] = [[] for _ in range(n)]
    indeg = [0] * n
    for i, j in rule.order:
        preds[j].append(i)
        succ[i].append(j)
        indeg[j] += 1
    level = [0] * n
    queue = [k for k in range(n) if indeg[k] == 0]
    while queue:
        k = queue.pop()
        for j in succ[k]:
            level[j] = max(level[j], level[k] + 1)
            indeg[j] -= 1
            if indeg[j] == 0:
                queue.append(j)
    out: dict[int, list[int]] = {}
    for k in range(n):
        out.setdefault(level[k], []).append(k)
    return list(out.values())


def _fixpoint(
    nonterminals: Sequence[str],
    rules_for: Callable[[str], Sequence[Rule]],
    components: Sequence[Sequence[str]],
    rule_value: Callable[[Rule, Callable[[str], float]], float],
    combine: Callable[[list[float]], float],
    passes: int,
) -> dict[str, float]:
    """Values of every non-terminal, bottom-up; a recursive set is iterated ``passes`` times from 0."""
    value: dict[str, float] = {}
    in_comp = {s: k for k, comp in enumerate(components) for s in comp}
    nts = set(nonterminals)

    def get(sym: str) -> float:
        if sym not in nts:
            return 1.0  # a terminal action
        return value.get(sym, 0.0)

    # order: children before parents (iterative post-order), each recursive set as one block
    done: set[str] = set()
    for root in nonterminals:
        if root in done:
            continue
        stack: list[tuple[str, bool]] = [(root, False)]
        while stack:
            sym, expanded = stack.pop()
            if expanded:
                if sym in done:
                    continue
                block = components[in_comp[sym]] if sym in in_comp else (sym,)
                if any(b in done for b in block):
                    continue
                if sym not in in_comp:
                    value[sym] = min(_CAP, combine([rule_value(r, get) for r in rules_for(sym)]))
                else:
                    # Jacobi steps: one step carries a value one edge along a cycle, so len(block) steps go once
                    # round any cycle of the set; ``passes`` rounds (bounded work for huge sets)
                    work = max(1, sum(len(r.children) for b in block for r in rules_for(b)))
                    steps = max(passes, min(passes * len(block), 4_000_000 // work))
                    for _ in range(steps):
                        new = {b: min(_CAP, combine([rule_value(r, get) for r in rules_for(b)])) for b in block}
                        if all(new[b] == value.get(b, 0.0) for b in block):
                            break
                        value.update(new)
                done.update(block)
                continue
            if sym in done:
                continue
            stack.append((sym, True))
            block = components[in_comp[sym]] if sym in in_comp else (sym,)
            for b in block:
                for r in rules_for(b):
                    for c in r.children:
                        if c in nts and c not in done and c not in block:
                            stack.append((c, False))
    return value


def longest_plan(
    nonterminals: Sequence[str], rules_for: Callable[[str], Sequence[Rule]], components: Sequence[Sequence[str]]
) -> dict[str, float]:
    """The most terminal actions a plan of each non-terminal has (each recursion taken once)."""
    return _fixpoint(
        nonterminals,
        rules_for,
        components,
        lambda r, get: sum(get(c) for c in r.children),
        lambda vs: max(vs, default=0.0),
        passes=1,
    )


def step_width(
    nonterminals: Sequence[str],
    rules_for: Callable[[str], Sequence[Rule]],
    components: Sequence[Sequence[str]],
    max_recursion: int = 8,
) -> dict[str, float]:
    """An upper bound on the next-step alternatives of one execution state of each non-terminal."""
    layers: dict[int, list[list[int]]] = {}

    def rule_value(r: Rule, get: Callable[[str], float]) -> float:
        ls = layers.get(id(r))
        if ls is None:
            ls = layers[id(r)] = _layers(r)
        return max(sum(get(r.children[k]) for k in layer) for layer in ls)

    return _fixpoint(nonterminals, rules_for, components, rule_value, sum, passes=max_recursion)


def check_size(
    terminals: Sequence[str],
    nonterminals: Sequence[str],
    goals: Sequence[str],
    rules: Sequence[Rule],
    rules_for: Callable[[str], Sequence[Rule]],
    components: Sequence[Sequence[str]],
    *,
    noisy: bool,
    mislabeled: bool = False,
) -> None:
    """Raise :class:`LibraryFieldError` when a size estimate of the module docstring is over its limit.

    ``noisy``: the library has mislabeled or extraneous noise; ``mislabeled``: it has mislabeled noise."""
    if len(terminals) > MAX_TERMINALS:
        detail = (
            f"{len(terminals):,} terminal actions (expected at most {MAX_TERMINALS:,}: every recognizer builds "
            "tables over the terminals; list only the actions the goals use)"
        )
        raise LibraryFieldError("terminals", detail)
    if mislabeled and len(terminals) > MAX_MISLABELED_TERMINALS:
        detail = (
            f"{len(terminals):,} terminal actions with mislabeled noise: the confusion tables would hold "
            f"{len(terminals) ** 2:,} entries (expected at most {MAX_MISLABELED_TERMINALS:,} terminals in a library "
            "with mislabeled noise, or noise given per action with a 'confusion:' list)"
        )
        raise LibraryFieldError("terminals", detail)
    if noisy and len(terminals) > MAX_NOISY_TERMINALS:
        detail = (
            f"{len(terminals):,} terminal actions with mislabeled or extraneous noise: the noise tables would hold "
            f"{len(terminals) ** 2:,} entries (expected at most {MAX_NOISY_TERMINALS:,} terminals in a noisy library, "
            "or noise given per action with a 'confusion:' list)"
        )
        raise LibraryFieldError("terminals", detail)
    plan = longest_plan(nonterminals, rules_for, components)
    for g in goals:
        if plan.get(g, 0.0) > MAX_PLAN_STEPS:
            worst = max((s for s in nonterminals if plan.get(s, 0.0) > MAX_PLAN_STEPS), key=lambda s: -plan[s])
            detail = (
                f"a plan of {g!r} can have {_count(plan[g])} steps (every item, repetition and any-order group expanded) "
                f"(through {worst!r}: {_count(plan[worst])}; expected at most {MAX_PLAN_STEPS:,}; "
                "use fewer or smaller repetitions, or recursion with a way out)"
            )
            raise LibraryFieldError("rules", detail, symbols=(worst, g))
    width = step_width(nonterminals, rules_for, components)
    widest = max((len(r.children) for r in rules), default=1)
    recursive = {s for comp in components for s in comp}
    through = [s for s in nonterminals if s in recursive and width.get(s, 0.0) > MAX_RECURSIVE_WIDTH]
    for g in goals:
        w = width.get(g, 0.0)
        if w > MAX_STEP_WIDTH or w * widest > MAX_STEP_CELLS or (through and w > MAX_RECURSIVE_WIDTH):
            culprit = max(nonterminals, key=lambda s: (width.get(s, 0.0) <= w, width.get(s, 0.0)))
            why = (
                f"recursion through {', '.join(map(repr, through[:4]))} branches at each of its levels"
                if through
                else f"the widest rule has {widest:,} children to choose from or copy"
            )
            detail = (
                f"one execution state of {g!r} can have up to {_count(w)} next actions ({why}; expected at most "
                f"{MAX_RECURSIVE_WIDTH if through else MAX_STEP_WIDTH:,} alternatives and {MAX_STEP_CELLS:,} "
                "alternatives × children per step, "
                "which bounds the memory of every recognizer; split wide any-order groups into sub-goals, "
                "or do not repeat a goal inside its own body)"
            )
            raise LibraryFieldError("rules", detail, symbols=(*(through[:1] or [culprit]), g))


def _count(x: float) -> str:
    return f"{int(x):,}" if x < 1e15 else f"more than {1e15:,.0f}"
