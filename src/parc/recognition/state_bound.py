"""A provable lower bound on a library's reachable execution states, computed from the grammar alone.

:func:`~parc.recognition.exact.count_states` enumerates the states one by one (the execution model's next steps,
in Python: tens of microseconds per state). Deciding that a library has *more* than a bound that way costs the
enumeration of the whole bound (60,000 states for ``auto``: seconds), only to learn that the exact recognizer
is not the one to build. :func:`tree_state_lower_bound` counts the partial plan trees instead, by the structure
of the rules, in time that follows the number of rules, not the number of states:

* a terminal child is not started or done (it never stays "started");
* a node of rule ``r`` with children ``c_1..c_k`` and order masks ``P_i``: its children's values are an
  assignment where the done children ``D`` form a down-set of the order, every child outside ``D`` whose
  predecessors are all in ``D`` is not started or in one of its own started configurations, and every other
  child is not started. Every such assignment is reached (the execution model may finish the children of ``D``
  in a topological order, then drive each started child to its configuration: every candidate child is chosen
  with positive probability), and no other is. So the node has ``F(r) - 2`` started configurations, with
  ``F(r) = Σ_D Π_{i ∈ avail(D)} (1 + started(c_i))`` (the all-not-started assignment is the node before it
  starts, the all-done one collapses to ``DONE``);
* a non-terminal has the disjoint union of its rules' configurations (rules of positive probability only);
* a goal of positive prior has ``1 + started(goal) + 1`` trees (not started, started, done).

When every terminal has an extraneous rate, every tree but the goals' initial ones is also reached with some
action pending (it is entered by some action, and that action may be followed by an extraneous observation),
which adds ``trees - goals`` states.

The count is exact for the trees under conditions it checks, and it answers None (no bound: the caller
enumerates) when one fails: a recursion, a rule of positive probability without children, an order that is
not acyclic, a nesting as deep as the execution model's ``max_depth`` (where its expansions are cut), or rules
whose orders have too many down-sets to sum over (:data:`MAX_DOWNSETS`, a fixed budget: the answer never
depends on the machine's speed). ``tests/recognition/test_state_bound.py`` checks it against the enumeration.
"""

from __future__ import annotations

from parc.plan.execution import ExecutionModel

__all__ = ["MAX_DOWNSETS", "state_lower_bound", "tree_state_lower_bound"]

#: Down-sets summed over, for the whole library, before the bound gives up (None): a fixed amount of work.
MAX_DOWNSETS = 200_000


#: raised inside the count when one of its conditions fails (caught by the public functions: no bound)
_GiveUp = ValueError


def _downset_sum(preds: tuple[int, ...], x: list[int], budget: list[int]) -> int:
    """``Σ_D Π_{i ∈ avail(D)} x_i`` over the down-sets ``D`` of the order given by ``preds`` (bit masks);
    independent groups of children (no order between them) multiply."""
    k = len(preds)
    # connected components of the comparability graph (union-find on the order pairs)
    parent = list(range(k))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, m in enumerate(preds):
        if m >> k:
            raise _GiveUp
        j = 0
        while m:
            if m & 1:
                parent[find(i)] = find(j)
            m >>= 1
            j += 1
    comps: dict[int, list[int]] = {}
    for i in range(k):
        comps.setdefault(find(i), []).append(i)
    total = 1
    for members in comps.values():
        if len(members) == 1:
            i = members[0]
            if preds[i] & (1 << i):
                raise _GiveUp  # a child ordered before itself
            total *= 2 + x[i]  # D = {} (avail: i) or D = {i} (avail: none)
            continue
        total *= _component_sum(members, preds, x, budget)
    return total


def _component_sum(members: list[int], preds: tuple[int, ...], x: list[int], budget: list[int]) -> int:
    # topological order of the component (Kahn); a cycle gives up
    order: list[int] = []
    left = set(members)
    done = 0
    while left:
        ready = sorted(i for i in left if preds[i] & ~done == 0)
        if not ready:
            raise _GiveUp
        for i in ready:
            order.append(i)
            left.discard(i)
        for i in ready:
            done |= 1 << i
    total = 0
    stack: list[tuple[int, int]] = [(0, 0)]  # (position in ``order``, down-set so far)
    while stack:
        pos, d = stack.pop()
        if pos == len(order):
            budget[0] -= 1
            if budget[0] < 0:
                raise _GiveUp
            prod = 1
            for i in members:
                if not d >> i & 1 and preds[i] & ~d == 0:
                    prod *= 1 + x[i]
            total += prod
            continue
        i = order[pos]
        stack.append((pos + 1, d))
        if preds[i] & ~d == 0:
            stack.append((pos + 1, d | 1 << i))
    return total


def tree_state_lower_bound(execution: ExecutionModel, *, max_downsets: int = MAX_DOWNSETS) -> int | None:
    """The number of reachable (goal, partial plan tree) pairs, or None where the count's conditions fail (see
    the module docstring): a lower bound on :func:`~parc.recognition.exact.count_states` (equal to it without
    extraneous rates). None for a model with symmetry reduction (it reaches one state per class of the trees
    counted here: :mod:`parc.plan.symmetry`)."""
    if execution.symmetry:
        return None
    lib = execution.library
    terminals = set(lib.terminals)
    rules_of = {nt: [r for r in lib.rules_for(nt) if float(r.probability or 0.0) > 0] for nt in lib.nonterminals}
    started: dict[str, int] = {}
    height: dict[str, int] = {}
    visiting: set[str] = set()
    budget = [max_downsets]
    limit = execution.max_depth

    def visit(sym: str, depth: int) -> int:
        if sym in terminals:
            return 0
        hit = started.get(sym)
        if hit is not None:
            if depth + height[sym] >= limit:
                raise _GiveUp
            return hit
        if sym in visiting or depth >= limit or sym not in rules_of:
            raise _GiveUp
        rules = rules_of[sym]
        if not rules:
            raise _GiveUp
        visiting.add(sym)
        n = 0
        h = 0
        for r in rules:
            if not r.children:
                raise _GiveUp
            x = [visit(c, depth + 1) for c in r.children]
            h = max([h, *(1 + height[c] for c in r.children if c not in terminals)])
            n += _downset_sum(tuple(r.pred_masks), x, budget) - 2
        visiting.discard(sym)
        started[sym] = n
        height[sym] = h
        return n

    try:
        total = 0
        for g, p in enumerate(execution.goal_priors):
            if p > 0:
                total += 2 + visit(lib.goals[g], 0)
    except (_GiveUp, RecursionError):  # a condition failed: no bound
        return None
    return total


def state_lower_bound(execution: ExecutionModel, *, max_downsets: int = MAX_DOWNSETS) -> int | None:
    """A lower bound on the reachable execution states (:func:`~parc.recognition.exact.count_states`), or None:
    the trees (:func:`tree_state_lower_bound`), plus one pending state per tree entered by an action when every
    terminal has an extraneous rate (None with symmetry reduction, as there)."""
    trees = tree_state_lower_bound(execution, max_downsets=max_downsets)
    if trees is None:
        return None
    lib = execution.library
    if lib.terminals and all(lib.noise.spec(a).extraneous > 0 for a in lib.terminals):
        goals = sum(1 for p in execution.goal_priors if p > 0)
        return trees + (trees - goals)
    return trees
