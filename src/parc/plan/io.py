"""Reading and writing plan libraries (the YAML format of ``docs/plan-library-format.md``).

:func:`load_library` accepts a YAML file (``.yaml``/``.yml``), a PARC-PR integer file (``.txt``,
:mod:`parc.plan.importers.parc_pr`) or the name of an example (:func:`list_examples`).

The YAML format in brief (every field is documented in ``docs/plan-library-format.md``)::

    name: toy
    terminals: [Hold(kettle), Hold(mug), Hold(tea)]
    goals: [Tea]                       # or a mapping goal -> prior
    rules:
      Tea: <Hold(kettle), Hold(mug)>, Hold(tea)     # 'a, b' sequence, '<a, b>' any order
    noise: {mislabeled: 0.3, missing: 0.05, extraneous: 0.05}

Files are read with PyYAML's safe loader only. Every error names ``file:line``, the field and what was
expected and found; non-fatal problems are :class:`~parc.plan.library.PlanLibraryWarning` with the same
location. :func:`dump_library` writes a tidy file that reads back to an equal library.

>>> lib = loads_library('''
... terminals: [a, b, c]
... goals: [G]
... rules:
...   G: <a, b>, c
... ''')
>>> lib.rules[0].order
((0, 2), (1, 2))
>>> loads_library(dump_library(lib)) == lib
True
"""

from __future__ import annotations

import itertools
import json
import math
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from parc.errors import PlanLibraryError, SinkError
from parc.plan.examples import example_description, list_examples, load_example
from parc.plan.library import PlanLibrary, PlanLibraryWarning, Rule
from parc.plan.noise import NoiseModel, NoiseSpec

__all__ = [
    "PARC_PR_SUFFIXES",
    "YAML_SUFFIXES",
    "body_order",
    "dump_library",
    "example_description",
    "format_rule_body",
    "list_examples",
    "load_library",
    "loads_library",
    "parse_body",
    "save_library",
]

YAML_SUFFIXES = (".yaml", ".yml")
PARC_PR_SUFFIXES = (".txt",)

TOP_KEYS = ("name", "description", "terminals", "goals", "rules", "noise")
RULE_KEYS = ("body", "order", "probability", "label")
NOISE_KEYS = ("mislabeled", "missing", "extraneous", "extraneous_distribution", "actions")
ACTION_NOISE_KEYS = ("mislabeled", "missing", "extraneous", "confusion")


# -- rule bodies in the paper's notation ------------------------------------------------------------
def parse_body(text: str) -> list[list[str]]:
    """Split a rule body into blocks: ``"<a, b>, c"`` → ``[["a", "b"], ["c"]]``.

    Blocks follow each other in order; the symbols inside ``< >`` may come in any order. Commas inside
    parentheses belong to the symbol (``Pour(water, mug)``). Raises :class:`ValueError` with a short
    reason on malformed text (the caller adds the location).

    >>> parse_body("Pour(water, mug), <a, b>")
    [['Pour(water, mug)'], ['a', 'b']]
    """
    blocks: list[list[str]] = []
    group: list[str] | None = None
    cur: list[str] = []
    depth = 0
    expect_sep = False  # right after a closing '>' only ',' or the end may follow

    def end_symbol(final: bool) -> None:
        nonlocal expect_sep
        sym = "".join(cur).strip()
        cur.clear()
        if expect_sep:
            if sym:
                raise ValueError(f"expected ',' after '>', found {sym!r}")
            expect_sep = False
            return
        if not sym:
            raise ValueError("expected a symbol, found an empty item" + (" at the end" if final else ""))
        if group is not None:
            group.append(sym)
        else:
            blocks.append([sym])

    for ch in text:
        if depth == 0 and ch == "<":
            if group is not None:
                raise ValueError("nested '<' (groups cannot be nested; use explicit 'order:' pairs)")
            if "".join(cur).strip() or expect_sep:
                raise ValueError("expected ',' before '<'")
            cur.clear()
            group = []
        elif depth == 0 and ch == ">":
            if group is None:
                raise ValueError("'>' without a matching '<'")
            end_symbol(False)
            if not group:
                raise ValueError("empty group '<>'")
            blocks.append(group)
            group = None
            expect_sep = True
        elif depth == 0 and ch == ",":
            end_symbol(False)
        else:
            if ch == "(":
                depth += 1
            elif ch == ")":
                depth -= 1
                if depth < 0:
                    raise ValueError("')' without a matching '('")
            cur.append(ch)
    if depth:
        raise ValueError("unbalanced '(' in a symbol")
    if group is not None:
        raise ValueError("'<' without a matching '>'")
    if "".join(cur).strip() or not expect_sep:
        end_symbol(True)
    return blocks


def body_order(blocks: Sequence[Sequence[str]]) -> tuple[tuple[str, ...], tuple[tuple[int, int], ...]]:
    """Children and order pairs of a block list: every child of a block precedes every child of the next."""
    children: list[str] = []
    spans: list[range] = []
    for b in blocks:
        spans.append(range(len(children), len(children) + len(b)))
        children.extend(b)
    pairs = sorted((i, j) for a, b in itertools.pairwise(spans) for i in a for j in b)
    return tuple(children), tuple(pairs)


def _blocks_of(rule: Rule) -> list[list[str]] | None:
    """The block notation that gives exactly ``rule.order``, or None when there is none."""
    n = len(rule.children)
    order = set(rule.order)
    preds: dict[int, set[int]] = {j: set() for j in range(n)}
    for i, j in order:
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
        blocks.append(list(rule.children[k : k + s]))
        k += s
    return blocks if set(body_order(blocks)[1]) == order else None


def format_rule_body(rule: Rule) -> tuple[str, tuple[tuple[int, int], ...]]:
    """The body text and the explicit order pairs (empty when the notation says it all) of ``rule``."""
    blocks = _blocks_of(rule)
    if blocks is not None:
        return _join_blocks(blocks), ()
    return "<" + ", ".join(rule.children) + ">", rule.order


def _join_blocks(blocks: Sequence[Sequence[str]]) -> str:
    return ", ".join(b[0] if len(b) == 1 else "<" + ", ".join(b) + ">" for b in blocks)


# -- reading: YAML nodes with their lines -----------------------------------------------------------
@dataclass
class _Loc:
    line: int
    path: str


_PLAIN_TAGS = {"tag:yaml.org,2002:map", "tag:yaml.org,2002:seq", "tag:yaml.org,2002:omap"}


class _Reader:
    """Turns a composed YAML node tree into model objects, remembering where each model field came from."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.where: dict[str, _Loc] = {}
        self._constructor = yaml.SafeLoader("")

    # errors and locations
    def err(self, node: yaml.Node | None, path: str, text: str) -> PlanLibraryError:
        line = node.start_mark.line + 1 if node is not None else 1
        return PlanLibraryError(f"{self.source}:{line}: {path}: {text}")

    def note(self, model_path: str, node: yaml.Node, path: str) -> None:
        self.where[model_path] = _Loc(node.start_mark.line + 1, path)

    # typed access
    def value(self, node: yaml.Node) -> Any:
        try:
            return self._constructor.construct_object(node, deep=True)
        except yaml.YAMLError as e:
            raise self.err(node, "value", f"cannot read this value ({e})") from e

    def tag_ok(self, node: yaml.Node, path: str) -> None:
        if node.tag not in _PLAIN_TAGS:
            raise self.err(node, path or "library", f"unsupported YAML tag {node.tag!r} (expected plain YAML values)")

    def mapping(self, node: yaml.Node, path: str, keys: Sequence[str] | None) -> list[tuple[str, yaml.Node, yaml.Node]]:
        if not isinstance(node, yaml.MappingNode):
            raise self.err(node, path or "library", f"expected a mapping, found {_kind(node)}")
        self.tag_ok(node, path)
        out: list[tuple[str, yaml.Node, yaml.Node]] = []
        seen: dict[str, int] = {}
        for k, v in node.value:
            key = self.value(k)
            if not isinstance(key, str):
                raise self.err(k, path, f"expected a name as key, found {key!r}")
            if key in seen:
                raise self.err(k, path, f"duplicate name {key!r} (already given on line {seen[key]})")
            if keys is not None and key not in keys:
                raise self.err(
                    k, f"{path}.{key}" if path else key, f"unknown key {key!r} (expected one of: {', '.join(keys)})"
                )
            seen[key] = k.start_mark.line + 1
            out.append((key, k, v))
        return out

    def seq(self, node: yaml.Node, path: str) -> list[yaml.Node]:
        if not isinstance(node, yaml.SequenceNode):
            raise self.err(node, path, f"expected a list, found {_kind(node)}")
        self.tag_ok(node, path)
        return list(node.value)

    def string(self, node: yaml.Node, path: str) -> str:
        v = self.value(node) if isinstance(node, yaml.ScalarNode) else None
        if not isinstance(v, str) or not v.strip():
            raise self.err(node, path, f"expected a non-empty name, found {_show(self, node)}")
        return v.strip()

    def text(self, node: yaml.Node, path: str) -> str:
        v = self.value(node) if isinstance(node, yaml.ScalarNode) else None
        if v is None:
            return ""
        if not isinstance(v, str):
            raise self.err(node, path, f"expected text, found {_show(self, node)}")
        return v

    def number(self, node: yaml.Node, path: str, *, unit: bool = False) -> float:
        v = self.value(node) if isinstance(node, yaml.ScalarNode) else None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(node, path, f"expected a number, found {_show(self, node)}")
        if v < 0:
            raise self.err(node, path, f"expected a number >= 0, found {v!r} (negative)")
        if unit and v > 1:
            raise self.err(node, path, f"expected a probability in [0, 1], found {v!r}")
        return float(v)

    def integer(self, node: yaml.Node, path: str) -> int:
        v = self.value(node) if isinstance(node, yaml.ScalarNode) else None
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(node, path, f"expected a child index (an integer), found {_show(self, node)}")
        return v

    # the document
    def library(self, root: yaml.Node | None) -> PlanLibrary:
        if root is None or (isinstance(root, yaml.ScalarNode) and self.value(root) is None):
            msg = f"{self.source}:1: empty library: expected a mapping with terminals, goals and rules, found nothing"
            raise PlanLibraryError(msg)
        items = {k: (kn, v) for k, kn, v in self.mapping(root, "", TOP_KEYS)}
        for need in ("terminals", "goals", "rules"):
            if need not in items:
                if not any(k in items for k in ("terminals", "goals", "rules")):
                    msg = f"{self.source}:1: empty library: expected terminals, goals and rules, found none of them"
                    raise PlanLibraryError(msg)
                raise self.err(root, need, f"missing key {need!r} (expected terminals, goals and rules)")
        name = self.text(items["name"][1], "name") if "name" in items else ""
        description = self.text(items["description"][1], "description") if "description" in items else ""
        # terminals
        tnode = items["terminals"][1]
        terminals: list[str] = []
        for k, n in enumerate(self.seq(tnode, "terminals")):
            t = self.string(n, f"terminals[{k}]")
            if t in terminals:
                first = self.where[f"terminals[{terminals.index(t)}]"].line
                raise self.err(n, f"terminals[{k}]", f"duplicate name {t!r} (already declared on line {first})")
            terminals.append(t)
            self.note(f"terminals[{k}]", n, f"terminals[{k}]")
            self.where.setdefault(f"decl:{terminals[-1]}", _Loc(n.start_mark.line + 1, f"terminals[{k}]"))
        self.note("terminals", tnode, "terminals")
        # goals
        gnode = items["goals"][1]
        self.note("goals", gnode, "goals")
        self.note("goal_priors", gnode, "goals")
        goals: list[str] = []
        priors: list[float] | None = None
        if isinstance(gnode, yaml.SequenceNode):
            for k, n in enumerate(gnode.value):
                goals.append(self.string(n, f"goals[{k}]"))
                self.note(f"goals[{k}]", n, f"goals[{k}]")
        else:
            priors = []
            for k, (g, kn, v) in enumerate(self.mapping(gnode, "goals", None)):
                goals.append(g.strip())
                priors.append(self.number(v, f"goals.{g}"))
                self.note(f"goals[{k}]", kn, f"goals.{g}")
                self.note(f"goals[{k}].prior", v, f"goals.{g}")
        # rules
        rnode = items["rules"][1]
        self.note("rules", rnode, "rules")
        self.note("nonterminals", rnode, "rules")
        tset = set(terminals)
        nonterminals: list[str] = []
        rules: list[Rule] = []
        for lhs, kn, v in self.mapping(rnode, "rules", None):
            lhs = lhs.strip()
            if lhs in tset:
                raise self.err(
                    kn,
                    f"rules.{lhs}",
                    f"expected a non-terminal, found terminal action {lhs!r} (terminals have no rules)",
                )
            self.note(f"nonterminals[{len(nonterminals)}]", kn, f"rules.{lhs}")
            self.where.setdefault(f"decl:{lhs}", _Loc(kn.start_mark.line + 1, f"rules.{lhs}"))
            nonterminals.append(lhs)
            alts = v.value if isinstance(v, yaml.SequenceNode) else [v]
            if not alts:
                raise self.err(v, f"rules.{lhs}", "expected at least one rule body, found an empty list")
            for a, alt in enumerate(alts):
                path = f"rules.{lhs}[{a}]" if isinstance(v, yaml.SequenceNode) else f"rules.{lhs}"
                rules.append(self.rule(lhs, alt, path, len(rules)))
        # every child must be declared: a terminal action or a non-terminal with rules
        declared = tset | set(nonterminals)
        for r, rule in enumerate(rules):
            for c, child in enumerate(rule.children):
                if child not in declared:
                    loc = self.where[f"rules[{r}].children[{c}]"]
                    msg = (
                        f"{self.source}:{loc.line}: {loc.path}: undefined symbol {child!r} in the rule for {rule.lhs!r} "
                        "(expected a terminal action listed in 'terminals' or a non-terminal with rules)"
                    )
                    raise PlanLibraryError(msg)
        # noise
        noise = self.noise(items["noise"][1], tset) if "noise" in items else NoiseModel()
        return self.build(
            lambda: PlanLibrary(
                terminals=tuple(terminals),
                nonterminals=tuple(nonterminals),
                goals=tuple(goals),
                rules=tuple(rules),
                goal_priors=None if priors is None else tuple(priors),
                noise=noise,
                name=name,
                description=description,
            ),
            root,
        )

    def rule(self, lhs: str, node: yaml.Node, path: str, r: int) -> Rule:
        probability: float | None = None
        label = ""
        extra: list[tuple[int, int]] = []
        if isinstance(node, yaml.MappingNode):
            items = {k: (kn, v) for k, kn, v in self.mapping(node, path, RULE_KEYS)}
            if "body" not in items:
                raise self.err(node, path, "missing key 'body' (expected the rule's children, e.g. 'a, <b, c>')")
            body_node = items["body"][1]
            if "probability" in items:
                pn = items["probability"][1]
                probability = self.number(pn, f"{path}.probability")
                self.note(f"rules[{r}].probability", pn, f"{path}.probability")
            if "label" in items:
                label = self.text(items["label"][1], f"{path}.label")
            order_node = items["order"][1] if "order" in items else None
        else:
            body_node, order_node = node, None
        self.note(f"rules[{r}]", node, path)
        bpath = f"{path}.body" if body_node is not node else path
        if isinstance(body_node, yaml.SequenceNode):
            # a YAML list of symbols is a sequence
            blocks = [[self.string(n, f"{bpath}[{k}]")] for k, n in enumerate(body_node.value)]
            if not blocks:
                raise self.err(body_node, bpath, f"expected at least one child for {lhs!r}, found none")
        else:
            text = self.value(body_node) if isinstance(body_node, yaml.ScalarNode) else None
            if not isinstance(text, str) or not text.strip():
                raise self.err(
                    body_node, bpath, f"expected a rule body such as 'a, <b, c>', found {_show(self, body_node)}"
                )
            try:
                blocks = parse_body(text)
            except ValueError as e:
                raise self.err(body_node, bpath, f"malformed rule body {text!r}: {e}") from None
        self.note(f"rules[{r}].children", body_node, bpath)
        children, pairs = body_order(blocks)
        for c in range(len(children)):
            self.note(f"rules[{r}].children[{c}]", body_node, bpath)
        if order_node is not None:
            opath = f"{path}.order"
            self.note(f"rules[{r}].order", order_node, opath)
            n = len(children)
            for k, pn in enumerate(self.seq(order_node, opath)):
                pp = f"{opath}[{k}]"
                if not isinstance(pn, yaml.SequenceNode) or len(pn.value) != 2:
                    raise self.err(pn, pp, f"expected a pair [i, j] (child i before child j), found {_show(self, pn)}")
                i, j = (self.integer(x, pp) for x in pn.value)
                if not (0 <= i < n and 0 <= j < n):
                    raise self.err(
                        pn,
                        pp,
                        f"order pair out of range: expected child indices in 0..{n - 1} for {lhs!r}, found [{i}, {j}]",
                    )
                if i == j:
                    raise self.err(pn, pp, f"a child cannot precede itself, found [{i}, {j}]")
                extra.append((i, j))
        try:
            return Rule(lhs, children, (*pairs, *extra), probability, label)
        except PlanLibraryError as e:
            loc_node = order_node if order_node is not None and "order" in str(e) else node
            p = f"{path}.order" if loc_node is order_node else path
            raise self.err(loc_node, p, _strip_path(str(e))) from None

    def noise(self, node: yaml.Node, terminals: set[str]) -> NoiseModel:
        self.note("noise", node, "noise")
        items = {k: (kn, v) for k, kn, v in self.mapping(node, "noise", NOISE_KEYS)}
        rates: dict[str, float] = {}
        for key in ("mislabeled", "missing", "extraneous"):
            if key in items:
                rates[key] = self.number(items[key][1], f"noise.{key}", unit=True)
                self.note(f"noise.{key}", items[key][1], f"noise.{key}")
        ext = None
        if "extraneous_distribution" in items:
            ext = self.distribution(items["extraneous_distribution"][1], "noise.extraneous_distribution")
        overrides: list[tuple[str, NoiseSpec]] = []
        if "actions" in items:
            anode = items["actions"][1]
            self.note("noise.actions", anode, "noise.actions")
            for a, kn, v in self.mapping(anode, "noise.actions", None):
                a = a.strip()
                path = f"noise.actions.{a}"
                if a not in terminals:
                    raise self.err(
                        kn, path, f"undefined terminal action {a!r} (expected one of the library's terminals)"
                    )
                self.note(f"noise.actions[{a}]", kn, path)
                sub = {k: (skn, sv) for k, skn, sv in self.mapping(v, path, ACTION_NOISE_KEYS)}
                vals: dict[str, float] = {}
                for key in ("mislabeled", "missing", "extraneous"):
                    if key in sub:
                        vals[key] = self.number(sub[key][1], f"{path}.{key}", unit=True)
                        self.note(f"noise.actions[{a}].{key}", sub[key][1], f"{path}.{key}")
                    else:
                        vals[key] = rates.get(key, 0.0)  # inherit the library-wide rate
                conf = None
                if "confusion" in sub:
                    conf = self.distribution(
                        sub["confusion"][1], f"{path}.confusion", model=f"noise.actions[{a}].confusion"
                    )
                overrides.append((a, NoiseSpec(vals["mislabeled"], vals["missing"], vals["extraneous"], conf)))
        return NoiseModel(
            rates.get("mislabeled", 0.0),
            rates.get("missing", 0.0),
            rates.get("extraneous", 0.0),
            extraneous_distribution=ext,
            overrides=overrides,
        )

    def distribution(self, node: yaml.Node, path: str, model: str | None = None) -> tuple[tuple[str, float], ...]:
        model = model or path
        self.note(model, node, path)
        out = []
        for k, (s, kn, v) in enumerate(self.mapping(node, path, None)):
            s = s.strip()
            out.append((s, self.number(v, f"{path}.{s}")))
            self.note(f"{model}[{k}]", kn, f"{path}.{s}")
            self.note(f"{model}[{s}]", v, f"{path}.{s}")
        if not out:
            raise self.err(node, path, "expected at least one symbol with a weight, found an empty mapping")
        if sum(p for _, p in out) <= 0:
            raise self.err(node, path, "expected weights with a positive sum, found all zero")
        return tuple(out)

    # building the model, with its errors and warnings mapped back to lines
    def build(self, make: Callable[[], PlanLibrary], root: yaml.Node) -> PlanLibrary:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                lib = make()
            except PlanLibraryError as e:
                raise PlanLibraryError(self.locate(str(e))) from None
        for w in caught:
            if issubclass(w.category, PlanLibraryWarning):
                warnings.warn(self.locate(str(w.message)), PlanLibraryWarning, stacklevel=4)
            else:  # pragma: no cover - not ours
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return lib

    def locate(self, message: str) -> str:
        """Prefix a model message (``rules[3].order[0]: …``) with ``file:line: yaml.path``."""
        if message.startswith(("rules for ", "rules: recursion with no way out for ")):
            m = re.search(r"'([^']*)'", message)
            loc = self.where.get(f"decl:{m.group(1)}") if m else None
            return f"{self.source}:{loc.line}: {message}" if loc else f"{self.source}: {message}"
        if message.startswith("symbols unreachable from any goal: "):
            tail = message.split(": ", 1)[1]
            names = sorted((k[5:] for k in self.where if k.startswith("decl:")), key=len, reverse=True)
            first = next((nm for nm in names if tail.startswith(nm)), None)
            loc = self.where.get(f"decl:{first}") if first else None
            return f"{self.source}:{loc.line}: {message}" if loc else f"{self.source}: {message}"
        if message.startswith("goal priors") and "goals" in self.where:
            return f"{self.source}:{self.where['goals'].line}: goals: {message}"
        m = re.match(r"^([A-Za-z_]+(?:\[[^\]]*\]|\.[A-Za-z_]+)*): (.*)$", message, re.S)
        if not m:
            return f"{self.source}: {message}"
        path, rest = m.group(1), m.group(2)
        probe = path
        while probe:
            if probe in self.where:
                loc = self.where[probe]
                return f"{self.source}:{loc.line}: {loc.path}: {rest}"
            cut = max(probe.rfind("."), probe.rfind("["))
            probe = probe[:cut] if cut > 0 else ""
        return f"{self.source}: {path}: {rest}"


def _kind(node: yaml.Node) -> str:
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    return f"{node.value!r}" if node.value != "" else "nothing"


def _show(r: _Reader, node: yaml.Node) -> str:
    if not isinstance(node, yaml.ScalarNode):
        return _kind(node)
    v = r.value(node)
    return "nothing" if v is None else repr(v)


def _strip_path(message: str) -> str:
    m = re.match(r"^[A-Za-z_]+(?:\[[^\]]*\]|\.[A-Za-z_]+)*: (.*)$", message, re.S)
    return m.group(1) if m else message


def loads_library(text: str, *, source: str = "<string>") -> PlanLibrary:
    """Parse a plan library from YAML text; errors and warnings name ``source:line``."""
    reader = _Reader(source)
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = f"{mark.line + 1}:{mark.column + 1}" if mark is not None else "1"
        what = " ".join(x for x in (e.context, e.problem) if x)
        msg = f"{source}:{line}: YAML syntax error: {what}"
        raise PlanLibraryError(msg) from None
    except yaml.YAMLError as e:
        msg = f"{source}: YAML syntax error: {e}"
        raise PlanLibraryError(msg) from None
    return reader.library(root)


def load_library(spec: str | Path | PlanLibrary) -> PlanLibrary:
    """Load a plan library from a file (``.yaml``/``.yml``, PARC-PR ``.txt``) or an example name.

    A :class:`PlanLibrary` is returned as is. Errors name the file and line.
    """
    if isinstance(spec, PlanLibrary):
        return spec
    text = str(spec)
    path = Path(text)
    suffix = path.suffix.lower()
    if suffix in PARC_PR_SUFFIXES:
        from parc.plan.importers.parc_pr import load_parc_pr

        return load_parc_pr(path)
    if suffix in YAML_SUFFIXES:
        try:
            content = path.read_text(encoding="utf-8")
        except OSError as err:
            msg = f"{path}: cannot read the plan library ({err.strerror or err})"
            raise PlanLibraryError(msg) from err
        return loads_library(content, source=str(path))
    if text in list_examples():
        return load_example(text)
    if path.is_file():
        msg = f"{path}: unsupported plan library format {suffix or '(no extension)'!r} (expected .yaml, .yml or .txt)"
        raise PlanLibraryError(msg)
    return load_example(text)


# -- writing ----------------------------------------------------------------------------------------
_INDICATORS = set("-?:,[]{}#&*!|>'\"%@`")


def _plain_ok(s: str, *, flow: bool) -> bool:
    if not s or s != s.strip() or s[0] in _INDICATORS or ": " in s or " #" in s or s.endswith(":") or "\n" in s:
        return False
    if flow and any(c in s for c in ",[]{}"):
        return False
    try:
        return bool(yaml.safe_load(s) == s)
    except yaml.YAMLError:
        return False


def _q(s: str, *, flow: bool = False) -> str:
    """A YAML scalar for ``s``: plain when unambiguous, else double-quoted (JSON strings are valid YAML)."""
    return s if _plain_ok(s, flow=flow) else json.dumps(s, ensure_ascii=False)


def _num(x: float) -> str:
    """A float that PyYAML reads back exactly (YAML 1.1 floats need a dot and a signed exponent)."""
    if x == int(x) and abs(x) < 1e15:
        return str(int(x)) if x != 0 or math.copysign(1, x) > 0 else "0"
    r = repr(float(x))
    if "e" in r:
        mant, exp = r.split("e")
        if "." not in mant:
            mant += ".0"
        if exp[0] not in "+-":
            exp = "+" + exp
        r = f"{mant}e{exp}"
    return r


def _flow_list(items: Sequence[str]) -> str:
    return "[" + ", ".join(_q(s, flow=True) for s in items) + "]"


_WIDTH = 110


def _list_field(key: str, items: Sequence[str]) -> list[str]:
    line = f"{key}: {_flow_list(items)}"
    return [line] if len(line) <= _WIDTH else [f"{key}:", *(f"  - {_q(s)}" for s in items)]


def _flow_dist(pairs: Sequence[tuple[str, float]]) -> str:
    return "{" + ", ".join(f"{_q(s, flow=True)}: {_num(p)}" for s, p in pairs) + "}"


def _uniform(values: Sequence[float]) -> bool:
    n = len(values)
    return all(v == 1.0 / n for v in values)


def dump_library(lib: PlanLibrary) -> str:
    """The library as tidy YAML text that :func:`loads_library` reads back to an equal library.

    Rules are written grouped by left-hand side, in the order of ``lib.nonterminals``; a library whose
    rules are in another order reads back with the same rules in that grouped order.
    """
    out = ["# PARC plan library (format: docs/plan-library-format.md)"]
    if lib.name:
        out.append(f"name: {_q(lib.name)}")
    if lib.description:
        if "\n" in lib.description.rstrip("\n") or len(lib.description) > 100:
            out.append("description: " + json.dumps(lib.description, ensure_ascii=False))
        else:
            out.append(f"description: {_q(lib.description)}")
    out.extend(_list_field("terminals", lib.terminals))
    assert lib.goal_priors is not None
    if _uniform(lib.goal_priors):
        out.extend(_list_field("goals", lib.goals))
    else:
        out.append("goals:")
        out.extend(f"  {_q(g)}: {_num(p)}" for g, p in zip(lib.goals, lib.goal_priors, strict=True))
    out.append("rules:")
    for nt in lib.nonterminals:
        rules = lib.rules_for(nt)
        probs = [float(r.probability or 0.0) for r in rules]
        show_p = not _uniform(probs)
        lines = []
        for r in rules:
            body, order = format_rule_body(r)
            if not show_p and not r.label and not order:
                lines.append(_q(body))
                continue
            parts = [f"body: {json.dumps(body, ensure_ascii=False)}"]
            if order:
                parts.append("order: [" + ", ".join(f"[{i}, {j}]" for i, j in order) + "]")
            if show_p:
                parts.append(f"probability: {_num(float(r.probability or 0.0))}")
            if r.label:
                parts.append(f"label: {_q(r.label, flow=True)}")
            lines.append("{" + ", ".join(parts) + "}")
        if len(lines) == 1:
            out.append(f"  {_q(nt)}: {lines[0]}")
        else:
            out.append(f"  {_q(nt)}:")
            out.extend(f"    - {line}" for line in lines)
    nm = lib.noise
    if nm != NoiseModel():
        rates = {k: getattr(nm, k) for k in ("mislabeled", "missing", "extraneous") if getattr(nm, k)}
        if nm.extraneous_distribution is None and not nm.overrides:
            out.append("noise: {" + ", ".join(f"{k}: {_num(v)}" for k, v in rates.items()) + "}")
        else:
            out.append("noise:")
            out.extend(f"  {k}: {_num(v)}" for k, v in rates.items())
            if nm.extraneous_distribution is not None:
                line = f"  extraneous_distribution: {_flow_dist(nm.extraneous_distribution)}"
                if len(line) <= _WIDTH:
                    out.append(line)
                else:
                    out.append("  extraneous_distribution:")
                    out.extend(f"    {_q(a)}: {_num(p)}" for a, p in nm.extraneous_distribution)
            if nm.overrides:
                out.append("  actions:")
                d = nm.default
                for a, s in nm.overrides:
                    parts = [
                        f"{k}: {_num(getattr(s, k))}"
                        for k in ("mislabeled", "missing", "extraneous")
                        if getattr(s, k) != getattr(d, k)
                    ]
                    if s.confusion is not None:
                        parts.append(f"confusion: {_flow_dist(s.confusion)}")
                    out.append(f"    {_q(a)}: {{{', '.join(parts)}}}")
    return "\n".join(out) + "\n"


def save_library(lib: PlanLibrary, path: str | Path) -> Path:
    """Write ``lib`` to ``path`` in the format its suffix names (``.yaml``/``.yml``, or PARC-PR ``.txt``)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in YAML_SUFFIXES:
        text = dump_library(lib)
    elif suffix in PARC_PR_SUFFIXES:
        from parc.plan.importers.parc_pr import dumps_parc_pr

        text = dumps_parc_pr(lib)
    else:
        msg = f"{p}: unsupported output format {suffix or '(no extension)'!r} (expected .yaml, .yml or .txt)"
        raise PlanLibraryError(msg)
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as err:
        msg = f"{p}: cannot write the plan library ({err.strerror or err})"
        raise SinkError(msg) from err
    return p
