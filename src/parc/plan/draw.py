"""Drawing plan libraries as AND/OR trees (paper Fig. 3), in Graphviz DOT and, with ``dot``, SVG/PNG/PDF.

Two layouts:

``tree``
    Each goal is expanded into its own tree, as in the paper's Fig. 3: a goal (double box, with its prior)
    or sub-goal (box) with one rule points straight at its children (an AND node); one with several rules
    is an OR node whose alternatives are small ``AND`` nodes labelled with their decision probability.
    Terminal actions are filled ellipses. Ordering constraints are dashed red arcs "before" between
    siblings (the transitive reduction of each rule's order). A symbol that recurs on its own branch
    (recursion) is drawn once more as a grey reference ``↻ X`` and not expanded further.
``graph``
    One node per symbol and one per rule (shared sub-plans are drawn once); the rule node says the order
    in the paper's notation. Used by ``auto`` when the expanded trees would exceed ``max_nodes``.

>>> from parc.plan.library import PlanLibrary, Rule
>>> lib = PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("a", "b"), ((0, 1),)),))
>>> "before" in to_dot(lib)
True
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterable
from pathlib import Path
from typing import Literal

from parc.errors import PlanLibraryError, SinkError
from parc.plan.library import PlanLibrary, Rule

__all__ = ["DRAW_FORMATS", "Layout", "draw", "to_dot"]

Layout = Literal["auto", "tree", "graph"]
DRAW_FORMATS = (".dot", ".gv", ".svg", ".png", ".pdf")


def _q(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _reduction(rule: Rule) -> list[tuple[int, int]]:
    """The order pairs that are not implied by others (fewer arcs to draw)."""
    clo = rule.closure
    n = len(rule.children)
    return [(i, j) for i, j in rule.order if not any((i, k) in clo and (k, j) in clo for k in range(n))]


def _tree_size(lib: PlanLibrary, limit: int) -> int:
    """Number of drawn nodes of the tree layout (stops counting past ``limit``)."""
    memo: dict[str, int] = {}

    def size(sym: str, path: frozenset[str]) -> int:
        if lib.is_terminal(sym):
            return 1
        if sym in path:
            return 1
        if sym in memo and not lib.is_recursive:
            return memo[sym]
        rules = lib.rules_for(sym)
        total = 1 + (len(rules) if len(rules) > 1 else 0)
        for r in rules:
            for c in r.children:
                total += size(c, path | {sym})
                if total > limit:
                    return total
        memo[sym] = total
        return total

    n = 0
    for g in lib.goals:
        n += size(g, frozenset())
        if n > limit:
            break
    return n


class _Dot:
    def __init__(self, lib: PlanLibrary) -> None:
        self.lib = lib
        self.lines: list[str] = []
        self.count = 0

    def node(self, label: str, **attrs: str) -> str:
        nid = f"n{self.count}"
        self.count += 1
        extra = "".join(f", {k}={v}" for k, v in attrs.items())
        self.lines.append(f"  {nid} [label={_q(label)}{extra}];")
        return nid

    def edge(self, a: str, b: str, **attrs: str) -> None:
        extra = ", ".join(f"{k}={v}" for k, v in attrs.items())
        self.lines.append(f"  {a} -> {b}" + (f" [{extra}]" if extra else "") + ";")

    def symbol(self, sym: str) -> str:
        lib = self.lib
        if lib.is_terminal(sym):
            return self.node(sym, shape="ellipse", style="filled", fillcolor='"#dbe9f6"')
        if sym in lib.goals:
            return self.node(f"{sym}\nprior {lib.prior(sym):.3g}", shape="box", peripheries="2", style="bold")
        return self.node(sym, shape="box")

    def children(self, parent: str, rule: Rule, kids: Iterable[str]) -> None:
        ids = list(kids)
        for k, c in enumerate(ids):
            self.edge(parent, c, **({"taillabel": _q(str(k + 1)), "fontsize": "9"} if rule.order else {}))
        for i, j in _reduction(rule):
            self.edge(
                ids[i], ids[j], style="dashed", color="red", fontcolor="red", label='"before"', constraint="false"
            )

    # tree layout
    def tree(self, sym: str, path: frozenset[str]) -> str:
        lib = self.lib
        if not lib.is_terminal(sym) and sym in path:
            return self.node(f"↻ {sym}", shape="box", style="dashed", color="grey", fontcolor="grey")
        nid = self.symbol(sym)
        rules = lib.rules_for(sym)
        below = path | {sym}
        if len(rules) == 1:
            self.children(nid, rules[0], [self.tree(c, below) for c in rules[0].children])
        elif rules:
            for r in rules:
                label = f"AND\np={r.probability:.3g}" + (f"\n{r.label}" if r.label else "")
                alt = self.node(label, shape="ellipse", fontsize="9", width="0.3", height="0.2")
                self.edge(nid, alt, style="bold", arrowhead="none", label='"OR"', fontsize="8")
                self.children(alt, r, [self.tree(c, below) for c in r.children])
        return nid

    # graph layout
    def graph(self) -> None:
        lib = self.lib
        ids = {s: self.symbol(s) for s in (*lib.nonterminals, *lib.terminals)}
        from parc.plan.notation import format_body

        for r in lib.rules:
            body, extra = format_body(r.children, r.order)
            text = body if not extra else body + "\norder " + ", ".join(f"{i + 1}<{j + 1}" for i, j in extra)
            many = len(lib.rules_for(r.lhs)) > 1
            rid = self.node((f"p={r.probability:.3g}\n" if many else "") + text, shape="note", fontsize="9")
            self.edge(ids[r.lhs], rid, **({"label": '"OR"', "fontsize": "8"} if many else {}))
            for k, c in enumerate(r.children):
                self.edge(rid, ids[c], taillabel=_q(str(k + 1)), fontsize="9")


def to_dot(lib: PlanLibrary, *, layout: Layout = "auto", max_nodes: int = 1500) -> str:
    """The library as a Graphviz DOT digraph (see the module docstring for the layouts)."""
    if layout not in ("auto", "tree", "graph"):
        msg = f"draw: layout: expected 'auto', 'tree' or 'graph', found {layout!r}"
        raise PlanLibraryError(msg)
    if layout == "auto":
        layout = "tree" if _tree_size(lib, max_nodes) <= max_nodes else "graph"
    d = _Dot(lib)
    title = lib.name or "plan library"
    head = [
        f"digraph {_q(title)} {{",
        f"  label={_q(title + (' — ' + lib.description if lib.description and len(lib.description) < 120 else ''))};",
        "  labelloc=t; rankdir=TB; nodesep=0.25; ranksep=0.45;",
        '  node [fontname="Helvetica", fontsize=11]; edge [fontname="Helvetica", fontsize=10, arrowsize=0.6];',
    ]
    if layout == "tree":
        for g in lib.goals:
            d.tree(g, frozenset())
    else:
        d.graph()
    return "\n".join([*head, *d.lines, "}"]) + "\n"


def draw(lib: PlanLibrary, path: str | Path, *, layout: Layout = "auto", max_nodes: int = 1500) -> list[Path]:
    """Draw ``lib`` to ``path``; returns the files written.

    The DOT source is always written (``path`` itself for ``.dot``/``.gv``, else beside it with the
    suffix ``.dot``); ``.svg``, ``.png`` and ``.pdf`` are rendered with Graphviz ``dot``. Without ``dot``,
    :class:`~parc.errors.SinkError` names the missing program (the DOT file is written first).
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in DRAW_FORMATS:
        msg = f"{p}: unsupported drawing format {suffix or '(no extension)'!r} (expected one of: {', '.join(DRAW_FORMATS)})"
        raise SinkError(msg)
    text = to_dot(lib, layout=layout, max_nodes=max_nodes)
    dot_path = p if suffix in (".dot", ".gv") else p.with_suffix(".dot")
    try:
        dot_path.write_text(text, encoding="utf-8")
    except OSError as err:
        msg = f"{dot_path}: cannot write the drawing ({err.strerror or err})"
        raise SinkError(msg) from err
    if dot_path == p:
        return [p]
    exe = shutil.which("dot")
    if exe is None:
        msg = (
            f"{p}: rendering {suffix[1:].upper()} needs the Graphviz program 'dot', which was not found on PATH "
            f"(install Graphviz, e.g. 'apt-get install graphviz'); the DOT source was written to {dot_path}"
        )
        raise SinkError(msg)
    try:
        subprocess.run(
            [exe, f"-T{suffix[1:]}", "-o", str(p), str(dot_path)],
            check=True,
            capture_output=True,
            text=True,
            timeout=120,
        )
    except subprocess.CalledProcessError as err:
        msg = f"{p}: Graphviz 'dot' failed (exit {err.returncode}): {err.stderr.strip()[:500]}"
        raise SinkError(msg) from err
    except subprocess.TimeoutExpired as err:
        msg = f"{p}: Graphviz 'dot' did not finish within 120 s (try --layout graph)"
        raise SinkError(msg) from err
    return [dot_path, p]
