"""Compiled kernels of the adapted particle filter's step (numba, the optional ``fast`` extra).

The adapted filter (:mod:`parc.recognition.adapted`) spends its time in three loops over the population's
distinct states, each a few thousand states and a few tens of events per state: the closure under the
missing-action chains, the emission of the observed symbol, and the per-goal optimal resampling. In
numpy each is a chain of some twenty array operations (gathers, sorts, ``bincount``, ``unique``) whose
fixed costs dominate at these sizes; here each is one compiled loop over the flat event tables of
:class:`~parc.recognition.compiled.CompiledModel`, which calls them through its ``*_kernel`` methods (the
tables stay private to that module).

The kernels compute what the numpy path computes, in the same order: sums over equal states are taken in
the order of the events (as :func:`numpy.bincount` does), states come out sorted by id, the resampling
sorts by (goal, canonical key, id) and consumes the same uniforms. The only difference is in how a
few totals are rounded (a sequential sum here, numpy's pairwise sum there): posteriors agree to ~1e-15,
and a seeded run draws the same states except when a uniform falls within rounding of a boundary
(``tests/recognition/test_kernels.py`` checks both paths against each other).

``numba`` is imported lazily, the first time a filter asks (:func:`enabled`); without it, or with the
environment variable ``PARC_KERNELS=numpy``, the filter keeps its numpy path (same results, slower).
The kernels are compiled on first use and cached on disk by numba (``cache=True``).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["enabled", "kernels"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

ENV = "PARC_KERNELS"  # "numpy": never use the compiled kernels; "numba" (or unset): use them when numba imports

_state: dict[str, Any] = {}


def enabled() -> bool:
    """Whether the compiled kernels are in use: numba imports and ``PARC_KERNELS`` is not ``numpy``."""
    if os.environ.get(ENV, "").strip().lower() in ("numpy", "python", "off", "0"):
        return False
    return kernels() is not None


def kernels() -> Any:
    """The module namespace of the compiled kernels (a :class:`types.SimpleNamespace`), or None without numba."""
    if "k" not in _state:
        try:
            _state["k"] = _build()
        except ImportError:
            _state["k"] = None
    return _state["k"]


def _build() -> Any:  # pragma: no cover - exercised through the filters when numba is installed
    from parc.recognition import kernels_numba

    return kernels_numba
