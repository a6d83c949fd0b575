"""Symmetry reduction of the execution states: interchangeable children ("twins") of a rule, canonical nodes.

Used by :class:`~parc.plan.execution.ExecutionModel` with ``symmetry=True`` (off by default: the scenario
sampler, the ``exact`` recognizer and the particle filters use none; the bounded recognizer under ``auto`` does).

Two children of a rule are *twins* (:func:`twin_classes`) when they have the same symbol, the same
predecessors and the same successors in the rule's order: swapping them is an automorphism of the rule,
and the next-step law (both modes, the "last child" rule), the decision model and the noise model cannot
tell the two nodes apart. With ``symmetry`` every new started node is written with each twin class's
children sorted by :func:`node_key` (:func:`canonical_children`; its children are canonical already, being
results of the same expansion), and paths of one step that reach the same canonical node are merged (their
weights summed, in the order of the paths). So the model enumerates one canonical state per class of
states equal up to twins, with the class's probability: the chain over classes is the chain over states
summed over each class (lumpable: every member moves into each class with the same mass), and a
recognizer run on it gives the same goal posteriors, ``p_finished`` and next actions to rounding. Reachable
states of the generated libraries of ``benchmarks/bench_scale.py``: 863 → 771, 5,241 → 4,848, 27,064 →
9,346, 75,095 → 40,695, 234,384 → 89,026, 1,224,050 → 419,832 (pending states included). A state's tree
(explanations, :meth:`~parc.plan.execution.ExecutionModel.describe`) is then a representative of its class:
the twins' children in sorted order. :meth:`~parc.plan.execution.ExecutionModel.canonical_node` maps any node
to its class's representative.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

__all__ = ["canonical_children", "canonical_node", "expand_canonical", "node_key", "twin_classes"]

#: a plan-tree node (:data:`parc.plan.execution.Node`: the same type, written here too so that this module
#: does not import the execution model)
Node: TypeAlias = int | tuple[int, tuple["Node", ...]]
Twins: TypeAlias = tuple[tuple[int, ...], ...]


def twin_classes(children: Sequence[str], pred_masks: Sequence[int]) -> Twins:
    """The classes (of two or more positions) of a rule's interchangeable children ("twins"): the same symbol,
    the same predecessors and the same successors in the rule's order. Swapping two twins is an automorphism of
    the rule (neither orders the other: a child is never its own predecessor), so the next-step law — both
    modes, the noise model, the "last child" rule — does not tell their nodes apart.

    >>> twin_classes(("a", "b", "a", "a"), (0, 0, 0, 0b101))   # a0 ~ a2, both before a3
    ((0, 2),)
    >>> twin_classes(("a", "b", "a", "a"), (0, 0, 0, 0b001))   # a3 after a0 only: a0, a2 told apart
    ()
    """
    n = len(children)
    succ = [sum(1 << k for k in range(n) if pred_masks[k] >> i & 1) for i in range(n)]
    groups: dict[tuple[str, int, int], list[int]] = {}
    for i, c in enumerate(children):
        groups.setdefault((c, pred_masks[i], succ[i]), []).append(i)
    return tuple(tuple(g) for g in groups.values() if len(g) > 1)


def node_key(node: Node) -> tuple[object, ...]:
    """A total order on nodes (not started < done < started, then by rule and children): the sort key of
    :func:`canonical_children`."""
    if isinstance(node, int):
        return (node,)
    r, kids = node
    return (2, r, tuple(node_key(k) for k in kids))


def canonical_children(kids: tuple[Node, ...], twins: Twins) -> tuple[Node, ...]:
    """``kids`` with each twin class's nodes sorted (:func:`node_key`): one representative per symmetry class."""
    out = list(kids)
    for cls in twins:
        vals = [kids[i] for i in cls]
        if any(isinstance(v, tuple) for v in vals):
            vals.sort(key=node_key)
        else:
            vals.sort()  # type: ignore[type-var]
        for i, v in zip(cls, vals, strict=True):
            out[i] = v
    return tuple(out)


def canonical_node(node: Node, twins_of_rule: Sequence[Twins]) -> Node:
    """``node`` with every twin class's children sorted, at every level (``twins_of_rule[r]``: the classes of
    rule ``r``): the representative of its class, the node a model with symmetry reaches for it."""
    if not isinstance(node, tuple):
        return node
    r, kids = node
    kids = tuple(canonical_node(k, twins_of_rule) for k in kids)
    twins = twins_of_rule[r]
    return (r, canonical_children(kids, twins) if twins else kids)


def expand_canonical(
    r: int,
    kids: tuple[Node, ...],
    live: Sequence[tuple[int, Sequence[tuple[float, int, Node]]]],
    share: float,
    last: bool,
    twins: Twins,
) -> tuple[tuple[float, int, Node], ...]:
    """The paths of a started node ``(r, kids)`` of rule ``r`` (classes ``twins``) through its ``live`` candidates
    (``(child, its paths)``; each path's weight times ``share``), every new node canonical and the paths that meet
    there merged (weights summed in the order of the paths): :meth:`ExecutionModel._expand_started
    <parc.plan.execution.ExecutionModel>` under symmetry. ``last``: the node is done when its moved child is."""
    acc: dict[tuple[int, Node], float] = {}
    for i, paths in live:
        head, tail = kids[:i], kids[i + 1 :]
        for w, a, child in paths:
            nn: Node = 1 if last and child == 1 else (r, canonical_children((*head, child, *tail), twins))
            acc[(a, nn)] = acc.get((a, nn), 0.0) + share * w
    return tuple((w, a, nn) for (a, nn), w in acc.items())
