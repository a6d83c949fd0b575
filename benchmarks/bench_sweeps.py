"""Accuracy figures, the noise and particle sweeps, and the gap to the exact (Bayes) ceiling.

    python benchmarks/bench_sweeps.py                 # all (~10 min on 2 vCPUs)
    python benchmarks/bench_sweeps.py --only ceiling  # one part: accuracy | noise | particles | ceiling
    python benchmarks/bench_sweeps.py --quick

The parts are ``parc bench accuracy`` (300 trials, clean and paper noise, pf:1000 and exact), ``parc bench
accuracy --noise-sweep`` (each noise type 0–40 %, 100 trials), ``parc bench accuracy --particle-sweep``
(50 … 100,000 particles, 100 trials) and ``parc bench ceiling`` (pf:50 … pf:10000 against exact, 300 trials),
each on the experiment-2 library (exp2) and the paper-exp2 generator preset.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

from _common import parser, show
from parc.bench import BenchConfig, run_accuracy, run_ceiling

LIBS = ["exp2", "paper-exp2"]
PARTICLES = (50, 100, 200, 500, 1000, 2000, 5000, 10000, 100000)


def main() -> int:
    p = parser(__doc__ or "", trials=300)
    p.add_argument("--sweep-trials", type=int, default=100, help="trials per sweep setting (default 100)")
    p.add_argument("--only", choices=("accuracy", "noise", "particles", "ceiling"), action="append")
    args = p.parse_args()
    trials = 6 if args.quick else args.trials
    sweep = 4 if args.quick else args.sweep_trials
    parts = args.only or ["accuracy", "noise", "particles", "ceiling"]
    base = BenchConfig(
        libraries=LIBS,
        recognizers=["pf:1000,exact"],
        noise=["clean", "paper"],
        trials=trials,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
    )
    libs = " ".join(f"--library {x}" for x in LIBS)
    if "accuracy" in parts:
        t0 = time.monotonic()
        cmd = f"parc bench accuracy {libs} --recognizers pf:1000,exact --trials {trials} --seed {args.seed}"
        show(run_accuracy(replace(base, out=args.out / "accuracy", command=cmd)), t0)
    if "noise" in parts:
        t0 = time.monotonic()
        cfg = replace(
            base, noise=["clean"], trials=1, noise_sweep=True, sweep_trials=sweep, out=args.out / "noise-sweep"
        )
        cfg.command = (
            f"parc bench accuracy {libs} --recognizers pf:1000,exact --noise clean --trials 1 --noise-sweep "
            f"--levels 0,0.1,0.2,0.3,0.4 --sweep-trials {sweep} --seed {args.seed}"
        )
        show(run_accuracy(cfg), t0)
    if "particles" in parts:
        t0 = time.monotonic()
        ns = (50, 1000) if args.quick else PARTICLES
        cfg = replace(
            base, recognizers=["exact"], trials=1, particle_sweep=True, particles=ns, sweep_trials=sweep,
            out=args.out / "particle-sweep",
        )  # fmt: skip
        cfg.command = (
            f"parc bench accuracy {libs} --recognizers exact --trials 1 --particle-sweep "
            f"--particles {','.join(map(str, ns))} --sweep-trials {sweep} --seed {args.seed}"
        )
        show(run_accuracy(cfg), t0)
    if "ceiling" in parts:
        t0 = time.monotonic()
        recs = (
            "pf:50,pf:100,pf:300,pf:1000"
            if args.quick
            else "pf:50,pf:100,pf:200,pf:500,pf:1000,pf:2000,pf:5000,pf:10000,exact"
        )
        cmd = f"parc bench ceiling {libs} --recognizers {recs} --trials {trials} --seed {args.seed}"
        show(run_ceiling(replace(base, recognizers=[recs], out=args.out / "ceiling", command=cmd)), t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
