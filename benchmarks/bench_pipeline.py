"""Whole-pipeline throughput on simulated 640×480 RGB-D video with the marker detector.

Frames are rendered first (the simulator's cost is timed apart), then pushed through the pipeline one at a
time. Prints the per-stage time per frame (median and mean, ms), the pipeline's frames per second and the
end-to-end rate with the simulator (and optionally the annotated video writer).

    python benchmarks/bench_pipeline.py                 # 3 executions, static camera
    python benchmarks/bench_pipeline.py --egomotion 1   # moving camera (motion blur)
    python benchmarks/bench_pipeline.py --video         # include the annotated video sink
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import warnings
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-n", type=int, default=3, help="simulated executions (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--egomotion", type=float, default=0.0)
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--video", action="store_true", help="also write the annotated video")
    args = ap.parse_args()

    from parc.config import PipelineConfig, RecognizerConfig, SinkConfig
    from parc.corpus import load_library
    from parc.pipeline import Pipeline
    from parc.sim import SimSource

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib = load_library("teadomain")
    src = SimSource(lib, args.n, seed=args.seed, egomotion=args.egomotion, cycle_goals=True)
    t = time.perf_counter()
    frames = list(src)
    render_s = time.perf_counter() - t
    sinks: tuple[SinkConfig, ...] = ()
    tmp = tempfile.mkdtemp(prefix="parc-bench-")
    if args.video:
        sinks = (SinkConfig("video", str(Path(tmp) / "annotated.mp4")),)
    cfg = PipelineConfig(
        library="teadomain",
        recognizer=RecognizerConfig("particle", args.seed, {"n_particles": args.particles}),
        sinks=sinks,
    )
    pipe = Pipeline.from_config(cfg, library=lib, source=src)
    per: dict[str, list[float]] = {}
    t = time.perf_counter()
    for f in frames:
        r = pipe.update(f)
        for k, v in r.timings_ms.items():
            per.setdefault(k, []).append(v)
    pipe.finish()
    pipe.close()
    wall = time.perf_counter() - t
    n = len(frames)
    correct = sum(bool(s.correct) for s in pipe.sequences)
    print(
        f"parc pipeline benchmark: {n} frames of {args.n} simulated Teadomain executions (640×480, 30 fps), "
        f"egomotion {args.egomotion:g}, marker detector, particle filter {args.particles}"
        + (", annotated video" if args.video else "")
    )
    print(f"{'stage':<10} {'median ms':>10} {'mean ms':>9} {'max ms':>8}")
    for k in ("detect", "depth", "activity", "recognize", "sinks", "total"):
        v = per.get(k, [0.0])
        print(f"{k:<10} {statistics.median(v):>10.3f} {statistics.fmean(v):>9.3f} {max(v):>8.2f}")
    mean_total = statistics.fmean(per["total"])
    print(f"simulator  {1000 * render_s / n:>10.3f} (mean, rendering colour + depth + ground truth)")
    print(f"pipeline: {1000.0 / mean_total:.0f} fps (mean {mean_total:.2f} ms per frame; wall {n / wall:.0f} fps)")
    print(f"with the simulator: {n / (wall + render_s):.0f} fps end to end")
    print(f"goals recognised: {correct}/{len(pipe.sequences)}")


if __name__ == "__main__":
    main()
