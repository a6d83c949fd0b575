"""What the tests of the approximate exact recognizers (bounded, pruned) share: the libraries they run on,
the distance between state distributions, and the check that the reported error bound never under-reports."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from conftest import NOISY, kitchen, tv
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition import ExactRecognizer
from parc.recognition.belief import GoalBelief
from parc.synth.generator import generate_library
from parc.synth.scenarios import sample_scenarios

PAPER = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
HIGH = NoiseModel(mislabeled=0.2, missing=0.2, extraneous=0.2)


def _libraries() -> list[tuple[str, PlanLibrary]]:
    out = [("kitchen", kitchen(NOISY))]
    for seed, noise in ((0, PAPER), (1, HIGH), (2, PAPER)):
        lib = generate_library(
            n_actions=5, n_goals=3, depth=3, and_branching=3, order_probability=0.4, seed=seed, noise=noise
        )
        out.append((f"gen{seed}", lib))
    return out


LIBRARIES = _libraries()
IDS = [n for n, _ in LIBRARIES]


def state_tv(a: list[tuple[object, float]], b: list[tuple[object, float]]) -> float:
    pa, pb = dict(a), dict(b)
    return 0.5 * sum(abs(pa.get(k, 0.0) - pb.get(k, 0.0)) for k in set(pa) | set(pb))


def assert_same_as_exact(e: GoalBelief, z: GoalBelief) -> None:
    """``z`` is the exact belief ``e`` (to rounding), with nothing discarded."""
    assert np.allclose(e.probabilities, z.probabilities, rtol=0, atol=1e-12)
    assert e.info["log_evidence"] == pytest.approx(z.info["log_evidence"], abs=1e-9)
    assert [a for a, _ in e.next_actions] == [a for a, _ in z.next_actions]
    assert np.allclose([p for _, p in e.next_actions], [p for _, p in z.next_actions], atol=1e-12)
    assert z.info["error_bound"] == 0.0 and z.info["discarded_mass"] == 0.0 == z.info["discarded_total"]
    assert z.flags == e.flags


def assert_bound_never_under_reports(lib: PlanLibrary, rec: Any, info: dict[str, object]) -> None:
    """error_bound >= TV(rec, exact), over execution states (hence over goals), at every step of 8 streams;
    the estimate ``discarded_total`` never decreases along a stream; every belief's ``info`` holds ``info``;
    and something was dropped somewhere (the bound was exercised, not only 0 >= 0)."""
    exact = ExactRecognizer(lib)
    dropped_somewhere = False
    for s in sample_scenarios(lib, 8, seed=11):
        exact.reset()
        rec.reset()
        total = 0.0
        for sym in s.observed:
            e, b = exact.observe(sym), rec.observe(sym)
            bound = b.info["error_bound"]
            assert total <= b.info["discarded_total"] < 1
            assert b.info["discarded_mass"] <= b.info["discarded_total"] + 1e-12
            total = b.info["discarded_total"]
            assert tv(e.probabilities, b.probabilities) <= bound + 1e-9
            exact_states = exact.state_distribution()
            if hasattr(rec, "by_block"):  # the pruned step's lumped tables: over their blocks
                exact_states = rec.by_block(exact_states)
            assert state_tv(exact_states, rec.state_distribution()) <= bound + 1e-9
            assert 0.0 <= bound <= 1.0 and all(b.info[k] == v for k, v in info.items())
            dropped_somewhere |= b.info["discarded_mass"] > 0
    assert dropped_somewhere
