"""The bounded recognizer's compiled loops against their numpy twins, bit for bit (issue 21, round 9): the closure in
one compiled call (every layer, the cut, the mass by action, the goals' dropped mass, a layer meeting states not
compiled yet), the heaviest entries of a belief (make_belief's choice where it is unique), the goal give-back."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from approx_cases import PAPER

from parc.plan.execution import ExecutionModel
from parc.recognition.compiled import make_belief
from parc.recognition.step_tables import StepTables, step_kernels
from parc.synth.generator import generate_preset
from parc.synth.scenarios import sample_scenarios

pytestmark = pytest.mark.skipif(step_kernels() is None, reason="numba is not installed: only the numpy path exists")


def _occupancies(n_scenarios: int = 3) -> tuple[Any, list[tuple[Any, list[tuple[Any, float]]]]]:
    """A noisy library and, along a few streams, beliefs as (state, mass) lists (read off the exact lazy steps)."""
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.8).with_noise(PAPER)
    em = ExecutionModel(lib)
    st = StepTables(em, kernels=False)
    ids, p = st.initial()
    out: list[tuple[Any, list[tuple[Any, float]]]] = []
    for s in sample_scenarios(lib, n_scenarios, seed=4):
        occ_i, occ_w = st.aggregate(ids, p / p.sum())
        for sym in s.observed:
            o = st.symbol_id(sym)
            assert o is not None
            nxt, w, _, z = st.emit_split(occ_i, occ_w, o, 0.0)
            if not z > 0:
                break
            out.append((em, [(st.state_of(int(k)), float(v)) for k, v in zip(nxt.tolist(), w.tolist(), strict=True)]))
            occ_i, occ_w, _ = st.closure(nxt, w, 1e-10)
    return lib, out


def _on(st: StepTables, belief: list[tuple[Any, float]]) -> tuple[Any, Any]:
    ids = np.array([st.intern(x) for x, _ in belief], dtype=np.int64)
    return ids, np.array([v for _, v in belief], dtype=np.float64)


@pytest.mark.parametrize(("floor", "max_chain"), [(0.0, None), (1e-4, None), (1e-2, None), (1e-4, 1), (1e-4, 0)])
def test_closure_in_one_compiled_call_gives_the_numpy_floats(floor: float, max_chain: int | None) -> None:
    """StepTables.closure compiled (one call, its tables filled on the way: the layers meet states not compiled
    yet) and on numpy: the same states in the same order with the same masses, the same mass dropped, mass by
    action (summed over the layers as the recognizer sums them) and mass dropped per goal."""
    _, beliefs = _occupancies()
    em = beliefs[0][0]
    fast, slow = StepTables(em), StepTables(em, kernels=False)
    assert fast._k is not None and slow._k is None
    if max_chain is not None:
        fast.max_chain = slow.max_chain = max_chain
    layers = 0
    for _, belief in beliefs:
        got = []
        for st in (fast, slow):
            ids, w = _on(st, belief)
            mass: list[Any] = []
            gd = np.zeros(st.n_goals)
            oi, ow, v = st.closure(ids, w, 1e-10, floor, mass, gd)
            m = mass[0]
            for x in mass[1:]:
                m = m + x
            got.append(([st.state_of(int(k)) for k in oi.tolist()], ow.tobytes(), v, m.tobytes(), gd.tobytes()))
            layers += len(oi) > len(ids)
        assert got[0] == got[1]
    assert (layers > 0) == (floor < 1e-2 and max_chain != 0)  # (some closures added states, but with a high floor)


def test_heaviest_is_make_belief_choice_where_unique() -> None:
    """step_kernels.heaviest: the k heaviest entries by weight then id, as make_belief's argpartition and
    lexsort take them, where the k-th heaviest is heavier than the next; a tie there is left to make_belief."""
    k = step_kernels()
    rng = np.random.default_rng(11)
    unique = ties = 0
    for trial in range(300):
        n = int(rng.integers(5, 60))  # (more than k entries: heaviest's contract)
        w = rng.random(n) if trial % 2 else rng.integers(1, 6, size=n) / 8.0  # (many equal masses)
        ids = rng.permutation(10 * n)[:n].astype(np.int64)
        for kk in (1, 3, 4):
            top, ok = k.heaviest(ids, w, kk)
            want = np.argpartition(-w, kk - 1)[:kk]
            want = want[np.lexsort((ids[want], -w[want]))]
            srt = np.sort(w)[::-1]
            assert ok == (srt[kk - 1] > srt[kk])
            if ok:
                assert top.tolist() == want.tolist()
                unique += 1
            else:
                ties += 1
    assert unique > 100 and ties > 100


def test_belief_sums_give_make_belief_the_same_belief() -> None:
    """StepTables.belief_sums (compiled: total, P(goal), P(finished), the heaviest entries) and make_belief's own
    reductions: the same belief, explanations included."""
    _, beliefs = _occupancies(2)
    em = beliefs[0][0]
    st = StepTables(em)
    pred = (np.ones(st.n_terminals), np.ones(st.n_terminals), 0.5)
    kw: dict[str, Any] = {"n_observations": 1, "time_ns": None, "flags": frozenset(), "info": {}, "top_k": 3}
    tops = 0
    for _, belief in beliefs:
        ids, w = _on(st, belief)
        for k in (0, 1, 3):
            sums = st.belief_sums(ids, w, k)
            assert sums is not None
            tops += sums[3] is not None
            a = make_belief(st, ids, w, pred, sums=sums, explain_k=k, **kw)
            b = make_belief(st, ids, w, pred, explain_k=k, **kw)
            assert a == b
    assert tops > 0


@pytest.mark.parametrize("total", [False, True])
def test_goal_give_back_gives_the_numpy_floats(total: bool) -> None:
    """StepTables.give_back compiled (each goal read once) and on numpy: the same scaled masses and masses given back."""
    _, beliefs = _occupancies(2)
    em = beliefs[0][0]
    fast, slow = StepTables(em), StepTables(em, kernels=False)
    rng = np.random.default_rng(2)
    for _, belief in beliefs:
        gd = rng.random(fast.n_goals) * (rng.random(fast.n_goals) < 0.7)
        got = []
        for st in (fast, slow):
            ids, w = _on(st, belief)
            out, back = st.give_back(ids, w, gd, total)
            got.append((out.tobytes(), back.tobytes()))
        assert got[0] == got[1]


def test_emission_marks_states_used_beside_their_span_as_numpy_does() -> None:
    """The tick a state was last used lives in its span (StepTables.span[:, 2], ``last_used`` a view of it, kept a
    view as the tables grow): the compiled emission marks its sources there, the numpy path through the view —
    the same ticks state by state (what compact() keeps by), and the same emissions bit for bit."""
    _, beliefs = _occupancies(2)
    em = beliefs[0][0]
    fast, slow = StepTables(em), StepTables(em, kernels=False)
    grown = 0
    for n, (_, belief) in enumerate(beliefs):
        got = []
        for st in (fast, slow):
            size = len(st.span)
            st.tick()
            ids, w = _on(st, belief)
            o = n % st.n_terminals
            ki, kw, dw, z = st.emit_split(ids, w, o, 1e-3)
            grown += len(st.span) > size
            assert np.shares_memory(st.last_used, st.span) and st.span.dtype == np.int32
            assert (st.last_used[ids] == st._tick).all()
            ticks = {st.state_of(k): int(st.last_used[k]) for k in range(st.n_states)}
            got.append(([st.state_of(int(k)) for k in ki.tolist()], kw.tobytes(), dw.tobytes(), z, ticks))
        assert got[0] == got[1]
    assert grown > 0  # (the span grew on the way: the view followed it)


def test_the_int32_clock_moves_back_instead_of_overflowing() -> None:
    """Past TICK_LIMIT observations the tables' clock moves back by TICK_SHIFT, every state's tick with it (the recent
    order kept, older states tied at 0), and the recognizer's beliefs are those of a clock that never neared it."""
    from parc.recognition import step_tables as st_mod
    from parc.recognition.bounded import BoundedRecognizer

    lib = generate_preset("paper-exp2", seed=0, order_probability=0.8)
    scen = sample_scenarios(lib, 3, seed=1)
    runs = []
    for start in (0, st_mod.TICK_LIMIT - 5):
        rec = BoundedRecognizer(lib, threshold=1e-4, goal_mass=True)
        rec._cm._tick = start
        seen = []
        for s in scen:
            rec.reset()
            for sym in s.observed:
                b = rec.observe(sym)
                seen.append((b.probabilities, b.next_symbols))
                cm = rec._cm
                assert 0 <= cm._tick < st_mod.TICK_LIMIT
                assert int(cm.last_used[: cm.n_states].max()) <= cm._tick
        runs.append(seen)
    assert runs[0] == runs[1]
    tables = rec._cm
    assert tables._tick < st_mod.TICK_LIMIT - st_mod.TICK_SHIFT + 100  # (it moved back once)
    lu = tables.last_used[: tables.n_states]
    recent = lu > 0
    assert recent.any() and (lu[recent] > tables._tick - 100).all()
