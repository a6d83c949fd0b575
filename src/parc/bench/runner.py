"""The shared runner of the trial-based experiments (fig7, accuracy, ceiling) and the summary scaffolding.

:class:`Runner` runs grids of (library × noise × recognizer × scenario) trials on one executor. Each
finished batch of trials is appended at once to ``<out>/<experiment>_trials[_<grid>].jsonl``, so a killed
run leaves what it had done; with ``resume`` the trials already in that file (same seed, same libraries)
are reused and only the others run. The progress bar counts the trials left; batches of all settings are
interleaved so that its estimate of the time left holds while slow and fast recognizers run side by side.

:func:`header` and :func:`finish` write the parts every summary shares (the command, the machine, the
files) and the CSV tables, plots and ``run.json``.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import sys
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from parc.bench.config import BenchConfig, ExperimentResult
from parc.bench.specs import NoiseCondition, RecognizerSpec, resolve_library
from parc.bench.trials import BATCH, TrialResult, TrialTask, run_task, trial_seed
from parc.errors import ConfigError, RecognitionError, SinkError
from parc.plan.library import PlanLibrary
from parc.scoring import report
from parc.scoring.executor import default_workers, run_tasks
from parc.scoring.progress import Progress
from parc.synth.scenarios import Scenario, sample_scenarios

__all__ = ["Grid", "Runner", "finish", "header", "libraries", "out_dir", "probe"]

PlotFn = Callable[[Path], list[Path]]


def _library_label(spec: str | Path | PlanLibrary, lib: PlanLibrary) -> str:
    if isinstance(spec, PlanLibrary):
        return lib.name or "library"
    p = Path(str(spec))
    return p.stem if p.suffix and p.exists() else str(spec)


def libraries(cfg: BenchConfig) -> list[tuple[str, PlanLibrary]]:
    """(label, library) for each ``--library``; labels must differ."""
    out = []
    for spec in cfg.libraries:
        lib = resolve_library(spec)
        out.append((_library_label(spec, lib), lib))
    labels = [x for x, _ in out]
    if len(set(labels)) != len(labels):
        msg = f"--library: the same library given twice ({', '.join(labels)})"
        raise ConfigError(msg)
    if not out:
        msg = "--library: expected at least one library"
        raise ConfigError(msg)
    return out


def probe(library: PlanLibrary, spec: RecognizerSpec, seed: int) -> str | None:
    """None if ``spec`` works on ``library``; else why not (e.g. the exact recognizer refuses it)."""
    try:
        rec = spec.create(library, seed)
        rec.reset()
        _ = rec.belief
    except RecognitionError as err:
        return f"{spec.label} skipped on {library.name or 'library'}: {err}"
    return None


def out_dir(cfg: BenchConfig) -> Path | None:
    """The output folder, created; None without ``--out``."""
    if cfg.out is None:
        return None
    p = Path(cfg.out)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        msg = f"--out {p}: cannot create the output folder ({err.strerror or err})"
        raise SinkError(msg) from err
    return p


@dataclass
class Grid:
    """The trials of one grid, in trial order, and the settings skipped (with why)."""

    results: list[TrialResult]
    skipped: list[str]
    resumed: int = 0


def _fingerprint(library: PlanLibrary) -> int:
    return zlib.crc32(repr(library).encode("utf-8"))


def _result_to_json(r: TrialResult) -> str:
    return json.dumps(dataclasses.asdict(r), separators=(",", ":"))


def _result_from_json(d: dict[str, Any]) -> TrialResult:
    tup = {k: tuple(v) for k, v in d.items() if isinstance(v, list) and k != "posteriors"}
    post = d.get("posteriors")
    return TrialResult(**{**d, **tup, "posteriors": None if post is None else tuple(tuple(p) for p in post)})


_TrialKey = tuple[str, str, str, int]  # library label, noise label, recognizer label, scenario index


class _TrialLog:
    """The per-trial JSON lines file of one grid: read for ``--resume``, appended to as batches finish."""

    def __init__(self, path: Path, meta: dict[str, Any], resume: bool) -> None:
        self.path = path
        self.done: dict[_TrialKey, TrialResult] = {}
        if resume and path.is_file():
            self._read(meta)
        try:
            self._fh = path.open("w", encoding="utf-8")
            self._fh.write(json.dumps({"meta": meta}) + "\n")
            for r in self.done.values():  # kept: the file stays complete for a later --resume
                self._fh.write(_result_to_json(r) + "\n")
            self._fh.flush()
        except OSError as err:
            msg = f"{path}: cannot write the per-trial results ({err.strerror or err})"
            raise SinkError(msg) from err

    def _read(self, meta: dict[str, Any]) -> None:
        with self.path.open(encoding="utf-8") as fh:
            lines = fh.read().splitlines()
        try:
            old = json.loads(lines[0])["meta"] if lines else None
        except (json.JSONDecodeError, KeyError, TypeError) as err:
            msg = f"--resume: {self.path}:1: expected the header of a parc bench trial file"
            raise ConfigError(msg) from err
        if old is None:
            return
        for key in ("experiment", "grid", "seed", "record_posteriors"):
            if old.get(key) != meta[key]:
                msg = (
                    f"--resume: {self.path} was written with {key} {old.get(key)!r}, this run has {meta[key]!r}; "
                    "rerun with the same settings, or without --resume to start afresh"
                )
                raise ConfigError(msg)
        same_libs = {k for k, v in meta["libraries"].items() if old.get("libraries", {}).get(k) == v}
        for lineno, line in enumerate(lines[1:], start=2):
            try:
                r = _result_from_json(json.loads(line))
            except (json.JSONDecodeError, TypeError):
                break  # a line cut short by a kill: the trials after it are run again
            except ValueError as err:
                msg = f"--resume: {self.path}:{lineno}: not a trial record ({err})"
                raise ConfigError(msg) from err
            if r.library in same_libs:
                self.done[(r.library, r.noise, r.recognizer, r.scenario)] = r

    def append(self, results: Sequence[TrialResult]) -> None:
        for r in results:
            self._fh.write(_result_to_json(r) + "\n")
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


class Runner:
    """Runs grids of (library × noise × recognizer × scenario) trials on one executor."""

    def __init__(self, cfg: BenchConfig, executor: cf.Executor, name: str, out: Path | None = None) -> None:
        self.cfg = cfg
        self.executor = executor
        self.name = name
        self.out = out
        self.workers = 1 if cfg.workers == 1 and not cfg.scheduler else (cfg.workers or default_workers())
        self._probed: dict[tuple[PlanLibrary, RecognizerSpec], str | None] = {}
        self._scenarios: dict[tuple[PlanLibrary, int], list[Scenario]] = {}
        self.files: list[Path] = []

    def scenarios(self, library: PlanLibrary, n: int) -> list[Scenario]:
        key = (library, n)
        if key not in self._scenarios:
            self._scenarios[key] = sample_scenarios(library, n, seed=self.cfg.seed)
        return self._scenarios[key]

    def _log(self, libs: Sequence[tuple[str, PlanLibrary]], grid: str, record_posteriors: bool) -> _TrialLog | None:
        if self.out is None:
            return None
        slug = "" if grid == "trials" else "_" + grid.replace(" ", "-")
        path = self.out / f"{self.name}_trials{slug}.jsonl"
        meta = {
            "experiment": self.name,
            "grid": grid,
            "seed": self.cfg.seed,
            "record_posteriors": record_posteriors,
            "libraries": {lab: _fingerprint(lib) for lab, lib in libs},
        }
        log = _TrialLog(path, meta, self.cfg.resume)
        self.files.append(path)
        return log

    def grid(
        self,
        libs: Sequence[tuple[str, PlanLibrary]],
        specs: Sequence[RecognizerSpec],
        conds: Sequence[NoiseCondition],
        n: int,
        *,
        label: str,
        record_posteriors: bool = False,
    ) -> Grid:
        log = self._log(libs, label, record_posteriors)
        done = log.done if log is not None else {}
        per_setting: list[list[TrialTask]] = []
        reused: list[TrialResult] = []
        skipped: list[str] = []
        index = 0
        for lib_label, lib in libs:
            for cond in conds:
                lib_c = cond.apply(lib)
                scen = self.scenarios(lib_c, n)
                for spec in specs:
                    key = (lib_c, spec)
                    if key not in self._probed:
                        self._probed[key] = probe(lib_c, spec, self.cfg.seed)
                    if self._probed[key] is not None:
                        skipped.append(f"{self._probed[key]} (noise {cond.label})")
                        continue
                    todo = []
                    for start in range(0, n, BATCH):  # a batch is reused whole or run again whole
                        ids = range(start, min(n, start + BATCH))
                        old = [done.get((lib_label, cond.label, spec.label, scen[i].index)) for i in ids]
                        if all(r is not None for r in old):
                            reused += [
                                dataclasses.replace(r, index=index + i) for i, r in zip(ids, old, strict=True) if r
                            ]
                            continue
                        for i in ids:
                            seed = trial_seed(self.cfg.seed, lib_label, cond.label, spec.label, i)
                            todo.append((index + i, scen[i], seed))
                    index += n
                    per_setting.append(
                        [
                            TrialTask(lib_c, lib_label, spec, cond.label, tuple(batch), record_posteriors)
                            for batch in _batches(todo, index - n)
                        ]
                    )
        # round robin over the settings: the rate seen so far is the rate of the whole grid (an honest ETA)
        rounds = max((len(s) for s in per_setting), default=0)
        tasks = [s[j] for j in range(rounds) for s in per_setting if j < len(s)]
        sizes = [len(t.trials) for t in tasks]
        on_done = None if log is None else (lambda _i, rs: log.append(rs))
        try:
            with Progress(sum(sizes), f"{self.name} {label}", enabled=self.cfg.progress) as bar:
                results = run_tasks(self.executor, run_task, tasks, sizes=sizes, progress=bar, on_done=on_done)
        except KeyboardInterrupt:
            if log is not None:
                print(
                    f"parc bench: interrupted; the finished trials are in {log.path} "
                    "(rerun the same command with --resume to go on)",
                    file=sys.stderr,
                )
            raise
        finally:
            if log is not None:
                log.close()
        if reused and log is not None:
            print(f"parc bench: {self.name} {label}: {len(reused)} trials reused from {log.path}", file=sys.stderr)
        return Grid(sorted(results + reused, key=lambda r: r.index), skipped, len(reused))


def _batches(todo: list[tuple[int, Scenario, int]], first: int) -> list[list[tuple[int, Scenario, int]]]:
    """``todo`` (trials of one setting, global indices from ``first``) cut at multiples of :data:`BATCH`."""
    out: dict[int, list[tuple[int, Scenario, int]]] = {}
    for t in todo:
        out.setdefault((t[0] - first) // BATCH, []).append(t)
    return list(out.values())


def machine_line(m: dict[str, Any]) -> str:
    """The machine and software versions in one line (from :func:`parc.scoring.report.machine_info`)."""
    return (
        f"{m['platform']}, {m['cpu']}, {m['usable_cpus']} usable of {m['cpu_count']} CPUs; "
        f"Python {m['python']}, numpy {m['numpy']}, parc {m['parc']}"
        + (f" ({m['git_commit']})" if m.get("git_commit") else "")
    )


def header(cfg: BenchConfig, name: str, title: str, libs: Sequence[tuple[str, PlanLibrary]]) -> list[str]:
    """The first lines of every summary: title, command, libraries, seed, machine."""
    m = cfg.machine if cfg.machine is not None else report.machine_info()
    lines = [f"# parc bench {name}: {title}", ""]
    if cfg.command:
        lines += ["```", cfg.command, "```", ""]
    lines += [
        f"- libraries: {', '.join(f'{label} ({len(lib.goals)} goals, {len(lib.terminals)} actions)' for label, lib in libs)}",
        f"- seed {cfg.seed}, {cfg.trials} trials per setting",
        f"- machine: {machine_line(m)}",
        "",
    ]
    return lines


def finish(
    cfg: BenchConfig,
    name: str,
    out: Path | None,
    tables: dict[str, list[dict[str, Any]]],
    lines: list[str],
    plot_fns: Sequence[PlotFn],
    skipped: Sequence[str],
    extra: dict[str, Any] | None = None,
    *,
    trial_files: Sequence[Path] = (),
    resumed: int = 0,
) -> ExperimentResult:
    """Write the CSV tables, plots, ``summary.md`` and ``run.json``; the result."""
    notes: list[str] = []
    files: list[Path] = []
    if skipped:
        lines += ["## Skipped", "", *[f"- {s}" for s in dict.fromkeys(skipped)], ""]
    if resumed:
        notes.append(f"{resumed} trials were reused from a previous run (--resume)")
    if out is not None:
        for tname, rows in tables.items():
            files.append(report.write_csv(out / f"{tname}.csv", rows))
        if cfg.plots and plot_fns:
            if report.plots_available():
                for fn in plot_fns:
                    files.extend(fn(out))
            else:
                notes.append("matplotlib is not installed: no PNG plots (pip install 'parc-robotics[bench]')")
        files.extend(trial_files)
        lines += ["## Files", "", *[f"- `{f.name}`" for f in files], ""]
        if notes:
            lines += ["## Notes", "", *[f"- {n}" for n in notes], ""]
        summary = "\n".join(lines)
        files.append(report.write_text(out / "summary.md", summary))
        meta = {
            "experiment": name,
            "command": cfg.command,
            "seed": cfg.seed,
            "trials": cfg.trials,
            "machine": cfg.machine if cfg.machine is not None else report.machine_info(),
            **(extra or {}),
        }
        files.append(report.write_json(out / "run.json", meta))
    else:
        summary = "\n".join(lines)
    for n in notes:
        print(f"parc bench: note: {n}", file=sys.stderr)
    return ExperimentResult(name, out, tables, summary, files, notes, list(dict.fromkeys(skipped)), resumed)
