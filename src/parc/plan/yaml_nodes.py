"""Typed access to a composed YAML node tree, every error naming ``file:line`` and the field's path.

:class:`NodeReader` is what the plan library reader (:mod:`parc.plan.io`) is built on: scalars are
constructed through :mod:`parc.safeyaml` one at a time (nothing here constructs or prints a whole
collection), mapping keys are names stripped of surrounding spaces *before* they are checked for duplicates
(``{G: 1, "G ": 0}`` is a duplicate, not two goals) and for being known, numbers for being finite, non-negative
and (for probabilities) at most 1, and :meth:`NodeReader.note` remembers where each model field came from
(``where``), so that a later error about a model field can be mapped back to its line.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import yaml

from parc import safeyaml
from parc.errors import PlanLibraryError

__all__ = ["Loc", "NodeReader", "kind", "show"]

_PLAIN_TAGS = {"tag:yaml.org,2002:map", "tag:yaml.org,2002:seq", "tag:yaml.org,2002:omap"}


@dataclass
class Loc:
    line: int
    path: str


class NodeReader:
    """Reads the nodes of one YAML document (``source`` names it in errors: a file name or ``<string>``)."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.where: dict[str, Loc] = {}

    # errors and locations
    def err(self, node: yaml.Node | None, path: str, text: str) -> PlanLibraryError:
        line = node.start_mark.line + 1 if node is not None else 1
        return PlanLibraryError(f"{self.source}:{line}: {path}: {text}")

    def note(self, model_path: str, node: yaml.Node, path: str) -> None:
        self.where[model_path] = Loc(node.start_mark.line + 1, path)

    # typed access (scalars only: nothing here ever constructs or prints a whole collection)
    def value(self, node: yaml.Node) -> Any:
        if not isinstance(node, yaml.ScalarNode):
            return None
        return safeyaml.construct(node, source=self.source, error=PlanLibraryError)

    def tag_ok(self, node: yaml.Node, path: str) -> None:
        if node.tag not in _PLAIN_TAGS:
            raise self.err(node, path or "library", f"unsupported YAML tag {node.tag!r} (expected plain YAML values)")

    def mapping(
        self, node: yaml.Node, path: str, keys: Sequence[str] | None, *, hint: str = ""
    ) -> list[tuple[str, yaml.Node, yaml.Node]]:
        if not isinstance(node, yaml.MappingNode):
            raise self.err(node, path or "library", f"expected a mapping, found {kind(node)}")
        self.tag_ok(node, path)
        out: list[tuple[str, yaml.Node, yaml.Node]] = []
        seen: dict[str, int] = {}
        for k, v in node.value:
            raw = self.value(k)
            if not isinstance(raw, str):
                raise self.err(k, path or "library", f"expected a name as key, found {show(self, k)}")
            key = raw.strip()  # names are compared as the model stores them: without surrounding spaces
            if not key:
                raise self.err(k, path or "library", f"expected a non-empty name as key, found {show(self, k)}")
            if key in seen:
                same = "" if raw == key else " once surrounding spaces are removed"
                raise self.err(k, path or "library", f"duplicate name {key!r}{same} (already given on line {seen[key]})")
            if keys is not None and key not in keys:
                extra = hint if hint and any(c in key for c in "<>[]()") else ""
                raise self.err(
                    k,
                    f"{path}.{key}" if path else key,
                    f"unknown key {key!r} (expected one of: {', '.join(keys)}){extra}",
                )
            seen[key] = k.start_mark.line + 1
            out.append((key, k, v))
        return out

    def seq(self, node: yaml.Node, path: str) -> list[yaml.Node]:
        if not isinstance(node, yaml.SequenceNode):
            raise self.err(node, path, f"expected a list, found {kind(node)}")
        self.tag_ok(node, path)
        return list(node.value)

    def string(self, node: yaml.Node, path: str) -> str:
        v = self.value(node)
        if not isinstance(v, str) or not v.strip():
            raise self.err(node, path, f"expected a non-empty name, found {show(self, node)}")
        return v.strip()

    def text(self, node: yaml.Node, path: str) -> str:
        if not isinstance(node, yaml.ScalarNode):
            raise self.err(node, path, f"expected text, found {kind(node)}")
        v = self.value(node)
        if v is None:
            return ""
        if not isinstance(v, str):
            raise self.err(node, path, f"expected text, found {show(self, node)}")
        return v

    def number(self, node: yaml.Node, path: str, *, unit: bool = False) -> float:
        v = self.value(node)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(node, path, f"expected a number, found {show(self, node)}")
        try:
            f = float(v)
        except OverflowError:
            f = float("inf")
        if f != f or f in (float("inf"), float("-inf")):
            raise self.err(node, path, f"expected a finite number, found {show(self, node)}")
        if f < 0:
            raise self.err(node, path, f"expected a number >= 0, found {v!r} (negative)")
        if unit and f > 1:
            raise self.err(node, path, f"expected a probability in [0, 1], found {v!r}")
        return f

    def integer(self, node: yaml.Node, path: str) -> int:
        v = self.value(node)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(node, path, f"expected a child index (an integer), found {show(self, node)}")
        return v


def kind(node: yaml.Node) -> str:
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    v = str(node.value)
    return repr(v[:60] + ("..." if len(v) > 60 else "")) if v != "" else "nothing"


def show(r: NodeReader, node: yaml.Node) -> str:
    if not isinstance(node, yaml.ScalarNode):
        return kind(node)
    v = r.value(node)
    if v is None:
        return "nothing"
    if isinstance(v, str):
        return repr(v[:60] + ("..." if len(v) > 60 else ""))
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 10**60:
        return "an integer of more than 60 digits"
    return repr(v)
