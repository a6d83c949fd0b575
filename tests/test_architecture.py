"""The architecture's rules, read from the code's imports (not from the docs): the forbidden arrows of
docs/architecture.md never appear, packages form no cycle, and modules form no cycle.

Every ``import`` and ``from ... import`` in ``src/parc`` counts, including lazy ones inside functions and under
``TYPE_CHECKING`` (a type-only arrow is still an arrow between parts).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC / "parc"

#: (importer part, imported part) pairs that must never exist. A part is the first package level below parc
#: (``plan``, ``sources``...) or a top-level module (``pipeline``).
FORBIDDEN = [
    ("plan", "synth"),
    ("plan", "corpus"),
    ("sources", "sinks"),
    ("sinks", "sources"),
    ("perception", "recognition"),
    ("perception", "pipeline"),
    ("perception", "sources"),
    ("perception", "sinks"),
    ("recognition", "perception"),
    ("recognition", "pipeline"),
    ("recognition", "sources"),
    ("recognition", "sinks"),
    ("plan", "recognition"),
    ("plan", "perception"),
    ("ros", "sources"),
    ("ros", "sinks"),
    # the data flow read downwards: a part never imports one that consumes its output
    ("plan", "sources"),
    ("plan", "sinks"),
    ("plan", "pipeline"),
    ("plan", "evaluation"),
    ("synth", "recognition"),
    ("synth", "perception"),
    ("synth", "sources"),
    ("synth", "sinks"),
    ("synth", "pipeline"),
    ("perception", "plan"),
    ("perception", "synth"),
    ("perception", "events"),
    ("perception", "config"),
    ("recognition", "ros"),
    ("recognition", "evaluation"),
    ("sources", "recognition"),
    ("sources", "pipeline"),
    ("sinks", "pipeline"),
    ("ros", "recognition"),
    ("ros", "plan"),
    ("ros", "pipeline"),
    ("evaluation", "perception"),
    ("evaluation", "sources"),
    ("evaluation", "sinks"),
    ("evaluation", "pipeline"),
    ("pipeline", "evaluation"),
    ("pipeline", "demo"),
    *(
        (part, "cli")
        for part in (
            "plan",
            "synth",
            "recognition",
            "perception",
            "sources",
            "sinks",
            "ros",
            "bench",
            "pipeline",
            "config",
            "evaluation",
            "corpus",
            "assets",
            "errors",
        )
    ),
    *(
        (part, "bench")
        for part in ("plan", "synth", "recognition", "perception", "sources", "sinks", "ros", "pipeline")
    ),
]


#: Neutral modules every part may use: they import nothing of PARC but each other (``errors`` nothing at all).
NEUTRAL = ("errors", "uri", "safeyaml", "safeimage", "datasets", "assets", "native")


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in ROOT.rglob("*.py")}


def _imports(name: str, path: Path, known: set[str]) -> Iterator[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            targets = [mod]
            # `from parc.x import y` where y is a module of parc.x
            targets += [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known]
        for t in targets:
            if t == "parc" or t.startswith("parc."):
                # the longest known module that t names
                while t and t not in known:
                    t = t.rpartition(".")[0]
                if t:
                    yield t


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    return {name: set(_imports(name, path, known)) - {name} for name, path in mods.items()}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "parc"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in graph:
                    continue
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


GRAPH = _graph()


def _without_root_init(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    # `parc/__init__.py` is the curated public API: it re-exports (lazily) from every part and is not a part.
    return {m: {t for t in ts if t != "parc"} for m, ts in graph.items() if m != "parc"}


@pytest.mark.parametrize(("importer", "imported"), FORBIDDEN, ids=lambda x: str(x))
def test_forbidden_import_never_appears(importer: str, imported: str) -> None:
    bad = sorted(
        f"{m} imports {t}" for m, ts in GRAPH.items() for t in ts if _part(m) == importer and _part(t) == imported
    )
    assert not bad, f"forbidden arrow {importer} -> {imported}:\n" + "\n".join(bad)


@pytest.mark.parametrize("neutral", NEUTRAL)
def test_neutral_modules_import_only_neutral_modules(neutral: str) -> None:
    allowed = set(NEUTRAL) - {neutral} if neutral != "errors" else set()
    bad = sorted(
        f"{m} imports {t}"
        for m, ts in GRAPH.items()
        for t in ts
        if _part(m) == neutral and _part(t) != neutral and _part(t) not in allowed
    )
    assert not bad, f"{neutral} is neutral (imports only {sorted(allowed) or 'nothing of PARC'}):\n" + "\n".join(bad)


def test_no_cycle_between_packages() -> None:
    parts: dict[str, set[str]] = {}
    for m, ts in _without_root_init(GRAPH).items():
        parts.setdefault(_part(m), set()).update(_part(t) for t in ts if _part(t) != _part(m))
    assert _cycles(parts) == []


def test_no_cycle_between_modules() -> None:
    graph = _without_root_init(GRAPH)
    # a package's __init__ that re-exports its own modules is not a cycle with them
    pruned = {
        m: {t for t in ts if not (t.startswith(m + ".") and (SRC / m.replace(".", "/")).is_dir())}
        for m, ts in graph.items()
    }
    assert _cycles(pruned) == []


def test_the_graph_is_read_from_the_code() -> None:
    # the checker itself: known arrows are seen (a broken parser would pass every rule vacuously)
    assert "parc.plan.library" in GRAPH["parc.plan.io"] or any(t.startswith("parc.plan") for t in GRAPH["parc.plan.io"])
    assert any(_part(t) == "recognition" for t in GRAPH["parc.pipeline"])
