"""ROS bags out: :func:`write_bag` writes frames as ROS 1 ``.bag``, ROS 2 ``.db3`` / MCAP files or bag folders.

Frames become ``sensor_msgs/Image`` messages (colour ``bgr8``; depth ``16UC1`` or ``32FC1``), plus ``CameraInfo``
when the frame has intrinsics, a ``std_msgs/Float64`` depth-scale topic and a ``std_msgs/String`` JSON topic
carrying each frame's index and ``meta``, so that reading the bag back (:class:`parc.sources.bag.BagSource`)
gives the same frames bit for bit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from parc.errors import SinkError, require
from parc.perception.types import CameraIntrinsics, Frame
from parc.ros.camera_info import camera_info_fields
from parc.ros.images import image_fields
from parc.ros.names import CAMERA_INFO, DEFAULT_TOPICS, IMAGE, STRING

__all__ = ["BagFormat", "write_bag"]

BagFormat = Literal["mcap", "sqlite3", "ros1"]


def _fmt_for(path: Path, fmt: str | None) -> BagFormat:
    if fmt is None:
        fmt = {".bag": "ros1", ".db3": "sqlite3", ".mcap": "mcap"}.get(path.suffix, "mcap")
    if fmt not in ("mcap", "sqlite3", "ros1"):
        msg = f"write_bag format: expected 'mcap', 'sqlite3' or 'ros1', found {fmt!r}"
        raise SinkError(msg)
    return fmt  # type: ignore[return-value]


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return _json_safe(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if x is None or isinstance(x, bool | int | float | str):
        return x
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return _json_safe(dataclasses.asdict(x))
    return str(x)


def write_bag(
    path: str | Path,
    frames: Iterable[Frame],
    *,
    format: BagFormat | None = None,
    topics: Mapping[str, str] | None = None,
    frame_id: str = "camera_color_optical_frame",
    overwrite: bool = False,
    write_meta: bool = True,
    compress: bool = False,
) -> int:
    """Write frames to a bag; returns the number of frames written.

    ``path`` ending in ``.mcap`` / ``.db3`` gives a single ROS 2 storage file, ``.bag`` a ROS 1 bag, anything
    else a ROS 2 bag folder (``metadata.yaml`` + storage file). ``format`` defaults from the suffix (folders:
    ``mcap``). ``topics`` overrides entries of :data:`DEFAULT_TOPICS` (keys ``color``, ``depth``,
    ``camera_info``, ``depth_scale``, ``meta``). Timestamps must increase from frame to frame.
    ``compress`` uses zstd chunks (MCAP), LZ4 chunks (ROS 1) or zstd messages (SQLite bag folders).
    """
    ts_mod: Any = require("rosbags.typesys", "ros")
    path = Path(path)
    fmt = _fmt_for(path, format)
    tp = dict(DEFAULT_TOPICS)
    if topics:
        unknown = set(topics) - set(tp)
        if unknown:
            msg = f"write_bag topics: unknown keys {sorted(unknown)}; expected some of {sorted(tp)}"
            raise SinkError(msg)
        tp.update(topics)
    if compress and fmt == "sqlite3" and path.suffix == ".db3":
        msg = (
            f"{path}: a compressed single .db3 file cannot be read back without its metadata.yaml; write a bag "
            "folder (a path without suffix) or use MCAP"
        )
        raise SinkError(msg)
    if path.exists():
        if not overwrite:
            msg = f"{path}: already exists (pass overwrite=True to replace it)"
            raise SinkError(msg)
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()
    ros1 = fmt == "ros1"
    ts = ts_mod.get_typestore(ts_mod.Stores.ROS1_NOETIC if ros1 else ts_mod.Stores.ROS2_HUMBLE)
    single = not ros1 and path.suffix == {"mcap": ".mcap", "sqlite3": ".db3"}[fmt]
    tmpdir: Path | None = None
    if ros1:
        rb1: Any = require("rosbags.rosbag1", "ros")
        writer: Any = rb1.Writer(path)
        if compress:
            writer.set_compression(rb1.Writer.CompressionFormat.LZ4)
        bagdir = path
    else:
        rb2: Any = require("rosbags.rosbag2", "ros")
        plugin = rb2.StoragePlugin.MCAP if fmt == "mcap" else rb2.StoragePlugin.SQLITE3
        if single:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmpdir = Path(tempfile.mkdtemp(prefix=".parc-bag-", dir=path.parent))
            bagdir = tmpdir / "bag"
        else:
            bagdir = path
        writer = rb2.Writer(bagdir, version=9, storage_plugin=plugin)
        if compress:
            mode = rb2.CompressionMode.STORAGE if fmt == "mcap" else rb2.CompressionMode.MESSAGE
            writer.set_compression(mode, rb2.CompressionFormat.ZSTD)
    time_t = ts.types["builtin_interfaces/msg/Time"]
    header_t = ts.types["std_msgs/msg/Header"]
    image_t = ts.types[IMAGE]
    info_t = ts.types[CAMERA_INFO]
    float64_t = ts.types["std_msgs/msg/Float64"]
    string_t = ts.types[STRING]
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    conns: dict[str, Any] = {}
    serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    count = 0
    seq = 0

    def put(key: str, msgtype: str, t: int, msg: Any) -> None:
        if key not in conns:
            conns[key] = writer.add_connection(tp[key], msgtype, typestore=ts)
        writer.write(conns[key], t, serialize(msg, msgtype))

    def header(t: int) -> Any:
        stamp = time_t(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
        return header_t(seq=seq, stamp=stamp, frame_id=frame_id) if ros1 else header_t(stamp=stamp, frame_id=frame_id)

    last_t: int | None = None
    last_scale: float | None = None
    last_intr: CameraIntrinsics | None = None
    try:
        writer.open()
        for fr in frames:
            t = int(fr.timestamp_ns)
            if t < 0 or (ros1 and t >= 2**32 * 1_000_000_000):
                msg = f"write_bag frame {count}: timestamp_ns {t} is outside the bag's time range"
                raise SinkError(msg)
            if last_t is not None and t <= last_t:
                msg = (
                    f"write_bag frame {count}: timestamp_ns {t} is not after the previous frame's {last_t}; "
                    "bags pair colour and depth by time, so timestamps must increase"
                )
                raise SinkError(msg)
            last_t = t
            if fr.intrinsics is not None and fr.intrinsics != last_intr:
                put(
                    "camera_info",
                    CAMERA_INFO,
                    t,
                    info_t(header=header(t), roi=roi, **camera_info_fields(fr.intrinsics, ros1=ros1)),
                )
                last_intr = fr.intrinsics
            if fr.depth is not None and fr.depth.dtype == np.uint16 and fr.depth_scale != last_scale:
                put("depth_scale", "std_msgs/msg/Float64", t, float64_t(data=float(fr.depth_scale)))
                last_scale = fr.depth_scale
            put("color", IMAGE, t, image_t(header=header(t), **image_fields(fr.color)))
            if fr.depth is not None:
                put("depth", IMAGE, t, image_t(header=header(t), **image_fields(fr.depth)))
            if write_meta:
                rec = {"timestamp_ns": t, "index": int(fr.index), "meta": _json_safe(dict(fr.meta))}
                put("meta", STRING, t, string_t(data=json.dumps(rec, separators=(",", ":"))))
            seq += 1
            count += 1
        writer.close()
    except BaseException as err:
        with contextlib.suppress(Exception):
            writer.close()
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
        if isinstance(err, SinkError | KeyboardInterrupt):
            raise
        if isinstance(err, Exception):
            msg = f"{path}: could not write the bag: {err}"
            raise SinkError(msg) from err
        raise
    if tmpdir is not None:
        suffix = ".mcap" if fmt == "mcap" else ".db3"
        files = list(bagdir.glob(f"*{suffix}"))
        if len(files) != 1:
            shutil.rmtree(tmpdir, ignore_errors=True)
            msg = f"{path}: expected one {suffix} storage file from the writer, found {len(files)}"
            raise SinkError(msg)
        files[0].replace(path)
        shutil.rmtree(tmpdir, ignore_errors=True)
    return count
