"""Symmetry reduction of the execution states: interchangeable children ("twins") of a rule, canonical nodes.

Used by :class:`~parc.plan.execution.ExecutionModel` with ``symmetry=True`` (off by default: the scenario
sampler and the ``exact`` recognizer use none; the particle filters run ``"residual"`` by default,
:data:`parc.recognition.particle.DEFAULT_SYMMETRY`, and ``auto`` does above its eager bound).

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
the twins' children in sorted order. :meth:`~parc.plan.execution.ExecutionModel.canonical_state` maps any state
to its class's representative.

``symmetry="residual"`` goes further (:class:`Reduction`): a started node's done children are left out and its
rule replaced by the *residual rule* of the children left (the order restricted to them), shared by every node
with the same rest to do, whichever rule (of whichever symbol) and whichever done children it came from — the
future of a node depends on nothing else (a child may act when all its predecessors are done; the node is done
when its last child is). Generated libraries: 27,064 → 8,484, 75,095 → 22,715, 234,384 → 50,816, 1,224,050 →
298,414 states (pending states included). Its class representative shows what is left of the plan only: a started node's done children,
hence :meth:`~parc.plan.execution.ExecutionModel.performed`'s actions inside started nodes, are not in it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

__all__ = ["Reduction", "canonical_children", "node_key", "twin_classes"]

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


def _labels(syms: Sequence[str], preds: Sequence[int], left: list[int]) -> dict[int, tuple[object, ...]]:
    """A label per child of ``left`` that does not depend on the children's positions (their symbols, refined three
    times by the labels of their predecessors and successors among ``left``), then the position: the order of a
    residual rule's children, so that the same rest reached from other positions gives the same residual rule (where
    two children keep equal labels without being twins, the positions decide: a rest may then have two forms, each
    exact)."""
    lab: dict[int, object] = {i: syms[i] for i in left}
    for _ in range(3):
        lab = {
            i: (
                lab[i],
                tuple(sorted(repr(lab[b]) for b in left if preds[i] >> b & 1)),
                tuple(sorted(repr(lab[k]) for k in left if preds[k] >> i & 1)),
            )
            for i in left
        }
    return {i: (repr(lab[i]), i) for i in left}


class Reduction:
    """The symmetry reduction of one execution model: each new started node in canonical form.

    ``"twins"``: each twin class's children sorted. ``"residual"`` (also): the node's done children left out, its
    rule replaced by a *residual rule* — the children not done, with the order restricted to them — shared by every
    node with the same rest to do (the done children and the order among them or towards them do not act on the
    future: a child may act when all its predecessors are done, and the node is done when its last child is).
    ``children``, ``preds``, ``lhs``: the model's per-rule lists, to which the residual rules are appended (their
    ids follow the library's rules)."""

    def __init__(
        self, children: list[tuple[str, ...]], preds: list[tuple[int, ...]], lhs: list[str], *, residual: bool
    ) -> None:
        self.children, self.preds, self.lhs, self.residual = children, preds, lhs, residual
        self.twins: list[Twins] = [twin_classes(c, p) for c, p in zip(children, preds, strict=True)]
        self._rule_of: dict[tuple[tuple[str, ...], tuple[int, ...]], int] = {}
        self._memo: dict[tuple[int, int], tuple[int, tuple[int, ...]]] = {}

    def acts(self, r: int) -> bool:
        """Whether the nodes of rule ``r`` are rewritten (else they are their own canonical form)."""
        return self.residual or bool(self.twins[r])

    def node(self, r: int, kids: tuple[Node, ...]) -> Node:
        """The canonical form of the started node ``(r, kids)`` (some child not done; ``kids`` canonical)."""
        if self.residual:
            done = 0
            for i, k in enumerate(kids):
                if k == 1:
                    done |= 1 << i
            hit = self._memo.get((r, done))
            if hit is None:
                hit = self._memo[(r, done)] = self._residual_rule(r, done)
            r, keep = hit
            if keep:  # (empty: the rest in the node's own order)
                kids = tuple([kids[i] for i in keep])
        twins = self.twins[r]
        return (r, canonical_children(kids, twins) if twins else kids)

    def _residual_rule(self, r: int, done: int) -> tuple[int, tuple[int, ...]]:
        syms, preds = self.children[r], self.preds[r]
        left = [i for i in range(len(syms)) if not done >> i & 1]
        keep = tuple(sorted(left, key=_labels(syms, preds, left).__getitem__))  # a canonical order of the rest
        pos = {i: j for j, i in enumerate(keep)}
        ch = tuple(syms[i] for i in keep)
        pm = tuple(sum(1 << pos[b] for b in keep if preds[i] >> b & 1) for i in keep)
        vr = self._rule_of.get((ch, pm))
        if vr is None:
            vr = self._rule_of[(ch, pm)] = len(self.children)
            self.children.append(ch)
            self.preds.append(pm)
            self.lhs.append(self.lhs[r])
            self.twins.append(twin_classes(ch, pm))
        return vr, () if keep == tuple(range(len(syms))) else keep

    def canonical(self, node: Node) -> Node:
        """Any node of the unreduced model in canonical form, at every level: its class's representative."""
        if not isinstance(node, tuple):
            return node
        r, kids = node
        return self.node(r, tuple(self.canonical(k) for k in kids))

    def expand(
        self,
        r: int,
        kids: tuple[Node, ...],
        live: Sequence[tuple[int, Sequence[tuple[float, int, Node]]]],
        share: float,
        last: bool,
    ) -> tuple[tuple[float, int, Node], ...]:
        """The paths of the started node ``(r, kids)`` through its ``live`` candidates (``(child, its paths)``, each
        path's weight times ``share``), every new node canonical and the paths that meet there merged (weights
        summed in the order of the paths). ``last``: the node is done when its moved child is."""
        acc: dict[tuple[int, Node], float] = {}
        for i, paths in live:
            head, tail = kids[:i], kids[i + 1 :]
            for w, a, child in paths:
                nn: Node = 1 if last and child == 1 else self.node(r, (*head, child, *tail))
                acc[(a, nn)] = acc.get((a, nn), 0.0) + share * w
        return tuple((w, a, nn) for (a, nn), w in acc.items())
