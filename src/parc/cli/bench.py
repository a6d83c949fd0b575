"""``parc bench fig7 | accuracy | cost | ceiling``: the plan-recognition experiments (docs/bench.md).

Extra subcommands (the simulated-video experiments) are added by :mod:`parc.bench.video` when present.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from parc.cli._args import whole_number
from parc.errors import ConfigError

__all__ = ["register"]

_DEFAULTS: dict[str, dict[str, Any]] = {
    "fig7": {"recognizers": "pf:1000,exact", "trials": 100, "noise": ["clean", "paper"]},
    "accuracy": {"recognizers": "pf:1000,exact", "trials": 100, "noise": ["clean", "paper"]},
    "cost": {"recognizers": "pf:100,pf:1000,pf:10000,exact", "trials": 20, "noise": ["paper"]},
    "ceiling": {
        "recognizers": "pf:100,pf:300,pf:1000,pf:3000,pf:10000,exact",
        "trials": 100,
        "noise": ["clean", "paper"],
    },
}

_HELP = {
    "fig7": "average rank, top-1 and P(true goal) by observation and by scenario completion (paper Fig. 7)",
    "accuracy": "final / per-step top-1, ranked first by step k, next-action hit rates; noise and particle sweeps",
    "cost": "time per observation (median, p95, max), initialisation time, peak memory (Table I row)",
    "ceiling": "gap of each particle filter setting to the exact recognizer (accuracy, KL), smallest N within 1 point",
}


_positive_int = whole_number(1)


def _floats(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers (e.g. 0,0.1,0.2), found {text!r}") from err
    if not vals or any(not 0.0 <= v < 1.0 for v in vals):
        raise argparse.ArgumentTypeError(f"expected noise rates in [0, 1), found {text!r}")
    return vals


def _ints(text: str) -> list[int]:
    try:
        vals = [int(x) for x in text.replace("_", "").split(",") if x.strip()]
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated whole numbers (e.g. 50,100,1000), found {text!r}"
        ) from err
    if not vals or any(v < 1 for v in vals):
        raise argparse.ArgumentTypeError(f"expected positive particle counts, found {text!r}")
    return vals


def _add_common(p: argparse.ArgumentParser, name: str) -> None:
    d = _DEFAULTS[name]
    p.add_argument(
        "--library",
        action="append",
        metavar="L",
        help="plan library: exp2 (the authors' experiment-2 file, 5-action form), paper-exp2 (generator preset), "
        "another example name, or a file (.yaml, PARC-PR .txt); repeat for several (default: exp2)",
    )
    p.add_argument(
        "--trials", type=_positive_int, default=d["trials"], help=f"scenarios per setting (default {d['trials']})"
    )
    p.add_argument(
        "--recognizers",
        default=d["recognizers"],
        metavar="SPECS",
        help="comma-separated: pf:N (particle filter, N particles), exact, or module:factory; options as "
        f":key=value, e.g. pf:1000:budget_ms=2 (default {d['recognizers']})",
    )
    p.add_argument(
        "--noise",
        action="append",
        metavar="N",
        help="noise condition, repeatable: clean, paper (30%% mislabeled, 5%% missing, 5%% extraneous), library "
        f"(the library's own), or mislabeled=R,missing=R,extraneous=R (default: {' and '.join(d['noise'])})",
    )
    p.add_argument("--seed", type=int, default=0, help="experiment seed (default 0); same seed, same numbers")
    p.add_argument("--out", type=Path, metavar="DIR", help=f"output folder (default parc-out/bench/{name})")
    p.add_argument(
        "--workers",
        type=_positive_int,
        metavar="W",
        help="worker processes (default: one per CPU; 1 runs in this process)"
        + ("; cost always measures serially" if name == "cost" else ""),
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="run the trials on an existing Dask distributed cluster (e.g. tcp://10.0.0.5:8786); needs parc[bench] "
        "on the workers",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--no-plots", action="store_true", help="CSV and Markdown only")
    p.add_argument("--quiet", action="store_true", help="do not print the Markdown summary")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "bench",
        help="benchmark the plan-recognition experiments (fig7, accuracy, cost, ceiling)",
        description="Reproduce the paper's plan-recognition experiments and measure against the exact (Bayes) "
        "ceiling. Every run is seeded and writes CSV, PNG plots and summary.md into --out. See docs/bench.md.",
    )
    sub = p.add_subparsers(dest="experiment", metavar="EXPERIMENT")
    for name in ("fig7", "accuracy", "cost", "ceiling"):
        sp = sub.add_parser(name, help=_HELP[name], description=_HELP[name])
        _add_common(sp, name)
        if name == "accuracy":
            sp.add_argument("--noise-sweep", action="store_true", help="also sweep each noise type over --levels")
            sp.add_argument(
                "--levels",
                type=_floats,
                default=[0.0, 0.1, 0.2, 0.3, 0.4],
                help="noise sweep rates (default 0,0.1,0.2,0.3,0.4)",
            )
            sp.add_argument(
                "--particle-sweep", action="store_true", help="also sweep the particle count over --particles"
            )
            sp.add_argument(
                "--particles",
                type=_ints,
                default=[50, 100, 200, 500, 1000, 2000, 5000, 10000, 100000],
                help="particle sweep counts (default 50,100,200,500,1000,2000,5000,10000,100000)",
            )
            sp.add_argument("--sweep-trials", type=_positive_int, help="scenarios per sweep setting (default --trials)")
        if name == "cost":
            sp.add_argument(
                "--repeats", type=_positive_int, default=5, help="repeated runs; figures are their medians (default 5)"
            )
        sp.set_defaults(func=_run, bench_name=name)
    try:
        video = importlib.import_module("parc.bench.video")
    except ModuleNotFoundError as err:
        if err.name != "parc.bench.video":
            raise
    else:
        reg = getattr(video, "register", None)
        if callable(reg):
            reg(sub)
    p.set_defaults(func=_no_experiment(p))


def _no_experiment(p: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        if getattr(args, "experiment", None) is None:
            p.print_help(sys.stderr)
            return 2
        return 0

    return run


def _run(args: argparse.Namespace) -> int:
    from parc.bench.experiments import BenchConfig, command_line, run_accuracy, run_ceiling, run_cost, run_fig7

    name: str = args.bench_name
    d = _DEFAULTS[name]
    if args.scheduler and args.workers:
        msg = "--workers and --scheduler: give one (the Dask cluster has its own workers)"
        raise ConfigError(msg)
    cfg = BenchConfig(
        libraries=args.library or ["exp2"],
        recognizers=[args.recognizers],
        noise=args.noise or d["noise"],
        trials=args.trials,
        seed=args.seed,
        out=args.out if args.out is not None else Path("parc-out") / "bench" / name,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=not args.no_progress,
        plots=not args.no_plots,
        command=command_line(sys.argv[1:]) if sys.argv and Path(sys.argv[0]).name in ("parc", "__main__.py") else None,
    )
    if name == "accuracy":
        cfg.noise_sweep = args.noise_sweep
        cfg.particle_sweep = args.particle_sweep
        cfg.levels = args.levels
        cfg.particles = args.particles
        cfg.sweep_trials = args.sweep_trials
    if name == "cost":
        cfg.repeats = args.repeats
    runner = {"fig7": run_fig7, "accuracy": run_accuracy, "cost": run_cost, "ceiling": run_ceiling}[name]
    res = runner(cfg)
    if not args.quiet:
        print(res.summary)
    print(f"parc bench {name}: wrote {len(res.files)} files to {res.out}", file=sys.stderr)
    return 0
