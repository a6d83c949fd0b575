"""``parc bench fig7``: the paper's Fig. 7 — rank, top-1 and P(true goal) by observation and by completion."""

from __future__ import annotations

from pathlib import Path

from parc.bench import aggregate, plots, tables
from parc.bench.config import BenchConfig, ExperimentResult
from parc.bench.runner import Runner, finish, header, libraries, out_dir
from parc.scoring import report
from parc.scoring.executor import open_executor

__all__ = ["run_fig7"]


def run_fig7(cfg: BenchConfig) -> ExperimentResult:
    """Average rank, top-1 and P(true goal) by observation and by completion, per recognizer and noise."""
    cfg.check()
    cfg.machine = report.machine_info()
    libs, specs, conds = libraries(cfg), cfg.specs(), cfg.conditions()
    out = out_dir(cfg)
    with open_executor(workers=cfg.workers, scheduler=cfg.scheduler) as ex:
        runner = Runner(cfg, ex, "fig7", out)
        g = runner.grid(libs, specs, conds, cfg.trials, label="trials")
    obs = aggregate.by_observation(g.results)
    comp = aggregate.by_completion(g.results)
    summ = aggregate.summary(g.results)
    result_tables = {"fig7_by_observation": obs, "fig7_by_completion": comp, "fig7_summary": summ}
    lines = header(cfg, "fig7", "rank of the true goal by scenario completion (paper Fig. 7)", libs)
    lines += [
        "## Final figures",
        "",
        tables.FIG7_SUMMARY.markdown(summ),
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

    def plot(d: Path) -> list[Path]:
        return plots.fig7(comp, obs, [label for label, _ in libs], cfg.trials, d)

    return finish(
        cfg, "fig7", out, result_tables, lines, [plot], g.skipped, trial_files=runner.files, resumed=g.resumed
    )
