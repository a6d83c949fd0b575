"""``parc bench accuracy``: final and per-step top-1, ranked first by step k, next-action hit rates, sweeps."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from parc.bench import aggregate, plots, tables
from parc.bench.config import BenchConfig, ExperimentResult
from parc.bench.plots import NOISE_TYPES
from parc.bench.runner import PlotFn, Runner, finish, header, libraries, out_dir
from parc.bench.specs import NoiseCondition, RecognizerSpec
from parc.scoring import report
from parc.scoring.executor import open_executor

__all__ = ["run_accuracy"]

_SWEEP_KEYS = ("trials", "final_top1", "final_top1_se", "per_step_top1", "ever_first")


def _sweep_conditions(levels: Sequence[float]) -> list[tuple[str, float, NoiseCondition]]:
    out = []
    for kind in NOISE_TYPES:
        for lv in levels:
            cond = NoiseCondition.parse("clean") if lv == 0 else NoiseCondition.parse(f"{kind}={lv:g}")
            out.append((kind, float(lv), cond))
    return out


def _noise_pivot(rows: Sequence[dict[str, Any]]) -> str:
    lvls = sorted({r["level"] for r in rows})
    pivot = []
    for key in dict.fromkeys((r["library"], r["recognizer"], r["noise_type"]) for r in rows):
        row: dict[str, Any] = {"library": key[0], "recognizer": key[1], "noise type": key[2]}
        for r in rows:
            if (r["library"], r["recognizer"], r["noise_type"]) == key:
                row[f"{r['level']:g}"] = r["final_top1"]
        pivot.append(row)
    return report.markdown_table(pivot, ["library", "recognizer", "noise type", *[f"{lv:g}" for lv in lvls]])


def run_accuracy(cfg: BenchConfig) -> ExperimentResult:
    """Final and per-step top-1, ranked first by step k, next-action hit rates, mean rank; sweeps."""
    cfg.check()
    cfg.machine = report.machine_info()
    libs, specs, conds = libraries(cfg), cfg.specs(), cfg.conditions()
    out = out_dir(cfg)
    n_sweep = cfg.sweep_trials or cfg.trials
    result: dict[str, list[dict[str, Any]]] = {}
    skipped: list[str] = []
    resumed = 0
    with open_executor(workers=cfg.workers, scheduler=cfg.scheduler) as ex:
        runner = Runner(cfg, ex, "accuracy", out)
        g = runner.grid(libs, specs, conds, cfg.trials, label="main")
        skipped += g.skipped
        resumed += g.resumed
        result["accuracy"] = aggregate.summary(g.results)
        result["first_ranked_first"] = aggregate.first_ranked_first(g.results)
        result["accuracy_by_observation"] = aggregate.by_observation(g.results)
        if cfg.noise_sweep:
            sc = _sweep_conditions(cfg.levels)
            uniq = list({c.label: c for _, _, c in sc}.values())
            gs = runner.grid(libs, specs, uniq, n_sweep, label="noise sweep")
            skipped += gs.skipped
            resumed += gs.resumed
            by = {(r["library"], r["recognizer"], r["noise"]): r for r in aggregate.summary(gs.results)}
            result["noise_sweep"] = [
                {
                    "library": lib_label,
                    "recognizer": spec.label,
                    "noise_type": kind,
                    "level": lv,
                    **{k: s[k] for k in (*_SWEEP_KEYS, "mean_rank", "next3")},
                }
                for lib_label, _ in libs
                for spec in specs
                for kind, lv, c in sc
                if (s := by.get((lib_label, spec.label, c.label))) is not None
            ]
        if cfg.particle_sweep:
            pspecs = [RecognizerSpec.parse(f"pf:{int(n)}") for n in sorted(set(cfg.particles))]
            refs = [s for s in specs if s.kind != "pf"]
            gp = runner.grid(libs, pspecs + refs, conds, n_sweep, label="particle sweep")
            skipped += gp.skipped
            resumed += gp.resumed
            nmap = {s.label: s.n_particles for s in pspecs}
            result["particle_sweep"] = [
                {
                    **{k: r[k] for k in ("library", "noise", "recognizer")},
                    "n_particles": nmap.get(r["recognizer"], ""),
                    **{k: r[k] for k in (*_SWEEP_KEYS, "next3", "ms_per_obs")},
                }
                for r in aggregate.summary(gp.results)
            ]
    lines = header(cfg, "accuracy", "goal and next-action accuracy", libs)
    lines += [
        "## Accuracy",
        "",
        tables.ACCURACY.markdown(result["accuracy"]),
        "",
        "Per-step figures average each trial's values after observations 1..n (the prior excluded), then over trials;",
        "next-action hit rates include the prior's prediction of the first action. Ties are split fairly.",
        "",
    ]
    if "noise_sweep" in result:
        lines += ["## Noise sweep (final top-1)", "", _noise_pivot(result["noise_sweep"]), ""]
    if "particle_sweep" in result:
        lines += ["## Particle sweep", "", tables.PARTICLE_SWEEP.markdown(result["particle_sweep"]), ""]

    plot_fns: list[PlotFn] = [
        lambda d: plots.accuracy_by_step(result["first_ranked_first"], result["accuracy_by_observation"], d)
    ]
    if "noise_sweep" in result:
        plot_fns.append(lambda d: plots.noise_sweep(result["noise_sweep"], d))
    if "particle_sweep" in result:
        plot_fns.append(lambda d: plots.particle_sweep(result["particle_sweep"], d))
    return finish(cfg, "accuracy", out, result, lines, plot_fns, skipped, trial_files=runner.files, resumed=resumed)
