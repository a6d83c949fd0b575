"""cyclonedds IDL types of the messages PARC speaks over DDS, named and laid out as ROS 2 expects.

:func:`idl_types` gives the dataclasses of ``builtin_interfaces``, ``std_msgs/Header``, ``sensor_msgs`` Image /
CameraInfo and the ``parc_msgs`` package; :func:`fast_image_cdr` gives the Image type a CDR codec that handles
its ``data`` as one block of bytes. The tests check the bytes against rosbags' CDR for the ``.msg`` definitions.
"""

from __future__ import annotations

import struct
from functools import cache
from types import SimpleNamespace
from typing import Any

from parc.errors import require
from parc.ros.names import dds_type_name

__all__ = ["fast_image_cdr", "header", "idl_types", "ros_time"]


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
    fast_image_cdr(image, header, time_)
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


def fast_image_cdr(image: Any, header: Any, time_: Any) -> None:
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
            out.extend(struct.pack("<I", v))

        def string(text: str) -> None:
            b = text.encode("utf-8") + b"\0"
            u32(len(b))
            out.extend(b)

        st = self.header.stamp
        out.extend(struct.pack("<iI", int(st.sec), int(st.nanosec)))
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
            (v,) = struct.unpack_from("<I", buf, pos)
            pos += 4
            return int(v)

        def string() -> str:
            nonlocal pos
            n = u32()
            text = bytes(buf[pos : pos + n]).rstrip(b"\0").decode("utf-8", "replace")
            pos += n
            return text

        sec, nsec = struct.unpack_from("<iI", buf, pos)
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


def ros_time(ns: int) -> Any:
    """A ``builtin_interfaces/Time`` for a timestamp in nanoseconds (clamped to the type's range)."""
    T = idl_types().Time  # noqa: N806
    ns = max(int(ns), 0)
    return T(sec=min(ns // 1_000_000_000, 2**31 - 1), nanosec=ns % 1_000_000_000)


def header(ns: int, frame_id: str) -> Any:
    """A ``std_msgs/Header`` stamped ``ns`` with ``frame_id``."""
    return idl_types().Header(stamp=ros_time(ns), frame_id=frame_id)
