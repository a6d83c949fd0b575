"""The cyclic garbage collector paused while a recognizer builds its state tables.

Enumerating and compiling execution states allocates millions of small tuples (plan trees, steps, events) that
the caches keep and that never form a reference cycle. CPython's cyclic collector is triggered by allocations
and traverses every tracked object it holds, so it took ~40 % of the CPU time of ``count_states`` on a
57,000-state library (2.4 against 3.9 s, measured: docs/benchmarks.md, "Recognition at scale", round 3). Nothing
those blocks free depends on it (reference counting frees it), so they run with the collector off; it is turned
back on at once after (and a block nested in another leaves it as it found it). Results are unchanged.

:func:`release_free_memory` hands the C heap's free pages back to the system after the tables drop or regrow a
large array (glibc's ``malloc_trim``; a no-op elsewhere): numpy arrays below glibc's adaptive mmap threshold (up to
32 MB) live on the heap, whose freed pages the process otherwise keeps (issue 21, round 8: ~120 MB of the adapted
filter's 600 MB at 10^6 states were such pages).
"""

from __future__ import annotations

import ctypes
import gc
import mmap
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["gc_paused", "release_free_memory", "release_zero_pages"]

_trim: list[Any] = []  # [malloc_trim or None], looked up once
_madvise: list[Any] = []  # [madvise or None], looked up once
MADV_DONTNEED = 4  # (Linux: a private anonymous page read after it is zero-filled again)
#: the system's page size (4 KiB on x86-64, 16 or 64 KiB on some ARM systems): madvise works on whole pages of it
PAGE = mmap.PAGESIZE


@contextmanager
def gc_paused() -> Iterator[None]:
    """Run the block with :mod:`gc` disabled, if it was enabled (restored on exit, exceptions included)."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def release_free_memory() -> None:
    """Return the free pages of the C heap to the system (glibc's ``malloc_trim(0)``; nothing where it is missing).
    Changes no value: only which freed pages the process keeps mapped."""
    if not _trim:
        fn = None
        if sys.platform.startswith("linux"):
            try:
                fn = getattr(ctypes.CDLL(None), "malloc_trim", None)
            except OSError:  # (no symbol table of the process: nothing to call)
                fn = None
            if fn is not None:
                fn.argtypes, fn.restype = [ctypes.c_size_t], ctypes.c_int
        _trim.append(fn)
    if _trim[0] is not None:
        _trim[0](0)


def release_zero_pages(a: Any, first: int) -> None:
    """Hand back the whole pages of the 1-D or 2-D (by rows) array ``a`` from entry (row) ``first`` on, which hold
    zeros: a page read afterwards is a fresh zero-filled one (Linux ``madvise(MADV_DONTNEED)`` on private
    anonymous memory; nothing elsewhere). Changes no value: only which pages are resident, so that a capacity
    grown ahead (``numpy.ndarray.resize`` zero-fills what it adds) costs memory only once it is written (issue 21,
    round 9: a tenth to a third of the tables at 10^6 states). ``a`` must own its data."""
    if not _madvise:
        fn = None
        if sys.platform.startswith("linux"):
            try:
                fn = getattr(ctypes.CDLL(None), "madvise", None)
            except OSError:
                fn = None
            if fn is not None:
                fn.argtypes, fn.restype = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int], ctypes.c_int
        _madvise.append(fn)
    fn = _madvise[0]
    if fn is None or not len(a):
        return
    row = a.nbytes // len(a)
    lo = a.ctypes.data + first * row
    hi = a.ctypes.data + a.nbytes
    lo = -(-lo // PAGE) * PAGE  # (whole pages only: the ones before hold other entries, or another block)
    hi = hi // PAGE * PAGE
    if hi - lo >= 16 * PAGE:
        fn(lo, hi - lo, MADV_DONTNEED)
