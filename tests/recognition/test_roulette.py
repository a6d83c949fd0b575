"""The bounded recognizer's unbiased cut (``roulette``, issue 21 round 12): the systematic sample keeps each light
state with probability mass / threshold at the threshold's mass, the compiled loop and numpy agree bit for bit, the
error bound never under-reports, it is closer to exact than the plain cut, and ``auto`` takes it where measured (the
output as a function of the stream alone: test_recognition_bounded.py, past the cache bound)."""

from __future__ import annotations

import numpy as np
import pytest
from approx_cases import IDS, LIBRARIES, PAPER, assert_bound_never_under_reports

from parc.errors import ConfigError
from parc.plan.library import PlanLibrary
from parc.recognition import auto as auto_mod
from parc.recognition.auto import AutoRecognizer
from parc.recognition.bounded import BoundedRecognizer
from parc.recognition.factory import create_recognizer
from parc.recognition.step_tables import step_kernels
from parc.synth.generator import generate_preset
from parc.synth.scenarios import sample_scenarios


def _masses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = rng.random(n) ** 8
    return np.asarray(w / w.sum())


def _tables() -> BoundedRecognizer:
    return BoundedRecognizer(LIBRARIES[1][1], threshold=1e-3)


def test_systematic_cut_keeps_each_light_state_with_probability_mass_over_threshold() -> None:
    """Over a grid of K offsets the average kept mass of every state is its mass (to one grid step): the cut is
    unbiased; heavy states keep their mass, survivors carry the threshold's, the rest is reported dropped."""
    st = _tables()._cm
    w = _masses(300, 1)
    ids = np.arange(300, dtype=np.int64) * 7
    th = 0.01
    k = 400
    total = np.zeros(300)
    for j in range(k):
        u = (j + 0.5) / k
        ki, kw, dw = st.split_systematic(ids, w, th, u)
        kept = dict(zip(ki.tolist(), kw.tolist(), strict=True))
        assert all(kept[i] == w[i // 7] for i in ki.tolist() if w[i // 7] >= th)  # heavy: as they were
        assert all(v == th for i, v in kept.items() if w[i // 7] < th)  # survivors: at the threshold
        survived = w[ids.searchsorted(ki)][kw == th]  # the light states kept, at their own masses
        assert np.isclose(survived.sum() + dw.sum(), w[w < th].sum(), rtol=1e-12)
        assert abs(kw.sum() - 1.0) <= th  # the sample's count: the light mass over the threshold, to one state
        assert list(ki) == sorted(ki.tolist())  # the order given
        total[ids.searchsorted(ki)] += kw
    assert np.allclose(total / k, w, rtol=0, atol=th / k + 1e-15)


def test_systematic_cut_numpy_and_compiled_give_the_same_floats(monkeypatch: pytest.MonkeyPatch) -> None:
    if step_kernels() is None:
        pytest.skip("numba is not installed (the `fast` extra): only the numpy path exists here")
    fast = _tables()._cm
    w = _masses(5000, 2)
    ids = np.arange(5000, dtype=np.int64)[::-1].copy()
    got = [fast.split_systematic(ids, w, th, u) for th in (1e-5, 1e-4, 1e-3) for u in (0.0, 0.37, 0.999)]
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    slow = _tables()._cm
    assert slow._k is None
    want = [slow.split_systematic(ids, w, th, u) for th in (1e-5, 1e-4, 1e-3) for u in (0.0, 0.37, 0.999)]
    for a, b in zip(got, want, strict=True):
        assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize(("name", "lib"), LIBRARIES, ids=IDS)
@pytest.mark.parametrize(
    "options",
    [
        {"threshold": 1e-2, "roulette": True},
        {"threshold": 0.05, "roulette": True},
        {"threshold": 0.05, "roulette": True, "goal_mass": True, "chain_floor": 0.1},
        {"threshold": 1e-2, "roulette": True, "chain_floor": 0.5},
    ],
)
def test_roulette_error_bound_never_under_reports(name: str, lib: PlanLibrary, options: dict[str, object]) -> None:
    """The survivors' added mass is held in excess (the ledger's second ghost): the bound still holds."""
    assert_bound_never_under_reports(lib, BoundedRecognizer(lib, **options), {"recognizer": "bounded"})  # type: ignore[arg-type]


def test_roulette_is_closer_to_exact_than_the_plain_cut_at_the_same_threshold() -> None:
    """At a coarse threshold on a noisy library the plain cut loses the light states' futures; the unbiased one
    keeps them in expectation: over 20 streams its mean TV of P(goal) to exact is lower."""
    from conftest import tv
    from parc.recognition import ExactRecognizer

    lib = generate_preset("paper-exp2", seed=0, order_probability=0.5).with_noise(PAPER)  # 5,241 states
    exact = ExactRecognizer(lib)
    plain = BoundedRecognizer(lib, threshold=3e-3, goal_mass=True)
    roul = BoundedRecognizer(lib, threshold=3e-3, goal_mass=True, roulette=True, chain_floor=0.1)
    err = {"plain": [], "roulette": []}
    for s in sample_scenarios(lib, 20, seed=4):
        for rec in (exact, plain, roul):
            rec.reset()
        for o in s.observed:
            e = exact.observe(o).probabilities
            err["plain"].append(tv(e, plain.observe(o).probabilities))
            err["roulette"].append(tv(e, roul.observe(o).probabilities))
    assert np.mean(err["roulette"]) < np.mean(err["plain"])


def test_roulette_options_and_auto() -> None:
    lib = LIBRARIES[1][1]
    rec = create_recognizer(lib, "exact:threshold=1e-3:roulette=true:chain_floor=0.25")
    assert isinstance(rec, BoundedRecognizer) and rec.roulette and rec.chain_floor == 0.25
    with pytest.raises(ValueError, match="chain_floor"):
        BoundedRecognizer(lib, threshold=1e-3, chain_floor=0.0)
    with pytest.raises(ConfigError, match="roulette"):
        create_recognizer(lib, "exact:threshold=1e-3:roulette=maybe")
    # auto: the unbiased cut over canonical states past AUTO_FITS_BELOW (the grammar's lower bound), plain below it
    assert auto_mod._roulette(None, True) and auto_mod._roulette(10**6, True)
    assert not auto_mod._roulette(10**6, False) and not auto_mod._roulette(1000, True)
    forced = AutoRecognizer(lib, max_states=5)  # a small library: its lower bound is under AUTO_FITS_BELOW: plain
    assert forced.choice == "bounded" and not forced.recognizer.roulette  # type: ignore[union-attr]


def test_auto_takes_the_unbiased_cut_past_the_fits_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the grammar's lower bound is past AUTO_FITS_BELOW (the 10^6-state libraries; lowered here), ``auto``'s
    bounded recognizer runs the unbiased cut at AUTO_ROULETTE_THRESHOLD with the chain floor, and says so;
    an explicit threshold keeps the plain cut unless ``roulette`` is asked for."""
    lib = LIBRARIES[1][1]
    monkeypatch.setattr(auto_mod, "AUTO_FITS_BELOW", 0)
    auto = AutoRecognizer(lib, max_states=5)
    rec = auto.recognizer
    assert auto.choice == "bounded" and isinstance(rec, BoundedRecognizer)
    assert rec.roulette and rec.threshold == auto_mod.AUTO_ROULETTE_THRESHOLD
    assert rec.chain_floor == auto_mod.AUTO_CHAIN_FLOOR
    assert "unbiased cut" in auto.reason and "chain floor 2e-06" in auto.reason
    b = auto.observe(lib.terminals[0])
    assert b.info["auto"] == "bounded" and 0.0 <= b.info["auto_bound"] <= 1.0
    given = AutoRecognizer(lib, max_states=5, threshold=1e-3)
    assert not given.recognizer.roulette  # type: ignore[union-attr]
    asked = AutoRecognizer(lib, max_states=5, threshold=1e-3, roulette=True)
    assert asked.recognizer.roulette and asked.recognizer.threshold == 1e-3  # type: ignore[union-attr]
