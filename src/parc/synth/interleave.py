"""Interleaved scenarios (issue 20): several plans of different goals performed at once, with ground truth.

:func:`sample_interleaved` samples ``k`` scenarios of *distinct* goals with the single-goal sampler
(:func:`parc.synth.scenarios.sample_scenario`, so each follows the library's execution and noise models) and
merges their steps in a uniformly random order that keeps each plan's own order (the way the Breakfast
benchmark merges real performances). Each observed symbol keeps the goal of the plan that emitted it
(``None`` for an extraneous symbol: noise). When the library has duration laws, every observation gets a
duration drawn from the law of (symbol, goal) and a gap from the gap law, on one clock (seconds).

:func:`interleaved_records` writes them as timed JSON lines records (``trace``, ``symbol``, ``t_start``,
``t_end``, ``goal``): the format ``parc recognize`` and ``parc eval`` read (docs/time-and-concurrency.md).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from parc.plan.library import PlanLibrary
from parc.synth.scenarios import sample_scenario

__all__ = ["InterleavedScenario", "interleaved_records", "sample_interleaved"]


@dataclass(frozen=True)
class InterleavedScenario:
    """``goals`` of the plans; per observation: ``observed`` symbol, ``goal_of`` it (None: noise) and times."""

    goals: tuple[str, ...]
    observed: tuple[str, ...]
    goal_of: tuple[str | None, ...]
    t_start: tuple[float, ...]
    t_end: tuple[float, ...]
    index: int = 0


def sample_interleaved(
    library: PlanLibrary, n: int, *, k: int = 2, seed: int | np.random.Generator | None = None, max_tries: int = 1000
) -> list[InterleavedScenario]:
    """``n`` interleaved scenarios of ``k`` distinct goals each (module doc)."""
    if k < 1 or k > len(library.goals):
        msg = f"sample_interleaved: expected 1 <= k <= {len(library.goals)} goals, found k={k}"
        raise ValueError(msg)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    dm = library.durations
    out: list[InterleavedScenario] = []
    for i in range(n):
        plans = []
        used: set[str] = set()
        for _ in range(max_tries):
            sc = sample_scenario(library, rng)
            if sc.goal not in used and sc.observed:
                plans.append(sc)
                used.add(sc.goal)
                if len(plans) == k:
                    break
        else:
            msg = f"sample_interleaved: could not draw {k} distinct goals in {max_tries} scenarios"
            raise ValueError(msg)
        seqs = [[(s.observed, None if s.action is None else sc.goal) for s in sc.steps if s.observed] for sc in plans]
        order = np.concatenate([np.full(len(q), j) for j, q in enumerate(seqs)])
        rng.shuffle(order)
        pos = [0] * k
        obs: list[str] = []
        gof: list[str | None] = []
        t0: list[float] = []
        t1: list[float] = []
        t = 0.0
        for j in order.tolist():
            sym, g = seqs[j][pos[j]]
            pos[j] += 1
            assert sym is not None
            d, gap = 1.0, 0.0
            if dm is not None:
                law = dm.law(sym, g)
                if law is not None:
                    d = float(math.exp(law.mu + law.sigma * rng.standard_normal()))
                if dm.gap is not None and obs:
                    gl = dm.gap
                    gap = 0.0 if rng.random() < gl.p_zero else float(math.exp(gl.mu + gl.sigma * rng.standard_normal()))
            start = t + gap
            obs.append(sym)
            gof.append(g)
            t0.append(start)
            t1.append(start + d)
            t = start + d
        out.append(InterleavedScenario(tuple(sc.goal for sc in plans), tuple(obs), tuple(gof), tuple(t0), tuple(t1), i))
    return out


def interleaved_records(scenarios: Iterable[InterleavedScenario]) -> Iterable[dict[str, Any]]:
    """Timed JSON lines records, one per observation (module doc)."""
    for sc in scenarios:
        name = f"{sc.index}:" + "+".join(sc.goals)
        for s, g, a, b in zip(sc.observed, sc.goal_of, sc.t_start, sc.t_end, strict=True):
            rec: dict[str, Any] = {"trace": name, "symbol": s, "t_start": round(a, 4), "t_end": round(b, 4)}
            if g is not None:
                rec["goal"] = g
            yield rec
