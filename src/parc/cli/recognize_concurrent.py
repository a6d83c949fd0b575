"""``parc recognize`` output for concurrent goals and timed input (issue 20): printing only.

Timed input: a JSON lines file of observations with ``symbol``, ``t_start``, ``t_end`` (seconds) and optionally
``trace`` and ``goal`` (:mod:`parc.evaluation.timed`); each trace is recognised from a fresh belief.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from parc.recognition.belief import GoalBelief

__all__ = ["concurrent_line", "is_timed", "print_attribution", "run_timed"]


def _pairs(d: dict[str, float], k: int) -> str:
    items = sorted(d.items(), key=lambda kv: -kv[1])[:k]
    return ", ".join(f"{g} {p:.2f}" for g, p in items) or "-"


def concurrent_line(b: GoalBelief, head: str, symbol: str, k: int) -> str:
    gs = b.info["goal_set"]
    active = ", ".join(f"{g} {p:.2f}" for g, p in b.ranking()[:k])
    att = _pairs(b.info.get("attribution", {}), 2)
    nxt = "; ".join(
        f"{g}: " + ", ".join(f"{s} {p:.2f}" for s, p in pairs[:k])
        for g, pairs in b.info.get("next_by_goal", {}).items()
    )
    text = (
        f"{head}  {symbol or '-'}  set: {{{', '.join(gs['goals'])}}} {gs['probability']:.2f}  active: {active}"
        f"  by: {att}  next: {nxt or '-'}"
    )
    times = b.info.get("times")
    if times and times.get("next_start_s") is not None:
        lo, hi = times["next_start_interval_s"]
        text += f"  next starts in {times['next_start_s']:.1f} s [{lo:.1f}, {hi:.1f}]"
    return text


def is_timed(source: str | Path | None) -> bool:
    """Whether INPUT is a file of timed observations: its first non-blank line (read as bytes, at most 64 kB,
    never parsed here: the readers report malformed lines) is a JSON object naming ``symbol`` and ``t_start``."""
    if source in (None, "-"):
        return False
    p = Path(str(source))
    try:
        with p.open("rb") as fh:
            for _ in range(10_000):
                raw = fh.readline(65536)
                if not raw:
                    return False
                line = raw.strip()
                if line:
                    return line.startswith(b"{") and b'"t_start"' in line and b'"symbol"' in line
    except OSError:
        return False
    return False


def print_attribution(rec: Any, as_json: bool, out: Any, name: str | None = None) -> None:
    """The smoothed attribution of every observation of the stream (one line, or one JSON object)."""
    att = rec.attribution()
    if not att:
        return
    if as_json:
        out.write(json.dumps({"trace": name, "attribution_smoothed": att}) + "\n")
    else:
        shown = [max(a, key=lambda g: a[g]) if a else "?" for a in att]
        out.write(f"{name + ' ' if name else ''}attribution (smoothed): " + " ".join(shown) + "\n")


def run_timed(rec: Any, args: argparse.Namespace) -> int:
    from parc.evaluation.timed import read_timed_traces

    out = sys.stdout
    for tr in read_timed_traces(args.input):
        rec.reset()
        for o in tr.observations:
            if hasattr(rec, "attribution"):
                b = rec.observe(o.symbol, t_start=o.t_start, t_end=o.t_end)
            else:
                b = rec.observe(o.symbol, time_ns=int(o.t_start * 1e9))
            if args.json:
                d = b.to_dict()
                d.update(observation=o.symbol, trace=tr.name, t_start=o.t_start, t_end=o.t_end, true_goal=o.goal)
                if not args.explain:
                    d.pop("explanations", None)
                out.write(json.dumps(d, ensure_ascii=False) + "\n")
            else:
                head = f"{tr.name} t={b.n_observations} [{o.t_start:.1f}-{o.t_end:.1f} s]"
                true = f"  (true {o.goal})" if o.goal else ""
                if "goal_set" in b.info:
                    out.write(concurrent_line(b, head, o.symbol, args.top) + true + "\n")
                else:
                    goals = ", ".join(f"{g} {p:.3f}" for g, p in b.ranking()[: args.top])
                    out.write(f"{head}  {o.symbol}  goals: {goals}{true}\n")
        if hasattr(rec, "attribution"):
            print_attribution(rec, args.json, out, tr.name)
        out.flush()
    return 0
