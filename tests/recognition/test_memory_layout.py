"""Issue 21, round 9: the adapted filter's memory (the memo's pool reserved up to its bound and 12 bytes an entry,
its row tables by compile rank, a grown capacity's zeroed pages handed back) changes no float and no draw."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition import gc_pause
from parc.recognition.adapted import AdaptedFilter
from parc.recognition.emission_memo import ENTRY_BYTES, RESERVE_SLACK, EmissionRows
from parc.recognition.gc_pause import release_zero_pages
from parc.recognition.state_index import reserved, resized
from parc.synth.generator import generate_preset
from parc.synth.scenarios import sample_scenarios

LINUX = sys.platform.startswith("linux")


def _rss_mb() -> float:
    with Path("/proc/self/status").open() as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


def _generated() -> PlanLibrary:
    lib = generate_preset("paper-exp2", seed=0, order_probability=0.5)
    return lib.with_noise(NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05))


def _run(f: AdaptedFilter, lib: PlanLibrary, n: int = 6) -> list[tuple[float, ...]]:
    out = []
    for s in sample_scenarios(lib, n, seed=2):
        f.reset()
        for sym in s.observed:
            out.append(f.observe(sym).probabilities)
    return out


@pytest.mark.skipif(not LINUX, reason="resident memory read from /proc")
def test_reserved_room_is_zeros_resident_only_once_written() -> None:
    n = 16 * 2**20  # 128 MB of float64
    before = _rss_mb()
    a = reserved(n, np.float64)
    assert len(a) == n and a.dtype == np.float64 and not a.flags.owndata and a.flags.writeable
    assert _rss_mb() - before < 16  # reserved, not resident
    a[: 2**20] = 1.5  # 8 MB written
    grown = _rss_mb() - before
    assert 6 < grown < 40
    assert a[: 2**20].sum() == 1.5 * 2**20 and not a[2**20 :: 4096].any()
    b = resized(a, n + 10, in_place=True)  # past it: copied (the mapping is not numpy's own)
    assert b is not a and len(b) == n + 10 and b[0] == 1.5 and not b[n:].any()
    assert reserved(0, np.int32).dtype == np.int32


@pytest.mark.skipif(not LINUX, reason="resident memory read from /proc")
def test_a_grown_capacity_is_resident_only_once_written_and_keeps_every_value() -> None:
    a = np.arange(2**20, dtype=np.float64)  # 8 MB, numpy's own
    before = _rss_mb()
    a = resized(a, 2**24, in_place=True)  # to 128 MB: zero-filled by numpy, its pages handed back
    assert _rss_mb() - before < 40
    assert np.array_equal(a[: 2**20], np.arange(2**20, dtype=np.float64)) and not a[2**20 :].any()
    a[2**23] = 7.0  # written again: an ordinary page
    assert a[2**23] == 7.0 and a[2**23 - 1] == 0.0
    m = np.full((1000, 7), 3, dtype=np.int32)
    m = resized(m, 100_000, in_place=True)  # 2-D, by rows
    assert (m[:1000] == 3).all() and not m[1000:].any()
    lens = resized(np.full(10, 4, dtype=np.int64), 1_000_000, -1, in_place=True)  # fill -1: written, not handed back
    assert (lens[:10] == 4).all() and (lens[10:] == -1).all()
    release_zero_pages(np.zeros(0), 0)  # (nothing to hand back)


def test_handing_pages_back_changes_no_belief(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same posteriors bit for bit with the zeroed capacity handed back and without (the tables grow many
    times from 64 states here)."""
    lib = _generated()
    ref = _run(AdaptedFilter(lib, seed=4, n_particles=40), lib)
    monkeypatch.setattr(gc_pause, "_madvise", [None])
    assert _run(AdaptedFilter(lib, seed=4, n_particles=40), lib) == ref


@pytest.mark.parametrize("fast", [True, False])
def test_the_memo_pool_is_reserved_up_to_its_bound(fast: bool) -> None:
    """The pool is reserved once up to the entries its bound holds (12 bytes an entry: no running sums stored),
    its row tables are indexed by compile rank (as long as the compiled states, not the interned ones), and a
    memo that must grow past its reservation (``max_entries`` small) gives the same steps."""
    lib = _generated()
    f = AdaptedFilter(lib, seed=3, fast=fast, n_particles=40, max_memo_mb=8)
    _run(f, lib, 4)
    rows, cm = f._rows, f.model
    assert rows is not None and rows.n_entries > 0
    assert ENTRY_BYTES == 12 and not hasattr(rows, "_pool_c")
    assert len(rows._pool_i) == min(8 * 2**20 // ENTRY_BYTES, rows.max_entries) + RESERVE_SLACK
    assert not rows._pool_i.flags.owndata and not rows._pool_w.flags.owndata
    tables = sum(a.nbytes for d in (rows._ptr, rows._len) for a in d.values())
    assert rows.n_bytes == rows.n_entries * ENTRY_BYTES + tables
    for ptr in rows._ptr.values():
        assert len(ptr) <= max(64, int(1.5 * cm.n_compiled)) < len(cm.goal)
    # past the reservation: grown in place by 1.5x, the same rows and steps
    ids, w = f._ids, f._w
    small = EmissionRows(cm, rows.tol, rows.limit, fast=fast, prune=rows.prune, max_entries=50)
    whole = EmissionRows(cm, rows.tol, rows.limit, fast=fast, prune=rows.prune)
    for o in range(cm.n_terminals):
        a, b = small.step(ids, w, o), whole.step(ids, w, o)
        assert (a is None) == (b is None)
        if a is not None and b is not None:
            assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert small._pool_i.flags.owndata and len(small._pool_i) < len(whole._pool_i)


def test_thinned_rows_keep_the_entries_a_binary_search_keeps() -> None:
    """The kernel scans each row's running sums as it goes (none stored); the numpy path searches them with
    ``searchsorted``: on many populations and shares the same entries are kept (the same states), the weights
    equal to rounding."""
    lib = _generated()
    f = AdaptedFilter(lib, seed=1, n_particles=30)
    rows = f._rows
    assert rows is not None
    cm = f.model
    fast = EmissionRows(cm, rows.tol, rows.limit, fast=True, prune=rows.prune)
    slow = EmissionRows(cm, rows.tol, rows.limit, fast=False, prune=rows.prune)
    checked = 0
    for s in sample_scenarios(lib, 4, seed=7):
        f.reset()
        for sym in s.observed:
            o = cm.symbol_id(sym)
            assert o is not None
            for share in (1.0 / 240, 1.0 / 60, 0.02):
                a = fast.step_thinned(f._ids, f._w, o, 5, share, np.random.default_rng(checked))
                b = slow.step_thinned(f._ids, f._w, o, 5, share, np.random.default_rng(checked))
                assert (a is None) == (b is None) and isinstance(a, bool) == isinstance(b, bool)
                if isinstance(a, tuple) and isinstance(b, tuple):
                    assert np.array_equal(a[3], b[3])
                    assert np.allclose(a[4], b[4], rtol=1e-12, atol=0)
                    checked += 1
            f.observe(sym)
    assert checked > 20
