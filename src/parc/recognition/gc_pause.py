"""The cyclic garbage collector paused while a recognizer builds its state tables.

Enumerating and compiling execution states allocates millions of small tuples (plan trees, steps, events) that
the caches keep and that never form a reference cycle. CPython's cyclic collector is triggered by allocations
and traverses every tracked object it holds, so it took ~40 % of the CPU time of ``count_states`` on a
57,000-state library (2.4 against 3.9 s, measured: docs/benchmarks.md, "Recognition at scale", round 3). Nothing
those blocks free depends on it (reference counting frees it), so they run with the collector off; it is turned
back on at once after (and a block nested in another leaves it as it found it). Results are unchanged.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["gc_paused"]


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
