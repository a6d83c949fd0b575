"""The pruned exact step against its threshold (issue 21): CPU ms per observation, accuracy, and ``auto``'s estimate.

    python benchmarks/bench_pruned.py --libraries exp2,or3 --thresholds 1e-6,3e-6,1e-5,3e-5,1e-4
    python benchmarks/bench_pruned.py --libraries exp2,or3 --thresholds 1e-7,3e-7,1e-6,3e-6 --fit

The libraries of ``bench_scale.py`` (``exp2`` = 27,064 reachable states, ``or3`` = 75,095, the paper's noise),
``--trials`` scenarios sampled with ``--seed`` as there. One process per library: the exact recognizer's tables
are built once, the exact posteriors computed, and one :class:`~parc.recognition.pruned.PrunedRecognizer` on
those tables runs every scenario at each threshold, the thresholds interleaved pass by pass (``--passes``; the
first is a warm-up) so that the machine's load inflates them alike. Printed per (library, threshold): CPU ms
per ``observe`` (median over every observation of the timed passes, as ``bench_scale.py`` reports it, and
the mean), the total variation of the goal posterior to exact (mean over every observation of every scenario,
and the largest), the final top-1 against the true goal beside exact's, the largest ``discarded_total``, and
the work ``auto`` counts (:func:`~parc.recognition.pruned.probe_work` on :data:`~parc.recognition.auto.AUTO_PROBE`)
with the estimate it makes of it (``AUTO_STEP_FIXED_MS + AUTO_STEP_NS_PER_ENTRY * work``). ``--fit``: the
least-squares line ``ms = fixed + ns * work`` through the measured means, the two constants of that estimate.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _tv(p: Any, q: Any) -> float:
    return 0.5 * sum(abs(x - y) for x, y in zip(p, q, strict=True))


def run_library(
    label: str, thresholds: list[float], trials: int, seed: int, passes: int, lumps: tuple[bool, ...] = (True,)
) -> list[dict[str, Any]]:
    import numpy as np

    from bench_scale import _library
    from parc.recognition import auto
    from parc.recognition.exact import ExactRecognizer
    from parc.recognition.pruned import PrunedRecognizer, probe_streams, probe_work
    from parc.synth.scenarios import sample_scenarios

    lib = _library(label)
    scen = sample_scenarios(lib, trials, seed=seed)
    exact = ExactRecognizer(lib, max_states=5_000_000)
    goals = list(lib.goals)
    ex_post = []
    for s in scen:
        exact.reset()
        ex_post.append([exact.observe(o).probabilities for o in s.observed])
    ex_top = statistics.fmean(goals[int(np.argmax(p[-1]))] == s.goal for p, s in zip(ex_post, scen, strict=True))
    c0 = time.process_time()
    recs = {lump: PrunedRecognizer(lib, base=exact, threshold=0.0, lump=lump) for lump in lumps}
    build_s = time.process_time() - c0
    streams = probe_streams(recs[lumps[0]], *auto.AUTO_PROBE)
    wk = {
        (th, lump): w
        for lump, rec in recs.items()
        for th, w in zip(thresholds, probe_work(rec, streams, thresholds), strict=True)
    }
    configs = [(th, lump) for th in thresholds for lump in lumps]
    cpu: dict[tuple[float, bool], list[float]] = {c: [] for c in configs}
    acc: dict[tuple[float, bool], dict[str, Any]] = {}
    for p in range(passes):
        for th, lump in configs if p % 2 == 0 else configs[::-1]:
            rec = recs[lump]
            rec.threshold = th
            tvs, top, disc = [], [], 0.0
            for s, ep in zip(scen, ex_post, strict=True):
                rec.reset()
                b = None
                for o, e in zip(s.observed, ep, strict=True):
                    c = time.process_time()
                    b = rec.observe(o)
                    if p > 0:
                        cpu[th, lump].append(time.process_time() - c)
                    tvs.append(_tv(b.probabilities, e))
                    disc = max(disc, float(b.info["discarded_total"]))
                top.append(b is not None and goals[int(np.argmax(b.probabilities))] == s.goal)
            acc[th, lump] = {
                "tv_mean": statistics.fmean(tvs),
                "tv_max": max(tvs),
                "top1": statistics.fmean(top),
                "discarded": disc,
            }
    rows = []
    for th, lump in configs:
        w = wk[th, lump]
        est = auto.AUTO_STEP_FIXED_MS + auto.AUTO_STEP_NS_PER_ENTRY * w * 1e-6
        rows.append({"library": label, "states": exact.n_reachable, "rows": recs[lump].tables.n, "threshold": th,
                     "cpu_ms_median": 1e3 * statistics.median(cpu[th, lump]), "cpu_ms_mean": 1e3 * statistics.fmean(cpu[th, lump]),
                     "work": w, "estimate_ms": est, "exact_top1": ex_top, "tables_s": build_s, **acc[th, lump]})  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--libraries", default="exp2,or3")
    ap.add_argument("--thresholds", default="1e-6,3e-6,1e-5,3e-5,1e-4")
    ap.add_argument(
        "--states-too",
        action="store_true",
        help="also run the tables without lumping (one row per state, as before round 6), interleaved",
    )
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--passes", type=int, default=4, help="passes over the scenarios per threshold (the first untimed)")
    ap.add_argument("--fit", action="store_true", help="fit ms = fixed + ns * work through the measured means")
    args = ap.parse_args()
    ths = [float(x) for x in args.thresholds.split(",") if x]
    print(f"# load average at start: {os.getloadavg()}; {args.trials} scenarios, {args.passes} passes", flush=True)
    rows: list[dict[str, Any]] = []
    lumps = (True, False) if args.states_too else (True,)
    print(
        "| library (states) | rows | threshold | CPU ms/obs median (mean) | TV to exact mean (max) | final top-1 (exact's) | discarded_total max | work/obs | auto's estimate ms |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for lab in [x for x in args.libraries.split(",") if x]:
        for r in run_library(lab, ths, args.trials, args.seed, args.passes, lumps):
            rows.append(r)
            print(f"| {r['library']} ({r['states']:,}) | {r['rows']:,} | {r['threshold']:g} | {r['cpu_ms_median']:.3f} ({r['cpu_ms_mean']:.3f}) "
                  f"| {r['tv_mean']:.4f} ({r['tv_max']:.3f}) | {r['top1']:.2f} ({r['exact_top1']:.2f}) | {r['discarded']:.3f} "
                  f"| {r['work']:,.0f} | {r['estimate_ms']:.3f} |", flush=True)  # fmt: skip
    print(
        f"# load average at end: {os.getloadavg()}; the pruned tables built in (CPU s): "
        + ", ".join(f"{r['library']} {r['tables_s']:.1f}" for r in rows[:: max(len(ths) * len(lumps), 1)])
    )
    if args.fit and len(rows) >= 2:
        import numpy as np

        w = np.array([r["work"] for r in rows])
        ms = np.array([r["cpu_ms_mean"] for r in rows])
        (b, a), *_ = np.linalg.lstsq(np.column_stack([w, np.ones_like(w)]), ms, rcond=None)
        print(f"fit: ms = {a:.3f} + {b * 1e6:.2f} ns x work")
        for r in rows:
            print(
                f"  {r['library']} {r['rows']} {r['threshold']:g}: measured {r['cpu_ms_mean']:.3f}, fitted {a + b * r['work']:.3f}"
            )


if __name__ == "__main__":
    main()
