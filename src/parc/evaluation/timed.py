"""Timed traces: real action segments in, timed and interleaved traces out, duration laws fitted, time scored.

A **timed trace** is a list of :class:`TimedObservation` (symbol, ``t_start``/``t_end`` in seconds, the true
goal of its plan); on disk, JSON lines, one observation per line::

    {"trace": "P16/cereals+P17/tea", "symbol": "pour_milk", "t_start": 12.3, "t_end": 15.0, "goal": "cereals"}

(the pipeline's observation events carry the same two times). Sources:

- :func:`read_segments`: a segments file of the Breakfast kind (``../shared/data/breakfast-train``: one camera
  view per line with ``person``, ``goal``, ``fps`` and ``segments`` of ``label``/``start_frame``/
  ``end_frame``; ``SIL`` = no action): one trace per performance (person, goal), the first camera view,
  consecutive segments of one label merged;
- :func:`interleave`: two traces of different goals merged in a random order, each keeping its own order,
  durations and gaps (the ground truth keeps each observation's goal).

:func:`fit_durations` fits the library's :class:`~parc.plan.durations.DurationModel` (per terminal, per
(goal, terminal) with at least ``min_per_goal`` durations, shrunk towards the terminal's law, and the gap law).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from parc.errors import TraceError
from parc.jsonlines import json_lines
from parc.plan.durations import DurationModel, LogNormal, fit_lognormal

__all__ = [
    "TimedObservation",
    "TimedTrace",
    "fit_durations",
    "interleave",
    "load_timed",
    "read_segments",
    "read_timed_traces",
    "split_by_person",
    "write_timed_traces",
]

BACKGROUND = "SIL"


@dataclass(frozen=True)
class TimedObservation:
    symbol: str
    t_start: float
    t_end: float
    goal: str | None = None


@dataclass(frozen=True)
class TimedTrace:
    name: str
    observations: tuple[TimedObservation, ...]
    person: str = ""

    @property
    def goals(self) -> tuple[str, ...]:
        return tuple(sorted({o.goal for o in self.observations if o.goal is not None}))


def read_segments(path: str | Path, *, background: str = BACKGROUND) -> list[TimedTrace]:
    """One timed trace per (person, goal) of a segments file (the first camera view of each performance)."""
    p = Path(path)
    seen: set[tuple[str, str]] = set()
    out: list[TimedTrace] = []
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        msg = f"{p}: cannot read the segments file ({err.strerror or err})"
        raise TraceError(msg) from err
    expected = "a JSON object with person, goal, fps and segments"
    for where, d in json_lines("\n".join(lines), str(p), expected=expected):
        try:
            key = (str(d["person"]), str(d["goal"]))
            fps = float(d["fps"])
            segs = d["segments"]
        except (ValueError, KeyError, TypeError) as err:
            msg = f"{where}: expected {expected} ({err})"
            raise TraceError(msg) from err
        if key in seen:
            continue
        seen.add(key)
        obs: list[TimedObservation] = []
        for s in segs:
            label = str(s["label"])
            if label == background:
                continue
            t0, t1 = float(s["start_frame"]) / fps, float(s["end_frame"]) / fps
            if obs and obs[-1].symbol == label and abs(obs[-1].t_end - t0) < 1e-9:
                obs[-1] = TimedObservation(label, obs[-1].t_start, t1, key[1])
            else:
                obs.append(TimedObservation(label, t0, t1, key[1]))
        if obs:
            out.append(TimedTrace(f"{key[0]}/{key[1]}", tuple(obs), key[0]))
    return out


def split_by_person(traces: Sequence[TimedTrace], held_out: Iterable[str]) -> tuple[list[TimedTrace], list[TimedTrace]]:
    """(development traces, held-out traces) by person."""
    ho = set(held_out)
    return [t for t in traces if t.person not in ho], [t for t in traces if t.person in ho]


def interleave(a: TimedTrace, b: TimedTrace, rng: np.random.Generator) -> TimedTrace:
    """``a`` and ``b`` merged in a random order (each keeps its order), re-timed on one clock: every
    observation keeps its duration and the gap before it in its own trace."""
    order = np.array([0] * len(a.observations) + [1] * len(b.observations))
    rng.shuffle(order)
    src = (a.observations, b.observations)
    pos = [0, 0]
    prev_end = [src[0][0].t_start, src[1][0].t_start]
    t = 0.0
    out: list[TimedObservation] = []
    for k in order.tolist():
        o = src[k][pos[k]]
        gap = max(o.t_start - prev_end[k], 0.0) if pos[k] else 0.0
        prev_end[k] = o.t_end
        pos[k] += 1
        start = t + gap
        out.append(TimedObservation(o.symbol, start, start + (o.t_end - o.t_start), o.goal))
        t = start + (o.t_end - o.t_start)
    return TimedTrace(f"{a.name}+{b.name}", tuple(out), f"{a.person}+{b.person}")


def fit_durations(
    traces: Iterable[TimedTrace], terminals: Sequence[str], goals: Sequence[str], *, min_per_goal: int = 3
) -> DurationModel:
    """Log-normal laws per terminal, per (goal, terminal) and of the gaps, from single-goal timed traces."""
    by_act: dict[str, list[float]] = {}
    by_goal: dict[tuple[str, str], list[float]] = {}
    gaps: list[float] = []
    for tr in traces:
        prev: TimedObservation | None = None
        for o in tr.observations:
            d = o.t_end - o.t_start
            by_act.setdefault(o.symbol, []).append(d)
            if o.goal is not None:
                by_goal.setdefault((o.goal, o.symbol), []).append(d)
            if prev is not None:
                gaps.append(max(o.t_start - prev.t_end, 0.0))
            prev = o
    ts, gs = set(terminals), set(goals)
    actions: list[tuple[str, LogNormal]] = []
    base: dict[str, LogNormal] = {}
    for a in terminals:
        law = fit_lognormal(by_act.get(a, ()))
        if law is not None:
            actions.append((a, law))
            base[a] = law
    per_goal: list[tuple[str, str, LogNormal]] = []
    for (g, a), vals in sorted(by_goal.items()):
        if g in gs and a in ts and a in base and len(vals) >= min_per_goal:
            law = fit_lognormal(vals, prior=base[a])
            if law is not None:
                per_goal.append((g, a, law))
    gap = fit_lognormal(gaps, gap=True) if gaps else None
    return DurationModel(tuple(actions), tuple(per_goal), gap)


def write_timed_traces(traces: Iterable[TimedTrace], path: str | Path) -> Path:
    """JSON lines, one observation per line (module doc)."""
    p = Path(path)
    with p.open("w", encoding="utf-8") as fh:
        for tr in traces:
            for o in tr.observations:
                rec = {"trace": tr.name, "symbol": o.symbol, "t_start": round(o.t_start, 4), "t_end": round(o.t_end, 4)}
                if o.goal is not None:
                    rec["goal"] = o.goal
                fh.write(json.dumps(rec) + "\n")
    return p


def load_timed(
    path: str | Path, *, exclude_persons: Iterable[str] = (), only_persons: Iterable[str] = ()
) -> list[TimedTrace]:
    """Timed traces from a segments file (first line has ``segments``) or timed JSON lines, optionally
    without (``exclude_persons``) or only with (``only_persons``) some persons of a segments file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.readline()
    except OSError as err:
        msg = f"{p}: cannot read the timed traces ({err.strerror or err})"
        raise TraceError(msg) from err
    traces = read_segments(p) if b'"segments"' in head else read_timed_traces(p)
    ex, only = set(exclude_persons), set(only_persons)
    return [t for t in traces if t.person not in ex and (not only or t.person in only)]


def read_timed_traces(path: str | Path) -> list[TimedTrace]:
    """The traces of a timed JSON lines file (module doc); errors name ``file:line``."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except OSError as err:
        msg = f"{p}: cannot read the timed traces ({err.strerror or err})"
        raise TraceError(msg) from err
    order: list[str] = []
    by: dict[str, list[TimedObservation]] = {}
    expected = "a JSON object with symbol, t_start, t_end (seconds) and optionally trace, goal"
    for where, d in json_lines("\n".join(lines), str(p), expected=expected):
        try:
            o = TimedObservation(
                str(d["symbol"]),
                float(d["t_start"]),
                float(d["t_end"]),
                None if d.get("goal") is None else str(d["goal"]),
            )
        except (ValueError, KeyError, TypeError) as err:
            msg = f"{where}: expected {expected} ({err})"
            raise TraceError(msg) from err
        if not (math.isfinite(o.t_start) and math.isfinite(o.t_end)) or o.t_end < o.t_start:
            msg = f"{where}: expected finite times with t_end >= t_start, found {o.t_start}, {o.t_end}"
            raise TraceError(msg)
        name = str(d.get("trace", ""))
        if name not in by:
            order.append(name)
            by[name] = []
        by[name].append(o)
    return [TimedTrace(n, tuple(by[n])) for n in order]
