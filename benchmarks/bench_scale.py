"""Recognition at scale (issue 21): ms per observation, memory and accuracy against the library's size.

    python benchmarks/bench_scale.py                          # the curve of docs/benchmarks.md (50 scenarios)
    python benchmarks/bench_scale.py --quick                  # 10 scenarios, no 1.2M-state library for exact
    python benchmarks/bench_scale.py --plot docs/img/scale.png --json parc-out/bench/scale.json
    python benchmarks/bench_scale.py --quick --library-seed 1   # held-out libraries: the same shapes, seed 1

Libraries: ``parc library generate --preset paper-exp2 --seed 0`` (``--library-seed N``: another seed, the
same shapes — held-out libraries whose state counts differ) with ``--order-probability 0.8``
(863 reachable states), ``0.5`` (5,241), nothing (27,064), ``--or 3`` (75,095: the curve's point near
10^5), ``--or 4`` (234,384) and ``--and 4`` (1,224,050), all with the paper's noise (30 % mislabeled, 5 % missing, 5 % extraneous), plus the real
Breakfast library of the shared data (``breakfast-train/breakfast.yaml``, its own fitted noise) where
present, and a KSCGR library (``kscgr/kscgr.yaml``, or any ``*.yaml`` in ``kscgr/``) where present (the
shared data of this repository has none: the row is skipped with a message). ``--trials`` scenarios per library are sampled with a fixed seed
(:func:`parc.synth.scenarios.sample_scenarios`).

Every (library, recognizer) pair runs in its own subprocess, so its peak resident memory
(``ru_maxrss``) is its own: build the recognizer, run every scenario once (warm-up, final posteriors A),
then again (timed: ``observe`` calls, median wall ms per observation and median CPU ms of the process,
which a loaded machine inflates less; final posteriors B). Reported: build
time, ms/obs (median of the timed pass), peak RSS in MB, final top-1 against the true goal, total
variation (TV) of the goal posterior to exact (mean over every observation of every scenario, and the
largest; and at each scenario's last observation, ``final``), ``agree`` = the share of scenarios whose final most
probable goal is exact's (the answer a user reads), the largest reported error bound (``info["error_bound"]``, bounded recognizers), and
``repro`` = the share of scenarios whose final posterior was identical in both passes (same seed,
``reset()`` between scenarios).

Exact is capped (``--exact-timeout`` seconds for its subprocess, ``--exact-mem-mb`` address space);
where it does not finish, TV is left out. ``--quick`` skips the eager exact recognizer on the
1.2M-state library (215 s, 5.4 GB in PARC 0.2) and runs in its place ``exact-canonical``
(``exact:symmetry=residual``: the eager exact step over the 298,414 canonical states, whose goal posteriors are
exact's to rounding, tested to 1e-12; 40 s of set-up and 2 GB there) as the reference of TV and top-1; it can also
be named in ``--recognizers``. ``exact`` is the eager exact step over every state (``exact:max_states=5000000``);
``exact-default`` is ``exact`` as a user calls it (its bound of 200,000 states; past it, over canonical states where
those fit: 50,816 at 234,384 states; refused at 1.2M, whose 298,414 canonical states do not).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

LIBRARIES: list[tuple[str, dict[str, Any]]] = [
    ("o0.8", {"order_probability": 0.8}),
    ("o0.5", {"order_probability": 0.5}),
    ("exp2", {}),
    ("or3", {"or_branching": 3}),
    ("or4", {"or_branching": 4}),
    ("and4", {"and_branching": 4}),
]
REFERENCE_CANONICAL = "exact-canonical"
EXACT_DEFAULT = "exact-default"
RECOGNIZERS = ["exact", EXACT_DEFAULT, "auto", "bounded", "pf:1000", "pf:1000:bootstrap", "pf:10000:bootstrap"]
BREAKFAST = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "breakfast-train" / "breakfast.yaml"
SHARED = Path("/work/shared/data/breakfast-train/breakfast.yaml")
KSCGR_DIRS = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "kscgr", Path("/work/shared/data/kscgr"))
REAL = ("breakfast", "kscgr")


def _real_path(label: str) -> Path | None:
    """The real library of ``label`` in the shared data, or None where it is missing."""
    if label == "breakfast":
        return next((p for p in (BREAKFAST, SHARED) if p.exists()), None)
    for d in KSCGR_DIRS:
        if (d / "kscgr.yaml").exists():
            return d / "kscgr.yaml"
        found = sorted(d.glob("*.yaml")) if d.is_dir() else []
        if found:
            return found[0]
    return None


def _library(label: str, library_seed: int = 0) -> Any:
    from parc.plan.io import read_library
    from parc.plan.noise import NoiseModel
    from parc.synth.generator import generate_preset

    if label in REAL:
        path = _real_path(label)
        assert path is not None, label
        return read_library(path)
    kw = dict(LIBRARIES)[label]
    return generate_preset("paper-exp2", seed=library_seed, **kw).with_noise(
        NoiseModel(mislabeled=0.3, missing=0.05, extraneous=0.05)
    )


def _spec(name: str) -> str:
    if name == "exact":
        return "exact:max_states=5000000"
    if name == EXACT_DEFAULT:  # exact's own bound: over canonical states past it, where they fit
        return "exact"
    if name == REFERENCE_CANONICAL:  # exact over canonical states: exact's posteriors to rounding (tested to 1e-12)
        return "exact:symmetry=residual:max_states=5000000"
    if name == "pruned":
        return "exact:pruned=true:threshold=1e-6:max_states=5000000"
    return "exact:lazy=true:threshold=1e-5" if name == "bounded" else name


def run_one(label: str, rec_name: str, trials: int, seed: int, library_seed: int = 0) -> dict[str, Any]:
    """Child process: one recognizer on one library."""
    import numpy as np

    from parc.recognition import exact_kernel
    from parc.recognition.factory import create_recognizer
    from parc.synth.scenarios import sample_scenarios

    lib = _library(label, library_seed)
    scen = sample_scenarios(lib, trials, seed=seed)
    t0 = time.perf_counter()
    rec = create_recognizer(lib, _spec(rec_name), seed=seed)
    build_s = time.perf_counter() - t0
    goals = list(lib.goals)
    passes: list[list[list[list[float]]]] = []
    times: list[float] = []
    cpu: list[float] = []
    bounds: list[float] = []
    discarded: list[float] = []
    methods: set[str] = set()
    for p in range(2):
        post: list[list[list[float]]] = []
        for s in scen:
            rec.reset()
            steps = []
            for sym in s.observed:
                t, c = time.perf_counter(), time.process_time()
                b = rec.observe(sym)
                if p == 1:
                    times.append(time.perf_counter() - t)
                    cpu.append(time.process_time() - c)
                steps.append(list(b.probabilities))
                if p == 1:
                    eb = b.info.get("error_bound")
                    if eb is not None:
                        bounds.append(float(eb))
                    dt = b.info.get("discarded_total")
                    if dt is not None:
                        discarded.append(float(dt))
                    m = b.info.get("auto_method") or b.info.get("auto")
                    if m:
                        th = b.info.get("threshold")
                        methods.add(str(m) if th is None else f"{m} {th:g}")
            post.append(steps)
        passes.append(post)
        if p == 0:  # a long-lived user: the exact recognizer's compiled step loaded (in the background) before the timed pass
            exact_kernel.load_in_background()
            exact_kernel.wait_loaded()
    a, bb = passes
    final = [steps[-1] if steps else [] for steps in bb]
    top1 = [bool(f) and goals[int(np.argmax(f))] == s.goal for f, s in zip(final, scen, strict=True)]
    repro = [x[-1:] == y[-1:] for x, y in zip(a, bb, strict=True)]
    return {
        "library": label,
        "recognizer": rec_name,
        "build_s": build_s,
        "ms_obs": 1000 * statistics.median(times) if times else float("nan"),
        "cpu_ms_obs": 1000 * statistics.median(cpu) if cpu else float("nan"),
        "n_obs": len(times),
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "top1": float(np.mean(top1)),
        "repro": float(np.mean(repro)),
        "max_bound": max(bounds) if bounds else None,
        "max_discarded": max(discarded) if discarded else None,
        "methods": sorted(methods),
        "posteriors": bb,
    }


def _child(args: argparse.Namespace) -> None:
    if args.mem_mb:
        lim = args.mem_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    out = run_one(args.one, args.recognizer, args.trials, args.seed, args.library_seed)
    print("RESULT " + json.dumps(out))


def _tv(p: list[float], q: list[float]) -> float:
    return 0.5 * sum(abs(x - y) for x, y in zip(p, q, strict=True))


def _argmax(p: list[float]) -> int:
    return max(range(len(p)), key=p.__getitem__)


def against_exact(post: list[list[list[float]]], exact: list[list[list[float]]]) -> dict[str, float]:
    """A recognizer's goal posteriors (per scenario, per observation) against exact's on the same scenarios:
    the total variation over every observation (``tv_mean``, ``tv_max``), at each scenario's last observation
    (``tv_final_mean``, ``tv_final_max``: the error a stream's answer ends with, larger than the mean where
    errors accumulate), and ``agree``, the share of scenarios whose final most probable goal is exact's (the
    answer a user reads; ``top1`` against the true goal can be equal while the answers differ)."""
    tvs = [_tv(p, q) for ps, qs in zip(post, exact, strict=True) for p, q in zip(ps, qs, strict=True)]
    ends = [(ps[-1], qs[-1]) for ps, qs in zip(post, exact, strict=True) if ps and qs]
    fin = [_tv(p, q) for p, q in ends]
    out = {"tv_mean": statistics.fmean(tvs), "tv_max": max(tvs)} if tvs else {}
    if ends:
        out["tv_final_mean"], out["tv_final_max"] = statistics.fmean(fin), max(fin)
        out["agree"] = sum(_argmax(p) == _argmax(q) for p, q in ends) / len(ends)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0, help="the scenarios' seed")
    ap.add_argument(
        "--library-seed",
        type=int,
        default=0,
        help="the generated libraries' seed (0: the issue's curve; others: held-out libraries of the same shapes)",
    )
    ap.add_argument("--quick", action="store_true", help="10 scenarios; eager exact skipped on the 1.2M library")
    ap.add_argument("--libraries", default=",".join([*(x for x, _ in LIBRARIES), *REAL]))
    ap.add_argument("--recognizers", default=",".join(RECOGNIZERS))
    ap.add_argument("--exact-timeout", type=float, default=900.0, help="seconds for exact's subprocess")
    ap.add_argument("--exact-mem-mb", type=int, default=8000, help="address-space cap of exact's subprocess")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds for any other subprocess")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--plot", type=Path, default=None, help="write the log-log plot (PNG) here")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--count", help=argparse.SUPPRESS)
    ap.add_argument("--recognizer", help=argparse.SUPPRESS)
    ap.add_argument("--mem-mb", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        _child(args)
        return
    if args.count:
        print("STATES " + json.dumps(_count_here(args.count, args.library_seed)))
        return
    trials = 10 if args.quick and args.trials == 50 else args.trials
    libs = [x for x in args.libraries.split(",") if x]
    for lab in REAL:
        if lab in libs and _real_path(lab) is None:
            where = "breakfast-train/breakfast.yaml" if lab == "breakfast" else "kscgr/*.yaml"
            print(f"{lab}: {where} not found in the shared data: skipped", file=sys.stderr)
            libs.remove(lab)
    recs = [x for x in args.recognizers.split(",") if x]
    from _machine import describe

    print(f"# machine: {describe()}")
    print(f"# load average at start: {os.getloadavg()}; {trials} scenarios per library", flush=True)
    rows: list[dict[str, Any]] = []
    for lab in libs:
        n_states = _count(lab, args.library_seed)
        exact_post = None
        for rn in recs:
            if rn == "exact" and args.quick and lab == "and4":
                rows.append({"library": lab, "recognizer": rn, "states": n_states, "skipped": "quick mode"})
                rn = REFERENCE_CANONICAL  # the reference for TV: the same posteriors to rounding, 40 s and 2 GB
            cmd = [sys.executable, __file__, "--one", lab, "--recognizer", rn, "--trials", str(trials)]
            cmd += ["--seed", str(args.seed), "--library-seed", str(args.library_seed)]
            tmo = args.timeout
            if rn in ("exact", EXACT_DEFAULT, REFERENCE_CANONICAL):
                cmd += ["--mem-mb", str(args.exact_mem_mb)]
                tmo = args.exact_timeout
            t0 = time.monotonic()
            try:
                cp = subprocess.run(cmd, capture_output=True, text=True, timeout=tmo, check=False)
            except subprocess.TimeoutExpired:
                rows.append({"library": lab, "recognizer": rn, "states": n_states, "skipped": f"> {tmo:g} s"})
                print(f"{lab:10s} {rn:20s} timed out after {tmo:g} s", flush=True)
                continue
            line = [x for x in cp.stdout.splitlines() if x.startswith("RESULT ")]
            if not line:
                why = (cp.stderr.strip().splitlines() or ["no output"])[-1][:120]
                rows.append({"library": lab, "recognizer": rn, "states": n_states, "skipped": why})
                print(f"{lab:10s} {rn:20s} failed: {why}", flush=True)
                continue
            r = json.loads(line[0][7:])
            r["states"] = n_states
            r["wall_s"] = time.monotonic() - t0
            post = r.pop("posteriors")
            if rn == "exact" or (rn == REFERENCE_CANONICAL and exact_post is None):
                exact_post = post
            if exact_post is not None:
                r.update(against_exact(post, exact_post))
                e_fin = [qs[-1] for qs in exact_post]
                r["top1_vs_exact"] = r["top1"] - _top1(e_fin, lab, trials, args.seed, args.library_seed)
            rows.append(r)
            print(_fmt(r), flush=True)
    print(f"# load average at end: {os.getloadavg()}")
    print()
    print(table(rows))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1))
    if args.plot:
        plot(rows, args.plot)


def _count(label: str, library_seed: int = 0) -> int | None:
    """The library's reachable states, counted in a child process: counting 10^6 states takes the counting
    process to ~800 MB, and a child started from it would report that as its own peak (``ru_maxrss`` survives
    the fork and the exec)."""
    known = {"o0.8": 863, "o0.5": 5241, "exp2": 27064, "or3": 75095, "or4": 234384, "and4": 1224050}
    if label in known and library_seed == 0:  # counted once (count_states: 17 s at 234k, minutes at 1.2M)
        return known[label]
    cmd = [sys.executable, __file__, "--count", label, "--library-seed", str(library_seed)]
    cp = subprocess.run(cmd, capture_output=True, text=True, check=False)
    line = [x for x in cp.stdout.splitlines() if x.startswith("STATES ")]
    return json.loads(line[0][7:]) if line else None


def _count_here(label: str, library_seed: int) -> int | None:
    from parc.errors import StateSpaceTooLarge
    from parc.plan.execution import ExecutionModel
    from parc.recognition.exact import count_states

    try:
        return count_states(ExecutionModel(_library(label, library_seed)), 2_000_000)
    except StateSpaceTooLarge:
        return None


def _top1(final: list[list[float]], label: str, trials: int, seed: int, library_seed: int = 0) -> float:
    from parc.synth.scenarios import sample_scenarios

    lib = _library(label, library_seed)
    scen = sample_scenarios(lib, trials, seed=seed)
    goals = list(lib.goals)
    hits = [
        bool(f) and goals[max(range(len(f)), key=f.__getitem__)] == s.goal for f, s in zip(final, scen, strict=True)
    ]
    return sum(hits) / len(hits)


def _fmt(r: dict[str, Any]) -> str:
    tv = f"TV {r['tv_mean']:.4f} (max {r['tv_max']:.3f})" if "tv_mean" in r else "TV -"
    if "agree" in r:
        tv += f" final {r['tv_final_mean']:.4f} (max {r['tv_final_max']:.3f}) agree {r['agree']:.2f}"
    bd = f" bound<= {r['max_bound']:.4f}" if r.get("max_bound") is not None else ""
    if r.get("max_discarded") is not None:
        bd += f" discarded<= {r['max_discarded']:.4f}"
    return (
        f"{r['library']:10s} {r['recognizer']:20s} {r['ms_obs']:9.3f} ms/obs (cpu {r.get('cpu_ms_obs', 0):.3f})  build {r['build_s']:7.2f} s  "
        f"{r['peak_mb']:7.0f} MB  top1 {r['top1']:.2f}  {tv}{bd}  repro {r['repro']:.2f} {','.join(r['methods'])}"
    )


def table(rows: list[dict[str, Any]]) -> str:
    recs = list(dict.fromkeys(r["recognizer"] for r in rows))
    libs = list(dict.fromkeys(r["library"] for r in rows))
    head = "| library (states) | " + " | ".join(f"`{x}`" for x in recs) + " |"
    out = [head, "| --- " * (len(recs) + 1) + "|"]
    for lab in libs:
        cells = []
        states = None
        for rn in recs:
            r = next((x for x in rows if x["library"] == lab and x["recognizer"] == rn), None)
            if r is None:
                cells.append("")
                continue
            states = r.get("states")
            if "skipped" in r:
                cells.append(f"— ({r['skipped']})")
                continue
            cpu = r.get("cpu_ms_obs")
            c = f"{r['ms_obs']:.2f} ms" + (f" (cpu {cpu:.2f})" if cpu == cpu and cpu is not None else "")
            c += f", {r['peak_mb']:.0f} MB, top-1 {r['top1']:.2f}"
            if "tv_mean" in r and rn not in ("exact", REFERENCE_CANONICAL):
                c += f", TV {r['tv_mean']:.3f}"
                if "agree" in r:
                    c += f" (final {r['tv_final_mean']:.3f}), agrees {r['agree']:.2f}"
            if r.get("max_bound") is not None:
                c += f", bound ≤ {r['max_bound']:.3f}"
            if r.get("max_discarded") is not None:
                c += f", discarded ≤ {r['max_discarded']:.3f}"
            if r.get("top1_vs_exact") is not None and rn not in ("exact", REFERENCE_CANONICAL):
                c += f" ({r['top1_vs_exact']:+.2f} vs exact)"
            if r["repro"] < 1:
                c += f", repro {r['repro']:.2f}"
            if rn == "auto" and r.get("methods"):
                c += f", ran {'/'.join(r['methods'])}"
            if rn in ("exact", REFERENCE_CANONICAL) or r["build_s"] > 1:
                c += f", build {r['build_s']:.1f} s"
            cells.append(c)
        st = f"{states:,}" if isinstance(states, int) else "?"
        out.append(f"| {lab} ({st}) | " + " | ".join(cells) + " |")
    return "\n".join(out)


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for rn in dict.fromkeys(r["recognizer"] for r in rows):
        pts = sorted(
            (r["states"], r.get("cpu_ms_obs", r["ms_obs"]))
            for r in rows
            if r["recognizer"] == rn and "skipped" not in r and r.get("states") and r["library"] not in REAL
        )
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=rn)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("reachable execution states")
    ax.set_ylabel("CPU ms per observation (median, warm)")
    ax.set_title("paper-exp2 family, paper noise")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
