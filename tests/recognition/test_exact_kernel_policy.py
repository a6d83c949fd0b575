"""When the exact recognizer turns to its compiled step (:mod:`parc.recognition.exact_kernel`): loaded in a
background thread once a stream passes ``EARLY_STREAM`` observations, numpy until then, the same beliefs
either side of the switch; a failed load (numba missing, the self-check failing, an error) keeps numpy and says
why; ``PARC_KERNELS`` still forces either path; exit and fork while it loads neither hang nor crash."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from parc.corpus import load_library
from parc.recognition import exact_kernel
from parc.recognition.belief import GoalBelief
from parc.recognition.exact import ExactRecognizer
from parc.synth.scenarios import sample_scenarios

KERNEL_ON = exact_kernel.enabled()
needs_kernel = pytest.mark.skipif(not KERNEL_ON, reason=f"compiled exact step off: {exact_kernel.why_not()}")
SRC = Path(__file__).resolve().parents[2] / "src"


def _stream(lib_name: str, n: int, seed: int = 4) -> list[str]:
    return [s for sc in sample_scenarios(load_library(lib_name), n, seed=seed) for s in sc.observed]


def _reference(lib_name: str, stream: list[str], monkeypatch: pytest.MonkeyPatch, **kw: Any) -> list[GoalBelief]:
    with monkeypatch.context() as m:
        m.setenv("PARC_KERNELS", "numpy")
        rec = ExactRecognizer(load_library(lib_name), **kw)
        return [rec.observe(s) for s in stream]


@pytest.fixture
def fresh(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """The loader's state as in a new process (numba itself stays imported: the load is then quick)."""
    exact_kernel.wait_loaded()
    monkeypatch.delenv("PARC_KERNELS", raising=False)
    state: dict[str, Any] = {}
    monkeypatch.setattr(exact_kernel, "_state", state)
    monkeypatch.setattr(exact_kernel, "EARLY_STREAM", 8)
    monkeypatch.setattr(exact_kernel, "EARLY_SECONDS", 0.0)
    return state


@needs_kernel
@pytest.mark.parametrize("explain_k", [0, 3])
def test_the_background_load_switches_mid_stream_with_the_same_beliefs(
    explain_k: int, fresh: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    stream = _stream("kitchen-coco", 16)
    assert len(stream) > 40
    ref = _reference("kitchen-coco", stream, monkeypatch, explain_k=explain_k)
    rec = ExactRecognizer(load_library("kitchen-coco"), explain_k=explain_k)
    got, compiled = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the load in its thread warns nothing
        for i, s in enumerate(stream):
            got.append(rec.observe(s))
            compiled.append(rec._tables is not None)
            if i == 7:
                assert "thread" not in fresh  # not before EARLY_STREAM observations
            if i == 20:
                assert "thread" in fresh
                assert exact_kernel.wait_loaded(30)  # (in a real stream the next observations stay on numpy)
    assert not any(compiled[:8]) and all(compiled[22:])  # numpy first, then the compiled step
    assert got == ref  # every float, flag and explanation the same on both sides of the switch
    assert not exact_kernel.loading() and exact_kernel.why_not() == ""


@needs_kernel
def test_the_loader_warms_the_step_so_that_the_first_compiled_call_compiles_nothing(fresh: dict[str, Any]) -> None:
    assert exact_kernel.load_in_background() and not exact_kernel.load_in_background()  # one loader
    assert exact_kernel.wait_loaded(30)
    k = exact_kernel.kernel()
    before = len(k.run_block.signatures)
    rec = ExactRecognizer(load_library("teadomain"))
    for s in _stream("teadomain", 2):
        rec.observe(s)
    assert rec._tables is not None and len(k.run_block.signatures) == before


@pytest.mark.parametrize("failure", ["no numba", "self-check", "error"])
def test_a_failed_background_load_stays_on_numpy_and_says_why(
    failure: str, fresh: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    if failure != "no numba" and not KERNEL_ON:
        pytest.skip("compiled exact step off")
    if failure == "no numba":
        import parc.recognition

        monkeypatch.setitem(sys.modules, "parc.recognition.exact_numba", None)  # its import raises ImportError
        monkeypatch.delattr(parc.recognition, "exact_numba", raising=False)
        expected = "numba is not installed"
    elif failure == "self-check":
        monkeypatch.setattr(exact_kernel, "_mismatch", lambda k: "add.reduce of 3 numbers")
        expected = "differ from numpy's here (add.reduce of 3 numbers)"
    else:

        def boom(k: Any) -> None:
            raise RuntimeError("no machine code for this target")

        monkeypatch.setattr(exact_kernel, "_warm", boom)
        expected = "RuntimeError: no machine code for this target"
    stream = _stream("teadomain", 6)
    ref = _reference("teadomain", stream, monkeypatch)
    rec = ExactRecognizer(load_library("teadomain"))
    got = []
    for i, s in enumerate(stream):
        got.append(rec.observe(s))
        if i == 10:
            exact_kernel.wait_loaded(30)
    assert "thread" in fresh and fresh["k"] is None and rec._tables is None
    assert expected in exact_kernel.why_not() and not exact_kernel.enabled()
    assert got == ref


def test_a_stream_short_in_time_or_in_observations_never_starts_the_load(
    fresh: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A file of thousands of observations read in a fraction of a second, or a minute of some twenty
    observations (``parc demo``): numba is never loaded; past ``LONG_STREAM`` observations it is, in the
    background."""
    monkeypatch.setattr(exact_kernel, "EARLY_SECONDS", 3600.0)
    monkeypatch.setattr(exact_kernel, "LONG_STREAM", 60)
    assert not exact_kernel.wanted(59, 100, 10.0) and not exact_kernel.wanted(7, 100, 7200.0)
    assert "thread" not in fresh and "k" not in fresh
    rec = ExactRecognizer(load_library("teadomain"))
    stream = _stream("teadomain", 12)
    assert len(stream) > 61
    rec.observe_many(stream[:59])
    assert "thread" not in fresh and rec._tables is None
    rec.observe_many(stream[59:61])  # (a block is filtered by the path chosen at its start)
    rec.observe(stream[61])  # past 60 observations: a long stream
    assert "thread" in fresh
    exact_kernel.wait_loaded(30)


def test_parc_kernels_still_forces_either_path(fresh: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert not exact_kernel.load_in_background() and not exact_kernel.wanted(10_000, 10**6)
    assert "thread" not in fresh and "k" not in fresh  # numpy forced: numba is never loaded
    monkeypatch.setenv("PARC_KERNELS", "numba")
    ok = exact_kernel.wanted(0, 10)  # loaded now, in this thread, from the first observation
    assert "thread" not in fresh and "k" in fresh and ok == (fresh["k"] is not None)


def _python(code: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    env.pop("PARC_KERNELS", None)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.subprocess
@needs_kernel
@pytest.mark.parametrize("delay", [0.0, 0.3])
def test_exit_while_the_step_loads_neither_hangs_nor_crashes_nor_warns(delay: float) -> None:
    code = (
        "import time, parc.recognition.exact\nfrom parc.recognition import exact_kernel as ek\n"
        f"assert ek.load_in_background()\ntime.sleep({delay})\nprint(ek.loading())\n"
    )
    done = _python(code)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert done.stdout.strip() in ("True", "False")


@pytest.mark.subprocess
@needs_kernel
def test_a_child_forked_while_the_step_loads_does_not_deadlock() -> None:
    code = (
        "import os, parc.recognition.exact\nfrom parc.recognition import exact_kernel as ek\n"
        "ek.load_in_background()\npid = os.fork()\n"
        "if pid == 0:\n"
        "    k = ek.kernel()\n"
        "    os._exit(0 if k is not None or 'forked' in ek.why_not() else 3)\n"
        "_, status = os.waitpid(pid, 0)\nprint(os.waitstatus_to_exitcode(status))\n"
    )
    done = _python(code)
    assert done.returncode == 0 and done.stdout.strip() == "0", (done.stdout, done.stderr)


class _Recorder:
    """Stands for the kernel module: records the numba types of ``run_block``'s arguments."""

    types: list[Any] | None = None

    def run_block(self, *args: Any) -> None:
        import numba

        self.types = [numba.typeof(a) for a in args]


@needs_kernel
def test_the_loaders_warm_call_has_the_argument_types_of_the_real_step() -> None:
    """So that the machine code the loader loads is the one a recognizer's first compiled step runs."""
    warm, real = _Recorder(), _Recorder()
    exact_kernel._warm(warm)
    rec = ExactRecognizer(load_library("teadomain"))
    tables = exact_kernel.ExactTables(rec._sp, rec._cm.goal, rec._cm.finished, rec._cm.n_goals, 3, 3)
    tables.run(real, np.zeros(2, dtype=np.int64), rec._b, rec._occ, rec.tol, rec._cm.max_chain)
    assert warm.types is not None and warm.types == real.types
