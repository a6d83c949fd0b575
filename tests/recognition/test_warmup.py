"""``python -m parc.recognition.warmup`` (run by scripts/setup) compiles the optional kernels once."""

from __future__ import annotations

import pytest

from parc.recognition import exact_kernel, kernels, pruned
from parc.recognition.step_tables import step_kernels
from parc.recognition.warmup import main, warm_up


def test_warm_up_runs_every_compiled_path_there_is(capsys: pytest.CaptureFixture[str]) -> None:
    took = warm_up(n_particles=20)
    want = set()
    if kernels.enabled():
        want.add("pf")
        if exact_kernel.enabled():
            want.add("exact")
        if pruned.available():
            want.add("pruned")
        if step_kernels() is not None:
            want.add("bounded")
    assert set(took) == want and all(s >= 0 for s in took.values())
    assert main() == 0
    out = capsys.readouterr().out
    assert ("compiled kernels ready" in out) if want else ("nothing to compile" in out)


def test_warm_up_with_the_kernels_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert warm_up() == {}
