"""Timing of ``parc eval`` and ``parc library fit`` (issue 11 targets), on generated data.

- eval: 1,000 traces of 20 observations scored by the exact recognizer, 2 worker processes
  (target ≤ 10 s on 2 cores);
- fit: EM on 500 traces of 20 observations of a 10-goal library (target ≤ 2 min).

The library is Massardi et al.'s generator with 10 goals (``--and`` children per rule, one sub-goal level,
``--actions`` symbols) and noise mislabeled 0.1 / missing 0.05 / extraneous 0.05; traces are the first 20
observations of sampled scenarios with at least 20 (a cut at a fixed length does not depend on the state, so
the ``prefix`` likelihood is the exact likelihood of such traces). Both commands run as ``python -m parc`` in a
subprocess (wall time includes start-up, library loading and compilation). A reference single-process pass of
the exact recognizer over the same traces is timed in the same run, so that figures taken on a loaded machine
can be compared (the ratio).

    python benchmarks/bench_eval.py                 # both targets
    python benchmarks/bench_eval.py --quick         # a small run to check the script
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from parc.corpus import save_library
from parc.evaluation.traces import LabelledTrace, save_plain
from parc.plan.noise import NoiseModel
from parc.recognition.exact import ExactRecognizer
from parc.synth.generator import generate_library
from parc.synth.scenarios import sample_scenarios


def _traces(lib, n: int, length: int, seed: int) -> list[LabelledTrace]:  # type: ignore[no-untyped-def]
    out: list[LabelledTrace] = []
    batch = 0
    while len(out) < n:
        for s in sample_scenarios(lib, 2 * n, seed=seed * 1000 + batch):
            if len(s.observed) >= length and len(out) < n:
                out.append(LabelledTrace(s.goal, s.observed[:length]))
        batch += 1
    return out


def _run(cmd: list[str]) -> float:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "parc", *cmd], capture_output=True, text=True, env=env, check=False)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        print(proc.stderr, file=sys.stderr)
        raise SystemExit(proc.returncode)
    print(proc.stdout)
    return dt


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--eval-traces", type=int, default=1000)
    p.add_argument("--fit-traces", type=int, default=500)
    p.add_argument("--length", type=int, default=20)
    p.add_argument("--actions", type=int, default=12)
    p.add_argument("--and", dest="and_branching", type=int, default=5)
    p.add_argument("--order-probability", type=float, default=0.95)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--max-iter", type=int, default=100)
    p.add_argument("--out", type=Path, default=Path("parc-out/bench/eval"))
    p.add_argument("--skip-fit", action="store_true")
    p.add_argument("--skip-eval", action="store_true")
    p.add_argument("--quick", action="store_true", help="100 / 50 traces")
    args = p.parse_args()
    if args.quick:
        args.eval_traces, args.fit_traces = 100, 50
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    lib = generate_library(
        seed=0,
        n_actions=args.actions,
        n_goals=10,
        depth=4,
        and_branching=args.and_branching,
        or_branching=2,
        order_probability=args.order_probability,
        name="bench-eval",
    ).with_noise(NoiseModel(0.1, 0.05, 0.05))
    lib_path = save_library(lib, out / "library.yaml")
    test = _traces(lib, args.eval_traces, args.length, seed=1)
    train = _traces(lib, args.fit_traces, args.length, seed=2)
    save_plain(out / "test.txt", test)
    save_plain(out / "train.txt", train)
    t0 = time.perf_counter()
    rec = ExactRecognizer(lib)
    t_init = time.perf_counter() - t0
    t0 = time.perf_counter()
    for tr in test:
        rec.reset()
        for o in tr.observed:
            rec.observe(o)
    t_ref = time.perf_counter() - t0
    n_obs = sum(len(t.observed) for t in test)
    print(
        f"library: 10 goals, {len(lib.terminals)} actions, {rec.n_reachable} reachable states; "
        f"reference: exact recognizer init {t_init:.2f} s, {len(test)} traces / {n_obs} observations in one process "
        f"{t_ref:.2f} s ({1000 * t_ref / n_obs:.3f} ms / observation); load average {os.getloadavg()[0]:.1f}"
    )
    if not args.skip_eval:
        cmd = ["eval", str(lib_path), str(out / "test.txt"), "--train", str(out / "train.txt"), "--recognizer", "exact"]
        cmd += ["--workers", str(args.workers), "--out", str(out / "eval"), "--no-plots"]
        dt = _run(cmd)
        print(
            f"parc eval: {dt:.2f} s wall for {len(test)} traces x {args.length} observations, exact + 2 baselines, "
            f"{args.workers} workers (target 10 s: ratio {dt / 10:.2f}; {dt / t_ref:.2f} x the one-process reference pass)"
        )
    if not args.skip_fit:
        cmd = ["library", "fit", str(lib_path), str(out / "train.txt"), "-o", str(out / "fitted.yaml")]
        cmd += ["--init", "uniform", "--likelihood", "prefix", "--max-iter", str(args.max_iter)]
        dt = _run(cmd)
        print(
            f"parc library fit: {dt:.1f} s wall for {len(train)} traces x {args.length} observations "
            f"(target 120 s: ratio {dt / 120:.2f}; {dt / t_ref:.1f} x the reference pass)"
        )


if __name__ == "__main__":
    main()
