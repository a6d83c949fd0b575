"""Line-numbered YAML reading, written once, beside :mod:`parc.safeyaml`: :func:`load_with_lines` parses
untrusted YAML (bounded: no alias bomb, no deep nesting) into plain values *and* the line of every key and
list item, so a reader can say ``file:line`` for any field it refuses.

Paths are tuples of keys (list items by their index, as text); ``()`` is the document itself. The walk
records each node once (a node reached again through an alias is not walked again), so the work is linear in
the document's size whatever its aliases. Used by the pipeline configuration and the class → action mapping
files; plan libraries keep their typed node reader (:mod:`parc.plan.yaml_nodes`).

>>> data, lines = load_with_lines("a: 1\\nb:\\n  - x\\n  - y: 2\\n", "c.yaml")
>>> data, lines[("b", "1", "y")], lines[("a",)]
({'a': 1, 'b': ['x', {'y': 2}]}, 4, 1)
"""

from __future__ import annotations

from typing import Any

import parc.safeyaml as safeyaml
from parc.errors import ConfigError, ParcError

__all__ = ["load_with_lines"]


def load_with_lines(
    text: str, where: str, *, error: type[ParcError] = ConfigError
) -> tuple[Any, dict[tuple[str, ...], int]]:
    """``(data, lines)`` of YAML ``text`` (``where`` names it in errors, which are ``error``); see the module."""
    import yaml

    node = safeyaml.compose(text, source=where, error=error, syntax="invalid YAML", column=False)
    if node is None:
        return None, {}
    data = safeyaml.construct(node, source=where, error=error)
    lines: dict[tuple[str, ...], int] = {(): node.start_mark.line + 1}
    walked: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[str, ...]]] = [(node, ())]
    while stack:
        n, path = stack.pop()
        if id(n) in walked:
            continue
        walked.add(id(n))
        if isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                p = (*path, str(k.value) if isinstance(k, yaml.ScalarNode) else "?")
                lines[p] = k.start_mark.line + 1
                stack.append((v, p))
        elif isinstance(n, yaml.SequenceNode):
            for i, v in enumerate(n.value):
                p = (*path, str(i))
                lines[p] = v.start_mark.line + 1
                stack.append((v, p))
    return data, lines
