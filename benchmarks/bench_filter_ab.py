"""Same-run A/B of one recognizer between source trees (issue 21): CPU ms per observation and the posteriors.

    python benchmarks/bench_filter_ab.py --library exp2 --spec pf:1000 --trials 40 --rounds 3 \\
        --tree old=/tmp/parc-main/src --tree new=src --tree numpy=src:PARC_KERNELS=numpy

Every (round, tree) runs in its own subprocess with ``PYTHONPATH`` set to the tree (``path:VAR=value`` adds
an environment variable), the trees interleaved round by round, so that a loaded machine inflates them
alike. A subprocess builds the recognizer (seed 0) on the library, runs every one of ``--trials`` sampled
scenarios once to warm the lazily compiled tables (untimed), then again timed: the median and mean CPU time
of the process per ``observe`` call (``time.process_time``, which the other jobs of a loaded machine inflate
less than wall time) and the wall mean. Printed per tree: those figures per round, their medians, the ratio
of medians to the first tree, and the largest difference of any goal posterior at any step from the first
tree's (0 or rounding: the same seeded results; larger: the draws changed) with the share of scenarios
whose final top-1 goal is the same, and a sha256 of every belief of the timed pass (P(goal) as float64 bytes, every
``info`` entry, the next symbols and actions, the explanations, the flags, P(finished)): the same hash as the first tree's
means the same beliefs bit for bit.

With ``--interleave N`` (for a loaded machine, whose load swings 1.5–2× between rounds), each tree instead gets one
long-lived worker process (built and warmed once), and the trees' timed passes alternate N times (A B, B A, A B, …),
each pass's median CPU ms kept: printed per tree, the median and quartiles of its passes and of the paired ratio to
the first tree (the pass of the same turn), which two trees under the same neighbours read alike. Between two passes
of one tree the other trees' passes run and fill the shared cache with their tables, so every pass starts cold: a
memory-bound step reads slower than alone in its process (and4 ``auto``: 2.8 against 1.5 ms a pass), and a change
that saves memory traffic reads a larger ratio (1.9 against 1.4): use it to tell trees apart on a busy machine, the
rounds for their cost. No posteriors are compared in that mode (run it without ``--interleave`` for them).

    python benchmarks/bench_filter_ab.py --library and4 --spec auto --trials 10 --interleave 20 \
        --tree old=/tmp/parc-main/src --tree new=src

With ``--exact`` (for a change of floats or draws: the accuracy, paired on the same scenarios), the exact
recognizer runs once on the same scenarios (with the first tree) and every tree gets the total variation of
its goal posterior to exact (mean over every step of every scenario, and the share of steps over .05), its
final top-1 against the true goal beside exact's, and the paired difference of the per-scenario mean TV
from the first tree (mean ± standard error over the scenarios).

    python benchmarks/bench_filter_ab.py --library exp2 --spec pf:1000 --trials 300 --rounds 1 --exact \
        --tree old=/tmp/parc-old/src --tree new=src

Libraries: a name or file (``parc.corpus.load_library``), or the generated curve of
``benchmarks/bench_scale.py`` (``o0.8``, ``o0.5``, ``paper27`` = ``paper-exp2 --seed 0`` with 27,064 states,
``or4``, ``and4``; the paper's noise).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

GENERATED = {
    "o0.8": {"order_probability": 0.8},
    "o0.5": {"order_probability": 0.5},
    "paper27": {},
    "or4": {"or_branching": 4},
    "and4": {"and_branching": 4},
}


def _library(name: str) -> Any:
    from parc.corpus.load import load_library

    if name in GENERATED:
        from parc.plan.noise import NoiseModel
        from parc.synth.generator import generate_preset

        noise = NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
        return generate_preset("paper-exp2", seed=0, **GENERATED[name]).with_noise(noise)  # type: ignore[arg-type]
    return load_library(name)


def _warmed(library: str, spec: str, trials: int) -> tuple[Any, list[Any], Any]:
    """The library, its ``trials`` sampled scenarios and the recognizer (seed 0), after one untimed pass over the
    scenarios (the tables fill) and, as for a long-lived user (and bench_scale.py), the exact recognizer's compiled
    step loaded (else a small library's exact step runs its numpy twin, the same floats at several times the cost)."""
    from parc.recognition import exact_kernel
    from parc.recognition.factory import create_recognizer
    from parc.synth.scenarios import sample_scenarios

    lib = _library(library)
    scen = sample_scenarios(lib, trials, seed=0)
    rec = create_recognizer(lib, spec, seed=0)
    _timed_pass(rec, scen)
    exact_kernel.load_in_background()
    exact_kernel.wait_loaded()
    return lib, scen, rec


def _timed_pass(rec: Any, scen: list[Any], seen: Callable[[int, Any], None] | None = None) -> list[float]:
    """One pass over the scenarios (``reset()`` before each): the CPU seconds of every ``observe`` call, and
    ``seen(scenario index, belief)`` after each, outside the timing."""
    cpu: list[float] = []
    for i, s in enumerate(scen):
        rec.reset()
        for sym in s.observed:
            c = time.process_time()
            b = rec.observe(sym)
            cpu.append(time.process_time() - c)
            if seen is not None:
                seen(i, b)
    return cpu


def child(library: str, spec: str, trials: int, out: Path) -> None:
    lib, scen, rec = _warmed(library, spec, trials)
    post: list[list[list[float]]] = [[] for _ in scen]
    digest = hashlib.sha256()

    def seen(i: int, b: Any) -> None:
        post[i].append(list(b.probabilities))
        _digest(digest, b)

    w0 = time.perf_counter()
    cpu = _timed_pass(rec, scen, seen)
    wall = time.perf_counter() - w0
    res = {
        "cpu_median_ms": 1000 * statistics.median(cpu),
        "cpu_mean_ms": 1000 * statistics.fmean(cpu),
        "wall_mean_ms": 1000 * wall / max(1, len(cpu)),
        "n_obs": len(cpu),
        "posteriors": post,
        "beliefs_sha256": digest.hexdigest(),
        "truth": [list(lib.goals).index(s.goal) for s in scen],
    }
    out.write_text(json.dumps(res))


def worker(library: str, spec: str, trials: int) -> None:
    """``--interleave``'s worker (one long-lived process per tree): build, warm the tables with two passes (the
    exact recognizer's compiled step loaded between them), print ``ready``, then for each line read from stdin run
    one timed pass of the scenarios and print ``[median, mean]`` CPU ms per observation as JSON."""
    _, scen, rec = _warmed(library, spec, trials)
    _timed_pass(rec, scen)
    print("ready", flush=True)
    for _ in sys.stdin:
        cpu = _timed_pass(rec, scen)
        print(json.dumps([1000 * statistics.median(cpu), 1000 * statistics.fmean(cpu)]), flush=True)


def _quartiles(x: list[float]) -> str:
    if len(x) < 2:
        return f"{x[0]:.3f}" if x else "–"
    q1, q2, q3 = statistics.quantiles(x, n=4)
    return f"{q2:.3f} [{q1:.3f}, {q3:.3f}]"


def interleave(args: argparse.Namespace, parsed: list[tuple[str, str, dict[str, str]]]) -> None:
    """``--interleave N``: one worker per tree, the trees' timed passes alternated (A B, B A, A B, …) N times, so
    that two trees run under nearly the same load; per tree the median [quartiles] of its passes' median CPU ms, and
    the paired ratio (the first tree's pass over this tree's pass of the same turn) as median [quartiles]."""
    procs: dict[str, subprocess.Popen[str]] = {}
    for label, path, env in parsed:
        cmd = [sys.executable, __file__, "--worker", args.library, args.spec, str(args.trials)]
        procs[label] = subprocess.Popen(
            cmd, env={**os.environ, "PYTHONPATH": path, **env}, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
    labels = [label for label, _, _ in parsed]
    per: dict[str, list[float]] = {label: [] for label in labels}
    try:
        for label in labels:
            p = procs[label]
            assert p.stdout is not None
            line = p.stdout.readline().strip()
            if line != "ready":
                sys.exit(f"bench_filter_ab: the worker of tree {label} did not start (read {line!r})")
        for i in range(args.interleave):
            for label in labels if i % 2 == 0 else labels[::-1]:
                p = procs[label]
                assert p.stdin is not None and p.stdout is not None
                p.stdin.write("pass\n")
                p.stdin.flush()
                per[label].append(json.loads(p.stdout.readline())[0])
    finally:
        for p in procs.values():
            if p.stdin is not None:
                p.stdin.close()
            p.wait()
    base = labels[0]
    print(
        f"\n{args.spec} on {args.library}, {args.trials} scenarios, {args.interleave} interleaved passes per tree "
        "(CPU ms/obs: each pass's median)"
    )
    print(f"| tree | passes: median [q1, q3] | paired ratio {base} / tree: median [q1, q3] |")
    print("| --- | --- | --- |")
    for label in labels:
        ratios = [a / b for a, b in zip(per[base], per[label], strict=True) if b > 0]
        print(f"| {label} | {_quartiles(per[label])} | {_quartiles(ratios)} |")


def _digest(h: Any, b: Any) -> None:
    """Add everything a belief says to the hash ``h``: P(goal) as float64 bytes, then the text of every ``info``
    entry, the next symbols and actions, the explanations and P(finished) (``repr``: the shortest text that reads
    back as the same float), so that two trees' hashes are equal only if every belief is equal bit for bit."""
    h.update(struct.pack(f"{len(b.probabilities)}d", *b.probabilities))
    h.update(repr(sorted(b.info.items())).encode())
    for name in ("next_symbols", "next_actions", "explanations", "flags", "p_finished"):
        h.update(repr(getattr(b, name, None)).encode())


def _top(p: list[float]) -> int:
    return max(range(len(p)), key=p.__getitem__)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--library", default="exp2")
    ap.add_argument("--spec", default="pf:1000")
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--tree", action="append", default=[], help="LABEL=PATH[:VAR=VALUE...] (repeatable)")
    ap.add_argument("--exact", action="store_true", help="also the accuracy against the exact recognizer")
    ap.add_argument(
        "--interleave",
        type=int,
        default=0,
        metavar="N",
        help="instead of rounds: one long-lived worker per tree, N timed passes each, alternated (paired ratios)",
    )
    ap.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    ap.add_argument("--worker", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        lib_name, spec, n = args.worker
        worker(lib_name, spec, int(n))
        return
    if args.child:
        lib, spec, trials, out = args.child
        child(lib, spec, int(trials), Path(out))
        return
    trees = args.tree or [f"this={Path(__file__).resolve().parents[1] / 'src'}"]
    parsed: list[tuple[str, str, dict[str, str]]] = []
    for t in trees:
        label, _, rest = t.partition("=")
        path, *env = rest.split(":")
        parsed.append((label, str(Path(path).resolve()), dict(e.split("=", 1) for e in env)))
    results: dict[str, list[dict[str, Any]]] = {label: [] for label, _, _ in parsed}
    from _machine import describe

    print(f"# machine: {describe()}", flush=True)
    if args.interleave > 0:
        interleave(args, parsed)
        return
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for label, path, env in parsed:
                out = Path(tmp) / f"{label}-{r}.json"
                e = {**os.environ, "PYTHONPATH": path, **env}
                cmd = [sys.executable, __file__, "--child", args.library, args.spec, str(args.trials), str(out)]
                subprocess.run(cmd, env=e, check=True)
                res = json.loads(out.read_text())
                results[label].append(res)
                print(
                    f"round {r + 1} {label:8s} cpu median {res['cpu_median_ms']:.3f} ms, mean {res['cpu_mean_ms']:.3f}, "
                    f"wall mean {res['wall_mean_ms']:.3f} ({res['n_obs']} obs; load {os.getloadavg()[0]:.1f})",
                    flush=True,
                )
        exact = None
        if args.exact:
            _, path, env = parsed[0]
            out = Path(tmp) / "exact.json"
            cmd = [sys.executable, __file__, "--child", args.library, "exact", str(args.trials), str(out)]
            subprocess.run(cmd, env={**os.environ, "PYTHONPATH": path, **env}, check=True)
            exact = json.loads(out.read_text())
    base_label = parsed[0][0]
    base_med = statistics.median(x["cpu_median_ms"] for x in results[base_label])
    base_post = results[base_label][0]["posteriors"]
    print(
        f"\n{args.spec} on {args.library}, {args.trials} scenarios, {args.rounds} rounds (CPU ms/obs, median of rounds)"
    )
    print(
        "| tree | CPU ms/obs per round | median | × vs "
        + base_label
        + " | max abs diff of P(goal) | same final top-1 | every belief (sha256) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for label, _, _ in parsed:
        meds = [x["cpu_median_ms"] for x in results[label]]
        med = statistics.median(meds)
        post = results[label][0]["posteriors"]
        diff = max(
            (
                abs(a - b)
                for x, y in zip(base_post, post, strict=True)
                for p, q in zip(x, y, strict=True)
                for a, b in zip(p, q, strict=True)
            ),
            default=0.0,
        )
        same = sum(_top(x[-1]) == _top(y[-1]) for x, y in zip(base_post, post, strict=True) if x)
        n = sum(1 for x in base_post if x)
        hashes = {x["beliefs_sha256"] for x in results[label]}
        digest = hashes.pop()[:16] if len(hashes) == 1 else "differs between rounds"
        if label != base_label and digest == results[base_label][0]["beliefs_sha256"][:16]:
            digest += f" (= {base_label})"
        print(
            f"| {label} | {' / '.join(f'{m:.2f}' for m in meds)} | {med:.2f} | {base_med / med:.2f} | {diff:.2g} | "
            f"{same}/{n} | {digest} |"
        )

    if exact is not None:
        _accuracy(exact, {label: results[label][0] for label, _, _ in parsed}, base_label)


def _tv(p: list[float], q: list[float]) -> float:
    return 0.5 * sum(abs(a - b) for a, b in zip(p, q, strict=True))


def _accuracy(exact: dict[str, Any], runs: dict[str, dict[str, Any]], base_label: str) -> None:
    """The accuracy table of ``--exact``: TV to exact, final top-1, paired against the first tree."""
    ex, truth = exact["posteriors"], exact["truth"]
    scored = [i for i, x in enumerate(ex) if x]
    ex_top = statistics.fmean(_top(ex[i][-1]) == truth[i] for i in scored)
    per: dict[str, list[float]] = {}
    print(f"\naccuracy against exact, {len(scored)} scenarios (exact's final top-1 {ex_top:.3f})")
    print(
        "| tree | mean TV to exact | steps with TV > .05 | final top-1 | final top-1 = exact's | paired Δ mean TV vs "
        + base_label
        + " | paired Δ final top-1 |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    hit: dict[str, list[float]] = {}
    for label, res in runs.items():
        post = res["posteriors"]
        tvs = [[_tv(p, q) for p, q in zip(post[i], ex[i], strict=True)] for i in scored]
        per[label] = [statistics.fmean(t) for t in tvs]
        flat = [x for t in tvs for x in t]
        hit[label] = [float(_top(post[i][-1]) == truth[i]) for i in scored]
        agree = statistics.fmean(_top(post[i][-1]) == _top(ex[i][-1]) for i in scored)
        d = [a - b for a, b in zip(per[label], per[base_label], strict=True)]
        h = [a - b for a, b in zip(hit[label], hit[base_label], strict=True)]
        print(
            f"| {label} | {statistics.fmean(flat):.4f} | {sum(x > 0.05 for x in flat) / len(flat):.3f} | "
            f"{statistics.fmean(hit[label]):.3f} | {agree:.3f} | {statistics.fmean(d):+.4f} ± {_se(d):.4f} | "
            f"{statistics.fmean(h):+.3f} ± {_se(h):.3f} |"
        )


def _se(d: list[float]) -> float:
    return statistics.stdev(d) / len(d) ** 0.5 if len(d) > 1 else 0.0


if __name__ == "__main__":
    main()
