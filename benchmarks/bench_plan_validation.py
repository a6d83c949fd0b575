"""Plan library validation time against file size: a chain of N rules (G -> S1 -> S2 … -> a), the case that was
quadratic (issue 14: a 70 KB chain of 5,000 rules took 8-10 s). Prints one line per size.

    python benchmarks/bench_plan_validation.py [--sizes 1000,5000,20000]
"""

from __future__ import annotations

import argparse
import time

from parc.plan.io import loads_library


def chain(n: int) -> str:
    lines = ["terminals: [a, b]", "goals: [G]", "rules:", "  G: S1, a"]
    lines += [f"  S{k}: S{k + 1}, b" if k % 2 else f"  S{k}: <S{k + 1}, a>, b" for k in range(1, n)]
    lines.append(f"  S{n}: a")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,5000,20000")
    args = ap.parse_args()
    base = None
    for n in (int(x) for x in args.sizes.split(",")):
        text = chain(n)
        t0 = time.perf_counter()
        lib = loads_library(text, source="chain.yaml")
        dt = time.perf_counter() - t0
        per = dt / len(text) * 1e6
        base = base or per
        print(
            f"chain of {n:>6} rules ({len(text) / 1024:7.1f} KB): {dt:7.3f} s, {per:6.2f} µs/byte "
            f"(x{per / base:.2f} of the smallest), {len(lib.rules)} rules"
        )


if __name__ == "__main__":
    main()
