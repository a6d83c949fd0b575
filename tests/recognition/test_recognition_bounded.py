"""The lazy / bounded exact recognizer (issue 21): lazy == eager exact, the error bound never under-reports,
auto reports the method and bound it used, the spec options."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from approx_cases import IDS, LIBRARIES, PAPER, assert_bound_never_under_reports, assert_same_as_exact, state_tv

from conftest import NOISY, kitchen, tv
from parc.errors import ConfigError
from parc.plan.library import PlanLibrary
from parc.recognition import ExactRecognizer, recognize
from parc.recognition.auto import AutoRecognizer
from parc.recognition.bounded import BoundedRecognizer
from parc.recognition.compiled import CompiledModel
from parc.recognition.factory import create_recognizer
from parc.synth.generator import generate_library, generate_preset
from parc.synth.scenarios import sample_scenarios


@pytest.mark.parametrize(("name", "lib"), LIBRARIES, ids=IDS)
def test_lazy_exact_equals_eager_exact(name: str, lib: PlanLibrary) -> None:
    eager, lazy = ExactRecognizer(lib), BoundedRecognizer(lib)
    assert lazy.exact
    for s in sample_scenarios(lib, 6, seed=5):
        for e, z in zip(recognize(eager, s.observed), recognize(lazy, s.observed), strict=True):
            assert_same_as_exact(e, z)
            assert z.info["recognizer"] == "exact"
        assert state_tv(eager.state_distribution(), lazy.state_distribution()) < 1e-12


@pytest.mark.parametrize(("name", "lib"), LIBRARIES, ids=IDS)
@pytest.mark.parametrize(
    "options",
    [
        {"threshold": 1e-3},
        {"threshold": 1e-2},
        {"max_support": 5},
        {"threshold": 0.05},
        {"mass_cut": 0.02},
        {"threshold": 1e-2, "goal_mass": True},
        {"threshold": 0.05, "goal_mass": True},
        {"max_support": 5, "goal_mass": True},
    ],
)
def test_the_error_bound_never_under_reports(name: str, lib: PlanLibrary, options: dict[str, float]) -> None:
    """error_bound >= TV(bounded, exact) at every step; ``discarded_total`` never decreases along a stream."""
    bounded = BoundedRecognizer(lib, **options)  # type: ignore[arg-type]
    assert_bound_never_under_reports(lib, bounded, {"recognizer": "bounded"})


def test_emission_bound_dominates_every_state() -> None:
    for _, lib in LIBRARIES:
        rec = BoundedRecognizer(lib)
        cm = CompiledModel(rec.execution)
        cm.compile_all()
        m = rec._cm.emission_bound()  # the bounded recognizer's (its step tables')
        assert np.allclose(m, cm.emission_bound(), rtol=0, atol=1e-15)
        ids = np.arange(cm.n_states, dtype=np.int64)
        fs, _ = cm.folded(ids)  # P(next observed symbol | state), missing chains folded in
        assert (fs[:, 1:] <= m[None, :] + 1e-12).all()


def test_auto_reports_method_and_bound() -> None:
    lib = LIBRARIES[1][1]
    exact = AutoRecognizer(lib)
    b = exact.observe(lib.terminals[0])
    assert (b.info["auto"], b.info["auto_bound"]) == ("exact", 0.0)
    bounded = AutoRecognizer(lib, max_states=10, threshold=1e-3)
    assert bounded.choice == "bounded" and "threshold 0.001" in bounded.reason
    ref = ExactRecognizer(lib)
    for s in sample_scenarios(lib, 3, seed=2):
        for e, z in zip(recognize(ref, s.observed), recognize(bounded, s.observed), strict=True):
            assert z.info["auto"] == "bounded" and z.info["auto_bound"] == z.info["error_bound"]
            assert tv(e.probabilities, z.probabilities) <= z.info["auto_bound"] + 1e-9
    # threshold 0: the lazy exact recognizer behind auto, bound 0
    lazy = AutoRecognizer(lib, max_states=10, threshold=0.0)
    s = sample_scenarios(lib, 1, seed=4)[0]
    for e, z in zip(recognize(ref, s.observed), recognize(lazy, s.observed), strict=True):
        assert np.allclose(e.probabilities, z.probabilities, atol=1e-12) and z.info["auto_bound"] == 0.0


def test_budget_raises_the_threshold_and_is_reported() -> None:
    lib = LIBRARIES[1][1]
    rec = BoundedRecognizer(lib, budget_ms=1e-6)  # every step is over budget
    s = sample_scenarios(lib, 1, seed=3)[0]
    beliefs = recognize(rec, s.observed)
    th = [b.info["threshold"] for b in beliefs]
    assert th[0] == 0 and th[1] > 0 and all(b >= a for a, b in itertools.pairwise(th)) and not rec.exact


def test_specs_and_bad_options() -> None:
    lib = kitchen(NOISY)
    assert isinstance(create_recognizer(lib, "exact:lazy=true"), BoundedRecognizer)
    rec = create_recognizer(lib, "exact:threshold=1e-4")
    assert isinstance(rec, BoundedRecognizer) and rec.threshold == 1e-4
    rec = create_recognizer(lib, "exact:max_support=100")
    assert isinstance(rec, BoundedRecognizer) and rec.max_support == 100
    assert isinstance(create_recognizer(lib, "exact"), ExactRecognizer)  # eager, unchanged
    with pytest.raises(ConfigError, match="threshold"):
        create_recognizer(lib, "exact:threshold=2")
    with pytest.raises(ConfigError, match="max_support"):
        create_recognizer(lib, "exact:max_support=0")
    auto = create_recognizer(lib, "auto:max_states=10:threshold=1e-3:max_support=50")
    assert isinstance(auto, AutoRecognizer) and auto.choice == "bounded"


# -- same seed, same posteriors, whatever the compiled tables held (issue 21) ---------------------------------
@pytest.mark.parametrize("spec", ["pf:30:bootstrap", "pf:20", "pf:20:adapted:systematic"])
def test_seeded_filters_reproducible_past_the_cache_bound(spec: str) -> None:
    """A cache bound far below the states met (tables rebuilt dozens of times): two passes with reset(),
    and a recognizer with an unbounded cache run in the reverse order, give the same final posteriors."""
    lib = LIBRARIES[1][1]
    scen = sample_scenarios(lib, 10, seed=1)
    small = create_recognizer(lib, spec, seed=7, max_cached_states=40)
    big = create_recognizer(lib, spec, seed=7)
    a = [recognize(small, s.observed)[-1].probabilities for s in scen]
    b = [recognize(small, s.observed)[-1].probabilities for s in scen]
    c = [recognize(big, s.observed)[-1].probabilities for s in reversed(scen)][::-1]
    assert small.stats["generation"] > 5  # the bound was passed, many times
    assert np.allclose(a, b, rtol=0, atol=1e-12) and np.allclose(a, c, rtol=0, atol=1e-12)


def test_compaction_keeps_the_recently_used_tables() -> None:
    """Past max_cached_states the tables keep the recently used compiled states (an LRU), not nothing."""
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.8).with_noise(PAPER)  # 863 states
    rec = BoundedRecognizer(lib, threshold=1e-3, max_cached_states=400)
    ref = BoundedRecognizer(lib, threshold=1e-3)
    gens = []
    for s in sample_scenarios(lib, 8, seed=3):
        got, want = recognize(rec, s.observed)[-1], recognize(ref, s.observed)[-1]
        assert np.allclose(got.probabilities, want.probabilities, rtol=0, atol=1e-12)
        gens.append(rec._cm.stats["generation"])
    st = rec._cm.stats
    assert gens[-1] >= 1 and st["n_compiled"] > 0 and st["n_states"] <= 863


def test_threshold_fast_path_is_the_fixed_point() -> None:
    from parc.recognition.resampling import _threshold

    rng = np.random.default_rng(0)
    for t in range(400):
        m = int(rng.integers(2, 800))
        n = int(rng.integers(1, m))
        w = rng.pareto(rng.uniform(0.3, 3), m) + 1e-12
        if t % 3 == 0:
            w = np.round(w, 1) + 1e-3  # ties
        w /= w.sum()
        heavy, c = np.zeros(m, dtype=bool), 1.0 / n
        for _ in range(n):  # the definition: iterate c = light mass / (n - heavy count) to its fixed point
            h = w >= c
            if np.array_equal(h, heavy):
                break
            heavy, c = h, float(w[~h].sum()) / (n - int(h.sum()))
        assert _threshold(w, n) == c


def test_large_alphabets_take_the_searchsorted_path() -> None:
    """2 T + 1 > PRED_ROWS_MAX: no per-state rows or offsets; the binary-search emission and the gathered
    prediction give the same results."""
    lib = generate_library(
        n_actions=40, n_goals=3, depth=3, and_branching=3, order_probability=0.5, seed=0, noise=PAPER
    )
    eager, lazy = ExactRecognizer(lib), BoundedRecognizer(lib)
    assert CompiledModel(lazy.execution).sym_off is None  # the event tables take their searchsorted path
    for s in sample_scenarios(lib, 4, seed=1):
        for e, z in zip(recognize(eager, s.observed), recognize(lazy, s.observed), strict=True):
            assert np.allclose(e.probabilities, z.probabilities, rtol=0, atol=1e-12)
            assert np.allclose([p for _, p in e.next_symbols], [p for _, p in z.next_symbols], atol=1e-12)


@pytest.mark.parametrize(
    "options", [{"threshold": 1e-3}, {"threshold": 0.0}, {"max_support": 20}, {"threshold": 1e-3, "roulette": True}]
)
def test_bounded_bit_identical_past_the_cache_bound(options: dict[str, float]) -> None:
    """The bounded recognizer draws nothing (with ``roulette``: from its own generator, seeded again by reset(),
    walking the belief in its stream-defined order), so its beliefs must not depend on the tables' history at all:
    a 60-state cache rebuilt many times, two passes with reset(), and an unbounded cache run in the reverse
    order give *equal* floats (not close ones) at every observation."""
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.8).with_noise(PAPER)  # 863 states
    scen = sample_scenarios(lib, 6, seed=2)
    small = BoundedRecognizer(lib, max_cached_states=60, **options)  # type: ignore[arg-type]
    big = BoundedRecognizer(lib, **options)  # type: ignore[arg-type]

    def run(rec: BoundedRecognizer, order: list[int]) -> dict[int, list[tuple[float, ...]]]:
        out = {}
        for i in order:
            rec.reset()
            out[i] = [b.probabilities for b in recognize(rec, scen[i].observed)]
        return out

    fwd = list(range(len(scen)))
    a, b, c = run(small, fwd), run(small, fwd), run(big, fwd[::-1])
    assert small._cm.stats["generation"] > 5  # the bound was passed, many times
    assert big._cm.stats["generation"] == 0
    assert a == b == c


@pytest.mark.parametrize("sequential", [False, True])
def test_step_tables_emit_the_event_tables_floats(sequential: bool) -> None:
    """The bounded recognizer's compact step tables give, for every symbol and every reachable state, the
    emission and the silent moves of the event tables (CompiledModel) event for event: same targets, same
    floats, same order (so the same sums)."""
    from parc.plan.execution import ExecutionModel
    from parc.recognition.step_tables import StepTables

    for _, lib in LIBRARIES:
        em = ExecutionModel(lib, sequential_goals=sequential)
        cm, st = CompiledModel(em), StepTables(em)
        cm.compile_all()
        ids = np.arange(cm.n_states, dtype=np.int64)
        sid = np.array([st.intern(cm.states[k]) for k in ids.tolist()], dtype=np.int64)
        back = {int(s): int(k) for k, s in zip(ids.tolist(), sid.tolist(), strict=True)}
        assert all(st.state_of(s) == cm.states[k] for s, k in back.items())  # held states by key, too
        w = np.random.default_rng(0).random(len(ids))
        for o in range(cm.n_terminals):
            st_ = cm.start[ids]
            rk = cm.crank[ids]
            lo, hi = st_ + cm.sym_off[rk, o + 2], st_ + cm.sym_off[rk, o + 3]
            want_t, want_v = [], []
            for j, (a, b) in enumerate(zip(lo.tolist(), hi.tolist(), strict=True)):
                want_t += cm.nxt[a:b].tolist()
                want_v += (w[j] * cm.prob[a:b]).tolist()
            got_t, got_v = st.emit(sid, w, o)
            assert [back[int(x)] for x in got_t] == want_t and got_v.tolist() == want_v
        pos, idx = cm.gather(ids, silent=True)
        got_t, got_v = st.silent(sid, w)
        assert [back[int(x)] for x in got_t] == cm.nxt[idx].tolist()
        assert got_v.tolist() == (w[pos] * cm.prob[idx]).tolist()
        by_sym, by_act, end = st.predict(sid, w)
        e_sym, e_act, e_end = cm.predict(ids, w)
        assert np.allclose(by_sym, e_sym, rtol=1e-12) and np.allclose(by_act, e_act, rtol=1e-12)
        assert abs(end - e_end) <= 1e-12 * max(1.0, abs(e_end))


def test_held_index_compiled_and_dict_give_the_same_ids() -> None:
    """The held states' table (numba, grown past its first size) and its dict fallback: the same id for every
    key, new keys numbered in the order they are first met, duplicates within one call included."""
    from parc.recognition.state_index import HeldIndex
    from parc.recognition.step_tables import step_kernels

    k = step_kernels()
    if k is None:
        pytest.skip("numba not installed: only the dict path runs")
    rng = np.random.default_rng(7)
    fast, slow = HeldIndex(k), HeldIndex(None)
    n = 100
    for _ in range(6):
        keys = rng.integers(0, 40_000, size=3_000).astype(np.int64) * 37 + rng.integers(0, 37, size=3_000)
        (a, new_a), (b, new_b) = fast.ids(keys, n), slow.ids(keys, n)
        assert a.tolist() == b.tolist() and new_a.tolist() == new_b.tolist()
        assert sorted(set(a[new_a].tolist())) == list(range(n, n + len(new_a)))
        n += len(new_a)
    assert fast.n == slow.n == n - 100 and len(fast._tab_k) > 1024


def test_compiled_loops_give_the_numpy_floats(monkeypatch: pytest.MonkeyPatch) -> None:
    """The bounded recognizer's compiled loops (numba, where it imports) and its numpy path: equal floats at
    every observation (posteriors, discarded mass, error bound, predictions), past the cache bound too."""
    from parc.recognition.step_tables import step_kernels

    if step_kernels() is None:
        pytest.skip("numba is not installed (the `fast` extra): only the numpy path exists here")
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.8).with_noise(PAPER)
    scen = sample_scenarios(lib, 4, seed=5)

    def run() -> list[tuple[object, ...]]:
        out = []
        for opts in (
            {"threshold": 1e-4},
            {"mass_cut": 1e-3},
            {"threshold": 1e-4, "goal_mass": True},
            {"threshold": 1e-3, "roulette": True},  # the unbiased cut (round 12)
            {"threshold": 1e-3, "goal_mass": True, "roulette": True, "chain_floor": 0.1},
        ):
            rec = BoundedRecognizer(lib, max_cached_states=80, **opts)  # type: ignore[arg-type]
            for s in scen:
                rec.reset()
                for b in recognize(rec, s.observed):
                    out.append((b.probabilities, b.info["discarded_total"], b.info["error_bound"], b.next_symbols))
                    out.append((b.info.get("cut"), b.explanations))
        return out

    fast = run()
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert step_kernels() is None
    assert run() == fast


def test_mass_floor_keeps_the_heaviest_states_holding_1_minus_eps() -> None:
    """The relative cut's floor: the lightest masses under it hold at most eps, one bucket (an eighth of an octave)
    more would hold more; the compiled loop and the numpy path give the same floor."""
    from parc.recognition.mass_cut import mass_floor
    from parc.recognition.step_tables import step_kernels

    rng = np.random.default_rng(3)
    k = step_kernels()
    for n in (1, 7, 1000, 50_000):
        w = rng.random(n) ** 12
        w /= w.sum()
        for eps in (1e-6, 1e-3, 0.05, 0.5):
            f = mass_floor(w, eps)
            assert float(w[w < f].sum()) <= eps * (1 + 1e-12)
            assert f == 0.0 or float(w[w < f * 1.125].sum()) > eps * (1 - 1e-12) or f * 1.125 > w.max()
            if k is not None:
                assert mass_floor(w, eps, k) == f


def test_mass_cut_drops_at_most_eps_a_step() -> None:
    """``mass_cut``: each step drops at most that share of the successors' mass; the spec option reaches it."""
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.8).with_noise(PAPER)
    rec = create_recognizer(lib, "exact:mass_cut=0.01")
    assert isinstance(rec, BoundedRecognizer) and rec.mass_cut == 0.01 and not rec.exact
    for s in sample_scenarios(lib, 3, seed=2):
        rec.reset()
        for b in recognize(rec, s.observed):
            assert b.info["discarded_mass"] <= 0.01 + 1e-12 and b.info["cut"] >= 0
    with pytest.raises(ValueError, match="mass_cut"):
        BoundedRecognizer(lib, mass_cut=1.0)


def test_goal_mass_gives_each_goals_dropped_mass_back_to_it() -> None:
    """``goal_mass``: a cut leaves P(goal) where the same step without a cut puts it (a goal with a state kept), the
    dropped mass is still reported, and the bound accounts for the mass given back (never under 0, at most 1)."""
    lib = LIBRARIES[1][1]
    checked = 0
    for s in sample_scenarios(lib, 6, seed=3):
        for th in (0.02, 0.1):
            rec = BoundedRecognizer(lib, threshold=th, goal_mass=True)
            full = BoundedRecognizer(lib)
            full._cm = rec._cm  # (the same tables: the same state ids)
            for o in s.observed:
                # one step of the cut recognizer from its own occupancy, and the same step without a cut
                full._occ = (rec._occ[0].copy(), rec._occ[1].copy())
                e = full.observe(o)
                b = rec.observe(o)
                kept_goals = {int(rec._cm.goal[i]) for i in rec._ids.tolist()}
                if b.info["discarded_mass"] > 0 and len(kept_goals) == len(lib.goals):
                    assert np.allclose(b.probabilities, e.probabilities, rtol=0, atol=1e-12)
                    checked += 1
                assert 0.0 <= b.info["error_bound"] <= 1.0
    assert checked > 5
