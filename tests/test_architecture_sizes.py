"""No module in ``src/parc`` over ~500 lines unless its docstring says why (a line starting ``Size:``).

The rule of docs/architecture.md ("one role per file"): a long file is a sign of several roles; one that is
long for a reason says the reason at its top, where a reader meets it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "src" / "parc"
LIMIT = 500

def _lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def _has_size_reason(path: Path) -> bool:
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))) or ""
    return any(line.strip().startswith("Size:") and len(line.strip()) > len("Size:") for line in doc.splitlines())


def _oversized() -> list[str]:
    return sorted(
        p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*.py") if _lines(p) > LIMIT and not _has_size_reason(p)
    )


def test_every_long_module_says_why() -> None:
    bad = [f"{m} ({_lines(ROOT / m)} lines)" for m in _oversized()]
    assert not bad, (
        f"modules over {LIMIT} lines without a 'Size:' line in their docstring (split them along their roles, "
        "or say why they are one):\n" + "\n".join(bad)
    )


def test_the_check_sees_a_size_line(tmp_path: Path) -> None:
    # the checker itself: a docstring with a Size: line counts, one without does not, a bare "Size:" does not
    with_reason = tmp_path / "a.py"
    with_reason.write_text('"""Title.\n\nSize: one table of 600 rows.\n"""\nX = 1\n', encoding="utf-8")
    without = tmp_path / "b.py"
    without.write_text('"""Title.\n\nSizes vary.\n"""\nX = 1\n', encoding="utf-8")
    bare = tmp_path / "c.py"
    bare.write_text('"""Title.\n\nSize:\n"""\n', encoding="utf-8")
    no_doc = tmp_path / "d.py"
    no_doc.write_text("X = 1\n", encoding="utf-8")
    assert _has_size_reason(with_reason)
    assert not _has_size_reason(without)
    assert not _has_size_reason(bare)
    assert not _has_size_reason(no_doc)
