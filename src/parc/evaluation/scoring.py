"""Scoring recognizers and baselines on labelled traces (``parc eval``).

For each trace of ``T`` observations and each recognizer, the beliefs after ``0..T`` observations are
scored against the trace's goal label:

- **top-1 after 25/50/75/100 %**: the top-1 credit (1 if the true goal is the unique most probable goal,
  ``1/t`` if it is one of ``t`` tied, else 0; :func:`parc.scoring.metrics.top1_credit`) of the belief after
  ``ceil(f·T)`` observations (the prior for an empty trace);
- **ranked first at least once**: the largest top-1 credit over the beliefs after 1..T observations;
- **mean log P(true goal)**: the mean over every observation of every trace of
  ``log max(P(true goal | o_1..o_t), 1e-6)`` — the log score of the online estimate, floored at
  ``log 1e-6 ≈ -13.8`` (:data:`LOG_FLOOR`) so that one zero probability (a particle filter that lost the
  goal) costs a bounded amount instead of ``-inf``;
- **next action top-1 / top-3**: whether the next observed symbol ``o_{t+1}`` is the most probable /
  among the three most probable next *observed* symbols predicted after ``o_1..o_t`` (``next_symbols``:
  noise included, which is what the baselines predict too), ties split fairly;
- **confusion matrix**: true goal × top goal of the final belief (a tie of ``t`` goals adds ``1/t`` to
  each), rows normalised by the number of traces of the goal;
- **time per observation**: wall time of ``observe`` summed over the traces of a recognizer, divided by
  the number of observations (measured inside the workers).

Traces are cut into chunks of :data:`CHUNK` and run on :func:`parc.scoring.executor.open_executor` (processes
or a Dask cluster); a chunk's recognizer is seeded from ``(seed, recognizer, chunk)``, so the numbers do not
depend on the number of workers.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from parc.evaluation.baselines import BASELINES, make_baseline
from parc.evaluation.traces import LabelledTrace
from parc.plan.library import PlanLibrary
from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import GoalBelief
from parc.scoring.cache import CACHE
from parc.scoring.executor import open_executor, run_tasks
from parc.scoring.metrics import mean_and_se, top1_credit
from parc.scoring.progress import Progress
from parc.scoring.trace import observe_trace, score_steps

if TYPE_CHECKING:
    from parc.recognition.factory import RecognizerSpec

__all__ = [
    "CHUNK",
    "FRACTIONS",
    "LOG_FLOOR",
    "Evaluation",
    "TraceScore",
    "evaluate",
    "score_trace",
]

FRACTIONS = (0.25, 0.5, 0.75, 1.0)
LOG_FLOOR = 1e-6
CHUNK = 50


@dataclass(frozen=True)
class TraceScore:
    """The scores of one recognizer on one trace (see the module docstring)."""

    index: int
    goal: str
    n_observations: int
    top1_at: tuple[float, ...]
    ever_first: float
    log_p_sum: float
    next1_sum: float
    next3_sum: float
    n_next: int
    final_credit: tuple[float, ...]
    elapsed_ns: int


def score_trace(beliefs: Sequence[GoalBelief], trace: LabelledTrace, index: int = 0, elapsed_ns: int = 0) -> TraceScore:
    """Score the beliefs after ``0..T`` observations of ``trace`` (:func:`parc.scoring.trace.score_steps`
    against the next observed symbols)."""
    t_len = len(trace.observed)
    if len(beliefs) != t_len + 1:
        msg = f"score_trace: expected {t_len + 1} beliefs (prior + one per observation), found {len(beliefs)}"
        raise ValueError(msg)
    g = trace.goal
    steps = score_steps(beliefs, g, [*trace.observed, None], predicted="symbols")
    credit = steps.top1
    top1_at = tuple(credit[math.ceil(f * t_len - 1e-9)] for f in FRACTIONS)
    ever = max(credit[1:]) if t_len else credit[0]
    log_p = sum(math.log(max(p, LOG_FLOOR)) for p in steps.p_true[1:])
    n1 = sum(steps.next1[:t_len])
    n3 = sum(steps.next3[:t_len])
    final = beliefs[-1]
    final_credit = tuple(top1_credit(final, h) for h in final.goals)
    return TraceScore(index, g, t_len, top1_at, ever, log_p, n1, n3, t_len, final_credit, elapsed_ns)


@dataclass(frozen=True)
class EvalTask:
    """One chunk of traces for one recognizer (or a trained baseline, which travels with the task)."""

    library: PlanLibrary
    label: str
    traces: tuple[tuple[int, LabelledTrace], ...]
    seed: int
    baseline: Any = None
    spec: RecognizerSpec | None = None  # parsed once by :func:`evaluate` (None for a baseline)


def _recognizer(task: EvalTask) -> GoalRecognizer:
    if task.baseline is not None:
        return task.baseline  # type: ignore[no-any-return]
    spec, library = task.spec, task.library
    if spec is None:
        msg = f"evaluation task {task.label!r}: neither a recognizer spec nor a baseline"
        raise ValueError(msg)
    if spec.deterministic:  # one per process (:data:`parc.scoring.cache.CACHE`), reset between traces
        return CACHE.get((library, task.label), lambda: spec.create(library, explain=False), deterministic=True)
    return spec.create(library, np.random.default_rng(task.seed), explain=False)


def run_eval_task(task: EvalTask) -> list[TraceScore]:
    """Run one chunk (in a worker or in-process)."""
    import warnings

    from parc.recognition.compiled import RecognitionWarning

    rec = _recognizer(task)
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecognitionWarning)  # unknown symbols: counted by the caller instead
        for index, trace in task.traces:
            rec.reset()
            beliefs, elapsed = observe_trace(rec, trace.observed)
            out.append(score_trace(beliefs, trace, index, elapsed))
    return out


def _seed(seed: int, label: str, chunk: int) -> int:
    return int(np.random.SeedSequence([seed, zlib.crc32(label.encode()), chunk]).generate_state(1)[0])


@dataclass
class Evaluation:
    """Everything ``parc eval`` reports: one summary row per recognizer, confusion matrices, per-trace scores."""

    goals: tuple[str, ...]
    rows: list[dict[str, Any]]
    confusion: dict[str, list[list[float]]]
    scores: dict[str, list[TraceScore]]
    n_traces: int
    unknown_symbols: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def summarise(
    label: str, scores: Sequence[TraceScore], goals: Sequence[str]
) -> tuple[dict[str, Any], list[list[float]]]:
    """One summary row and the row-normalised confusion matrix of one recognizer."""
    n_obs = sum(s.n_observations for s in scores)
    row: dict[str, Any] = {"recognizer": label, "traces": len(scores), "observations": n_obs}
    for k, f in enumerate(FRACTIONS):
        m, se, _ = mean_and_se(s.top1_at[k] for s in scores)
        row[f"top1_{round(f * 100)}"] = m
        if f == 1.0:
            row["top1_100_se"] = se
    row["ever_first"] = mean_and_se(s.ever_first for s in scores)[0]
    row["mean_log_p_true"] = sum(s.log_p_sum for s in scores) / n_obs if n_obs else math.nan
    n_next = sum(s.n_next for s in scores)
    row["next1"] = sum(s.next1_sum for s in scores) / n_next if n_next else math.nan
    row["next3"] = sum(s.next3_sum for s in scores) / n_next if n_next else math.nan
    row["ms_per_obs"] = sum(s.elapsed_ns for s in scores) / 1e6 / n_obs if n_obs else math.nan
    gi = {g: i for i, g in enumerate(goals)}
    mat = np.zeros((len(goals), len(goals)))
    for s in scores:
        mat[gi[s.goal]] += np.asarray(s.final_credit)
    totals = mat.sum(axis=1, keepdims=True)
    norm = np.divide(mat, totals, out=np.zeros_like(mat), where=totals > 0)
    return row, norm.tolist()


def evaluate(
    library: PlanLibrary,
    traces: Sequence[LabelledTrace],
    recognizers: Sequence[str],
    *,
    train: Sequence[LabelledTrace] | None = None,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    smoothing: float = 1.0,
) -> Evaluation:
    """Score every recognizer spec (and, with ``train``, the two baselines) on ``traces``."""
    from parc.recognition.factory import parse_spec

    specs = {s: parse_spec(s) for s in recognizers}  # parsed once; a bad spec fails before any work
    labels: list[tuple[str, Any]] = [(s, None) for s in recognizers]
    notes: list[str] = []
    if train is not None:
        for name in BASELINES:
            labels.append((name, make_baseline(name, library.goals, library.terminals, train, smoothing=smoothing)))
    else:
        notes.append("no --train traces: the data-driven baselines were not run")
    indexed = list(enumerate(traces))
    tasks: list[EvalTask] = []
    for label, base in labels:
        for c in range(0, len(indexed), CHUNK):
            chunk = tuple(indexed[c : c + CHUNK])
            tasks.append(EvalTask(library, label, chunk, _seed(seed, label, c // CHUNK), base, specs.get(label)))
    sizes = [len(t.traces) for t in tasks]
    with (
        Progress(sum(sizes), "parc eval", enabled=progress) as bar,
        open_executor(workers=workers, scheduler=scheduler) as ex,
    ):
        results = run_tasks(ex, run_eval_task, tasks, sizes=sizes, progress=bar)
    per: dict[str, list[TraceScore]] = {label: [] for label, _ in labels}
    pos = 0
    for t in tasks:
        per[t.label].extend(results[pos : pos + len(t.traces)])
        pos += len(t.traces)
    rows, conf = [], {}
    for label, _ in labels:
        row, mat = summarise(label, per[label], library.goals)
        rows.append(row)
        conf[label] = mat
    known = set(library.terminals)
    unknown: dict[str, int] = {}
    for tr in traces:
        for s in tr.observed:
            if s not in known:
                unknown[s] = unknown.get(s, 0) + 1
    if unknown:
        shown = ", ".join(f"{s!r} ({n}x)" for s, n in sorted(unknown.items(), key=lambda kv: -kv[1])[:5])
        notes.append(
            f"{sum(unknown.values())} observations are not terminals of the library (uninformative to the "
            f"recognizers): {shown}"
        )
    return Evaluation(tuple(library.goals), rows, conf, per, len(traces), unknown, notes)
