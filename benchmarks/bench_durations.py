"""Durations on real timed traces (issue 20): laws fitted on development persons of the shared Breakfast segments,
scored on held-out persons: remaining time of the current action and time until the next action starts (asked once
per second while an action lasts) against the median baselines, goal top-1 at 25 % with and without duration
evidence, and the cost of duration evidence per observation.

    python benchmarks/bench_durations.py [--held-out P32,...,P40] [--traces N]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import warnings

from parc.corpus.load import load_library
from parc.datasets import shared_data_or_none
from parc.evaluation.time_scoring import Medians, score_times
from parc.evaluation.timed import fit_durations, read_segments, split_by_person
from parc.recognition.concurrent import ConcurrentRecognizer
from parc.recognition.exact import ExactRecognizer

HELD_OUT = ",".join(f"P{i}" for i in range(32, 41))


def _cost(rec: object, traces: list, timed: bool) -> float:
    times = []
    for tr in traces:
        rec.reset()  # type: ignore[attr-defined]
        for o in tr.observations:
            t0 = time.perf_counter()
            if timed:
                rec.observe(o.symbol, t_start=o.t_start, t_end=o.t_end)  # type: ignore[attr-defined]
            else:
                rec.observe(o.symbol)  # type: ignore[attr-defined]
            times.append(time.perf_counter() - t0)
    times.sort()
    return 1000 * times[len(times) // 2]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--held-out", default=HELD_OUT)
    p.add_argument("--traces", type=int, default=0, help="at most this many held-out traces (0: all)")
    a = p.parse_args()
    root = shared_data_or_none()
    if root is None:
        raise SystemExit("../shared/data not found")
    warnings.simplefilter("ignore")
    lib0 = load_library(root / "breakfast-train" / "breakfast.yaml")
    dev, test = split_by_person(read_segments(root / "breakfast-train" / "segments.jsonl"), a.held_out.split(","))
    if a.traces:
        test = test[: a.traces]
    model = fit_durations(dev, lib0.terminals, lib0.goals)
    lib = dataclasses.replace(lib0, durations=model)
    med = Medians(dev)
    with_d = ConcurrentRecognizer(lib, max_concurrent=1, method="exact")
    without = ConcurrentRecognizer(lib, max_concurrent=1, method="exact", durations=False)
    s1 = score_times(with_d, test, med).summary()
    s0 = score_times(without, test, med).summary()
    exact = ExactRecognizer(lib0)
    out = {
        "dev_traces": len(dev),
        "held_out_traces": len(test),
        "laws": {"actions": len(model.actions), "per_goal": len(model.goals)},
        "with_durations": {k: round(v, 3) for k, v in s1.items()},
        "goal_top1_at_25pct_without_durations": round(s0.get("goal_top1_at_25pct", float("nan")), 4),
        "ms_per_obs_exact_recognizer": round(_cost(exact, test, False), 3),
        "ms_per_obs_concurrent1_no_durations": round(_cost(without, test, False), 3),
        "ms_per_obs_concurrent1_with_durations": round(_cost(with_d, test, True), 3),
        "load_average": os.getloadavg()[0],
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
