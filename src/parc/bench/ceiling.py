"""``parc bench ceiling``: the gap between each particle-filter setting and the exact recognizer, paired."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from parc.bench import aggregate, plots, tables
from parc.bench.config import BenchConfig, ExperimentResult
from parc.bench.runner import Runner, finish, header, libraries, out_dir
from parc.bench.specs import NoiseCondition, RecognizerSpec
from parc.bench.trials import TrialResult
from parc.errors import ConfigError
from parc.plan.library import PlanLibrary
from parc.scoring import report
from parc.scoring.executor import open_executor
from parc.scoring.metrics import kl_divergence, mean_and_se, total_variation

__all__ = ["run_ceiling"]

_Pair = tuple[TrialResult, TrialResult]  # (particle filter, exact) on the same scenario


def _gap_rows(
    lib_label: str, noise: str, spec: RecognizerSpec, pairs: Sequence[_Pair]
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The summary row of one setting and its rows by observation."""
    rec = spec.label
    diff, diff_se, n = mean_and_se(p.final_top1 - e.final_top1 for p, e in pairs)
    kls = [
        [kl_divergence(pe, pp) for pe, pp in zip(e.posteriors or (), p.posteriors or (), strict=True)] for p, e in pairs
    ]
    tvs = [
        [total_variation(pe, pp) for pe, pp in zip(e.posteriors or (), p.posteriors or (), strict=True)]
        for p, e in pairs
    ]
    row = {
        "library": lib_label,
        "noise": noise,
        "recognizer": rec,
        "n_particles": spec.n_particles if spec.n_particles is not None else "",
        "trials": n,
        "pf_final_top1": statistics.fmean(p.final_top1 for p, _ in pairs),
        "exact_final_top1": statistics.fmean(e.final_top1 for _, e in pairs),
        "final_top1_diff": diff,
        "final_top1_diff_se": diff_se,
        "per_step_top1_diff": statistics.fmean(
            statistics.fmean(a - b for a, b in zip(p.top1[1:], e.top1[1:], strict=True)) if p.n_observations else 0.0
            for p, e in pairs
        ),
        "mean_kl": statistics.fmean(statistics.fmean(k[1:]) if len(k) > 1 else k[0] for k in kls),
        "final_kl": statistics.fmean(k[-1] for k in kls),
        "mean_tv": statistics.fmean(statistics.fmean(t[1:]) if len(t) > 1 else t[0] for t in tvs),
        "within_1pt": diff >= -0.01,
    }
    steps = []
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
    return row, steps


def _smallest_n(
    rows: Sequence[dict[str, Any]], libs: Sequence[tuple[str, PlanLibrary]], conds: Sequence[NoiseCondition]
) -> list[dict[str, Any]]:
    """Per (library, noise): the smallest N within 1 point of exact, for it and every larger N tested."""
    smallest: list[dict[str, Any]] = []
    for lib_label, _ in libs:
        for cond in conds:
            sel = sorted(
                (r for r in rows if r["library"] == lib_label and r["noise"] == cond.label and r["n_particles"]),
                key=lambda r: r["n_particles"],
            )
            if not sel:
                continue
            best = next((sel[i]["n_particles"] for i in range(len(sel)) if all(r["within_1pt"] for r in sel[i:])), None)
            smallest.append(
                {
                    "library": lib_label,
                    "noise": cond.label,
                    "exact_final_top1": sel[0]["exact_final_top1"],
                    "smallest_n_within_1pt": best if best is not None else "none of those tested",
                    "largest_n_tested": sel[-1]["n_particles"],
                }
            )
    return smallest


def run_ceiling(cfg: BenchConfig) -> ExperimentResult:
    """The gap between each particle filter setting and the exact recognizer, on the same scenarios."""
    cfg.check()
    cfg.machine = report.machine_info()
    libs, conds = libraries(cfg), cfg.conditions()
    specs = cfg.specs()
    exact = next((s for s in specs if s.kind == "exact"), None) or RecognizerSpec.parse("exact")
    pfs = sorted([s for s in specs if s is not exact], key=lambda s: (s.n_particles or 0, s.label))
    if not pfs:
        msg = "ceiling: expected recognizers to compare with the exact one in --recognizers (e.g. pf:100,pf:1000)"
        raise ConfigError(msg)
    out = out_dir(cfg)
    with open_executor(workers=cfg.workers, scheduler=cfg.scheduler) as ex:
        runner = Runner(cfg, ex, "ceiling", out)
        g = runner.grid(libs, [exact, *pfs], conds, cfg.trials, label="trials", record_posteriors=True)
    ref: dict[tuple[str, str, int], TrialResult] = {
        (r.library, r.noise, r.scenario): r for r in g.results if r.recognizer == exact.label
    }
    rows: list[dict[str, Any]] = []
    steps: list[dict[str, Any]] = []
    for (lib_label, rec, noise), rs in aggregate.group(g.results).items():
        if rec == exact.label:
            continue
        pairs = [(r, ref[(lib_label, noise, r.scenario)]) for r in rs if (lib_label, noise, r.scenario) in ref]
        if not pairs:
            continue
        row, by_step = _gap_rows(lib_label, noise, next(s for s in pfs if s.label == rec), pairs)
        rows.append(row)
        steps.extend(by_step)
    smallest = _smallest_n(rows, libs, conds)
    result = {"ceiling": rows, "ceiling_by_step": steps, "ceiling_smallest_n": smallest}
    lines = header(cfg, "ceiling", f"particle filters against the exact recognizer ({exact.label})", libs)
    lines += [
        "## Gap to the exact recognizer (same scenarios, paired)",
        "",
        tables.CEILING.markdown(rows),
        "",
        "## Smallest number of particles within 1 point of the exact recognizer",
        "",
        tables.CEILING_SMALLEST_N.markdown(smallest),
        "",
        "Within 1 point: final top-1 ≥ exact − 0.01 for that N and every larger N tested. KL(exact ‖ pf) in nats, both",
        "smoothed by 1e-4 per goal, averaged over observations 1..n then over trials; TV = total variation distance.",
        "Mind the standard errors: with a few hundred trials, the paired difference is known to about ±1 point.",
        "",
    ]

    def plot(d: Path) -> list[Path]:
        return plots.ceiling(rows, d)

    return finish(cfg, "ceiling", out, result, lines, [plot], g.skipped, trial_files=runner.files, resumed=g.resumed)
