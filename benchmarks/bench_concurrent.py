"""Concurrent goals on real interleaved traces (issue 20): pairs of Breakfast performances of different goals by
held-out persons, merged in random order; set accuracy, attribution, next-action top-3 against a per-goal Markov
baseline told the goal of each action, and the cost per observation.

    python benchmarks/bench_concurrent.py [--pairs 100] [--particles 100] [--held-out P32,...,P40] [--durations]
                                          [--write merged.jsonl]

Development persons (the Markov baseline's training data) and held-out persons are split by person; the plan
library is ../shared/data/breakfast-train/breakfast.yaml (written from all its persons, P16-P40: the grammar has
seen the held-out persons; PARC is measured on other persons).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
import warnings

import numpy as np

from parc.corpus.load import load_library
from parc.datasets import shared_data_or_none
from parc.evaluation.interleaved import GoalMarkov, score_interleaved
from parc.evaluation.timed import fit_durations, interleave, read_segments, split_by_person, write_timed_traces
from parc.recognition.concurrent import ConcurrentRecognizer

HELD_OUT = ",".join(f"P{i}" for i in range(32, 41))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", type=int, default=100)
    p.add_argument("--particles", type=int, default=100)
    p.add_argument("--held-out", default=HELD_OUT)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--write", default=None, metavar="FILE", help="also write the merged traces (timed JSON lines)")
    p.add_argument("--durations", action="store_true", help="fit durations on the development persons, use them")
    a = p.parse_args()
    root = shared_data_or_none()
    if root is None:
        raise SystemExit("../shared/data not found")
    warnings.simplefilter("ignore")
    lib = load_library(root / "breakfast-train" / "breakfast.yaml")
    dev, test = split_by_person(read_segments(root / "breakfast-train" / "segments.jsonl"), a.held_out.split(","))
    rng = np.random.default_rng(a.seed)
    pairs = []
    while len(pairs) < a.pairs:
        i, j = rng.choice(len(test), 2, replace=False)
        if test[i].goals != test[j].goals:
            pairs.append(interleave(test[i], test[j], rng))
    if a.write:
        write_timed_traces(pairs, a.write)
    if a.durations:
        lib = dataclasses.replace(lib, durations=fit_durations(dev, lib.terminals, lib.goals))
    t0 = time.monotonic()
    rec = ConcurrentRecognizer(lib, max_concurrent=2, n_particles=a.particles, seed=a.seed)
    build = time.monotonic() - t0
    sc = score_interleaved(rec, pairs, GoalMarkov(dev), timed=a.durations)
    out = {
        "recognizer": rec.choice,
        "build_s": round(build, 2),
        "dev_traces": len(dev),
        "held_out_traces": len(test),
        **{k: round(v, 4) for k, v in sc.summary().items()},
        "load_average": os.getloadavg()[0],
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
