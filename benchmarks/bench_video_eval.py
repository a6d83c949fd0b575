"""Hold recognition on the shared labelled real videos: ``parc eval --videos`` on ``../shared/data/real-video``.

Runs the real-camera defaults (library ``kitchen-coco`` → detector ``darknet+mediapipe``: Yolo-Fastest-1.1-XL at
320×320 for COCO objects + MediaPipe hands, mapping ``coco-kitchen``; models from the asset mirror, nothing
downloaded) on each of the six videos with the labels of ``ground_truth.json``, and prints the per-video table
(event-level F1@{10,25,50} of holds, same object and any object, edit score, right object, median onset/offset
delay, false holds per minute on the hold-free videos, pipeline fps), the confusion, the load average before and
after, and the wall time. The six are a development set: report what they give, tune nothing to them.

Run:  PARC_ASSET_MIRROR=../shared/data python benchmarks/bench_video_eval.py [--workers 2] [--max-seconds S]
      [-o parc-out/bench/video-eval]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--max-seconds", type=float, default=None, help="only the first S seconds of each video")
    p.add_argument("--library", default=None, help="plan library (default kitchen-coco)")
    p.add_argument("-o", "--out", type=Path, default=Path("parc-out/bench/video-eval"))
    args = p.parse_args()

    from parc.corpus import load_library
    from parc.datasets import shared_data_or_none

    root = shared_data_or_none()
    labels_path = None if root is None else root / "real-video" / "ground_truth.json"
    if labels_path is None or not labels_path.is_file():
        print("bench_video_eval: ../shared/data/real-video not found (set PARC_SHARED_DATA)", file=sys.stderr)
        return 2
    if root is not None:
        os.environ.setdefault("PARC_ASSET_MIRROR", str(root))

    from parc.config import PipelineConfig
    from parc.evaluation.video_labels import load_video_labels
    from parc.evaluation.video_report import console_table, summary_markdown, write_report
    from parc.video_eval import DEFAULT_LIBRARY, evaluate_videos

    load0 = os.getloadavg()
    t0 = time.monotonic()
    cfg = PipelineConfig(library=args.library or DEFAULT_LIBRARY)
    lib = load_library(cfg.library)
    labels = load_video_labels(labels_path, library=lib)
    rep = evaluate_videos(
        labels,
        cfg,
        library=lib,
        workers=args.workers,
        progress=sys.stderr.isatty(),
        max_seconds=args.max_seconds,
    )
    wall = time.monotonic() - t0
    load1 = os.getloadavg()
    write_report(rep, args.out)
    print(console_table(rep))
    print()
    md = summary_markdown(rep)
    print(md[md.index("## Confusion") :] if "## Confusion" in md else "(no holds observed or labelled)")
    print(
        f"\n{len(labels.videos)} videos, {sum(int(r.info.get('frames', 0)) for r in rep.results)} frames, "
        f"library {cfg.library}, detector {rep.info['detector']}, {args.workers} worker(s): wall {wall:.0f} s; "
        f"load average {load0[0]:.1f} before, {load1[0]:.1f} after ({os.cpu_count()} CPUs); files in {args.out}"
    )
    for r in rep.results:
        if r.error:
            print(f"failed: {r.label.name}: {r.error}")
    return 1 if any(r.error for r in rep.results) else 0


if __name__ == "__main__":
    raise SystemExit(main())
