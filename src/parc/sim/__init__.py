"""Simulated RGB-D tabletop scenes with ground truth: a :class:`SimSource` renders executions of a plan library.

A person's gloved hand (marker colour) reaches for the library's objects (distinctly coloured solid shapes
standing on a table), lifts and holds them and puts them back, in the order of a sampled plan — with the
scenario's noise as missed, wrong or extra grasps — seen by a RealSense-like camera (depth noise and holes,
optional egomotion with motion blur, lighting changes, distractors). See ``docs/simulator.md``.

>>> src = SimSource("teadomain", 1, seed=0)
>>> frame = next(iter(src))
>>> frame.color.shape, frame.depth.dtype, sorted(frame.ground_truth)[:3]
((480, 640, 3), dtype('uint16'), ['action', 'boxes', 'camera_offset'])
"""

from __future__ import annotations

from typing import Any

from parc.sim.capability import SimulatedSource, marker_settings
from parc.sim.recording import SimRecordingSource, is_sim_recording
from parc.sim.scene import DEFAULT_SUBJECTS, HAND_CLASS, Camera, SceneObject, Subject, objects_for_library
from parc.sim.script import Episode
from parc.sim.source import SimConfig, SimSequence, SimSource, marker_classes_for

__all__ = [
    "DEFAULT_SUBJECTS",
    "HAND_CLASS",
    "Camera",
    "Episode",
    "SceneObject",
    "SimConfig",
    "SimRecordingSource",
    "SimSequence",
    "SimSource",
    "SimulatedSource",
    "Subject",
    "marker_classes_for",
    "marker_settings",
    "objects_for_library",
    "open_sim",
    "sim_source_class",
]


def sim_source_class(target: str) -> type[SimSource] | type[SimRecordingSource]:
    """The source ``sim://TARGET`` names: :class:`SimRecordingSource` for a folder written by ``parc sim``,
    else a live :class:`SimSource` of the library ``TARGET``."""
    return SimRecordingSource if is_sim_recording(target) else SimSource


def open_sim(target: str, **options: Any) -> SimSource | SimRecordingSource:
    """``sim://LIB?n=3`` → a live :class:`SimSource`; ``sim://DIR`` (a folder written by ``parc sim``) → a
    :class:`SimRecordingSource` replaying every execution with its true goal."""
    return sim_source_class(target)(target, **options)
