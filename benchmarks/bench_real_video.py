"""Real videos with hold intervals: holds found, right object, invented holds — per-frame labels vs tracks.

Data: ``../shared/data/real-video`` (six real clips; ``ground_truth.json`` gives per file the hold intervals
``start_s, end_s, object``). Each video runs once through the real-camera detector (``darknet+mediapipe``,
Yolo-Fastest-XL at 320 + MediaPipe lite, tracking hands in video mode); the same detections then go through
the activity stage (colour only: the videos have no depth) twice, in the same run:

- ``frame``: ``holds: {tracking: false}``, one detection label per frame decides (PARC ≤ 0.2);
- ``track``: the default (:mod:`parc.perception.holds`): object tracks, class votes over the segment, motion
  agreement of hand and object, the "no known object" outcome ``Hold(?)`` (reported, never observed).

The class → action mapping is every hand-held COCO class → ``Hold(class)`` (as ``bench_real_hands.py``), no
library (so Eq. 2 has no predictions; the prior is tested in ``tests/perception/test_perception_holds.py``). A found
hold is *right* when it overlaps a true hold of the same object with temporal IoU ≥ ``--iou`` (0.1, the
loose F1@10 criterion: one true hold may be split or merged with another by either variant), *wrong* when it
overlaps a true hold of another object, and *invented* otherwise. Also the activity stage's mean ms per
frame of each variant on the same detections (the cost that tracks add).

Run:  python benchmarks/bench_real_video.py [--cache DIR] [--iou 0.1] [--json out.json]
(``--cache DIR`` keeps each video's detections in DIR, outside the repository, and reuses them.)
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from parc.datasets import shared_data
from parc.perception import ActionMapping, ActivityRecognizer, Detections, Frame, create_detector
from parc.sources.registry import open_source

HANDHELD = (
    "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple", "sandwich", "orange",
    "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "cell phone", "remote", "book", "scissors",
    "toothbrush", "mouse", "teddy bear", "vase", "sports ball", "frisbee", "umbrella", "handbag",
)  # fmt: skip
REAL_CAMERA = {"darknet": {"model": "yolo-fastest-1.1-xl", "input_size": 320}, "mediapipe": {"model": "lite"}}
VARIANTS = {"frame": {"tracking": False}, "track": {}}


def detections(path: Path, cache: Path | None) -> list[tuple[int, int, Detections]]:
    """(timestamp ns, index, detections) of every frame, from the cache when it has them."""
    if cache is not None:
        hit = cache / f"{path.name}.pkl"
        if hit.is_file():
            with hit.open("rb") as fh:
                return list(pickle.load(fh))
    det = create_detector("darknet+mediapipe", **REAL_CAMERA)
    out = []
    with open_source(str(path)) as src:
        for f in src:
            out.append((f.timestamp_ns, f.index, det.detect(f)))
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        with (cache / f"{path.name}.pkl").open("wb") as fh:
            pickle.dump(out, fh)
    return out


def activity(frames: list[tuple[int, int, Detections]], holds: dict[str, Any]) -> dict[str, Any]:
    mapping = ActionMapping(hands=("hand",), actions={c: f"Hold({c})" for c in HANDHELD}, default=None)
    rec = ActivityRecognizer(mapping, depth=False, holds=holds)
    img = np.zeros((8, 8, 3), np.uint8)
    obs = []
    t0 = time.perf_counter()
    for t, i, d in frames:
        up = rec.update(Frame(img, timestamp_ns=t, index=i), d)
        if up.observation is not None:
            obs.append(up.observation)
    ms = (time.perf_counter() - t0) * 1000 / max(len(frames), 1)
    last = rec.flush()
    if last is not None:
        obs.append(last)
    span = [(o.symbol[5:-1], o.t_start_ns / 1e9, o.t_end_ns / 1e9) for o in obs]
    unknown = [(o.t_start_ns / 1e9, o.t_end_ns / 1e9) for o in rec.segmenter.rejected]
    return {"holds": span, "unknown": unknown, "activity_ms": ms}


def _iou(a: tuple[float, float], b: tuple[float, float]) -> float:
    inter = max(0.0, min(a[1], b[1]) - max(a[0], b[0]))
    union = max(a[1], b[1]) - min(a[0], b[0])
    return inter / union if union > 0 else 0.0


def score(found: list[tuple[str, float, float]], truth: list[dict[str, Any]], iou: float) -> dict[str, int]:
    right = wrong = invented = 0
    covered: set[int] = set()
    for obj, s, e in found:
        best = max(((_iou((s, e), (h["start_s"], h["end_s"])), k) for k, h in enumerate(truth)), default=(0.0, -1))
        if best[0] < iou:
            invented += 1
        elif truth[best[1]]["object"] == obj:
            right += 1
            covered.add(best[1])
        else:
            wrong += 1
    return {"right": right, "wrong": wrong, "invented": invented, "true_found": len(covered), "true": len(truth)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--cache", type=Path, help="keep / reuse each video's detections here (outside the repo)")
    ap.add_argument("--iou", type=float, default=0.1, help="temporal IoU for a found hold to match (default 0.1)")
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    args = ap.parse_args()
    root = shared_data("real-video")
    gt = json.loads((root / "ground_truth.json").read_text(encoding="utf-8"))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# bench_real_video: {os.cpu_count()} cores, load average {load:.1f}", file=sys.stderr)
    rows = []
    totals = {v: {"right": 0, "wrong": 0, "invented": 0, "true_found": 0, "true": 0} for v in VARIANTS}
    ms = {v: [] for v in VARIANTS}  # type: dict[str, list[float]]
    print(
        "| video | kind | true holds | variant | holds found (object start–end s) | right / wrong / invented | no known object |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name in sorted(k for k in gt if not k.startswith("_")):
        frames = detections(root / name, args.cache)
        truth = gt[name]["holds"]
        tt = ", ".join(f"{h['object']} {h['start_s']:g}–{h['end_s']:g}" for h in truth) or "—"
        for v, holds in VARIANTS.items():
            res = activity(frames, holds)
            sc = score(res["holds"], truth, args.iou)
            for k in totals[v]:
                totals[v][k] += sc[k]
            ms[v].append(res["activity_ms"])
            found = ", ".join(f"{o} {s:.1f}–{e:.1f}" for o, s, e in res["holds"]) or "—"
            unk = ", ".join(f"{s:.1f}–{e:.1f}" for s, e in res["unknown"]) or "—"
            print(
                f"| {name} | {gt[name]['kind']} | {tt} | {v} | {found} | {sc['right']} / {sc['wrong']} / "
                f"{sc['invented']} | {unk} |"
            )
            rows.append({"video": name, "variant": v, **res, **sc, "frames": len(frames)})
    print()
    for v, t in totals.items():
        found = t["right"] + t["wrong"] + t["invented"]
        print(
            f"{v}: {found} holds found, {t['right']} right ({t['right'] / max(found, 1):.0%} of found), {t['wrong']} "
            f"wrong object, {t['invented']} invented; true holds found {t['true_found']} / {t['true']}; activity "
            f"stage {np.mean(ms[v]):.2f} ms per frame (mean over videos)"
        )
    ratio = float(np.mean(ms["track"]) / max(np.mean(ms["frame"]), 1e-9))
    print(f"activity stage, track / frame: {ratio:.2f}× (same detections, same run, load average {load:.1f})")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "totals": totals, "load": load}, indent=1, default=str))


if __name__ == "__main__":
    main()
