"""Frames published as ROS 2 camera topics over DDS: ``sensor_msgs/Image`` colour and depth + ``CameraInfo``.

:class:`Ros2ImagePublisher` feeds other nodes (or PARC's own ``ros2://`` source, in tests and benchmarks)
the way a camera driver does: reliable, volatile, keep last 5.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any

from parc.errors import SinkError, require
from parc.frames import Frame
from parc.ros.camera_info import camera_info_fields
from parc.ros.dds import participant, qos
from parc.ros.idl import header, idl_types
from parc.ros.images import image_fields
from parc.ros.names import DEFAULT_TOPICS, dds_topic

__all__ = ["Ros2ImagePublisher", "frame_to_image_msgs"]


def frame_to_image_msgs(frame: Frame, frame_id: str = "camera_color_optical_frame") -> tuple[Any, Any | None]:
    """(colour Image ``bgr8``, depth Image ``16UC1``/``32FC1`` or None) IDL messages for a frame."""
    ty = idl_types()
    hdr = header(frame.timestamp_ns, frame_id)

    def image(a: Any) -> Any:
        f = image_fields(a)
        return ty.Image(header=hdr, **{**f, "data": f["data"].tobytes()})

    return image(frame.color), (image(frame.depth) if frame.depth is not None else None)


class Ros2ImagePublisher:
    """Publish frames as ROS 2 ``sensor_msgs/Image`` (+ ``CameraInfo``) over DDS."""

    def __init__(
        self,
        domain: int | None = None,
        *,
        color_topic: str = DEFAULT_TOPICS["color"],
        depth_topic: str = DEFAULT_TOPICS["depth"],
        camera_info_topic: str = DEFAULT_TOPICS["camera_info"],
        config: str | None = None,
        loopback: bool = False,
    ) -> None:
        topic_mod: Any = require("cyclonedds.topic", "ros")
        pub: Any = require("cyclonedds.pub", "ros")
        ty = idl_types()
        self.participant = participant(domain, config, loopback, error=SinkError)
        q = qos(reliable=True, transient=False, depth=5)

        def writer(name: str, kind: Any) -> Any:
            return pub.DataWriter(self.participant, topic_mod.Topic(self.participant, dds_topic(name), kind), q)

        self._color = writer(color_topic, ty.Image)
        self._depth = writer(depth_topic, ty.Image)
        self._info = writer(camera_info_topic, ty.CameraInfo)

    def wait_for_subscribers(self, timeout_s: float = 5.0) -> bool:
        """Block until a subscriber matches the colour topic (True) or the timeout passes (False)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self._color.get_matched_subscriptions():
                return True
            time.sleep(0.02)
        return False

    def publish(self, frame: Frame) -> None:
        ty = idl_types()
        color, depth = frame_to_image_msgs(frame)
        if frame.intrinsics is not None:
            f = camera_info_fields(frame.intrinsics)
            roi = ty.RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
            mats = {key: f[key].tolist() for key in ("d", "k", "r", "p")}
            self._info.write(ty.CameraInfo(header=color.header, roi=roi, **{**f, **mats}))
        if depth is not None:
            self._depth.write(depth)
        self._color.write(color)

    def close(self) -> None:
        for w in (self._color, self._depth, self._info):
            with contextlib.suppress(Exception):
                w.wait_for_acks(500_000_000)
