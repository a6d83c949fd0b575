"""``parc bench fig7 | accuracy | cost | ceiling | video-exp1 | video-exp2``: the experiments (docs/bench.md).

Argument parsing and printing only; the experiments are :mod:`parc.bench` and :mod:`parc.bench.video`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from parc.bench import BenchConfig, ExperimentResult, run_accuracy, run_ceiling, run_cost, run_fig7
from parc.bench.config import command_line
from parc.bench.video import run_exp1, run_exp2
from parc.cli._args import (
    add_json,
    add_out,
    add_overwrite,
    message,
    positive_float,
    print_json,
    probability,
    refuse_existing,
    seed_number,
    whole_number,
    with_folder_lock,
)
from parc.defaults import PARTICLES
from parc.errors import ConfigError, ParcError
from parc.runtime import stop_signals

__all__ = ["register"]

_DEFAULTS: dict[str, dict[str, Any]] = {
    # auto (the default recognizer everywhere) first; pf:1000 is the paper's filter, exact the Bayes ceiling
    "fig7": {"recognizers": "auto,pf:1000,exact", "trials": 100, "noise": ["clean", "paper"]},
    "accuracy": {"recognizers": "auto,pf:1000,exact", "trials": 100, "noise": ["clean", "paper"]},
    "cost": {"recognizers": "auto,pf:100,pf:1000,pf:10000,exact", "trials": 20, "noise": ["paper"]},
    "ceiling": {
        "recognizers": "auto,pf:100,pf:300,pf:1000,pf:3000,pf:10000,exact",
        "trials": 100,
        "noise": ["clean", "paper"],
    },
}

_HELP = {
    "fig7": "average rank, top-1 and P(true goal) by observation and by scenario completion (paper Fig. 7)",
    "accuracy": "final / per-step top-1, ranked first by step k, next-action hit rates; noise and particle sweeps",
    "cost": "time per observation (median, p95, max), initialisation time, peak memory (Table I row)",
    "ceiling": "gap of auto and each particle filter setting to the exact recognizer (accuracy, KL), smallest N within 1 point",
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
        help="comma-separated: auto (exact when the state space is small, else the particle filter), pf:N[:proposal"
        "[:resampling]] (particle filter, N particles), exact, or module:factory; options as "
        f":key=value, e.g. pf:1000:budget_ms=2 (default {d['recognizers']})",
    )
    p.add_argument(
        "--noise",
        action="append",
        metavar="N",
        help="noise condition, repeatable: clean, paper (30%% mislabeled, 5%% missing, 5%% extraneous), library "
        f"(the library's own), or mislabeled=R,missing=R,extraneous=R (default: {' and '.join(d['noise'])})",
    )
    p.add_argument("--seed", type=seed_number, default=0, help="experiment seed (default 0); same seed, same numbers")
    add_out(p, f"output folder (default parc-out/bench/{name}, replaced on each run)", metavar="DIR")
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
        help="run the trials on an existing Dask distributed cluster (e.g. tcp://10.0.0.5:8786); needs parc-robotics[bench] "
        "on the workers",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="reuse the trials a previous (e.g. killed) run saved in --out and run only the rest",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is drawn only on a terminal)")
    p.add_argument("--no-plots", action="store_true", help="CSV and Markdown only")
    p.add_argument("--quiet", action="store_true", help="do not print the Markdown summary")
    add_overwrite(p)
    add_json(p, "print the tables, files and notes as JSON on standard output (instead of the Markdown summary)")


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
        sp.set_defaults(func=with_folder_lock(_run, _out_folder), bench_name=name)
    _register_video(sub)
    p.set_defaults(func=_no_experiment(p))


def _out_folder(args: argparse.Namespace) -> Path:
    """The folder this experiment writes (locked while it runs: two runs never write one table)."""
    if args.out is not None:
        return Path(args.out)
    return Path("parc-out") / "bench" / str(getattr(args, "video_name", None) or args.bench_name)


def _no_experiment(p: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        if getattr(args, "experiment", None) is None:
            p.print_help(sys.stderr)
            return 2
        return 0

    return run


_RUNNERS: dict[str, Callable[[BenchConfig], ExperimentResult]] = {
    "fig7": run_fig7,
    "accuracy": run_accuracy,
    "cost": run_cost,
    "ceiling": run_ceiling,
}


def _command() -> str | None:
    """The command line as typed (recorded in the summaries), when run as ``parc``."""
    return command_line(sys.argv[1:]) if sys.argv and Path(sys.argv[0]).name in ("parc", "__main__.py") else None


def _run(args: argparse.Namespace) -> int:
    name: str = args.bench_name
    d = _DEFAULTS[name]
    if args.scheduler and args.workers:
        msg = "--workers and --scheduler: give one (the Dask cluster has its own workers)"
        raise ConfigError(msg)
    if args.out is not None and not args.resume:  # a folder the user named is kept unless asked
        _refuse_previous(args.out, args.overwrite)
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
        command=_command(),
        resume=args.resume,
    )
    if name == "accuracy":
        cfg.noise_sweep = args.noise_sweep
        cfg.particle_sweep = args.particle_sweep
        cfg.levels = args.levels
        cfg.particles = args.particles
        cfg.sweep_trials = args.sweep_trials
    if name == "cost":
        cfg.repeats = args.repeats
    with stop_signals():  # SIGTERM / SIGHUP stop a run like Ctrl-C: finished batches are kept
        res = _RUNNERS[name](cfg)
    if args.json:
        print_json(
            {
                "experiment": name,
                "out": res.out,
                "files": res.files,
                "tables": res.tables,
                "skipped": res.skipped,
                "notes": res.notes,
                "resumed": res.resumed,
            }
        )
    elif not args.quiet:
        print(res.summary)
    message(f"bench {name}: wrote {len(res.files)} files to {res.out}")
    return 0


def _refuse_previous(out: Path, overwrite: bool) -> None:
    try:
        refuse_existing(out, overwrite, what="results")
    except ParcError as err:
        msg = f"{err}, or --resume to go on with the trials it holds" if list(out.glob("*_trials*.jsonl")) else str(err)
        raise type(err)(msg) from None


# -- the simulated-video experiments ------------------------------------------------------------------
_speed = positive_float("speed factor")


def _register_video(sub: Any) -> None:
    p1 = sub.add_parser(
        "video-exp1",
        help="experiment 1 on simulated Teadomain video: activity and plan confusion matrices (Figs. 5, 6)",
        description="Experiment 1 on simulated video (four subjects, static and moving camera). See docs/benchmarks.md.",
    )
    p1.add_argument("-n", "--trials", type=_positive_int, default=24, help="sequences per condition (default 24)")
    p1.add_argument(
        "--plan-noise",
        choices=("none", "library"),
        default="none",
        help="'library': the person also makes the library's noise (missed, wrong, extra grasps)",
    )
    p1.add_argument("--conditions", default="static,egomotion", help="comma list of static, egomotion")
    p1.add_argument("--speed", type=_speed, default=1.0, help="speed factor of the simulated people (default 1)")
    p1.set_defaults(func=with_folder_lock(_cmd_exp1, _out_folder))
    p2 = sub.add_parser(
        "video-exp2",
        help="experiment 2 on simulated video: PARC vs recognition alone by scenario completion (Fig. 7)",
        description="Experiment 2 on simulated video (coloured balls). See docs/benchmarks.md.",
    )
    p2.add_argument(
        "-n", "--trials", type=_positive_int, default=50, help="executions (default 50, as the paper's videos)"
    )
    p2.add_argument("--library", default="exp2", help="plan library (default exp2, the paper's 5-action form)")
    p2.add_argument("--speed", type=_speed, default=1.5, help="speed factor of the simulated person (default 1.5)")
    p2.add_argument(
        "--egomotion", type=probability, default=0.0, metavar="SHARE", help="share filmed by a moving camera"
    )
    p2.add_argument(
        "--plan-noise",
        choices=("none", "library"),
        default="none",
        help="'library': the person also commits the library's noise (30/5/5 %% for exp2) as wrong, missed and "
        "extra grasps; recognition alone still gets the true actions",
    )
    p2.set_defaults(func=with_folder_lock(_cmd_exp2, _out_folder))
    for p, name in ((p1, "video-exp1"), (p2, "video-exp2")):
        p.add_argument("--seed", type=seed_number, default=0)
        p.add_argument(
            "--particles",
            type=_positive_int,
            default=PARTICLES,
            help=f"particles of the particle filter (default {PARTICLES})",
        )
        p.add_argument("--workers", type=_positive_int, default=1, help="worker processes (default 1)")
        add_out(p, f"output folder (default parc-out/bench/{name}, replaced on each run)", metavar="DIR")
        add_overwrite(p)
        p.add_argument("--no-progress", action="store_true", help="no progress bar (it is drawn only on a terminal)")
        p.add_argument("--quiet", action="store_true", help="do not print the Markdown summary")
        add_json(p, "print the figures as JSON on standard output (instead of the Markdown summary)")
        p.set_defaults(video_name=name)


def _video_command() -> str:
    return "parc " + " ".join(sys.argv[1:])


def _video_out(args: argparse.Namespace) -> Path:
    if args.out is None:
        return Path("parc-out") / "bench" / str(args.video_name)
    refuse_existing(args.out, args.overwrite, what="results")
    out: Path = args.out
    return out


def _print_video(args: argparse.Namespace, out: Path, figures: dict[str, Any]) -> int:
    if args.json:
        print_json({k: v for k, v in figures.items() if k != "summary"})
    elif not args.quiet:
        print(figures["summary"])
    message(f"bench: results in {out}")
    return 0


def _video_options(args: argparse.Namespace) -> dict[str, Any]:
    """The options both video experiments take."""
    return {
        "n": args.trials,
        "seed": args.seed,
        "workers": args.workers,
        "particles": args.particles,
        "speed": args.speed,
        "plan_noise": args.plan_noise,
        "progress": not args.no_progress,
        "command": _video_command(),
    }


def _cmd_exp1(args: argparse.Namespace) -> int:
    conds = [c.strip() for c in args.conditions.split(",") if c.strip()]
    bad = [c for c in conds if c not in ("static", "egomotion")]
    if bad or not conds:
        msg = f"--conditions: expected a comma list of static, egomotion; found {args.conditions!r}"
        raise ConfigError(msg)
    out = _video_out(args)
    with stop_signals():  # SIGTERM / SIGHUP stop a run like Ctrl-C: finished batches are kept
        fig = run_exp1(out=out, conditions=conds, **_video_options(args))
    return _print_video(args, out, fig)


def _cmd_exp2(args: argparse.Namespace) -> int:
    out = _video_out(args)
    with stop_signals():  # SIGTERM / SIGHUP stop a run like Ctrl-C: finished batches are kept
        fig = run_exp2(out=out, library=args.library, egomotion=args.egomotion, **_video_options(args))
    return _print_video(args, out, fig)
