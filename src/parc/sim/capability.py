"""The simulator as a declared capability: :class:`SimulatedSource`, the protocol of a source that knows what it
shows (its plan library, the marker detector's settings for its colours, and the ground truth each frame
carries, :attr:`parc.frames.Frame.ground_truth`), and :func:`marker_settings`, the one place that decides the
marker detector's settings.

The live simulator (:class:`parc.sim.SimSource`) and the folders ``parc sim`` writes
(:class:`parc.sim.SimRecordingSource`) satisfy the protocol; a camera, a video or a bag does not.

>>> from parc.sim import SimSource
>>> src = SimSource("teadomain", n=1, seed=0, width=64, height=48)
>>> isinstance(src, SimulatedSource), isinstance(object(), SimulatedSource)
(True, False)
>>> sorted(marker_settings({}, src.library, src))
['classes']
>>> marker_settings({"min_area": 9}, src.library, src)  # the user's settings win
{'min_area': 9}
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from parc.frames import Frame
from parc.plan.library import PlanLibrary

__all__ = ["SimulatedSource", "marker_settings", "recorded_marker_settings"]


@runtime_checkable
class SimulatedSource(Protocol):
    """A source that knows what it shows (see the module docstring); its frames carry ``ground_truth``."""

    @property
    def library(self) -> PlanLibrary | None:
        """The plan library the executions follow (None when a recording does not name a known one)."""
        ...

    def detector_settings(self) -> dict[str, Any]:
        """Settings of the ``marker`` detector for the rendered colours (``{"classes": [...]}``)."""
        ...

    def __iter__(self) -> Iterator[Frame]:
        """The frames, each with its :attr:`~parc.frames.Frame.ground_truth`."""
        ...


def marker_settings(settings: Mapping[str, Any], library: PlanLibrary, source: object = None) -> dict[str, Any]:
    """The ``marker`` detector's settings, decided once.

    The user's ``settings`` as given; none and a :class:`SimulatedSource` → its colours; the setting
    ``palette: sim`` → the simulator's colours for ``library``'s objects (for recordings written by
    ``parc sim``, whatever reads them), the other settings kept.
    """
    given = dict(settings)
    if not given and isinstance(source, SimulatedSource):
        return source.detector_settings()
    if given.get("palette") == "sim":
        from parc.sim.source import marker_classes_for

        rest = {k: v for k, v in given.items() if k != "palette"}
        return {"classes": marker_classes_for(library), **rest}
    return given


def recorded_marker_settings(uri: str, source: object = None) -> tuple[dict[str, Any], Path] | None:
    """The marker colours a recording of ``parc sim`` names (a folder it wrote, or a bag with its sidecar) and
    the file they came from; None for a live simulated ``source`` (it knows its colours) and any other input."""
    if isinstance(source, SimulatedSource):
        return None
    from parc.sim.recording import recorded_detector_settings

    return recorded_detector_settings(uri)
