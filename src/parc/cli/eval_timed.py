"""``parc eval`` on timed traces (issue 20): time predictions, or concurrent goals on interleaved traces.

TRACES: timed JSON lines (``symbol``, ``t_start``, ``t_end``, ``goal``, ``trace``) or a segments file (then
``--persons`` picks the evaluated persons and ``--train`` defaults to the same file without them). Traces with
one goal each: remaining time and time to the next action against the median baselines
(:mod:`parc.evaluation.time_scoring`); traces with several goals (interleaved): set accuracy, attribution and
next-action top-3 against the per-goal Markov baseline (:mod:`parc.evaluation.interleaved`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from parc.cli._args import print_json
from parc.errors import ConfigError

__all__ = ["run_timed_eval"]


def run_timed_eval(args: argparse.Namespace, lib: Any, out: Path) -> int:
    from parc.evaluation.interleaved import GoalMarkov, score_interleaved
    from parc.evaluation.time_scoring import Medians, score_times
    from parc.evaluation.timed import load_timed
    from parc.recognition.concurrent import ConcurrentRecognizer

    persons = [p.strip() for p in args.persons.split(",") if p.strip()]
    traces = load_timed(args.traces, only_persons=persons)
    train_path = args.train if args.train is not None else (args.traces if persons else None)
    if train_path is None:
        msg = "parc eval on timed traces: --train FILE is needed for the baselines (timed traces or segments)"
        raise ConfigError(msg)
    train = load_timed(train_path, exclude_persons=persons)
    if not traces:
        msg = f"{args.traces}: no timed trace to evaluate"
        raise ConfigError(msg)
    k = max(len(t.goals) for t in traces)
    result: dict[str, Any] = {"traces": len(traces), "train_traces": len(train)}
    if k > 1:
        rec = ConcurrentRecognizer(lib, max_concurrent=k, seed=args.seed)
        result["recognizer"] = rec.choice
        result.update(score_interleaved(rec, traces, GoalMarkov(train), timed=lib.durations is not None).summary())
    else:
        if lib.durations is None:
            msg = f"{args.lib}: the library has no duration laws (parc library fit --durations FILE --durations-only)"
            raise ConfigError(msg)
        rec = ConcurrentRecognizer(lib, max_concurrent=1, method="auto")
        result["recognizer"] = rec.choice
        result.update(score_times(rec, traces, Medians(train)).summary())
    out.mkdir(parents=True, exist_ok=True)
    (out / "timed-eval.json").write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    if args.json:
        print_json(result)
    else:
        for key, v in result.items():
            print(f"{key:36s} {v:.4f}" if isinstance(v, float) else f"{key:36s} {v}")
    print(f"parc eval: wrote {out / 'timed-eval.json'}", file=sys.stderr)
    return 0
