"""Depth reprojected into the colour camera, for recordings whose depth is not aligned to colour."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from parc.frames import CameraIntrinsics

__all__ = ["align_depth_to_color"]


def align_depth_to_color(
    depth: npt.NDArray[Any],
    depth_intr: CameraIntrinsics,
    color_intr: CameraIntrinsics,
    *,
    depth_scale: float = 0.001,
    rotation: npt.NDArray[np.float64] | None = None,
    translation: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[Any]:
    """Reproject a depth image into the colour camera (nearest surface wins); same dtype as ``depth``.

    ``rotation`` (3×3) and ``translation`` (3, metres) map depth-camera points to colour-camera points.
    """
    v, u = np.nonzero(depth > 0)
    d = depth[v, u]
    z = d.astype(np.float64) * (depth_scale if depth.dtype == np.uint16 else 1.0)
    x = (u - depth_intr.cx) / depth_intr.fx * z
    y = (v - depth_intr.cy) / depth_intr.fy * z
    pts = np.stack([x, y, z], 1)
    if rotation is not None:
        pts = pts @ np.asarray(rotation, np.float64).T
    if translation is not None:
        pts = pts + np.asarray(translation, np.float64)
    zc = pts[:, 2]
    ok = zc > 0
    uc = np.round(pts[ok, 0] / zc[ok] * color_intr.fx + color_intr.cx).astype(np.int64)
    vc = np.round(pts[ok, 1] / zc[ok] * color_intr.fy + color_intr.cy).astype(np.int64)
    dv = d[ok]
    inside = (uc >= 0) & (uc < color_intr.width) & (vc >= 0) & (vc < color_intr.height)
    uc, vc, dv = uc[inside], vc[inside], dv[inside]
    out = np.zeros((color_intr.height, color_intr.width), dtype=depth.dtype)
    order = np.argsort(-dv.astype(np.float64), kind="stable")  # far first, so near points overwrite
    out[vc[order], uc[order]] = dv[order]
    return out
