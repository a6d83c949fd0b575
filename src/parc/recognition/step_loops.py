"""The bounded recognizer's compiled loops, loaded once and checked (:func:`step_kernels`), or None.

:mod:`parc.recognition.step_kernels` imports numba; :class:`~parc.recognition.step_tables.StepTables` and the
warm-up (:mod:`parc.recognition.warmup`) ask for it here, which says None without numba, with ``PARC_KERNELS=numpy``
or where the loops fail to compile (then with a warning: the numpy path, the same floats, runs).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from parc.errors import RecognitionWarning
from parc.recognition.kernels import switched_off

__all__ = ["step_kernels"]

_loaded: dict[str, Any] = {}


def step_kernels() -> Any:
    """The compiled loops (:mod:`parc.recognition.step_kernels`), or None: without numba, with
    ``PARC_KERNELS=numpy`` (the particle filters' switch, :mod:`parc.recognition.kernels`), or when they fail
    to compile here (with a :class:`~parc.errors.RecognitionWarning`; the numpy path, the same floats, runs)."""
    if switched_off():
        return None
    if "k" not in _loaded:
        k: Any = None
        try:
            from parc.recognition import step_kernels as mod

            got = mod.aggregate(
                np.array([2, 0, 2], dtype=np.int64),
                np.array([0.5, 0.25, 0.125]),
                np.zeros(3),
            )
            if got[0].tolist() != [2, 0] or got[1].tolist() != [0.625, 0.25]:
                raise RuntimeError(f"self-check: {got}")
            k = mod
        except ImportError:
            pass
        except Exception as exc:  # a numba that cannot compile them here: say so, keep the numpy path
            warnings.warn(
                f"the compiled loops of the bounded recognizer failed ({type(exc).__name__}: {exc}); using the "
                "numpy path (same results, slower; set PARC_KERNELS=numpy to silence this)",
                RecognitionWarning,
                stacklevel=2,
            )
        _loaded["k"] = k
    return _loaded["k"]
