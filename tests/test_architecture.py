"""The architecture's rules, read from the code's imports: every import between two parts is an arrow drawn in
the "Allowed arrows" block of docs/architecture.md (and every arrow drawn there is still made by some import),
the forbidden arrows never appear, packages form no cycle, and modules form no cycle.

Every ``import`` and ``from ... import`` in ``src/parc`` counts, including lazy ones inside functions and under
``TYPE_CHECKING`` (a type-only arrow is still an arrow between parts).
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC / "parc"
DOC = SRC.parent / "docs" / "architecture.md"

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
    ("recognition", "synth"),  # reading symbol traces is parc.traces', not recognition's
    ("recognition", "evaluation"),
    ("sources", "recognition"),
    ("sources", "pipeline"),
    ("sinks", "pipeline"),
    ("ros", "recognition"),
    ("ros", "plan"),
    ("ros", "pipeline"),
    # Frame and CameraIntrinsics live in the neutral parc.frames: what produces frames never imports their consumer
    ("sources", "perception"),
    # the simulator is its own part above the sources (it reads libraries and image folders); sources do not
    # import it, nor the plan library's parts
    ("sources", "sim"),
    ("sources", "plan"),
    ("sources", "synth"),
    ("sources", "corpus"),
    ("ros", "perception"),
    ("evaluation", "perception"),
    ("evaluation", "sources"),
    ("evaluation", "sinks"),
    ("evaluation", "pipeline"),
    ("pipeline", "evaluation"),
    ("pipeline", "demo"),
    # parc eval --videos: video_eval runs the pipeline and scores it; nothing below imports it
    ("pipeline", "video_eval"),
    ("evaluation", "video_eval"),
    ("bench", "video_eval"),
    ("perception", "video_eval"),
    ("sources", "video_eval"),
    *(
        (part, "cli")
        for part in (
            "plan",
            "synth",
            "recognition",
            "perception",
            "sources",
            "sim",
            "sinks",
            "ros",
            "bench",
            "pipeline",
            "config",
            "evaluation",
            "corpus",
            "assets",
            "errors",
            "video_eval",
        )
    ),
    *(
        (part, "bench")
        for part in (
            "plan",
            "synth",
            "recognition",
            "perception",
            "sources",
            "sim",
            "sinks",
            "ros",
            "pipeline",
            "evaluation",
            "scoring",
        )
    ),
]


#: Neutral modules every part may use: they import nothing of PARC but each other (``errors`` nothing at all).
NEUTRAL = (
    "errors",
    "uri",
    "safeyaml",
    "jsonlines",
    "yamllines",
    "media",
    "defaults",
    "registry",
    "frames",
    "datasets",
    "assets",
    "native",
    "safeimage",
)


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


def _part_arrows() -> dict[str, set[str]]:
    parts: dict[str, set[str]] = {}
    for m, ts in _without_root_init(GRAPH).items():
        parts.setdefault(_part(m), set()).update(_part(t) for t in ts if _part(t) != _part(m))
    return parts


def parse_allowed(text: str) -> tuple[tuple[str, ...], dict[str, set[str]], dict[str, set[str]]]:
    """The ``## Allowed arrows`` block of the architecture page: (neutral modules, drawn arrows, permissions).

    Drawn arrows are the explicit ``A → B, C`` lists (checked both ways); permissions add what ``everything
    above`` grants (checked one way: the part may import them). Remarks in parentheses are ignored.
    """
    section = text[text.index("## Allowed arrows") :]
    block = section[section.index("```") + 3 :]
    block = block[block.index("\n") + 1 : block.index("```")]
    neutral: tuple[str, ...] = ()
    drawn: dict[str, set[str]] = {}
    allowed: dict[str, set[str]] = {}
    seen: list[str] = []
    for raw in block.splitlines():
        line = re.sub(r"\([^)]*\)", "", raw).strip()
        if not line:
            continue
        if "=" in line and "→" not in line:
            name, _, rest = line.partition("=")
            assert name.strip() == "neutral", f"architecture.md: unknown definition {raw!r}"
            neutral = tuple(x.strip() for x in rest.split(",") if x.strip())
            seen.extend(neutral)
            continue
        assert "→" in line, f"architecture.md: an arrow line is 'A → B, C', not {raw!r}"
        name, _, rest = (x.strip() for x in line.partition("→"))
        assert name not in drawn, f"architecture.md: {name} has two arrow lines"
        if rest == "everything above":
            drawn[name] = set()
            allowed[name] = set(seen)
        else:
            drawn[name] = {x.strip() for x in rest.split(",") if x.strip()}
            allowed[name] = set(drawn[name])
        seen.append(name)
    for name in neutral:
        drawn.setdefault(name, set())
        allowed.setdefault(name, set())
    for name in allowed:
        allowed[name] |= set(neutral) - {name}
    return neutral, drawn, allowed


NEUTRAL_DRAWN, DRAWN, ALLOWED = parse_allowed(DOC.read_text(encoding="utf-8"))


def test_the_block_is_parsed() -> None:
    # the parser itself, on a small block
    text = (
        "## Allowed arrows\n```\nneutral = errors, uri\nplan → (neutral only)\n"
        "synth → plan   (a remark, with commas)\ncli → everything above\n```\n"
    )
    neutral, drawn, allowed = parse_allowed(text)
    assert neutral == ("errors", "uri")
    assert drawn == {"plan": set(), "synth": {"plan"}, "cli": set(), "errors": set(), "uri": set()}
    assert allowed["cli"] == {"errors", "plan", "synth", "uri"}
    assert allowed["errors"] == {"uri"}


def test_the_page_names_the_same_neutral_modules() -> None:
    assert set(NEUTRAL_DRAWN) == set(NEUTRAL), "docs/architecture.md's 'neutral =' line and NEUTRAL disagree"


def test_every_part_is_drawn() -> None:
    missing = sorted(set(_part_arrows()) - set(ALLOWED))
    assert not missing, f"parts with no line in docs/architecture.md's Allowed arrows: {missing}"


def test_every_import_is_an_allowed_arrow() -> None:
    bad = sorted(
        f"{m} imports {t} ({_part(m)} → {_part(t)})"
        for m, ts in _without_root_init(GRAPH).items()
        for t in ts
        if _part(t) != _part(m) and _part(t) not in ALLOWED.get(_part(m), set())
    )
    assert not bad, (
        "arrows not drawn in docs/architecture.md (draw them, with a reason, or remove them):\n" + "\n".join(bad)
    )


def test_every_drawn_arrow_is_made_by_an_import() -> None:
    actual = _part_arrows()
    stale = sorted(f"{a} → {b}" for a, bs in DRAWN.items() for b in bs if b not in actual.get(a, set()))
    assert not stale, "arrows drawn in docs/architecture.md that no import makes (erase them):\n" + "\n".join(stale)


def test_the_graph_is_read_from_the_code() -> None:
    # the checker itself: known arrows are seen (a broken parser would pass every rule vacuously)
    assert "parc.plan.library" in GRAPH["parc.plan.io"] or any(t.startswith("parc.plan") for t in GRAPH["parc.plan.io"])
    assert any(_part(t) == "recognition" for t in GRAPH["parc.pipeline"])
