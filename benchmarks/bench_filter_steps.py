"""One line per observation: CPU time, peak RSS and the compiled tables' sizes of one recognizer on one library of
issue 21's curve (where ``bench_scale.py`` gives only the median of a pass, this shows *which* steps cost, and when
the tables overflow their bound and are rebuilt: ``generation``).

    python benchmarks/bench_filter_steps.py --library and4 --spec pf:1000 --trials 1 --cpu-limit 90
    python benchmarks/bench_filter_steps.py --library and4 --spec pf:1000:bootstrap --trials 50 --every 10

``--spec`` is any recognizer spec of ``create_recognizer``; ``--cpu-limit`` stops after that many CPU seconds (a
recognizer that takes seconds per step on the 1.2M-state library); ``--every K`` prints the first observation of
every K-th scenario only (long streams: how memory grows).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_scale  # (the curve's libraries and noise)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--library", default="and4", help="a library of bench_scale.py (o0.8 … and4, breakfast)")
    ap.add_argument("--spec", default="pf:1000")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cpu-limit", type=float, default=300.0, help="stop after this many CPU seconds")
    ap.add_argument("--every", type=int, default=0, help="print only the first observation of every K-th scenario")
    args = ap.parse_args()

    from parc.recognition.factory import create_recognizer
    from parc.synth.scenarios import sample_scenarios

    lib = bench_scale._library(args.library)
    scen = sample_scenarios(lib, args.trials, seed=args.seed)
    rec = create_recognizer(lib, bench_scale._spec(args.spec), seed=args.seed)
    tables = getattr(getattr(rec, "filter", rec), "model", None)
    t0 = time.process_time()
    for i, s in enumerate(scen):
        rec.reset()
        for j, sym in enumerate(s.observed):
            c = time.process_time()
            rec.observe(sym)
            c = time.process_time() - c
            if args.every and (i % args.every or j):
                continue
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            stats = getattr(tables, "stats", {})
            print(f"scenario {i} obs {j}: cpu {1000 * c:9.2f} ms  peak {rss:6.0f} MB  {stats}", flush=True)
            if time.process_time() - t0 > args.cpu_limit:
                print(f"# stopped: over {args.cpu_limit:g} CPU s")
                return


if __name__ == "__main__":
    main()
