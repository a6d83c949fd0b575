"""Fig. 7 of the paper on both experiment-2 libraries: rank / top-1 / P(true goal) by scenario completion.

    python benchmarks/bench_fig7.py            # 300 trials per setting (about 65 s of CPU: ~35 s on 2 idle cores)
    python benchmarks/bench_fig7.py --quick

Equivalent to ``parc bench fig7 --library exp2 --library paper-exp2 --recognizers pf:1000,exact
--noise clean --noise paper --trials 300``; also writes the README plot docs/img/fig7-exp2.png.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from _common import parser, show
from parc.bench import BenchConfig, run_fig7
from parc.scoring import report


def readme_plot(rows: list[dict[str, object]], path: Path, trials: int) -> None:
    """A compact two-panel version of the exp2 curves for the README (< 200 KB)."""
    fig, axes = report.new_figure(2, width=4.2, height=3.0)
    sel = [r for r in rows if r["library"] == "exp2"]
    colours = {"pf:1000": "C0", "exact": "C3"}
    for rec in dict.fromkeys(str(r["recognizer"]) for r in sel):
        for noise, ls in (("clean", "-"), ("paper", "--")):
            pts = [r for r in sel if r["recognizer"] == rec and r["noise"] == noise]
            xs = [r["completion_pct"] for r in pts]
            kw = {"color": colours.get(rec, "C2"), "linestyle": ls, "marker": "o", "markersize": 3}
            label = f"{rec}, {'perfect observations' if noise == 'clean' else 'paper noise (40 %)'}"
            axes[0].plot(xs, [r["mean_rank"] for r in pts], label=label, **kw)
            axes[1].plot(xs, [r["top1"] for r in pts], **kw)
    axes[0].invert_yaxis()
    axes[0].set_ylabel("average rank of the true goal")
    axes[1].set_ylabel("top-1 accuracy")
    axes[1].set_ylim(-0.02, 1.02)
    for ax in axes:
        ax.set_xlabel("scenario completion (%)")
    axes[0].legend(fontsize=6.5, loc="upper left")
    fig.suptitle(f"Paper Fig. 7, experiment-2 library, {trials} simulated scenarios", fontsize=9)
    report.save_figure(fig, path, dpi=100)


def main() -> int:
    args = parser(__doc__ or "", trials=300).parse_args()
    trials = 10 if args.quick else args.trials
    cfg = BenchConfig(
        libraries=["exp2", "paper-exp2"],
        recognizers=["pf:1000,exact"],
        noise=["clean", "paper"],
        trials=trials,
        seed=args.seed,
        out=args.out / "fig7",
        workers=args.workers,
        scheduler=args.scheduler,
        command=f"parc bench fig7 --library exp2 --library paper-exp2 --recognizers pf:1000,exact "
        f"--noise clean --noise paper --trials {trials} --seed {args.seed}",
    )
    t0 = time.monotonic()
    res = run_fig7(cfg)
    show(res, t0)
    if report.plots_available() and not args.quick:
        img = Path(__file__).resolve().parent.parent / "docs" / "img" / "fig7-exp2.png"
        readme_plot(res.tables["fig7_by_completion"], img, trials)
        print(f"[README plot: {img} ({img.stat().st_size // 1024} KB)]", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
