"""``parc library fit LIB TRAIN -o fitted.yaml``: maximum-likelihood probabilities by EM (docs/evaluation.md).

Registered under ``parc library`` by :mod:`parc.cli.library`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from parc.cli._args import (
    add_json,
    add_out,
    add_overwrite,
    message,
    positive_float,
    print_json,
    refuse_existing,
    whole_number,
)
from parc.cli._shared import LIB_HELP, TRACES_HELP

__all__ = ["register"]


def register(sub: Any) -> None:
    s = sub.add_parser(
        "fit",
        help="learn OR probabilities, goal prior and noise model from labelled traces (EM)",
        description="Maximum-likelihood estimates, by EM with the exact forward-backward on the execution model, of "
        "the OR probabilities, the goal prior and the noise model (optionally the confusion and extraneous "
        "distributions) from labelled traces; writes a library YAML. See docs/evaluation.md.",
    )
    s.add_argument("lib", metavar="LIB", help=LIB_HELP)
    s.add_argument("train", metavar="TRAIN", type=Path, help=TRACES_HELP)
    add_out(s, "fitted library (.yaml or .yml)", required=True, aliases=("--output",))
    add_overwrite(s)
    s.add_argument(
        "--test", type=Path, metavar="TEST", help="held-out traces: log-likelihood and accuracy before/after"
    )
    s.add_argument("--confusion", action="store_true", help="also fit each action's mislabel confusion distribution")
    s.add_argument("--extraneous-distribution", action="store_true", help="also fit the extraneous symbol distribution")
    s.add_argument(
        "--init",
        choices=("library", "uniform"),
        default="library",
        help="start from the library's probabilities (default) or from uniform OR choices and goal prior, with "
        "noise rates of 0 raised to 0.02 (EM keeps a zero at zero)",
    )
    s.add_argument(
        "--likelihood",
        choices=("complete", "prefix"),
        default="complete",
        help="complete (default): each trace is a whole execution that ends with its plan; prefix: traces may "
        "stop before the plan ends",
    )
    s.add_argument("--no-rules", action="store_true", help="keep the OR probabilities")
    s.add_argument("--no-priors", action="store_true", help="keep the goal prior")
    s.add_argument(
        "--durations",
        type=Path,
        metavar="FILE",
        help="also fit duration laws (log-normal per action, per goal and action, and the gap) from FILE: timed "
        "JSON lines (symbol, t_start, t_end, goal) or a segments file like ../shared/data/breakfast-train",
    )
    s.add_argument(
        "--durations-only",
        action="store_true",
        help="no EM: TRAIN is the timed file, and only the duration laws are fitted and written",
    )
    s.add_argument(
        "--exclude-persons",
        default="",
        metavar="P1,P2",
        help="persons of a segments file left out of the duration fit (held out for evaluation)",
    )
    s.add_argument("--no-noise", action="store_true", help="keep the noise rates")
    s.add_argument("--max-iter", type=whole_number(1), default=100, help="EM iterations at most (default 100)")
    s.add_argument(
        "--tol",
        type=positive_float("tolerance"),
        default=1e-6,
        help="stop when the log-likelihood per observation improves by less (default 1e-6)",
    )
    s.add_argument("--recognizer", default="exact", metavar="SPEC", help="recognizer of the --test accuracy (exact)")
    s.add_argument(
        "--workers",
        type=whole_number(1),
        metavar="N",
        help="worker processes of the E-step and the --test scoring (default: one per CPU; 1 runs in this process)",
    )
    s.add_argument("--scheduler", metavar="ADDR", help="run the E-step on an existing Dask cluster")
    add_json(s, "print the results as JSON")
    s.set_defaults(func=_fit)


def _with_durations(lib: Any, path: Path, exclude: str) -> Any:
    import dataclasses

    from parc.evaluation.timed import fit_durations, load_timed

    traces = load_timed(path, exclude_persons=[p.strip() for p in exclude.split(",") if p.strip()])
    return dataclasses.replace(lib, durations=fit_durations(traces, lib.terminals, lib.goals))


def _fit_durations_only(args: argparse.Namespace, lib: Any) -> int:
    from parc.corpus import load_library, save_library

    new = _with_durations(lib, args.train, args.exclude_persons)
    save_library(new, args.out)
    load_library(args.out)
    d = new.durations
    out = {
        "output": str(args.out),
        "action_laws": len(d.actions),
        "per_goal_laws": len(d.goals),
        "gap": d.gap is not None,
    }
    if args.json:
        print_json(out)
    else:
        print(f"durations: {len(d.actions)} action laws, {len(d.goals)} per-goal laws, gap law: {d.gap is not None}")
        message(f"wrote {args.out}")
    return 0


def _per_obs(ll: float, n: int) -> float:
    return ll / n if n else float("nan")


def _fit(args: argparse.Namespace) -> int:
    from parc.corpus import YAML_SUFFIXES, load_library, save_library
    from parc.errors import PlanLibraryError
    from parc.evaluation.fit import fit_library, log_likelihood, uniform_start
    from parc.evaluation.scoring import evaluate
    from parc.evaluation.traces import iter_traces

    if args.out.suffix.lower() not in YAML_SUFFIXES:
        msg = f"-o {args.out}: expected a .yaml or .yml file for the fitted library"
        raise PlanLibraryError(msg)
    refuse_existing(args.out, args.overwrite, what="fitted library")
    lib = load_library(args.lib)
    if args.durations_only:
        return _fit_durations_only(args, lib)
    # the traces are streamed (memory flat in their number); the held-out ones are read through once first, so
    # that a format error in them stops the run before the fit
    train = iter_traces(args.train, library=lib)
    n_test = None if args.test is None else sum(1 for _ in iter_traces(args.test, library=lib))
    start = uniform_start(lib) if args.init == "uniform" else lib
    tty = sys.stderr.isatty()

    def progress(it: int, ll: float) -> None:
        if tty:
            print(
                f"\rparc library fit: iteration {it}, log-likelihood {ll:.3f}   ", end="", file=sys.stderr, flush=True
            )

    res = fit_library(
        start,
        train,
        likelihood=args.likelihood,
        rules=not args.no_rules,
        priors=not args.no_priors,
        noise=not args.no_noise,
        confusion=args.confusion,
        extraneous_distribution=args.extraneous_distribution,
        max_iter=args.max_iter,
        tol=args.tol,
        callback=progress,
        workers=args.workers,
        scheduler=args.scheduler,
        progress=tty,  # a bar of the traces within each iteration on long inputs (from 1,000 traces)
    )
    if tty:
        print(file=sys.stderr)
    if args.durations is not None:
        res.library = _with_durations(res.library, args.durations, args.exclude_persons)
    save_library(res.library, args.out)
    load_library(args.out)  # the file must read back (it is a valid library)
    out: dict[str, Any] = {
        "output": str(args.out),
        "iterations": res.iterations,
        "converged": res.converged,
        "train_traces": res.n_traces,
        "train_observations": res.n_observations,
        "train_log_likelihood_start": res.log_likelihood[0],
        "train_log_likelihood_end": res.log_likelihood[-1],
        "notes": res.notes,
    }
    if args.test is not None:
        for name, model in (("before", start), ("after", res.library)):
            ll, n, bad = log_likelihood(model, iter_traces(args.test, library=lib), likelihood=args.likelihood)
            ev = evaluate(model, iter_traces(args.test, library=lib), [args.recognizer], workers=args.workers)
            row = ev.rows[0]
            out[f"test_{name}"] = {
                "log_likelihood": ll,
                "log_likelihood_per_obs": _per_obs(ll, n),
                "impossible_traces": bad,
                "top1_50": row["top1_50"],
                "top1_100": row["top1_100"],
                "ever_first": row["ever_first"],
                "next1": row["next1"],
            }
    if args.json:
        print_json(out)
        return 0
    n = max(1, res.n_observations)
    print(
        f"EM: {res.iterations} iterations ({'converged' if res.converged else 'stopped at --max-iter'}), "
        f"{res.n_traces} traces, {res.n_observations} observations; train log-likelihood per observation "
        f"{res.log_likelihood[0] / n:.4f} -> {res.log_likelihood[-1] / n:.4f}"
    )
    for note in res.notes:
        print(f"note: {note}")
    if args.test is not None:
        b, a = out["test_before"], out["test_after"]
        print(f"held-out ({n_test} traces)        before     after")
        print(f"  log-likelihood / obs     {b['log_likelihood_per_obs']:9.4f} {a['log_likelihood_per_obs']:9.4f}")
        for key, label in (("top1_50", "top-1 @50%"), ("top1_100", "top-1 @100%"), ("ever_first", "first once")):
            print(f"  {label:<24} {b[key]:9.3f} {a[key]:9.3f}")
        if b["impossible_traces"] or a["impossible_traces"]:
            print(f"  impossible traces left out: {b['impossible_traces']} / {a['impossible_traces']}")
    message(f"wrote {args.out}")
    return 0
