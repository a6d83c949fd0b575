"""Compile the optional numba kernels once, so that no later run pays for it: ``python -m
parc.recognition.warmup`` (``scripts/setup`` runs it after installing).

With the ``fast`` extra, the particle filter's kernels and the exact recognizer's block step are compiled on their
first use and cached on disk (numba's ``cache=True``, beside the modules); a cold cache costs the first run that
uses them about 10 s (exact) to 45 s (particle filter) of CPU on a small machine. This runs a few observations
of a small noisy library through them (the exact recognizer's compiled step, loaded as a long stream loads it; the
pruned exact step; the filter's thinned step; the bounded recognizer's compiled
loops, ~4 s cold), and says how long each took.

>>> from parc.recognition.warmup import warm_up
>>> sorted(warm_up(n_particles=50))  # doctest: +SKIP
['bounded', 'exact', 'pf', 'pruned']
"""

from __future__ import annotations

import sys
import time

import numpy as np

from parc.plan.io import loads_library
from parc.plan.library import PlanLibrary
from parc.recognition import exact_kernel, kernels, pruned
from parc.recognition.adapted import AdaptedFilter
from parc.recognition.bounded import BoundedRecognizer
from parc.recognition.exact import ExactRecognizer
from parc.recognition.factory import create_recognizer
from parc.recognition.step_tables import step_kernels

__all__ = ["main", "warm_up"]

#: a small library with every kind of noise, so that each compiled path runs (the kernels are compiled for the
#: argument types, not for a library: one library warms them for all)
_LIBRARY = """
terminals: [a, b, c, d]
goals: [X, Y]
rules:
  X: a, <b, c>
  Y: b, d
noise: {mislabeled: 0.05, missing: 0.05, extraneous: 0.05}
"""


def warm_up(*, n_particles: int = 100) -> dict[str, float]:
    """Run the compiled paths once; the CPU seconds each took, by name (empty without numba)."""
    took: dict[str, float] = {}
    t0 = time.process_time()
    if not kernels.enabled():  # loads (compiles on a cold cache) and self-checks the filter's kernels
        return took
    library = loads_library(_LIBRARY)
    symbols = list(library.terminals[:3])
    pf = create_recognizer(library, f"pf:{n_particles}", seed=0)
    for s in symbols:
        pf.observe(s)
    _warm_thinned(library, symbols, n_particles)
    bootstrap = create_recognizer(library, f"pf:{n_particles}:bootstrap", seed=0)  # its kernels (round 6)
    for s in symbols:
        bootstrap.observe(s)
    took["pf"] = time.process_time() - t0
    t0 = time.process_time()
    if exact_kernel.enabled():  # loads, self-checks and compiles the step for its argument types (exact_kernel._warm)
        ExactRecognizer(library).observe_many(symbols)  # (loaded in this process: compiled from the first observation)
        took["exact"] = time.process_time() - t0
    if pruned.available():  # the pruned exact step (auto's on 10^4-10^5-state libraries)
        t0 = time.process_time()
        pruned.PrunedRecognizer(library, threshold=1e-3).observe_many(symbols)
        took["pruned"] = time.process_time() - t0
    if step_kernels() is not None:  # the bounded recognizer's loops (what `auto` runs above its bound): ~4 s cold
        t0 = time.process_time()
        bounded = BoundedRecognizer(library, threshold=1e-3)
        for s in symbols:
            bounded.observe(s)
        took["bounded"] = time.process_time() - t0
    return took


def _warm_thinned(library: PlanLibrary, symbols: list[str], n_particles: int) -> None:
    """The adapted filter's thinned step through the rows (issue 21, round 5), which runs only after a wide step
    (many successors a particle: large libraries, never this one): called once directly, with one particle."""
    f = AdaptedFilter(library, seed=0, n_particles=n_particles)
    for s in symbols[:2]:
        f.observe(s)
    o = f.model.symbol_id(symbols[2])
    if f._rows is not None and o is not None:
        f._rows.step_thinned(f._ids, f._w, o, 1, 1.0 / 8, np.random.default_rng(0))
        if f._fast:  # and the thinned step's reduction of its successors (round 6)
            kernels.kernels().total_top(f._ids, f._w, 1)


def main() -> int:
    """``python -m parc.recognition.warmup``: warm the cache, print what it did."""
    took = warm_up()
    if not took:
        print("parc: numba is not installed (the 'fast' extra) or its kernels are off: nothing to compile")
        return 0
    done = ", ".join(f"{name} {s:.1f} s CPU" for name, s in took.items())
    print(f"parc: compiled kernels ready ({done}); later runs load them from numba's cache")
    return 0


if __name__ == "__main__":
    sys.exit(main())
