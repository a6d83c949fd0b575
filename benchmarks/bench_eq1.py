"""Eq. 1's 2-D term on real photographs and on the simulator: the grasp model against the contact model.

Real photographs (``../shared/data/real-hands``, ground truth in ``ground_truth.json``): each photograph is
run once through the real-camera detector (``darknet+mediapipe``: Yolo-Fastest-1.1-XL at 320 + MediaPipe
hands, image mode); every hand–object pair whose object is a ``coco-kitchen`` class is scored by Eq. 1 under
each model (photographs have no depth: ``distDepth`` = 1). Per image: the single-frame decision (the best
pair when it reaches the segmenter's ``enter``), the number of pairs at or above ``enter`` and the best
scores. In total: held object right (of the images where something is held), false ``Hold`` (a ``Hold``
of an object not held), and pairs ≥ ``enter`` on images where nothing is held or of objects not held.

Simulator (``--sim N``): N teadomain executions without and N with camera egomotion (0.5); the marker
detector and Algorithm 1 run once per frame, then the activity stage with each ``grasp_overlap`` value;
edit distance between the emitted and the true activities (rate per activity) and the share of executions
recognised exactly.

Run:  python benchmarks/bench_eq1.py [--no-real] [--sim 12] [--values 0,0.05,0.08,0.1,0.12,0.15,0.2]
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from typing import Any

import numpy as np

from parc.datasets import shared_data
from parc.perception import ActionMapping, ActivityRecognizer, Detections, Frame, create_detector
from parc.perception.affordance import AffordanceModel
from parc.perception.depth import DepthFeatures, DepthMeasurement
from parc.perception.mapping_io import named_mapping
from parc.perception.segmentation import SegmenterConfig
from parc.scoring.metrics import edit_distance

ENTER = SegmenterConfig().enter


def real_detections() -> list[tuple[str, dict[str, Any], Detections]]:
    import cv2

    root = shared_data("real-hands")
    gt = json.loads((root / "ground_truth.json").read_text(encoding="utf-8"))
    det = create_detector(
        "darknet+mediapipe", darknet={"model": "yolo-fastest-1.1-xl", "input_size": 320}, mediapipe={"mode": "image"}
    )
    out = []
    for name, g in sorted(gt.items()):
        img = cv2.imread(str(root / name), cv2.IMREAD_COLOR)
        if img is None:
            msg = f"{root / name}: cannot read the image"
            raise SystemExit(msg)
        out.append((name, g, det.detect(Frame(img))))
    return out


def score_real(rows: list[tuple[str, dict[str, Any], Detections]], model: AffordanceModel) -> dict[str, Any]:
    mapping = named_mapping("coco-kitchen")
    per: list[dict[str, Any]] = []
    for name, g, d in rows:
        names = d.names
        hi = np.array([i for i, n in enumerate(names) if mapping.is_hand(n)], np.int64)
        oi = np.array([i for i, n in enumerate(names) if mapping.action_for(n) is not None], np.int64)
        pairs: list[tuple[float, str]] = []
        if hi.size and oi.size:
            p = model.pairs(d[hi], d[oi])
            pairs = sorted(
                ((float(p[a, b]), names[int(o)]) for a in range(hi.size) for b, o in enumerate(oi)), reverse=True
            )
        held = pairs[0][1] if pairs and pairs[0][0] >= ENTER else None
        truth = list(g["held"])
        per.append(
            {
                "image": name,
                "held_true": truth,
                "hold": held,
                "pairs_at_enter": sum(v >= ENTER for v, _ in pairs),
                "false_pairs_at_enter": sum(v >= ENTER and n not in truth for v, n in pairs),
                "top": [(round(v, 2), n) for v, n in pairs[:3]],
            }
        )
    holding = [r for r in per if r["held_true"]]
    return {
        "images": per,
        "held_right": sum(r["hold"] in r["held_true"] for r in holding),
        "holding_images": len(holding),
        "false_hold": sum(r["hold"] is not None and r["hold"] not in r["held_true"] for r in per),
        "false_pairs_at_enter": sum(r["false_pairs_at_enter"] for r in per),
    }


def sim_cache(n: int, seed: int, **settings: Any) -> dict[str, Any]:
    from parc.sim import SimSource

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        src = SimSource("teadomain", n, seed=seed, **settings)
    det = create_detector("marker", **src.detector_settings())
    depth = DepthFeatures()
    rows = []
    for f in src:
        d = det.detect(f)
        if len(d) and f.depth is not None:
            d = d.with_depth(depth(f, d).depth)
        rows.append((f.timestamp_ns, f.index, bool(f.meta.get("sequence_start")), f.meta.get("sequence"), d))
    truth = {sq.index: list(sq.observed) for sq in src.sequences}
    return {"rows": rows, "truth": truth, "map": src.action_map(), "terms": src.terminals}


def sim_score(cache: dict[str, Any], model: AffordanceModel) -> tuple[float, float]:
    rec = ActivityRecognizer(
        ActionMapping(actions=cache["map"], default=None), symbols=cache["terms"], affordance=model, depth=False
    )
    img = np.zeros((2, 2, 3), np.uint8)
    got: dict[int, list[str]] = {}
    seq = -1
    for t, i, start, sq, d in cache["rows"]:
        if start:
            if seq >= 0 and (last := rec.flush()) is not None:
                got[seq].append(last.symbol)
            rec.reset()
            seq = int(sq)
            got[seq] = []
        up = rec.update(Frame(img, timestamp_ns=t, index=i), d, depth=DepthMeasurement(d, d, None, frozenset()))
        if up.observation is not None:
            got[seq].append(up.observation.symbol)
    if (last := rec.flush()) is not None:
        got[seq].append(last.symbol)
    errs = sum(edit_distance(got.get(k, []), v) for k, v in cache["truth"].items())
    total = sum(len(v) for v in cache["truth"].values())
    exact = sum(edit_distance(got.get(k, []), v) == 0 for k, v in cache["truth"].items())
    return errs / max(total, 1), exact / max(len(cache["truth"]), 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--no-real", action="store_true", help="skip the real photographs")
    ap.add_argument("--sim", type=int, default=0, help="N simulated executions (and N with egomotion)")
    ap.add_argument("--values", default="0,0.05,0.08,0.1,0.12,0.15,0.2", help="grasp_overlap values (0: contact)")
    a = ap.parse_args()
    values = [float(v) for v in a.values.split(",")]
    if not a.no_real:
        rows = real_detections()
        print(f"## Real photographs ({len(rows)}), single-frame decision at enter = {ENTER}, coco-kitchen classes")
        for g in (0.0, AffordanceModel().grasp_overlap):
            r = score_real(rows, AffordanceModel(grasp_overlap=g))
            label = "contact model (grasp_overlap 0)" if g == 0 else f"grasp model (grasp_overlap {g})"
            print(f"\n### {label}\n")
            print("| image | held (truth) | Hold | pairs ≥ enter | of them not held | best pairs |")
            print("| --- | --- | --- | --- | --- | --- |")
            for x in r["images"]:
                print(
                    f"| {x['image']} | {', '.join(x['held_true']) or '—'} | {x['hold'] or '—'} | {x['pairs_at_enter']} "
                    f"| {x['false_pairs_at_enter']} | {x['top']} |"
                )
            print(
                f"\nheld right {r['held_right']}/{r['holding_images']}, false Hold {r['false_hold']}, "
                f"pairs ≥ enter of objects not held {r['false_pairs_at_enter']}"
            )
    if a.sim:
        caches = {"plain": sim_cache(a.sim, 0), "egomotion 0.5": sim_cache(a.sim, 1, egomotion=0.5)}
        print(f"\n## Simulator: teadomain, {a.sim} executions each\n")
        print("| grasp_overlap | " + " | ".join(f"{k}: edit rate, exact" for k in caches) + " |")
        print("| --- | " + " | ".join("---" for _ in caches) + " |")
        for g in values:
            m = AffordanceModel(grasp_overlap=g)
            cells = [f"{e:.3f}, {x:.2f}" for e, x in (sim_score(c, m) for c in caches.values())]
            print(f"| {g:g}{' (contact)' if g == 0 else ''} | " + " | ".join(cells) + " |", flush=True)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
