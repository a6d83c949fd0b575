"""Perception: frames, detectors, depth features (Alg. 1), affordances (Eq. 1), activities (segmentation, Eq. 2).

See docs/perception.md. Names are loaded lazily (``parc.events`` imports ``parc.perception.types``, and
nothing heavy is imported here: OpenCV / ONNX Runtime load with their detector). Perception imports nothing
above itself (no recognition, no pipeline): what Eq. 2 needs from goal recognition is the
:class:`PredictedActions` protocol.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from parc.frames import CameraIntrinsics, Frame
from parc.perception.types import Affordance, Detections, Observation, PredictedActions

if TYPE_CHECKING:
    from parc.perception.activity import ActivityRecognizer, ActivityUpdate
    from parc.perception.affordance import AffordanceModel
    from parc.perception.depth import DepthFeatures, DepthMeasurement, DepthResult, depth_features, measure_depth
    from parc.perception.detectors import Detector, available_detectors, create_detector
    from parc.perception.fusion import Fusion
    from parc.perception.mapping import ActionMapping, MappingReport
    from parc.perception.segmentation import ActivitySegmenter, SegmenterConfig

_LAZY = {
    "ActivityRecognizer": "activity",
    "ActivitySegmenter": "segmentation",
    "ActivityUpdate": "activity",
    "Fusion": "fusion",
    "SegmenterConfig": "segmentation",
    "AffordanceModel": "affordance",
    "DepthFeatures": "depth",
    "DepthMeasurement": "depth",
    "DepthResult": "depth",
    "depth_features": "depth",
    "measure_depth": "depth",
    "Detector": "detectors",
    "available_detectors": "detectors",
    "create_detector": "detectors",
    "ActionMapping": "mapping",
    "MappingReport": "mapping",
}

__all__ = [
    "ActionMapping",
    "ActivityRecognizer",
    "ActivitySegmenter",
    "ActivityUpdate",
    "Affordance",
    "AffordanceModel",
    "CameraIntrinsics",
    "DepthFeatures",
    "DepthMeasurement",
    "DepthResult",
    "Detections",
    "Detector",
    "Frame",
    "Fusion",
    "MappingReport",
    "Observation",
    "PredictedActions",
    "SegmenterConfig",
    "available_detectors",
    "create_detector",
    "depth_features",
    "measure_depth",
]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        msg = f"module 'parc.perception' has no attribute {name!r}"
        raise AttributeError(msg)
    value = getattr(importlib.import_module(f"parc.perception.{mod}"), name)
    globals()[name] = value
    return value
