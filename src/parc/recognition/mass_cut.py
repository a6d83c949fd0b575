"""The floor of a relative cut: under which masses the lightest states hold at most a share ``ε`` of the mass.

The bounded recognizer (:mod:`parc.recognition.bounded`) with ``mass_cut=ε`` drops, after each step, the lightest
states that together hold at most ``ε`` of the (normalised) mass, instead of (or as well as) the states below an
absolute ``threshold``. Finding that set exactly needs a sort of the masses (10^5 of them a step); a histogram does
it in two passes: the masses are put in buckets of an eighth of an octave (edges ``(1/2 + j/16) · 2^e``, exact
floats), summed per bucket in array order, and the floor is the largest edge under which the buckets' running sum
stays at most ``ε`` — the smallest set to within one bucket (a ratio of at most 1.125 between its masses), a
function of the masses alone (so of the stream: the recognizer's beliefs stay reproducible). The compiled loop
(:func:`parc.recognition.step_kernels.mass_floor`) and the numpy path here give the same floor.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["FLOOR_EMIN", "FLOOR_SUB", "mass_floor"]

#: sub-buckets per octave (linear in the mantissa)
FLOOR_SUB = 8
#: the lightest octave told apart (every mass below ``2^FLOOR_EMIN`` is in bucket 0)
FLOOR_EMIN = -160


def mass_floor(w: npt.NDArray[np.float64], eps: float, kernels: Any = None) -> float:
    """The largest bucket edge ``f`` with ``Σ_{w < f} w ≤ eps`` over the normalised masses ``w`` (0 when the
    lightest bucket alone holds more than ``eps``); ``kernels``: :mod:`parc.recognition.step_kernels` or None."""
    if kernels is not None:
        return float(kernels.mass_floor(w, eps))
    sub, emin = FLOOR_SUB, FLOOR_EMIN
    # exponent and the mantissa's top 3 bits (IEEE 754), less those of 2^FLOOR_EMIN: w = m · 2^e, m in [1/2, 1),
    # bucket (e - FLOOR_EMIN) · FLOOR_SUB + ⌊(m - 1/2) · 16⌋
    b = np.maximum((np.ascontiguousarray(w).view(np.int64) >> 49) - (1022 + emin) * sub, 0)
    acc = np.bincount(b, weights=w, minlength=(1 - emin) * sub + sub)
    k = int(np.searchsorted(np.cumsum(acc), eps, side="right"))  # the first bucket whose running sum passes eps
    if k == 0:
        return 0.0
    return float(np.ldexp(0.5 + (k % sub) / (2 * sub), k // sub + emin))
