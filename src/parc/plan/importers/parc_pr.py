"""Importer of the PARC authors' integer plan-library format (jean-massardi/PARC-PR, ``bibliotheque_plan.txt``).

The format lists symbol ids and rules::

    Goals(4,3,2,0,1)
    Terminals(29,28,27,26,21,20,22,23,24,25)
    NonTerminals(14,21,...,-1,...)
    Rules(34(19(23,21,25),((0,1)))
    33(19(24,24,24),((0,2),(1,2)))
    ...
    0(-1(0),()) ...)

A rule is ``ID(LHS(C1,C2,...),((i,j),...))`` where ``(i,j)`` says child ``i`` comes before child ``j``;
several rules with one LHS are OR alternatives (uniform decision model); the LHS ``-1`` is the root,
whose rules ``-1(g)`` define the goals' prior (uniform when each goal has one root rule). The authors'
``NonTerminals`` list also names the terminals; they are told apart by ``Terminals``.

Readable names: goals become ``Goal<id>``, other non-terminals ``Sub<id>``. In the authors' colour
experiment (paper §V, experiment 2) terminals 20–24 are the blue, red, orange, green and yellow balls held
briefly and 25–29 the same colours held long. With ``collapse=True`` (the paper's 5-action form) 25–29
become 20–24 and the actions are ``Hold(blue)`` … ``Hold(yellow)``; with ``collapse=False`` they stay 10
actions ``HoldShort(blue)`` … and ``HoldLong(blue)`` …. Any other terminal id ``n`` is named ``Action<n>``.
The authors' rule ids are kept as rule labels (``pr34``). Non-terminals that no goal reaches are dropped
unless ``prune_unreachable=False``; terminals are always kept (they are the observation alphabet).
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from pathlib import Path

from parc import safeyaml
from parc.errors import PlanLibraryError
from parc.plan.library import LibraryFieldError, PlanLibrary, PlanLibraryWarning, Rule
from parc.plan.noise import NoiseModel

__all__ = ["COLOURS", "dumps_parc_pr", "load_parc_pr", "loads_parc_pr", "terminal_name"]

COLOURS = ("blue", "red", "orange", "green", "yellow")
_SHORT0, _LONG0 = 20, 25

_TOKEN = re.compile(r"\s*(?:(-?\d+)|([A-Za-z_]\w*)|(.))?", re.S)


@dataclass(frozen=True, slots=True)
class _Tok:
    kind: str  # "int", "name", "punct", "end"
    text: str
    line: int


def _tokenize(text: str, source: str) -> list[_Tok]:
    toks: list[_Tok] = []
    pos, line = 0, 1
    n = len(text)
    while pos < n:
        m = _TOKEN.match(text, pos)
        assert m is not None
        ws_end = m.start(1) if m.group(1) else m.start(2) if m.group(2) else m.start(3) if m.group(3) else m.end()
        line += text.count("\n", pos, ws_end)
        if m.group(1) is not None:
            toks.append(_Tok("int", m.group(1), line))
        elif m.group(2) is not None:
            toks.append(_Tok("name", m.group(2), line))
        elif m.group(3) is not None:
            ch = m.group(3)
            if ch not in "(),":
                msg = f"{source}:{line}: unexpected character {ch!r} (expected digits, '(', ')' or ',')"
                raise PlanLibraryError(msg)
            toks.append(_Tok("punct", ch, line))
        pos = m.end()
    toks.append(_Tok("end", "end of file", line))
    return toks


class _Parser:
    def __init__(self, text: str, source: str) -> None:
        self.toks = _tokenize(text, source)
        self.i = 0
        self.source = source

    @property
    def tok(self) -> _Tok:
        return self.toks[self.i]

    def fail(self, expected: str) -> PlanLibraryError:
        t = self.tok
        shown = t.text if len(t.text) <= 40 else t.text[:40] + "..."
        return PlanLibraryError(f"{self.source}:{t.line}: expected {expected}, found {shown!r}")

    def punct(self, ch: str) -> None:
        if self.tok.kind != "punct" or self.tok.text != ch:
            raise self.fail(f"{ch!r}")
        self.i += 1

    def peek(self, ch: str) -> bool:
        return self.tok.kind == "punct" and self.tok.text == ch

    def integer(self) -> int:
        if self.tok.kind != "int":
            raise self.fail("an integer symbol id")
        if len(self.tok.text.lstrip("-")) > 18:
            t = self.tok
            msg = f"{self.source}:{t.line}: expected an integer symbol id, found a number of {len(t.text)} digits"
            raise PlanLibraryError(msg)
        v = int(self.tok.text)
        self.i += 1
        return v

    def int_list(self) -> list[int]:
        """``(a, b, ...)`` possibly empty."""
        self.punct("(")
        out: list[int] = []
        if not self.peek(")"):
            out.append(self.integer())
            while self.peek(","):
                self.i += 1
                out.append(self.integer())
        self.punct(")")
        return out

    def pairs(self) -> list[tuple[int, int]]:
        """``((i,j),(k,l))`` possibly ``()``."""
        self.punct("(")
        out: list[tuple[int, int]] = []
        while self.peek("("):
            self.i += 1
            a = self.integer()
            self.punct(",")
            b = self.integer()
            self.punct(")")
            out.append((a, b))
            if self.peek(","):
                self.i += 1
        self.punct(")")
        return out


@dataclass(frozen=True, slots=True)
class _RawRule:
    rid: int
    lhs: int
    children: tuple[int, ...]
    order: tuple[tuple[int, int], ...]
    line: int


def _parse(text: str, source: str) -> tuple[dict[str, tuple[list[int], int]], list[_RawRule]]:
    p = _Parser(text, source)
    lists: dict[str, tuple[list[int], int]] = {}
    rules: list[_RawRule] = []
    saw_rules = False
    while p.tok.kind != "end":
        if p.tok.kind != "name":
            raise p.fail("a section name (Goals, Terminals, NonTerminals or Rules)")
        name, line = p.tok.text, p.tok.line
        p.i += 1
        if name in ("Goals", "Terminals", "NonTerminals"):
            if name in lists:
                msg = f"{source}:{line}: duplicate section {name} (first on line {lists[name][1]})"
                raise PlanLibraryError(msg)
            lists[name] = (p.int_list(), line)
        elif name == "Rules":
            saw_rules = True
            p.punct("(")
            while p.tok.kind == "int":
                rline = p.tok.line
                rid = p.integer()
                p.punct("(")
                lhs = p.integer()
                children = p.int_list()
                p.punct(",")
                order = p.pairs()
                p.punct(")")
                rules.append(_RawRule(rid, lhs, tuple(children), tuple(order), rline))
                if p.peek(","):
                    p.i += 1
            p.punct(")")
        else:
            msg = f"{source}:{line}: unknown section {name!r} (expected Goals, Terminals, NonTerminals or Rules)"
            raise PlanLibraryError(msg)
    for need in ("Goals", "Terminals"):
        if need not in lists:
            msg = f"{source}:{p.tok.line}: missing section {need}(...) (expected Goals, Terminals, NonTerminals and Rules)"
            raise PlanLibraryError(msg)
    if not saw_rules:
        msg = f"{source}:{p.tok.line}: missing section Rules(...) (expected Goals, Terminals, NonTerminals and Rules)"
        raise PlanLibraryError(msg)
    return lists, rules


def terminal_name(tid: int, *, collapse: bool) -> str:
    """Readable name of a terminal id of the authors' colour experiment.

    >>> terminal_name(25, collapse=True), terminal_name(25, collapse=False), terminal_name(7, collapse=True)
    ('Hold(blue)', 'HoldLong(blue)', 'Action7')
    """
    if _SHORT0 <= tid < _SHORT0 + len(COLOURS):
        c = COLOURS[tid - _SHORT0]
        return f"Hold({c})" if collapse else f"HoldShort({c})"
    if _LONG0 <= tid < _LONG0 + len(COLOURS):
        c = COLOURS[tid - _LONG0]
        return f"Hold({c})" if collapse else f"HoldLong({c})"
    return f"Action{tid}"


def loads_parc_pr(
    text: str,
    *,
    collapse: bool = True,
    source: str = "<string>",
    name: str = "",
    noise: NoiseModel | None = None,
    description: str = "",
    prune_unreachable: bool = True,
) -> PlanLibrary:
    """Parse the integer format from a string (see the module docstring); errors name ``source:line``."""
    lists, raw = _parse(text, source)
    goal_ids, gline = lists["Goals"]
    term_ids, tline = lists["Terminals"]
    nt_listed = lists.get("NonTerminals", ([], 0))[0]
    terms = set(term_ids)
    if len(terms) != len(term_ids):
        dup = next(t for t in term_ids if term_ids.count(t) > 1)
        msg = f"{source}:{tline}: duplicate terminal id {dup} in Terminals(...)"
        raise PlanLibraryError(msg)
    if len(set(goal_ids)) != len(goal_ids):
        dup = next(g for g in goal_ids if goal_ids.count(g) > 1)
        msg = f"{source}:{gline}: duplicate goal id {dup} in Goals(...)"
        raise PlanLibraryError(msg)
    for g in goal_ids:
        if g in terms:
            msg = f"{source}:{gline}: goal {g} is listed in Terminals(...) (expected a non-terminal)"
            raise PlanLibraryError(msg)
    seen_ids: dict[int, int] = {}
    for r in raw:
        if r.rid in seen_ids:
            msg = f"{source}:{r.line}: duplicate rule id {r.rid} (first on line {seen_ids[r.rid]})"
            raise PlanLibraryError(msg)
        seen_ids[r.rid] = r.line
    nt_ids = ({*nt_listed, *goal_ids, *(r.lhs for r in raw)} - terms) - {-1}
    known = terms | nt_ids
    for r in raw:
        if r.lhs in terms:
            msg = (
                f"{source}:{r.line}: rule {r.rid} has terminal {r.lhs} as its left-hand side (terminals have no rules)"
            )
            raise PlanLibraryError(msg)
        for c in r.children:
            if c == -1 or c not in known:
                msg = f"{source}:{r.line}: rule {r.rid}: undefined symbol {c} (expected a terminal or non-terminal id)"
                raise PlanLibraryError(msg)
        for i, j in r.order:
            if not (0 <= i < len(r.children) and 0 <= j < len(r.children)) or i == j:
                msg = (
                    f"{source}:{r.line}: rule {r.rid}: order pair ({i},{j}) out of range "
                    f"(expected distinct child indices in 0..{len(r.children) - 1})"
                )
                raise PlanLibraryError(msg)
    # goal prior from the root rules -1(g)
    weight = dict.fromkeys(goal_ids, 0.0)
    for r in raw:
        if r.lhs != -1:
            continue
        if len(r.children) != 1 or r.children[0] not in weight:
            msg = f"{source}:{r.line}: root rule {r.rid}: expected -1(goal) with one goal id of Goals(...), found {list(r.children)}"
            raise PlanLibraryError(msg)
        weight[r.children[0]] += 1.0
    if not any(weight.values()):
        weight = dict.fromkeys(goal_ids, 1.0)

    def tmap(t: int) -> int:
        return t - (_LONG0 - _SHORT0) if collapse and _LONG0 <= t < _LONG0 + len(COLOURS) else t

    goal_set = set(goal_ids)
    if prune_unreachable:
        reach, stack = set(goal_ids), list(goal_ids)
        while stack:
            s = stack.pop()
            for r in raw:
                if r.lhs == s:
                    for c in r.children:
                        if c not in reach:
                            reach.add(c)
                            stack.append(c)
        nt_ids &= reach
        raw = [r for r in raw if r.lhs == -1 or r.lhs in reach]

    def sym(s: int) -> str:
        if s in terms:
            return terminal_name(tmap(s), collapse=collapse)
        return f"Goal{s}" if s in goal_set else f"Sub{s}"

    terminal_syms = sorted({tmap(t) for t in term_ids})
    goals_sorted = sorted(goal_ids)
    others = sorted(nt_ids - goal_set)
    nt_order = {s: k for k, s in enumerate([*goals_sorted, *others])}
    body = sorted((r for r in raw if r.lhs != -1), key=lambda r: (nt_order[r.lhs], r.rid))
    rules = []
    for r in body:
        try:
            rules.append(Rule(sym(r.lhs), tuple(sym(c) for c in r.children), r.order, None, f"pr{r.rid}"))
        except LibraryFieldError as e:
            msg = f"{source}:{r.line}: rule {r.rid}: {e.detail}"
            raise PlanLibraryError(msg) from None
    decl: dict[str, int] = {sym(g): gline for g in goal_ids}
    for r in raw:
        if r.lhs != -1:
            decl.setdefault(sym(r.lhs), r.line)
    nt_line = lists.get("NonTerminals", ([], 0))[1]
    for nt in nt_ids:
        decl.setdefault(sym(nt), nt_line or 1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            lib = PlanLibrary(
                terminals=tuple(terminal_name(t, collapse=collapse) for t in terminal_syms),
                nonterminals=tuple(sym(s) for s in [*goals_sorted, *others]),
                goals=tuple(sym(g) for g in goals_sorted),
                rules=tuple(rules),
                goal_priors=tuple(weight[g] / sum(weight.values()) for g in goals_sorted),
                noise=noise if noise is not None else NoiseModel(),
                name=name,
                description=description,
            )
        except LibraryFieldError as e:
            raise PlanLibraryError(_locate(source, e.field, e.symbols, str(e), body, decl, tline)) from None
    for w in caught:
        m = w.message
        if isinstance(m, PlanLibraryWarning):
            text = _locate(source, m.field, m.symbols, str(m), body, decl, tline)
            warnings.warn(text, PlanLibraryWarning, stacklevel=3)
        else:  # pragma: no cover - not ours
            warnings.warn_explicit(m, w.category, w.filename, w.lineno)
    return lib


def _locate(
    source: str,
    field: str | None,
    symbols: tuple[str, ...],
    message: str,
    body: list[_RawRule],
    decl: dict[str, int],
    tline: int,
) -> str:
    """``source:line: message`` for a model problem: the rule's line, else the first symbol's declaration."""
    m = re.match(r"rules\[(\d+)\]", field or "")
    if m and int(m.group(1)) < len(body):
        return f"{source}:{body[int(m.group(1))].line}: {message}"
    line = next((decl[s] for s in symbols if s in decl), None)
    if line is None and (field or "").startswith(("terminals", "noise")):
        line = tline
    return f"{source}:{line}: {message}" if line is not None else f"{source}:1: {message}"


def load_parc_pr(
    path: str | Path,
    *,
    collapse: bool = True,
    name: str | None = None,
    noise: NoiseModel | None = None,
    description: str = "",
    prune_unreachable: bool = True,
) -> PlanLibrary:
    """Read a PARC-PR integer plan library file (see the module docstring); errors name ``path:line``.

    ``name`` defaults to the file's stem; ``noise`` defaults to no noise (the file has none).
    With ``prune_unreachable`` (default) non-terminals that no goal can reach, and their rules, are dropped
    (the authors' experiment-2 library has one, ``Sub14``, an artefact of drawing children with
    replacement); otherwise they are kept and :class:`~parc.plan.library.PlanLibraryWarning` says so.
    """
    p = Path(path)
    text = safeyaml.read_text(p, error=PlanLibraryError, what="the plan library")
    return loads_parc_pr(
        text,
        collapse=collapse,
        source=str(p),
        name=p.stem if name is None else name,
        noise=noise,
        description=description,
        prune_unreachable=prune_unreachable,
    )


def _ids(lib: PlanLibrary) -> dict[str, int]:
    """Symbol ids: the importer's own names map back to their ids; anything else is numbered afresh."""
    back: dict[str, int] = {}
    for tid in range(_SHORT0, _LONG0 + len(COLOURS)):
        for collapse in (True, False):
            back.setdefault(terminal_name(tid, collapse=collapse), tid)
    out: dict[str, int] = {}
    for sym in lib.terminals:
        m = re.fullmatch(r"Action(\d+)", sym)
        out[sym] = int(m.group(1)) if m else back.get(sym, -2)
    for sym in lib.nonterminals:
        m = re.fullmatch(r"(?:Goal|Sub)(\d+)", sym)
        out[sym] = int(m.group(1)) if m else -2
    ids = [v for v in out.values() if v >= 0]
    if -2 in out.values() or len(set(ids)) != len(ids):
        ordered = [*lib.goals, *(n for n in lib.nonterminals if n not in lib.goals), *lib.terminals]
        out = {sym: k for k, sym in enumerate(ordered)}
    return out


def dumps_parc_pr(lib: PlanLibrary) -> str:
    """The library in the PARC authors' integer format (readable by their solvers and :func:`loads_parc_pr`).

    The format has symbol ids only and no decision probabilities or noise model: names are replaced by
    ids (the importer's own names ``Goal3``, ``Sub12``, ``Hold(red)`` … keep their ids), goal priors are kept
    only when they are uniform, and a :class:`PlanLibraryWarning` says what was lost.
    """
    ids = _ids(lib)
    lost = []
    if any(not _uniform([r.probability or 0.0 for r in lib.rules_for(nt)]) for nt in lib.nonterminals):
        lost.append("decision probabilities (the format has uniform OR choices)")
    assert lib.goal_priors is not None
    if not _uniform(list(lib.goal_priors)):
        lost.append("goal priors (the format has a uniform prior)")
    if lib.noise != NoiseModel():
        lost.append("the noise model")
    if lost:
        warnings.warn(f"PARC-PR integer format: {', '.join(lost)} not written", PlanLibraryWarning, stacklevel=2)

    def join(xs: list[int]) -> str:
        return ",".join(str(x) for x in xs)

    lines = [
        f"Goals({join([ids[g] for g in lib.goals])}) ",
        f"Terminals({join([ids[t] for t in lib.terminals])}) ",
        f"NonTerminals({join([*(ids[n] for n in lib.nonterminals), -1, *(ids[t] for t in lib.terminals)])}) ",
    ]
    labels = [r.label for r in lib.rules]
    use_labels = all(re.fullmatch(r"pr\d+", x) for x in labels) and len(set(labels)) == len(labels)
    taken = {int(x[2:]) for x in labels} if use_labels else set()
    next_id = 0

    def fresh() -> int:
        nonlocal next_id
        while next_id in taken:
            next_id += 1
        taken.add(next_id)
        return next_id

    entries = []
    for g in lib.goals:
        entries.append(f"{fresh()}(-1({ids[g]}),())")
    for r in lib.rules:
        rid = int(r.label[2:]) if use_labels else fresh()
        pairs = ",".join(f"({i},{j})" for i, j in r.order)
        entries.append(f"{rid}({ids[r.lhs]}({join([ids[c] for c in r.children])}),({pairs}))")
    lines.append("Rules(" + " \n".join(entries) + ")")
    return "\n".join(lines) + "\n"


def _uniform(values: list[float]) -> bool:
    return all(abs(v - values[0]) <= 1e-12 for v in values)
