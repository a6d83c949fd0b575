"""Live frames from ROS 2 camera topics over DDS (``cyclonedds``, no rclpy): the ``ros2://[DOMAIN]`` source.

:class:`Ros2ImageSource` subscribes to ``sensor_msgs/msg/Image`` colour and depth topics (best effort, which
matches both reliable and best-effort camera drivers) and ``CameraInfo``, and pairs colour and depth by header
stamp (:class:`parc.sources.sync.NearestStampSync`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from typing import Any

from parc.errors import SourceError, require
from parc.frames import CameraIntrinsics, Frame
from parc.ros.camera_info import intrinsics_from_info
from parc.ros.dds import participant, qos
from parc.ros.idl import idl_types
from parc.ros.images import image_msg_to_array, stamp_ns
from parc.ros.names import DEFAULT_TOPICS, dds_topic
from parc.sources.base import SourceBase
from parc.sources.sync import NearestStampSync

__all__ = ["Ros2ImageSource"]


class Ros2ImageSource(SourceBase):
    """Live frames from ROS 2 colour/depth ``sensor_msgs/Image`` topics over DDS (no rclpy).

    Colour frames are paired with the depth image of nearest header stamp within ``sync_tolerance_ms``.
    ``first_timeout_s`` bounds the wait for the first frame (SourceError naming the topics and domain);
    ``idle_timeout_s`` ends the stream after a silence (None: run until closed); ``max_frames`` stops early.
    """

    def __init__(
        self,
        domain: int | None = None,
        *,
        color_topic: str = DEFAULT_TOPICS["color"],
        depth_topic: str | None = DEFAULT_TOPICS["depth"],
        camera_info_topic: str | None = DEFAULT_TOPICS["camera_info"],
        depth_scale: float = 0.001,
        sync_tolerance_ms: float = 20.0,
        first_timeout_s: float = 10.0,
        idle_timeout_s: float | None = None,
        max_frames: int | None = None,
        config: str | None = None,
        loopback: bool = False,
    ) -> None:
        self.domain = domain
        self.name = f"ros2://{'' if domain is None else domain}{color_topic}"
        self.color_topic, self.depth_topic, self.camera_info_topic = color_topic, depth_topic, camera_info_topic
        self.depth_scale = float(depth_scale)
        self.tolerance_ns = int(sync_tolerance_ms * 1e6)
        self.first_timeout_s = first_timeout_s
        self.idle_timeout_s = idle_timeout_s
        self.max_frames = max_frames
        self._config, self._loopback = config, loopback
        self._readers: dict[str, Any] = {}
        self._skipped: list[str] = []
        self.intrinsics: CameraIntrinsics | None = None

    @property
    def length(self) -> int | None:
        return None

    def open(self) -> None:
        topic_mod: Any = require("cyclonedds.topic", "ros")
        sub: Any = require("cyclonedds.sub", "ros")
        ty = idl_types()
        self.participant = participant(self.domain, self._config, self._loopback, error=SourceError)
        q = qos(reliable=False, transient=False, depth=10)

        def reader(name: str, kind: Any) -> Any:
            return sub.DataReader(self.participant, topic_mod.Topic(self.participant, dds_topic(name), kind), q)

        self._readers = {"color": reader(self.color_topic, ty.Image)}
        if self.depth_topic:
            self._readers["depth"] = reader(self.depth_topic, ty.Image)
        if self.camera_info_topic:
            self._readers["info"] = reader(self.camera_info_topic, ty.CameraInfo)

    def close(self) -> None:
        self._readers.clear()

    def _take(self, key: str) -> list[Any]:
        r = self._readers.get(key)
        if r is None:
            return []
        try:
            return [s for s in r.take(N=64) if hasattr(s, "header")]
        except Exception as err:
            self._skipped.append(f"{key} sample could not be read: {err}")
            return []

    def _frame(self, t: int, cm: Any, dm: Any | None, index: int) -> Frame | None:
        depth = None
        if self.depth_topic:
            if dm is None:
                self._skipped.append(f"colour t={t}: no depth within {self.tolerance_ns / 1e6:g} ms (skipped)")
                return None
            try:
                _, depth = image_msg_to_array(dm, where=f"{self.depth_topic} t={t}")
            except SourceError as err:
                self._skipped.append(str(err))
                return None
        try:
            kind, color = image_msg_to_array(cm, where=f"{self.color_topic} t={t}")
            if kind != "color":
                text = f"{self.color_topic}: carries depth ({cm.encoding}), not colour"
                raise SourceError(text)
            return Frame(
                color,
                depth,
                timestamp_ns=t,
                index=index,
                depth_scale=self.depth_scale,
                intrinsics=self.intrinsics,
                meta={"topic": self.color_topic},
            )
        except (SourceError, ValueError) as err:
            self._skipped.append(str(err))
            return None

    def __iter__(self) -> Iterator[Frame]:
        if not self._readers:
            msg = f"{self.name}: the source is not open (use it in a with-block)"
            raise SourceError(msg)
        sync: NearestStampSync[Any, Any] = NearestStampSync(
            self.tolerance_ns, depth=bool(self.depth_topic), max_pending=30, hold_for_next_color=False
        )
        index = 0
        last_rx = time.monotonic()
        started = last_rx
        while self.max_frames is None or index < self.max_frames:
            got = False
            for m in self._take("info"):
                self.intrinsics = intrinsics_from_info(m) or self.intrinsics
            for m in self._take("depth"):
                sync.add_depth(stamp_ns(m), m)
                got = True
            for m in self._take("color"):
                sync.add_color(stamp_ns(m), m)
                got = True
            now = time.monotonic()
            if got:
                last_rx = now
            for t, cm, dm in sync.ready(flush=now - last_rx > 0.2):
                frame = self._frame(t, cm, dm, index)
                if frame is None:
                    continue
                index += 1
                yield frame
                if self.max_frames is not None and index >= self.max_frames:
                    return
            if index == 0 and now - started > self.first_timeout_s:
                dom = self.domain if self.domain is not None else os.environ.get("ROS_DOMAIN_ID", "0")
                msg = (
                    f"{self.name}: no image on {self.color_topic}"
                    f"{' + ' + self.depth_topic if self.depth_topic else ''} within {self.first_timeout_s:g} s "
                    f"(is the camera node running on ROS domain {dom}, with the same DDS settings?)"
                )
                raise SourceError(msg)
            if self.idle_timeout_s is not None and index > 0 and now - last_rx > self.idle_timeout_s:
                return
            if not got:
                time.sleep(0.005)
