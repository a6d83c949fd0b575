"""The exact recognizer's compiled block step gives the numpy step's beliefs bit for bit (issue 22: 10^6
observations through ``parc recognize``), one by one or in blocks, alone or inside ``auto``."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from parc.corpus import load_library
from parc.recognition import exact_kernel
from parc.recognition.auto import AutoRecognizer
from parc.recognition.belief import GoalBelief
from parc.recognition.exact import ExactRecognizer
from parc.synth.scenarios import sample_scenarios

needs_kernel = pytest.mark.skipif(not exact_kernel.enabled(), reason=f"compiled exact step off: {exact_kernel.why_not()}")


def _stream(lib_name: str, n: int = 6, seed: int = 3) -> list[str]:
    lib = load_library(lib_name)
    out: list[str] = []
    for k, sc in enumerate(sample_scenarios(lib, n, seed=seed)):
        out += list(sc.observed)
        if k == 2:
            out.append("NotAnAction")  # an unknown symbol mid-stream: belief carried over, flagged
    return out


def _run(rec: ExactRecognizer | AutoRecognizer, stream: list[str], block: int) -> list[GoalBelief]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if block <= 1:
            return [rec.observe(s) for s in stream]
        out: list[GoalBelief] = []
        for i in range(0, len(stream), block):
            out += rec.observe_many(stream[i : i + block])
        return out


@needs_kernel
@pytest.mark.parametrize("explain_k", [0, 3])
@pytest.mark.parametrize(("lib_name", "seq"), [("teadomain", False), ("teadomain", True), ("kitchen-coco", False), ("kitchen-coco", True)])
def test_compiled_step_gives_the_numpy_steps_beliefs(
    lib_name: str, seq: bool, explain_k: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same beliefs, explanations included (the kernel's heaviest states, or numpy's pick on a tie at the
    edge of the ``explain_k`` kept: both kinds of step occur in these streams)."""
    lib = load_library(lib_name)
    stream = _stream(lib_name)
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    ref_rec = ExactRecognizer(lib, explain_k=explain_k, sequential_goals=seq)
    ref = _run(ref_rec, stream, 1)
    monkeypatch.setenv("PARC_KERNELS", "numba")
    for block in (1, 7, 1000):
        rec = ExactRecognizer(lib, explain_k=explain_k, sequential_goals=seq)
        tables = rec._kernel_tables()
        assert tables is not None
        tables.sparse = block == 7  # the prediction over the nonzeros alone (large, sparse libraries) gives the same
        got = _run(rec, stream, block)
        assert got == ref, f"block {block}"  # dataclass equality: every float equal, every flag, every info value
        assert rec.log_evidence == ref_rec.log_evidence
        assert np.array_equal(rec._b, ref_rec._b) and np.array_equal(rec._occ, ref_rec._occ)
    assert any("unknown_symbol" in b.flags for b in got) and any("finished" in b.flags for b in got)
    if explain_k:
        assert all(b.explanations for b in got)
        tables = rec._kernel_tables()
        assert tables is not None and tables.ek == explain_k


@needs_kernel
def test_a_large_library_loads_the_compiled_step_at_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """Past :data:`~parc.recognition.exact_kernel.LARGE_LIBRARY` states the compiled step runs from the first
    observation (its load is small beside the build); below it a short stream stays on numpy."""
    monkeypatch.delenv("PARC_KERNELS", raising=False)
    exact_kernel.wait_loaded()  # (a background load of an earlier test is over before the state is replaced)
    monkeypatch.setattr(exact_kernel, "_state", {})
    assert not exact_kernel.wanted(0, exact_kernel.LARGE_LIBRARY - 1) and "k" not in exact_kernel._state
    assert exact_kernel.wanted(0, exact_kernel.LARGE_LIBRARY)
    monkeypatch.setattr(exact_kernel, "LARGE_LIBRARY", 50)
    lib = load_library("teadomain")
    rec = ExactRecognizer(lib)  # 65 states
    stream = _stream("teadomain", n=3)
    got = _run(rec, stream, 1)
    assert rec._tables is not None
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert got == _run(ExactRecognizer(lib), stream, 1)


@needs_kernel
def test_auto_block_equals_auto_one_by_one_and_reset_starts_afresh(monkeypatch: pytest.MonkeyPatch) -> None:
    lib = load_library("teadomain")
    stream = _stream("teadomain", n=4)
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    one = _run(AutoRecognizer(lib, explain_k=0), stream, 1)
    monkeypatch.setenv("PARC_KERNELS", "numba")
    rec = AutoRecognizer(lib, explain_k=0)
    assert _run(rec, stream, 5) == one
    assert rec.belief == one[-1]
    rec.reset()
    assert _run(rec, stream[:9], 4) == one[:9]


def test_numpy_fallback_of_observe_many_is_the_same(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert not exact_kernel.enabled() and "PARC_KERNELS" in exact_kernel.why_not()
    lib = load_library("teadomain")
    stream = _stream("teadomain", n=3)
    one = _run(AutoRecognizer(lib), stream, 1)  # with explanations: always the numpy step
    assert _run(AutoRecognizer(lib), stream, 4) == one


@needs_kernel
def test_kernel_sums_are_numpys_on_this_machine() -> None:
    k = exact_kernel.kernel()
    assert exact_kernel._mismatch(k) == ""
    rng = np.random.default_rng(5)
    x = rng.random(100_003)
    assert k.sum_of(x) == float(np.add.reduce(x))
    d = rng.random((9, 301))
    assert np.array_equal(k.einsum_rows(d, x[:301]), np.einsum("ij,j->i", d, x[:301]))


@needs_kernel
def test_an_unexplained_observation_keeps_the_belief_like_the_numpy_step(monkeypatch: pytest.MonkeyPatch) -> None:
    # without noise, an observation no state can emit: belief kept, flagged 'unexplained' (log evidence kept)
    from parc.plan.library import PlanLibrary, Rule

    lib = PlanLibrary(("a", "b", "c"), ("X", "Y"), ("X", "Y"), (Rule("X", ("a", "b"), ((0, 1),)), Rule("Y", ("a", "c"), ((0, 1),))))
    stream = ["a", "a", "b", "c", "a"]
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    ref = _run(ExactRecognizer(lib, explain_k=0), stream, 1)
    monkeypatch.setenv("PARC_KERNELS", "numba")
    got = _run(ExactRecognizer(lib, explain_k=0), stream, 3)
    assert got == ref and "unexplained" in got[1].flags


def _cli(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str, str]:
    from parc.cli import main

    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _no_start(text: str) -> str:
    import re

    return re.sub(r'"started_ns":\d+', '"started_ns":0', text)


@pytest.mark.filterwarnings("ignore::parc.errors.RecognitionWarning")
@pytest.mark.parametrize("form", ["text", "scenarios"])
def test_recognize_output_is_the_same_with_and_without_the_compiled_step(
    form: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from parc.synth.scenarios import save_scenarios

    lib = load_library("teadomain")
    scs = sample_scenarios(lib, 40, seed=2)
    path = tmp_path / ("t.txt" if form == "text" else "t.jsonl")
    if form == "text":  # 600+ observations: several blocks of the CLI, an unknown symbol inside
        syms = [s for sc in scs for s in sc.observed]
        path.write_text("\n".join([*syms[:300], "NotAnAction", *syms[300:]]) + "\n", encoding="utf-8")
    else:
        save_scenarios(path, scs)
    outs = {}
    for mode in ("numpy", "numba"):
        monkeypatch.setenv("PARC_KERNELS", mode)
        for argv in (["--json"], []):
            rc, out, _ = _cli(capsys, ["recognize", *argv, "teadomain", str(path)])
            assert rc == 0
            outs[mode, tuple(argv)] = _no_start(out)
    assert outs["numpy", ("--json",)] == outs["numba", ("--json",)]
    assert outs["numpy", ()] == outs["numba", ()]
    assert outs["numpy", ("--json",)].count('"type":"belief"') >= 100


def test_bad_input_inside_a_block_still_answers_the_lines_before_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "t.txt"
    path.write_bytes(b"Hold(mug)\n" * 10 + b"\xff\xfe\n" + b"Hold(mug)\n")
    rc, out, err = _cli(capsys, ["recognize", "--json", "teadomain", str(path)])
    assert rc == 2 and f"{path}:11" in err
    assert out.count('"type":"belief"') == 10 and out.count('"type":"observation"') == 10


@needs_kernel
def test_a_long_stream_turns_to_the_compiled_step_midway_with_the_same_numbers(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("PARC_KERNELS", raising=False)
    exact_kernel.wait_loaded()  # (a background load of an earlier test is over before the state is replaced)
    monkeypatch.setattr(exact_kernel, "_state", {})  # as in a fresh process: not loaded yet
    monkeypatch.setattr(exact_kernel, "LONG_STREAM", 12)
    assert not exact_kernel.wanted(11) and "k" not in exact_kernel._state  # a short stream does not load numba
    lib = load_library("kitchen-coco")
    stream = _stream("kitchen-coco", n=8)
    assert len(stream) > 24
    rec = ExactRecognizer(lib, explain_k=0)
    got = _run(rec, stream[:13], 1)  # the 13th starts the load in the background (numpy meanwhile)
    assert "thread" in exact_kernel._state and exact_kernel.wait_loaded(30)
    got += _run(rec, stream[13:], 1)
    assert rec._tables is not None  # the compiled step ran once loaded
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    assert got == _run(ExactRecognizer(lib, explain_k=0), stream, 1)


@needs_kernel
def test_the_sparse_prediction_adds_in_einsums_order() -> None:
    k = exact_kernel.kernel()
    rng = np.random.default_rng(11)
    for n in (1, 7, 8, 9, 15, 16, 17, 64, 65, 130, 1001):
        for density in (0.05, 0.5, 1.0):
            d = rng.random((11, n)) * (rng.random((11, n)) < density)
            x = rng.random(n) * rng.choice(np.array([1e-300, 1e-9, 1.0, 1e9]), size=n)
            assert np.array_equal(k.sparse_rows(*exact_kernel._lanes(d), x), np.einsum("ij,j->i", d, x)), (n, density)
            vals, codes = np.unique(d, return_inverse=True)
            coded = k.coded_rows(codes.reshape(d.shape).astype(np.uint16), vals, x)
            assert np.array_equal(coded, np.einsum("ij,j->i", d, x)), (n, density)


@needs_kernel
def test_the_sparse_pairwise_sum_is_numpys_over_the_listed_leaves() -> None:
    """A vector zero outside some states sums, over those states or over their leaves' first indices, to the bits
    of numpy's sum of the whole vector (the closure's later layers: ``numpy_sums.sparse_pairwise_sum``)."""
    from parc.recognition.numpy_sums import sparse_pairwise_sum

    rng = np.random.default_rng(21)
    for n in (1, 7, 8, 100, 128, 129, 257, 1000, 4099, 20_001):
        starts = exact_kernel.leaf_starts(n)
        assert starts[0] == 0 and np.all(np.diff(starts) > 0) and np.all(np.diff(np.append(starts, n)) <= 128)
        for density in (0.0, 0.001, 0.05, 0.5, 1.0):
            idx = np.flatnonzero(rng.random(n) < density).astype(np.int64)
            x = np.zeros(n)
            x[idx] = rng.random(len(idx)) * rng.choice(np.array([1e-300, 1e-9, 1.0, 1e9]), size=len(idx))
            leaves = np.unique(starts[np.searchsorted(starts, idx, side="right") - 1]).astype(np.int64)
            want = float(np.add.reduce(x))
            assert sparse_pairwise_sum(x, n, idx, 0, len(idx)) == want, (n, density)
            assert sparse_pairwise_sum(x, n, leaves, 0, len(leaves)) == want, (n, density)


@needs_kernel
@pytest.mark.parametrize("seq", [False, True])
def test_the_layered_closure_gives_the_numpy_steps_beliefs_with_the_papers_noise(
    seq: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With the paper's noise (missing actions: chains of silent moves of up to 8 layers, each pushed from its
    own states alone) the compiled step's beliefs and closure are numpy's, bit for bit; with sequential goals the
    prediction matrix and the silent values are given as codes of their values (as on large libraries), without as
    floats."""
    from parc.corpus.named import EXP2_NOISE

    lib = load_library("kitchen-coco").with_noise(EXP2_NOISE)
    stream = [s for sc in sample_scenarios(lib, 4, seed=5) for s in sc.observed]
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    ref_rec = ExactRecognizer(lib, explain_k=3, sequential_goals=seq)
    ref = _run(ref_rec, stream, 1)
    monkeypatch.setenv("PARC_KERNELS", "numba")
    monkeypatch.setattr(exact_kernel, "CODED_PREDICTION", 0 if seq else 10**12)
    monkeypatch.setattr(exact_kernel, "PACKED", 0 if seq else 10**12)
    rec = ExactRecognizer(lib, explain_k=3, sequential_goals=seq)
    tables = rec._kernel_tables()
    assert tables is not None and (tables.dcode.shape[1:] == tables.dense.shape[1:]) == seq
    assert tables is not None and len(tables.lay_start) > (1 if seq else 3)  # layers listed (a goal hand-over repeats one)
    assert _run(rec, stream, 1) == ref
    assert np.array_equal(rec._b, ref_rec._b) and np.array_equal(rec._occ, ref_rec._occ)
    assert not tables.work[:3].any()  # the emission's and the closure's scratch rows left zero
    assert tables.packed == seq  # the emission and silent entries as packed words (as on large libraries), or as floats
    assert tables.n_dense % 4 == 0 and len(tables.utab) > 0  # the dense prediction rows four at a time


@needs_kernel
def test_past_the_layer_budget_the_last_layer_is_every_state(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the listed layers would hold too many states (a long cycle of silent moves), the list stops with a
    layer of every state: the step is then the flat one, with the same bits."""
    from parc.corpus.named import EXP2_NOISE

    lib = load_library("kitchen-coco").with_noise(EXP2_NOISE)
    stream = [s for sc in sample_scenarios(lib, 3, seed=2) for s in sc.observed]
    monkeypatch.setenv("PARC_KERNELS", "numpy")
    ref = _run(ExactRecognizer(lib, explain_k=0), stream, 1)
    monkeypatch.setenv("PARC_KERNELS", "numba")
    monkeypatch.setattr(exact_kernel, "LAYER_BUDGET", 0)
    rec = ExactRecognizer(lib, explain_k=0)
    tables = rec._kernel_tables()
    assert tables is not None and len(tables.lay_start) == 3 and tables.lay_start[2] - tables.lay_start[1] == tables.n
    assert _run(rec, stream, 5) == ref


@needs_kernel
def test_posterior_pass_gives_the_separate_passes_numbers() -> None:
    """The fused pass (``_posterior``: normalisation, support, goal sums, heaviest states with the tie count) gives
    the numbers of the separate passes it replaced (``_heaviest``'s states and count, ``numpy.bincount``'s goal
    sums), on vectors with many tied masses, zeros and goals in runs or scattered."""
    k = exact_kernel.kernel()
    rng = np.random.default_rng(7)
    for trial in range(300):
        n = int(rng.integers(1, 60))
        w = rng.choice(np.array([0.0, 0.5, 1.0, 2.0, 3.0]), size=n) if trial % 2 else rng.random(n) * (rng.random(n) < 0.8)
        z = float(w.sum()) or 1.0
        n_goals = int(rng.integers(1, 5))
        goal = np.sort(rng.integers(0, n_goals, n)) if trial % 3 else rng.integers(0, n_goals, n)
        goal = goal.astype(np.uint32)
        finished = (rng.random(n) < 0.3).astype(np.uint32)
        for ek in (0, 1, 2, 3, 5):
            b, occ = np.zeros(n), np.zeros(n)
            gacc, cw, fw = np.zeros(n_goals), np.zeros(n), np.zeros(n)
            ids, tw = np.zeros(max(ek, 1), np.int64), np.zeros(max(ek, 1))
            wk = w.copy()
            m, f, top_n = k._posterior(wk, z, True, b, occ, goal, finished, gacc, cw, fw, ek, ids, tw)
            want = w / z
            assert np.array_equal(b, want) and np.array_equal(occ, want)
            assert not wk.any()  # the emission's sums cleared as they are read (zero for the next observation)
            assert m == np.count_nonzero(want) and np.array_equal(cw[:m], want[want != 0])
            assert f == np.count_nonzero(want[finished > 0]) and np.array_equal(fw[:f], want[(want != 0) & (finished > 0)])
            assert np.array_equal(gacc, np.bincount(goal, weights=want, minlength=n_goals))
            if ek:
                ids2, tw2 = np.zeros(ek, np.int64), np.zeros(ek)
                assert top_n == k._heaviest(want, ek, ids2, tw2)
                assert np.array_equal(ids[:ek], ids2) and np.array_equal(tw[:ek], tw2)


def _unpack(words: np.ndarray, row0: int, cb: int, vb: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = words.astype(np.int64)
    cols, codes, inc = w & ((1 << cb) - 1), (w >> cb) & ((1 << vb) - 1), w >> (cb + vb)
    return row0 + np.cumsum(inc), cols, codes


def test_packed_words_hold_every_entry_and_fill_long_row_jumps() -> None:
    """:func:`exact_kernel.pack_words`: each entry's row, column and value code come back from its word; a row jump
    past the increment's bits goes through fillers of the zero code, in the column of the entry they lead to."""
    rng = np.random.default_rng(3)
    cb, vb, zero = 20, 9, 0  # (3 bits of increment: jumps of up to 7 rows)
    rows = np.sort(rng.choice(np.array([0, 1, 2, 9, 40, 1000]), size=300).cumsum() // 3)
    cols = rng.integers(0, 2**cb, size=len(rows))
    codes = rng.integers(1, 2**vb, size=len(rows))
    words, row0 = exact_kernel.pack_words(rows, cols, codes, cb, vb, zero)
    assert words.dtype == np.uint32 and row0 == rows[0]
    r, c, v = _unpack(words, row0, cb, vb)
    real = v != zero
    assert np.array_equal(r[real], rows) and np.array_equal(c[real], cols) and np.array_equal(v[real], codes)
    gaps = np.diff(rows)
    assert (~real).sum() == (np.maximum(gaps - 1, 0) // 7).sum() > 0
    assert np.all(np.diff(r) >= 0) and r[-1] == rows[-1]
    assert len(exact_kernel.pack_words(rows[:0], cols[:0], codes[:0], cb, vb, zero)[0]) == 0


@needs_kernel
def test_the_push_of_packed_words_adds_in_the_entries_order() -> None:
    """``exact_numba._push`` over packed words (fillers included) gives the bits of the float loop over the
    entries in their order (``numpy.add.at``: one addition per entry, in order)."""
    k = exact_kernel.kernel()
    rng = np.random.default_rng(8)
    n = 3000
    for density in (0.001, 0.05, 0.9):
        rows = np.sort(np.flatnonzero(rng.random(n) < density).repeat(rng.integers(1, 4, size=1)[0]))
        if not len(rows):
            continue
        cols = rng.integers(0, n, size=len(rows))
        table = np.unique(np.concatenate([[0.0], rng.random(40) * rng.choice(np.array([1e-9, 1.0, 1e3]), size=40)]))
        codes = rng.integers(1, len(table), size=len(rows))
        src = rng.random(n) * (rng.random(n) < 0.7)
        want = np.zeros(n)
        np.add.at(want, cols, table[codes] * src[rows])
        cb, vb = 12, 17  # (3 bits of increment: many fillers where the rows are sparse)
        words, row0 = exact_kernel.pack_words(rows, cols, codes, cb, vb, 0)
        got = np.zeros(n)
        k._push(words, 0, len(words), row0, src, got, table, np.uint64(cb), np.uint64(2**vb - 1), np.uint64(cb + vb))
        assert np.array_equal(got, want), density
