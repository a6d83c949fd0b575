"""The rule-body notation of plan library files: parsing, compiling to plain rules, and writing.

Grammar (``docs/plan-library-format.md``, "Rule bodies")::

    body   := item ("," item)*              a sequence: each item before the next
    item   := unit suffix?
    unit   := SYMBOL                         Hold(mug), Pour(water, mug): commas inside ( ) belong to it
            | "<" item ("," item)* ">"       any order (groups nest: <a, (b, c)>, <a, <b, c>>)
            | "(" body ")"                   a sequence group (useful inside < >)
            | "[" body "]"                   optional: present or absent, each with probability 1/2
    suffix := "+"                            one or more, up to REPEAT_BOUND (3) times
            | "*"                            zero or more, up to REPEAT_BOUND times
            | "?"                            optional, as [ ]
            | "{" m "," n "}" | "{" n "}"    between m and n times (n at most MAX_REPEAT)

A body that uses only symbols, commas and one level of ``< >`` is the paper's notation and compiles to
one rule exactly as before. Optional items compile to OR alternatives of the same rule (each presence
pattern one alternative, its probability the rule's times ``1/2`` per optional item); a repeated item
``x+`` compiles to a generated non-terminal named ``x+`` (``x*``, ``x{2,4}``) with one alternative per
count, uniform; a repeated group gets a generated non-terminal named after the group text (``(a, b)``)
first. So every recogniser sees plain rules. An item whose whole text is a declared symbol (``known``) is
that symbol, which is how a written-out library with generated names reads back unchanged.

>>> parse_body("<a, b>, c").body_text()
'<a, b>, c'
>>> compile_body(parse_body("a, [b], c"), lhs="G").alternatives
((('a', 'b', 'c'), ((0, 1), (1, 2)), 0.5), (('a', 'c'), ((0, 1),), 0.5))
"""

from __future__ import annotations

import itertools
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from typing import Literal

__all__ = [
    "MAX_ALTERNATIVES",
    "MAX_NESTING",
    "MAX_REPEAT",
    "REPEAT_BOUND",
    "Compiled",
    "Group",
    "Item",
    "Symbol",
    "blocks_of",
    "body_order",
    "compile_body",
    "format_blocks",
    "format_body",
    "parse_body",
]

#: Most repetitions of ``x+`` and ``x*``.
REPEAT_BOUND = 3
#: Largest ``n`` accepted in ``x{m,n}``.
MAX_REPEAT = 20
#: Most OR alternatives one written rule may compile to (optional items double them).
MAX_ALTERNATIVES = 256
#: Deepest nesting of groups ``( )``, ``< >``, ``[ ]`` in one body (hand-written bodies use 2 or 3 levels).
MAX_NESTING = 32

_OPEN = {"<": ">", "(": ")", "[": "]"}


@dataclass(frozen=True)
class Symbol:
    name: str

    def text(self) -> str:
        return self.name


@dataclass(frozen=True)
class Item:
    """A unit with a count range: ``lo..hi`` occurrences (``[x]`` is 0..1, ``x+`` is 1..REPEAT_BOUND)."""

    unit: Symbol | Group
    lo: int = 1
    hi: int = 1

    def text(self) -> str:
        if (self.lo, self.hi) == (0, 1) and isinstance(self.unit, Group) and self.unit.kind == "seq":
            return "[" + self.unit.inner_text() + "]"
        base = self.unit.text()
        if (self.lo, self.hi) == (1, 1):
            return base
        if (self.lo, self.hi) == (0, 1):
            return "[" + base + "]"
        if self.hi == REPEAT_BOUND and self.lo in (0, 1):
            return base + ("+" if self.lo == 1 else "*")
        return base + (f"{{{self.hi}}}" if self.lo == self.hi else f"{{{self.lo},{self.hi}}}")


@dataclass(frozen=True)
class Group:
    """``kind="seq"``: items in sequence; ``kind="any"``: items in any order."""

    kind: Literal["seq", "any"]
    items: tuple[Item, ...]

    def inner_text(self) -> str:
        return ", ".join(i.text() for i in self.items)

    def text(self) -> str:
        return ("<" if self.kind == "any" else "(") + self.inner_text() + (">" if self.kind == "any" else ")")

    def body_text(self) -> str:
        """The text as a whole rule body (a top-level sequence needs no parentheses)."""
        return self.inner_text() if self.kind == "seq" else self.text()


# -- parsing ------------------------------------------------------------------------------------------
class _Parser:
    def __init__(self, text: str, known: Collection[str]) -> None:
        self.s = text
        self.i = 0
        self.known = known
        self.depth = 0

    def ws(self) -> None:
        while self.i < len(self.s) and self.s[self.i].isspace():
            self.i += 1

    def peek(self) -> str:
        self.ws()
        return self.s[self.i] if self.i < len(self.s) else ""

    def extent(self) -> int:
        """End of the item starting here: the next ',' or unmatched closer at nesting level 0."""
        depth = 0
        j = self.i
        while j < len(self.s):
            c = self.s[j]
            if c in "(<[{":
                depth += 1
            elif c in ")>]}":
                if depth == 0:
                    break
                depth -= 1
            elif c == "," and depth == 0:
                break
            j += 1
        return j

    def items(self, closer: str) -> list[Item]:
        out = [self.item(closer)]
        while self.peek() == ",":
            self.i += 1
            out.append(self.item(closer))
        c = self.peek()
        if c != closer:
            if c == "":
                raise ValueError(f"{_OPEN_OF[closer]!r} without a matching {closer!r}")
            if c in ">)]}":
                raise ValueError(f"{c!r} without a matching {_OPEN_OF.get(c, '{')!r}")
            raise ValueError(f"expected ',' between items, found {c!r}")
        return out

    def item(self, closer: str) -> Item:
        self.ws()
        end = self.extent()
        whole = self.s[self.i : end].strip()
        if whole and whole in self.known:
            self.i = end
            return Item(Symbol(whole))
        c = self.peek()
        if c == "" or c == "," or c == closer:
            raise ValueError("expected a symbol, found an empty item" + (" at the end" if c == "" else ""))
        if c in _OPEN:
            self.depth += 1
            if self.depth > MAX_NESTING:
                msg = (
                    f"groups nested more than {MAX_NESTING} levels deep at character {self.i + 1} "
                    "(expected a flatter body; move inner groups into sub-goals)"
                )
                raise ValueError(msg)
            self.i += 1
            close = _OPEN[c]
            inner = self.items(close)
            self.i += 1  # the closer
            self.depth -= 1
            if c == "[":
                unit: Symbol | Group = Group("seq", tuple(inner))
                if self.peek() in ("+", "*", "?", "{"):
                    raise ValueError("a suffix after '[ ]' (write '(…)*' for zero or more)")
                return _simplify(Item(unit, 0, 1))
            unit = Group("any" if c == "<" else "seq", tuple(inner))
            if c == "<" and len(inner) == 0:  # pragma: no cover - items() never returns []
                raise ValueError("empty group '<>'")
        elif c in ">)]}":
            raise ValueError(f"{c!r} without a matching {_OPEN_OF.get(c, '{')!r}")
        else:
            unit = Symbol(self.symbol())
        lo, hi = self.suffix()
        return _simplify(Item(unit, lo, hi))

    def symbol(self) -> str:
        start = self.i
        depth = 0
        while self.i < len(self.s):
            c = self.s[self.i]
            if c == "(":
                depth += 1
            elif c == ")":
                if depth == 0:
                    break
                depth -= 1
            elif depth == 0 and c in ",<>[]{":
                break
            self.i += 1
        if depth:
            raise ValueError("unbalanced '(' in a symbol")
        name = self.s[start : self.i].rstrip()
        if name and name[-1] in "+*?":  # a trailing suffix belongs to the item, not the name
            self.i = start + len(name) - 1
            name = name[:-1].rstrip()
        name = name.strip()
        if not name:
            raise ValueError("expected a symbol, found an empty item")
        nxt = self.peek()
        if nxt in ("<", "[", "("):
            raise ValueError(f"expected ',' before {nxt!r}")
        return name

    def suffix(self) -> tuple[int, int]:
        c = self.peek()
        if c == "+":
            self.i += 1
            return 1, REPEAT_BOUND
        if c == "*":
            self.i += 1
            return 0, REPEAT_BOUND
        if c == "?":
            self.i += 1
            return 0, 1
        if c == "{":
            end = self.s.find("}", self.i)
            if end < 0:
                raise ValueError("'{' without a matching '}'")
            spec = self.s[self.i + 1 : end].replace(" ", "")
            self.i = end + 1
            parts = spec.split(",")
            if len(parts) > 2 or not all(p.isdigit() and len(p) <= 3 for p in parts):
                raise ValueError(f"expected a count '{{n}}' or '{{m,n}}', found '{{{spec}}}'")
            lo, hi = int(parts[0]), int(parts[-1])
            if hi < 1 or lo > hi:
                raise ValueError(f"expected 0 <= m <= n and n >= 1 in '{{{spec}}}'")
            if hi > MAX_REPEAT:
                raise ValueError(f"expected at most {MAX_REPEAT} repetitions, found '{{{spec}}}'")
            return lo, hi
        nxt = self.peek()
        if nxt and nxt not in ",>)]":
            raise ValueError(f"expected ',' after an item, found {nxt!r}")
        return 1, 1


_OPEN_OF = {v: k for k, v in _OPEN.items()}


def _simplify(item: Item) -> Item:
    """A group of one item is that item (``(a)`` = ``a``, ``[(a, b)]`` = ``[a, b]``)."""
    u = item.unit
    if isinstance(u, Group) and len(u.items) == 1:
        inner = u.items[0]
        if (item.lo, item.hi) == (1, 1):
            return inner
        if (inner.lo, inner.hi) == (1, 1):
            return Item(inner.unit, item.lo, item.hi)
    return item


def parse_body(text: str, known: Collection[str] = ()) -> Group:
    """Parse a rule body (the grammar of the module docstring) into a sequence :class:`Group`.

    ``known``: declared symbols; an item whose whole text is one of them is taken literally. Raises
    :class:`ValueError` with a short reason on malformed text (the caller adds the location).

    >>> parse_body("Pour(water, mug), <a, b>").items[0]
    Item(unit=Symbol(name='Pour(water, mug)'), lo=1, hi=1)
    """
    p = _Parser(text, known)
    items = p.items("")
    return Group("seq", tuple(items))


# -- compiling ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Compiled:
    """A body compiled to plain rules: its alternatives and the generated non-terminals it uses.

    ``alternatives``: (children, order pairs, weight); weights sum to 1. ``generated``: name → its
    alternatives (same shape), in creation order, for the ``x+`` and group non-terminals.
    """

    alternatives: tuple[tuple[tuple[str, ...], tuple[tuple[int, int], ...], float], ...]
    generated: dict[str, tuple[tuple[tuple[str, ...], tuple[tuple[int, int], ...], float], ...]] = field(
        default_factory=dict
    )


_Alt = tuple[tuple[str, ...], frozenset[tuple[int, int]], float]


def _sources(n: int, pairs: frozenset[tuple[int, int]]) -> list[int]:
    has_pred = {j for _, j in pairs}
    return [k for k in range(n) if k not in has_pred]


def _sinks(n: int, pairs: frozenset[tuple[int, int]]) -> list[int]:
    has_succ = {i for i, _ in pairs}
    return [k for k in range(n) if k not in has_succ]


class _Compiler:
    def __init__(self, lhs: str) -> None:
        self.lhs = lhs
        self.generated: dict[str, tuple[tuple[tuple[str, ...], tuple[tuple[int, int], ...], float], ...]] = {}

    def check(self, alts: list[_Alt]) -> list[_Alt]:
        if len(alts) > MAX_ALTERNATIVES:
            msg = (
                f"the optional items of this body give more than {MAX_ALTERNATIVES} alternatives "
                "(expected fewer optional items in one rule; move some into a sub-goal)"
            )
            raise ValueError(msg)
        return alts

    def group(self, g: Group) -> list[_Alt]:
        parts = [self.item(it) for it in g.items]
        out: list[_Alt] = []
        for combo in itertools.product(*parts):
            kids: list[str] = []
            pairs: set[tuple[int, int]] = set()
            prev_sinks: list[int] = []
            w = 1.0
            for children, order, weight in combo:
                off = len(kids)
                kids.extend(children)
                pairs.update((i + off, j + off) for i, j in order)
                w *= weight
                if g.kind == "seq" and children:
                    srcs = [k + off for k in _sources(len(children), order)]
                    pairs.update((i, j) for i in prev_sinks for j in srcs)
                    prev_sinks = [k + off for k in _sinks(len(children), order)]
            out.append((tuple(kids), frozenset(pairs), w))
            self.check(out)
        return out

    def item(self, it: Item) -> list[_Alt]:
        if it.hi > 1:
            name = self.repeat(it)
            alts: list[_Alt] = [((name,), frozenset(), 1.0)]
            if it.lo == 0:
                alts = [((name,), frozenset(), 0.5), ((), frozenset(), 0.5)]
            return alts
        base = [((it.unit.name,), frozenset(), 1.0)] if isinstance(it.unit, Symbol) else self.group(it.unit)
        if it.lo == 0:
            return self.check([*((c, o, w * 0.5) for c, o, w in base), ((), frozenset(), 0.5)])
        return base

    def unit_symbol(self, u: Symbol | Group) -> str:
        """A symbol standing for the unit: the symbol itself, or a generated non-terminal for a group."""
        if isinstance(u, Symbol):
            return u.name
        name = u.text()
        if name not in self.generated:
            self.generated[name] = ()  # reserve (a group cannot contain itself)
            self.generated[name] = _freeze(self.group(u))
        return name

    def repeat(self, it: Item) -> str:
        unit = self.unit_symbol(it.unit)
        name = Item(Symbol(unit), it.lo, it.hi).text()
        if name not in self.generated:
            counts = range(max(it.lo, 1), it.hi + 1)
            alts = [((unit,) * k, frozenset((i, i + 1) for i in range(k - 1)), 1.0 / len(counts)) for k in counts]
            self.generated[name] = _freeze(alts)
        return name


def _freeze(alts: Sequence[_Alt]) -> tuple[tuple[tuple[str, ...], tuple[tuple[int, int], ...], float], ...]:
    return tuple((c, tuple(sorted(o)), w) for c, o, w in alts)


def compile_body(body: Group, *, lhs: str) -> Compiled:
    """Compile a parsed body of a rule for ``lhs`` to plain alternatives (see :class:`Compiled`).

    Raises :class:`ValueError` when an alternative would have no child (every item optional and absent)
    or there are too many alternatives.
    """
    c = _Compiler(lhs)
    alts = c.group(body)
    empty = [a for a in alts if not a[0]]
    if empty:
        msg = "every item of this body is optional, so it could be empty (expected at least one required item)"
        raise ValueError(msg)
    return Compiled(_freeze(alts), c.generated)


# -- the paper's block notation: children and order pairs <-> text --------------------------------------
def body_order(blocks: Sequence[Sequence[str]]) -> tuple[tuple[str, ...], tuple[tuple[int, int], ...]]:
    """Children and order pairs of a block list: every child of a block precedes every child of the next."""
    children: list[str] = []
    spans: list[range] = []
    for b in blocks:
        spans.append(range(len(children), len(children) + len(b)))
        children.extend(b)
    pairs = sorted((i, j) for a, b in itertools.pairwise(spans) for i in a for j in b)
    return tuple(children), tuple(pairs)


def blocks_of(children: Sequence[str], order: Collection[tuple[int, int]]) -> list[list[str]] | None:
    """The block notation that gives exactly ``order`` over ``children``, or None when there is none."""
    n = len(children)
    pairs = set(order)
    preds: dict[int, set[int]] = {j: set() for j in range(n)}
    for i, j in pairs:
        preds[j].add(i)
    sizes: list[int] = []
    start, prev = 0, set[int]()
    while start < n:
        end = start
        while end < n and preds[end] == prev:
            end += 1
        if end == start:
            return None
        sizes.append(end - start)
        prev = set(range(start, end))
        start = end
    blocks, k = [], 0
    for s in sizes:
        blocks.append(list(children[k : k + s]))
        k += s
    return blocks if set(body_order(blocks)[1]) == pairs else None


def format_blocks(blocks: Sequence[Sequence[str]]) -> str:
    """``[["a", "b"], ["c"]]`` → ``"<a, b>, c"``."""
    return ", ".join(b[0] if len(b) == 1 else "<" + ", ".join(b) + ">" for b in blocks)


def format_body(children: Sequence[str], order: Collection[tuple[int, int]]) -> tuple[str, tuple[tuple[int, int], ...]]:
    """The body text and the explicit order pairs (empty when the notation says it all)."""
    blocks = blocks_of(children, order)
    if blocks is not None:
        return format_blocks(blocks), ()
    return "<" + ", ".join(children) + ">", tuple(sorted(order))
