"""The text of floats as ``json.dumps`` writes them (``float.__repr__``), for many numbers at once.

``repr`` of a double costs about 1–1.5 µs on this machine (David Gay's ``dtoa``: the same with ``'%.17g'``), and a
record of ``parc recognize --json`` has a dozen of them. :func:`reprs` writes a whole array in one compiled call
(:mod:`parc.recognition.float_repr_numba`: Ryu's shortest digits in ``repr``'s layout, ≈ 0.1 µs a number) where
numba is installed and its text is ``repr``'s on a check set of doubles of every kind (the first use checks it);
otherwise, or with ``PARC_KERNELS=numpy``, it is ``repr`` of each. The text is the same either way (tested on
millions of doubles: tests/test_event_lines.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from parc.recognition.kernels import switched_off

__all__ = ["compiled", "reprs"]

_state: dict[str, Any] = {}


def _check_set() -> Any:
    """Doubles of every kind: random bit patterns, posteriors, integers, decimal fractions, every binary exponent,
    powers of 2 and 10 and their neighbours, subnormals, the extremes."""
    rng = np.random.default_rng(20261224)
    bits = rng.integers(0, 2**63, size=4000, dtype=np.uint64) | (rng.integers(0, 2, size=4000, dtype=np.uint64) << np.uint64(63))
    e = np.arange(-1074, 1024)
    parts = [
        bits.view(np.float64),
        rng.random(2000) ** rng.integers(1, 60, 2000),
        np.arange(0.0, 2000.0),
        np.arange(1, 1000) / 1024.0,
        np.arange(1, 1000) / 100.0,
        np.ldexp(1.0 + rng.integers(0, 2**52, e.size) / 2.0**52, e),
        np.ldexp(1.0, e),
        10.0 ** np.arange(-323, 309),
        np.nextafter(10.0 ** np.arange(-300, 300), np.inf),
        np.nextafter(10.0 ** np.arange(-300, 300), -np.inf),
        np.array([0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 1e16, 1e-4, 1e-5, 0.1, 0.3]),
    ]
    x = np.concatenate(parts)
    return x[np.isfinite(x)]


def _load() -> Any:
    if "k" not in _state:
        k: Any = None
        try:
            from parc.recognition import float_repr_numba as k
        except ImportError:
            k = None
        if k is not None:
            try:
                x = _check_set()
                if _compiled_text(k, x) != list(map(float.__repr__, x.tolist())):
                    k = None
            except Exception:  # a numba that cannot compile it here: repr
                k = None
        _state["k"] = k
    return _state["k"]


def _compiled_text(k: Any, x: Any) -> list[str]:
    buf = np.empty(26 * len(x) + 1, dtype=np.uint8)
    end = k.format_block(x, buf)
    return buf[: end - 1].tobytes().decode("ascii").split("\0") if end else []


def compiled() -> bool:
    """Whether :func:`reprs` runs compiled (numba installed, its text checked, ``PARC_KERNELS`` not ``numpy``)."""
    if switched_off():
        return False
    return _load() is not None


def reprs(x: Any) -> list[str]:
    """``[repr(v) for v in x]`` for a 1-D array of *finite* float64 numbers (the caller checks)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if len(x) and compiled():
        return _compiled_text(_state["k"], x)
    return list(map(float.__repr__, x.tolist()))
