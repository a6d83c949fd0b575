"""Long inputs (issue 22): time and peak memory of ``parc recognize`` on one long trace and of ``parc eval`` on many.

Each size runs in a fresh ``python -m parc`` process; its wall time, CPU time (user + system, ``wait4``) and peak
resident memory (``ru_maxrss``) are printed with the cost per observation (CPU time / observations, start-up
included), so linear time shows as a flat µs/observation and flat memory as a flat peak. The load average is
printed before and after (the machine is shared: compare CPU time). Run::

    python benchmarks/bench_long_inputs.py                  # recognize 10^4, 10^5 observations; eval 10^3, 10^4 traces
    python benchmarks/bench_long_inputs.py --full           # adds recognize 10^6 observations and eval 10^5 traces
    python benchmarks/bench_long_inputs.py --sizes 1000000 --specs auto --traces ''   # the 10^6 row alone
    python benchmarks/bench_long_inputs.py --sizes '' --traces 1000,100000 --fit-traces 1000,100000 \
        --eval-baseline ../old/src     # eval and fit of 10^5 traces, each beside another checkout's (interleaved)

The eval and fit rows add the CPU cost per trace; ``--eval-workers N`` runs them on N worker processes (peak
memory is then the largest process's: the main one, or one worker).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(argv: list[str], src: Path = ROOT / "src") -> tuple[float, float, float, int]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "parc", *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - t0
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        print(f"  exit {code}: {err.strip().splitlines()[-1:] if err.strip() else ''}", file=sys.stderr)
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, code


def _scenarios(n: int, seed: int = 1) -> list[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-m", "parc", "library", "sample", "teadomain", "-n", str(n), "--seed", str(seed)],
                         capture_output=True, text=True, env=env, check=True)
    return out.stdout.splitlines()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--full", action="store_true", help="also 10^6 observations and 10^5 traces")
    p.add_argument("--sizes", default="10000,100000", help="observations of the one-trace runs (10000,100000)")
    p.add_argument("--traces", default="1000,10000", help="traces of the eval runs (1000,10000)")
    p.add_argument("--specs", default="auto,exact,pf:200", help="recognizers of the one-trace runs (auto,exact,pf:200)")
    p.add_argument("--fit-traces", default="1000,10000", help="traces of the library fit runs (1000,10000)")
    p.add_argument("--fit-iter", type=int, default=3, help="EM iterations of the fit runs (3)")
    p.add_argument("--eval-workers", type=int, default=1, help="--workers of the eval and fit runs (1)")
    p.add_argument("--eval-baseline", type=Path, default=None, metavar="SRC",
                   help="also run each eval and fit command with another checkout's src/ (interleaved), with the ratios")
    p.add_argument("--baseline", type=Path, default=None, metavar="SRC",
                   help="also run each one-trace command with another checkout's src/ (interleaved), with the CPU ratio")
    a = p.parse_args()
    d = Path(tempfile.mkdtemp(prefix="parc-long-"))
    print(f"load average {os.getloadavg()[0]:.1f} (1 min), {os.getloadavg()[1]:.1f} (5 min) at the start")
    base = _scenarios(200)
    plan = [s for line in base for s in json.loads(line)["observed"]]
    print(f"{'command':<42} {'size':>10} {'wall s':>8} {'CPU s':>8} {'µs/obs':>8} {'peak MB':>8}")
    sizes = [int(x) for x in a.sizes.split(",") if x] + ([1_000_000] if a.full else [])
    for n in sizes:
        trace = d / f"trace{n}.txt"
        with trace.open("w") as fh:
            for k in range(n):
                fh.write(plan[k % len(plan)] + "\n")
        for spec in [x for x in a.specs.split(",") if x]:
            wall, cpu, peak, code = _run(["recognize", "--json", "-r", spec, "teadomain", str(trace)])
            tag = "" if code == 0 else f" (exit {code})"
            name = f"recognize --json -r {spec} (one trace)"
            print(f"{name:<42} {n:>10,} {wall:>8.1f} {cpu:>8.1f} {1e6 * cpu / n:>8.1f} {peak:>8.0f}{tag}", flush=True)
            if a.baseline is not None:
                bwall, bcpu, bpeak, bcode = _run(["recognize", "--json", "-r", spec, "teadomain", str(trace)], a.baseline)
                tag = "" if bcode == 0 else f" (exit {bcode})"
                name = f"  baseline ({bcpu / cpu:.2f}x this CPU time)"
                print(f"{name:<42} {n:>10,} {bwall:>8.1f} {bcpu:>8.1f} {1e6 * bcpu / n:>8.1f} {bpeak:>8.0f}{tag}", flush=True)
        trace.unlink()
    def many(kind: str, n: int, argv: list[str], obs: int) -> None:
        """One eval or fit command on ``n`` traces, and the same with ``--eval-baseline``'s code, interleaved."""
        runs = [("", ROOT / "src")] + ([("  baseline", a.eval_baseline)] if a.eval_baseline is not None else [])
        first = None
        for tag, src in runs:
            wall, cpu, peak, code = _run(argv, src)
            note = "" if code == 0 else f" (exit {code})"
            if first is None:
                first = (cpu, peak)
                name = f"{kind} ({obs:,} obs.)"
            else:
                name = f"{tag} ({cpu / first[0]:.2f}x CPU, {peak / first[1]:.2f}x peak)"
            print(f"{name:<42} {n:>10,} {wall:>8.1f} {cpu:>8.1f} {1e6 * cpu / obs:>8.1f} {peak:>8.0f}"
                  f" {1e6 * cpu / n:>10.0f} µs/trace{note}", flush=True)

    workers = ["--workers", str(a.eval_workers)]
    ev_sizes = [int(x) for x in a.traces.split(",") if x] + ([100_000] if a.full else [])
    fit_sizes = [int(x) for x in a.fit_traces.split(",") if x] + ([100_000] if a.full else [])
    for n in sorted(set(ev_sizes) | set(fit_sizes)):
        traces = d / f"traces{n}.jsonl"
        with traces.open("w") as fh:
            for k in range(n):
                fh.write(base[k % len(base)] + "\n")
        obs = sum(len(json.loads(base[k % len(base)])["observed"]) for k in range(n))
        if n in ev_sizes:
            many("eval --recognizer exact", n, ["eval", "teadomain", str(traces), "-o", str(d / f"eval{n}"), "--no-plots",
                                                "--no-progress", "--recognizer", "exact", "--overwrite", *workers], obs)
        if n in fit_sizes:
            many(f"library fit ({a.fit_iter} iterations)", n, ["library", "fit", "teadomain", str(traces), "-o",
                 str(d / f"fit{n}.yaml"), "--overwrite", "--max-iter", str(a.fit_iter), *workers], obs)
        traces.unlink()
    print(f"load average {os.getloadavg()[0]:.1f} (1 min), {os.getloadavg()[1]:.1f} (5 min) at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
