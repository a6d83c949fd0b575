"""The :class:`Detector` protocol, the detector registry (:data:`DETECTORS`, a :class:`~parc.registry.Registry`)
and shared post-processing (NMS)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from parc.errors import PerceptionError
from parc.frames import Frame
from parc.perception.boxes import iou
from parc.perception.types import Detections
from parc.registry import Registry

__all__ = [
    "DETECTORS",
    "Detector",
    "available_detectors",
    "create_detector",
    "nms",
    "read_class_names",
    "register_detector",
]


@runtime_checkable
class Detector(Protocol):
    """Finds objects and hands in a frame. Created once (models loaded at construction), then called per frame.

    ``class_names`` is the detector's whole class list; ``Detections.class_id`` indexes it.
    """

    @property
    def class_names(self) -> tuple[str, ...]: ...

    def detect(self, frame: Frame) -> Detections: ...


DetectorFactory = Callable[..., Detector]
#: the detector kinds, each a class (or factory) called as ``factory(**settings)``; the built-ins are imported on
#: first use (their heavy libraries with them), a plug-in adds itself with :func:`register_detector`
DETECTORS: Registry[Detector] = Registry("detector")
DETECTORS.register("marker", "parc.perception.detectors.marker:MarkerDetector")
DETECTORS.register("darknet", "parc.perception.detectors.darknet:DarknetDetector")
DETECTORS.register("onnx", "parc.perception.detectors.onnx:OnnxDetector")
DETECTORS.register("mediapipe", "parc.perception.detectors.mediapipe:MediaPipeHandDetector")


def register_detector(name: str) -> Callable[[DetectorFactory], DetectorFactory]:
    """Decorator: make a detector factory (a class or function taking settings) available by ``name``
    (``DETECTORS.register(name, factory)``)."""

    def deco(factory: DetectorFactory) -> DetectorFactory:
        DETECTORS.register(name, factory)
        return factory

    return deco


def available_detectors() -> list[str]:
    """The registered detector kinds, sorted."""
    return sorted(DETECTORS)


def create_detector(name: str, **settings: Any) -> Detector:
    """Create a detector by registered kind (``marker``, ``darknet``, ``onnx``, ``mediapipe``, …) with its
    settings, or a composite ``"darknet+mediapipe"`` (see :mod:`parc.perception.detectors.composite`).

    Unknown kinds or settings raise :class:`~parc.errors.ConfigError` listing what is accepted (checked once,
    against the factory's signature, by :data:`DETECTORS`); unusable model files raise
    :class:`~parc.errors.PerceptionError`.

    >>> det = create_detector("marker", colors={"ball": (255, 0, 0), "hand": (80, 120, 200)})
    >>> det.class_names
    ('ball', 'hand')
    >>> create_detector("marker", colour="red")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    parc.errors.ConfigError: detector 'marker': bad option 'colour' (expected classes, colors, ...)
    """
    if "+" in name:
        from parc.perception.detectors.composite import create_composite

        return create_composite(name, create_detector, **settings)
    return DETECTORS.create(name, **settings)


def read_class_names(names: str | Path | Sequence[str], *, where: str = "names") -> tuple[str, ...]:
    """A class list given inline or as a file with one name per line (blank lines skipped)."""
    if not isinstance(names, str | Path):
        out = tuple(str(n) for n in names)
    else:
        where = str(names)
        path = Path(names)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            msg = f"{where}: cannot read the class-name file {path}: {getattr(err, 'strerror', None) or err}"
            raise PerceptionError(msg) from err
        out = tuple(line.strip() for line in text.splitlines() if line.strip())
    if not out:
        msg = f"{where}: expected at least one class name, found none"
        raise PerceptionError(msg)
    return out


def check_file(path: str | Path, what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        msg = f"{p}: {what} not found (expected an existing file)"
        raise PerceptionError(msg)
    if p.stat().st_size == 0:
        msg = f"{p}: {what} is empty"
        raise PerceptionError(msg)
    return p


def nms(
    xyxy: npt.NDArray[Any],
    scores: npt.NDArray[Any],
    iou_threshold: float,
    class_id: npt.NDArray[Any] | None = None,
    *,
    max_detections: int = 300,
) -> npt.NDArray[np.int64]:
    """Greedy non-maximum suppression; indices kept, best score first. Class-aware when ``class_id`` is given
    (boxes of different classes never suppress each other)."""
    n = int(xyxy.shape[0])
    if n == 0:
        return np.zeros(0, np.int64)
    boxes = xyxy.astype(np.float64, copy=True)
    if class_id is not None:  # offset boxes per class so they never overlap across classes
        span = float(boxes.max()) + 1.0
        boxes += (class_id.astype(np.float64) * span)[:, None]
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    while order.size and len(keep) < max_detections:
        i = int(order[0])
        keep.append(i)
        rest = order[1:]
        overlap = iou(boxes[[i]], boxes[rest])[0]
        order = rest[overlap <= iou_threshold]
    return np.asarray(keep, np.int64)
