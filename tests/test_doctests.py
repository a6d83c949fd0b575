"""Every module's examples run: the ``>>>`` lines of every docstring in ``src/parc`` are doctests.

One test per module that carries examples, found by reading the source (so a new module's examples are run
without being listed anywhere). A module that needs an optional extra which is not installed is skipped with
the extra's message (:class:`parc.errors.MissingExtraError`, or the ``ImportError`` of a third-party package);
an example that cannot run here (hardware, a file the reader would have) says ``# doctest: +SKIP`` in the
docstring itself. Examples run in a temporary working directory, so one that writes a file writes it there.
"""

from __future__ import annotations

import doctest
import importlib
import os
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC / "parc"
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules_with_examples() -> list[str]:
    return sorted(
        _module_name(p)
        for p in ROOT.rglob("*.py")
        if p.name != "__main__.py" and ">>>" in p.read_text(encoding="utf-8")
    )


MODULES = _modules_with_examples()


@pytest.mark.parametrize("name", MODULES)
def test_module_examples_run(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from parc.errors import MissingExtraError

    try:
        module = importlib.import_module(name)
    except MissingExtraError as err:
        pytest.skip(str(err))
    except ImportError as err:
        if (err.name or "").split(".")[0] in ("parc", ""):
            raise
        pytest.skip(f"{name} needs {err.name}, which is not installed")
    tests = [t for t in doctest.DocTestFinder().find(module, name) if t.examples]
    assert tests, f"{name} has '>>>' in its source but no docstring example was found (is it in a comment?)"
    monkeypatch.chdir(tmp_path)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    failures: list[str] = []
    for test in tests:
        out: list[str] = []
        result = runner.run(test, out=out.append)
        if result.failed:
            failures.append("".join(out))
    assert not failures, f"examples of {name} fail:\n" + "\n".join(failures)


def test_every_module_with_examples_is_collected() -> None:
    # the collector itself: the package's own docstring and modules deep in the tree are found
    assert "parc" in MODULES
    assert "parc.perception.activity" in MODULES
    assert all(os.sep not in m and not m.endswith("__main__") for m in MODULES)
    assert len(MODULES) >= 50
