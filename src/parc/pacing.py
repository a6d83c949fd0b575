"""Does the pipeline keep up with the camera? If not, which stage is slowest and which setting cuts it.

:func:`rate_advice` compares the pipeline's mean work per frame (its stages' ms, the source's reading
included) with the camera's frame interval and, when the stream runs below the camera rate (by more than
``margin``, 5 %), returns a :class:`RateAdvice`: the slowest stage (for a composite detector such as
``darknet+mediapipe``, its slowest part), and the settings that cut that stage, most effective first.
``parc run`` prints :meth:`RateAdvice.message` as a warning; the decision is here, not in the CLI.

The camera rate is the source's declared rate (``fps`` of a video file, a RealSense stream, the simulator)
when it has one, else the rate of the frames' timestamps (:func:`camera_rate`: the 10th percentile of the
intervals, since a live source that drops frames because PARC is slow stretches the later ones).

What each stage's settings do (measured in ``docs/benchmarks.md``, Perception):

- object detector (``darknet`` / ``onnx``): ``input_size`` — the network's cost grows with its square
  (320 → 256: about 0.64×);
- hand detector (``mediapipe``): ``backend: litert`` with ``palm_every: N`` — the hand-detection stride:
  while a hand is tracked, palm detection runs on every N-th frame only; ``model: lite``; ``tiles: 0``
  (image mode only);
- a composite detector: ``parallel: true`` runs its parts at once (a gain on more than 2 free cores);
- depth (Algorithm 1): ``depth.grid`` (fewer cells), or ``depth: false`` (colour only);
- goal recognition: fewer particles (``--particles``), or ``exact`` on a small library;
- sinks: fewer or smaller outputs (an annotated video is the costly one);
- source: a smaller camera resolution, or ``every=N`` on a video file.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["RateAdvice", "camera_rate", "declared_fps", "mean_of", "rate_advice", "stage_settings"]

#: the stages that cost time, in the pipeline's order (``total`` is their sum without the source)
WORK_STAGES = ("source", "detect", "depth", "activity", "recognize", "sinks")


@dataclass(frozen=True)
class RateAdvice:
    """The stream runs below the camera rate: by how much, where the time goes, what to change."""

    camera_fps: float
    pipeline_fps: float
    stage: str  #: the slowest stage (``detect``, ``depth``, …)
    part: str | None  #: the slowest part of a composite detector (``darknet``, ``mediapipe``), if known
    stage_ms: float  #: the slowest stage's (or part's) mean ms per frame
    frame_ms: float  #: the pipeline's mean work per frame
    settings: tuple[str, ...]  #: settings that cut the slowest stage, most effective first

    @property
    def budget_ms(self) -> float:
        """The camera's frame interval."""
        return 1000.0 / self.camera_fps

    def message(self) -> str:
        where = f"{self.stage} ({self.part})" if self.part else self.stage
        tips = "; ".join(self.settings)
        return (
            f"the pipeline runs at {self.pipeline_fps:.1f} fps, below the camera's {self.camera_fps:.1f} fps "
            f"({self.frame_ms:.1f} ms of work per frame against {self.budget_ms:.1f} ms); the slowest stage is "
            f"{where} at {self.stage_ms:.1f} ms per frame — to cut it: {tips}"
        )


def camera_rate(declared_fps: float | None, timestamps_ns: Iterable[int] = ()) -> float | None:
    """The camera's frame rate: ``declared_fps`` when positive, else from the frames' timestamps (the 10th
    percentile of the positive intervals; at least 3 are needed), else None.

    >>> round(camera_rate(None, [0, 33_000_000, 66_000_000, 133_000_000, 166_000_000]), 1)
    30.3
    """
    if declared_fps is not None and declared_fps > 0:
        return float(declared_fps)
    ts = list(timestamps_ns)
    steps = sorted(b - a for a, b in itertools.pairwise(ts) if b - a >= 1_000_000)  # ≥ 1 ms: a clock
    if len(steps) < 3:
        return None
    low = steps[len(steps) // 10]
    return 1e9 / low


def _part_settings(kind: str, det: Any) -> list[str]:
    kind = kind.lower()
    if kind in ("darknet", "onnx"):
        size = getattr(det, "input_size", None)
        now = size[0] if isinstance(size, tuple | list) else size
        now_s = f" (now {now})" if now else ""
        return [f"{kind}.input_size{now_s}: smaller, e.g. 256 or 224 (cost ∝ size²)"]
    if kind == "mediapipe":
        out = []
        if getattr(det, "backend", "mediapipe") != "litert":
            out.append("mediapipe.backend: litert with mediapipe.palm_every: 3 (the hand-detection stride)")
        else:
            every = getattr(det, "palm_every", 1)
            out.append(
                f"mediapipe.palm_every (the hand-detection stride, now {every}): larger, e.g. {max(2, 2 * every)}"
            )
        if getattr(det, "model", "lite") != "lite":
            out.append("mediapipe.model: lite")
        if getattr(det, "mode", "auto") == "image":
            out.append("mediapipe.mode: auto (tracking on video) or mediapipe.tiles: 0")
        if getattr(det, "tta", ()):
            out.append("mediapipe.tta: [] (test-time padding/mirroring runs the hand model again)")
        return out
    if kind == "marker":
        return ["a smaller camera resolution (the marker detector's cost ∝ pixels)"]
    return [f"a cheaper {kind} model or a smaller input"]


def stage_settings(stage: str, part: str | None = None, detector: Any = None) -> list[str]:
    """The settings that cut ``stage`` (and ``part`` of a composite detector), most effective first."""
    if stage == "detect":
        parts = list(getattr(detector, "part_names", []) or [])
        dets = list(getattr(detector, "detectors", []) or [])
        out: list[str] = []
        if part is not None and part in parts:
            out += _part_settings(part, dets[parts.index(part)])
        elif detector is not None and not parts:
            name = str(getattr(detector, "name", "") or type(detector).__name__.replace("Detector", "").lower())
            out += _part_settings(name, detector)
        else:
            out.append("darknet.input_size: smaller, e.g. 256 (cost ∝ size²)")
        if len(dets) > 1 and not getattr(detector, "parallel", False):
            out.append("parallel: true (the detector's parts at once; a gain on more than 2 free cores)")
        return out
    return {
        "source": ["a smaller camera resolution, or every=N on a video file (one frame in N)"],
        "depth": ["depth.grid: 3 (fewer cells of Algorithm 1), or depth: false (colour only)"],
        "activity": ["fewer detections (the detector's confidence threshold up)"],
        "recognize": ["fewer particles (--particles), or --recognizer exact on a small library"],
        "sinks": ["fewer or smaller outputs (an annotated video sink is the costly one)"],
    }.get(stage, [f"a cheaper {stage} stage"])


def rate_advice(
    mean_ms: Mapping[str, float],
    camera_fps: float | None,
    *,
    detector: Any = None,
    part_ms: Mapping[str, float] | None = None,
    margin: float = 0.05,
) -> RateAdvice | None:
    """A :class:`RateAdvice` when the pipeline's work per frame (``mean_ms``: stage → mean ms, as in
    :meth:`parc.pipeline.PipelineStats.mean_ms`) exceeds the camera's interval by more than ``margin``;
    None when it keeps up or the camera rate is unknown. ``part_ms``: the mean ms of a composite detector's
    parts (``CompositeDetector.mean_part_ms``), to name the slowest part.

    >>> a = rate_advice({"detect": 90.0, "depth": 2.0, "activity": 1.0, "total": 93.0}, 30.0)
    >>> a.stage, round(a.pipeline_fps, 1), a.settings[0].split(":")[0]
    ('detect', 10.8, 'darknet.input_size')
    >>> rate_advice({"detect": 20.0, "total": 20.0}, 30.0) is None
    True
    """
    if camera_fps is None or not camera_fps > 0:
        return None
    stages = {k: float(v) for k, v in mean_ms.items() if k in WORK_STAGES and v >= 0}
    total = mean_ms.get("total")
    frame_ms = float(total) + stages.get("source", 0.0) if total is not None else sum(stages.values())
    if frame_ms <= 0 or frame_ms <= (1.0 + margin) * 1000.0 / camera_fps:
        return None
    stage = max(sorted(stages), key=lambda k: stages[k])
    stage_ms = stages[stage]
    part: str | None = None
    if stage == "detect" and part_ms:
        part = max(sorted(part_ms), key=lambda k: part_ms[k])
        stage_ms = float(part_ms[part])
    return RateAdvice(
        camera_fps=float(camera_fps),
        pipeline_fps=1000.0 / frame_ms,
        stage=stage,
        part=part,
        stage_ms=stage_ms,
        frame_ms=frame_ms,
        settings=tuple(stage_settings(stage, part, detector)),
    )


def mean_of(sums: Mapping[str, float], count: int) -> dict[str, float]:
    """``sums`` divided by ``count`` (empty when nothing was counted)."""
    return {k: v / count for k, v in sums.items()} if count > 0 else {}


def declared_fps(source: Any) -> float | None:
    """A source's declared frame rate (its ``fps`` attribute, or its simulator config's), if any."""
    for obj in (source, getattr(source, "config", None)):
        fps = getattr(obj, "fps", None)
        if isinstance(fps, int | float) and not isinstance(fps, bool) and fps > 0:
            return float(fps)
    return None
