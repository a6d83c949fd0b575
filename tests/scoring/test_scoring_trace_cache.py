"""The one trace scorer and the one recognizer cache of the scoring floor, used by both harnesses."""

from __future__ import annotations

import math

import numpy as np

from parc.corpus import load_library
from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import GoalBelief
from parc.recognition.factory import create_recognizer
from parc.scoring.cache import RecognizerCache, resettable_with_seed
from parc.scoring.trace import observe_trace, score_steps


def test_score_steps_uses_the_chosen_prediction_and_nan_without_target() -> None:
    b0 = GoalBelief(("A", "B"), (0.25, 0.75), next_actions=(("x", 0.6), ("y", 0.4)), next_symbols=(("y", 1.0),))
    b1 = GoalBelief(("A", "B"), (1.0, 0.0))
    acts = score_steps([b0, b1], "A", ["y", None], predicted="actions")
    syms = score_steps([b0, b1], "A", ["y", None], predicted="symbols")
    assert acts.next1[0] == 0.0 and acts.next3[0] == 1.0
    assert syms.next1[0] == 1.0
    assert math.isnan(acts.next1[1]) and math.isnan(syms.next3[1])
    assert acts.top1 == (0.0, 1.0) and acts.rank == (2.0, 1.0) and acts.p_true == (0.25, 1.0)


def test_observe_trace_gives_the_prior_and_one_belief_per_observation() -> None:
    lib = load_library("teadomain")
    rec = create_recognizer(lib, "exact")
    beliefs, elapsed = observe_trace(rec, list(lib.terminals[:2]))
    assert len(beliefs) == 3 and elapsed >= 0
    assert beliefs[0].probabilities == create_recognizer(lib, "exact").belief.probabilities


def test_cache_keeps_deterministic_and_seed_resettable_recognizers_only() -> None:
    lib = load_library("teadomain")
    cache = RecognizerCache(size=2)
    built: list[str] = []

    def build(spec: str, seed: int | None = None) -> GoalRecognizer:
        built.append(spec)
        return create_recognizer(lib, spec, seed=None if seed is None else np.random.default_rng(seed))

    a = cache.get("exact", lambda: build("exact"), deterministic=True)
    assert cache.get("exact", lambda: build("exact"), deterministic=True) is a
    pf = create_recognizer(lib, "pf:50", seed=np.random.default_rng(0))
    no_seed = cache.get("pf", lambda: build("pf:50"), deterministic=False)
    assert cache.get("pf", lambda: build("pf:50"), deterministic=False) is not no_seed
    if resettable_with_seed(pf):
        kept = cache.get("pf-s", lambda: build("pf:50", 1), deterministic=False, seed=1)
        assert cache.get("pf-s", lambda: build("pf:50", 2), deterministic=False, seed=2) is kept
    assert built.count("exact") == 1 and built.count("pf:50") >= 2
    assert len(cache) <= 2
    cache.clear()
    assert len(cache) == 0
