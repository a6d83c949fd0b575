"""ROS 2 without rclpy: PARC's beliefs out and camera images in, over DDS with ``cyclonedds`` (extra ``ros``).

ROS 2 maps a topic ``/a/b`` to the DDS topic ``rt/a/b`` and a message ``pkg/msg/T`` to the DDS type
``pkg::msg::dds_::T_``, serialised as CDR (XCDR1, little-endian). Speaking that convention directly makes
PARC's messages visible to ``ros2 topic echo`` and any ROS 2 node on the same domain (``ROS_DOMAIN_ID``),
with no ROS installation on PARC's side.

Published by :class:`Ros2Sink` (reliable, transient-local, depth 10, so late subscribers get the last ones):

====================== ============================ =====================================================
topic                  type                         when
====================== ============================ =====================================================
``/parc/goal_belief``  ``parc_msgs/msg/GoalBelief`` after every observation (and any other new belief)
``/parc/next_action``  ``parc_msgs/msg/NextAction`` with every belief: the predicted next action
``/parc/activity``     ``parc_msgs/msg/Activity``   every activity sent to goal recognition
====================== ============================ =====================================================

The ``.msg`` definitions ship as a buildable ROS 2 package
(:func:`export_msgs_package`). :class:`Ros2ImageSource` subscribes to ``sensor_msgs/msg/Image`` colour and
depth topics (best effort, which matches both reliable and best-effort camera drivers) and
``CameraInfo``, pairing colour and depth by header stamp. :class:`Ros2ImagePublisher` publishes frames the
same way (for tests, or to feed other nodes).

DDS configuration: ``CYCLONEDDS_URI`` as usual, or ``config=`` (XML text or a file URI) per sink/source;
``loopback=True`` confines traffic to 127.0.0.1 (:func:`loopback_config`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import struct as _struct
import threading
import time
from collections import deque
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from types import SimpleNamespace, TracebackType
from typing import Any

import numpy as np

from parc.errors import SinkError, SourceError, require
from parc.events import FrameResult
from parc.perception.types import CameraIntrinsics, Frame
from parc.recognition.belief import GoalBelief

__all__ = [
    "MSG_DIR",
    "PKG_DIR",
    "Ros2ImagePublisher",
    "Ros2ImageSource",
    "Ros2Sink",
    "dds_topic",
    "dds_type_name",
    "export_msgs_package",
    "idl_types",
    "loopback_config",
]

MSG_DIR = Path(__file__).with_name("ros2_pkg") / "parc_msgs" / "msg"
PKG_DIR = Path(__file__).with_name("ros2_pkg") / "parc_msgs"


def dds_topic(ros_topic: str) -> str:
    """ROS 2 topic name → DDS topic name: ``/parc/goal_belief`` → ``rt/parc/goal_belief``."""
    name = "/".join(p for p in ros_topic.split("/") if p)
    if not name:
        msg = f"ROS 2 topic name: expected a non-empty name, found {ros_topic!r}"
        raise SinkError(msg)
    return "rt/" + name


def dds_type_name(ros_type: str) -> str:
    """ROS 2 type → DDS type name: ``sensor_msgs/msg/Image`` → ``sensor_msgs::msg::dds_::Image_``."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def loopback_config(*, max_participants: int = 64) -> str:
    """A CycloneDDS XML configuration that keeps all traffic on the loopback interface (no multicast)."""
    return (
        '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any">'
        '<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{max_participants}</MaxAutoParticipantIndex>"
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
        "</Domain></CycloneDDS>"
    )


def export_msgs_package(dest: str | Path) -> Path:
    """Copy the ``parc_msgs`` ROS 2 package (package.xml, CMakeLists.txt, msg/) into ``dest``; returns its path."""
    target = Path(dest).expanduser() / "parc_msgs"
    if target.exists():
        msg = f"{target}: already exists"
        raise SinkError(msg)
    shutil.copytree(PKG_DIR, target)
    return target


@cache
def idl_types() -> SimpleNamespace:
    """The IDL dataclasses (cyclonedds) matching ``parc_msgs`` and the ROS 2 types PARC uses."""
    idl: Any = require("cyclonedds.idl", "ros")
    t: Any = require("cyclonedds.idl.types", "ros")

    def struct(name: str, ros_type: str, fields: dict[str, Any]) -> Any:
        return idl.make_idl_struct(name, dds_type_name(ros_type), fields)

    time_ = struct("Time_", "builtin_interfaces/msg/Time", {"sec": t.int32, "nanosec": t.uint32})
    header = struct("Header_", "std_msgs/msg/Header", {"stamp": time_, "frame_id": str})
    # data: sequence<uint8>; publishing accepts ``bytes`` (packed in one call), receiving gives a list of ints
    image = struct(
        "Image_",
        "sensor_msgs/msg/Image",
        {
            "header": header,
            "height": t.uint32,
            "width": t.uint32,
            "encoding": str,
            "is_bigendian": t.uint8,
            "step": t.uint32,
            "data": t.sequence[t.uint8],
        },
    )
    _fast_image_cdr(image, header, time_)
    roi = struct(
        "RegionOfInterest_",
        "sensor_msgs/msg/RegionOfInterest",
        {"x_offset": t.uint32, "y_offset": t.uint32, "height": t.uint32, "width": t.uint32, "do_rectify": bool},
    )
    info = struct(
        "CameraInfo_",
        "sensor_msgs/msg/CameraInfo",
        {
            "header": header,
            "height": t.uint32,
            "width": t.uint32,
            "distortion_model": str,
            "d": t.sequence[t.float64],
            "k": t.array[t.float64, 9],
            "r": t.array[t.float64, 9],
            "p": t.array[t.float64, 12],
            "binning_x": t.uint32,
            "binning_y": t.uint32,
            "roi": roi,
        },
    )
    goal_p = struct("GoalProbability_", "parc_msgs/msg/GoalProbability", {"goal": str, "probability": t.float64})
    action_p = struct(
        "ActionProbability_", "parc_msgs/msg/ActionProbability", {"action": str, "probability": t.float64}
    )
    belief = struct(
        "GoalBelief_",
        "parc_msgs/msg/GoalBelief",
        {
            "header": header,
            "n_observations": t.uint32,
            "top_goal": str,
            "goals": t.sequence[goal_p],
            "next_actions": t.sequence[action_p],
            "next_symbols": t.sequence[action_p],
            "flags": t.sequence[str],
        },
    )
    next_action = struct(
        "NextAction_",
        "parc_msgs/msg/NextAction",
        {"header": header, "action": str, "probability": t.float64, "goal": str, "alternatives": t.sequence[action_p]},
    )
    activity = struct(
        "Activity_",
        "parc_msgs/msg/Activity",
        {
            "header": header,
            "symbol": str,
            "confidence": t.float64,
            "start": time_,
            "end": time_,
            "frame_start": t.int64,
            "frame_end": t.int64,
        },
    )

    return SimpleNamespace(
        Time=time_,
        Header=header,
        Image=image,
        RegionOfInterest=roi,
        CameraInfo=info,
        GoalProbability=goal_p,
        ActionProbability=action_p,
        GoalBelief=belief,
        NextAction=next_action,
        Activity=activity,
    )


def _fast_image_cdr(image: Any, header: Any, time_: Any) -> None:
    """Give the Image type a CDR (XCDR1, little-endian) codec that handles ``data`` as one block of bytes.

    cyclonedds' generic codec packs and unpacks ``sequence<uint8>`` one Python int per byte (a 640×480 colour
    image is 921 600 of them); this one produces the same bytes (checked against rosbags in the tests).
    """
    generic_ser = image.serialize
    generic_de = image.deserialize

    def serialize(self: Any, buffer: Any = None, endianness: Any = None, use_version_2: bool | None = None) -> bytes:
        if buffer is not None or endianness is not None or use_version_2:
            return bytes(generic_ser(self, buffer=buffer, endianness=endianness, use_version_2=use_version_2))
        out = bytearray(b"\x00\x01\x00\x00")

        def align(n: int) -> None:
            out.extend(b"\0" * ((-(len(out) - 4)) % n))

        def u32(v: int) -> None:
            align(4)
            out.extend(_struct.pack("<I", v))

        def string(text: str) -> None:
            b = text.encode("utf-8") + b"\0"
            u32(len(b))
            out.extend(b)

        st = self.header.stamp
        out.extend(_struct.pack("<iI", int(st.sec), int(st.nanosec)))
        string(self.header.frame_id)
        u32(int(self.height))
        u32(int(self.width))
        string(self.encoding)
        out.append(int(self.is_bigendian) & 0xFF)
        u32(int(self.step))
        data = self.data
        raw = data if isinstance(data, bytes | bytearray | memoryview) else bytes(data)
        u32(len(raw))
        out.extend(raw)
        return bytes(out)

    def deserialize(cls: Any, data: bytes, has_header: bool = True, use_version_2: bool | None = None) -> Any:
        if not has_header or use_version_2 or bytes(data[:2]) != b"\x00\x01":
            return generic_de(data, has_header=has_header, use_version_2=use_version_2)
        buf = memoryview(data)
        pos = 4

        def align(n: int) -> None:
            nonlocal pos
            pos += (-(pos - 4)) % n

        def u32() -> int:
            nonlocal pos
            align(4)
            (v,) = _struct.unpack_from("<I", buf, pos)
            pos += 4
            return int(v)

        def string() -> str:
            nonlocal pos
            n = u32()
            text = bytes(buf[pos : pos + n]).rstrip(b"\0").decode("utf-8", "replace")
            pos += n
            return text

        sec, nsec = _struct.unpack_from("<iI", buf, pos)
        pos += 8
        frame_id = string()
        height, width = u32(), u32()
        encoding = string()
        big = buf[pos]
        pos += 1
        step = u32()
        n = u32()
        payload = bytes(buf[pos : pos + n])
        hdr = header(stamp=time_(sec=sec, nanosec=nsec), frame_id=frame_id)
        return cls(header=hdr, height=height, width=width, encoding=encoding, is_bigendian=big, step=step, data=payload)

    image.serialize = serialize
    image.deserialize = classmethod(deserialize)


def _time(ns: int) -> Any:
    T = idl_types().Time  # noqa: N806
    ns = max(int(ns), 0)
    return T(sec=min(ns // 1_000_000_000, 2**31 - 1), nanosec=ns % 1_000_000_000)


def _header(ns: int, frame_id: str) -> Any:
    return idl_types().Header(stamp=_time(ns), frame_id=frame_id)


_DOMAINS: dict[tuple[int, str], Any] = {}
_LOCK = threading.Lock()


def _participant(domain: int | None, config: str | None, loopback: bool) -> Any:
    dom: Any = require("cyclonedds.domain", "ros")
    did = int(os.environ.get("ROS_DOMAIN_ID", "0")) if domain is None else int(domain)
    if not 0 <= did <= 232:
        msg = f"ROS 2 domain id: expected 0..232, found {did}"
        raise SinkError(msg)
    cfg = loopback_config() if loopback and config is None else config
    try:
        with _LOCK:
            if cfg is not None and (did, cfg) not in _DOMAINS:
                _DOMAINS[(did, cfg)] = dom.Domain(did, cfg)
            return dom.DomainParticipant(did)
    except Exception as err:
        msg = f"DDS domain {did}: cannot create a participant ({err}); check CYCLONEDDS_URI / the config"
        raise SinkError(msg) from err


def _qos(*, reliable: bool, transient: bool, depth: int) -> Any:
    core: Any = require("cyclonedds.core", "ros")
    qos_mod: Any = require("cyclonedds.qos", "ros")
    pol = qos_mod.Policy
    dur = pol.Durability.TransientLocal if transient else pol.Durability.Volatile
    rel = pol.Reliability.Reliable(max_blocking_time=100_000_000) if reliable else pol.Reliability.BestEffort
    return core.Qos(rel, dur, pol.History.KeepLast(depth), pol.DataRepresentation(use_cdrv0_representation=True))


def _same_belief_key(b: GoalBelief) -> tuple[Any, ...]:
    return (b.n_observations, b.probabilities, b.next_actions, b.flags)


class Ros2Sink:
    """Publish goal beliefs, next actions and activities to ROS 2 (see the module docstring).

    ``namespace`` prefixes the topics (``/parc``); ``frame_id`` fills the headers. Stamps are the frame's
    timestamp.
    """

    def __init__(
        self,
        domain: int | None = None,
        *,
        namespace: str = "/parc",
        frame_id: str = "parc",
        config: str | None = None,
        loopback: bool = False,
    ) -> None:
        topic_mod: Any = require("cyclonedds.topic", "ros")
        pub: Any = require("cyclonedds.pub", "ros")
        self.types = idl_types()
        self.namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
        self.frame_id = frame_id
        self.participant = _participant(domain, config, loopback)
        qos = _qos(reliable=True, transient=True, depth=10)
        self.topics = {
            "goal_belief": f"{self.namespace}/goal_belief",
            "next_action": f"{self.namespace}/next_action",
            "activity": f"{self.namespace}/activity",
        }
        kinds = {
            "goal_belief": self.types.GoalBelief,
            "next_action": self.types.NextAction,
            "activity": self.types.Activity,
        }
        try:
            self._writers = {
                key: pub.DataWriter(
                    self.participant, topic_mod.Topic(self.participant, dds_topic(name), kinds[key]), qos
                )
                for key, name in self.topics.items()
            }
        except Exception as err:
            msg = f"ROS 2 sink: cannot create the DDS writers: {err}"
            raise SinkError(msg) from err
        self._last: GoalBelief | None = None
        self._last_key: tuple[Any, ...] | None = None
        self._closed = False

    def wait_for_subscribers(self, timeout_s: float = 5.0, *, topic: str = "goal_belief") -> bool:
        """Block until a subscriber matches ``topic`` (True) or the timeout passes (False)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self._writers[topic].get_matched_subscriptions():
                return True
            time.sleep(0.02)
        return False

    def publish_belief(self, belief: GoalBelief, t_ns: int) -> None:
        ty = self.types
        hdr = _header(t_ns, self.frame_id)
        acts = [ty.ActionProbability(action=s, probability=float(p)) for s, p in belief.next_actions]
        msg = ty.GoalBelief(
            header=hdr,
            n_observations=max(int(belief.n_observations), 0),
            top_goal=belief.top_goal if belief.goals else "",
            goals=[
                ty.GoalProbability(goal=g, probability=float(p))
                for g, p in zip(belief.goals, belief.probabilities, strict=True)
            ],
            next_actions=acts,
            next_symbols=[ty.ActionProbability(action=s, probability=float(p)) for s, p in belief.next_symbols],
            flags=sorted(belief.flags),
        )
        best = belief.next_actions[0] if belief.next_actions else ("", 0.0)
        nxt = ty.NextAction(
            header=hdr,
            action=best[0],
            probability=float(best[1]),
            goal=belief.top_goal if belief.goals else "",
            alternatives=acts,
        )
        self._write("goal_belief", msg)
        self._write("next_action", nxt)

    def _write(self, key: str, msg: Any) -> None:
        try:
            self._writers[key].write(msg)
        except Exception as err:
            text = f"ROS 2 sink: cannot publish on {self.topics[key]}: {err}"
            raise SinkError(text) from err

    def write(self, result: FrameResult) -> None:
        if self._closed:
            msg = "ROS 2 sink: closed"
            raise SinkError(msg)
        t = result.frame.timestamp_ns
        a = result.activity
        if a is not None:
            ty = self.types
            self._write(
                "activity",
                ty.Activity(
                    header=_header(t, self.frame_id),
                    symbol=a.symbol,
                    confidence=float(a.confidence),
                    start=_time(a.t_start_ns),
                    end=_time(a.t_end_ns),
                    frame_start=int(a.frame_start),
                    frame_end=int(a.frame_end),
                ),
            )
        b = result.belief
        if b is not None and b is not self._last:
            key = _same_belief_key(b)
            if a is not None or key != self._last_key:
                self.publish_belief(b, t)
            self._last, self._last_key = b, key

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for w in self._writers.values():
            with contextlib.suppress(Exception):
                w.wait_for_acks(500_000_000)
        self._writers.clear()

    def __enter__(self) -> Ros2Sink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def frame_to_image_msgs(frame: Frame, frame_id: str = "camera_color_optical_frame") -> tuple[Any, Any | None]:
    """(colour Image ``bgr8``, depth Image ``16UC1``/``32FC1`` or None) IDL messages for a frame."""
    ty = idl_types()
    h, w = frame.color.shape[:2]
    hdr = _header(frame.timestamp_ns, frame_id)
    color = ty.Image(
        header=hdr,
        height=h,
        width=w,
        encoding="bgr8",
        is_bigendian=0,
        step=w * 3,
        data=np.ascontiguousarray(frame.color).tobytes(),
    )
    depth = None
    if frame.depth is not None:
        if frame.depth.dtype == np.uint16:
            enc, arr = "16UC1", np.ascontiguousarray(frame.depth, dtype="<u2")
        else:
            enc, arr = "32FC1", np.ascontiguousarray(frame.depth, dtype="<f4")
        depth = ty.Image(
            header=hdr, height=h, width=w, encoding=enc, is_bigendian=0, step=w * arr.itemsize, data=arr.tobytes()
        )
    return color, depth


class Ros2ImagePublisher:
    """Publish frames as ROS 2 ``sensor_msgs/Image`` (+ ``CameraInfo``) over DDS."""

    def __init__(
        self,
        domain: int | None = None,
        *,
        color_topic: str = "/camera/color/image_raw",
        depth_topic: str = "/camera/aligned_depth_to_color/image_raw",
        camera_info_topic: str = "/camera/color/camera_info",
        config: str | None = None,
        loopback: bool = False,
    ) -> None:
        topic_mod: Any = require("cyclonedds.topic", "ros")
        pub: Any = require("cyclonedds.pub", "ros")
        ty = idl_types()
        self.participant = _participant(domain, config, loopback)
        qos = _qos(reliable=True, transient=False, depth=5)

        def writer(name: str, kind: Any) -> Any:
            return pub.DataWriter(self.participant, topic_mod.Topic(self.participant, dds_topic(name), kind), qos)

        self._color = writer(color_topic, ty.Image)
        self._depth = writer(depth_topic, ty.Image)
        self._info = writer(camera_info_topic, ty.CameraInfo)

    def wait_for_subscribers(self, timeout_s: float = 5.0) -> bool:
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
            k = frame.intrinsics
            info = ty.CameraInfo(
                header=color.header,
                height=k.height,
                width=k.width,
                distortion_model="plumb_bob",
                d=[0.0] * 5,
                k=[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
                r=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                p=[k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                binning_x=0,
                binning_y=0,
                roi=ty.RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
            )
            self._info.write(info)
        if depth is not None:
            self._depth.write(depth)
        self._color.write(color)

    def close(self) -> None:
        for w in (self._color, self._depth, self._info):
            with contextlib.suppress(Exception):
                w.wait_for_acks(500_000_000)


class Ros2ImageSource:
    """Live frames from ROS 2 colour/depth ``sensor_msgs/Image`` topics over DDS (no rclpy).

    Colour frames are paired with the depth image of nearest header stamp within ``sync_tolerance_ms``.
    ``first_timeout_s`` bounds the wait for the first frame (SourceError naming the topics and domain);
    ``idle_timeout_s`` ends the stream after a silence (None: run until closed); ``max_frames`` stops early.
    """

    def __init__(
        self,
        domain: int | None = None,
        *,
        color_topic: str = "/camera/color/image_raw",
        depth_topic: str | None = "/camera/aligned_depth_to_color/image_raw",
        camera_info_topic: str | None = "/camera/color/camera_info",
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

    @property
    def skipped(self) -> list[str]:
        return list(self._skipped)

    def __enter__(self) -> Ros2ImageSource:
        topic_mod: Any = require("cyclonedds.topic", "ros")
        sub: Any = require("cyclonedds.sub", "ros")
        ty = idl_types()
        try:
            self.participant = _participant(self.domain, self._config, self._loopback)
        except SinkError as err:
            raise SourceError(str(err)) from err
        qos = _qos(reliable=False, transient=False, depth=10)

        def reader(name: str, kind: Any) -> Any:
            return sub.DataReader(self.participant, topic_mod.Topic(self.participant, dds_topic(name), kind), qos)

        self._readers = {"color": reader(self.color_topic, ty.Image)}
        if self.depth_topic:
            self._readers["depth"] = reader(self.depth_topic, ty.Image)
        if self.camera_info_topic:
            self._readers["info"] = reader(self.camera_info_topic, ty.CameraInfo)
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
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

    def __iter__(self) -> Iterator[Frame]:
        from parc.sources.bag import image_msg_to_array

        if not self._readers:
            msg = f"{self.name}: the source is not open (use it in a with-block)"
            raise SourceError(msg)
        colors: deque[tuple[int, Any]] = deque()
        depths: deque[tuple[int, Any]] = deque()
        index = 0
        last_rx = time.monotonic()
        started = last_rx
        last_depth = -(2**62)

        def stamp(m: Any) -> int:
            return int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)

        while self.max_frames is None or index < self.max_frames:
            got = False
            for m in self._take("info"):
                k = list(m.k)
                if k[0] > 0:
                    self.intrinsics = CameraIntrinsics(int(m.width), int(m.height), k[0], k[4], k[2], k[5])
            for m in self._take("depth"):
                depths.append((stamp(m), m))
                last_depth = max(last_depth, stamp(m))
                got = True
            for m in self._take("color"):
                colors.append((stamp(m), m))
                got = True
            now = time.monotonic()
            if got:
                last_rx = now
            while colors and (
                not self.depth_topic
                or last_depth > colors[0][0] + self.tolerance_ns
                or len(colors) > 30
                or now - last_rx > 0.2
            ):
                t, cm = colors.popleft()
                while depths and depths[0][0] < t - self.tolerance_ns:
                    depths.popleft()
                depth = None
                if self.depth_topic:
                    near = [d for d in depths if abs(d[0] - t) <= self.tolerance_ns]
                    if not near:
                        self._skipped.append(f"colour t={t}: no depth within {self.tolerance_ns / 1e6:g} ms (skipped)")
                        continue
                    dm = min(near, key=lambda d: abs(d[0] - t))[1]
                    try:
                        _, depth = image_msg_to_array(dm, where=f"{self.depth_topic} t={t}")
                    except SourceError as err:
                        self._skipped.append(str(err))
                        continue
                try:
                    kind, color = image_msg_to_array(cm, where=f"{self.color_topic} t={t}")
                    if kind != "color":
                        text = f"{self.color_topic}: carries depth ({cm.encoding}), not colour"
                        raise SourceError(text)
                    frame = Frame(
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
