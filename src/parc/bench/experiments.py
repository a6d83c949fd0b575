"""The experiments of ``parc bench``: fig7, accuracy (with noise and particle sweeps), cost, ceiling.

Each takes a :class:`BenchConfig`, runs its trials through an executor (processes by default, Dask with
``scheduler``), and writes CSV tables, PNG plots (when matplotlib is installed) and ``summary.md`` into
``config.out``; it returns an :class:`ExperimentResult` with the same tables.

Reproducibility: scenario ``i`` of a noise condition is ``sample_scenarios(library.with_noise(c), n,
seed=seed)[i]`` and the recognizer of trial ``i`` is seeded with :func:`~parc.bench.trials.trial_seed`
of (seed, library, noise, recognizer, i): the same seed gives the same numbers on any executor.

>>> from parc.bench.experiments import BenchConfig
>>> BenchConfig(trials=10).trials
10
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import shlex
import statistics
import sys
import time
import tracemalloc
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from parc.bench import aggregate, report
from parc.bench.executor import default_workers, open_executor, run_tasks
from parc.bench.metrics import kl_divergence, mean_and_se, percentile, total_variation
from parc.bench.progress import Progress
from parc.bench.specs import NoiseCondition, RecognizerSpec, parse_noise_list, parse_recognizers, resolve_library
from parc.bench.trials import TrialResult, TrialTask, run_task, trial_seed
from parc.errors import ConfigError, RecognitionError
from parc.plan.library import PlanLibrary
from parc.synth.scenarios import Scenario, sample_scenarios

__all__ = [
    "DEFAULT_PARTICLES",
    "BenchConfig",
    "ExperimentResult",
    "run_accuracy",
    "run_ceiling",
    "run_cost",
    "run_fig7",
]

DEFAULT_PARTICLES = (50, 100, 200, 500, 1000, 2000, 5000, 10000, 100000)
NOISE_TYPES = ("mislabeled", "missing", "extraneous")


@dataclass
class BenchConfig:
    """Settings shared by the experiments (the CLI's options)."""

    libraries: Sequence[str | Path | PlanLibrary] = ("exp2",)
    recognizers: Sequence[str | RecognizerSpec] = ("pf:1000", "exact")
    noise: Sequence[str | NoiseCondition] = ("clean", "paper")
    trials: int = 100
    seed: int = 0
    out: str | Path | None = None
    workers: int | None = None
    scheduler: str | None = None
    progress: bool = True
    plots: bool = True
    command: str | None = None
    # accuracy
    noise_sweep: bool = False
    particle_sweep: bool = False
    levels: Sequence[float] = (0.0, 0.1, 0.2, 0.3, 0.4)
    particles: Sequence[int] = DEFAULT_PARTICLES
    sweep_trials: int | None = None
    # cost
    repeats: int = 5
    # the machine and code version, recorded when the experiment starts (filled in by the experiments)
    machine: dict[str, Any] | None = None

    def specs(self) -> list[RecognizerSpec]:
        out: list[RecognizerSpec] = []
        for r in self.recognizers:
            out.extend([r] if isinstance(r, RecognizerSpec) else parse_recognizers(str(r)))
        labels = [s.label for s in out]
        dup = sorted({x for x in labels if labels.count(x) > 1})
        if dup or not out:
            msg = f"--recognizers: {', '.join(dup)} given more than once" if dup else "--recognizers: none given"
            raise ConfigError(msg)
        return out

    def conditions(self) -> list[NoiseCondition]:
        conds = [c for c in self.noise if isinstance(c, NoiseCondition)]
        return conds + parse_noise_list([str(c) for c in self.noise if not isinstance(c, NoiseCondition)] or None)

    def check(self) -> None:
        if self.trials < 1:
            msg = f"--trials: expected at least 1 trial, found {self.trials}"
            raise ConfigError(msg)
        if self.repeats < 1:
            msg = f"--repeats: expected at least 1, found {self.repeats}"
            raise ConfigError(msg)
        if self.sweep_trials is not None and self.sweep_trials < 1:
            msg = f"--sweep-trials: expected at least 1, found {self.sweep_trials}"
            raise ConfigError(msg)
        if any(not 0.0 <= x < 1.0 for x in self.levels):
            msg = f"--levels: expected noise rates in [0, 1), found {list(self.levels)}"
            raise ConfigError(msg)
        if any(int(n) < 1 for n in self.particles):
            msg = f"--particles: expected positive particle counts, found {list(self.particles)}"
            raise ConfigError(msg)


@dataclass
class ExperimentResult:
    """What an experiment produced: its tables (lists of row dicts), files written, Markdown summary."""

    name: str
    out: Path | None
    tables: dict[str, list[dict[str, Any]]]
    summary: str
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)


# -- helpers ------------------------------------------------------------------------------------
def _library_label(spec: str | Path | PlanLibrary, lib: PlanLibrary) -> str:
    if isinstance(spec, PlanLibrary):
        return lib.name or "library"
    p = Path(str(spec))
    return p.stem if p.suffix and p.exists() else str(spec)


def _libraries(cfg: BenchConfig) -> list[tuple[str, PlanLibrary]]:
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


def _probe(library: PlanLibrary, spec: RecognizerSpec, seed: int) -> str | None:
    """None if ``spec`` works on ``library``; else why not (e.g. the exact recognizer refuses it)."""
    try:
        rec = spec.build(library, seed)
        rec.reset()
        _ = rec.belief
    except RecognitionError as err:
        return f"{spec.label} skipped on {library.name or 'library'}: {err}"
    return None


@dataclass
class _Grid:
    results: list[TrialResult]
    skipped: list[str]


class _Runner:
    """Runs grids of (library × noise × recognizer × scenario) trials on one executor."""

    def __init__(self, cfg: BenchConfig, executor: cf.Executor, name: str) -> None:
        self.cfg = cfg
        self.executor = executor
        self.name = name
        self.workers = 1 if cfg.workers == 1 and not cfg.scheduler else (cfg.workers or default_workers())
        self._probed: dict[tuple[PlanLibrary, RecognizerSpec], str | None] = {}
        self._scenarios: dict[tuple[PlanLibrary, int], list[Scenario]] = {}

    def scenarios(self, library: PlanLibrary, n: int) -> list[Scenario]:
        key = (library, n)
        if key not in self._scenarios:
            self._scenarios[key] = sample_scenarios(library, n, seed=self.cfg.seed)
        return self._scenarios[key]

    def grid(
        self,
        libs: Sequence[tuple[str, PlanLibrary]],
        specs: Sequence[RecognizerSpec],
        conds: Sequence[NoiseCondition],
        n: int,
        *,
        label: str,
        record_posteriors: bool = False,
    ) -> _Grid:
        tasks: list[TrialTask] = []
        sizes: list[int] = []
        skipped: list[str] = []
        index = 0
        for lib_label, lib in libs:
            for cond in conds:
                lib_c = cond.apply(lib)
                scen = self.scenarios(lib_c, n)
                for spec in specs:
                    key = (lib_c, spec)
                    if key not in self._probed:
                        self._probed[key] = _probe(lib_c, spec, self.cfg.seed)
                    if self._probed[key] is not None:
                        skipped.append(f"{self._probed[key]} (noise {cond.label})")
                        continue
                    trials = [
                        (index + i, scen[i], trial_seed(self.cfg.seed, lib_label, cond.label, spec.label, i))
                        for i in range(n)
                    ]
                    index += n
                    chunk = max(1, min(50, math.ceil(n / (4 * self.workers))))
                    for j in range(0, n, chunk):
                        part = tuple(trials[j : j + chunk])
                        tasks.append(TrialTask(lib_c, lib_label, spec, cond.label, part, record_posteriors))
                        sizes.append(len(part))
        total = sum(sizes)
        with Progress(total, f"{self.name} {label}", enabled=self.cfg.progress) as bar:
            results = run_tasks(self.executor, run_task, tasks, sizes=sizes, progress=bar)
        return _Grid(results, skipped)


def _out_dir(cfg: BenchConfig, name: str) -> Path | None:
    if cfg.out is None:
        return None
    p = Path(cfg.out)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        from parc.errors import SinkError

        msg = f"--out {p}: cannot create the output folder ({err.strerror or err})"
        raise SinkError(msg) from err
    return p


def _header(cfg: BenchConfig, name: str, title: str, libs: Sequence[tuple[str, PlanLibrary]]) -> list[str]:
    m = cfg.machine if cfg.machine is not None else report.machine_info()
    lines = [f"# parc bench {name}: {title}", ""]
    if cfg.command:
        lines += ["```", cfg.command, "```", ""]
    lines += [
        f"- libraries: {', '.join(f'{label} ({len(lib.goals)} goals, {len(lib.terminals)} actions)' for label, lib in libs)}",
        f"- seed {cfg.seed}, {cfg.trials} trials per setting",
        f"- machine: {m['platform']}, {m['cpu']}, {m['usable_cpus']} usable of {m['cpu_count']} CPUs; "
        f"Python {m['python']}, numpy {m['numpy']}, parc {m['parc']}"
        + (f" ({m['git_commit']})" if m["git_commit"] else ""),
        "",
    ]
    return lines


def _finish(
    cfg: BenchConfig,
    name: str,
    out: Path | None,
    tables: dict[str, list[dict[str, Any]]],
    lines: list[str],
    plot_fns: Sequence[Any],
    skipped: Sequence[str],
    extra: dict[str, Any] | None = None,
) -> ExperimentResult:
    notes: list[str] = []
    files: list[Path] = []
    if skipped:
        lines += ["## Skipped", "", *[f"- {s}" for s in dict.fromkeys(skipped)], ""]
    if out is not None:
        for tname, rows in tables.items():
            files.append(report.write_csv(out / f"{tname}.csv", rows))
        if cfg.plots and plot_fns:
            if report.plots_available():
                for fn in plot_fns:
                    files.extend(fn(out))
            else:
                notes.append("matplotlib is not installed: no PNG plots (pip install 'parc[bench]')")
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
    return ExperimentResult(name, out, tables, summary, files, notes, list(dict.fromkeys(skipped)))


_STYLES = ("-", "--", ":", "-.")


def _style(cond_labels: Sequence[str], rec_labels: Sequence[str], cond: str, rec: str) -> dict[str, Any]:
    colours = ("C0", "C3", "C2", "C1", "C4", "C5", "C6", "C7", "C8", "C9")
    ci = rec_labels.index(rec) % len(colours)
    si = cond_labels.index(cond) % len(_STYLES)
    return {"color": colours[ci], "linestyle": _STYLES[si], "marker": "o", "markersize": 3}


def _curve_plot(
    rows: Sequence[dict[str, Any]],
    lib: str,
    x: str,
    xlabel: str,
    path: Path,
    title: str,
) -> Path:
    fig, axes = report.new_figure(3)
    sel = [r for r in rows if r["library"] == lib]
    conds = list(dict.fromkeys(r["noise"] for r in sel))
    recs = list(dict.fromkeys(r["recognizer"] for r in sel))
    for rec in recs:
        for cond in conds:
            pts = [r for r in sel if r["recognizer"] == rec and r["noise"] == cond]
            xs = [r[x] for r in pts]
            st = _style(conds, recs, cond, rec)
            for ax, col in zip(axes, ("mean_rank", "top1", "p_true"), strict=True):
                ax.plot(xs, [r[col] for r in pts], label=f"{rec}, {cond}", **st)
    axes[0].set_ylabel("average rank of the true goal")
    axes[1].set_ylabel("top-1 accuracy")
    axes[2].set_ylabel("P(true goal)")
    axes[0].invert_yaxis()
    for ax in axes:
        ax.set_xlabel(xlabel)
    axes[1].set_ylim(-0.02, 1.02)
    axes[2].set_ylim(-0.02, 1.02)
    axes[1].legend(fontsize=7, loc="lower right")
    fig.suptitle(title, fontsize=10)
    return report.save_figure(fig, path)


# -- fig7 ---------------------------------------------------------------------------------------
def run_fig7(cfg: BenchConfig) -> ExperimentResult:
    """Average rank, top-1 and P(true goal) by observation and by completion, per recognizer and noise."""
    cfg.check()
    cfg.machine = report.machine_info()
    libs, specs, conds = _libraries(cfg), cfg.specs(), cfg.conditions()
    out = _out_dir(cfg, "fig7")
    with open_executor(workers=cfg.workers, scheduler=cfg.scheduler) as ex:
        g = _Runner(cfg, ex, "fig7").grid(libs, specs, conds, cfg.trials, label="trials")
    obs = aggregate.by_observation(g.results)
    comp = aggregate.by_completion(g.results)
    summ = aggregate.summary(g.results)
    tables = {"fig7_by_observation": obs, "fig7_by_completion": comp, "fig7_summary": summ}
    lines = _header(cfg, "fig7", "rank of the true goal by scenario completion (paper Fig. 7)", libs)
    lines += [
        "## Final figures",
        "",
        report.markdown_table(
            summ,
            [
                "library",
                "recognizer",
                "noise",
                "trials",
                "final_top1",
                "final_top1_se",
                "ever_first",
                "final_rank",
                "final_p_true",
            ],
            [
                "library",
                "recognizer",
                "noise",
                "trials",
                "final top-1",
                "± se",
                "ranked first at least once",
                "final rank",
                "final P(true)",
            ],
        ),
        "",
        "## Average rank of the true goal by scenario completion",
        "",
    ]
    for lib_label, _ in libs:
        for r in [r for r in summ if r["library"] == lib_label]:
            pts = [
                c
                for c in comp
                if c["library"] == lib_label and c["recognizer"] == r["recognizer"] and c["noise"] == r["noise"]
            ]
            lines.append(
                f"- {lib_label}, {r['recognizer']}, {r['noise']}: "
                + " ".join(f"{p['completion_pct']}%:{p['mean_rank']:.2f}" for p in pts)
            )
    lines += ["", "Ties are split fairly (a uniform prior over 5 goals has rank 3.0 and top-1 0.2).", ""]

    def plots(d: Path) -> list[Path]:
        files = []
        for lib_label, _ in libs:
            files.append(
                _curve_plot(
                    comp,
                    lib_label,
                    "completion_pct",
                    "scenario completion (% of true actions)",
                    d / f"fig7_{lib_label}.png",
                    f"{lib_label}: goal recognition by scenario completion ({cfg.trials} trials)",
                )
            )
            files.append(
                _curve_plot(
                    obs,
                    lib_label,
                    "observation",
                    "observation",
                    d / f"fig7_by_observation_{lib_label}.png",
                    f"{lib_label}: goal recognition by observation ({cfg.trials} trials)",
                )
            )
        return files

    return _finish(cfg, "fig7", out, tables, lines, [plots], g.skipped)


# -- accuracy -----------------------------------------------------------------------------------
def _sweep_conditions(levels: Sequence[float]) -> list[tuple[str, float, NoiseCondition]]:
    out = []
    for kind in NOISE_TYPES:
        for lv in levels:
            cond = NoiseCondition.parse("clean") if lv == 0 else NoiseCondition.parse(f"{kind}={lv:g}")
            out.append((kind, float(lv), cond))
    return out


def run_accuracy(cfg: BenchConfig) -> ExperimentResult:
    """Final and per-step top-1, ranked first by step k, next-action hit rates, mean rank; sweeps."""
    cfg.check()
    cfg.machine = report.machine_info()
    libs, specs, conds = _libraries(cfg), cfg.specs(), cfg.conditions()
    out = _out_dir(cfg, "accuracy")
    n_sweep = cfg.sweep_trials or cfg.trials
    tables: dict[str, list[dict[str, Any]]] = {}
    skipped: list[str] = []
    with open_executor(workers=cfg.workers, scheduler=cfg.scheduler) as ex:
        runner = _Runner(cfg, ex, "accuracy")
        g = runner.grid(libs, specs, conds, cfg.trials, label="main")
        skipped += g.skipped
        tables["accuracy"] = aggregate.summary(g.results)
        tables["first_ranked_first"] = aggregate.first_ranked_first(g.results)
        tables["accuracy_by_observation"] = aggregate.by_observation(g.results)
        if cfg.noise_sweep:
            sc = _sweep_conditions(cfg.levels)
            uniq = list({c.label: c for _, _, c in sc}.values())
            gs = runner.grid(libs, specs, uniq, n_sweep, label="noise sweep")
            skipped += gs.skipped
            by = {(r["library"], r["recognizer"], r["noise"]): r for r in aggregate.summary(gs.results)}
            rows = []
            for lib_label, _ in libs:
                for spec in specs:
                    for kind, lv, c in sc:
                        s = by.get((lib_label, spec.label, c.label))
                        if s is None:
                            continue
                        rows.append(
                            {
                                "library": lib_label,
                                "recognizer": spec.label,
                                "noise_type": kind,
                                "level": lv,
                                **{
                                    k: s[k]
                                    for k in (
                                        "trials",
                                        "final_top1",
                                        "final_top1_se",
                                        "per_step_top1",
                                        "ever_first",
                                        "mean_rank",
                                        "next3",
                                    )
                                },
                            }
                        )
            tables["noise_sweep"] = rows
        if cfg.particle_sweep:
            pspecs = [RecognizerSpec.parse(f"pf:{int(n)}") for n in sorted(set(cfg.particles))]
            refs = [s for s in specs if s.kind != "pf"]
            gp = runner.grid(libs, pspecs + refs, conds, n_sweep, label="particle sweep")
            skipped += gp.skipped
            nmap = {s.label: s.n_particles for s in pspecs}
            tables["particle_sweep"] = [
                {
                    **{k: r[k] for k in ("library", "noise", "recognizer")},
                    "n_particles": nmap.get(r["recognizer"], ""),
                    **{
                        k: r[k]
                        for k in (
                            "trials",
                            "final_top1",
                            "final_top1_se",
                            "per_step_top1",
                            "ever_first",
                            "next3",
                            "ms_per_obs",
                        )
                    },
                }
                for r in aggregate.summary(gp.results)
            ]
    lines = _header(cfg, "accuracy", "goal and next-action accuracy", libs)
    lines += [
        "## Accuracy",
        "",
        report.markdown_table(
            tables["accuracy"],
            [
                "library",
                "recognizer",
                "noise",
                "trials",
                "final_top1",
                "final_top1_se",
                "per_step_top1",
                "ever_first",
                "next1",
                "next3",
                "mean_rank",
            ],
            [
                "library",
                "recognizer",
                "noise",
                "trials",
                "final top-1",
                "± se",
                "per-step top-1",
                "ranked first at least once",
                "next-action top-1",
                "next-action top-3",
                "mean rank",
            ],
        ),
        "",
        "Per-step figures average each trial's values after observations 1..n (the prior excluded), then over trials;",
        "next-action hit rates include the prior's prediction of the first action. Ties are split fairly.",
        "",
    ]
    if "noise_sweep" in tables:
        lines += ["## Noise sweep (final top-1)", ""]
        nrows = tables["noise_sweep"]
        lvls = sorted({r["level"] for r in nrows})
        pivot = []
        for key in dict.fromkeys((r["library"], r["recognizer"], r["noise_type"]) for r in nrows):
            row: dict[str, Any] = {"library": key[0], "recognizer": key[1], "noise type": key[2]}
            for r in nrows:
                if (r["library"], r["recognizer"], r["noise_type"]) == key:
                    row[f"{r['level']:g}"] = r["final_top1"]
            pivot.append(row)
        lines += [
            report.markdown_table(pivot, ["library", "recognizer", "noise type", *[f"{lv:g}" for lv in lvls]]),
            "",
        ]
    if "particle_sweep" in tables:
        lines += [
            "## Particle sweep",
            "",
            report.markdown_table(
                tables["particle_sweep"],
                [
                    "library",
                    "noise",
                    "recognizer",
                    "trials",
                    "final_top1",
                    "final_top1_se",
                    "per_step_top1",
                    "ever_first",
                    "ms_per_obs",
                ],
                [
                    "library",
                    "noise",
                    "recognizer",
                    "trials",
                    "final top-1",
                    "± se",
                    "per-step top-1",
                    "ranked first at least once",
                    "ms/obs (rough, under load)",
                ],
            ),
            "",
        ]

    def plot_first(d: Path) -> list[Path]:
        fig, axes = report.new_figure(2)
        rows = tables["first_ranked_first"]
        conds_l = list(dict.fromkeys(r["noise"] for r in rows))
        recs = list(dict.fromkeys(r["recognizer"] for r in rows))
        for key in dict.fromkeys((r["library"], r["recognizer"], r["noise"]) for r in rows):
            pts = [r for r in rows if (r["library"], r["recognizer"], r["noise"]) == key]
            st = _style(conds_l, recs, key[2], key[1])
            axes[0].plot(
                [r["k"] for r in pts], [r["ever_first"] for r in pts], label=f"{key[0]} {key[1]} {key[2]}", **st
            )
            po = [r for r in tables["accuracy_by_observation"] if (r["library"], r["recognizer"], r["noise"]) == key]
            axes[1].plot([r["observation"] for r in po], [r["top1"] for r in po], **st)
        axes[0].set_xlabel("observation k")
        axes[0].set_ylabel("true goal ranked first by step k")
        axes[1].set_xlabel("observation")
        axes[1].set_ylabel("top-1 accuracy at the step")
        for ax in axes:
            ax.set_ylim(-0.02, 1.02)
        axes[0].legend(fontsize=7, loc="lower right")
        return [report.save_figure(fig, d / "accuracy_by_step.png")]

    def plot_noise(d: Path) -> list[Path]:
        if "noise_sweep" not in tables:
            return []
        rows = tables["noise_sweep"]
        fig, axes = report.new_figure(3)
        recs = list(dict.fromkeys(r["recognizer"] for r in rows))
        libs_l = list(dict.fromkeys(r["library"] for r in rows))
        for ax, kind in zip(axes, NOISE_TYPES, strict=True):
            for lib_label in libs_l:
                for rec in recs:
                    pts = [
                        r
                        for r in rows
                        if r["noise_type"] == kind and r["recognizer"] == rec and r["library"] == lib_label
                    ]
                    ax.plot(
                        [r["level"] for r in pts],
                        [r["final_top1"] for r in pts],
                        label=f"{lib_label} {rec}",
                        **_style(libs_l, recs, lib_label, rec),
                    )
            ax.set_xlabel(f"{kind} rate")
            ax.set_ylim(-0.02, 1.02)
        axes[0].set_ylabel("final top-1 accuracy")
        axes[0].legend(fontsize=7, loc="lower left")
        return [report.save_figure(fig, d / "noise_sweep.png")]

    def plot_particles(d: Path) -> list[Path]:
        if "particle_sweep" not in tables:
            return []
        rows = tables["particle_sweep"]
        fig, axes = report.new_figure(1, width=6)
        ax = axes[0]
        for i, key in enumerate(dict.fromkeys((r["library"], r["noise"]) for r in rows)):
            pts = [r for r in rows if (r["library"], r["noise"]) == key and r["n_particles"] != ""]
            line = ax.plot(
                [r["n_particles"] for r in pts],
                [r["final_top1"] for r in pts],
                marker="o",
                label=f"{key[0]} {key[1]}",
                color=f"C{i}",
            )
            for r in rows:
                if (r["library"], r["noise"]) == key and r["n_particles"] == "":
                    ax.axhline(
                        r["final_top1"],
                        color=line[0].get_color(),
                        linestyle=":",
                        label=f"{key[0]} {key[1]} {r['recognizer']}",
                    )
        ax.set_xscale("log")
        ax.set_xlabel("particles")
        ax.set_ylabel("final top-1 accuracy")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=7)
        return [report.save_figure(fig, d / "particle_sweep.png")]

    return _finish(cfg, "accuracy", out, tables, lines, [plot_first, plot_noise, plot_particles], skipped)


# -- ceiling ------------------------------------------------------------------------------------
def run_ceiling(cfg: BenchConfig) -> ExperimentResult:
    """The gap between each particle filter setting and the exact recognizer, on the same scenarios."""
    cfg.check()
    cfg.machine = report.machine_info()
    libs, conds = _libraries(cfg), cfg.conditions()
    specs = cfg.specs()
    exact = next((s for s in specs if s.kind == "exact"), None) or RecognizerSpec.parse("exact")
    pfs = sorted([s for s in specs if s is not exact], key=lambda s: (s.n_particles or 0, s.label))
    if not pfs:
        msg = "ceiling: expected recognizers to compare with the exact one in --recognizers (e.g. pf:100,pf:1000)"
        raise ConfigError(msg)
    out = _out_dir(cfg, "ceiling")
    with open_executor(workers=cfg.workers, scheduler=cfg.scheduler) as ex:
        g = _Runner(cfg, ex, "ceiling").grid(
            libs, [exact, *pfs], conds, cfg.trials, label="trials", record_posteriors=True
        )
    ref: dict[tuple[str, str, int], TrialResult] = {
        (r.library, r.noise, r.scenario): r for r in g.results if r.recognizer == exact.label
    }
    rows: list[dict[str, Any]] = []
    steps: list[dict[str, Any]] = []
    for key, rs in aggregate.group(g.results).items():
        lib_label, rec, noise = key
        if rec == exact.label:
            continue
        pairs = [(r, ref[(lib_label, noise, r.scenario)]) for r in rs if (lib_label, noise, r.scenario) in ref]
        if not pairs:
            continue
        diff, diff_se, n = mean_and_se(p.final_top1 - e.final_top1 for p, e in pairs)
        kls = [
            [kl_divergence(pe, pp) for pe, pp in zip(e.posteriors or (), p.posteriors or (), strict=True)]
            for p, e in pairs
        ]
        tvs = [
            [total_variation(pe, pp) for pe, pp in zip(e.posteriors or (), p.posteriors or (), strict=True)]
            for p, e in pairs
        ]
        mean_kl = statistics.fmean(statistics.fmean(k[1:]) if len(k) > 1 else k[0] for k in kls)
        final_kl = statistics.fmean(k[-1] for k in kls)
        mean_tv = statistics.fmean(statistics.fmean(t[1:]) if len(t) > 1 else t[0] for t in tvs)
        step_diff = statistics.fmean(
            statistics.fmean(a - b for a, b in zip(p.top1[1:], e.top1[1:], strict=True)) if p.n_observations else 0.0
            for p, e in pairs
        )
        spec = next(s for s in pfs if s.label == rec)
        rows.append(
            {
                "library": lib_label,
                "noise": noise,
                "recognizer": rec,
                "n_particles": spec.n_particles if spec.n_particles is not None else "",
                "trials": n,
                "pf_final_top1": statistics.fmean(p.final_top1 for p, _ in pairs),
                "exact_final_top1": statistics.fmean(e.final_top1 for _, e in pairs),
                "final_top1_diff": diff,
                "final_top1_diff_se": diff_se,
                "per_step_top1_diff": step_diff,
                "mean_kl": mean_kl,
                "final_kl": final_kl,
                "mean_tv": mean_tv,
                "within_1pt": diff >= -0.01,
            }
        )
        kmax = max(p.n_observations for p, _ in pairs)
        for k in range(kmax + 1):
            at_k = [(p, e, kl, tv) for (p, e), kl, tv in zip(pairs, kls, tvs, strict=True) if p.n_observations >= k]
            steps.append(
                {
                    "library": lib_label,
                    "noise": noise,
                    "recognizer": rec,
                    "observation": k,
                    "n": len(at_k),
                    "kl": statistics.fmean(kl[k] for _, _, kl, _ in at_k),
                    "tv": statistics.fmean(tv[k] for _, _, _, tv in at_k),
                    "top1_diff": statistics.fmean(p.top1[k] - e.top1[k] for p, e, _, _ in at_k),
                }
            )
    smallest: list[dict[str, Any]] = []
    for lib_label, _ in libs:
        for cond in conds:
            sel = sorted(
                (r for r in rows if r["library"] == lib_label and r["noise"] == cond.label and r["n_particles"]),
                key=lambda r: r["n_particles"],
            )
            if not sel:
                continue
            best: int | None = None
            for i in range(len(sel)):
                if all(r["within_1pt"] for r in sel[i:]):
                    best = sel[i]["n_particles"]
                    break
            ex_top1 = sel[0]["exact_final_top1"]
            smallest.append(
                {
                    "library": lib_label,
                    "noise": cond.label,
                    "exact_final_top1": ex_top1,
                    "smallest_n_within_1pt": best if best is not None else "none of those tested",
                    "largest_n_tested": sel[-1]["n_particles"],
                }
            )
    tables = {"ceiling": rows, "ceiling_by_step": steps, "ceiling_smallest_n": smallest}
    lines = _header(cfg, "ceiling", f"particle filters against the exact recognizer ({exact.label})", libs)
    lines += [
        "## Gap to the exact recognizer (same scenarios, paired)",
        "",
        report.markdown_table(
            rows,
            [
                "library",
                "noise",
                "recognizer",
                "trials",
                "pf_final_top1",
                "exact_final_top1",
                "final_top1_diff",
                "final_top1_diff_se",
                "per_step_top1_diff",
                "mean_kl",
                "mean_tv",
            ],
            [
                "library",
                "noise",
                "recognizer",
                "trials",
                "pf final top-1",
                "exact final top-1",
                "difference",
                "± se",
                "per-step difference",
                "mean KL (nats)",
                "mean TV",
            ],
        ),
        "",
        "## Smallest number of particles within 1 point of the exact recognizer",
        "",
        report.markdown_table(
            smallest, ["library", "noise", "exact_final_top1", "smallest_n_within_1pt", "largest_n_tested"]
        ),
        "",
        "Within 1 point: final top-1 ≥ exact − 0.01 for that N and every larger N tested. KL(exact ‖ pf) in nats, both",
        "smoothed by 1e-4 per goal, averaged over observations 1..n then over trials; TV = total variation distance.",
        "Mind the standard errors: with a few hundred trials, the paired difference is known to about ±1 point.",
        "",
    ]

    def plot(d: Path) -> list[Path]:
        fig, axes = report.new_figure(2)
        for i, key in enumerate(dict.fromkeys((r["library"], r["noise"]) for r in rows)):
            pts = [r for r in rows if (r["library"], r["noise"]) == key and r["n_particles"] != ""]
            if not pts:
                continue
            c = f"C{i}"
            axes[0].plot(
                [r["n_particles"] for r in pts],
                [r["pf_final_top1"] for r in pts],
                marker="o",
                color=c,
                label=f"{key[0]} {key[1]}",
            )
            axes[0].axhline(pts[0]["exact_final_top1"], color=c, linestyle=":")
            axes[1].plot(
                [r["n_particles"] for r in pts],
                [r["mean_kl"] for r in pts],
                marker="o",
                color=c,
                label=f"{key[0]} {key[1]}",
            )
        for ax in axes:
            ax.set_xscale("log")
            ax.set_xlabel("particles")
        axes[0].set_ylabel("final top-1 (dotted: exact)")
        axes[1].set_ylabel("mean KL(exact ‖ pf), nats")
        axes[1].set_yscale("log")
        axes[0].legend(fontsize=7)
        return [report.save_figure(fig, d / "ceiling.png")] if any(r["n_particles"] != "" for r in rows) else []

    return _finish(cfg, "ceiling", out, tables, lines, [plot], g.skipped)


# -- cost ---------------------------------------------------------------------------------------
def _measure(
    spec: RecognizerSpec, library: PlanLibrary, scenarios: Sequence[Scenario], seed: int
) -> tuple[float, list[int]]:
    t0 = time.perf_counter_ns()
    rec = spec.build(library, seed)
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
        rec = spec.build(library, seed)
        for s in scenarios:
            rec.reset()
            for sym in s.observed:
                rec.observe(sym)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return (peak - base) / 2**20


def run_cost(cfg: BenchConfig) -> ExperimentResult:
    """Time per observation (median, p95, max), initialisation time and peak memory, per recognizer.

    Measured serially in this process (parallel workers would disturb the timings), on ``trials``
    scenarios per repeat; each figure is the median over ``repeats`` repeats. Memory is the tracemalloc
    peak (Python and numpy allocations) of building the recognizer and running one repeat.
    """
    cfg.check()
    cfg.machine = report.machine_info()
    libs, specs, conds = _libraries(cfg), cfg.specs(), cfg.conditions()
    out = _out_dir(cfg, "cost")
    rows: list[dict[str, Any]] = []
    skipped: list[str] = []
    total = len(libs) * len(conds) * len(specs) * (cfg.repeats + 1)
    with Progress(total, "cost runs", enabled=cfg.progress) as bar:
        for lib_label, lib in libs:
            for cond in conds:
                lib_c = cond.apply(lib)
                scen = sample_scenarios(lib_c, cfg.trials, seed=cfg.seed)
                for spec in specs:
                    reason = _probe(lib_c, spec, cfg.seed)
                    if reason is not None:
                        skipped.append(f"{reason} (noise {cond.label})")
                        bar.update(cfg.repeats + 1)
                        continue
                    _measure(spec, lib_c, scen[:1], cfg.seed)  # warm-up (imports, caches)
                    inits, med, p95, mx, mean = [], [], [], [], []
                    n_obs = 0
                    for rep in range(cfg.repeats):
                        init, times = _measure(
                            spec, lib_c, scen, trial_seed(cfg.seed, lib_label, cond.label, spec.label, rep)
                        )
                        ms = [t / 1e6 for t in times]
                        n_obs = len(ms)
                        inits.append(init)
                        if ms:
                            med.append(statistics.median(ms))
                            p95.append(percentile(ms, 95))
                            mx.append(max(ms))
                            mean.append(statistics.fmean(ms))
                        bar.update()
                    mem = _peak_memory(spec, lib_c, scen, cfg.seed)
                    bar.update()

                    def m(v: list[float]) -> float:
                        return statistics.median(v) if v else math.nan

                    rows.append(
                        {
                            "library": lib_label,
                            "noise": cond.label,
                            "recognizer": spec.label,
                            "n_particles": spec.n_particles if spec.n_particles is not None else "",
                            "init_ms": m(inits),
                            "obs_median_ms": m(med),
                            "obs_p95_ms": m(p95),
                            "obs_max_ms": m(mx),
                            "obs_mean_ms": m(mean),
                            "peak_mem_mb": mem,
                            "observations": n_obs,
                            "repeats": cfg.repeats,
                        }
                    )
    tables = {"cost": rows}
    lines = _header(cfg, "cost", "time and memory per observation (Table I, plan-recognition row)", libs)
    lines += [
        f"Measured serially in one process; {cfg.trials} scenarios per repeat, each figure the median over {cfg.repeats} repeats.",
        "Peak memory: tracemalloc peak (Python + numpy allocations) while building the recognizer and running one repeat.",
        "",
        report.markdown_table(
            rows,
            [
                "library",
                "noise",
                "recognizer",
                "init_ms",
                "obs_median_ms",
                "obs_p95_ms",
                "obs_max_ms",
                "obs_mean_ms",
                "peak_mem_mb",
            ],
            [
                "library",
                "noise",
                "recognizer",
                "init (ms)",
                "median (ms/obs)",
                "p95",
                "max",
                "mean",
                "peak memory (MB, tracemalloc)",
            ],
        ),
        "",
        "## The authors' numbers (for comparison)",
        "",
        *[f"- {k}: {v}" for k, v in report.AUTHORS_REFERENCE.items() if "ms" in v or "Table I" in k],
        "",
    ]

    def plot(d: Path) -> list[Path]:
        fig, axes = report.new_figure(2)
        for i, key in enumerate(dict.fromkeys((r["library"], r["noise"]) for r in rows)):
            pts = [r for r in rows if (r["library"], r["noise"]) == key and r["n_particles"] != ""]
            c = f"C{i}"
            axes[0].plot(
                [r["n_particles"] for r in pts],
                [r["obs_median_ms"] for r in pts],
                marker="o",
                color=c,
                label=f"{key[0]} {key[1]}",
            )
            axes[1].plot(
                [r["n_particles"] for r in pts],
                [r["peak_mem_mb"] for r in pts],
                marker="o",
                color=c,
                label=f"{key[0]} {key[1]}",
            )
            for r in rows:
                if (r["library"], r["noise"]) == key and r["n_particles"] == "":
                    axes[0].axhline(
                        r["obs_median_ms"], color=c, linestyle=":", label=f"{key[0]} {key[1]} {r['recognizer']}"
                    )
        for ax in axes:
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("particles")
        axes[0].set_ylabel("median time per observation (ms)")
        axes[1].set_ylabel("peak memory (MB, tracemalloc)")
        axes[0].legend(fontsize=7)
        return [report.save_figure(fig, d / "cost.png")] if any(r["n_particles"] != "" for r in rows) else []

    return _finish(cfg, "cost", out, tables, lines, [plot], skipped, {"repeats": cfg.repeats})


def command_line(argv: Sequence[str]) -> str:
    """The command as a user would retype it."""
    return "parc " + " ".join(shlex.quote(a) for a in argv)


def with_out(cfg: BenchConfig, out: Path) -> BenchConfig:
    return replace(cfg, out=out)
