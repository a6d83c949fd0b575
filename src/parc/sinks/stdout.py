"""``parc run --json`` as a sink: :class:`ObservationPrinter` prints one JSON object per observed activity
(``frame``, ``symbol``, ``confidence`` and the goal belief after it) on standard output, flushed at once so a
reading program sees each activity as it happens.

>>> import io, numpy as np
>>> from parc.events import FrameResult
>>> from parc.frames import Frame
>>> from parc.perception.types import Detections, Observation
>>> out = io.StringIO()
>>> p = ObservationPrinter(out)
>>> f = Frame(np.zeros((2, 2, 3), np.uint8), index=7)
>>> p.write(FrameResult(f, Detections.empty(), activity=Observation("Hold(mug)", 0, 10**9, 0.9)))
>>> p.write(FrameResult(f, Detections.empty()))  # no activity on this frame: nothing printed
>>> out.getvalue()
'{"frame": 7, "symbol": "Hold(mug)", "confidence": 0.9}\\n'
"""

from __future__ import annotations

import json
import sys
from typing import Any, TextIO

from parc.events import FrameResult

__all__ = ["ObservationPrinter"]


class ObservationPrinter:
    """A sink printing one JSON line per observed activity to ``stream`` (default: standard output)."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream

    def write(self, result: FrameResult) -> None:
        if result.activity is None:
            return
        rec: dict[str, Any] = {
            "frame": result.frame.index,
            "symbol": result.activity.symbol,
            "confidence": result.activity.confidence,
        }
        if result.belief is not None:
            rec["belief"] = result.belief.to_dict()
        print(json.dumps(rec), file=self.stream or sys.stdout, flush=True)

    def close(self) -> None:
        (self.stream or sys.stdout).flush()
