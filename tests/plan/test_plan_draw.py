"""DOT drawings of plan libraries (AND/OR trees, order arcs, OR probabilities) and rendering."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from parc.corpus import load_library
from parc.errors import SinkError
from parc.plan.draw import draw, to_dot
from parc.plan.io import loads_library


def test_tree_layout_of_teadomain() -> None:
    text = to_dot(load_library("teadomain"), layout="tree")
    assert text.startswith('digraph "teadomain" {') and text.rstrip().endswith("}")
    assert "TeaMaking\\nprior 0.333" in text
    assert text.count('label="before"') >= 3  # Fig. 3: three children all before Fill mug
    assert "AND\\np=0.5" in text  # ChocoMaking's two alternatives
    assert text.count('label="Hold(mug)"') >= 4  # trees are expanded, not shared


def test_graph_layout_and_auto() -> None:
    lib = load_library("exp2")
    g = to_dot(lib, layout="graph")
    assert g.count('label="Hold(blue)"') == 1  # one node per symbol
    assert "order 1<3" in g  # the Goal0 rule's explicit order
    assert to_dot(lib, max_nodes=10) == g
    assert to_dot(lib) != g


def test_recursion_is_drawn_as_a_reference() -> None:
    lib = loads_library("terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, S\n  S:\n    - b, S\n    - b\n")
    assert "↻ S" in to_dot(lib, layout="tree")


def test_quoting() -> None:
    lib = loads_library("terminals: ['say \"hi\"']\ngoals: [G]\nrules:\n  G: {body: ['say \"hi\"']}\n")
    assert 'label="say \\"hi\\""' in to_dot(lib)


def test_draw_files(tmp_path: Path) -> None:
    lib = load_library("teadomain")
    assert draw(lib, tmp_path / "a.gv") == [tmp_path / "a.gv"]
    with pytest.raises(SinkError, match=r"unsupported drawing format '\.jpg'"):
        draw(lib, tmp_path / "a.jpg")
    if shutil.which("dot") is None:  # pragma: no cover
        with pytest.raises(SinkError, match="needs the Graphviz program 'dot'"):
            draw(lib, tmp_path / "a.png")
        return
    files = draw(lib, tmp_path / "a.png")
    assert files == [tmp_path / "a.dot", tmp_path / "a.png"]
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"


def test_missing_dot_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(shutil, "which", lambda _: None)
    with pytest.raises(SinkError, match=r"needs the Graphviz program 'dot'.*DOT source was written to .*b\.dot"):
        draw(load_library("teadomain"), tmp_path / "b.svg")
    assert (tmp_path / "b.dot").exists()
