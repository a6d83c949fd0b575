"""Shared fixtures and test libraries (import the plain ones with ``from conftest import …``).

- ``shared_data``: the read-only shared data folder (never copied into the project);
- ``two_goals``, ``kitchen``, ``NOISY``, ``tv``: small recognition libraries, a noise model and the
  total-variation distance, shared by the exact and particle-filter tests;
- ``TOY`` (also the ``toy_library`` fixture): the benchmark harness's toy library;
- ``tiny_tmpfs``: a small tmpfs mounted for a full-disk test (skips where mounting needs root), always unmounted;
- ``load_benchmark``: a script of ``benchmarks/`` as a module (the campaigns' generators and judges under test).

The asset registry (:mod:`parc.assets`) is pointed at the shared data folder as its mirror and at a temporary
cache, so that no test downloads anything or writes to the user's cache.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from parc.datasets import shared_data_or_none
from parc.plan.library import PlanLibrary, Rule
from parc.plan.noise import NoiseModel, NoiseSpec

# The bench's toy recognizers are named by module in recognizer specs ("test_bench_support:toy"), by tests of
# tests/bench and of tests/cli alike, and by the worker processes the harness forks: their folder is importable
# whichever test runs first (since the tests mirror src/parc in folders).
sys.path.insert(0, str(Path(__file__).resolve().parent / "bench"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    root = shared_data_or_none()
    if root is None:
        pytest.fail("../shared/data not found (set PARC_SHARED_DATA)")
    return root


def pytest_configure(config: pytest.Config) -> None:
    root = shared_data_or_none()
    if root is not None:
        os.environ.setdefault("PARC_ASSET_MIRROR", str(root))
    os.environ.setdefault("PARC_CACHE_DIR", tempfile.mkdtemp(prefix="parc-test-cache-"))


def load_benchmark(stem: str) -> ModuleType:
    """``benchmarks/STEM.py`` as the module ``parc_STEM``, loaded once per process (the scripts are not a package;
    their dataclasses look their module up in ``sys.modules``, so it is registered there)."""
    name = f"parc_{stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "benchmarks" / f"{stem}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@contextlib.contextmanager
def tiny_tmpfs(mnt: Path, size: str, *, ro: bool = False) -> Iterator[Path]:
    """A ``size`` tmpfs mounted on the new folder ``mnt`` (skips the test where mounting needs root).

    It is unmounted on every exit; when a file on it is still open (``EBUSY``) the unmount is lazy, so that no
    mount is left under pytest's temporary folders (their clean-up fails on one, in a later run too).
    """
    mnt.mkdir()
    opts = f"size={size}" + (",ro" if ro else "")
    if subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(mnt)], capture_output=True, check=False).returncode:
        pytest.skip("cannot mount a small tmpfs here (needs root): the full-disk case is not checked")
    try:
        yield mnt
    finally:
        if subprocess.run(["umount", str(mnt)], capture_output=True, check=False).returncode:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True, check=False)


# -- recognition test libraries -------------------------------------------------------------------
def two_goals(noise: NoiseModel | None = None) -> PlanLibrary:
    """X = a then b; Y = b then c."""
    return PlanLibrary(
        terminals=("a", "b", "c"),
        nonterminals=("X", "Y"),
        goals=("X", "Y"),
        rules=(Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("b", "c"), ((0, 1),))),
        noise=noise or NoiseModel(),
        name="two-goals",
    )


def kitchen(noise: NoiseModel | None = None) -> PlanLibrary:
    """Three goals with OR choices, unordered and shared sub-plans (a small but not trivial state space)."""
    return PlanLibrary(
        terminals=("a", "b", "c", "d", "e"),
        nonterminals=("Tea", "Coffee", "Choc", "Boil", "Cup"),
        goals=("Tea", "Coffee", "Choc"),
        rules=(
            Rule("Tea", ("Boil", "Cup", "a"), ((0, 2), (1, 2))),
            Rule("Coffee", ("Boil", "b", "Cup"), ((1, 2),), probability=0.5),
            Rule("Coffee", ("d", "b", "e"), ((0, 1),), probability=0.5),
            Rule("Choc", ("Cup", "e", "a")),
            Rule("Boil", ("c", "d"), ((0, 1),), probability=0.7),
            Rule("Boil", ("d",), probability=0.3),
            Rule("Cup", ("e",)),
        ),
        goal_priors=(0.5, 0.3, 0.2),
        noise=noise or NoiseModel(),
        name="kitchen",
    )


NOISY = NoiseModel(mislabeled=0.2, missing=0.1, extraneous=0.1, overrides={"e": NoiseSpec(mislabeled=0.05)})


def tv(p: tuple[float, ...], q: tuple[float, ...]) -> float:
    """Total-variation distance between two goal posteriors (shared by the particle-filter tests)."""
    return 0.5 * float(np.abs(np.subtract(p, q)).sum())


# -- the benchmark harness's toy library ----------------------------------------------------------
TOY = PlanLibrary(
    terminals=("a", "b", "c", "d"),
    nonterminals=("G1", "G2", "G3", "S"),
    goals=("G1", "G2", "G3"),
    rules=(
        Rule("G1", ("a", "S"), ((0, 1),)),
        Rule("G1", ("a", "c")),
        Rule("S", ("b", "c")),
        Rule("G2", ("b", "c", "d")),
        Rule("G3", ("d", "a"), ((0, 1),)),
    ),
    name="toy",
)


@pytest.fixture
def toy_library() -> PlanLibrary:
    """The benchmark harness's toy library (3 goals, 4 actions)."""
    return TOY
