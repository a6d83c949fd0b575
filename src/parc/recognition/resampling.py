"""Resampling schemes of the particle filters: pure functions in a name → function table.

Every scheme takes normalised weights ``w`` (sum 1, one per distinct state), a population size ``n`` and
a :class:`numpy.random.Generator`, and returns ``(indices into w, new weights)`` with the new weights
summing to 1. Each is unbiased: the expected new weight of entry ``i`` is ``w[i]``.

- ``systematic``: ``n`` equally weighted draws at the points ``(j + U) / n`` (one uniform ``U``);
- ``multinomial``: ``n`` independent draws (the textbook scheme, highest variance);
- ``optimal`` (Fearnhead & Clifford 2003): at most ``n`` *distinct* entries; those with ``w >= c``
  (``Σ min(1, w/c) = n``) are kept with their weight, the others resampled systematically, each at most
  once, with weight ``c``. The minimum-variance unbiased scheme that keeps at most ``n`` distinct
  entries; when ``len(w) <= n`` it returns every entry unchanged (the step is then exact).

The order of ``w`` matters for the systematic parts (entries that are adjacent share draws): the
filters sort the entries by goal first, so each goal gets ``floor`` or ``ceil`` of its expected share.

>>> import numpy as np
>>> idx, wt = RESAMPLINGS["optimal"](np.array([0.5, 0.3, 0.2]), 5, np.random.default_rng(0), None)
>>> idx.tolist(), wt.tolist()
([0, 1, 2], [0.5, 0.3, 0.2])
>>> resampler("stratified")
Traceback (most recent call last):
...
ValueError: resampling: expected one of 'systematic', 'multinomial', 'optimal', found 'stratified'
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from parc.registry import Registry

__all__ = ["RESAMPLINGS", "Resampler", "multinomial", "optimal", "resampler", "systematic"]

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]
Resampler = Callable[[FloatArray, int, np.random.Generator, IntArray | None], tuple[IntArray, FloatArray]]


def systematic(
    w: FloatArray, n: int, rng: np.random.Generator, strata: IntArray | None = None
) -> tuple[IntArray, FloatArray]:
    """``n`` draws at the evenly spaced points ``(j + U) / n``; weights ``1/n`` (``strata`` unused: sort
    the entries by stratum instead, so each stratum gets ``floor`` or ``ceil`` of its share)."""
    c = np.cumsum(w)
    c[-1] = 1.0
    picks = np.searchsorted(c, (np.arange(n) + rng.random()) / n, side="right")
    idx: IntArray = np.minimum(picks, len(w) - 1).astype(np.int64)
    return idx, np.full(n, 1.0 / n)


def multinomial(
    w: FloatArray, n: int, rng: np.random.Generator, strata: IntArray | None = None
) -> tuple[IntArray, FloatArray]:
    """``n`` independent draws; weights ``1/n`` (``strata`` unused)."""
    p = np.clip(w, 0.0, None)
    idx: IntArray = np.repeat(np.arange(len(w), dtype=np.int64), rng.multinomial(n, p / p.sum()))
    return idx, np.full(n, 1.0 / n)


def optimal(
    w: FloatArray, n: int, rng: np.random.Generator, strata: IntArray | None = None
) -> tuple[IntArray, FloatArray]:
    """Fearnhead-Clifford resampling down to at most ``n`` distinct entries (see the module docstring).

    With ``strata`` (one label per entry, e.g. the goal of each state) the scheme runs within each
    stratum, with ``n`` split over the strata by their mass (largest remainders, at least one slot per
    stratum with mass, slots a stratum cannot use given to the others): every stratum keeps its mass
    *exactly*, so resampling adds no error to ``P(stratum)`` and no stratum is ever lost; at most
    ``max(n, number of strata)`` entries are kept."""
    m = len(w)
    if m <= n:
        return np.arange(m, dtype=np.int64), w
    if strata is None:
        return _fc(w, n, rng)
    labels, inv = np.unique(strata, return_inverse=True)
    mass = np.bincount(inv, weights=w, minlength=len(labels))
    # each stratum gets the number of states the global scheme keeps there on average, Σ min(1, w/c)
    c = _threshold(w, n)
    expected = np.asarray(np.bincount(inv, weights=np.minimum(1.0, w / c), minlength=len(labels)), dtype=np.float64)
    slots = _allocate(expected, np.bincount(inv, minlength=len(labels)), n)
    idx_parts, w_parts = [], []
    for g in range(len(labels)):
        members = np.flatnonzero(inv == g)
        if slots[g] <= 0 or mass[g] <= 0:
            continue
        sub, sw = _fc(w[members] / mass[g], int(slots[g]), rng)
        idx_parts.append(members[sub])
        w_parts.append(sw * mass[g])
    idx = np.concatenate(idx_parts).astype(np.int64)
    out = np.concatenate(w_parts)
    return idx, out / out.sum()


def _allocate(mass: FloatArray, count: npt.NDArray[np.int64], n: int) -> npt.NDArray[np.int64]:
    """Slots per stratum: ~ proportional to mass (largest remainders), >= 1 where mass > 0, <= count."""
    live = mass > 0
    cap = np.where(live, count, 0).astype(np.int64)
    slots = live.astype(np.int64)
    left = max(n, int(live.sum())) - int(slots.sum())
    while left > 0:
        room = slots < cap
        if not room.any():
            break
        share = np.where(room, mass, 0.0)
        ideal = share / share.sum() * left
        add = np.minimum(np.floor(ideal).astype(np.int64), cap - slots)
        if add.sum() == 0:  # fewer slots left than strata with room: the largest remainders get one each
            g = int(np.argmax(np.where(room, ideal, -1.0)))
            add[g] = 1
        slots += add
        left -= int(add.sum())
    return slots


def _threshold(w: FloatArray, n: int) -> float:
    """The ``c`` of ``Σ min(1, w/c) = n`` (``len(w) > n``), by fixed point: ``c_{j+1}`` = (mass of the
    light entries) / (n - number of heavy ones), increasing from 1/n and exact once the heavy set stops
    growing (a few rounds in practice)."""
    # the fixed point read off the sorted weights at once (one sort instead of up to n passes): the
    # smallest number k >= k0 of heavy entries with ws[k] < c_k = tail_k / (n - k), k0 = #(w >= 1/n);
    # then c is recomputed from the heavy set exactly as the iteration does, and checked stable
    k0 = int(np.count_nonzero(w >= 1.0 / n))
    if k0 == 0:  # no heavy entry: the iteration stops at once
        return 1.0 / n
    if k0 < n:
        ws = np.sort(w)[::-1]
        tail = np.cumsum(ws[::-1])[::-1]  # tail[k] = Σ ws[k:]
        ks = np.arange(k0, min(n, len(ws)))
        ck = tail[ks] / (n - ks)
        ok = np.flatnonzero(ws[ks] < ck)
        if len(ok):
            heavy = w >= ck[ok[0]]
            k = int(heavy.sum())
            if k < n:
                c = float(w[~heavy].sum()) / (n - k)
                if np.array_equal(w >= c, heavy):
                    return c
    heavy = np.zeros(len(w), dtype=bool)  # the iteration itself (ties, rounding at the boundary)
    c = 1.0 / n
    for _ in range(n):
        h = w >= c
        if np.array_equal(h, heavy):
            break
        heavy = h
        k = int(heavy.sum())
        if k >= n:  # n entries of weight >= c (exact ties, e.g. n equal weights and zeros): keep them all
            return float(w[heavy].min())
        c = float(w[~heavy].sum()) / (n - k)
    return c


def _fc(w: FloatArray, n: int, rng: np.random.Generator) -> tuple[IntArray, FloatArray]:
    m = len(w)
    if m <= n:
        return np.arange(m, dtype=np.int64), w
    c = _threshold(w, n)
    heavy = w >= c
    k = int(heavy.sum())
    hv = np.flatnonzero(heavy)
    rest = np.flatnonzero(~heavy)
    u = rng.random()
    if k >= n or len(rest) == 0:  # exact ties: the n heavy entries are kept, nothing is drawn
        return hv.astype(np.int64), w[hv] / w[hv].sum()
    cs = np.cumsum(w[rest])
    pts = (np.arange(n - k) + u) * c
    picks = np.minimum(np.searchsorted(cs, pts, side="right"), len(rest) - 1)  # sorted
    picks = picks[np.append(True, picks[1:] != picks[:-1])]  # a light entry is hit at most once
    idx = np.concatenate((hv, rest[picks])).astype(np.int64)
    out = np.concatenate((w[hv], np.full(len(picks), c)))
    return idx, out / out.sum()


#: the resampling schemes by name (a :class:`parc.registry.Registry`: one way from a name to a plug-in)
RESAMPLINGS: Registry[tuple[IntArray, FloatArray]] = Registry("resampling", error=ValueError)
for _name, _fn in (("systematic", systematic), ("multinomial", multinomial), ("optimal", optimal)):
    RESAMPLINGS.register(_name, _fn)


def resampler(name: str) -> Resampler:
    """The scheme called ``name``; :class:`ValueError` listing the valid names otherwise."""
    if name not in RESAMPLINGS:
        msg = f"resampling: expected one of {', '.join(map(repr, RESAMPLINGS))}, found {name!r}"
        raise ValueError(msg)
    return RESAMPLINGS[name]
