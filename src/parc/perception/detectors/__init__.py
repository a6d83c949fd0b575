"""Detectors: the :class:`Detector` protocol and a registry of plug-ins chosen by name.

``marker`` (HSV colour markers, no weights), ``darknet`` (OpenCV DNN, YOLOv3 family from cfg + weights +
names, or a model asset), ``onnx`` (ONNX Runtime, YOLOv5/v8/v11-style exports with a class list) and
``mediapipe`` (MediaPipe Hands: ``hand`` boxes with 21 landmarks). ``"A+B"`` names a composite (e.g.
``darknet+mediapipe``, :mod:`parc.perception.detectors.composite`). Heavy libraries are imported only when
the plug-in is created.
"""

from parc.perception.detectors.base import (
    DETECTORS,
    Detector,
    available_detectors,
    create_detector,
    nms,
    read_class_names,
    register_detector,
)

__all__ = [
    "DETECTORS",
    "Detector",
    "available_detectors",
    "create_detector",
    "nms",
    "read_class_names",
    "register_detector",
]
