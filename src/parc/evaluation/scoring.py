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

Streaming: the traces are read as the work goes and a few chunks a worker are in flight
(:func:`parc.scoring.executor.stream_tasks`); each trace's scores are added to running sums (in trace order, so
the sums are those of a list) and written to the per-trace file, which is read back once at the end for the
means and standard errors of the top-1 columns (numpy's, as before). Memory does not grow with the number of
traces, except 8 bytes a trace for each of those five columns while the summary is computed.
"""

from __future__ import annotations

import csv
import math
import tempfile
import zlib
from array import array
from collections.abc import Iterable, Iterator, Sequence, Sized
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from parc.evaluation.baselines import BASELINES, make_baseline
from parc.evaluation.traces import LabelledTrace
from parc.plan.library import PlanLibrary
from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import GoalBelief
from parc.scoring.cache import CACHE
from parc.scoring.executor import default_workers, open_executor, stream_tasks
from parc.scoring.metrics import mean_and_se, top1_credit
from parc.scoring.progress import Progress
from parc.scoring.trace import observe_trace, score_steps

if TYPE_CHECKING:
    from parc.recognition.factory import RecognizerSpec

__all__ = [
    "CHUNK",
    "FRACTIONS",
    "LOG_FLOOR",
    "PER_TRACE_COLUMNS",
    "PER_TRACE_FILE",
    "Evaluation",
    "TraceScore",
    "evaluate",
    "score_trace",
    "summarise",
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
    """Everything ``parc eval`` reports: one summary row per recognizer and its confusion matrix; the per-trace
    scores are in the CSV file ``per_trace`` (:data:`PER_TRACE_COLUMNS`; None when they went to a temporary
    file), written as the evaluation ran."""

    goals: tuple[str, ...]
    rows: list[dict[str, Any]]
    confusion: dict[str, list[list[float]]]
    n_traces: int
    unknown_symbols: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    per_trace: Path | None = None


def summarise(
    label: str, scores: Sequence[TraceScore], goals: Sequence[str]
) -> tuple[dict[str, Any], list[list[float]]]:
    """One summary row and the row-normalised confusion matrix of one recognizer, from its scores in trace order
    (what :func:`evaluate` computes while streaming, from running sums and the spooled columns)."""
    acc = _Running(label, goals)
    for s in scores:
        acc.add(s)
    cols = [[s.top1_at[k] for s in scores] for k in range(len(FRACTIONS))] + [[s.ever_first for s in scores]]
    return acc.row(cols), acc.confusion()


class _Running:
    """One recognizer's summary in memory that does not grow with the traces: counts and sums added in trace
    order (the same floating-point sums as adding up a list), the confusion matrix. The means and standard
    errors of the top-1 columns come from :func:`parc.scoring.metrics.mean_and_se` of the columns (read back
    from the per-trace file in one pass), so every number equals the one computed from all scores at once."""

    def __init__(self, label: str, goals: Sequence[str]) -> None:
        self.label = label
        self.gi = {g: i for i, g in enumerate(goals)}
        self.n_traces = 0
        self.n_obs = 0
        self.log_p: float = 0
        self.next1: float = 0
        self.next3: float = 0
        self.n_next = 0
        self.elapsed_ns = 0
        self.mat = np.zeros((len(goals), len(goals)))

    def add(self, s: TraceScore) -> None:
        self.n_traces += 1
        self.n_obs += s.n_observations
        self.log_p += s.log_p_sum
        self.next1 += s.next1_sum
        self.next3 += s.next3_sum
        self.n_next += s.n_next
        self.elapsed_ns += s.elapsed_ns
        self.mat[self.gi[s.goal]] += np.asarray(s.final_credit)

    def row(self, columns: Sequence[Iterable[float]]) -> dict[str, Any]:
        """The summary row; ``columns``: the top-1 credits after each of :data:`FRACTIONS`, then ``ever_first``."""
        n_obs = self.n_obs
        row: dict[str, Any] = {"recognizer": self.label, "traces": self.n_traces, "observations": n_obs}
        for k, f in enumerate(FRACTIONS):
            m, se, _ = mean_and_se(columns[k])
            row[f"top1_{round(f * 100)}"] = m
            if f == 1.0:
                row["top1_100_se"] = se
        row["ever_first"] = mean_and_se(columns[len(FRACTIONS)])[0]
        row["mean_log_p_true"] = self.log_p / n_obs if n_obs else math.nan
        n_next = self.n_next
        row["next1"] = self.next1 / n_next if n_next else math.nan
        row["next3"] = self.next3 / n_next if n_next else math.nan
        row["ms_per_obs"] = self.elapsed_ns / 1e6 / n_obs if n_obs else math.nan
        return row

    def confusion(self) -> list[list[float]]:
        totals = self.mat.sum(axis=1, keepdims=True)
        norm = np.divide(self.mat, totals, out=np.zeros_like(self.mat), where=totals > 0)
        return norm.tolist()  # type: ignore[no-any-return]


PER_TRACE_COLUMNS = (
    "recognizer",
    "trace",
    "where",
    "goal",
    "observations",
    *(f"top1_{round(f * 100)}" for f in FRACTIONS),
    "ever_first",
    "log_p_true_sum",
    "next1_sum",
    "next3_sum",
    "final_top",
    "us",
)
"""The columns of the per-trace file: one row per recognizer and trace (``trace``: its 0-based index, ``where``:
``file:line``), the top-1 credits, the sums over its observations, the final top goal(s) (``|`` between tied
goals) and the time of its ``observe`` calls in µs. Floats are written with ``repr`` (read back exactly)."""
PER_TRACE_FILE = "per_trace.csv"
"""The per-trace file's name in ``parc eval``'s output folder."""
_TOP1 = slice(5, 5 + len(FRACTIONS) + 1)  # the columns read back for the means and standard errors


class _Spool:
    """The per-trace CSV file, written chunk by chunk and flushed (nothing done is lost if the run stops), then
    read back once for the columns the report's means need. Every failure to write it (a full disk) is a
    :class:`~parc.errors.SinkError` naming the file."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        try:
            if path is None:
                self.fh: IO[str] = tempfile.TemporaryFile("w+", encoding="utf-8", newline="")  # noqa: SIM115 (closed by close())
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                self.fh = path.open("w+", encoding="utf-8", newline="")
            self.w = csv.writer(self.fh)
            self.w.writerow(PER_TRACE_COLUMNS)
        except OSError as err:
            raise self._error(err) from err

    def _error(self, err: OSError) -> Exception:
        from parc.errors import SinkError

        return SinkError(
            f"{self.path or 'a temporary file'}: cannot write the per-trace scores ({err.strerror or err})"
        )

    def write(self, label: str, task: EvalTask, scores: Sequence[TraceScore], goals: Sequence[str]) -> None:
        try:
            for (_, trace), s in zip(task.traces, scores, strict=True):
                best = max(s.final_credit) if s.final_credit else 0.0
                top = "|".join(g for g, c in zip(goals, s.final_credit, strict=True) if c == best and c > 0)
                self.w.writerow(
                    [label, s.index, trace.where, s.goal, s.n_observations, *map(repr, s.top1_at), repr(s.ever_first),
                     repr(s.log_p_sum), repr(s.next1_sum), repr(s.next3_sum), top, s.elapsed_ns // 1000]
                )  # fmt: skip
            self.fh.flush()
        except OSError as err:
            raise self._error(err) from err

    def columns(self, labels: Sequence[str]) -> dict[str, list[array[float]]]:
        """Per recognizer, its top-1 columns (then ``ever_first``) in trace order: 8 bytes a trace and column,
        for as long as the summary takes."""
        out = {label: [array("d") for _ in range(_TOP1.stop - _TOP1.start)] for label in labels}
        try:
            self.fh.flush()
            self.fh.seek(0)
            rows = csv.reader(self.fh)
            next(rows, None)
            for r in rows:
                cols = out[r[0]]
                for c, v in zip(cols, r[_TOP1], strict=True):
                    c.append(float(v))
        except OSError as err:
            raise self._error(err) from err
        return out

    def close(self) -> None:
        try:
            self.fh.close()
        except OSError as err:
            raise self._error(err) from err


def evaluate(
    library: PlanLibrary,
    traces: Iterable[LabelledTrace],
    recognizers: Sequence[str],
    *,
    train: Iterable[LabelledTrace] | None = None,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    smoothing: float = 1.0,
    per_trace: Path | None = None,
    total: int | None = None,
) -> Evaluation:
    """Score every recognizer spec (and, with ``train``, the two baselines) on ``traces``.

    ``traces`` is read once, as the work goes (a generator such as :func:`parc.evaluation.traces.iter_traces`
    keeps memory flat whatever the number of traces): :data:`CHUNK` traces at a time are scored by every
    recognizer, at most a few chunks a worker in flight, and each score is added to its recognizer's running
    summary and written to ``per_trace`` (a CSV file, :data:`PER_TRACE_COLUMNS`; a temporary file when None)
    before the next chunk is read. ``total``: the number of traces, for the progress bar (default ``len(traces)``
    when it has one)."""
    from parc.recognition.factory import parse_spec

    specs = {s: parse_spec(s) for s in recognizers}  # parsed once; a bad spec fails before any work
    labels: list[tuple[str, Any]] = [(s, None) for s in recognizers]
    notes: list[str] = []
    if train is not None:
        train_list = list(train)  # the baselines' counts are built from it at once (a training set, not streamed)
        for name in BASELINES:
            labels.append(
                (name, make_baseline(name, library.goals, library.terminals, train_list, smoothing=smoothing))
            )
        del train_list
    else:
        notes.append("no --train traces: the data-driven baselines were not run")
    goals = tuple(library.goals)
    known = set(library.terminals)
    unknown: dict[str, int] = {}
    counted = [0]

    def chunks() -> Iterator[tuple[tuple[int, LabelledTrace], ...]]:
        buf: list[tuple[int, LabelledTrace]] = []
        for i, tr in enumerate(traces):
            counted[0] = i + 1
            for s in tr.observed:
                if s not in known:
                    unknown[s] = unknown.get(s, 0) + 1
            buf.append((i, tr))
            if len(buf) == CHUNK:
                yield tuple(buf)
                buf = []
        if buf:
            yield tuple(buf)

    def tasks() -> Iterator[EvalTask]:
        for c, chunk in enumerate(chunks()):
            for label, base in labels:
                yield EvalTask(library, label, chunk, _seed(seed, label, c), base, specs.get(label))

    if total is None and isinstance(traces, Sized):
        total = len(traces)
    acc = {label: _Running(label, goals) for label, _ in labels}
    window = 64 if scheduler else 4 * (workers or default_workers())
    spool = _Spool(per_trace)
    try:
        with (
            Progress((total or 0) * len(labels), "parc eval", enabled=progress and total is not None) as bar,
            open_executor(workers=workers, scheduler=scheduler) as ex,
        ):
            for task, scores in stream_tasks(ex, run_eval_task, tasks(), window=window):
                run = acc[task.label]
                for sc in scores:
                    run.add(sc)
                spool.write(task.label, task, scores, goals)
                bar.update(len(scores))
        columns = spool.columns([label for label, _ in labels])
    finally:
        spool.close()
    rows, conf = [], {}
    for label, _ in labels:
        rows.append(acc[label].row(columns.pop(label)))
        conf[label] = acc[label].confusion()
    if unknown:
        shown = ", ".join(f"{s!r} ({n}x)" for s, n in sorted(unknown.items(), key=lambda kv: -kv[1])[:5])
        notes.append(
            f"{sum(unknown.values())} observations are not terminals of the library (uninformative to the "
            f"recognizers): {shown}"
        )
    return Evaluation(goals, rows, conf, counted[0], unknown, notes, per_trace)
