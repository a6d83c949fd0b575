"""The static transforms PARC records with a camera: ``camera_link`` → colour optical frame → depth optical frame.

ROS optical frames look along +z with +x right and +y down; ``camera_link`` follows REP 103 (+x forward, +z up),
so the colour optical frame is ``camera_link`` turned by roll −90°, yaw −90° (quaternion x, y, z, w =
−½, ½, −½, ½). PARC's depth is aligned to colour, so the depth optical frame coincides with the colour one
(identity), as the RealSense driver's ``aligned_depth_to_color`` stream does.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["OPTICAL_ROTATION", "StaticTransform", "camera_transforms"]

#: camera_link → optical frame (x, y, z, w)
OPTICAL_ROTATION = (-0.5, 0.5, -0.5, 0.5)


class StaticTransform(NamedTuple):
    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # x, y, z, w


def camera_transforms(
    color_frame: str, depth_frame: str | None, *, base_frame: str = "camera_link"
) -> list[StaticTransform]:
    """``base_frame`` → ``color_frame`` (optical rotation), and ``color_frame`` → ``depth_frame`` (identity).

    >>> [(t.parent, t.child) for t in camera_transforms("cam_color_optical", "cam_depth_optical")]
    [('camera_link', 'cam_color_optical'), ('cam_color_optical', 'cam_depth_optical')]
    """
    out = [StaticTransform(base_frame, color_frame, (0.0, 0.0, 0.0), OPTICAL_ROTATION)]
    if depth_frame is not None and depth_frame != color_frame:
        out.append(StaticTransform(color_frame, depth_frame, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
    return out
