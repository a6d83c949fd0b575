"""ROS bags out: :class:`BagWriter` (one frame at a time) and :func:`write_bag` (an iterable) write frames as ROS 1 ``.bag``, ROS 2 ``.db3`` / MCAP files or bag folders.

What a recording holds, by default (the layout of the RealSense ROS 2 driver with image_transport):

- colour as ``sensor_msgs/CompressedImage`` JPEG (quality 90) on ``/camera/color/image_raw/compressed``
  (``color_format="png"``: lossless PNG; ``"raw"``: ``sensor_msgs/Image`` ``bgr8`` on ``…/image_raw``);
- depth as image_transport ``compressedDepth`` (16-bit PNG, lossless for ``uint16`` depth) on
  ``/camera/aligned_depth_to_color/image_raw/compressedDepth`` (``depth_format="raw"``: ``Image`` ``16UC1`` or
  ``32FC1``);
- ``CameraInfo`` with every frame, for colour and for the (aligned) depth camera;
- a static ``/tf_static`` (``tf2_msgs/TFMessage``): ``camera_link`` → colour optical frame → depth optical frame;
- a ``std_msgs/Float64`` depth-scale topic and a ``std_msgs/String`` JSON topic with each frame's index,
  ``meta`` and ``ground_truth``, so that :class:`parc.sources.bag.BagSource` gives back the same frames (bit for bit with lossless
  formats);
- chunks compressed (MCAP: zstd, ROS 1: LZ4) unless ``compress=False``.

Images are encoded on a few threads (OpenCV releases the GIL) while the next frames are produced.
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import json
import math
import os
import shutil
import tempfile
from collections import deque
from collections.abc import Iterable, Mapping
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

__all__ = ["BagFormat", "BagWriter", "ColorFormat", "DepthFormat", "write_bag"]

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
            color = compress_color(
                fr.color, self.color_format, jpeg_quality=self.jpeg_quality, png_level=self.png_level
            )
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


class BagWriter:
    """Frames into a bag, one :meth:`write` at a time or all of an iterable (:meth:`write_all`; :func:`write_bag`
    is both in one call); a context manager: leaving it normally finishes the bag (:meth:`close`), an
    exception removes what was written (:meth:`abort`). ``count``: frames written so far.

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

    Every failure is a :class:`SinkError` naming the bag (and the frame); Ctrl-C is passed on.
    """

    def __init__(
        self,
        path: str | Path,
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
    ) -> None:
        ts_mod: Any = require("rosbags.typesys", "ros")
        self.path = path = Path(path)
        self.fmt = fmt = _fmt_for(path, format)
        tp = dict(DEFAULT_TOPICS)
        if topics:
            unknown = set(topics) - set(tp)
            if unknown:
                msg = f"write_bag topics: unknown keys {sorted(unknown)}; expected some of {sorted(tp)}"
                raise SinkError(msg)
            tp.update(topics)
        self._tp = tp
        self._enc = _Encoding(color_format, depth_format, int(jpeg_quality), int(png_level))
        self._enc.check()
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
        self._ros1 = ros1 = fmt == "ros1"
        ts = ts_mod.get_typestore(ts_mod.Stores.ROS1_NOETIC if ros1 else ts_mod.Stores.ROS2_HUMBLE)
        if TF_MESSAGE not in ts.types:
            ts.register(ts_mod.get_types_from_msg(_TF_MSG, TF_MESSAGE))
        self._ts = ts
        self._types = ts.types
        self._serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
        self._roi = self._types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        self.frame_id, self.depth_frame_id = frame_id, depth_frame_id
        self.write_meta, self.static_tf, self.start_time_ns = write_meta, static_tf, start_time_ns
        self._writer, self._bagdir, self._tmpdir = _open_writer(path, fmt, compress)
        self._conns: dict[str, Any] = {}
        self._seq = 0
        self._last_scale: float | None = None
        self._workers = min(4, os.cpu_count() or 1) if workers is None else max(int(workers), 0)
        self._pool: ThreadPoolExecutor | None = None
        self._pending: deque[tuple[Frame, int, Future[Any] | None]] = deque()
        self._offset: int | None = None
        self._last_t: int | None = None
        self._done = False
        self.count = 0
        try:
            self._writer.open()
            self._pool = ThreadPoolExecutor(self._workers) if self._workers else None
        except BaseException as err:
            self._fail(err)

    # -- messages ---------------------------------------------------------------------------------
    def _put(
        self, key: str, msgtype: str, t: int, msg: Any, *, topic: str | None = None, latched: bool = False
    ) -> None:
        name = topic or self._tp[key]
        if name not in self._conns:
            extra: dict[str, Any] = {}
            if latched:
                extra = {"latching": 1} if self._ros1 else {"offered_qos_profiles": [_latched_qos()]}
            self._conns[name] = self._writer.add_connection(name, msgtype, typestore=self._ts, **extra)
        self._writer.write(self._conns[name], t, self._serialize(msg, msgtype))

    def _header(self, t: int, frame: str) -> Any:
        stamp = self._types["builtin_interfaces/msg/Time"](sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)
        hdr_t = self._types["std_msgs/msg/Header"]
        return hdr_t(seq=self._seq, stamp=stamp, frame_id=frame) if self._ros1 else hdr_t(stamp=stamp, frame_id=frame)

    def _image(self, key: str, t: int, frame: str, fields: dict[str, Any]) -> None:
        types = self._types
        if "format" in fields:
            msg = types[COMPRESSED](header=self._header(t, frame), format=fields["format"], data=fields["data"])
            self._put(key, COMPRESSED, t, msg, topic=self._tp[key] + COMPRESSED_SUFFIX[key])
        else:
            self._put(key, IMAGE, t, types[IMAGE](header=self._header(t, frame), **fields))

    def _write_tf(self, t: int, with_depth: bool) -> None:
        g = self._types
        tfs = [
            g["geometry_msgs/msg/TransformStamped"](
                header=self._header(t, s.parent),
                child_frame_id=s.child,
                transform=g["geometry_msgs/msg/Transform"](
                    translation=g["geometry_msgs/msg/Vector3"](
                        x=s.translation[0], y=s.translation[1], z=s.translation[2]
                    ),
                    rotation=g["geometry_msgs/msg/Quaternion"](
                        x=s.rotation[0], y=s.rotation[1], z=s.rotation[2], w=s.rotation[3]
                    ),
                ),
            )
            for s in camera_transforms(self.frame_id, self.depth_frame_id if with_depth else None)
        ]
        self._put("tf_static", TF_MESSAGE, t, g[TF_MESSAGE](transforms=tfs), latched=True)

    def _emit(self, fr: Frame, t: int, encoded: tuple[dict[str, Any], dict[str, Any] | None]) -> None:
        types = self._types
        color, depth = encoded
        if self._seq == 0 and self.static_tf:
            self._write_tf(t, depth is not None)
        if fr.intrinsics is not None:
            info = camera_info_fields(fr.intrinsics, ros1=self._ros1)
            hdr = self._header(t, self.frame_id)
            self._put("camera_info", CAMERA_INFO, t, types[CAMERA_INFO](header=hdr, roi=self._roi, **info))
            if depth is not None:
                dinfo = types[CAMERA_INFO](header=self._header(t, self.depth_frame_id), roi=self._roi, **info)
                self._put("depth_camera_info", CAMERA_INFO, t, dinfo)
        if fr.depth is not None and fr.depth.dtype == np.uint16 and fr.depth_scale != self._last_scale:
            scale = types["std_msgs/msg/Float64"](data=float(fr.depth_scale))
            self._put("depth_scale", "std_msgs/msg/Float64", t, scale)
            self._last_scale = fr.depth_scale
        self._image("color", t, self.frame_id, color)
        if depth is not None:
            self._image("depth", t, self.depth_frame_id, depth)
        if self.write_meta:
            rec: dict[str, Any] = {"timestamp_ns": t, "index": int(fr.index), "meta": _json_safe(dict(fr.meta))}
            if fr.ground_truth is not None:
                rec["ground_truth"] = _json_safe(dict(fr.ground_truth))
            self._put("meta", STRING, t, types[STRING](data=json.dumps(rec, separators=(",", ":"))))
        self._seq += 1

    def _drain(self, keep: int) -> None:
        while len(self._pending) > keep:
            fr, t, fut = self._pending.popleft()
            try:
                encoded = fut.result() if fut is not None else self._enc.encode(fr)
            except ValueError as err:
                msg = f"write_bag frame {fr.index} (t={t} ns): {err}"
                raise SinkError(msg) from err
            self._emit(fr, t, encoded)

    # -- the writer's calls ---------------------------------------------------------------------------
    def write_all(self, frames: Iterable[Frame]) -> int:
        """:meth:`write` every frame of ``frames``; returns :attr:`count`."""
        for fr in frames:
            self.write(fr)
        return self.count

    def write(self, fr: Frame) -> None:
        """Add one frame (its images are encoded on the worker threads; written in order)."""
        try:
            if self._offset is None:
                self._offset = 0 if self.start_time_ns is None else int(self.start_time_ns) - int(fr.timestamp_ns)
            t = int(fr.timestamp_ns) + self._offset
            if t < 0 or (self._ros1 and t >= 2**32 * 1_000_000_000):
                msg = f"write_bag frame {self.count}: timestamp_ns {t} is outside the bag's time range"
                raise SinkError(msg)
            if self._last_t is not None and t <= self._last_t:
                msg = (
                    f"write_bag frame {self.count}: timestamp_ns {t} is not after the previous frame's {self._last_t}; "
                    "bags pair colour and depth by time, so timestamps must increase"
                )
                raise SinkError(msg)
            self._last_t = t
            fut = self._pool.submit(self._enc.encode, fr) if self._pool is not None else None
            self._pending.append((fr, t, fut))
            self.count += 1
            self._drain(2 * self._workers)
        except BaseException as err:
            self._fail(err)

    def close(self) -> None:
        """Write what is pending and finish the bag (idempotent)."""
        if self._done:
            return
        try:
            self._drain(0)
            if self._pool is not None:
                self._pool.shutdown(wait=True)
            self._writer.close()
        except BaseException as err:
            self._fail(err)
        self._done = True
        tmpdir = self._tmpdir
        if tmpdir is not None:
            suffix = ".mcap" if self.fmt == "mcap" else ".db3"
            files = list(self._bagdir.glob(f"*{suffix}"))
            if len(files) != 1:
                shutil.rmtree(tmpdir, ignore_errors=True)
                msg = f"{self.path}: expected one {suffix} storage file from the writer, found {len(files)}"
                raise SinkError(msg)
            files[0].replace(self.path)
            shutil.rmtree(tmpdir, ignore_errors=True)

    def abort(self) -> None:
        """Stop without finishing: close what is open and remove the temporary files (idempotent)."""
        if self._done:
            return
        self._done = True
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        with contextlib.suppress(Exception):
            self._writer.close()
        _close_files(self._writer)  # a close that failed half-way (a full disk) leaves the storage file open
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)

    def _fail(self, err: BaseException) -> None:
        self.abort()
        if isinstance(err, SinkError | KeyboardInterrupt):
            raise err
        if isinstance(err, Exception):
            msg = f"{self.path}: could not write the bag: {err}"
            raise SinkError(msg) from err
        raise err

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if exc is None:
            self.close()
        else:
            self._fail(exc)


def _close_files(writer: Any) -> None:
    """Close the files a rosbags writer still holds after a failed ``close()`` (no ResourceWarning, no leaked
    descriptor): its ROS 2 storage plugin's ``abort()``, and the ``bio`` of a ROS 1 writer or of the storage."""
    storage = getattr(writer, "storage", None)
    if storage is not None:
        with contextlib.suppress(Exception):
            storage.abort()
    for owner in (writer, storage):
        bio = getattr(owner, "bio", None)
        if bio is not None and hasattr(bio, "close"):
            with contextlib.suppress(Exception):
                bio.close()


def write_bag(path: str | Path, frames: Iterable[Frame], **options: Any) -> int:
    """Write ``frames`` to a bag with a :class:`BagWriter` (``options``: its keyword arguments); returns the
    number of frames written. An option :class:`BagWriter` does not take is a :class:`SinkError` naming it."""
    unknown = sorted(set(options) - set(inspect.signature(BagWriter).parameters) - {"path"})
    if unknown:
        known = [p for p in inspect.signature(BagWriter).parameters if p != "path"]
        msg = f"write_bag: unknown option(s) {unknown}; expected some of {known}"
        raise SinkError(msg)
    with BagWriter(path, **options) as writer:
        return writer.write_all(frames)
