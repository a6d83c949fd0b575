"""Hand keypoints as the sinks draw them: the 21-landmark hand skeleton and the visible points of each row.

The landmark order is MediaPipe Hands' (0 wrist; 1-4 thumb; 5-8 index; 9-12 middle; 13-16 ring; 17-20
little finger, each from the knuckle to the tip), the order :class:`~parc.perception.types.Detections`
keeps in its ``keypoints`` column. :data:`HAND_CONNECTIONS` are the bones between them (the fingers and
the palm); rows with another number of keypoints are drawn as points only.

>>> len(HAND_CONNECTIONS), HAND_KEYPOINTS
(21, 21)
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import numpy.typing as npt

from parc.perception.types import Detections

__all__ = ["HAND_CONNECTIONS", "HAND_KEYPOINTS", "HAND_KEYPOINT_NAMES", "connections_for", "keypoint_rows"]

HAND_KEYPOINTS = 21
_FINGERS = ("thumb", "index", "middle", "ring", "little")
_JOINTS = (("cmc", "mcp", "ip", "tip"), ("mcp", "pip", "dip", "tip"))
#: names of the 21 landmarks (``wrist``, ``thumb_cmc`` ... ``little_tip``)
HAND_KEYPOINT_NAMES: tuple[str, ...] = ("wrist",) + tuple(
    f"{f}_{j}" for i, f in enumerate(_FINGERS) for j in _JOINTS[min(i, 1)]
)
#: the bones of the hand skeleton: each finger from the wrist (thumb, index, little) or the palm, and the palm
HAND_CONNECTIONS: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 2), (2, 3), (3, 4),  # thumb
    (0, 5), (5, 6), (6, 7), (7, 8),  # index
    (9, 10), (10, 11), (11, 12),  # middle
    (13, 14), (14, 15), (15, 16),  # ring
    (0, 17), (17, 18), (18, 19), (19, 20),  # little finger
    (5, 9), (9, 13), (13, 17),  # palm
)  # fmt: skip


def connections_for(n_keypoints: int) -> tuple[tuple[int, int], ...]:
    """The skeleton of a row of ``n_keypoints`` points: the hand's for 21, none otherwise."""
    return HAND_CONNECTIONS if n_keypoints == HAND_KEYPOINTS else ()


def keypoint_rows(det: Detections) -> Iterator[tuple[int, npt.NDArray[np.float32], npt.NDArray[np.bool_]]]:
    """``(row, points K×2, visible K)`` for each detection that has keypoints (none without the column)."""
    kp = det.keypoints
    if kp is None or kp.shape[1] == 0:
        return
    for i in np.flatnonzero(det.has_keypoints).tolist():
        pts = kp[i]
        yield int(i), pts[:, :2], pts[:, 2] > 0
