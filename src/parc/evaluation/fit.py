"""Maximum-likelihood fitting of a plan library's probabilities from labelled traces (``parc library fit``).

What is fitted
    The OR probabilities of every non-terminal (decision model), the goal prior, the noise rates
    (correct / mislabeled / missing / extraneous; library-wide, and separately for each action that has an
    override), optionally each action's confusion distribution (``confusion=True``) and the extraneous
    emission distribution (``extraneous_distribution=True``). The plan structure, the execution model
    (``mode="authors"``) and ``after_end`` stay fixed.

Method: EM with the exact forward-backward on the execution model
    The hidden process is the one :class:`~parc.plan.execution.ExecutionModel` defines and the exact
    recognizer filters: its states are the reachable ``(goal, partial plan tree, pending action)``. A true
    step of the plan from a state ``x`` goes to a new tree ``n'`` with action ``a``; its probability is a sum
    over *paths* (the candidate choices down the tree, each a share ``1/|candidates|``, and the OR rules
    drawn for the nodes it starts) of ``share · Π q_r``. The paths are enumerated once, with the rules they
    choose (states do not always show them: a rule ``G -> a`` finishes ``G`` at once, so the tree ``DONE``
    does not say which rule was drawn). The noise then emits ``a`` (correct), a confusion of ``a``
    (mislabeled), nothing (missing: a silent move) or an extraneous symbol (``a`` becomes pending).

    The E-step runs, per trace, the scaled forward pass (the exact recognizer's recursion: silent closure,
    then emission) and the matching backward pass, and accumulates for every step and symbol the posterior
    mass ``γ_t(x) β_{t+1}(·) / c_{t+1}``. From these, with the current parameters, come the expected
    numbers of each noise event per action, of each rule choice (a step's posterior mass shared among its
    paths in proportion to their weight), of each goal (posterior of the initial state) and of each
    mislabeled / extraneous symbol. The M-step normalises those counts (closed form: every parameter is a
    multinomial probability and the step probabilities are products of them in the authors' execution
    model). The log-likelihood never decreases from one iteration to the next (checked by the tests).

Likelihood of a trace
    ``likelihood="prefix"`` (the default): ``P(o_1..o_T)``, the recognizer's evidence (what happens after
    the last observation is not modelled; the after-end emissions of a finished plan are, with
    ``after_end``). ``likelihood="complete"``: ``P(o_1..o_T, the plan ends with o_T)`` — each trace is a
    whole execution, as the scenario sampler writes them (it stops when the plan is finished and samples no
    after-end emission, so ``after_end`` is 0 here). A trace impossible under the model (probability 0) is
    left out and counted.
"""

from __future__ import annotations

import contextlib
import dataclasses
import tempfile
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import IO

import numpy as np

from parc.errors import ConfigError
from parc.evaluation.forward_backward import (
    Confusion,
    Engine,
    FitStructure,
    IntArray,
    Likelihood,
    Params,
    Stats,
    Tables,
    encode,
    make_tables,
)
from parc.evaluation.traces import LabelledTrace
from parc.plan.library import PlanLibrary
from parc.plan.noise import NoiseModel, NoiseSpec

__all__ = ["CHUNK", "FitResult", "FitStructure", "Likelihood", "fit_library", "log_likelihood", "uniform_start"]


def _check_mode(complete: bool, after_end: float) -> float:
    if not 0.0 <= after_end <= 1.0:
        msg = f"after_end: expected a probability in [0, 1], found {after_end}"
        raise ConfigError(msg)
    return 0.0 if complete else after_end


def log_likelihood(
    library: PlanLibrary,
    traces: Iterable[LabelledTrace],
    *,
    likelihood: Likelihood = "prefix",
    after_end: float = 0.01,
    structure: FitStructure | None = None,
) -> tuple[float, int, int]:
    """(total log-likelihood, observations scored, impossible traces left out) of ``traces`` under ``library``."""
    complete = likelihood == "complete"
    ae = _check_mode(complete, after_end)
    st = structure if structure is not None else _structure(library)
    pr = Params.of(library)
    eng = Engine(st, make_tables(st, pr, ae))
    total, n_obs, bad = 0.0, 0, 0
    for tr in traces:  # one at a time: ``traces`` may be a stream (:func:`parc.evaluation.traces.iter_traces`)
        o = encode((tr,), library)[0][0]
        ll = eng.run(o, pr.prior, complete, None, ae > 0)
        if ll is None:
            bad += 1
        else:
            total += ll
            n_obs += len(o)
    return total, n_obs, bad


@dataclass
class FitResult:
    """The fitted library and how EM went (log-likelihood per iteration, before the M-step of each)."""

    library: PlanLibrary
    log_likelihood: list[float]
    n_traces: int
    n_observations: int
    impossible: int
    dropped_symbols: int
    iterations: int
    converged: bool
    notes: list[str] = field(default_factory=list)


def uniform_start(library: PlanLibrary, *, noise_floor: float = 0.02) -> PlanLibrary:
    """``library`` with uniform OR probabilities and goal prior, and every zero noise rate raised to
    ``noise_floor`` (EM never moves a probability away from 0)."""
    rules = tuple(dataclasses.replace(r, probability=1.0 / len(library.rules_for(r.lhs))) for r in library.rules)
    nm = library.noise
    noise = (
        dataclasses.replace(
            nm,
            mislabeled=max(nm.mislabeled, noise_floor),
            missing=max(nm.missing, noise_floor),
            extraneous=max(nm.extraneous, noise_floor),
        )
        if noise_floor > 0
        else nm
    )
    return dataclasses.replace(library, rules=rules, goal_priors=None, noise=noise)


def _m_step(
    st: FitStructure,
    pr: Params,
    tb: Tables,
    stats: Stats,
    *,
    rules: bool,
    priors: bool,
    noise: bool,
    confusion: bool,
    extraneous: bool,
) -> Params:
    act, hp = st.act, st.has_pend
    r = tb.r
    corr = tb.step_p * r[:, 0] * stats.m_corr
    mis = tb.step_p * r[:, 1] * stats.m_mis
    miss = np.zeros(st.n_steps)
    miss[tb.sil] = tb.sp * stats.m_miss[tb.sil]
    ext = np.zeros(st.n_steps)
    ext[hp] = tb.ex_base * stats.m_ext
    new = dataclasses.replace(pr)
    if noise:
        kinds = np.stack([corr, mis, miss, ext], axis=1)
        n_groups = len(pr.rates)
        rates = np.zeros_like(pr.rates)
        for k in range(4):
            rates[:, k] = np.bincount(pr.group[act], weights=kinds[:, k], minlength=n_groups)
        tot = rates.sum(axis=1, keepdims=True)
        new.rates = np.where(tot > 0, rates / np.where(tot > 0, tot, 1.0), pr.rates)
    if confusion:
        assert stats.m_conf is not None
        cc = stats.m_conf
        tot = cc.sum(axis=1, keepdims=True)
        new.confusion = Confusion.from_dense(np.where(tot > 0, cc / np.where(tot > 0, tot, 1.0), pr.confusion.dense()))
    if extraneous:
        ec = stats.m_ec
        if ec.sum() > 0:
            new.extraneous = ec / ec.sum()
    if rules:
        w = np.zeros(st.n_steps)
        w[st.real] = (corr + mis + miss + ext)[st.real]
        with np.errstate(invalid="ignore", divide="ignore"):
            path_post = np.where(tb.step_p[st.p_step] > 0, w[st.p_step] * tb.path_w / tb.step_p[st.p_step], 0.0)
        counts = np.bincount(st.pr_rule, weights=path_post[st.pr_path], minlength=len(pr.q))
        q = pr.q.copy()
        lib = st.library
        rid = {id(x): k for k, x in enumerate(lib.rules)}
        for nt in lib.nonterminals:
            ks = [rid[id(x)] for x in lib.rules_for(nt)]
            tot = float(counts[ks].sum())
            if tot > 0:
                q[ks] = counts[ks] / tot
        new.q = q
    if priors:
        tot = float(stats.goals.sum())
        if tot > 0:
            new.prior = stats.goals / tot
    return new


def _library_of(lib: PlanLibrary, pr: Params, *, confusion: bool, extraneous: bool) -> PlanLibrary:
    rules = tuple(dataclasses.replace(r, probability=float(pr.q[k])) for k, r in enumerate(lib.rules))
    t = lib.terminals
    nm = lib.noise

    def spec(g: int, conf: tuple[tuple[str, float], ...] | None) -> NoiseSpec:
        _, m, s, x = (float(v) for v in pr.rates[g])
        return NoiseSpec(m, s, x, conf)

    overrides: list[tuple[str, NoiseSpec]] = []
    over = dict(nm.overrides)
    for i, a in enumerate(t):
        if a not in over and not confusion:
            continue
        conf = tuple((t[j], p) for j, p in pr.confusion.row(i)) if confusion else ()
        if a in over:
            keep = conf if confusion else over[a].confusion
            overrides.append((a, spec(int(pr.group[i]), keep)))
        elif conf:
            overrides.append((a, spec(0, conf)))
    d = spec(0, None)
    if extraneous:
        dist: tuple[tuple[str, float], ...] | None = tuple(
            (t[j], float(pr.extraneous[j])) for j in range(len(t)) if pr.extraneous[j] > 0
        )
    else:
        dist = nm.extraneous_distribution
    noise = NoiseModel(d.mislabeled, d.missing, d.extraneous, dist, overrides)
    return dataclasses.replace(lib, rules=rules, goal_priors=tuple(pr.prior.tolist()), noise=noise)


@dataclass(frozen=True)
class _EStepTask:
    """One chunk of traces for the E-step (run in a worker process or in-process)."""

    library: PlanLibrary
    params: Params
    obs: tuple[IntArray, ...]
    complete: bool
    after_end: float
    confusion: bool = False  # also the terminals x terminals mislabel counts


_STRUCTURES: dict[PlanLibrary, FitStructure] = {}


def _structure(library: PlanLibrary) -> FitStructure:
    """The structure of ``library``, built once per process."""
    st = _STRUCTURES.get(library)
    if st is None:
        if len(_STRUCTURES) >= 4:
            _STRUCTURES.clear()
        st = _STRUCTURES[library] = FitStructure(library)
    return st


def _e_step(task: _EStepTask) -> list[Stats]:
    st = _structure(task.library)
    eng = Engine(st, make_tables(st, task.params, task.after_end))
    stats = Stats.empty(st, len(task.library.goals), confusion=task.confusion)
    for o in task.obs:
        if eng.run(o, task.params.prior, task.complete, stats, task.after_end > 0) is None:
            stats.impossible += 1
    return [stats]


class _Spool:
    """The training traces as terminal indices, in a temporary file read once per EM iteration: memory does not
    grow with the number of traces (a chunk of :data:`CHUNK` traces at a time; 8 bytes an observation on disk).
    A chunk is ``[n, n lengths, the observations]`` as int64."""

    def __init__(self, traces: Iterable[LabelledTrace], library: PlanLibrary) -> None:
        from parc.errors import SinkError

        index = {t: i for i, t in enumerate(library.terminals)}
        self.n_traces = self.n_obs = self.dropped = 0
        try:
            self.fh: IO[bytes] = tempfile.TemporaryFile()  # noqa: SIM115 (closed by close())
            buf: list[list[int]] = []
            for tr in traces:
                ids = [index[s] for s in tr.observed if s in index]
                self.dropped += len(tr.observed) - len(ids)
                self.n_traces += 1
                self.n_obs += len(ids)
                buf.append(ids)
                if len(buf) == CHUNK:
                    self._write(buf)
                    buf = []
            if buf:
                self._write(buf)
            self.fh.flush()
        except OSError as err:
            msg = f"fit: cannot write the encoded traces to a temporary file ({err.strerror or err})"
            raise SinkError(msg) from err

    def _write(self, chunk: list[list[int]]) -> None:
        head = np.array([len(chunk), *(len(c) for c in chunk)], dtype=np.int64)
        self.fh.write(head.tobytes())
        self.fh.write(np.fromiter((i for c in chunk for i in c), dtype=np.int64).tobytes())

    def chunks(self) -> Iterator[tuple[IntArray, ...]]:
        """The chunks in order, each a tuple of one int64 array per trace (as :func:`encode` gives them)."""
        self.fh.seek(0)
        while head := self.fh.read(8):
            n = int(np.frombuffer(head, dtype=np.int64)[0])
            lengths = np.frombuffer(self.fh.read(8 * n), dtype=np.int64)
            data = np.frombuffer(self.fh.read(8 * int(lengths.sum())), dtype=np.int64)
            yield tuple(np.split(data, np.cumsum(lengths)[:-1]))

    def close(self) -> None:
        self.fh.close()


CHUNK = 50  # traces per E-step task
PROGRESS_MIN_TRACES = 1000  # the bar of the traces within each iteration: on inputs at least this long
CONFUSION_MAX_CELLS = 4_000_000  # confusion fitting: terminals x terminals counts (32 MB), at most 2,000 terminals


def fit_library(
    library: PlanLibrary,
    traces: Iterable[LabelledTrace],
    *,
    likelihood: Likelihood = "prefix",
    after_end: float = 0.01,
    rules: bool = True,
    priors: bool = True,
    noise: bool = True,
    confusion: bool = False,
    extraneous_distribution: bool = False,
    max_iter: int = 100,
    tol: float = 1e-6,
    callback: Callable[[int, float], None] | None = None,
    workers: int | None = 1,
    scheduler: str | None = None,
    progress: bool = False,
) -> FitResult:
    """EM from ``library``'s current probabilities (see the module docstring); stops when the log-likelihood
    per observation improves by less than ``tol`` or after ``max_iter`` iterations. The E-step runs on
    ``workers`` processes (1: in this process) or a Dask cluster (``scheduler``), :data:`CHUNK` traces a task;
    ``progress``: a bar of the traces done per iteration on standard error (a terminal only, from
    :data:`PROGRESS_MIN_TRACES` traces). Memory: the structure and O(steps + terminals) numbers per worker (no
    steps x terminals or terminals² table; the confusion fit alone needs terminals², refused past
    :data:`CONFUSION_MAX_CELLS`), nothing per trace: ``traces`` is read once (it may be a stream such as
    :func:`parc.evaluation.traces.iter_traces`) into a temporary file of terminal indices, which each iteration
    reads again a chunk at a time, a few chunks a worker in flight; the statistics are summed in chunk order (the
    same sums whatever the workers)."""
    from parc.scoring.executor import default_workers, open_executor, stream_tasks
    from parc.scoring.progress import Progress

    if max_iter < 1:
        msg = f"max_iter: expected >= 1, found {max_iter}"
        raise ConfigError(msg)
    n_t = len(library.terminals)
    if confusion and n_t * n_t > CONFUSION_MAX_CELLS:
        msg = (
            f"fit: fitting the confusion distributions of {n_t:,} terminals means a table of {n_t:,}² = "
            f"{n_t * n_t:,} numbers (at most {CONFUSION_MAX_CELLS:,}: {int(CONFUSION_MAX_CELLS**0.5):,} terminals); "
            "fit without --confusion (the rates, rules and priors are fitted in memory linear in the terminals)"
        )
        raise ConfigError(msg)
    complete = likelihood == "complete"
    ae = _check_mode(complete, after_end)
    st = _structure(library)
    pr = Params.of(library)
    spool = _Spool(traces, library)
    n, dropped = spool.n_traces, spool.dropped
    hist: list[float] = []
    converged = False
    stats = None
    it = 0
    window = 64 if scheduler else 4 * (workers or default_workers())
    with contextlib.closing(spool), open_executor(workers=workers, scheduler=scheduler) as ex:
        for it in range(1, max_iter + 1):
            tb = make_tables(st, pr, ae)
            tasks = (_EStepTask(library, pr, c, complete, ae, confusion) for c in spool.chunks())
            stats = Stats.empty(st, len(library.goals), confusion=confusion)
            enabled = progress and n >= PROGRESS_MIN_TRACES
            with Progress(n, f"parc library fit: iteration {it}", enabled=enabled) as bar:
                for task, parts in stream_tasks(ex, _e_step, tasks, window=window):
                    for part in parts:
                        stats.add(part)
                    bar.update(len(task.obs))
            if stats.n_traces == 0:
                msg = f"fit: every one of the {n} traces is impossible under the library" + (
                    " (likelihood 'complete': traces that do not end their plan? try 'prefix')" if complete else ""
                )
                raise ConfigError(msg)
            hist.append(stats.log_lik)
            if callback is not None:
                callback(it, stats.log_lik)
            if len(hist) > 1 and abs(hist[-1] - hist[-2]) <= tol * max(1, stats.n_obs):
                converged = True
                break
            pr = _m_step(
                st,
                pr,
                tb,
                stats,
                rules=rules,
                priors=priors,
                noise=noise,
                confusion=confusion,
                extraneous=extraneous_distribution,
            )
    fitted = _library_of(library, pr, confusion=confusion, extraneous=extraneous_distribution)
    assert stats is not None
    notes = []
    zero = [k for k in ("mislabeled", "missing", "extraneous") if noise and getattr(library.noise, k) == 0]
    if zero:
        notes.append(
            f"{', '.join(zero)} started at 0 and EM keeps a zero at zero (start from uniform_start / --init uniform)"
        )
    if stats.impossible:
        notes.append(f"{stats.impossible} traces are impossible under the library and were left out")
    if dropped:
        notes.append(f"{dropped} observations are not terminals of the library and were ignored")
    return FitResult(fitted, hist, stats.n_traces, stats.n_obs, stats.impossible, dropped, it, converged, notes)
