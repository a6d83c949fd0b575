"""ROS bags out: :func:`write_bag` writes frames as ROS 1 ``.bag``, ROS 2 ``.db3`` / MCAP files or bag folders.

What a recording holds, by default (the layout of the RealSense ROS 2 driver with image_transport):

- colour as ``sensor_msgs/CompressedImage`` JPEG (quality 90) on ``/camera/color/image_raw/compressed``
  (``color_format="png"``: lossless PNG; ``"raw"``: ``sensor_msgs/Image`` ``bgr8`` on ``…/image_raw``);
- depth as image_transport ``compressedDepth`` (16-bit PNG, lossless for ``uint16`` depth) on
  ``/camera/aligned_depth_to_color/image_raw/compressedDepth`` (``depth_format="raw"``: ``Image`` ``16UC1`` or
  ``32FC1``);
- ``CameraInfo`` with every frame, for colour and for the (aligned) depth camera;
- a static ``/tf_static`` (``tf2_msgs/TFMessage``): ``camera_link`` → colour optical frame → depth optical frame;
- a ``std_msgs/Float64`` depth-scale topic and a ``std_msgs/String`` JSON topic with each frame's index and
  ``meta``, so that :class:`parc.sources.bag.BagSource` gives back the same frames (bit for bit with lossless
  formats);
- chunks compressed (MCAP: zstd, ROS 1: LZ4) unless ``compress=False``.

Images are encoded on a few threads (OpenCV releases the GIL) while the next frames are produced.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import shutil
import tempfile
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any, Literal

import numpy as np

from parc.errors import SinkError, require
from parc.frames import Frame
from parc.media import BAG_FORMATS
from parc.ros.camera_info import camera_info_fields
from parc.ros.images import compress_color, compress_depth, image_fields
from parc.ros.names import CAMERA_INFO, COMPRESSED, COMPRESSED_SUFFIX, DEFAULT_TOPICS, IMAGE, STRING, TF_MESSAGE
from parc.ros.tf import camera_transforms

__all__ = ["BagFormat", "ColorFormat", "DepthFormat", "write_bag"]

BagFormat = Literal["mcap", "sqlite3", "ros1"]
ColorFormat = Literal["jpeg", "png", "raw"]
DepthFormat = Literal["png", "raw"]

_TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"


def _fmt_for(path: Path, fmt: str | None) -> BagFormat:
    if fmt is None:
        fmt = BAG_FORMATS.get(path.suffix, "mcap")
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


@dataclasses.dataclass(frozen=True)
class _Encoding:
    """How images are encoded: ``encode(frame)`` → (colour fields, depth fields or None)."""

    color_format: ColorFormat
    depth_format: DepthFormat
    jpeg_quality: int
    png_level: int

    def check(self) -> None:
        if self.color_format not in ("jpeg", "png", "raw"):
            msg = f"write_bag color_format: expected 'jpeg', 'png' or 'raw', found {self.color_format!r}"
            raise SinkError(msg)
        if self.depth_format not in ("png", "raw"):
            msg = f"write_bag depth_format: expected 'png' or 'raw', found {self.depth_format!r}"
            raise SinkError(msg)
        if not 1 <= self.jpeg_quality <= 100:
            msg = f"write_bag jpeg_quality: expected 1..100, found {self.jpeg_quality}"
            raise SinkError(msg)
        if not 0 <= self.png_level <= 9:
            msg = f"write_bag png_level: expected 0..9, found {self.png_level}"
            raise SinkError(msg)

    def encode(self, fr: Frame) -> tuple[dict[str, Any], dict[str, Any] | None]:
        if self.color_format == "raw":
            color = image_fields(fr.color)
        else:
            color = compress_color(fr.color, self.color_format, jpeg_quality=self.jpeg_quality, png_level=self.png_level)
        if fr.depth is None:
            return color, None
        if self.depth_format == "raw":
            return color, image_fields(fr.depth)
        return color, compress_depth(fr.depth, png_level=self.png_level)


def _open_writer(path: Path, fmt: BagFormat, compress: bool) -> tuple[Any, Path, Path | None]:
    """(rosbags writer, bag folder or file, temporary folder of a single ROS 2 file or None)."""
    if fmt == "ros1":
        rb1: Any = require("rosbags.rosbag1", "ros")
        writer: Any = rb1.Writer(path)
        if compress:
            writer.set_compression(rb1.Writer.CompressionFormat.LZ4)
        return writer, path, None
    rb2: Any = require("rosbags.rosbag2", "ros")
    plugin = rb2.StoragePlugin.MCAP if fmt == "mcap" else rb2.StoragePlugin.SQLITE3
    tmpdir: Path | None = None
    bagdir = path
    if path.suffix == {"mcap": ".mcap", "sqlite3": ".db3"}[fmt]:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmpdir = Path(tempfile.mkdtemp(prefix=".parc-bag-", dir=path.parent))
        bagdir = tmpdir / "bag"
    writer = rb2.Writer(bagdir, version=9, storage_plugin=plugin)
    if compress:
        mode = rb2.CompressionMode.STORAGE if fmt == "mcap" else rb2.CompressionMode.MESSAGE
        writer.set_compression(mode, rb2.CompressionFormat.ZSTD)
    return writer, bagdir, tmpdir


def _latched_qos() -> Any:
    """The QoS ``ros2 bag play`` needs to replay ``/tf_static`` (reliable, transient local, keep last 1)."""
    itf: Any = require("rosbags.interfaces", "ros")
    never = itf.QosTime(sec=0, nsec=0)
    return itf.Qos(
        itf.QosHistory.KEEP_LAST,
        1,
        itf.QosReliability.RELIABLE,
        itf.QosDurability.TRANSIENT_LOCAL,
        never,
        never,
        itf.QosLiveliness.AUTOMATIC,
        never,
        False,
    )


def write_bag(
    path: str | Path,
    frames: Iterable[Frame],
    *,
    format: BagFormat | None = None,
    topics: Mapping[str, str] | None = None,
    frame_id: str = "camera_color_optical_frame",
    depth_frame_id: str = "camera_depth_optical_frame",
    overwrite: bool = False,
    write_meta: bool = True,
    compress: bool | None = None,
    color_format: ColorFormat = "jpeg",
    jpeg_quality: int = 90,
    depth_format: DepthFormat = "png",
    png_level: int = 1,
    start_time_ns: int | None = None,
    static_tf: bool = True,
    workers: int | None = None,
) -> int:
    """Write frames to a bag (see the module docstring); returns the number of frames written.

    ``path`` ending in ``.mcap`` / ``.db3`` gives a single ROS 2 storage file, ``.bag`` a ROS 1 bag, anything
    else a ROS 2 bag folder (``metadata.yaml`` + storage file). ``format`` defaults from the suffix (folders:
    ``mcap``). ``topics`` overrides entries of :data:`~parc.ros.names.DEFAULT_TOPICS` (keys ``color``,
    ``depth``, ``camera_info``, ``depth_camera_info``, ``depth_scale``, ``tf_static``, ``meta``); compressed
    images go to image_transport's sub-topics (``…/compressed``, ``…/compressedDepth``).

    ``color_format``: ``jpeg`` (``jpeg_quality``), ``png`` or ``raw``; ``depth_format``: ``png``
    (compressedDepth) or ``raw``; ``png_level`` 0..9 (1: fast). ``compress``: chunk compression — zstd chunks
    (MCAP), LZ4 chunks (ROS 1) or zstd messages (SQLite bag folders); None: on for MCAP and ROS 1.
    ``start_time_ns``: the first frame's time in the bag (the others keep their spacing); None keeps the
    frames' timestamps, which must increase from frame to frame. ``static_tf``: write ``/tf_static``.
    ``workers``: threads encoding images (None: up to 4; 0: none).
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
    enc = _Encoding(color_format, depth_format, int(jpeg_quality), int(png_level))
    enc.check()
    if compress is None:
        compress = fmt != "sqlite3"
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
    if TF_MESSAGE not in ts.types:
        ts.register(ts_mod.get_types_from_msg(_TF_MSG, TF_MESSAGE))
    types = ts.types
    serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    roi = types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    writer, bagdir, tmpdir = _open_writer(path, fmt, compress)
    conns: dict[str, Any] = {}
    seq = 0

    def put(key: str, msgtype: str, t: int, msg: Any, *, topic: str | None = None, latched: bool = False) -> None:
        name = topic or tp[key]
        if name not in conns:
            extra: dict[str, Any] = {}
            if latched:
                extra = {"latching": 1} if ros1 else {"offered_qos_profiles": [_latched_qos()]}
            conns[name] = writer.add_connection(name, msgtype, typestore=ts, **extra)
        writer.write(conns[name], t, serialize(msg, msgtype))

    def header(t: int, frame: str) -> Any:
        stamp = types["builtin_interfaces/msg/Time"](sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
        hdr_t = types["std_msgs/msg/Header"]
        return hdr_t(seq=seq, stamp=stamp, frame_id=frame) if ros1 else hdr_t(stamp=stamp, frame_id=frame)

    def image(key: str, t: int, frame: str, fields: dict[str, Any]) -> None:
        if "format" in fields:
            msg = types[COMPRESSED](header=header(t, frame), format=fields["format"], data=fields["data"])
            put(key, COMPRESSED, t, msg, topic=tp[key] + COMPRESSED_SUFFIX[key])
        else:
            put(key, IMAGE, t, types[IMAGE](header=header(t, frame), **fields))

    def write_tf(t: int, with_depth: bool) -> None:
        g = types
        tfs = [
            g["geometry_msgs/msg/TransformStamped"](
                header=header(t, s.parent),
                child_frame_id=s.child,
                transform=g["geometry_msgs/msg/Transform"](
                    translation=g["geometry_msgs/msg/Vector3"](x=s.translation[0], y=s.translation[1], z=s.translation[2]),
                    rotation=g["geometry_msgs/msg/Quaternion"](
                        x=s.rotation[0], y=s.rotation[1], z=s.rotation[2], w=s.rotation[3]
                    ),
                ),
            )
            for s in camera_transforms(frame_id, depth_frame_id if with_depth else None)
        ]
        put("tf_static", TF_MESSAGE, t, g[TF_MESSAGE](transforms=tfs), latched=True)

    last_scale: float | None = None

    def emit(fr: Frame, t: int, encoded: tuple[dict[str, Any], dict[str, Any] | None]) -> None:
        nonlocal seq, last_scale
        color, depth = encoded
        if seq == 0 and static_tf:
            write_tf(t, depth is not None)
        if fr.intrinsics is not None:
            info = camera_info_fields(fr.intrinsics, ros1=ros1)
            put("camera_info", CAMERA_INFO, t, types[CAMERA_INFO](header=header(t, frame_id), roi=roi, **info))
            if depth is not None:
                dinfo = types[CAMERA_INFO](header=header(t, depth_frame_id), roi=roi, **info)
                put("depth_camera_info", CAMERA_INFO, t, dinfo)
        if fr.depth is not None and fr.depth.dtype == np.uint16 and fr.depth_scale != last_scale:
            put("depth_scale", "std_msgs/msg/Float64", t, types["std_msgs/msg/Float64"](data=float(fr.depth_scale)))
            last_scale = fr.depth_scale
        image("color", t, frame_id, color)
        if depth is not None:
            image("depth", t, depth_frame_id, depth)
        if write_meta:
            rec = {"timestamp_ns": t, "index": int(fr.index), "meta": _json_safe(dict(fr.meta))}
            put("meta", STRING, t, types[STRING](data=json.dumps(rec, separators=(",", ":"))))
        seq += 1

    n_workers = min(4, os.cpu_count() or 1) if workers is None else max(int(workers), 0)
    count = 0
    try:
        writer.open()
        with contextlib.ExitStack() as stack:
            pool = stack.enter_context(ThreadPoolExecutor(n_workers)) if n_workers else None
            pending: deque[tuple[Frame, int, Future[Any] | None]] = deque()

            def drain(keep: int) -> None:
                while len(pending) > keep:
                    fr, t, fut = pending.popleft()
                    try:
                        encoded = fut.result() if fut is not None else enc.encode(fr)
                    except ValueError as err:
                        msg = f"write_bag frame {fr.index} (t={t} ns): {err}"
                        raise SinkError(msg) from err
                    emit(fr, t, encoded)

            submit: Callable[[Frame], Future[Any] | None] = (
                (lambda fr: pool.submit(enc.encode, fr)) if pool is not None else (lambda fr: None)
            )
            offset: int | None = None
            last_t: int | None = None
            for fr in frames:
                if offset is None:
                    offset = 0 if start_time_ns is None else int(start_time_ns) - int(fr.timestamp_ns)
                t = int(fr.timestamp_ns) + offset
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
                pending.append((fr, t, submit(fr)))
                count += 1
                drain(2 * n_workers)
            drain(0)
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
