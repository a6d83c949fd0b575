"""Writing plan libraries as tidy YAML (:func:`dump_library`, :func:`write_library`), read back by :mod:`parc.plan.io`.

>>> from parc.plan.library import PlanLibrary, Rule
>>> print(dump_library(PlanLibrary(("a", "b"), ("G",), ("G",), (Rule("G", ("a", "b"), ((0, 1),)),))), end="")
# PARC plan library (format: docs/plan-library-format.md)
terminals: [a, b]
goals: [G]
rules:
  G: a, b
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import yaml

from parc.errors import SinkError
from parc.plan.durations import durations_to_dict
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.plan.notation import format_body

__all__ = ["dump_library", "write_library"]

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
    if lib.distractors:
        out.extend(_list_field("distractors", lib.distractors))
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
            body, order = format_body(r.children, r.order)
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
    if lib.after_end != 0.01:
        out.append(f"after_end: {_num(lib.after_end)}")
    if lib.mode != "authors":
        out.append(f"mode: {lib.mode}")
    out.extend(_time_lines(lib))
    return "\n".join(out) + "\n"


def _time_lines(lib: PlanLibrary) -> list[str]:
    """Concurrency and duration fields (issue 20), only where they differ from the defaults."""
    out: list[str] = []
    if lib.max_concurrent != 1:
        out.append(f"max_concurrent: {lib.max_concurrent}")
    if lib.start_probability != 0.1:
        out.append(f"start_probability: {_num(lib.start_probability)}")
    if lib.durations is None:
        return out
    d = durations_to_dict(lib.durations)
    if not d:
        return out

    def law(v: dict[str, float | int]) -> str:
        return "{" + ", ".join(f"{k}: {_num(float(x)) if isinstance(x, float) else x}" for k, x in v.items()) + "}"

    out.append("durations:")
    if "actions" in d:
        out.append("  actions:")
        out.extend(f"    {_q(a)}: {law(v)}" for a, v in d["actions"].items())
    if "goals" in d:
        out.append("  goals:")
        for g, m in d["goals"].items():
            out.append(f"    {_q(g)}:")
            out.extend(f"      {_q(a)}: {law(v)}" for a, v in m.items())
    if "gap" in d:
        out.append(f"  gap: {law(d['gap'])}")
    return out


def write_library(lib: PlanLibrary, path: str | Path) -> Path:
    """Write ``lib`` as YAML to ``path``; a write error is a :class:`~parc.errors.SinkError` naming the path."""
    p = Path(path)
    try:
        p.write_text(dump_library(lib), encoding="utf-8")
    except OSError as err:
        msg = f"{p}: cannot write the plan library ({err.strerror or err})"
        raise SinkError(msg) from err
    return p
