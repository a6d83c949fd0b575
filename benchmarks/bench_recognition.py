"""Goal recognition benchmark: time per observation, memory, and accuracy next to it.

    python benchmarks/bench_recognition.py                      # the figures of docs/benchmarks.md
    python benchmarks/bench_recognition.py --trials 50 --long 5000   # a quick look

For each library (default: ``exp2``, the authors' experiment-2 file in its 5-action form, and the
``paper-exp2`` generator preset) and each noise setting (``clean``; ``paper`` = 30 % mislabeled, 5 %
missing, 5 % extraneous), it samples ``--trials`` scenarios with a fixed seed
(:func:`parc.synth.scenarios.sample_scenarios`) and runs the exact recognizer and the particle filter at
1,000 and 10,000 particles, with the paper's bootstrap proposal and the fully adapted one
(``pf:N:bootstrap``, ``pf:N:adapted``; ``pf:N`` alone uses the library default), on the same scenarios, reporting:

- time per observation (median and 95th percentile of every ``observe`` call; the recognizers are
  built once per library and noise, so the particle filter's lazily compiled tables warm up during the
  first scenarios) and the construction time;
- final top-1 accuracy (top goal after the last observation = true goal; ties broken towards the goal
  listed first, as ``GoalBelief.top_goal``), per-step top-1 (mean over every observation of every
  scenario), "true goal ranked first at least once" by step 3, 6 and by the end (how the authors scored
  their 70 %), and the next-action top-3 hit rate (the true action behind the next observation is among
  the three predicted next actions);
- peak traced memory (``tracemalloc``) of building a recognizer and running 30 scenarios;
- the spread of the particle filters' final top-1 over ``--seed-spread`` seeds, with their mean
  total-variation distance to the exact final posterior;
- memory flatness: resident memory (``/proc/self/statm``) along a stream of ``--long`` observations
  (scenarios concatenated, recognizers in ``sequential_goals`` mode, never reset).
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from parc.corpus import load_library
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel
from parc.recognition import ExactRecognizer, GoalRecognizer, recognize
from parc.recognition.factory import create_recognizer
from parc.synth.scenarios import Scenario, sample_scenarios

NOISE = {"clean": NoiseModel(), "paper": NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)}


STRATIFIED = True  # --iid sets False: the particle filters draw independently (the authors' scheme)


def make(kind: str, lib: PlanLibrary, seed: int, *, sequential: bool = False) -> GoalRecognizer:
    """A recognizer from a spec of :mod:`parc.recognition.factory` (``exact``, ``auto``, ``pf:N[:proposal]``)."""
    extra: dict[str, Any] = {} if STRATIFIED or not kind.startswith("pf") else {"stratified": False}
    return create_recognizer(lib, kind, seed=seed, sequential_goals=sequential, **extra)


# -- studies (--study): accuracy of the filter against the exact recognizer, the auto bound ---------------
#: generated libraries for the TV study: (label, generate_library parameters); plans of 25 actions, so
#: traces of ~30 observations; reachable states from ~400 to ~90k (counted by the study)
TV_LIBRARIES: list[tuple[str, dict[str, Any]]] = [
    (
        "d3-ab22-s0",
        {"n_actions": 8, "n_goals": 4, "depth": 3, "and_branching": 22, "order_probability": 0.9, "seed": 0},
    ),
    ("d4-ab5-o90-s2", {"n_actions": 8, "n_goals": 5, "and_branching": 5, "order_probability": 0.9, "seed": 2}),
    ("d4-ab5-o85-s1", {"n_actions": 8, "n_goals": 5, "and_branching": 5, "order_probability": 0.85, "seed": 1}),
    ("d4-ab5-o80-s1-a6", {"n_actions": 6, "n_goals": 3, "and_branching": 5, "order_probability": 0.8, "seed": 1}),
    ("d4-ab5-o90-s0", {"n_actions": 8, "n_goals": 5, "and_branching": 5, "order_probability": 0.9, "seed": 0}),
    ("d4-ab5-o85-s0", {"n_actions": 8, "n_goals": 5, "and_branching": 5, "order_probability": 0.85, "seed": 0}),
    ("d4-ab5-o70-s1", {"n_actions": 8, "n_goals": 5, "and_branching": 5, "order_probability": 0.7, "seed": 1}),
    ("d4-ab5-o60-s1-a10", {"n_actions": 10, "n_goals": 5, "and_branching": 5, "order_probability": 0.6, "seed": 1}),
    ("d4-ab5-o70-s0", {"n_actions": 8, "n_goals": 5, "and_branching": 5, "order_probability": 0.7, "seed": 0}),
]
#: noise settings of the TV study: high extraneous rates (the issue's real-data setting first)
TV_NOISE: dict[str, NoiseModel] = {
    "m.04,s.02,x.19": NoiseModel(mislabeled=0.04, missing=0.02, extraneous=0.19),
    "m.10,s.10,x.20": NoiseModel(mislabeled=0.1, missing=0.1, extraneous=0.2),
    "m.30,s.05,x.05": NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05),
}


def tv_study(specs: list[str], trials: int, seeds: int, seed: int, max_states: int) -> list[dict[str, Any]]:
    """Largest and mean total variation to the exact posterior, over every step of ``trials`` traces x
    ``seeds`` filter seeds, per generated library x noise setting x recognizer spec."""
    from parc.plan.execution import ExecutionModel
    from parc.recognition.exact import count_states
    from parc.synth.generator import generate_library

    rows = []
    for label, params in TV_LIBRARIES:
        for nlabel, nm in TV_NOISE.items():
            lib = generate_library(noise=nm, name=label, **params)
            n_states = count_states(ExecutionModel(lib), max_states)
            t0 = time.perf_counter()
            ex = ExactRecognizer(lib, max_states=max_states)
            scen = sample_scenarios(lib, trials, seed=seed)
            ref = [[b.probabilities for b in recognize(ex, s.observed)] for s in scen]
            ex_s = time.perf_counter() - t0
            for spec in specs:
                tvs: list[float] = []
                t1 = time.perf_counter()
                for k in range(seeds):
                    rec = make(spec, lib, seed + k)
                    for s, r in zip(scen, ref, strict=True):
                        got = recognize(rec, s.observed)
                        tvs += [
                            0.5 * float(np.abs(np.subtract(b.probabilities, q)).sum())
                            for b, q in zip(got, r, strict=True)
                        ]
                row = {
                    "library": label,
                    "states": n_states,
                    "noise": nlabel,
                    "recognizer": spec,
                    "obs": statistics.mean(len(s.observed) for s in scen),
                    "max_tv": max(tvs),
                    "mean_tv": float(np.mean(tvs)),
                    "p99_tv": float(np.quantile(tvs, 0.99)),
                    "s": time.perf_counter() - t1,
                    "exact_s": ex_s,
                }
                rows.append(row)
                print(
                    f"| {label} | {n_states} | {nlabel} | {spec} | {row['obs']:.1f} | {row['max_tv']:.4f} | "
                    f"{row['p99_tv']:.4f} | {row['mean_tv']:.5f} | {row['s']:.1f} |"
                )
                sys.stdout.flush()
    return rows


def auto_bound_study(seed: int, trials: int) -> list[dict[str, Any]]:
    """Set-up time and ms per observation of the exact recognizer and of pf:1000 (default filter) on
    libraries of growing reachable state spaces: where exact stops being the cheaper choice."""
    from parc.plan.execution import ExecutionModel
    from parc.recognition.exact import count_states
    from parc.synth.generator import generate_library

    rows = []
    nm = NoiseModel(mislabeled=0.1, missing=0.05, extraneous=0.1)
    for label, params in TV_LIBRARIES:
        lib = generate_library(noise=nm, name=label, **params)
        n_states = count_states(ExecutionModel(lib), 500_000)
        scen = sample_scenarios(lib, trials, seed=seed)
        row: dict[str, Any] = {"library": label, "states": n_states}
        for spec in ("exact:max_states=500000", "pf:1000"):
            t0 = time.perf_counter()
            rec = make(spec, lib, seed)
            build = time.perf_counter() - t0
            times = []
            for s in scen:
                rec.reset()
                for o in s.observed:
                    t = time.perf_counter()
                    rec.observe(o)
                    times.append(time.perf_counter() - t)
            key = spec.split(":")[0]
            row[f"{key}_build_s"] = build
            row[f"{key}_ms"] = 1000 * statistics.median(times)
            row[f"{key}_mean_ms"] = 1000 * statistics.mean(times)
        rows.append(row)
        print(
            f"| {label} | {n_states} | {row['exact_build_s']:.2f} | {row['exact_ms']:.3f} | {row['exact_mean_ms']:.3f} | "
            f"{row['pf_build_s']:.2f} | {row['pf_ms']:.3f} | {row['pf_mean_ms']:.3f} |"
        )
        sys.stdout.flush()
    return rows


def _study_libraries(generated: bool) -> list[tuple[str, str, PlanLibrary]]:
    """(name, noise label, library): every shipped example and preset with its own noise and the paper's;
    with ``generated``, the TV study's generated libraries above the auto bound instead (where ``auto``
    runs the particle filter), with each TV noise setting."""
    from parc.plan.examples import list_examples

    from parc.plan.execution import ExecutionModel
    from parc.recognition.auto import AUTO_MAX_STATES
    from parc.recognition.exact import count_states
    from parc.synth.generator import generate_library

    out: list[tuple[str, str, PlanLibrary]] = []
    if not generated:
        for name in list_examples():
            base = load_library(name)
            out += [(name, "library", base), (name, "paper", base.with_noise(NOISE["paper"]))]
        return out
    for label, params in TV_LIBRARIES:
        for nlabel, nm in TV_NOISE.items():
            lib = generate_library(noise=nm, name=label, **params)
            if count_states(ExecutionModel(lib), 500_000) > AUTO_MAX_STATES:
                out.append((label, nlabel, lib))
    return out


def default_vs_exact_study(trials: int, seed: int, seeds: int, generated: bool = False) -> list[dict[str, Any]]:
    """Final top-1 of the default recognizer (``auto``) and of the default filter (``pf:1000``) against
    the exact recognizer's, on every shipped example and generator preset (each with its own noise and
    with the paper's), where exact runs; ``generated``: on the generated libraries above the auto bound."""
    from parc.errors import StateSpaceTooLarge

    rows = []
    for name, nlabel, lib in _study_libraries(generated):
        try:
            ex = ExactRecognizer(lib, max_states=500_000)
        except StateSpaceTooLarge:
            print(f"| {name} | {nlabel} | exact does not run | | | |")
            continue
        scen = sample_scenarios(lib, trials, seed=seed)
        fin = [recognize(ex, s.observed)[-1] if s.observed else ex.belief for s in scen]
        ex_top1 = float(np.mean([b.top_goal == s.goal for b, s in zip(fin, scen, strict=True)]))
        row: dict[str, Any] = {"library": name, "noise": nlabel, "states": ex.n_reachable, "exact": ex_top1}
        for spec in ("auto", "pf:1000"):
            if generated and spec == "pf:1000":  # auto is pf:1000 there
                row[spec], row[spec + "_maxdiff"], row[spec + "_agree"] = (
                    row["auto"],
                    row["auto_maxdiff"],
                    row["auto_agree"],
                )
                continue
            accs, agree = [], []
            for k in range(seeds):
                rec = make(spec, lib, seed + k)
                got = [recognize(rec, s.observed)[-1] if s.observed else rec.belief for s in scen]
                accs.append(float(np.mean([b.top_goal == s.goal for b, s in zip(got, scen, strict=True)])))
                agree.append(float(np.mean([b.top_goal == e.top_goal for b, e in zip(got, fin, strict=True)])))
            row[spec] = float(np.mean(accs))
            row[spec + "_maxdiff"] = max(abs(a - ex_top1) for a in accs)
            row[spec + "_agree"] = min(agree)
        rows.append(row)
        print(
            f"| {name} | {nlabel} | {row['states']} | {ex_top1:.3f} | {row['auto']:.3f} | "
            f"{row['pf:1000']:.3f} | {row['pf:1000_maxdiff']:.3f} | {row['pf:1000_agree']:.3f} |"
        )
        sys.stdout.flush()
    return rows


def run_study(args: argparse.Namespace) -> int:
    if args.study == "tv":
        specs = [k.strip() for k in args.recognizers.split(",") if k.strip()]
        print("| library | reachable states | noise | recognizer | obs/trace | max TV | p99 TV | mean TV | s |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        rows = tv_study(specs, args.trials, args.seed_spread, args.seed, 500_000)
    elif args.study == "auto-bound":
        print(
            "| library | reachable states | exact build s | exact median ms | exact mean ms | pf:1000 build s | "
            "pf median ms | pf mean ms |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        rows = auto_bound_study(args.seed, args.trials)
    else:
        print(
            "| library | noise | reachable states | exact final top-1 | auto | pf:1000 | pf max abs diff | "
            "pf top goal = exact's (worst seed) |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        rows = default_vs_exact_study(args.trials, args.seed, args.seed_spread, args.generated)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1), encoding="utf-8")
    return 0


def next_truths(s: Scenario) -> list[str | None]:
    """For each observation, the true action behind the *next* observation (None after the last)."""
    behind: list[str | None] = []
    steps = s.steps
    for k, st in enumerate(steps):
        if st.observed is None:
            continue
        if st.noise == "extraneous":  # the pending action: the next step that performs one
            nxt = next((x.action for x in steps[k + 1 :] if x.action is not None), None)
            behind.append(nxt)
        else:
            behind.append(st.action)
    return [*behind[1:], None]


def run_accuracy(kind: str, lib: PlanLibrary, scenarios: list[Scenario], seed: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    rec = make(kind, lib, seed)
    build_s = time.perf_counter() - t0
    times: list[float] = []
    final = per_step = steps = 0
    first_by = {3: 0, 6: 0, "end": 0}
    hit = hit_n = 0
    for s in scenarios:
        rec.reset()
        truths = next_truths(s)
        ever: int | None = None
        b = rec.belief
        for t, (o, nxt) in enumerate(zip(s.observed, truths, strict=True), start=1):
            t1 = time.perf_counter()
            b = rec.observe(o)
            times.append(time.perf_counter() - t1)
            top = b.top_goal == s.goal
            per_step += top
            steps += 1
            if top and ever is None:
                ever = t
            if nxt is not None:
                hit_n += 1
                hit += any(a == nxt for a, _ in b.next_actions[:3])
        final += b.top_goal == s.goal
        for k in (3, 6):
            first_by[k] += ever is not None and ever <= k
        first_by["end"] += ever is not None
    n = len(scenarios)
    return {
        "recognizer": kind,
        "build_s": build_s,
        "median_ms": 1e3 * statistics.median(times),
        "p95_ms": 1e3 * float(np.percentile(times, 95)),
        "final_top1": final / n,
        "per_step_top1": per_step / max(1, steps),
        "first_by_3": first_by[3] / n,
        "first_by_6": first_by[6] / n,
        "first_ever": first_by["end"] / n,
        "next3": hit / max(1, hit_n),
        "n_observations": steps,
    }


def seed_spread(kind: str, lib: PlanLibrary, scenarios: list[Scenario], seeds: list[int]) -> dict[str, Any]:
    """Final top-1 of a particle filter over several seeds, and its mean total-variation gap to the exact
    final posterior (same scenarios)."""
    ex = ExactRecognizer(lib)
    ref = []
    for s in scenarios:
        ex.reset()
        b = ex.belief
        for o in s.observed:
            b = ex.observe(o)
        ref.append(b.probabilities)
    accs, tvs = [], []
    for seed in seeds:
        rec = make(kind, lib, seed)
        ok, tv = 0, 0.0
        for s, r in zip(scenarios, ref, strict=True):
            rec.reset()
            b = rec.belief
            for o in s.observed:
                b = rec.observe(o)
            ok += b.top_goal == s.goal
            tv += 0.5 * float(np.abs(np.subtract(b.probabilities, r)).sum())
        accs.append(ok / len(scenarios))
        tvs.append(tv / len(scenarios))
    return {
        "recognizer": kind,
        "seeds": f"{seeds[0]}..{seeds[-1]}",
        "mean": statistics.mean(accs),
        "min": min(accs),
        "max": max(accs),
        "tv": statistics.mean(tvs),
    }


def peak_memory(kind: str, lib: PlanLibrary, scenarios: list[Scenario], seed: int) -> float:
    gc.collect()
    tracemalloc.start()
    rec = make(kind, lib, seed)
    for s in scenarios:
        rec.reset()
        for o in s.observed:
            rec.observe(o)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del rec
    return peak / 2**20


def rss_mb() -> float:
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return float("nan")
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def flatness(kind: str, lib: PlanLibrary, n_obs: int, seed: int) -> list[tuple[int, float, float]]:
    """(observations so far, resident MB, mean ms per observation since the last checkpoint)."""
    stream: list[str] = []
    k = 0
    while len(stream) < n_obs:
        stream += [o for s in sample_scenarios(lib, 200, seed=seed + k) for o in s.observed]
        k += 1
    stream = stream[:n_obs]
    rec = make(kind, lib, seed, sequential=True)
    marks = sorted({min(n_obs, m) for m in (1_000, 10_000, 25_000, 50_000, 75_000, n_obs)})
    out: list[tuple[int, float, float]] = []
    last, t_last = 0, time.perf_counter()
    for m in marks:
        for o in stream[last:m]:
            rec.observe(o)
        now = time.perf_counter()
        gc.collect()
        out.append((m, rss_mb(), 1e3 * (now - t_last) / max(1, m - last)))
        last, t_last = m, time.perf_counter()
    return out


def table(rows: list[dict[str, Any]], cols: list[tuple[str, str, Callable[[Any], str]]]) -> str:
    head = "| " + " | ".join(c[0] for c in cols) + " |"
    sep = "| " + " | ".join("---" for _ in cols) + " |"
    body = ["| " + " | ".join(f(r[k]) for _, k, f in cols) + " |" for r in rows]
    return "\n".join([head, sep, *body])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--libraries", default="exp2,paper-exp2", help="comma-separated library names or files")
    ap.add_argument(
        "--recognizers",
        default="exact,pf:1000:bootstrap,pf:10000:bootstrap,pf:1000:adapted,pf:10000:adapted",
        help="comma-separated: exact, pf:N (default proposal) or pf:N:bootstrap / pf:N:adapted",
    )
    ap.add_argument("--trials", type=int, default=300, help="scenarios per library and noise setting (300)")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--long", type=int, default=100_000, help="observations of the memory-flatness stream")
    ap.add_argument("--seed-spread", type=int, default=5, help="particle-filter seeds for the spread table (5)")
    ap.add_argument("--iid", action="store_true", help="particle filters with stratified=False (independent draws)")
    ap.add_argument("--json", type=Path, help="also write every figure to this JSON file")
    ap.add_argument(
        "--study",
        choices=("tv", "auto-bound", "default-vs-exact"),
        help="instead of the main tables: tv (filter vs exact over generated libraries x noise, long traces; "
        "--recognizers, --trials traces, --seed-spread seeds), auto-bound (exact vs pf:1000 cost by state count), "
        "default-vs-exact (final top-1 of auto and pf:1000 vs exact on every shipped library)",
    )
    ap.add_argument(
        "--generated", action="store_true", help="default-vs-exact: the generated libraries above the auto bound"
    )
    args = ap.parse_args(argv)
    if args.study:
        global STRATIFIED
        STRATIFIED = not args.iid
        return run_study(args)
    kinds = [k.strip() for k in args.recognizers.split(",") if k.strip()]
    STRATIFIED = not args.iid
    print(f"# bench_recognition  python {platform.python_version()}  numpy {np.__version__}  {platform.machine()}")
    print(f"# command: {' '.join([Path(sys.argv[0]).as_posix(), *(argv if argv is not None else sys.argv[1:])])}")
    results: dict[str, Any] = {"args": {k: str(v) for k, v in vars(args).items()}, "libraries": {}}
    fmt3: Callable[[Any], str] = lambda v: f"{v:.3f}"  # noqa: E731
    fmt2: Callable[[Any], str] = lambda v: f"{v:.2f}"  # noqa: E731
    for name in [x.strip() for x in args.libraries.split(",") if x.strip()]:
        base = load_library(name)
        res: dict[str, Any] = {}
        for noise, nm in NOISE.items():
            lib = base.with_noise(nm)
            scenarios = sample_scenarios(lib, args.trials, seed=args.seed)
            rows = [run_accuracy(k, lib, scenarios, args.seed) for k in kinds]
            for r in rows:
                r["peak_mb"] = peak_memory(r["recognizer"], lib, scenarios[:30], args.seed)
            res[noise] = rows
            mean_len = statistics.mean(len(s.observed) for s in scenarios)
            print(f"\n## {name}, noise {noise} ({nm.describe()}), {args.trials} scenarios, {mean_len:.1f} obs each")
            print(
                table(
                    rows,
                    [
                        ("recognizer", "recognizer", str),
                        ("median ms/obs", "median_ms", fmt3),
                        ("p95 ms/obs", "p95_ms", fmt3),
                        ("build s", "build_s", fmt2),
                        ("peak MB", "peak_mb", fmt2),
                        ("final top-1", "final_top1", fmt3),
                        ("per-step top-1", "per_step_top1", fmt3),
                        ("first by 3", "first_by_3", fmt3),
                        ("first by 6", "first_by_6", fmt3),
                        ("first ever", "first_ever", fmt3),
                        ("next-action top-3", "next3", fmt3),
                    ],
                )
            )
            if args.seed_spread > 1 and "exact" in kinds:
                seeds = list(range(args.seed, args.seed + args.seed_spread))
                spread = [seed_spread(k, lib, scenarios, seeds) for k in kinds if k.startswith("pf:")]
                res[noise + "_seed_spread"] = spread
                print(f"\nparticle filters over {len(seeds)} seeds (same scenarios): final top-1, and mean TV to exact")
                print(
                    table(
                        spread,
                        [
                            ("recognizer", "recognizer", str),
                            ("seeds", "seeds", str),
                            ("final top-1 mean", "mean", fmt3),
                            ("min", "min", fmt3),
                            ("max", "max", fmt3),
                            ("final TV to exact", "tv", fmt3),
                        ],
                    )
                )
            sys.stdout.flush()
        if args.long > 0:
            lib = base  # the library's own noise (both examples carry the paper's)
            flat: dict[str, Any] = {}
            print(f"\n## {name}: memory along {args.long} observations (sequential goals, never reset)")
            print("| recognizer | observations | resident MB | ms/obs since last |\n| --- | --- | --- | --- |")
            for k in ("exact", "pf:1000", "pf:1000:bootstrap", "pf:1000:adapted"):
                if k not in kinds:
                    continue
                pts = flatness(k, lib, args.long, args.seed)
                flat[k] = pts
                for m, mb, ms in pts:
                    print(f"| {k} | {m} | {mb:.1f} | {ms:.3f} |")
                sys.stdout.flush()
            res["flatness"] = flat
        results["libraries"][name] = res
    if args.json:
        args.json.write_text(json.dumps(results, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
