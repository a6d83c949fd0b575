"""The exact recognizer's step compiled (numba, the optional ``fast`` extra): one call filters a block of
observations and returns the numbers of every posterior.

The numpy step of :class:`~parc.recognition.exact.ExactRecognizer` is some forty numpy calls per
observation on vectors of a few tens to thousands of states (the emission, the silent closure, the
belief's goal masses, the prediction, the top next actions), and their fixed costs, not the arithmetic,
are its time. :func:`parc.recognition.exact_numba.run_block` does the same operations in one compiled loop
over a block of observations, *in the same order*: the sums of equal states in the order of the
matrix entries (as :func:`numpy.bincount`), every reduction as ``numpy.add.reduce``'s pairwise sum, the
prediction as ``numpy.einsum("ij,j->i")``'s two-lane loop. So the beliefs are the numpy path's bit for
bit (``tests/recognition/test_exact_kernel.py`` compares them on the shipped libraries), and ``parc
recognize``'s output does not depend on which path ran.

:func:`kernel` checks the two sums that depend on numpy's build (the pairwise sum and einsum's loop) against
numpy on this machine, on vectors of many lengths, before it hands the kernel out; a numpy whose loops
differ (another SIMD baseline, a later version) gets the numpy path, which is then the one that gives
numpy's numbers. Without numba, or with ``PARC_KERNELS=numpy`` (the switch of
:mod:`parc.recognition.kernels`), the numpy path runs.

When (:func:`wanted`): a long-lived stream (:data:`EARLY_STREAM` observations over :data:`EARLY_SECONDS`, or
:data:`LONG_STREAM`) loads the step in a background thread (:func:`load_in_background`) and filters with numpy
until it is ready; a large library (:data:`LARGE_LIBRARY`) or ``PARC_KERNELS=numba`` loads it at once; a short
run never loads numba (docs/recognition.md, "The exact recognizer's compiled step").

Size: the step's loading policy and the tables it reads (layers, lanes, codes, their packing), one module because
:class:`ExactTables` mirrors :func:`~parc.recognition.exact_numba.run_block`'s packed layout (about 520 lines).
"""

from __future__ import annotations

import atexit
import os
import threading
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.recognition.compiled import SILENT
from parc.recognition.kernels import ENV, switched_off

__all__ = [
    "EARLY_SECONDS", "EARLY_STREAM", "LARGE_LIBRARY", "LONG_STREAM", "ExactTables", "KernelCall", "enabled", "kernel",
    "load_in_background",
    "loading", "ready", "wait_loaded", "wanted", "why_not",
]  # fmt: skip

#: Observations, and seconds since its first one, after which a recognizer's stream counts as long-lived: it starts
#: loading the compiled step in a background thread (:func:`load_in_background`) and keeps filtering with numpy
#: until the step is ready; the switch is invisible (the two paths give the same bits). Loading costs about 1.2 s
#: of CPU (numba's import ~0.35 s, its first use ~0.75 s, the self-check ~0.03 s), on the other core, so a short
#: run never pays it: ``parc recognize`` of a 20-observation trace (under the count), a file of thousands read
#: in a fraction of a second, ``parc demo`` (a minute, but some twenty observations).
EARLY_STREAM = 64
EARLY_SECONDS = 1.0
#: Observations after which the background load starts whatever the time (a stream this long is long-lived).
LONG_STREAM = 4096
#: Reachable states from which the compiled step is loaded at once, whatever the stream's length: building the
#: eager tables of such a library takes seconds (1–5 s at 27,064 states, 4–13 s at 75,095), so the load is small
#: beside it, and the step saves 1–2 ms per observation there (2.1 against 3.8 ms at 27,064 states).
LARGE_LIBRARY = 20_000

_UNSET = object()
_env_memo: list[Any] = [_UNSET, False]  # the switch's last stored value (os.environ._data's object), switched off?
try:
    _ENV_KEY: Any = os.environ.encodekey(ENV)  # type: ignore[attr-defined]
except AttributeError:  # (an os.environ without its encoder: ready() reads the switch every time)
    _ENV_KEY = ENV
_state: dict[str, Any] = {}  # "k": the module or None (loaded, or failed: "why"); "thread": the background loader
_lock = threading.Lock()  # held while the step loads (one load per process, whichever thread asks first)
_start = threading.Lock()  # held while the background loader is started
_stop = threading.Event()  # set at interpreter exit: a background load in progress stops at its next phase


def wanted(n_seen: int, n_states: int = 0, age_s: float = 0.0) -> bool:
    """Whether a recognizer that has filtered ``n_seen`` observations over ``n_states`` reachable states, the first
    ``age_s`` seconds ago, should use the compiled step now: always with ``PARC_KERNELS=numba`` (loaded now if need
    be), never with ``PARC_KERNELS=numpy``; otherwise once it is loaded in this process, loaded now on a large
    library (:data:`LARGE_LIBRARY`); on a long-lived stream (:data:`EARLY_STREAM` observations over
    :data:`EARLY_SECONDS`, or :data:`LONG_STREAM` observations) the load starts in the background
    (:func:`load_in_background`) and this says False until it is ready: numpy meanwhile, no stall."""
    if switched_off():
        return False
    if "k" in _state:
        return _state["k"] is not None
    if n_states >= LARGE_LIBRARY or os.environ.get(ENV, "").strip().lower() == "numba":
        return kernel() is not None
    if n_seen >= LONG_STREAM or (n_seen >= EARLY_STREAM and age_s >= EARLY_SECONDS):
        load_in_background()
    return False


def ready() -> bool:
    """Whether the compiled step is loaded in this process and not switched off (``PARC_KERNELS=numpy``): a
    recognizer whose tables are built uses them without asking :func:`wanted` again. (Asked at every observation:
    the switch is read again only when the variable's stored value is another object than last time.)"""
    if _state.get("k") is None:
        return False
    data = getattr(os.environ, "_data", None)  # (os.environ's own store: what switched_off reads, decoded)
    if data is None:
        return not switched_off()
    raw = data.get(_ENV_KEY)
    memo = _env_memo
    if raw is not memo[0] or memo[0] is _UNSET:
        memo[0], memo[1] = raw, bool(switched_off())
    return not memo[1]


def enabled() -> bool:
    """Whether the compiled exact step is in use: numba imports, its sums are numpy's here, and
    ``PARC_KERNELS`` is not ``numpy`` (loads it now, waiting for a background load in progress)."""
    if switched_off():
        return False
    return kernel() is not None


def why_not() -> str:
    """Why the compiled step is not in use ('' when it is)."""
    if off := switched_off():
        return off
    kernel()
    return str(_state.get("why", ""))


def kernel() -> Any:
    """The module of the compiled step (:mod:`parc.recognition.exact_numba`), or None: without numba, or when
    its sums do not reproduce numpy's on this machine (:func:`why_not` says which). Loaded once per process:
    a caller in another thread while it loads waits for it (:func:`load_in_background`)."""
    if "k" not in _state:
        with _lock:
            if "k" not in _state:
                _load(None)
    return _state.get("k")


def load_in_background() -> bool:
    """Start loading the compiled step in a daemon thread (once; a no-op where it is loaded, loading, or
    switched off by ``PARC_KERNELS=numpy``), so that a long-lived user (a live camera, a ROS node, a
    benchmark) gets it without a stall; recognizers turn to it at their next observation once it is ready.
    At interpreter exit a load in progress stops after its current phase (at most ~0.8 s) rather than run
    on while the interpreter is torn down. True where a loader was started by this call."""
    if "k" in _state or "thread" in _state or switched_off():
        return False
    with _start:
        if "k" in _state or "thread" in _state:
            return False
        th = threading.Thread(target=_background, name="parc-exact-kernel", daemon=True)
        _state["thread"] = th
        atexit.register(_at_exit)
        th.start()
    return True


def loading() -> bool:
    """Whether a background load (:func:`load_in_background`) is in progress."""
    th = _state.get("thread")
    return th is not None and th.is_alive()


def wait_loaded(timeout: float | None = None) -> bool:
    """Wait (at most ``timeout`` seconds) for a background load in progress; whether the compiled step is
    ready now (False without numba, or where none was loaded: a benchmark calls it between its warm-up pass
    and its timed one, so that the load's CPU does not fall into the timed observations)."""
    th = _state.get("thread")
    if th is not None:
        th.join(timeout)
    return _state.get("k") is not None


def _background() -> None:
    with _lock:
        if "k" not in _state:
            try:
                _load(_stop)
            except BaseException as exc:  # (never a traceback from a thread) the numpy path, saying why
                _state["why"] = f"the background load failed ({type(exc).__name__}: {exc})"
                _state["k"] = None


def _at_exit() -> None:
    """At interpreter exit: stop a background load at its next phase and wait for it (no thread left inside
    numba's compiler while the interpreter and LLVM are torn down)."""
    _stop.set()
    th = _state.get("thread")
    if th is not None and th is not threading.current_thread():
        th.join()


def _after_fork() -> None:
    """In a child forked while the step was loading: the locks are fresh, and the half-imported numba is never
    touched (the numpy path, saying why)."""
    global _lock, _start, _stop
    _lock, _start, _stop = threading.Lock(), threading.Lock(), threading.Event()
    if _state.pop("thread", None) is not None and "k" not in _state:
        _state["why"] = "the process was forked while the compiled step was loading"
        _state["k"] = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def _load(stop: threading.Event | None) -> None:
    """Import, self-check and warm the step (sets ``_state``); with ``stop`` set between phases, give up
    leaving it unloaded (interpreter exit)."""
    k: Any = None
    try:
        from parc.recognition import exact_numba as k
    except ImportError as exc:
        _state["why"] = f"numba is not installed ({exc}; the 'fast' extra)"
        _state["k"] = None
        return
    if stop is not None and stop.is_set():
        return
    try:
        bad = _mismatch(k)
        if not bad and not (stop is not None and stop.is_set()):
            _warm(k)
    except Exception as exc:  # a numba that cannot compile it here: the numpy path
        bad = f"{type(exc).__name__}: {exc}"
    if stop is not None and stop.is_set():
        return
    if bad:
        _state["why"] = f"the compiled sums differ from numpy's here ({bad})"
        k = None
    _state["k"] = k


def _warm(k: Any) -> None:
    """One call of ``run_block`` on an empty block with the argument types of :meth:`ExactTables.run`, so that
    its machine code is loaded (from numba's cache) here, not at a recognizer's first compiled step."""
    i8 = np.int64
    k.run_block(
        np.zeros(0, i8), np.zeros(1), np.zeros(1), np.zeros(1, np.uint32), np.zeros(1), np.zeros(1, i8), np.zeros(_OFFS, i8),
        np.zeros((1, 1)), _NO_CODES, 1e-10, 64, np.zeros((1, 1)), np.zeros((1, 1), i8), np.zeros((5, 1)),
    )  # fmt: skip


def _mismatch(k: Any) -> str:
    """'' when the kernel's pairwise sum and einsum rows equal numpy's on random vectors of many lengths."""
    rng = np.random.default_rng(20261224)
    for n in (*range(0, 140), 255, 256, 257, 1000, 4099, 8192, 8193, 20_001):
        x = rng.random(n) * rng.choice(np.array([1e-300, 1e-9, 1.0, 1e9]), size=n)
        if float(np.add.reduce(x)) != k.sum_of(x):
            return f"add.reduce of {n} numbers"
    for n in (*range(1, 70), 128, 129, 1000):
        for rows in (1, 5, 21):
            d = rng.random((rows, n)) * (rng.random((rows, n)) < 0.4)
            x = rng.random(n) * rng.choice(np.array([1e-300, 1e-9, 1.0, 1e9]), size=n)
            if not np.array_equal(np.einsum("ij,j->i", d, x), k.dense_rows(d, x)):
                return f"einsum of a {rows} x {n} matrix"
    return ""


IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

#: Entries of the prediction matrix from which it is given to the step as codes of its distinct values (uint16,
#: where they are at most 65,536): 8 MB of floats and more (11 x 234,384 entries at 234k states), which no longer
#: stay in the caches between observations. Measured (the prediction alone, CPU): 2.0 -> 1.5 ms at 234k states;
#: 0.17 -> 0.23 ms at 27k (in the caches the codes' second load costs more than the bytes it saves).
CODED_PREDICTION = 1_000_000
#: Entries of the emission and silent matrices and the layers' copies from which they are given to the step as
#: packed words (:func:`pack_words`: one uint32 an entry, its column, the code of its value and its row's increment,
#: where they fit): 7.3 M entries at 234k states (75 MB of indices and floats, 16 bytes an entry, of which an
#: observation streams some 37 MB from memory), 4 bytes an entry. Smaller libraries keep the floats (in the caches
#: the words save nothing).
PACKED = 1_000_000
#: How many states, over all layers, :func:`silent_layers` lists at most, in multiples of the library's states.
LAYER_BUDGET = 8
#: A row of the prediction matrix with fewer non-zero entries than this share of the states is summed over its
#: non-zero entries alone (:func:`~parc.recognition.exact_numba._row_dot_sparse`), the others four rows at a time
#: over every state.
SPARSE_ROW = 0.25


def pack_words(
    rows: IntArray, cols: IntArray, codes: IntArray, cb: int, vb: int, zero: int
) -> tuple[npt.NDArray[np.uint32], int]:
    """Entries (sorted by row) as uint32 words: the column in the low ``cb`` bits, the code of the value in the next
    ``vb``, the increment of the row over the entry before in the rest (0 for the first entry: its row is returned).
    A jump of the row past the largest increment goes through filler entries of value code ``zero`` (the value 0.0:
    a filler adds an exact 0 to a non-negative sum, which changes no bit), in the column of the entry they lead to."""
    if len(rows) == 0:
        return np.zeros(0, np.uint32), 0
    r = np.asarray(rows, np.int64)
    top = (1 << (32 - cb - vb)) - 1
    inc = np.diff(r, prepend=r[0])
    if inc.max() <= top:  # no filler: the words at once, in 32 bits
        u = np.uint32
        words = np.asarray(cols, u) | (np.asarray(codes, u) << u(cb)) | (inc.astype(u) << u(cb + vb))
        return np.ascontiguousarray(words, u), int(r[0])
    fill = np.maximum(inc - 1, 0) // top  # fillers before each entry
    rep = fill + 1
    pos = np.repeat(np.arange(len(r)), rep)
    k = np.arange(len(pos)) - np.repeat(np.cumsum(rep) - rep, rep)  # the copy's rank among its entry's
    real = k == fill[pos]
    inc_w = np.where(real, inc[pos] - fill[pos] * top, top).astype(np.uint64)
    code_w = np.where(real, np.asarray(codes, np.int64)[pos], zero).astype(np.uint64)
    col_w = np.asarray(cols, np.int64)[pos].astype(np.uint64)
    words = col_w | (code_w << np.uint64(cb)) | (inc_w << np.uint64(cb + vb))
    return np.ascontiguousarray(words, np.uint32), int(r[0])


def _lanes(dense: FloatArray) -> tuple[IntArray, IntArray, FloatArray]:
    """The nonzero entries of the prediction matrix, per row and per lane of einsum's loop (:func:`~parc.recognition.
    exact_numba._row_dot`), in the order it adds them: within each block of 8 columns, lane 0 takes columns 6, 4, 2,
    0 and lane 1 columns 7, 5, 3, 1; the tail past the last full block alternates, lane 0 first. Returns the
    offsets of (row, lane) segments (``2 * rows + 1``), the columns and the values."""
    rows, n = dense.shape
    r, c = np.nonzero(dense)
    n8 = n - n % 8
    main = c < n8
    block = np.where(main, c // 8, n8 // 8 + (c - n8) // 2)
    lane = np.where(main, (c % 8) % 2, (c - n8) % 2)
    within = np.where(main, 3 - (c % 8) // 2, 0)
    perm = np.lexsort((within, block, lane, r))
    seg = (2 * r + lane)[perm]
    pstart = np.zeros(2 * rows + 1, dtype=np.int64)
    pstart[1:] = np.cumsum(np.bincount(seg, minlength=2 * rows))
    return pstart, np.ascontiguousarray(c[perm], np.int64), np.ascontiguousarray(dense[r[perm], c[perm]], np.float64)


def silent_layers(srow: npt.NDArray[np.uint32], scol: npt.NDArray[np.uint32], n: int) -> tuple[IntArray, IntArray]:
    """The states each layer of the silent closure can reach, whatever the belief: ``L_1`` every target of a silent
    move, ``L_(j+1)`` every target of a move from ``L_j``; listed (sorted) until a layer is empty or repeats the
    one before (then every later layer is the last listed one). Returns the offsets of the layers and their states
    (:func:`~parc.recognition.exact_numba._closure` pushes and sums layer ``j`` over ``L_j`` alone). Layers
    stop being listed once they hold ``LAYER_BUDGET`` times the states in all (a cycle of silent moves over
    much of the library): the last one is then every state, which is always right."""
    rows, cols = srow.astype(np.int64), scol.astype(np.int64)
    layers: list[IntArray] = []
    if len(rows):
        cur = np.unique(cols)
        total = 0
        mask = np.zeros(n, dtype=np.bool_)
        while True:
            layers.append(cur)
            total += len(cur)
            if len(cur) == 0:
                break
            if total > LAYER_BUDGET * max(n, 1):
                layers.append(np.arange(n, dtype=np.int64))
                break
            mask[:] = False
            mask[cur] = True
            nxt = np.unique(cols[mask[rows]])
            if np.array_equal(nxt, cur):
                break
            cur = nxt
    return _concat(layers)


def layer_entries(
    srow: npt.NDArray[np.uint32], lay_start: IntArray, lay_idx: IntArray, n: int
) -> tuple[IntArray, IntArray]:
    """Per layer of :func:`silent_layers`, the silent matrix's entries whose row is one of its states, in the
    matrix's order: the offsets of the layers and the entries' positions in the matrix."""
    rows = srow.astype(np.int64)
    mask = np.zeros(n, dtype=np.bool_)
    out = []
    for q in range(len(lay_start) - 1):
        mask[:] = False
        mask[lay_idx[lay_start[q] : lay_start[q + 1]]] = True
        out.append(np.flatnonzero(mask[rows]))
    return _concat(out)


def leaf_starts(n: int) -> IntArray:
    """The first index of each leaf of numpy's pairwise sum over ``n`` entries (:func:`parc.recognition.numpy_sums.
    pairwise_sum`'s tree: leaves of at most 128, halves rounded down to multiples of 8), in order."""
    out: list[int] = []
    work = [(0, n)]
    while work:
        lo, m = work.pop()
        if m <= 128:
            out.append(lo)
            continue
        m2 = m // 2
        m2 -= m2 % 8
        work.append((lo + m2, m - m2))
        work.append((lo, m2))
    return np.asarray(out, dtype=np.int64)


def layer_leaves(lay_start: IntArray, lay_idx: IntArray, n: int) -> tuple[IntArray, IntArray]:
    """Per layer of :func:`silent_layers`, the first index of each leaf of the pairwise sum over ``n`` that holds
    one of its states (:func:`parc.recognition.numpy_sums.sparse_pairwise_sum` sums those leaves alone)."""
    starts = leaf_starts(n)
    out = []
    for q in range(len(lay_start) - 1):
        idx = lay_idx[lay_start[q] : lay_start[q + 1]]
        out.append(np.unique(starts[np.searchsorted(starts, idx, side="right") - 1]))
    return _concat(out)


def _concat(parts: list[IntArray]) -> tuple[IntArray, IntArray]:
    start = np.zeros(len(parts) + 1, dtype=np.int64)
    start[1:] = np.cumsum([len(x) for x in parts])
    idx = np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, dtype=np.int64)
    return start, np.ascontiguousarray(idx)


class ExactTables:
    """The flat tables :func:`~parc.recognition.exact_numba.run_block` reads, built once from the
    :class:`~parc.recognition.compiled.SparseModel` (its emission matrices by symbol, its silent moves and their
    layers, its dense prediction matrix) and the model's goal and finished flags per state, and the block's output
    arrays (grown to the longest block met). The kernel takes them packed in a few arrays (``utab``, ``vtab``,
    ``jtab``, their bounds and the scalars in ``offs``; the outputs in the rows of ``fout`` and ``iout``: the
    layout is :mod:`parc.recognition.exact_numba`'s); the attributes below are views of them. On a large library
    (:data:`PACKED`) the emission and silent entries go as packed words (:func:`pack_words`), else as uint32 rows
    and columns and float values; the prediction's dense rows go four at a time (as codes of their values where the
    matrix is large, :data:`CODED_PREDICTION`), its sparse rows (:data:`SPARSE_ROW`) over their non-zero entries."""

    def __init__(
        self, sp: Any, goal: IntArray, finished: npt.NDArray[np.bool_], n_goals: int, top_k: int, explain_k: int = 0
    ) -> None:
        t = sp.n_terminals
        if sp.n >= 2**32:
            msg = f"the compiled exact step indexes states with 32 bits: {sp.n} states"
            raise ValueError(msg)
        parts = [sp.groups[o] for o in range(t)]
        estart = np.zeros(t + 1, dtype=np.int64)
        estart[1:] = np.cumsum([len(r) for r, _, _ in parts])
        cat = (lambda i, dt: np.concatenate([p[i] for p in parts]).astype(dt)) if t else (lambda i, dt: np.zeros(0, dt))
        u32 = np.uint32
        srow, scol, sval = sp.groups[SILENT] if SILENT in sp.groups else (np.zeros(0), np.zeros(0), np.zeros(0))
        srow, scol = np.ascontiguousarray(srow, u32), np.ascontiguousarray(scol, u32)
        svals = np.ascontiguousarray(sval, np.float64)
        self.lay_start, lay_idx = silent_layers(srow, scol, sp.n)  # (the closure reads the layers' entries and leaves)
        lent_start, sel = layer_entries(srow, self.lay_start, lay_idx, sp.n)
        leaf_start, leaf_idx = layer_leaves(self.lay_start, lay_idx, sp.n)
        del lay_idx
        self.dense = np.ascontiguousarray(sp._dense)
        self.n, self.t, self.n_goals, self.k = sp.n, t, n_goals, max(int(top_k), 0)
        self.ek = max(int(explain_k), 0)
        words = self._packed(parts, srow, scol, svals, sel, lent_start)
        self.packed = words is not None
        if words is not None:  # (the words replace the rows, columns and values)
            wseg, wval, wstart, wrow0 = words
            erow = ecol = srow = scol = np.zeros(0, u32)
            evals = svals = np.zeros(0)
            sel = np.zeros(0, np.int64)
        else:
            erow, ecol, evals = cat(0, u32), cat(1, u32), cat(2, np.float64)
            wseg, wval, wstart, wrow0 = np.zeros(0, u32), np.zeros(0), np.zeros(1, np.int64), np.zeros(0, np.int64)
        cb, vb = self._bits if words is not None else (0, 0)
        # the prediction: its rows with few non-zero entries over those entries alone (listed per lane in einsum's
        # order, :func:`_lanes`), the others four at a time (padded with the zero row past the last one)
        rows = self.dense.shape[0]
        nnz = np.count_nonzero(self.dense, axis=1)
        sparse_row = nnz < SPARSE_ROW * self.dense.shape[1]
        dense_rows = np.flatnonzero(~sparse_row)
        pad = (-len(dense_rows)) % 4
        prow = np.concatenate([dense_rows, np.full(pad, rows), np.flatnonzero(sparse_row)]).astype(np.int64)
        self.n_dense = len(dense_rows) + pad
        # (the lanes of every row where the matrix is small: the ``sparse`` switch can then send every row there)
        self._all_lanes = self.dense.size < CODED_PREDICTION
        lanes_of = self.dense if self._all_lanes else np.where(sparse_row[:, None], self.dense, 0.0)
        pstart, pc, pv = _lanes(lanes_of)
        coded = self.dense.size >= CODED_PREDICTION
        dval, dcode = np.unique(self.dense, return_inverse=True) if coded else (np.zeros(0), None)
        coded = coded and len(dval) <= 2**16 and bool((dval == 0).any())
        self.dcode = _NO_CODES
        self.dense_k = _NO_DENSE
        if coded and dcode is not None:  # (with a row of the code of 0.0 past the last row)
            self.dcode = np.full((rows + 1, self.dense.shape[1]), int(np.searchsorted(dval, 0.0)), np.uint16)
            self.dcode[:rows] = dcode.reshape(self.dense.shape)
        else:  # the floats with a row of zeros past the last row
            dval = np.zeros(0)
            self.dense_k = np.zeros((rows + 1, self.dense.shape[1]))
            self.dense_k[:rows] = self.dense
        useg = [erow, ecol, srow, scol, srow[sel], scol[sel], np.ascontiguousarray(goal[: sp.n], u32),
                np.ascontiguousarray(finished[: sp.n], u32), wseg, pc, prow]  # fmt: skip
        vseg = [evals, svals, svals[sel], pv, dval, wval]
        jseg = [estart, self.lay_start, lent_start, leaf_start, leaf_idx, pstart, wstart, wrow0]
        self.utab, ub = _pack(useg, u32)
        self.vtab, vb_ = _pack(vseg, np.float64)
        self.jtab, jb = _pack(jseg, np.int64)
        self.offs = np.array(
            [*ub, *vb_, *jb, 0, t, self.k, self.ek, n_goals, int(coded), int(self.packed), cb, vb, self.n_dense],
            dtype=np.int64,
        )
        self.work = np.zeros((5, max(self.n, 1)))
        self._size = 0
        self._grow(64)

    def _packed(
        self, parts: list[Any], srow: Any, scol: Any, svals: FloatArray, sel: IntArray, lent_start: IntArray
    ) -> tuple[Any, FloatArray, IntArray, IntArray] | None:
        """The emission's entries by symbol (``parts``: rows, columns, values), the silent matrix's and each layer's
        (:func:`layer_entries`) as :func:`pack_words`' words, one array, with their values' table, the bounds of the
        segments and their first rows; None (the floats) under :data:`PACKED` entries, or where the columns and
        codes leave no bit for the increments. (Segment by segment: no copy of every entry at once.)"""
        n_entries = sum(len(p[0]) for p in parts) + len(svals) + len(sel)
        if n_entries < PACKED:
            return None
        wval = np.unique(np.concatenate([np.zeros(1), svals, *(np.unique(p[2]) for p in parts)]))
        if (wval < 0).any() or not np.isfinite(wval).all():
            return None
        cb = max(int(self.n - 1).bit_length(), 1)
        vb = max(int(len(wval) - 1).bit_length(), 1)
        if cb + vb > 29:  # (at least 3 bits for the increments)
            return None
        self._bits = (cb, vb)
        zero = int(np.searchsorted(wval, 0.0))
        scode = np.searchsorted(wval, svals)
        segs: list[tuple[Any, Any, Any]] = [(r, c, np.searchsorted(wval, v)) for r, c, v in parts]
        segs.append((srow, scol, scode))
        for q in range(len(lent_start) - 1):
            e = sel[lent_start[q] : lent_start[q + 1]]
            segs.append((srow[e], scol[e], scode[e]))
        out, row0 = [], []
        for k in range(len(segs)):
            r, c, v = segs[k]
            w, r0 = pack_words(r, c, v, cb, vb, zero)
            segs[k] = (None, None, None)  # (each segment's codes freed once packed)
            out.append(w)
            row0.append(r0)
        wstart = np.zeros(len(out) + 1, np.int64)
        wstart[1:] = np.cumsum([len(w) for w in out])
        if wstart[-1] > 1.25 * n_entries:  # (too many fillers)
            return None
        return np.concatenate(out), wval, wstart, np.asarray(row0, np.int64)

    @property
    def sparse(self) -> bool:
        """Whether the whole prediction runs over the matrix's nonzeros alone (the same bits either way; settable
        where the matrix is small)."""
        return bool(self.offs[_SPARSE])

    @sparse.setter
    def sparse(self, value: bool) -> None:
        if value and not self._all_lanes:
            msg = "the lanes of the dense rows of a large prediction matrix are not kept"
            raise ValueError(msg)
        self.offs[_SPARSE] = int(value)

    def _grow(self, size: int) -> None:
        k, ek, g = max(self.k, 1), max(self.ek, 1), self.n_goals
        # where a row of fout / iout holds the next actions, the next symbols and the explanations
        self.f_act, self.f_sym, self.f_top = 4 + g, 4 + g + k, 4 + g + 2 * k
        self.i_act, self.i_sym, self.i_top = 3, 3 + k, 3 + 2 * k
        self.fout = np.zeros((size, 4 + g + 2 * k + ek))
        self.iout = np.zeros((size, 3 + 2 * k + ek), dtype=np.int64)
        f, i = self.fout, self.iout
        self.z, self.fin, self.pend, self.tot = f[:, 0], f[:, 1], f[:, 2], f[:, 3]
        self.g = f[:, 4 : 4 + g]
        self.act_val, self.sym_val, self.top_w = (
            f[:, 4 + g : 4 + g + k],
            f[:, 4 + g + k : 4 + g + 2 * k],
            f[:, 4 + g + 2 * k :],
        )
        self.status, self.nsup, self.top_n = i[:, 0], i[:, 1], i[:, 2]
        self.act_idx, self.sym_idx, self.top_ids = i[:, 3 : 3 + k], i[:, 3 + k : 3 + 2 * k], i[:, 3 + 2 * k :]
        self._size = size

    def call_one(self, obs: IntArray, b: FloatArray, occ: FloatArray, tol: float, max_chain: int) -> KernelCall:
        """``run_block``'s arguments for a block of at most 64 observations ``obs`` (what :meth:`run` passes), kept
        by a caller that filters one observation a call (the live path then pays no attribute look-ups), with what it
        must check before reusing them (:meth:`KernelCall.fits`)."""
        if len(obs) > self._size:
            self._grow(max(len(obs), 2 * self._size))
        args = (
            obs, b, occ, self.utab, self.vtab, self.jtab, self.offs, self.dense_k, self.dcode, float(tol),
            int(max_chain), self.fout, self.iout, self.work,
        )  # fmt: skip
        return KernelCall(args, b, occ, float(tol), self.fout)

    def run(self, k_mod: Any, obs: IntArray, b: FloatArray, occ: FloatArray, tol: float, max_chain: int) -> int:
        """Filter ``obs`` from ``(b, occ)`` in place; the outputs are the first ``len(obs)`` rows."""
        k_mod.run_block(*self.call_one(obs, b, occ, tol, max_chain).args)
        return len(obs)


class KernelCall:
    """One observation's ``run_block`` arguments (:meth:`ExactTables.call_one`) and the objects they were built
    for: the belief, its closure, ``tol`` and the output rows (new ones when a longer block grew them)."""

    __slots__ = ("args", "b", "fout", "occ", "tol")

    def __init__(self, args: tuple[Any, ...], b: FloatArray, occ: FloatArray, tol: float, fout: FloatArray) -> None:
        self.args, self.b, self.occ, self.tol, self.fout = args, b, occ, tol, fout

    def fits(self, b: FloatArray, occ: FloatArray, tol: float, tables: ExactTables) -> bool:
        """Whether these arguments still hold for ``(b, occ, tol)`` on ``tables``."""
        return self.b is b and self.occ is occ and self.fout is tables.fout and self.tol == tol


#: Where ``offs`` holds the flag of the sparse prediction (after the bounds of 11 + 6 + 8 segments), and its length
#: (10 scalars).
_SPARSE = 12 + 7 + 9
_OFFS = _SPARSE + 10
_NO_CODES = np.zeros((1, 1), dtype=np.uint16)
_NO_DENSE = np.zeros((1, 1))


def _pack(parts: list[Any], dtype: Any) -> tuple[Any, list[int]]:
    """The arrays one after the other (one array of ``dtype``) and the bounds of each (``len(parts) + 1``)."""
    bounds = [0]
    for p in parts:
        bounds.append(bounds[-1] + len(p))
    out = np.concatenate([np.asarray(p, dtype=dtype) for p in parts]) if parts else np.zeros(0, dtype)
    return np.ascontiguousarray(out, dtype=dtype), bounds
