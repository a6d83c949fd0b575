"""``sensor_msgs/CameraInfo`` ⇄ :class:`~parc.frames.CameraIntrinsics` (pinhole, no distortion)."""

from __future__ import annotations

from typing import Any

import numpy as np

from parc.frames import CameraIntrinsics

__all__ = ["camera_info_fields", "intrinsics_from_info"]


def intrinsics_from_info(msg: Any) -> CameraIntrinsics | None:
    """The pinhole intrinsics of a ``CameraInfo``-like message (ROS 1 ``K`` or ROS 2 ``k``); None if unset."""
    k = getattr(msg, "k", None)
    if k is None:
        k = getattr(msg, "K", None)
    if k is None:
        return None
    k = np.asarray(k, dtype=np.float64).reshape(-1)
    if k.size < 9 or not k[0] > 0:
        return None
    return CameraIntrinsics(int(msg.width), int(msg.height), float(k[0]), float(k[4]), float(k[2]), float(k[5]))


def camera_info_fields(k: CameraIntrinsics, *, ros1: bool = False) -> dict[str, Any]:
    """The fields of a ``CameraInfo`` (less ``header`` and ``roi``) for pinhole intrinsics, ``plumb_bob``, no distortion.

    ROS 1 spells the matrices ``D K R P``, ROS 2 ``d k r p``; ``ros1`` picks the spelling. The matrices are
    ``float64`` arrays.

    >>> f = camera_info_fields(CameraIntrinsics(640, 480, 600.0, 600.0, 320.0, 240.0))
    >>> f["k"].tolist(), float(f["p"][3]), f["distortion_model"]
    ([600.0, 0.0, 320.0, 0.0, 600.0, 240.0, 0.0, 0.0, 1.0], 0.0, 'plumb_bob')
    """
    kmat = np.array([k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1], np.float64)
    pmat = np.array([k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0], np.float64)
    mats = {"d": np.zeros(5), "k": kmat, "r": np.eye(3).reshape(-1), "p": pmat}
    return {
        "height": k.height,
        "width": k.width,
        "distortion_model": "plumb_bob",
        **{(key.upper() if ros1 else key): v for key, v in mats.items()},
        "binning_x": 0,
        "binning_y": 0,
    }
