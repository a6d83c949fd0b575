"""Recursion in a plan library: which symbols are recursive, whether every recursion can end, and how fast it grows.

All three are linear in the library size (or, for the growth check, cubic in the size of one set of mutually
recursive symbols, which is small in practice):

- :func:`recursive_components`: sets of mutually recursive non-terminals (Tarjan's strongly connected
  components, iterative, so deep chains do not hit Python's recursion limit);
- :func:`check_way_out`: every non-terminal must derive a finite plan through alternatives of positive
  probability; otherwise a :class:`~parc.plan.problems.LibraryFieldError` names the cycle
  (``'G' -> 'H' -> 'G'``), saying whether there is no way out at all or only ways out of probability 0;
- :func:`growth_warnings`: a set of recursive symbols whose mean-offspring matrix has a spectral radius ≥ 1
  expands on average into at least one new copy of itself per expansion: the expected plan length is
  infinite (above 1 a plan ends with probability < 1).

>>> from parc.plan.library import PlanLibrary, Rule
>>> lib = PlanLibrary(("a",), ("G",), ("G",), (Rule("G", ("a", "G"), ((0, 1),)), Rule("G", ("a",))))
>>> recursive_components(lib.nonterminals, lib.rules_for)
(('G',),)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

from parc.plan.problems import LibraryFieldError, PlanLibraryWarning


class Rule(Protocol):
    """What the recursion checks read of a rule (:class:`parc.plan.library.Rule` has it; no import back)."""

    @property
    def lhs(self) -> str: ...

    @property
    def children(self) -> tuple[str, ...]: ...

    @property
    def probability(self) -> float | None: ...

__all__ = ["check_way_out", "growth_warnings", "productive_symbols", "recursive_components"]


def recursive_components(
    nonterminals: Sequence[str], rules_for: Callable[[str], Sequence[Rule]]
) -> tuple[tuple[str, ...], ...]:
    """Sets of mutually recursive non-terminals (components with a cycle), each in declaration order."""
    nts = set(nonterminals)
    graph = {nt: sorted({c for r in rules_for(nt) for c in r.children if c in nts}) for nt in nonterminals}
    position = {s: k for k, s in enumerate(nonterminals)}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[tuple[str, ...]] = []
    for root in nonterminals:
        if root in index:
            continue
        work: list[tuple[str, int]] = [(root, 0)]
        while work:
            v, k = work.pop()
            if k == 0:
                index[v] = low[v] = len(index)
                stack.append(v)
                on_stack.add(v)
            if k < len(graph[v]):
                work.append((v, k + 1))
                w = graph[v][k]
                if w not in index:
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1 or v in graph[v]:
                    out.append(tuple(sorted(comp, key=position.__getitem__)))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return tuple(out)


def productive_symbols(terminals: Sequence[str], rules: Sequence[Rule], *, positive_only: bool) -> set[str]:
    """Symbols that derive a finite plan (a worklist over rules: a rule is productive when all its children are).

    With ``positive_only``, rules of probability 0 do not count.
    """
    missing = [0] * len(rules)
    users: dict[str, list[int]] = {}
    queue: list[str] = list(terminals)
    productive = set(terminals)
    for r, rule in enumerate(rules):
        if positive_only and not (rule.probability or 0.0) > 0:
            missing[r] = -1
            continue
        missing[r] = len(rule.children)
        for c in rule.children:
            users.setdefault(c, []).append(r)
    while queue:
        sym = queue.pop()
        for r in users.get(sym, ()):
            missing[r] -= 1
            lhs = rules[r].lhs
            if missing[r] == 0 and lhs not in productive:
                productive.add(lhs)
                queue.append(lhs)
    return productive


def check_way_out(
    terminals: Sequence[str],
    nonterminals: Sequence[str],
    rules: Sequence[Rule],
    by_lhs: Mapping[str, Sequence[int]],
) -> None:
    """Raise :class:`LibraryFieldError` (field ``rules``, the cycle as ``symbols``) when a recursion cannot end."""
    productive = productive_symbols(terminals, rules, positive_only=True)
    stuck = [nt for nt in nonterminals if nt not in productive]
    if not stuck:
        return
    stuck_set = set(stuck)
    # follow stuck children until a symbol repeats: that is the cycle (every stuck symbol has a stuck child
    # in each of its alternatives of positive probability, and it has at least one such alternative)
    path = [stuck[0]]
    index = {stuck[0]: 0}
    while True:
        sym = path[-1]
        nxt = next(
            c for i in by_lhs[sym] if (rules[i].probability or 0.0) > 0 for c in rules[i].children if c in stuck_set
        )
        if nxt in index:
            cycle = [*path[index[nxt] :], nxt]
            break
        index[nxt] = len(path)
        path.append(nxt)
    shown = " -> ".join(map(repr, cycle))
    anywhere = productive_symbols(terminals, rules, positive_only=False)
    if all(nt in anywhere for nt in cycle):
        detail = (
            f"recursion whose way out has probability 0: {shown} (every alternative of positive probability "
            "leads back into the cycle; expected an alternative that terminates with a probability > 0)"
        )
    else:
        detail = (
            f"recursion with no way out: {shown} (expected every recursive symbol to have an alternative "
            "that terminates)"
        )
    raise LibraryFieldError("rules", detail, symbols=tuple(dict.fromkeys(cycle)))


def growth_warnings(
    components: Sequence[Sequence[str]], rules_for: Callable[[str], Sequence[Rule]]
) -> list[PlanLibraryWarning]:
    """One warning per set of recursive symbols that grows on average (spectral radius of its mean matrix ≥ 1)."""
    if not components:
        return []
    import numpy as np

    out = []
    for comp in components:
        if len(comp) > 400:  # pragma: no cover - far beyond hand-written libraries
            continue
        idx = {s: k for k, s in enumerate(comp)}
        m = np.zeros((len(comp), len(comp)))
        for x in comp:
            for r in rules_for(x):
                for c in r.children:
                    if c in idx:
                        m[idx[x], idx[c]] += r.probability or 0.0
        rho = float(max(abs(np.linalg.eigvals(m))))
        if rho >= 1.0 - 1e-9:
            names = ", ".join(map(repr, comp))
            out.append(
                PlanLibraryWarning(
                    f"recursion through {names} expands on average into {rho:.3g} new copies of itself "
                    "(expected < 1): plans may never end (samplers stop at their plan-length bound); "
                    "give the way out a higher probability",
                    field="rules",
                    symbols=tuple(comp),
                )
            )
    return out
