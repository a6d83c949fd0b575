"""``parc bench cost``: time per observation (median, p95, max), initialisation time, peak memory (Table I).

Measured serially in this process (parallel workers would disturb the timings). Each finished setting's
row is appended at once to ``<out>/cost_rows.jsonl``; with ``resume`` the rows of a previous run with the
same seed, trials and repeats are reused.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
import tracemalloc
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from parc.bench import plots, tables
from parc.bench.config import BenchConfig, ExperimentResult
from parc.bench.runner import finish, header, libraries, out_dir, probe
from parc.bench.specs import RecognizerSpec
from parc.bench.trials import trial_seed
from parc.errors import SinkError
from parc.plan.library import PlanLibrary
from parc.scoring import report
from parc.scoring.metrics import percentile
from parc.scoring.progress import Progress
from parc.synth.scenarios import Scenario, sample_scenarios

__all__ = ["run_cost"]


def _measure(
    spec: RecognizerSpec, library: PlanLibrary, scenarios: Sequence[Scenario], seed: int
) -> tuple[float, list[int]]:
    t0 = time.perf_counter_ns()
    rec = spec.create(library, seed)
    rec.reset()
    init = time.perf_counter_ns() - t0
    times: list[int] = []
    for s in scenarios:
        rec.reset()
        for sym in s.observed:
            t = time.perf_counter_ns()
            rec.observe(sym)
            times.append(time.perf_counter_ns() - t)
    return init / 1e6, times


def _peak_memory(spec: RecognizerSpec, library: PlanLibrary, scenarios: Sequence[Scenario], seed: int) -> float:
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        rec = spec.create(library, seed)
        for s in scenarios:
            rec.reset()
            for sym in s.observed:
                rec.observe(sym)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return (peak - base) / 2**20


def _median(v: list[float]) -> float:
    return statistics.median(v) if v else math.nan


def _cost_row(
    cfg: BenchConfig, lib_label: str, noise: str, spec: RecognizerSpec, lib: PlanLibrary, scen: Sequence[Scenario],
    bar: Progress,
) -> dict[str, Any]:  # fmt: skip
    _measure(spec, lib, scen[:1], cfg.seed)  # warm-up (imports, caches)
    inits: list[float] = []
    med: list[float] = []
    p95: list[float] = []
    mx: list[float] = []
    mean: list[float] = []
    n_obs = 0
    for rep in range(cfg.repeats):
        init, times = _measure(spec, lib, scen, trial_seed(cfg.seed, lib_label, noise, spec.label, rep))
        ms = [t / 1e6 for t in times]
        n_obs = len(ms)
        inits.append(init)
        if ms:
            med.append(statistics.median(ms))
            p95.append(percentile(ms, 95))
            mx.append(max(ms))
            mean.append(statistics.fmean(ms))
        bar.update()
    mem = _peak_memory(spec, lib, scen, cfg.seed)
    bar.update()
    return {
        "library": lib_label,
        "noise": noise,
        "recognizer": spec.label,
        "n_particles": spec.n_particles if spec.n_particles is not None else "",
        "init_ms": _median(inits),
        "obs_median_ms": _median(med),
        "obs_p95_ms": _median(p95),
        "obs_max_ms": _median(mx),
        "obs_mean_ms": _median(mean),
        "peak_mem_mb": mem,
        "observations": n_obs,
        "repeats": cfg.repeats,
    }


class _RowLog:
    """``cost_rows.jsonl``: the rows measured so far (one per setting), for --resume."""

    def __init__(self, path: Path, meta: dict[str, Any], resume: bool) -> None:
        self.path = path
        self.done: dict[tuple[str, str, str], dict[str, Any]] = {}
        if resume and path.is_file():
            lines = path.read_text(encoding="utf-8").splitlines()
            try:
                same = bool(lines) and json.loads(lines[0]).get("meta") == meta
                for line in lines[1:] if same else []:
                    r = json.loads(line)
                    self.done[(r["library"], r["noise"], r["recognizer"])] = r
            except (json.JSONDecodeError, KeyError, AttributeError):
                pass  # a line cut short by a kill: that setting is measured again
        try:
            self._fh = path.open("w", encoding="utf-8")
            self._fh.write(json.dumps({"meta": meta}) + "\n")
            for r in self.done.values():
                self._fh.write(json.dumps(r) + "\n")
            self._fh.flush()
        except OSError as err:
            msg = f"{path}: cannot write the measured rows ({err.strerror or err})"
            raise SinkError(msg) from err

    def append(self, row: dict[str, Any]) -> None:
        self._fh.write(json.dumps(row) + "\n")
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


def run_cost(cfg: BenchConfig) -> ExperimentResult:
    """Time per observation (median, p95, max), initialisation time and peak memory, per recognizer.

    Measured serially in this process (parallel workers would disturb the timings), on ``trials``
    scenarios per repeat; each figure is the median over ``repeats`` repeats. Memory is the tracemalloc
    peak (Python and numpy allocations) of building the recognizer and running one repeat.
    """
    cfg.check()
    cfg.machine = report.machine_info()
    libs, specs, conds = libraries(cfg), cfg.specs(), cfg.conditions()
    out = out_dir(cfg)
    log = None
    if out is not None:
        meta = {"experiment": "cost", "seed": cfg.seed, "trials": cfg.trials, "repeats": cfg.repeats}
        log = _RowLog(out / "cost_rows.jsonl", meta, cfg.resume)
    rows: list[dict[str, Any]] = []
    skipped: list[str] = []
    resumed = 0
    total = len(libs) * len(conds) * len(specs) * (cfg.repeats + 1)
    try:
        with Progress(total, "cost runs", enabled=cfg.progress) as bar:
            for lib_label, lib in libs:
                for cond in conds:
                    lib_c = cond.apply(lib)
                    scen = sample_scenarios(lib_c, cfg.trials, seed=cfg.seed)
                    for spec in specs:
                        reason = probe(lib_c, spec, cfg.seed)
                        old = log.done.get((lib_label, cond.label, spec.label)) if log is not None else None
                        if reason is not None or old is not None:
                            if reason is not None:
                                skipped.append(f"{reason} (noise {cond.label})")
                            else:
                                rows.append(old)  # type: ignore[arg-type]
                                resumed += 1
                            bar.update(cfg.repeats + 1)
                            continue
                        row = _cost_row(cfg, lib_label, cond.label, spec, lib_c, scen, bar)
                        rows.append(row)
                        if log is not None:
                            log.append(row)
    except KeyboardInterrupt:
        if log is not None:
            print(
                f"parc bench: interrupted; the measured rows are in {log.path} (rerun with --resume)", file=sys.stderr
            )
        raise
    finally:
        if log is not None:
            log.close()
    result = {"cost": rows}
    lines = header(cfg, "cost", "time and memory per observation (Table I, plan-recognition row)", libs)
    lines += [
        f"Measured serially in one process; {cfg.trials} scenarios per repeat, each figure the median over {cfg.repeats} repeats.",
        "Peak memory: tracemalloc peak (Python + numpy allocations) while building the recognizer and running one repeat.",
        "",
        tables.COST.markdown(rows),
        "",
        "## The authors' numbers (for comparison)",
        "",
        *[f"- {k}: {v}" for k, v in report.AUTHORS_REFERENCE.items() if "ms" in v or "Table I" in k],
        "",
    ]

    def plot(d: Path) -> list[Path]:
        return plots.cost(rows, d)

    trial_files = [log.path] if log is not None else []
    return finish(
        cfg, "cost", out, result, lines, [plot], skipped, {"repeats": cfg.repeats}, trial_files=trial_files,
        resumed=resumed,
    )  # fmt: skip
