"""The bootstrap filter's compiled kernels (numba, the ``fast`` extra) against its numpy path: the same
populations, draws and beliefs bit for bit (issue 21, round 6)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOISY, kitchen
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition.bootstrap import BootstrapFilter
from parc.synth.scenarios import sample_scenarios

numba = pytest.importorskip("numba", reason="the compiled kernels need numba (pip install 'parc-robotics[fast]')")


def _generated() -> PlanLibrary:
    from parc.synth.generator import generate_library

    noise = NoiseModel(mislabeled=0.3, missing=0.2, extraneous=0.1)  # missing chains: several rounds per draw
    return generate_library(
        noise=noise, n_actions=6, n_goals=4, depth=3, and_branching=4, order_probability=0.5, seed=2
    )


def _run(pf: BootstrapFilter, lib: PlanLibrary, n: int) -> list[tuple[object, ...]]:
    out: list[tuple[object, ...]] = []
    for s in sample_scenarios(lib, n, seed=4):
        pf.reset()
        for sym in s.observed:
            b = pf.observe(sym)
            out.append((b.probabilities, b.next_actions, b.next_symbols, b.flags, b.info["survivors"]))
        out.append(tuple(sorted((hash(st), c) for st, c in pf.population)))
    return out


@pytest.mark.parametrize(
    "kw",
    [
        {"n_particles": 300},
        {"n_particles": 300, "stratified": False},  # plain draws and refills
        {"n_particles": 300, "max_cached_states": 40},  # tables rebuilt between observations
        {"n_particles": 7},  # populations die: rebuilt through the conditioned law
    ],
)
def test_kernels_give_the_numpy_paths_beliefs_bit_for_bit(kw: dict[str, object]) -> None:
    lib = _generated()
    fast = BootstrapFilter(lib, seed=3, fast=True, **kw)
    slow = BootstrapFilter(lib, seed=3, fast=False, **kw)
    assert fast._fast and not slow._fast
    a, b = _run(fast, lib, 8), _run(slow, lib, 8)
    assert a == b
    if "max_cached_states" in kw:
        assert fast.model.generation > 0  # the rebuilds did happen


def test_kernels_on_a_noisy_library_with_pending_actions() -> None:
    lib = kitchen(NOISY)
    fast = BootstrapFilter(lib, n_particles=200, seed=5, fast=True)
    slow = BootstrapFilter(lib, n_particles=200, seed=5, fast=False)
    assert _run(fast, lib, 10) == _run(slow, lib, 10)


def test_advance_matches_the_numpy_draws_with_long_silent_chains() -> None:
    lib = _generated()
    pf = BootstrapFilter(lib, n_particles=50, seed=0, fast=True)
    cm = pf.model
    ids, _ = cm.initial()
    pop = np.repeat(ids, 400)
    a = cm.advance_bootstrap(pop, np.random.default_rng(9), stratified=True)
    b = cm.advance(pop, np.random.default_rng(9), stratified=True)
    assert np.array_equal(a, b)
    a = cm.advance_bootstrap(pop, np.random.default_rng(9))
    b = cm.advance(pop, np.random.default_rng(9))
    assert np.array_equal(a, b)
