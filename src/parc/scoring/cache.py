"""The one recognizer cache of both harnesses: per process, recognizers that can serve many traces.

Building a recognizer compiles its library's tables; a worker that scores many traces of one setting keeps
it and resets it between traces instead. A deterministic recognizer is kept and reset; a random one is kept
only when the caller gives each trace its own ``seed`` and its ``reset`` takes one (it is then reset with
that seed, its random stream restarting as a new recognizer's would); otherwise it is built anew each time.
At most ``size`` recognizers are kept (the cache empties when full: a worker moves from setting to setting).

>>> from parc.corpus import load_library
>>> from parc.recognition.factory import create_recognizer
>>> lib = load_library("teadomain")
>>> cache = RecognizerCache()
>>> a = cache.get((lib, "exact"), lambda: create_recognizer(lib, "exact"), deterministic=True)
>>> a is cache.get((lib, "exact"), lambda: create_recognizer(lib, "exact"), deterministic=True)
True
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Hashable

from parc.recognition.base import GoalRecognizer

__all__ = ["CACHE", "RecognizerCache", "resettable_with_seed"]


def resettable_with_seed(recognizer: GoalRecognizer) -> bool:
    """Whether ``recognizer.reset`` accepts a ``seed`` keyword (so one instance can serve many trials)."""
    try:
        return "seed" in inspect.signature(recognizer.reset).parameters
    except (TypeError, ValueError):
        return False


class RecognizerCache:
    """Recognizers kept for reuse, by a key naming the library and the recognizer (see the module docstring)."""

    def __init__(self, size: int = 8) -> None:
        self.size = size
        self._kept: dict[Hashable, GoalRecognizer] = {}

    def get(
        self, key: Hashable, build: Callable[[], GoalRecognizer], *, deterministic: bool, seed: int | None = None
    ) -> GoalRecognizer:
        """A recognizer reset for a new trace: the one kept for ``key``, or ``build()`` (kept if it can be)."""
        rec = self._kept.get(key)
        if rec is not None:
            if deterministic:
                rec.reset()
            else:
                rec.reset(seed=seed)  # type: ignore[call-arg]
            return rec
        rec = build()
        if deterministic or (seed is not None and resettable_with_seed(rec)):
            if len(self._kept) >= self.size:
                self._kept.clear()
            self._kept[key] = rec
        rec.reset()
        return rec

    def clear(self) -> None:
        """Forget every recognizer kept."""
        self._kept.clear()

    def __len__(self) -> int:
        return len(self._kept)


CACHE = RecognizerCache()
"""The cache of this process (each worker process has its own)."""
