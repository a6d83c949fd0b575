"""The pruned exact step (issue 21): threshold 0 is the exact recognizer, the error bound never under-reports,
the same stream gives the same bits, and ``auto`` chooses it (and says so) only where the exact step's estimate
is over the budget."""

from __future__ import annotations

import numpy as np
import pytest
from approx_cases import IDS, LIBRARIES, PAPER, assert_bound_never_under_reports, assert_same_as_exact, state_tv

from conftest import NOISY, kitchen, tv
from parc.corpus import load_library
from parc.plan.library import PlanLibrary
from parc.recognition import ExactRecognizer, auto, pruned, recognize
from parc.recognition.auto import AutoRecognizer
from parc.recognition.factory import create_recognizer
from parc.recognition.pruned import PrunedRecognizer, probe_work
from parc.synth.generator import generate_preset
from parc.synth.scenarios import sample_scenarios

needs_kernel = pytest.mark.skipif(not pruned.available(), reason=f"pruned step off: {pruned.why_not()}")
pytestmark = needs_kernel


@pytest.mark.parametrize(("name", "lib"), LIBRARIES, ids=IDS)
@pytest.mark.parametrize("lump", [False, True])
def test_threshold_zero_is_the_exact_recognizer(name: str, lib: PlanLibrary, lump: bool) -> None:
    """Over states and over the lumped blocks alike: the exact goals, prediction and p_end; the explanations'
    masses are exact's over states, the blocks' (the sums of their states' exact masses) when lumped."""
    exact = ExactRecognizer(lib)
    rec = PrunedRecognizer(lib, base=ExactRecognizer(lib), threshold=0.0, lump=lump)
    for s in sample_scenarios(lib, 6, seed=5):
        exact.reset()
        rec.reset()
        for sym in s.observed:
            e, z = exact.observe(sym), rec.observe(sym)
            assert_same_as_exact(e, z)
            assert [a for a, _ in e.next_symbols] == [a for a, _ in z.next_symbols]
            assert z.info["p_end"] == pytest.approx(e.info["p_end"], abs=1e-12)
            exact_states = rec.by_block(exact.state_distribution())
            assert state_tv(exact_states, rec.state_distribution()) < 1e-12
            # the heaviest states' (blocks') masses (which of two tied states is listed may differ)
            heaviest = [p for _, p in exact_states[: len(z.explanations)]]
            assert np.allclose(heaviest, [h.probability for h in z.explanations], atol=1e-12)
            if not lump:
                assert np.allclose([h.probability for h in e.explanations], heaviest, atol=1e-12)


@pytest.mark.parametrize(("name", "lib"), LIBRARIES, ids=IDS)
@pytest.mark.parametrize("threshold", [1e-3, 1e-2, 0.05])
@pytest.mark.parametrize("roulette", [False, True])
def test_the_error_bound_never_under_reports(name: str, lib: PlanLibrary, threshold: float, roulette: bool) -> None:
    """error_bound >= TV(pruned, exact) at every step; ``discarded_total`` never decreases along a stream; with
    the unbiased cut (round 12) too, its survivors' added mass held in excess."""
    rec = PrunedRecognizer(lib, threshold=threshold, roulette=roulette, chain_floor=0.5 if roulette else 1.0)
    assert_bound_never_under_reports(lib, rec, {"recognizer": "pruned", "threshold": threshold})


def test_the_unbiased_cut_of_the_pruned_step_is_a_function_of_the_stream_and_closer_to_exact() -> None:
    """``roulette``: the same beliefs after reset() (the offsets' generator seeded again); at a coarse threshold on a
    noisy library a lower mean TV of P(goal) to exact than the plain cut's; ``chain_floor`` checked."""
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.5).with_noise(PAPER)  # 5,241 states
    exact = ExactRecognizer(lib)
    plain = PrunedRecognizer(lib, threshold=3e-3)
    roul = PrunedRecognizer(lib, threshold=3e-3, roulette=True)
    err: dict[str, list[float]] = {"plain": [], "roulette": []}
    scen = sample_scenarios(lib, 15, seed=4)
    first = [b.probabilities for b in recognize(roul, scen[0].observed)]
    for s in scen:
        for e, p, r in zip(*(recognize(x, s.observed) for x in (exact, plain, roul)), strict=True):
            err["plain"].append(tv(e.probabilities, p.probabilities))
            err["roulette"].append(tv(e.probabilities, r.probabilities))
    assert [b.probabilities for b in recognize(roul, scen[0].observed)] == first
    assert np.mean(err["roulette"]) < np.mean(err["plain"])
    with pytest.raises(ValueError, match="chain_floor"):
        PrunedRecognizer(lib, threshold=1e-3, chain_floor=2.0)


def test_same_stream_same_bits_and_odd_symbols() -> None:
    lib = LIBRARIES[1][1]
    rec = PrunedRecognizer(lib, threshold=1e-3)
    stream = [o for s in sample_scenarios(lib, 4, seed=7) for o in s.observed]
    stream.insert(3, "NotAnAction")
    with pytest.warns(Warning, match="not a terminal"):
        first = recognize(rec, stream)
    rec.reset()
    assert recognize(rec, stream) == first  # every float equal (the support's order is the stream's)
    assert "unknown_symbol" in first[3].flags and first[3].probabilities == first[2].probabilities
    assert rec.work > 0 and rec.n_support >= 1


def test_probe_work_falls_with_the_threshold() -> None:
    lib = LIBRARIES[2][1]
    rec = PrunedRecognizer(lib, threshold=0.0)
    streams = [s.observed for s in sample_scenarios(lib, 3, seed=1)]
    work = probe_work(rec, streams, (0.0, 1e-3, 1e-1))
    assert work[0] >= work[1] >= work[2] > 0 and rec.threshold == 0.0


def test_spec_and_options() -> None:
    lib = kitchen(NOISY)
    rec = create_recognizer(lib, "exact:pruned=true:threshold=1e-4")
    assert isinstance(rec, PrunedRecognizer) and rec.threshold == 1e-4
    states = create_recognizer(lib, "exact:pruned=true:threshold=1e-4:lump=false")
    assert isinstance(states, PrunedRecognizer) and states.tables.n == len(states.tables.block) == rec.n_reachable
    with pytest.raises(Exception, match="bogus"):
        create_recognizer(lib, "exact:pruned=true:bogus=1")
    with pytest.raises(ValueError, match="threshold"):
        PrunedRecognizer(lib, threshold=1.5)


def test_auto_chooses_by_the_estimated_step(monkeypatch: pytest.MonkeyPatch) -> None:
    """Over the budget the pruned step (the smallest threshold that fits), reported in the reason and in every
    belief (``auto`` "pruned", ``auto_bound`` = its error bound); within it, the exact recognizer as before."""
    lib = LIBRARIES[1][1]
    monkeypatch.setattr(auto, "AUTO_EXACT_STATES", 0)  # estimate even this small library
    th = (1e-3, 1e-2, 5e-2)  # thresholds that drop states of this small library (the default ones do not)
    monkeypatch.setattr(auto, "AUTO_PRUNE_THRESHOLDS", th)
    exact = AutoRecognizer(lib, budget_ms=1e6)
    assert exact.choice == "exact" and exact.estimates["exact"] <= 1e6
    assert exact.reason.startswith("exact recognizer:")
    work = exact.estimates
    assert work["exact"] > work[f"{th[0]:g}"] > work[f"{th[-1]:g}"]
    # a budget between the estimates of two thresholds: the smallest threshold under it is taken
    budget = (work[f"{th[0]:g}"] + work[f"{th[-1]:g}"]) / 2
    rec = AutoRecognizer(lib, budget_ms=budget)
    assert rec.choice == "pruned" and isinstance(rec.recognizer, PrunedRecognizer)
    fits = [t for t in th if rec.estimates[f"{t:g}"] <= budget]
    assert fits and rec.recognizer.threshold == fits[0] and "pruned exact step" in rec.reason
    assert not rec.recognizer.roulette  # type: ignore[union-attr]
    # asked for (round 12): the unbiased cut at AUTO_PRUNE_ROULETTE_FACTOR times the plain cut's choice
    unbiased = AutoRecognizer(lib, budget_ms=budget, roulette=True)
    assert unbiased.recognizer.roulette and "unbiased cut at" in unbiased.reason  # type: ignore[union-attr]
    assert unbiased.recognizer.threshold == fits[0] * auto.AUTO_PRUNE_ROULETTE_FACTOR
    ref = ExactRecognizer(lib)
    for s in sample_scenarios(lib, 3, seed=2):
        for e, z in zip(recognize(ref, s.observed), recognize(rec, s.observed), strict=True):
            assert z.info["auto"] == "pruned" and z.info["auto_bound"] == z.info["error_bound"]
            assert tv(e.probabilities, z.probabilities) <= z.info["auto_bound"] + 1e-9
    # none fits: the largest threshold, said so
    tiny = AutoRecognizer(lib, budget_ms=1e-9)
    assert tiny.choice == "pruned" and tiny.recognizer.threshold == th[-1] and "> budget" in tiny.reason
    monkeypatch.setenv("PARC_KERNELS", "numpy")  # without the compiled step: exact, as before
    assert AutoRecognizer(lib, budget_ms=1e-9).choice == "exact"


@pytest.mark.parametrize("name", ["teadomain", "kitchen-coco"])
def test_auto_stays_exact_on_shipped_libraries(name: str) -> None:
    rec = AutoRecognizer(load_library(name))
    assert rec.choice == "exact" and rec.estimates == {}  # below AUTO_EXACT_STATES: not even estimated


def test_the_bitset_lists_states_in_order() -> None:
    """The step collects the states it reaches from a bitset (de Bruijn's lowest-bit index), in state order."""
    from parc.recognition import pruned_numba as k

    rng = np.random.default_rng(0)
    for n in (1, 63, 64, 65, 1000, 5000):
        for density in (0.01, 0.5, 1.0):
            ids = np.flatnonzero(rng.random(n) < density).astype(np.int64)
            bits = np.zeros((n + 63) // 64, np.int64)
            k.set_bits(bits, ids)
            out = np.zeros(n, np.int64)
            m = k.extract(bits, out)
            assert m == len(ids) and np.array_equal(out[:m], ids) and not bits.any(), (n, density)


def test_without_the_compiled_step_it_refuses_naming_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert not pruned.available() and not pruned.installed() and "PARC_KERNELS" in pruned.why_not()
    with pytest.raises(ImportError, match="fast"):
        PrunedRecognizer(kitchen(NOISY))
