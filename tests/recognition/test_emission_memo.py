"""The adapted filter's step through the emission rows memoised per (state, symbol) (issue 21, round 4):
the kernel and numpy paths build the same rows and steps bit for bit, a seeded filter gives the same
posteriors past the memo's bound and past the tables' bound, oversized closures walk the chains, and the
rows' step is the walked step to rounding where nothing is left out."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import NOISY, kitchen
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition.adapted import AdaptedFilter
from parc.recognition.emission_memo import EmissionRows
from parc.synth.scenarios import sample_scenarios

numba = pytest.importorskip("numba", reason="the compiled kernels need numba (pip install 'parc-robotics[fast]')")


def _generated() -> PlanLibrary:
    from parc.synth.generator import generate_library

    noise = NoiseModel(mislabeled=0.3, missing=0.1, extraneous=0.1)
    return generate_library(
        noise=noise, n_actions=6, n_goals=4, depth=3, and_branching=4, order_probability=0.5, seed=2
    )


def _run(f: AdaptedFilter, lib: PlanLibrary, n: int = 8) -> list[tuple[float, ...]]:
    out = []
    for s in sample_scenarios(lib, n, seed=4):
        f.reset()
        out += [f.observe(sym).probabilities for sym in s.observed]
    return out


@pytest.mark.parametrize("row_tol", [0.0, 1e-3])
def test_kernel_and_numpy_rows_are_the_same_bits(row_tol: float) -> None:
    """Every row built by ``build_rows`` equals the numpy path's, and so does a step from one state (the same
    sums in the same order), with and without entries left out; the filters agree to rounding (the rest of
    the step rounds a few totals differently, as before)."""
    lib = _generated()
    fast = AdaptedFilter(lib, seed=3, fast=True, n_particles=40, row_tol=row_tol)
    slow = AdaptedFilter(lib, seed=3, fast=False, n_particles=40, row_tol=row_tol)
    assert fast._fast and not slow._fast
    pf, ps = _run(fast, lib), _run(slow, lib)
    assert all(a == pytest.approx(b, abs=1e-12) for a, b in zip(pf, ps, strict=True))
    rf, rs = fast._rows, slow._rows
    assert rf is not None and rs is not None and rf.n_built > 50
    checked = 0
    cm = slow.model
    compiled = np.flatnonzero(cm.crank[: cm.n_states] >= 0)
    state_of_rank = np.empty(cm.n_compiled, dtype=np.int64)
    state_of_rank[cm.crank[compiled]] = compiled  # (the row tables are indexed by compile rank)
    for o, ptr in rs._ptr.items():
        for x in state_of_rank[np.flatnonzero(ptr[: cm.n_compiled] >= 0)[:40]].tolist():
            ids, w = np.array([x], dtype=np.int64), np.array([1.0])
            a, b = rf.step(ids, w, o), rs.step(ids, w, o)
            assert a is not None and b is not None
            assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
            checked += 1
    assert checked > 50


def test_rows_step_is_the_walked_step_where_nothing_is_left_out() -> None:
    """With every step exact (N above the library's states, whole rows), the rows' filter is the walking
    filter to rounding: the same posteriors and evidence."""
    lib = kitchen(NOISY)
    rows = AdaptedFilter(lib, seed=0, n_particles=5000, row_tol=0.0)
    walk = AdaptedFilter(lib, seed=0, n_particles=5000, rows=False)
    for s in sample_scenarios(lib, 6, seed=1):
        rows.reset()
        walk.reset()
        for sym in s.observed:
            a, b = rows.observe(sym), walk.observe(sym)
            assert a.probabilities == pytest.approx(b.probabilities, abs=1e-9)
            assert a.info["log_evidence"] == pytest.approx(b.info["log_evidence"], abs=1e-8)
            assert a.info["exact_step"] and a.info["n_sampled"] == 0


@pytest.mark.parametrize("fast", [True, False])
def test_same_posteriors_past_the_memo_bound_and_the_table_bound(fast: bool) -> None:
    """A memo dropped at nearly every step (``max_entries`` tiny) gives the same floats as an unbounded memo,
    and the same on a second pass after ``reset()``; with tables rebuilt between observations, two filters of
    the same seed give the same floats."""
    lib = _generated()
    base = AdaptedFilter(lib, seed=5, fast=fast, n_particles=30)
    small = AdaptedFilter(lib, seed=5, fast=fast, n_particles=30)
    assert small._rows is not None
    small._rows.max_entries = 50
    ref = _run(base, lib)
    assert _run(small, lib) == ref
    assert small._rows.n_dropped > 5
    assert _run(small, lib) == ref  # a second pass, after reset()
    # tables rebuilt between observations (the rows dropped with them): the same floats from the same seed
    # (as for the walked step, a second pass over rebuilt tables may sum in another order: not compared)
    tables = [AdaptedFilter(lib, seed=5, fast=fast, n_particles=30, max_cached_states=60) for _ in range(2)]
    runs = [_run(t, lib) for t in tables]
    assert tables[0]._rows is not None and tables[0]._rows.n_dropped > 5
    assert runs[0] == runs[1]


def test_a_closure_too_large_for_a_row_walks_the_chains() -> None:
    """``max_enumerated`` below a state's closure: no row for it; those steps walk the chains (with the
    Monte Carlo residual), and the posteriors stay those of the numpy path."""
    lib = _generated()
    fast = AdaptedFilter(lib, seed=3, fast=True, n_particles=40, max_enumerated=4)
    slow = AdaptedFilter(lib, seed=3, fast=False, n_particles=40, max_enumerated=4)
    walked = 0
    for s in sample_scenarios(lib, 6, seed=4):
        fast.reset()
        slow.reset()
        for sym in s.observed:
            a, b = fast.observe(sym), slow.observe(sym)
            walked += a.info["n_sampled"] > 0
            assert a.probabilities == pytest.approx(b.probabilities, abs=1e-12)
    assert walked > 0


@pytest.mark.parametrize("fast", [True, False])
def test_rows_stop_at_the_first_closure_over_the_limit(fast: bool) -> None:
    """(Issue 21, round 7.) Rows are built in order up to the first state whose closure is over the limit (the
    step walks: the rows after it are not built), a state found over it with one symbol blocks the rows of
    every symbol, and a row left out is built, the same, when a step needs it."""
    lib = _generated()
    LIM = 2  # noqa: N806  (closures of 1-6 states here: some over it, some not)
    f = AdaptedFilter(lib, seed=3, fast=fast, n_particles=40, max_enumerated=LIM)
    rows = f._rows
    assert rows is not None and rows.limit == LIM
    cm = f.model
    s = sample_scenarios(lib, 1, seed=4)[0]
    for sym in s.observed[:3]:
        f.observe(sym)
    o = cm.symbol_id(s.observed[3])
    assert o is not None
    ids = np.unique(f._ids)
    # find two states: one whose closure is over the limit, one after it (in id order) with a row
    sizes = []
    for x in ids.tolist():
        probe = EmissionRows(cm, rows.tol, LIM, fast=fast, prune=rows.prune)
        one = np.array([x], dtype=np.int64)
        probe.step(one, np.ones(1), o)
        sizes.append(probe._len[o][cm.crank[x]])  # (by compile rank)
    big = [x for x, n in zip(ids.tolist(), sizes, strict=True) if n == -2]
    ok = [x for x, n in zip(ids.tolist(), sizes, strict=True) if n != -2]
    assert big and ok
    after = [x for x in ok if x > big[0]]
    assert after
    pair = np.array([big[0], after[0]], dtype=np.int64)
    memo = EmissionRows(cm, rows.tol, LIM, fast=fast, prune=rows.prune)
    assert memo.step(pair, np.array([0.5, 0.5]), o) is None  # walks
    rk = cm.crank[[big[0], after[0]]]
    assert memo._len[o][rk[0]] == -2 and memo._ptr[o][rk[1]] == -1  # the row after it: not built
    built = memo.n_built
    others = [b for b in range(cm.n_terminals) if b != o]
    assert memo.step(pair, np.array([0.5, 0.5]), others[0]) is None  # another symbol: known over the limit
    assert memo.n_built == built  # nothing built for it
    one = np.array([after[0]], dtype=np.int64)
    assert memo.step(one, np.ones(1), o) is not None  # built when a step needs it
    # the row built later is the row built on its own (a step does not depend on which rows were left out)
    alone = EmissionRows(cm, rows.tol, LIM, fast=fast, prune=rows.prune)
    a, b = memo.step(one, np.ones(1), o), alone.step(one, np.ones(1), o)
    assert a is not None and b is not None and np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_memo_validates_its_bound() -> None:
    lib = kitchen(NOISY)
    with pytest.raises(ValueError, match="row_tol"):
        AdaptedFilter(lib, row_tol=1.5)
    f = AdaptedFilter(lib, seed=0)
    assert isinstance(f._rows, EmissionRows) and f._rows.prune > 0
    assert AdaptedFilter(lib, rows=False)._rows is None


# -- thinned steps (issue 21, round 5) --------------------------------------------------------------------------
def _population(lib: PlanLibrary, fast: bool) -> tuple[AdaptedFilter, int]:
    """A filter (40 particles) a few observations into a scenario, and the next observed symbol's id."""
    f = AdaptedFilter(lib, seed=3, fast=fast, n_particles=40)
    s = sample_scenarios(lib, 1, seed=4)[0]
    for sym in s.observed[:3]:
        f.observe(sym)
    o = f.model.symbol_id(s.observed[3])
    assert o is not None
    return f, o


def test_thinned_step_kernel_and_numpy_agree_and_keep_the_goals_exact() -> None:
    """The kernel and numpy paths thin the same entries (the same states, weights to rounding); P(goal) and
    P(finished) are those of the whole step; every goal's thinned weights sum to its mass; the entries at
    or above the threshold keep their weight (up to their goal's scale)."""
    lib = _generated()
    fa, o = _population(lib, True)
    sl, o2 = _population(lib, False)
    assert o == o2 and np.array_equal(fa._ids, sl._ids)
    assert fa._rows is not None and sl._rows is not None
    n = 5  # few particles: the step has more distinct successors than that
    a = fa._rows.step_thinned(fa._ids, fa._w, o, n, 1.0 / (8 * n), np.random.default_rng(1))
    b = sl._rows.step_thinned(sl._ids, sl._w, o, n, 1.0 / (8 * n), np.random.default_rng(1))
    assert isinstance(a, tuple) and isinstance(b, tuple)
    assert a[0] == pytest.approx(b[0], rel=1e-12) and np.allclose(a[1], b[1], rtol=1e-12, atol=0)
    assert np.array_equal(a[3], b[3]) and np.allclose(a[4], b[4], rtol=1e-12, atol=0)
    whole = fa._rows.step(fa._ids, fa._w, o)
    assert whole is not None and len(whole[0]) > len(a[3])
    cm = fa.model
    total = float(whole[1].sum())
    g_whole = np.bincount(cm.goal[whole[0]], weights=whole[1], minlength=cm.n_goals) / total
    assert a[0] == pytest.approx(total, rel=1e-12) and np.allclose(a[1], g_whole, rtol=1e-10, atol=1e-15)
    assert a[2] == pytest.approx(float(whole[1][cm.finished[whole[0]]].sum()) / total, rel=1e-10, abs=1e-15)
    g_thin = np.bincount(cm.goal[a[3]], weights=a[4], minlength=cm.n_goals)
    assert np.allclose(g_thin, a[1], rtol=1e-10, atol=1e-15)
    assert fa._rows.step_thinned(fa._ids, fa._w, o, 10_000, 1e-6, np.random.default_rng(1)) is False


def test_thinned_step_is_unbiased() -> None:
    """Averaged over seeds, the thinned weights are the whole step's (each light entry kept with probability
    weight / threshold at the threshold's weight; the goals' scales, a ratio, move them little where the
    threshold is small against the goals' masses, as in use: ``1 / (8 N)``)."""
    lib = _generated()
    f, o = _population(lib, True)
    assert f._rows is not None
    whole = f._rows.step(f._ids, f._w, o)
    assert whole is not None
    ref = whole[1] / whole[1].sum()
    n, rng, mean = 5, np.random.default_rng(7), np.zeros(len(ref))
    reps = 3000
    for _ in range(reps):
        out = f._rows.step_thinned(f._ids, f._w, o, n, 1.0 / (8 * 40), rng)
        assert isinstance(out, tuple)
        mean[np.searchsorted(whole[0], out[3])] += out[4]
    mean /= reps
    thin = f._rows.step_thinned(f._ids, f._w, o, n, 1.0 / (8 * 40), rng)
    assert isinstance(thin, tuple) and len(thin[3]) < 0.8 * len(whole[0])  # some entries were thinned away
    assert 0.5 * np.abs(mean - ref).sum() < 0.004  # (0.0009 measured)
    assert np.abs(mean - ref).max() < 0.001


@pytest.mark.parametrize("fast", [True, False])
def test_filter_thinned_after_wide_steps(fast: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """With every step wide (``WIDE_STEP`` lowered), the steps after one go through the thinned rows: the
    kernel and numpy filters agree, the same seed gives the same floats on a second pass, past the memo's
    bound and with tables rebuilt between observations; ``thin=0`` walks the chains instead."""
    import parc.recognition.adapted as adapted

    monkeypatch.setattr(adapted, "WIDE_STEP", 1)
    lib = _generated()
    f = AdaptedFilter(lib, seed=5, fast=fast, n_particles=30)
    ref = _run(f, lib)
    assert _run(f, lib) == ref
    other = AdaptedFilter(lib, seed=5, fast=not fast, n_particles=30)
    assert all(a == pytest.approx(b, abs=1e-12) for a, b in zip(_run(other, lib), ref, strict=True))
    small = AdaptedFilter(lib, seed=5, fast=fast, n_particles=30)
    assert small._rows is not None
    small._rows.max_entries = 50
    assert _run(small, lib) == ref and small._rows.n_dropped > 5
    tables = [AdaptedFilter(lib, seed=5, fast=fast, n_particles=30, max_cached_states=60) for _ in range(2)]
    assert _run(tables[0], lib) == _run(tables[1], lib)
    walk = AdaptedFilter(lib, seed=5, fast=fast, n_particles=30, thin=0)
    assert _run(walk, lib) != ref  # (the walk with its residual: other draws)
    with pytest.raises(ValueError, match="thin"):
        AdaptedFilter(lib, thin=0.5)


@pytest.mark.parametrize("fast", [True, False])
def test_byte_bounds_of_the_memo_and_the_tables(fast: bool) -> None:
    """(Issue 21, round 8.) ``max_memo_mb``: a memo dropped at nearly every step gives the floats of an unbounded
    one, also on a second pass; ``max_table_mb``: tables rebuilt between observations by their bytes give two
    filters of the same seed the same floats; the filters' tables are compact (int16 symbols and actions, int32
    next states) and their bytes are what the bound reads."""
    lib = _generated()
    ref = _run(AdaptedFilter(lib, seed=5, fast=fast, n_particles=30, max_memo_mb=None), lib)
    small = AdaptedFilter(lib, seed=5, fast=fast, n_particles=30, max_memo_mb=0.002)
    assert small._rows is not None and small._rows.max_bytes == int(0.002 * 2**20)
    assert _run(small, lib) == ref
    assert small._rows.n_dropped > 5
    assert _run(small, lib) == ref  # a second pass, after reset()
    cm = small.model
    assert cm.sym.dtype == np.int16 and cm.act.dtype == np.int16 and cm.nxt.dtype == np.int32
    assert small._rows._pool_i.dtype == np.int32
    assert cm.n_bytes == sum(v.nbytes for v in vars(cm).values() if isinstance(v, np.ndarray))
    tables = [AdaptedFilter(lib, seed=5, fast=fast, n_particles=30, max_table_mb=0.04) for _ in range(2)]
    runs = [_run(t, lib) for t in tables]
    assert tables[0].model.generation > 2 and runs[0] == runs[1]


@pytest.mark.parametrize("option", ["max_table_mb", "max_memo_mb"])
@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), "12", True])
def test_a_bad_byte_bound_is_refused_by_name(option: str, bad: object) -> None:
    with pytest.raises(ValueError, match=f"{option}: expected a positive size in MB"):
        AdaptedFilter(kitchen(NOISY), seed=0, **{option: bad})  # type: ignore[arg-type]


def test_the_draw_keys_and_owners_are_computed_when_asked() -> None:
    """The adapted filter's tables hold no draw keys (the bootstrap filter's draws read them) and no owner per
    event; asked for, they are the ones compiling gives (each segment's normalised cumulative law plus its rank)."""
    lib = _generated()
    f = AdaptedFilter(lib, seed=1, n_particles=30)
    _run(f, lib, 3)
    cm = f.model
    assert not cm._keys_on and len(cm._key) == 0
    key, own = cm.key, cm.owner
    assert cm._keys_on and len(own) == cm.n_entries
    for sid in np.flatnonzero(cm.length[: cm.n_states] > 0)[:50].tolist():
        seg = np.arange(int(cm.start[sid]), int(cm.start[sid] + cm.length[sid]))
        c = np.cumsum(cm.prob[seg])
        c = c / c[-1]
        c[-1] = 1.0
        assert (own[seg] == sid).all() and np.array_equal(key[seg], cm.rank[sid] + c)
    n0 = cm.n_entries
    _run(f, lib, 6)  # compiled further: the keys kept from their first use on
    assert cm.n_entries > n0 and len(cm.key) >= cm.n_entries
