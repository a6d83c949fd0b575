"""Activity-recognition stages on 640×480 frames, Table I style (paper §IV: 0.640 / 0.03 / 0.025 s on an i5-6200U).

Stages timed one at a time, back to back, after a warm-up:
- ``darknet``: Yolo-Fastest-1.1-XL (shared data) at 320×320 with OpenCV DNN on the TUM colour frame;
- ``marker``: the HSV marker detector (OpenCV path and pure-numpy path) on a simulated teadomain tabletop
  frame with 11 marker classes (falls back to a synthetic frame when the simulator is not available);
- ``activity``: depth (Alg. 1) + affordances (Eq. 1) + segmentation + fusion (Eq. 2) with 10 detections
  (2 hands, 8 objects) on the TUM depth frame — what ``ActivityRecognizer.update`` costs per frame.

For each: mean / median / p95 wall time per frame, CPU time per frame, CPU share (CPU time ÷ wall time ÷
cores: the share of the whole machine while the stage runs back to back), the share of the machine the
stage needs at 30 fps, and memory (resident-set growth while building + running the stage, and as a share
of the machine's RAM, like Table I's "Mem usage").

Then two small accuracy checks: Eq. 2 fusion on synthetic evidence (λ sweep: accuracy, and how often
predictions overrode evidence that favoured another action by more than 1.25×), and with ``--sim N``
activity recognition on N simulated executions (edit distance between emitted and true activities).

Run:  python benchmarks/bench_perception.py [--frames 200] [--sim 12]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from parc.datasets import shared_data
from parc.perception import ActionMapping, ActivityRecognizer, Detections, Frame, Fusion, create_detector
from parc.scoring.metrics import edit_distance

PAPER = {"darknet": (0.640, "83.7%", "4.9%"), "activity": (0.03, "0.01%", "0.3%"), "plan": (0.025, "0.08%", "0.1%")}


def _rss() -> int:
    try:
        import psutil  # type: ignore[import-untyped]

        return int(psutil.Process().memory_info().rss)
    except ImportError:  # pragma: no cover
        with Path("/proc/self/status").open() as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    return 0


def _total_ram() -> int:
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def measure(name: str, build: Callable[[], Callable[[int], Any]], frames: int, warmup: int = 5) -> dict[str, Any]:
    rss0 = _rss()
    step = build()
    for i in range(warmup):
        step(i)
    walls: list[float] = []
    c0 = time.process_time()
    w0 = time.perf_counter()
    for i in range(frames):
        t = time.perf_counter()
        step(i)
        walls.append(time.perf_counter() - t)
    wall = time.perf_counter() - w0
    cpu = time.process_time() - c0
    rss1 = _rss()
    cores = os.cpu_count() or 1
    walls.sort()
    return {
        "name": name,
        "mean_ms": 1000 * statistics.fmean(walls),
        "median_ms": 1000 * statistics.median(walls),
        "p95_ms": 1000 * walls[int(0.95 * (len(walls) - 1))],
        "cpu_ms": 1000 * cpu / frames,
        "cpu_share": cpu / wall / cores,
        "share_at_30fps": min(1.0, cpu / frames * 30 / cores),
        "mem_mb": max(0, rss1 - rss0) / 2**20,
        "mem_share": max(0, rss1 - rss0) / _total_ram(),
    }


def tum_frame() -> Frame:
    import cv2

    color: Any = cv2.imread(str(shared_data("rgbd", "tum_color.png")))
    depth: Any = cv2.imread(str(shared_data("rgbd", "tum_depth.png")), cv2.IMREAD_UNCHANGED)
    return Frame(color, depth, depth_scale=1 / 5000, timestamp_ns=0, index=0)


def sim_frame() -> tuple[Frame, dict[str, Any]]:
    try:
        from parc.sim import SimSource

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            src = SimSource("teadomain", 1, seed=3)  # 10 object colours + the glove: 11 marker classes
            frame = next(f for k, f in enumerate(src) if k == 120)  # mid-plan: the hand and all objects in view
        return frame, src.detector_settings()
    except Exception:  # pragma: no cover - simulator not there
        img = np.full((480, 640, 3), 200, np.uint8)
        img[100:200, 300:380] = (0, 0, 220)
        img[250:330, 250:300] = (90, 140, 210)
        return Frame(img), {"colors": {"mug": (0, 0, 220), "hand": (90, 140, 210)}}


def bench_darknet(frames: int) -> dict[str, Any]:
    frame = tum_frame()
    m = shared_data("models")

    def build() -> Callable[[int], Any]:
        det = create_detector(
            "darknet",
            cfg=m / "yolo-fastest-1.1-xl.cfg",
            weights=m / "yolo-fastest-1.1-xl.weights",
            names=m / "coco.names",
            input_size=320,
            confidence=0.3,
        )
        return lambda i: det.detect(frame)

    return measure("darknet Yolo-Fastest-1.1-XL @320", build, frames)


def bench_marker(frames: int, backend: str) -> dict[str, Any]:
    frame, settings = sim_frame()

    def build() -> Callable[[int], Any]:
        det = create_detector("marker", **settings, backend=backend)
        n = len(det.detect(frame))
        print(f"  marker/{backend}: {n} detections on the test frame ({len(det.class_names)} classes)", file=sys.stderr)
        return lambda i: det.detect(frame)

    return measure(f"marker ({backend})", build, frames)


def ten_detections(frame: Frame) -> Detections:
    """2 hands + 8 objects spread over the TUM frame (one hand on an object, one free)."""
    names = ("hand", "bottle", "cup", "book", "chair")
    boxes = [
        [330, 130, 370, 180],  # hand on the first bottle
        [20, 20, 70, 80],  # free hand
        [339, 118, 357, 191],
        [364, 126, 387, 196],
        [428, 137, 454, 184],
        [283, 20, 309, 110],
        [382, 138, 407, 184],
        [238, 205, 306, 241],
        [175, 141, 224, 209],
        [24, 256, 251, 478],
    ]
    cid = [0, 0, 1, 1, 1, 1, 1, 3, 3, 4]
    return Detections(boxes, [0.9] * 10, cid, names)


def bench_activity(frames: int, holds: dict[str, Any] | None = None) -> dict[str, Any]:
    """The activity stage; ``holds={"tracking": False}``: the per-frame labels of PARC ≤ 0.2 (the old path)."""
    frame0 = tum_frame()
    dets = ten_detections(frame0)

    def build() -> Callable[[int], Any]:
        rec = ActivityRecognizer(ActionMapping(ignore=("chair",)), holds=holds)
        rec.set_predictions([("Hold(bottle)", 0.5), ("Hold(cup)", 0.3)])

        def step(i: int) -> Any:
            f = Frame(frame0.color, frame0.depth, timestamp_ns=i * 33_333_333, index=i, depth_scale=frame0.depth_scale)
            return rec.update(f, dets)

        return step

    label = "tracks (default)" if holds is None else "per-frame labels (old path)"
    return measure(f"depth + affordance + activity (10 dets), {label}", build, frames)


def fusion_check(trials: int, seed: int) -> list[tuple[float, float, float]]:
    """Synthetic Eq. 2 check. Each trial: 4 candidate actions; the true one's accumulated evidence is
    U(0.5, 1); one rival's is the true one's × U(0.5, 1.15) (sometimes the rival looks better: a confusable
    neighbour), the others × U(0, 0.5). The predictions are right 70 % of the time (the true action gets
    0.6, the rest share 0.4), otherwise they favour a random wrong action. Returns (λ, accuracy,
    override rate) where an override = the emitted action is not the evidence winner although the winner's
    evidence exceeds the emitted one's by more than 1.25×."""
    rng = np.random.default_rng(seed)
    out = []
    cases = []
    for _ in range(trials):
        ev = {"a": rng.uniform(0.5, 1.0)}
        ev["b"] = ev["a"] * rng.uniform(0.5, 1.15)
        ev["c"] = ev["a"] * rng.uniform(0.0, 0.5)
        ev["d"] = ev["a"] * rng.uniform(0.0, 0.5)
        good = rng.random() < 0.7
        fav = "a" if good else str(rng.choice(["b", "c", "d"]))
        preds = {k: (0.6 if k == fav else 0.4 / 3) for k in ev}
        cases.append((ev, preds))
    for lam in (0.0, 0.1, 0.2, 0.3, 0.5, 0.8):
        f = Fusion(lam)
        correct = over = 0
        for ev, preds in cases:
            post = f.posterior(ev, preds)
            best = max(post, key=lambda k: post[k])
            top = max(ev, key=lambda k: ev[k])
            correct += best == "a"
            over += best != top and ev[top] > 1.25 * ev[best]
        out.append((lam, correct / trials, over / trials))
    return out


def sim_check(
    n: int,
    seed: int,
    segmenter: dict[str, Any] | None = None,
    sim_settings: dict[str, Any] | None = None,
    holds: dict[str, Any] | None = None,
) -> dict[str, float]:
    from parc.sim import SimSource

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        src = SimSource("teadomain", n, seed=seed, **(sim_settings or {}))
    det = create_detector("marker", **src.detector_settings())
    mapping = ActionMapping(actions=src.action_map(), default=None)
    rec = ActivityRecognizer(mapping, symbols=src.terminals, segmenter=segmenter, holds=holds or None)
    got: dict[int, list[str]] = {}
    seq = -1
    for f in src:
        if f.meta.get("sequence_start"):
            if seq >= 0:
                last = rec.flush()
                if last is not None:
                    got[seq].append(last.symbol)
            rec.reset()
            seq = int(f.meta["sequence"])
            got[seq] = []
        up = rec.update(f, det.detect(f))
        if up.observation is not None:
            got[seq].append(up.observation.symbol)
    last = rec.flush()
    if last is not None:
        got[seq].append(last.symbol)
    errs = tot = exact = 0
    for sq in src.sequences:
        e = edit_distance(got.get(sq.index, []), list(sq.observed))
        errs += e
        tot += len(sq.observed)
        exact += e == 0
    return {"sequences": float(n), "activities": float(tot), "edit_rate": errs / max(tot, 1), "exact": exact / n}


def _kv(text: str) -> dict[str, Any]:
    def value(v: str) -> Any:
        if v.lower() in ("true", "false"):
            return v.lower() == "true"
        for conv in (int, float):
            try:
                return conv(v)
            except ValueError:
                pass
        return v

    return {k: value(v) for k, v in (kv.split("=", 1) for kv in text.split(",") if kv)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=200, help="timed frames per stage (default 200)")
    ap.add_argument("--sim", type=int, default=0, help="also run activity recognition on N simulated executions")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--segmenter", default="", help="segmenter settings for --sim, e.g. min_frames=3,release_frames=5")
    ap.add_argument("--sim-settings", default="", help="SimSource settings for --sim, e.g. egomotion=0.5,speed=1.5")
    ap.add_argument("--only-sim", action="store_true", help="skip the timings")
    ap.add_argument("--holds", default="", help="hold-evidence settings for --sim, e.g. tracking=false (the old path)")
    args = ap.parse_args()
    import cv2

    print(
        f"machine: {os.cpu_count()} CPUs, {_total_ram() / 2**30:.1f} GiB RAM; OpenCV {cv2.__version__} ({cv2.getNumThreads()} threads)"
    )
    seg = _kv(args.segmenter)
    sim_settings = _kv(args.sim_settings)
    if args.only_sim:
        holds = _kv(args.holds)
        res = sim_check(args.sim, args.seed, seg, sim_settings, holds)
        print(
            f"simulator ({args.sim} executions, seed {args.seed}, segmenter {seg}, sim {sim_settings}, holds {holds}): edit rate {res['edit_rate']:.3f}, exact {res['exact']:.2f}"
        )
        return
    rows = [
        bench_darknet(max(20, args.frames // 4)),
        bench_marker(args.frames, "cv2"),
        bench_marker(args.frames, "numpy"),
        bench_activity(args.frames),
        bench_activity(args.frames, {"tracking": False}),
    ]
    print()
    hdr = f"{'stage':48s} {'mean ms':>8s} {'median':>7s} {'p95':>7s} {'CPU ms':>7s} {'CPU share':>9s} {'@30fps':>7s} {'mem MB':>7s} {'mem %':>6s}"
    print(hdr)
    for r in rows:
        print(
            f"{r['name']:48s} {r['mean_ms']:8.2f} {r['median_ms']:7.2f} {r['p95_ms']:7.2f} {r['cpu_ms']:7.2f} "
            f"{100 * r['cpu_share']:8.1f}% {100 * r['share_at_30fps']:6.1f}% {r['mem_mb']:7.1f} {100 * r['mem_share']:5.2f}%"
        )
    print()
    print("paper Table I (i5-6200U, C++): object classification 0.640 s, CPU 83.7 %, mem 4.9 %; "
          "activity recognition 0.03 s, CPU 0.01 %, mem 0.3 %; plan recognition 0.025 s, CPU 0.08 %, mem 0.1 %")  # fmt: skip
    print()
    print("Eq. 2 fusion, synthetic check (10,000 trials): λ, accuracy, overrides of >1.25× evidence")
    for lam, acc, over in fusion_check(10_000, args.seed):
        print(f"  λ={lam:.1f}  accuracy {acc:.3f}  overrides {over:.4f}")
    if args.sim:
        t = time.perf_counter()
        res = sim_check(args.sim, args.seed, seg, sim_settings)
        print()
        print(
            f"simulator ({args.sim} teadomain executions, seed {args.seed}): {int(res['activities'])} activities, "
            f"edit-distance error rate {res['edit_rate']:.3f}, exact sequences {res['exact']:.2f} "
            f"({time.perf_counter() - t:.0f} s)"
        )


if __name__ == "__main__":
    main()
