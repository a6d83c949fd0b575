"""The :class:`Detector` protocol, the name → factory registry and shared post-processing (NMS)."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError, PerceptionError
from parc.frames import Frame
from parc.perception.boxes import iou
from parc.perception.types import Detections

__all__ = [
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
_REGISTRY: dict[str, DetectorFactory] = {}
_BUILTINS = {
    "marker": "parc.perception.detectors.marker",
    "darknet": "parc.perception.detectors.darknet",
    "onnx": "parc.perception.detectors.onnx",
    "mediapipe": "parc.perception.detectors.mediapipe",
}


def register_detector(name: str) -> Callable[[DetectorFactory], DetectorFactory]:
    """Decorator: make a detector factory (a class or function taking settings) available by ``name``."""

    def deco(factory: DetectorFactory) -> DetectorFactory:
        _REGISTRY[name] = factory
        return factory

    return deco


def available_detectors() -> list[str]:
    return sorted(set(_REGISTRY) | set(_BUILTINS))


def _factory(name: str) -> DetectorFactory:
    if name not in _REGISTRY and name in _BUILTINS:
        import importlib

        importlib.import_module(_BUILTINS[name])
    if name not in _REGISTRY:
        msg = f"detector: unknown name {name!r}; expected one of {available_detectors()}"
        raise ConfigError(msg)
    return _REGISTRY[name]


def create_detector(name: str, **settings: Any) -> Detector:
    """Create a detector by registered name (``marker``, ``darknet``, ``onnx``, ``mediapipe``, …) with its
    settings, or a composite ``"darknet+mediapipe"`` (see :mod:`parc.perception.detectors.composite`).

    Unknown names or settings raise :class:`~parc.errors.ConfigError` listing what is accepted;
    unusable model files raise :class:`~parc.errors.PerceptionError`.

    >>> det = create_detector("marker", colors={"ball": (255, 0, 0), "hand": (80, 120, 200)})
    >>> det.class_names
    ('ball', 'hand')
    """
    if "+" in name:
        from parc.perception.detectors.composite import create_composite

        return create_composite(name, create_detector, **settings)
    factory = _factory(name)
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # pragma: no cover - builtins without signature
        sig = None
    if sig is not None and not any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        allowed = [p.name for p in sig.parameters.values() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
        unknown = sorted(set(settings) - set(allowed))
        if unknown:
            msg = f"detector {name!r}: unknown settings {unknown}; expected some of {allowed}"
            raise ConfigError(msg)
        try:
            sig.bind(**settings)
        except TypeError as err:
            msg = f"detector {name!r}: {err} (settings given: {sorted(settings)})"
            raise ConfigError(msg) from err
    return factory(**settings)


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
