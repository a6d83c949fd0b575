"""Perception: frames, detectors, depth features (Alg. 1), affordances (Eq. 1), activities (segmentation, Eq. 2).

See docs/perception.md. Names are loaded lazily (``parc.events`` imports ``parc.perception.types``, and
nothing heavy is imported here: OpenCV / ONNX Runtime load with their detector).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from parc.perception.types import CameraIntrinsics, Detections, Frame, Observation

if TYPE_CHECKING:
    from parc.perception.activity import (
        ActivityRecognizer,
        ActivitySegmenter,
        ActivityUpdate,
        Fusion,
        SegmenterConfig,
    )
    from parc.perception.affordance import AffordanceModel
    from parc.perception.depth import DepthFeatures, DepthResult, depth_features
    from parc.perception.detectors import Detector, available_detectors, create_detector
    from parc.perception.mapping import ActionMapping, MappingReport

_LAZY = {
    "ActivityRecognizer": "activity",
    "ActivitySegmenter": "activity",
    "ActivityUpdate": "activity",
    "Fusion": "activity",
    "SegmenterConfig": "activity",
    "AffordanceModel": "affordance",
    "DepthFeatures": "depth",
    "DepthResult": "depth",
    "depth_features": "depth",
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
    "AffordanceModel",
    "CameraIntrinsics",
    "DepthFeatures",
    "DepthResult",
    "Detections",
    "Detector",
    "Frame",
    "Fusion",
    "MappingReport",
    "Observation",
    "SegmenterConfig",
    "available_detectors",
    "create_detector",
    "depth_features",
]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        msg = f"module 'parc.perception' has no attribute {name!r}"
        raise AttributeError(msg)
    value = getattr(importlib.import_module(f"parc.perception.{mod}"), name)
    globals()[name] = value
    return value
