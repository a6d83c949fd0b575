"""Real photographs: hands, held objects and false ``Hold`` with the real-camera defaults; and their timings.

Accuracy (``../shared/data/real-hands``: real photographs with ground truth in ``ground_truth.json``):
each photograph is one frame in image mode through the real-camera defaults — ``darknet+mediapipe``
(Yolo-Fastest-1.1-XL at 320×320 for COCO objects + MediaPipe hands) → Algorithm 1 → Eq. 1 → segmentation,
the segmentation reduced to a single-frame decision (an action is on when its Eq. 1 probability reaches the
segmenter's ``enter`` threshold on that frame; the best one is the ``Hold``). Photographs have no depth, so
Algorithm 1 gives no depth and Eq. 1 runs on 2-D proximity alone (``distDepth`` = 1). Per image and in
total: hands found vs true (the number of hand boxes, counted up to the true number; the ground truth has no
boxes), the held object found vs true, false ``Hold`` (a ``Hold`` on an image where nothing is held, or of
an object not held). For scale, MediaPipe Hands alone (full model, image mode, its default thresholds and
two hands) runs on the same images in the same run.

Timings (``--frames``, 640×480, the machine's cores): each photograph letterboxed to 640×480 becomes a
"clip" of frames with a small camera shake (one pixel per frame), with the TUM depth frame attached so that
Algorithm 1 does real work; every stage is run back to back on the same frames and reported as the median
and 95th percentile ms per frame, and the median CPU time per frame (all threads: less sensitive than wall
time to other jobs on the cores): MediaPipe hands lite / full in video mode (tracking) and in image mode
(one pass, and the default image mode with tiles), Yolo-Fastest-XL@320, and the whole real-camera perception
(composite detector + Algorithm 1 + Eq. 1 + segmentation) in video mode, its parts in parallel and one
after the other (the default).

Run:  python benchmarks/bench_real_hands.py [--frames 300] [--no-timing] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from parc.datasets import shared_data
from parc.perception import ActionMapping, ActivityRecognizer, Frame, create_detector
from parc.perception.activity import SegmenterConfig

# COCO classes a hand can hold (what the benchmark maps to Hold(class)); persons, furniture, vehicles,
# animals and large appliances never produce an action.
HANDHELD = (
    "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple", "sandwich", "orange",
    "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "cell phone", "remote", "book", "scissors",
    "toothbrush", "mouse", "teddy bear", "vase", "sports ball", "frisbee", "umbrella", "handbag",
)  # fmt: skip
SINGLE_FRAME = SegmenterConfig(min_frames=1, release_frames=1, alpha=1.0, merge_frames=0, hold_missing=0)
REAL_CAMERA: dict[str, dict[str, Any]] = {
    "darknet": {"model": "yolo-fastest-1.1-xl", "input_size": 320},
    "mediapipe": {"model": "lite"},
}


def mapping() -> ActionMapping:
    return ActionMapping(hands=("hand",), actions={c: f"Hold({c})" for c in HANDHELD}, default=None)


def load_images() -> tuple[Path, dict[str, Any]]:
    root = shared_data("real-hands")
    gt = json.loads((root / "ground_truth.json").read_text(encoding="utf-8"))
    return root, gt


def read(path: Path) -> Any:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        msg = f"{path}: cannot read the image"
        raise SystemExit(msg)
    return img


def decide(det: Any, img: Any) -> tuple[int, str | None, list[str]]:
    """(hands found, the Hold's object or None, object classes seen) for one photograph."""
    rec = ActivityRecognizer(mapping(), segmenter=SINGLE_FRAME, fusion=False)
    frame = Frame(img, timestamp_ns=0, index=0)
    dets = det.detect(frame)
    up = rec.update(frame, dets)
    obs = up.observation or rec.flush()
    held = obs.symbol[5:-1] if obs is not None else None
    names = dets.names
    return sum(n == "hand" for n in names), held, sorted({n for n in names if n != "hand"})


def accuracy(tta: tuple[str, ...] = ()) -> dict[str, Any]:
    root, gt = load_images()
    composite = create_detector(
        "darknet+mediapipe", **REAL_CAMERA, **{"mediapipe.mode": "image", "mediapipe.tta": list(tta)}
    )
    alone = create_detector("mediapipe", model="full", mode="image", max_hands=2, tiles=0)
    rows: list[dict[str, Any]] = []
    for name, g in sorted(gt.items()):
        img = read(root / name)
        t = time.perf_counter()
        n_hands, held, seen = decide(composite, img)
        ms = (time.perf_counter() - t) * 1000
        n_alone = len(alone.detect(Frame(img)))
        truth = list(g["held"])
        rows.append(
            {
                "image": name,
                "kind": g["kind"],
                "size": f"{img.shape[1]}×{img.shape[0]}",
                "hands_true": int(g["hands"]),
                "hands_found": n_hands,
                "hands_mediapipe_alone": n_alone,
                "held_true": truth,
                "hold": held,
                "held_right": bool(truth) and held in truth,
                "false_hold": held is not None and held not in truth,
                "objects_seen": seen,
                "ms": round(ms, 1),
            }
        )
    with_hands = [r for r in rows if r["hands_true"] > 0]
    holding = [r for r in rows if r["held_true"]]
    not_holding = [r for r in rows if not r["held_true"]]
    free = [r for r in rows if r["hands_true"] == 0]

    def share(xs: list[bool]) -> float:
        return sum(xs) / max(len(xs), 1)

    total = {
        "images": len(rows),
        "images_with_hand_found": share([r["hands_found"] > 0 for r in with_hands]),
        "hands_found": sum(min(r["hands_found"], r["hands_true"]) for r in with_hands),
        "hands_true": sum(r["hands_true"] for r in with_hands),
        "false_hand_images": sum(r["hands_found"] > 0 for r in free),
        "held_right": share([r["held_right"] for r in holding]),
        "false_hold_not_holding": sum(r["false_hold"] for r in not_holding),
        "false_hold_all": sum(r["false_hold"] for r in rows),
        "alone_images_with_hand_found": share([r["hands_mediapipe_alone"] > 0 for r in with_hands]),
        "alone_hands_found": sum(min(r["hands_mediapipe_alone"], r["hands_true"]) for r in with_hands),
        "alone_false_hand_images": sum(r["hands_mediapipe_alone"] > 0 for r in free),
        "n_with_hands": len(with_hands),
        "n_holding": len(holding),
        "n_not_holding": len(not_holding),
        "n_hand_free": len(free),
    }
    return {"rows": rows, "total": total}


def print_accuracy(res: dict[str, Any]) -> None:
    print("| image | kind | size | hands found / true (MediaPipe alone) | Hold / held | objects seen |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in res["rows"]:
        held = ", ".join(r["held_true"]) or "—"
        mark = " ✓" if r["held_right"] else (" ✗ false" if r["false_hold"] else "")
        print(
            f"| {r['image']} | {r['kind']} | {r['size']} | {r['hands_found']} / {r['hands_true']} "
            f"({r['hands_mediapipe_alone']}) | {r['hold'] or '—'}{mark} / {held} | {', '.join(r['objects_seen'])} |"
        )
    t = res["total"]
    print()
    print(
        f"images with a hand found: {t['images_with_hand_found']:.0%} of {t['n_with_hands']} "
        f"(MediaPipe alone {t['alone_images_with_hand_found']:.0%}); hands found {t['hands_found']} / "
        f"{t['hands_true']} = {t['hands_found'] / max(t['hands_true'], 1):.0%} (alone {t['alone_hands_found']} = "
        f"{t['alone_hands_found'] / max(t['hands_true'], 1):.0%}); hand-free images with a hand: "
        f"{t['false_hand_images']} of {t['n_hand_free']} (alone {t['alone_false_hand_images']})"
    )
    print(
        f"held object right: {t['held_right']:.0%} of {t['n_holding']} holding images; false Hold on images where "
        f"nothing is held: {t['false_hold_not_holding']} of {t['n_not_holding']}; false Hold in all: {t['false_hold_all']}"
    )


# ------------------------------------------------------------------------------------------------- backends


def _iou(a: Any, b: Any) -> float:
    w = max(0.0, float(min(a[2], b[2]) - max(a[0], b[0])))
    h = max(0.0, float(min(a[3], b[3]) - max(a[1], b[1])))
    union = float((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1])) - w * h
    return w * h / max(union, 1e-9)


def backend_agreement(tiles: int) -> dict[str, Any]:
    """Hand boxes of the two backends (lite models, image mode) on every photograph: how many each finds,
    how many pair up (greedy, IoU ≥ 0.5) and the pairs' mean IoU."""
    root, gt = load_images()
    mp = create_detector("mediapipe", mode="image", tiles=tiles)
    lt = create_detector("mediapipe", mode="image", tiles=tiles, backend="litert")
    n_mp = n_lt = pairs = 0
    ious: list[float] = []
    per: list[str] = []
    for name in sorted(gt):
        img = read(root / name)
        a, b = mp.detect(Frame(img)).xyxy, lt.detect(Frame(img)).xyxy
        n_mp += len(a)
        n_lt += len(b)
        used: set[int] = set()
        for box in a:
            cands = [(_iou(box, bb), j) for j, bb in enumerate(b) if j not in used]
            best = max(cands, default=(0.0, -1))
            if best[0] >= 0.5:
                used.add(best[1])
                ious.append(best[0])
        pairs = len(ious)
        per.append(f"{name}: {len(a)}/{len(b)}")
    return {
        "tiles": tiles,
        "mediapipe_boxes": n_mp,
        "litert_boxes": n_lt,
        "pairs": pairs,
        "mean_iou": float(np.mean(ious)) if ious else float("nan"),
        "per_image": per,
    }


# ------------------------------------------------------------------------------------------------- timing


def clip_frames(n: int) -> list[Frame]:
    """``n`` 640×480 frames: each photograph letterboxed, shaken by a pixel per frame, with the TUM depth."""
    import cv2

    from parc.perception.detectors.onnx import letterbox

    root, gt = load_images()
    depth: Any = cv2.imread(str(shared_data("rgbd", "tum_depth.png")), cv2.IMREAD_UNCHANGED)
    photos = [letterbox(read(root / name), (640, 480), pad_value=0)[0] for name in sorted(gt)]
    per = max(1, n // len(photos))
    frames: list[Frame] = []
    for k in range(n):
        base = photos[(k // per) % len(photos)]
        dx = (k % per) % 5 - 2
        img = np.ascontiguousarray(np.roll(base, dx, axis=1))
        meta = {"sequence_start": True} if k % per == 0 else {}
        frames.append(Frame(img, depth, timestamp_ns=k * 33_333_333, index=k, depth_scale=1 / 5000, meta=meta))
    return frames


def time_stage(name: str, step: Any, frames: list[Frame], warmup: int = 5) -> dict[str, Any]:
    for f in frames[:warmup]:
        step(f)
    wall: list[float] = []
    cpu_ms: list[float] = []
    c0 = time.process_time()
    t0 = time.perf_counter()
    for f in frames:
        t, c = time.perf_counter(), time.process_time()
        step(f)
        wall.append((time.perf_counter() - t) * 1000)
        cpu_ms.append((time.process_time() - c) * 1000)
    total = time.perf_counter() - t0
    cpu = (time.process_time() - c0) / max(total, 1e-9)
    q = statistics.quantiles(wall, n=20)
    return {
        "stage": name,
        "median_ms": statistics.median(wall),
        "p95_ms": q[-1],
        "cpu_median_ms": statistics.median(cpu_ms),
        "cpu_cores": cpu,
    }


def timing(n: int, whole_only: bool = False) -> list[dict[str, Any]]:
    frames = clip_frames(n)
    out: list[dict[str, Any]] = []
    for backend in () if whole_only else ("mediapipe", "litert"):
        for model in ("lite", "full"):
            det = create_detector("mediapipe", model=model, mode="auto", backend=backend)
            out.append(time_stage(f"hands {backend} {model}, video mode (tracking)", det.detect, frames))
            det = create_detector("mediapipe", model=model, mode="image", tiles=0, backend=backend)
            out.append(time_stage(f"hands {backend} {model}, image mode, one pass", det.detect, frames))
        det = create_detector("mediapipe", model="lite", mode="image", backend=backend)
        out.append(time_stage(f"hands {backend} lite, image mode default (frame + 2×2 tiles)", det.detect, frames))
    if not whole_only:
        det = create_detector("mediapipe", model="lite", backend="litert", palm_every=5)
        out.append(time_stage("hands litert lite, video mode, palm detection every 5th frame", det.detect, frames))
        dk = create_detector("darknet", **REAL_CAMERA["darknet"])
        out.append(time_stage("darknet Yolo-Fastest-XL @320", dk.detect, frames))
    comp = create_detector("darknet+mediapipe", **REAL_CAMERA, parallel=True)
    rec = ActivityRecognizer(mapping(), fusion=False)

    def whole(f: Frame) -> Any:
        return rec.update(f, comp.detect(f))

    out.append(
        time_stage("real-camera perception: darknet+mediapipe + Alg. 1 + Eq. 1 + segmentation, parallel", whole, frames)
    )
    seq = create_detector("darknet+mediapipe", **REAL_CAMERA, parallel=False)
    rec_seq = ActivityRecognizer(mapping(), fusion=False)

    def whole_seq(f: Frame) -> Any:
        return rec_seq.update(f, seq.detect(f))

    out.append(time_stage("real-camera perception, parts one after the other (the default)", whole_seq, frames))
    old = create_detector("darknet+mediapipe", **REAL_CAMERA, parallel=False)
    rec_old = ActivityRecognizer(mapping(), fusion=False, holds={"tracking": False})

    def whole_old(f: Frame) -> Any:
        return rec_old.update(f, old.detect(f))

    out.append(
        time_stage("real-camera perception, default, per-frame labels (the old path, no tracks)", whole_old, frames)
    )
    return out


TTA_VARIANTS: tuple[tuple[str, ...], ...] = ((), ("pad",), ("mirror",), ("pad", "mirror"))


def tta_comparison() -> list[dict[str, Any]]:
    """The accuracy figures with each test-time augmentation of the hand detector (same photographs, one run)."""
    out = []
    for tta in TTA_VARIANTS:
        res = accuracy(tta)
        t = res["total"]
        ms = statistics.median(r["ms"] for r in res["rows"])
        out.append({"tta": "+".join(tta) or "none", **t, "median_ms_per_image": ms})
    return out


def border_cuts(fraction: float = 0.45) -> list[dict[str, Any]]:
    """Hands cut by the image border, made from every photograph: for each hand the default detector finds on
    the whole photograph, the photograph is cropped so that its left, right or top border cuts ``fraction``
    of the hand's box away (an arm entering from the side or the top). A cut hand counts as found when a hand
    box of the crop overlaps its visible part with IoU ≥ 0.3. Every variant sees the same crops."""
    root, gt = load_images()
    base = create_detector("mediapipe", model="lite", mode="image")
    crops: list[tuple[Any, Any]] = []
    for name in sorted(gt):
        img = read(root / name)
        h, w = img.shape[:2]
        for b in base.detect(Frame(img)).xyxy.tolist():
            x0, y0, x1, y1 = b
            cx, cy = x0 + fraction * (x1 - x0), y0 + fraction * (y1 - y0)
            rx = x1 - fraction * (x1 - x0)
            for side, box in (
                ("left", (round(cx), 0, w, h)),
                ("right", (0, 0, round(rx), h)),
                ("top", (0, round(cy), w, h)),
            ):
                c0, r0, c1, r1 = box
                if c1 - c0 < 64 or r1 - r0 < 64:
                    continue
                vis = [max(x0, c0) - c0, max(y0, r0) - r0, min(x1, c1) - c0, min(y1, r1) - r0]
                crops.append((np.ascontiguousarray(img[r0:r1, c0:c1]), vis))
                del side
    out = []
    for tta in TTA_VARIANTS:
        det = create_detector("mediapipe", model="lite", mode="image", tta=list(tta))
        found = 0
        times = []
        for crop, vis in crops:
            t = time.perf_counter()
            boxes = det.detect(Frame(crop)).xyxy
            times.append((time.perf_counter() - t) * 1000)
            found += any(_iou(bb, vis) >= 0.3 for bb in boxes)
        out.append(
            {
                "tta": "+".join(tta) or "none",
                "cut_hands": len(crops),
                "found": found,
                "median_ms": statistics.median(times) if times else 0.0,
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--frames", type=int, default=300, help="frames per timed stage (default 300)")
    ap.add_argument("--no-timing", action="store_true", help="no timings")
    ap.add_argument("--no-backends", action="store_true", help="no mediapipe / litert comparison")
    ap.add_argument("--json", type=Path, help="also write the results as JSON")
    ap.add_argument("--no-tta", action="store_true", help="no test-time augmentation comparison")
    ap.add_argument("--no-accuracy", action="store_true", help="no accuracy table (timings only)")
    ap.add_argument("--whole-only", action="store_true", help="time only the whole real-camera perception rows")
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# bench_real_hands: {os.cpu_count()} cores, load average {load:.1f}", file=sys.stderr)
    res: dict[str, Any] = {}
    if not args.no_accuracy:
        res["accuracy"] = accuracy()
        print_accuracy(res["accuracy"])
    if not args.no_tta:
        res["tta"] = tta_comparison()
        res["border_cuts"] = border_cuts()
        print()
        print("hand detector test-time augmentation (mediapipe.tta), real-camera defaults otherwise:")
        print(
            "| tta | images with a hand found | hands found | hand-free images with a hand | false Hold (not holding) | median ms per photograph |"
        )
        print("| --- | --- | --- | --- | --- | --- |")
        for r in res["tta"]:
            print(
                f"| {r['tta']} | {r['images_with_hand_found']:.0%} of {r['n_with_hands']} | {r['hands_found']} / "
                f"{r['hands_true']} | {r['false_hand_images']} of {r['n_hand_free']} | {r['false_hold_not_holding']} of "
                f"{r['n_not_holding']} | {r['median_ms_per_image']:.0f} |"
            )
        print()
        print(
            "hands cut by the image border (crops of every photograph, 45 % of each found hand cut away; MediaPipe lite, image mode):"
        )
        print("| tta | cut hands found | median ms per crop |")
        print("| --- | --- | --- |")
        for r in res["border_cuts"]:
            print(
                f"| {r['tta']} | {r['found']} / {r['cut_hands']} = {r['found'] / max(r['cut_hands'], 1):.0%} | {r['median_ms']:.0f} |"
            )
    if not args.no_backends:
        res["backends"] = [backend_agreement(0), backend_agreement(2)]
        print()
        for r in res["backends"]:
            print(
                f"backends, lite, image mode, tiles={r['tiles']}: mediapipe {r['mediapipe_boxes']} hand boxes, litert "
                f"{r['litert_boxes']}, {r['pairs']} pairs with IoU ≥ 0.5 (mean IoU {r['mean_iou']:.3f}); per image "
                f"mediapipe/litert: {'; '.join(r['per_image'])}"
            )
    if not args.no_timing:
        res["timing"] = timing(args.frames, args.whole_only)
        print()
        print(f"timings, {args.frames} frames of 640×480 each, back to back in one run (load average {load:.1f}):")
        print("| stage | median ms | p95 ms | CPU ms per frame (median, all threads) | CPU cores busy |")
        print("| --- | --- | --- | --- | --- |")
        for r in res["timing"]:
            print(
                f"| {r['stage']} | {r['median_ms']:.1f} | {r['p95_ms']:.1f} | {r['cpu_median_ms']:.1f} | "
                f"{r['cpu_cores']:.2f} |"
            )
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=str), encoding="utf-8")


if __name__ == "__main__":
    main()
