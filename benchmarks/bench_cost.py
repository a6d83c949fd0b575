"""Cost of plan recognition (paper Table I, plan-recognition row): time per observation, init, memory.

    python benchmarks/bench_cost.py          # 20 scenarios × 5 repeats per recognizer (~3 min)
    python benchmarks/bench_cost.py --quick

Equivalent to ``parc bench cost --library exp2 --library paper-exp2 --recognizers
pf:100,pf:1000,pf:10000,pf:100000,exact --noise paper --trials 20 --repeats 5``. Measured serially in one
process; run it on an otherwise idle machine for stable numbers.
"""

from __future__ import annotations

import sys
import time

from _common import parser, show
from parc.bench import BenchConfig, run_cost


def main() -> int:
    p = parser(__doc__ or "", trials=20)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--recognizers", default="pf:100,pf:1000,pf:10000,pf:100000,exact")
    p.add_argument("--noise", action="append")
    args = p.parse_args()
    trials, repeats = (3, 2) if args.quick else (args.trials, args.repeats)
    recs = "pf:100,pf:1000,exact" if args.quick else args.recognizers
    noise = args.noise or ["paper"]
    cfg = BenchConfig(
        libraries=["exp2", "paper-exp2"],
        recognizers=[recs],
        noise=noise,
        trials=trials,
        repeats=repeats,
        seed=args.seed,
        out=args.out / "cost",
        command=f"parc bench cost --library exp2 --library paper-exp2 --recognizers {recs} "
        + " ".join(f"--noise {n}" for n in noise)
        + f" --trials {trials} --repeats {repeats} --seed {args.seed}",
    )
    t0 = time.monotonic()
    show(run_cost(cfg), t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
