"""Reading and writing plan libraries in YAML (the format of ``docs/plan-library-format.md``).

Loading by file suffix or example name is :func:`parc.corpus.load_library`; this module is the YAML
format only: :func:`loads_library` (text), :func:`read_library` (a file), :func:`dump_library` (text) and
:func:`write_library` (a file).

The format in brief (every field is documented in ``docs/plan-library-format.md``)::

    name: toy
    terminals: [Hold(kettle), Hold(mug), Hold(tea)]
    goals: [Tea]                       # or a mapping goal -> prior
    rules:
      Tea: <Hold(kettle), Hold(mug)>, Hold(tea)     # 'a, b' sequence, '<a, b>' any order
    noise: {mislabeled: 0.3, missing: 0.05, extraneous: 0.05}

Rule bodies follow :mod:`parc.plan.notation` (optional ``[x]``, repeated ``x+``, nested groups). Files are
read through :mod:`parc.safeyaml` (size limit, strict UTF-8, no alias blow-up, bounded nesting). Every
error is a :class:`~parc.errors.PlanLibraryError` naming ``file:line``, the field and what was expected
and found; non-fatal problems are :class:`~parc.plan.library.PlanLibraryWarning` with the same location.
:func:`dump_library` writes a tidy file that reads back to an equal library.

Size: the field readers of one format (about 540 lines: top keys, goals, rules, noise), which share the table
of source locations (``where``) that every error and warning of the model is mapped back through; the typed
node access is apart (:mod:`parc.plan.yaml_nodes`), and so are the writer (:mod:`parc.plan.writer`) and the
rule-body notation (:mod:`parc.plan.notation`).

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

import gc
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from parc import safeyaml
from parc.errors import PlanLibraryError
from parc.plan.durations import DurationModel, durations_from_dict
from parc.plan.library import MODES, LibraryFieldError, PlanLibrary, PlanLibraryWarning, Rule
from parc.plan.noise import NoiseModel, NoiseSpec
from parc.plan.notation import compile_body, parse_body
from parc.plan.writer import dump_library, write_library
from parc.plan.yaml_nodes import Loc, NodeReader, show

__all__ = [
    "ACTION_NOISE_KEYS",
    "NOISE_KEYS",
    "RULE_KEYS",
    "TOP_KEYS",
    "dump_library",
    "loads_library",
    "read_library",
    "write_library",
]

TOP_KEYS = (
    "name",
    "description",
    "terminals",
    "distractors",
    "goals",
    "goal_prior",
    "rules",
    "noise",
    "after_end",
    "mode",
    "max_concurrent",
    "start_probability",
    "durations",
)
RULE_KEYS = ("body", "order", "probability", "label")
NOISE_KEYS = ("mislabeled", "missing", "extraneous", "extraneous_distribution", "actions")
ACTION_NOISE_KEYS = ("mislabeled", "missing", "extraneous", "confusion")

_QUOTE_HINT = '; the body\'s commas split this { } mapping: quote the body, e.g. {body: "<a, b>", probability: 0.5}'


@dataclass
class _Written:
    """One rule body as written: where, its compiled alternatives and options."""

    lhs: str
    path: str
    node: yaml.Node
    alternatives: tuple[tuple[tuple[str, ...], tuple[tuple[int, int], ...], float], ...]
    probability: float | None
    label: str
    prob_node: yaml.Node | None
    order_node: yaml.Node | None


class _Reader(NodeReader):
    """Turns a composed YAML node tree into model objects, remembering where each model field came from."""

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
        terminals = self.terminals(items["terminals"][1])
        tset = set(terminals)
        distractors: list[str] = []
        if "distractors" in items:
            dnode = items["distractors"][1]
            self.note("distractors", dnode, "distractors")
            for k, n in enumerate(self.seq(dnode, "distractors")):
                d = self.string(n, f"distractors[{k}]")
                self.note(f"distractors[{k}]", n, f"distractors[{k}]")
                if d not in tset:  # a distractor is a terminal: declaring it here is enough
                    terminals.append(d)
                    tset.add(d)
                    self.where.setdefault(f"decl:{d}", Loc(n.start_mark.line + 1, f"distractors[{k}]"))
                if d not in distractors:
                    distractors.append(d)
        goals, priors = self.goals(items["goals"][1])
        if "goal_prior" in items:
            if priors is not None:
                raise self.err(
                    items["goal_prior"][0],
                    "goal_prior",
                    "the goals already have priors (expected either 'goals:' as a mapping or 'goal_prior:', not both)",
                )
            priors = self.goal_prior(items["goal_prior"][1], goals)
        nonterminals, rules = self.rules(items["rules"][1], tset)
        noise = self.noise(items["noise"][1], tset) if "noise" in items else NoiseModel()
        after_end = 0.01
        if "after_end" in items:
            after_end = self.number(items["after_end"][1], "after_end", unit=True)
            self.note("after_end", items["after_end"][1], "after_end")
        mode = "authors"
        if "mode" in items:
            mnode = items["mode"][1]
            mode = self.text(mnode, "mode")
            if mode not in MODES:
                raise self.err(mnode, "mode", f"expected one of: {', '.join(MODES)}, found {show(self, mnode)}")
        max_concurrent = 1
        if "max_concurrent" in items:
            max_concurrent = self.integer(items["max_concurrent"][1], "max_concurrent")
            self.note("max_concurrent", items["max_concurrent"][1], "max_concurrent")
        start_probability = 0.1
        if "start_probability" in items:
            start_probability = self.number(items["start_probability"][1], "start_probability", unit=True)
            self.note("start_probability", items["start_probability"][1], "start_probability")
        durations = None
        if "durations" in items:
            dnode = items["durations"][1]
            plain = self.plain(dnode, "durations")
            if plain is not None:  # "durations:" with nothing under it: no laws
                durations = self.build_part(lambda: durations_from_dict(plain))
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
                after_end=after_end,
                mode="uniform" if mode == "uniform" else "authors",
                distractors=tuple(distractors),
                max_concurrent=max_concurrent,
                start_probability=start_probability,
                durations=durations,
            )
        )

    def plain(self, node: yaml.Node, path: str) -> Any:
        """A mapping/scalar subtree as plain values, every field's line noted (issue 20: durations)."""
        self.note(path, node, path)
        if isinstance(node, yaml.MappingNode):
            return {k: self.plain(v, f"{path}.{k}") for k, _, v in self.mapping(node, path, None)}
        if isinstance(node, yaml.SequenceNode):
            return [self.plain(v, f"{path}[{i}]") for i, v in enumerate(self.seq(node, path))]
        return self.value(node)

    def build_part(self, make: Callable[[], DurationModel]) -> DurationModel:
        try:
            return make()
        except LibraryFieldError as e:
            raise PlanLibraryError(self.locate(e.field, e.symbols, e.detail)) from None

    def terminals(self, tnode: yaml.Node) -> list[str]:
        terminals: list[str] = []
        first: dict[str, int] = {}
        for k, n in enumerate(self.seq(tnode, "terminals")):
            t = self.string(n, f"terminals[{k}]")
            if t in first:
                raise self.err(n, f"terminals[{k}]", f"duplicate name {t!r} (already declared on line {first[t]})")
            first[t] = n.start_mark.line + 1
            terminals.append(t)
            self.note(f"terminals[{k}]", n, f"terminals[{k}]")
            self.where.setdefault(f"decl:{t}", Loc(n.start_mark.line + 1, f"terminals[{k}]"))
        self.note("terminals", tnode, "terminals")
        return terminals

    def goals(self, gnode: yaml.Node) -> tuple[list[str], list[float] | None]:
        self.note("goals", gnode, "goals")
        self.note("goal_priors", gnode, "goals")
        goals: list[str] = []
        if isinstance(gnode, yaml.SequenceNode):
            self.tag_ok(gnode, "goals")
            for k, n in enumerate(gnode.value):
                goals.append(self.string(n, f"goals[{k}]"))
                self.note(f"goals[{k}]", n, f"goals[{k}]")
            return goals, None
        priors: list[float] = []
        for k, (g, kn, v) in enumerate(self.mapping(gnode, "goals", None)):
            goals.append(g.strip())
            priors.append(self.number(v, f"goals.{g}"))
            self.note(f"goals[{k}]", kn, f"goals.{g}")
            self.note(f"goals[{k}].prior", v, f"goals.{g}")
        return goals, priors

    def goal_prior(self, pnode: yaml.Node, goals: list[str]) -> list[float]:
        self.note("goal_priors", pnode, "goal_prior")
        given: dict[str, float] = {}
        for g, kn, v in self.mapping(pnode, "goal_prior", None):
            g = g.strip()
            if g not in goals:
                raise self.err(kn, f"goal_prior.{g}", f"unknown goal {g!r} (expected one of: {', '.join(goals)})")
            given[g] = self.number(v, f"goal_prior.{g}")
            self.note(f"goals[{goals.index(g)}].prior", v, f"goal_prior.{g}")
        missing = [g for g in goals if g not in given]
        if missing:
            raise self.err(
                pnode, "goal_prior", f"missing prior for {', '.join(map(repr, missing))} (expected one per goal)"
            )
        return [given[g] for g in goals]

    def rules(self, rnode: yaml.Node, tset: set[str]) -> tuple[list[str], list[Rule]]:
        self.note("rules", rnode, "rules")
        self.note("nonterminals", rnode, "rules")
        entries = self.mapping(rnode, "rules", None)
        known = set(tset)
        for lhs, _, _ in entries:
            known.add(lhs.strip())
        nonterminals: list[str] = []
        written: list[_Written] = []
        generated: dict[
            str, tuple[yaml.Node, str, tuple[tuple[tuple[str, ...], tuple[tuple[int, int], ...], float], ...]]
        ] = {}
        for lhs, kn, v in entries:
            lhs = lhs.strip()
            if lhs in tset:
                raise self.err(
                    kn,
                    f"rules.{lhs}",
                    f"expected a non-terminal, found terminal action {lhs!r} (terminals have no rules)",
                )
            self.where.setdefault(f"decl:{lhs}", Loc(kn.start_mark.line + 1, f"rules.{lhs}"))
            nonterminals.append(lhs)
            alts = v.value if isinstance(v, yaml.SequenceNode) else [v]
            if isinstance(v, yaml.SequenceNode):
                self.tag_ok(v, f"rules.{lhs}")
            if not alts:
                raise self.err(v, f"rules.{lhs}", "expected at least one rule body, found an empty list")
            for a, alt in enumerate(alts):
                path = f"rules.{lhs}[{a}]" if isinstance(v, yaml.SequenceNode) else f"rules.{lhs}"
                w, gen = self.rule(lhs, alt, path, known)
                written.append(w)
                for g, galts in gen.items():
                    if g in known:
                        raise self.err(
                            w.node,
                            path,
                            f"the repeated item {g!r} has the name of a declared symbol (rename that symbol)",
                        )
                    generated.setdefault(g, (w.node, path, galts))
        # the model rules: written ones (OR alternatives of optional items folded in), then generated ones
        rules: list[Rule] = []
        split = {w.lhs for w in written if len(w.alternatives) > 1}
        count: dict[str, int] = {}
        for w in written:
            count[w.lhs] = count.get(w.lhs, 0) + 1
        for w in written:
            base = w.probability
            if w.lhs in split and base is None:
                base = 1.0 / count[w.lhs]
            for children, order, weight in w.alternatives:
                r = len(rules)
                p = base if w.lhs not in split or base is None else base * weight
                self.note(f"rules[{r}]", w.node, w.path)
                self.note(f"rules[{r}].children", w.node, w.path)
                for c in range(len(children)):
                    self.note(f"rules[{r}].children[{c}]", w.node, w.path)
                if w.prob_node is not None:
                    self.note(f"rules[{r}].probability", w.prob_node, f"{w.path}.probability")
                if w.order_node is not None:
                    self.note(f"rules[{r}].order", w.order_node, f"{w.path}.order")
                rules.append(self.make_rule(w.lhs, children, order, p, w.label, w.node, w.path, w.order_node))
        for g, (node, path, galts) in generated.items():
            nonterminals.append(g)
            self.where.setdefault(f"decl:{g}", Loc(node.start_mark.line + 1, path))
            for children, order, weight in galts:
                self.note(f"rules[{len(rules)}]", node, path)
                rules.append(self.make_rule(g, children, order, weight, "", node, path, None))
        # every child must be declared: a terminal action or a non-terminal with rules
        declared = tset | set(nonterminals)
        for r, rule in enumerate(rules):
            for child in rule.children:
                if child not in declared:
                    loc = self.where[f"rules[{r}]"]
                    msg = (
                        f"{self.source}:{loc.line}: {loc.path}: undefined symbol {child!r} in the rule for {rule.lhs!r} "
                        "(expected a terminal action listed in 'terminals' or a non-terminal with rules)"
                    )
                    raise PlanLibraryError(msg)
        return nonterminals, rules

    def make_rule(
        self,
        lhs: str,
        children: tuple[str, ...],
        order: tuple[tuple[int, int], ...],
        probability: float | None,
        label: str,
        node: yaml.Node,
        path: str,
        order_node: yaml.Node | None,
    ) -> Rule:
        try:
            return Rule(lhs, children, order, probability, label)
        except LibraryFieldError as e:
            on_order = order_node is not None and e.field is not None and ".order" in e.field
            loc_node = order_node if on_order and order_node is not None else node
            raise self.err(loc_node, f"{path}.order" if on_order else path, e.detail) from None

    def rule(
        self, lhs: str, node: yaml.Node, path: str, known: set[str]
    ) -> tuple[_Written, dict[str, tuple[tuple[tuple[str, ...], tuple[tuple[int, int], ...], float], ...]]]:
        probability: float | None = None
        label = ""
        prob_node = None
        order_node = None
        if isinstance(node, yaml.MappingNode):
            items = {k: (kn, v) for k, kn, v in self.mapping(node, path, RULE_KEYS, hint=_QUOTE_HINT)}
            if "body" not in items:
                raise self.err(node, path, "missing key 'body' (expected the rule's children, e.g. 'a, <b, c>')")
            body_node = items["body"][1]
            if "probability" in items:
                prob_node = items["probability"][1]
                probability = self.number(prob_node, f"{path}.probability")
            if "label" in items:
                label = self.text(items["label"][1], f"{path}.label")
            order_node = items["order"][1] if "order" in items else None
        else:
            body_node = node
        bpath = f"{path}.body" if body_node is not node else path
        if isinstance(body_node, yaml.SequenceNode):
            # a YAML list of items is a sequence
            self.tag_ok(body_node, bpath)
            if not body_node.value:
                raise self.err(body_node, bpath, f"expected at least one child for {lhs!r}, found none")
            if order_node is not None:
                raise self.err(
                    order_node,
                    f"{path}.order",
                    "a list body is already a sequence (each child before the next), so 'order:' cannot reorder it; "
                    'to give the order yourself, write the body as text in any order, e.g. body: "<a, b, c>", '
                    "with 'order:' pairs",
                )
            texts = [self.string(n, f"{bpath}[{k}]") for k, n in enumerate(body_node.value)]
            text = ", ".join(t if t in known else f"({t})" for t in texts)
        else:
            v = self.value(body_node) if isinstance(body_node, yaml.ScalarNode) else None
            if not isinstance(v, str) or not v.strip():
                raise self.err(
                    body_node, bpath, f"expected a rule body such as 'a, <b, c>', found {show(self, body_node)}"
                )
            text = v
        try:
            compiled = compile_body(parse_body(text, known), lhs=lhs)
        except ValueError as e:
            hint = ""
            if isinstance(node, yaml.MappingNode) and node.flow_style and "without a matching" in str(e):
                hint = _QUOTE_HINT
            raise self.err(body_node, bpath, f"malformed rule body {_short(text)}: {e}{hint}") from None
        alternatives = compiled.alternatives
        if order_node is not None:
            if len(alternatives) > 1:
                raise self.err(
                    order_node, f"{path}.order", "'order:' cannot be combined with optional items (write two rules)"
                )
            children, pairs, weight = alternatives[0]
            extra = self.order_pairs(order_node, f"{path}.order", len(children), lhs)
            alternatives = ((children, tuple(sorted({*pairs, *extra})), weight),)
        w = _Written(lhs, path, body_node, alternatives, probability, label, prob_node, order_node)
        return w, compiled.generated

    def order_pairs(self, order_node: yaml.Node, opath: str, n: int, lhs: str) -> list[tuple[int, int]]:
        extra: list[tuple[int, int]] = []
        for k, pn in enumerate(self.seq(order_node, opath)):
            pp = f"{opath}[{k}]"
            if not isinstance(pn, yaml.SequenceNode) or len(pn.value) != 2:
                raise self.err(pn, pp, f"expected a pair [i, j] (child i before child j), found {show(self, pn)}")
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
        return extra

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
        if max(p for _, p in out) <= 0:
            raise self.err(node, path, "expected weights with a positive sum, found all zero")
        return tuple(out)

    # building the model, with its errors and warnings mapped back to lines
    def build(self, make: Callable[[], PlanLibrary]) -> PlanLibrary:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                lib = make()
            except LibraryFieldError as e:
                raise PlanLibraryError(self.locate(e.field, e.symbols, e.detail)) from None
        for w in caught:
            m = w.message
            if isinstance(m, PlanLibraryWarning):
                warnings.warn(self.locate(m.field, m.symbols, m.detail), PlanLibraryWarning, stacklevel=4)
            else:  # pragma: no cover - not ours
                warnings.warn_explicit(m, w.category, w.filename, w.lineno)
        return lib

    def locate(self, field: str | None, symbols: Sequence[str], detail: str) -> str:
        """``file:line: yaml.path: detail`` for a model field, or ``file:line: detail`` for symbols."""
        if field is None or field == "rules":
            loc = next((self.where[f"decl:{s}"] for s in symbols if f"decl:{s}" in self.where), None)
            text = detail if field is None else f"{field}: {detail}"
            return f"{self.source}:{loc.line}: {text}" if loc else f"{self.source}: {text}"
        probe = field
        while probe:
            if probe in self.where:
                loc = self.where[probe]
                return f"{self.source}:{loc.line}: {loc.path}: {detail}"
            cut = max(probe.rfind("."), probe.rfind("["))
            probe = probe[:cut] if cut > 0 else ""
        return f"{self.source}: {field}: {detail}"


def _short(text: str, limit: int = 80) -> str:
    """``repr`` of a body, cut to ``limit`` characters (a hostile body may be a megabyte long)."""
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"... ({len(text):,} characters)"


_BRACKET_BODY = re.compile(r"^\s*(?:-\s+|[^\s:#-][^:#]*:\s+)[\[{<*&!].*[\]}>+*?)]\s*,")


def _syntax_hint(text: str) -> Callable[[int], str]:
    """Advice for a YAML syntax error on a line that looks like an unquoted rule body starting with ``[``."""

    def hint(line: int) -> str:
        lines = text.splitlines()
        if 0 <= line < len(lines) and _BRACKET_BODY.match(lines[line]):
            return (
                "; a rule body that starts with '[', '{', '*', '&' or '!' must be quoted, "
                'e.g. G: "[x], a" (YAML reads the bracket as its own list)'
            )
        return ""

    return hint


def loads_library(text: str, *, source: str = "<string>") -> PlanLibrary:
    """Parse a plan library from YAML text; errors and warnings name ``source:line``.

    The cyclic garbage collector is paused while the node tree is built and read (it creates only acyclic
    objects): without the pause its full collections make reading superlinear in the file size.
    """
    paused = gc.isenabled()
    gc.disable()
    try:
        root = safeyaml.compose(text, source=source, error=PlanLibraryError, hint=_syntax_hint(text))
        return _Reader(source).library(root)
    finally:
        if paused:
            gc.enable()


def read_library(path: str | Path) -> PlanLibrary:
    """Read a YAML plan library file (at most :func:`parc.safeyaml.max_input_bytes`, UTF-8)."""
    p = Path(path)
    text = safeyaml.read_text(p, error=PlanLibraryError, what="the plan library")
    return loads_library(text, source=str(p))
