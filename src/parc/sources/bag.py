"""ROS bags in and out: ROS 1 ``.bag``, ROS 2 SQLite ``.db3`` and MCAP (files or bag folders), via ``rosbags``.

Reading (:class:`BagSource`)
    Colour and depth topics are found automatically (by message type, image encoding and topic name; the
    RealSense driver's and ``realsense-viewer``'s layouts included), or named with ``color_topic=`` /
    ``depth_topic=``. Colour frames drive the output; each is paired with the depth image whose stamp is
    nearest, within ``sync_tolerance_ms``. ``sensor_msgs/Image`` (``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``,
    ``mono8``, ``mono16``, ``16UC1``, ``32FC1``, ``yuv422``/``uyvy``, ``yuyv``, Bayer), ``CompressedImage``
    (JPEG/PNG) and ``compressedDepth`` (PNG, 16UC1 and 32FC1) are decoded. Intrinsics come from the colour
    stream's ``CameraInfo``; depth scale from a ``*depth_scale`` Float topic, RealSense's ``Depth Units`` option
    or the ROS convention (16-bit depth in millimetres). A truncated or corrupt bag is read as far as it goes
    (MCAP and ROS 1 files are scanned record by record when their index is missing) and what was lost is
    listed in :attr:`BagSource.skipped`.

Writing (:func:`write_bag`)
    Frames become ``sensor_msgs/Image`` messages (colour ``bgr8``; depth ``16UC1`` or ``32FC1``), plus
    ``CameraInfo`` when the frame has intrinsics, a ``std_msgs/Float64`` depth-scale topic and a
    ``std_msgs/String`` JSON topic carrying each frame's index and ``meta``, so that reading the bag back gives
    the same frames bit for bit.
"""

from __future__ import annotations

import bz2
import contextlib
import json
import math
import mmap
import shutil
import struct
import tempfile
from collections import deque
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from parc.errors import SinkError, SourceError, require
from parc.perception.types import CameraIntrinsics, Frame

__all__ = [
    "DEFAULT_TOPICS",
    "BagSource",
    "compressed_depth_to_array",
    "compressed_image_to_bgr",
    "image_msg_to_array",
    "write_bag",
]

BagFormat = Literal["mcap", "sqlite3", "ros1"]

DEFAULT_TOPICS: dict[str, str] = {
    "color": "/camera/color/image_raw",
    "depth": "/camera/aligned_depth_to_color/image_raw",
    "camera_info": "/camera/color/camera_info",
    "depth_scale": "/camera/aligned_depth_to_color/depth_scale",
    "meta": "/parc/frame_meta",
}

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
FLOATS = ("std_msgs/msg/Float32", "std_msgs/msg/Float64")
STRING = "std_msgs/msg/String"

_COLOR_ENCODINGS = {
    "rgb8",
    "bgr8",
    "rgba8",
    "bgra8",
    "mono8",
    "8uc1",
    "8uc3",
    "8uc4",
    "yuv422",
    "uyvy",
    "yuyv",
    "yuv422_yuy2",
    "bayer_rggb8",
    "bayer_bggr8",
    "bayer_gbrg8",
    "bayer_grbg8",
}
_DEPTH_ENCODINGS = {"16uc1", "mono16", "32fc1", "64fc1", "16sc1"}


# ---------------------------------------------------------------------------------------------------------------
# message → array conversion (pure functions on duck-typed messages; used by the bag and the ROS 2 sources)


def _as_bytes(data: Any) -> npt.NDArray[np.uint8]:
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1)
    return np.frombuffer(bytes(data), dtype=np.uint8)


def image_msg_to_array(msg: Any, *, where: str = "image") -> tuple[str, npt.NDArray[Any]]:
    """Decode a ``sensor_msgs/Image``-like message into ``("color", H×W×3 BGR uint8)`` or ``("depth", H×W)``.

    Depth stays ``uint16`` for ``16UC1``/``mono16`` and becomes ``float32`` metres for ``32FC1``/``64FC1``.

    >>> from types import SimpleNamespace as M
    >>> kind, a = image_msg_to_array(M(height=1, width=2, encoding="rgb8", is_bigendian=0, step=6,
    ...                                data=bytes([1, 2, 3, 4, 5, 6])))
    >>> kind, a.tolist()
    ('color', [[[3, 2, 1], [6, 5, 4]]])
    """
    h, w = int(msg.height), int(msg.width)
    enc = str(msg.encoding).lower()
    step = int(msg.step)
    raw = _as_bytes(msg.data)
    if h <= 0 or w <= 0:
        msg_ = f"{where}: expected a non-empty image, found {w}×{h}"
        raise SourceError(msg_)
    if step * h > raw.size:
        msg_ = f"{where}: expected {step * h} bytes of data ({h} rows of {step}), found {raw.size}"
        raise SourceError(msg_)
    rows = raw[: step * h].reshape(h, step)
    big = bool(int(getattr(msg, "is_bigendian", 0)))

    def plane(dtype: Any, channels: int) -> npt.NDArray[Any]:
        dt = np.dtype(dtype).newbyteorder(">" if big else "<")
        nbytes = w * channels * dt.itemsize
        if nbytes > step:
            m = f"{where}: encoding {msg.encoding!r} needs {nbytes} bytes per row, step is {step}"
            raise SourceError(m)
        a = (
            np.ascontiguousarray(rows[:, :nbytes]).view(dt).reshape(h, w, channels)
            if channels > 1
            else (np.ascontiguousarray(rows[:, :nbytes]).view(dt).reshape(h, w))
        )
        out: npt.NDArray[Any] = a.astype(np.dtype(dtype).newbyteorder("="), copy=False)
        return out

    cv2: Any
    if enc in ("bgr8", "8uc3"):
        return "color", np.ascontiguousarray(plane(np.uint8, 3))
    if enc == "rgb8":
        return "color", np.ascontiguousarray(plane(np.uint8, 3)[:, :, ::-1])
    if enc in ("bgra8", "8uc4"):
        return "color", np.ascontiguousarray(plane(np.uint8, 4)[:, :, :3])
    if enc == "rgba8":
        return "color", np.ascontiguousarray(plane(np.uint8, 4)[:, :, 2::-1])
    if enc in ("mono8", "8uc1"):
        g = plane(np.uint8, 1)
        return "color", np.ascontiguousarray(np.repeat(g[:, :, None], 3, axis=2))
    if enc in ("16uc1", "mono16"):
        return "depth", np.ascontiguousarray(plane(np.uint16, 1))
    if enc == "16sc1":
        return "depth", np.ascontiguousarray(np.clip(plane(np.int16, 1), 0, None).astype(np.uint16))
    if enc == "32fc1":
        return "depth", np.ascontiguousarray(plane(np.float32, 1))
    if enc == "64fc1":
        return "depth", np.ascontiguousarray(plane(np.float64, 1).astype(np.float32))
    if enc in ("yuv422", "uyvy", "yuyv", "yuv422_yuy2"):
        cv2 = require("cv2", "vision")
        two = np.ascontiguousarray(rows[:, : w * 2]).reshape(h, w, 2)
        code = cv2.COLOR_YUV2BGR_UYVY if enc in ("yuv422", "uyvy") else cv2.COLOR_YUV2BGR_YUY2
        return "color", np.ascontiguousarray(cv2.cvtColor(two, code))
    if enc.startswith("bayer_") and enc.endswith("8"):
        cv2 = require("cv2", "vision")
        # OpenCV names Bayer patterns by the second row; ROS by the first
        codes = {
            "rggb": cv2.COLOR_BayerBG2BGR,
            "bggr": cv2.COLOR_BayerRG2BGR,
            "gbrg": cv2.COLOR_BayerGR2BGR,
            "grbg": cv2.COLOR_BayerGB2BGR,
        }
        return "color", np.ascontiguousarray(cv2.cvtColor(plane(np.uint8, 1), codes[enc[6:10]]))
    known = sorted(_COLOR_ENCODINGS | _DEPTH_ENCODINGS)
    m = f"{where}: unsupported image encoding {msg.encoding!r}; expected one of {', '.join(known)}"
    raise SourceError(m)


def compressed_image_to_bgr(msg: Any, *, where: str = "image") -> npt.NDArray[np.uint8]:
    """Decode a ``sensor_msgs/CompressedImage`` (JPEG or PNG) into H×W×3 BGR ``uint8``."""
    cv2: Any = require("cv2", "vision")
    buf = _as_bytes(msg.data)
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if img is None:
        m = f"{where}: could not decode the compressed image (format {getattr(msg, 'format', '?')!r}, {buf.size} bytes)"
        raise SourceError(m)
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.shape[2] == 4:
        img = img[:, :, :3]
    if img.dtype != np.uint8:
        img = (img / 257).astype(np.uint8) if img.dtype == np.uint16 else img.astype(np.uint8)
    fmt = str(getattr(msg, "format", "")).lower()
    # image_transport writes "rgb8; jpeg compressed bgr8": the compressed payload is BGR either way
    if fmt.startswith("rgb") and "compressed bgr" not in fmt and "jpeg" not in fmt and "png" not in fmt:
        img = img[:, :, ::-1]
    return np.ascontiguousarray(img)


def compressed_depth_to_array(msg: Any, *, where: str = "depth") -> npt.NDArray[Any]:
    """Decode an image_transport ``compressedDepth`` message (12-byte header + PNG) into depth.

    ``16UC1`` gives ``uint16`` raw units; ``32FC1`` (stored as quantised inverse depth) gives ``float32`` metres.
    """
    cv2: Any = require("cv2", "vision")
    buf = _as_bytes(msg.data)
    fmt = str(getattr(msg, "format", "")).lower()
    header = 12
    if buf.size < header + 8:
        m = f"{where}: compressedDepth payload too short ({buf.size} bytes)"
        raise SourceError(m)
    _, qa, qb = struct.unpack("<iff", buf[:header].tobytes())
    png = buf[header:]
    if png[:4].tobytes() != b"\x89PNG":  # some encoders omit the header
        png, qa, qb = buf, 0.0, 0.0
    img = cv2.imdecode(png, cv2.IMREAD_UNCHANGED)
    if img is None:
        m = f"{where}: could not decode the compressedDepth PNG (format {fmt!r})"
        raise SourceError(m)
    if fmt.startswith("32fc1"):
        inv = img.astype(np.float32)
        out = np.zeros(inv.shape, np.float32)
        ok = inv > 0
        out[ok] = np.float32(qa) / (inv[ok] - np.float32(qb))
        return out
    return np.ascontiguousarray(img.astype(np.uint16, copy=False))


def _stamp_ns(msg: Any) -> int:
    hdr = getattr(msg, "header", None)
    if hdr is None:
        return 0
    st = hdr.stamp
    sec = getattr(st, "sec", getattr(st, "secs", 0))
    nsec = getattr(st, "nanosec", getattr(st, "nsecs", 0))
    return int(sec) * 1_000_000_000 + int(nsec)


def _intrinsics_from_info(msg: Any) -> CameraIntrinsics | None:
    k = getattr(msg, "k", None)
    if k is None:
        k = getattr(msg, "K", None)
    if k is None:
        return None
    k = np.asarray(k, dtype=np.float64).reshape(-1)
    if k.size < 9 or not k[0] > 0:
        return None
    return CameraIntrinsics(int(msg.width), int(msg.height), float(k[0]), float(k[4]), float(k[2]), float(k[5]))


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


# ---------------------------------------------------------------------------------------------------------------
# readers: rosbags' AnyReader, or a record-by-record salvage scan for damaged MCAP / ROS 1 files


@dataclass
class _Topic:
    name: str
    msgtype: str
    count: int


class _Reader:
    """What BagSource needs from a bag: topics, and the messages of some topics in time order."""

    topics: dict[str, _Topic]
    notes: list[str]

    def first(self, topic: str) -> Any | None:
        for _, _, msg in self.messages({topic}):
            return msg
        return None

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        pass


class _AnyReader(_Reader):
    def __init__(self, path: Path) -> None:
        hl: Any = require("rosbags.highlevel", "ros")
        ts: Any = require("rosbags.typesys", "ros")
        self.path = path
        self.notes = []
        self._reader = hl.AnyReader([path], default_typestore=ts.get_typestore(ts.Stores.ROS2_HUMBLE))
        self._reader.open()
        self.topics = {
            name: _Topic(name, str(info.msgtype), int(info.msgcount)) for name, info in self._reader.topics.items()
        }

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        conns = [c for c in self._reader.connections if c.topic in topics]
        if not conns:
            return
        gen = self._reader.messages(connections=conns)
        while True:
            try:
                con, t, raw = next(gen)
            except StopIteration:
                return
            except Exception as err:  # corrupt chunk / page: keep what was read
                self.notes.append(f"{self.path}: stopped reading at a damaged part of the bag: {err}")
                return
            try:
                msg = self._reader.deserialize(raw, con.msgtype)
            except Exception as err:
                self.notes.append(f"{self.path}: {con.topic} message at t={t} ns could not be decoded: {err}")
                continue
            yield con.topic, int(t), msg

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._reader.close()


def _partial_decompress(name: str, data: bytes) -> bytes:
    """As much of a cut-off compressed block as can be decoded."""
    name = name.lower()
    if name in ("", "none"):
        return data
    if name == "lz4":
        lz4f: Any = require("lz4.frame", "ros")
        return bytes(lz4f.LZ4FrameDecompressor().decompress(data))
    if name == "bz2":
        return bz2.BZ2Decompressor().decompress(data)
    if name == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            zstd = require("backports.zstd", "ros")
        return bytes(zstd.ZstdDecompressor().decompress(data))
    return b""


class _Truncated(Exception):
    pass


def _ros1_fields(raw: bytes | memoryview) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    p = 0
    while p + 4 <= len(raw):
        (n,) = struct.unpack_from("<I", raw, p)
        item = bytes(raw[p + 4 : p + 4 + n])
        key, _, value = item.partition(b"=")
        out[key.decode("utf-8", "replace")] = value
        p += 4 + n
    return out


class _SalvageReader(_Reader):
    """Sequential scan of an MCAP or ROS 1 file that trusts neither its index nor its summary.

    The scan keeps only offsets (the file is memory-mapped; chunks are decompressed again when read, the
    last few kept in a small cache), so a damaged multi-gigabyte recording does not need that much memory.
    """

    def __init__(self, path: Path, kind: Literal["mcap", "ros1"], why: str) -> None:
        ts: Any = require("rosbags.typesys", "ros")
        self.path = path
        self.kind = kind
        self.notes = [f"{path}: index unreadable ({why}); scanned the file record by record"]
        # (topic, time, chunk id or -1 for the file itself, offset, length)
        self._records: list[tuple[str, int, int, int, int]] = []
        self._chunks: list[tuple[int, int, str]] = []  # (offset in file, compressed length, compression)
        self._cache: dict[int, bytes] = {}
        self._types: dict[str, str] = {}  # topic -> msgtype
        self._typestore = ts.get_typestore(ts.Stores.EMPTY)
        self._fallback = ts.get_typestore(ts.Stores.ROS2_HUMBLE if kind == "mcap" else ts.Stores.ROS1_NOETIC)
        self._defs: dict[str, tuple[str, str]] = {}  # msgtype -> (format, text)
        self._fh = path.open("rb")
        try:
            self._map: Any = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:  # empty file
            self._map = b""
        try:
            if kind == "mcap":
                self._scan_mcap()
            else:
                self._scan_ros1()
        except _Truncated as err:
            self.notes.append(f"{path}: {err}")
        except BaseException:
            self.close()
            raise
        self._register()
        counts: dict[str, int] = {}
        for rec in self._records:
            counts[rec[0]] = counts.get(rec[0], 0) + 1
        self.topics = {t: _Topic(t, self._types[t], counts.get(t, 0)) for t in self._types}
        self._records.sort(key=lambda r: r[1])

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if not isinstance(self._map, bytes):
                self._map.close()
        with contextlib.suppress(Exception):
            self._fh.close()

    def _register(self) -> None:
        ts: Any = require("rosbags.typesys", "ros")
        types: dict[str, Any] = {}
        for msgtype, (fmt, text) in self._defs.items():
            try:
                if fmt == "idl":
                    types.update(ts.get_types_from_idl(text))
                else:
                    types.update(ts.get_types_from_msg(text, msgtype))
            except Exception as err:
                self.notes.append(f"{self.path}: definition of {msgtype} unreadable ({err}); using the default one")
        with contextlib.suppress(Exception):
            self._typestore.register(types)

    def _deserialize(self, raw: bytes, msgtype: str) -> Any:
        for store in (self._typestore, self._fallback):
            if msgtype in store.types:
                if self.kind == "mcap":
                    return store.deserialize_cdr(raw, msgtype)
                return store.deserialize_ros1(raw, msgtype)
        msg = f"no definition for message type {msgtype}"
        raise SourceError(msg)

    def _chunk(self, cid: int) -> bytes:
        got = self._cache.get(cid)
        if got is None:
            off, length, comp = self._chunks[cid]
            got = _partial_decompress(comp, bytes(self._map[off : off + length]))
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[cid] = got
        return got

    def _payload(self, cid: int, off: int, length: int) -> bytes:
        if cid < 0:
            return bytes(self._map[off : off + length])
        return self._chunk(cid)[off : off + length]

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        for topic, t, cid, off, length in self._records:
            if topic not in topics:
                continue
            try:
                msg = self._deserialize(self._payload(cid, off, length), self._types[topic])
            except Exception as err:
                self.notes.append(f"{self.path}: {topic} message at t={t} ns could not be decoded: {err}")
                continue
            yield topic, t, msg

    # -- MCAP ----------------------------------------------------------------------------------------------
    def _scan_mcap(self) -> None:
        data = self._map
        if bytes(data[:8]) != b"\x89MCAP0\r\n":
            msg = "not an MCAP file (bad magic)"
            raise SourceError(msg)
        schemas: dict[int, tuple[str, str, str]] = {}
        channels: dict[int, tuple[str, int]] = {}
        self._mcap_records(data, 8, len(data), -1, schemas, channels)

    def _mcap_records(
        self,
        data: Any,
        pos: int,
        end: int,
        cid_now: int,
        schemas: dict[int, tuple[str, str, str]],
        channels: dict[int, tuple[str, int]],
    ) -> None:
        top = cid_now < 0

        def string(p: int) -> tuple[str, int]:
            (n,) = struct.unpack_from("<I", data, p)
            return bytes(data[p + 4 : p + 4 + n]).decode("utf-8", "replace"), p + 4 + n

        while pos + 9 <= end:
            op = data[pos]
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            body = pos + 9
            if body + length > end:
                where = "file" if top else "chunk"
                msg = f"truncated {where}: record at byte {pos} (opcode 0x{op:02x}) is cut off; the rest is lost"
                if op == 0x06 and top:  # a cut chunk: read what its first part still holds
                    with contextlib.suppress(Exception):
                        comp, p = string(body + 28)
                        self._mcap_chunk(p + 8, end - (p + 8), comp, schemas, channels)
                raise _Truncated(msg)
            try:
                if op == 0x03:  # Schema
                    (sid,) = struct.unpack_from("<H", data, body)
                    name, p = string(body + 2)
                    enc, p = string(p)
                    (n,) = struct.unpack_from("<I", data, p)
                    schemas[sid] = (name, enc, bytes(data[p + 4 : p + 4 + n]).decode("utf-8", "replace"))
                elif op == 0x04:  # Channel
                    chan, sid = struct.unpack_from("<HH", data, body)
                    topic, _ = string(body + 4)
                    channels[chan] = (topic, sid)
                    if sid in schemas:
                        name, enc, text = schemas[sid]
                        self._types[topic] = name
                        self._defs.setdefault(name, ("idl" if "idl" in enc else "msg", text))
                elif op == 0x05:  # Message
                    chan, _seq, log_time = struct.unpack_from("<HIQ", data, body)
                    if chan in channels:
                        self._records.append((channels[chan][0], int(log_time), cid_now, body + 22, length - 22))
                elif op == 0x06 and top:  # Chunk
                    comp, p = string(body + 28)
                    (clen,) = struct.unpack_from("<Q", data, p)
                    self._mcap_chunk(p + 8, clen, comp, schemas, channels)
                elif op in (0x0F, 0x02):  # DataEnd, Footer
                    return
            except (struct.error, SourceError, OSError, ValueError) as err:
                self.notes.append(f"{self.path}: record at byte {pos} (opcode 0x{op:02x}) is corrupt: {err}")
            pos = body + length

    def _mcap_chunk(
        self,
        off: int,
        length: int,
        comp: str,
        schemas: dict[int, tuple[str, str, str]],
        channels: dict[int, tuple[str, int]],
    ) -> None:
        cid = len(self._chunks)
        self._chunks.append((off, length, comp))
        try:
            inner = self._chunk(cid)
        except Exception as err:
            self.notes.append(f"{self.path}: chunk at byte {off} could not be decompressed ({err}); skipped")
            return
        try:
            self._mcap_records(inner, 0, len(inner), cid, schemas, channels)
        except _Truncated as err:
            self.notes.append(f"{self.path}: chunk at byte {off}: {err}")
        finally:
            self._cache.pop(cid, None)

    # -- ROS 1 ---------------------------------------------------------------------------------------------
    def _scan_ros1(self) -> None:
        data = self._map
        magic = b"#ROSBAG V2.0\n"
        if bytes(data[: len(magic)]) != magic:
            msg = "not a ROS 1 bag (expected '#ROSBAG V2.0')"
            raise SourceError(msg)
        conns: dict[int, str] = {}
        self._ros1_records(data, len(magic), len(data), -1, conns)

    def _ros1_records(self, data: Any, pos: int, end: int, cid_now: int, conns: dict[int, str]) -> None:
        top = cid_now < 0
        where = "file" if top else "chunk"
        while pos < end:
            start = pos
            if pos + 4 > end:
                msg = f"truncated {where}: record at byte {start} is cut off; the rest is lost"
                raise _Truncated(msg)
            (hlen,) = struct.unpack_from("<I", data, pos)
            if pos + 4 + hlen + 4 > end:
                msg = f"truncated {where}: record at byte {start} is cut off (header); the rest is lost"
                raise _Truncated(msg)
            header = _ros1_fields(data[pos + 4 : pos + 4 + hlen])
            (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
            dpos = pos + 8 + hlen
            op = header.get("op", b"\x00")[:1]
            if dpos + dlen > end:
                msg = (
                    f"truncated {where}: record at byte {start} is cut off (needed {dlen} bytes of data, found "
                    f"{end - dpos}); the rest is lost"
                )
                if top and op == b"\x05":  # a cut chunk: read what its first part still holds
                    with contextlib.suppress(Exception):
                        self._ros1_chunk(dpos, end - dpos, header, conns)
                raise _Truncated(msg)
            pos = dpos + dlen
            try:
                if op == b"\x05" and top:  # chunk
                    self._ros1_chunk(dpos, dlen, header, conns)
                elif op == b"\x07":  # connection
                    (cid,) = struct.unpack("<I", header["conn"])
                    topic = _normalize_topic(header["topic"].decode())
                    fields = _ros1_fields(data[dpos : dpos + dlen])
                    msgtype = _normalize_msgtype(fields["type"].decode())
                    conns[cid] = topic
                    self._types[topic] = msgtype
                    self._defs.setdefault(msgtype, ("msg", fields.get("message_definition", b"").decode()))
                elif op == b"\x02":  # message data
                    (cid,) = struct.unpack("<I", header["conn"])
                    sec, nsec = struct.unpack("<II", header["time"])
                    if cid in conns:
                        self._records.append((conns[cid], sec * 1_000_000_000 + nsec, cid_now, dpos, dlen))
            except (KeyError, struct.error, UnicodeDecodeError) as err:
                self.notes.append(f"{self.path}: record at byte {start} is corrupt ({err}); skipped")

    def _ros1_chunk(self, off: int, length: int, header: dict[str, bytes], conns: dict[int, str]) -> None:
        cid = len(self._chunks)
        self._chunks.append((off, length, header.get("compression", b"none").decode()))
        try:
            inner = self._chunk(cid)
        except Exception as err:
            self.notes.append(f"{self.path}: chunk at byte {off} could not be decompressed ({err}); skipped")
            return
        try:
            self._ros1_records(inner, 0, len(inner), cid, conns)
        except _Truncated as err:
            self.notes.append(f"{self.path}: chunk at byte {off}: {err}")
        finally:
            self._cache.pop(cid, None)


def _normalize_topic(name: str) -> str:
    return ("/" if name.startswith("/") else "") + "/".join(x for x in name.split("/") if x)


def _normalize_msgtype(name: str) -> str:
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else name


def _open_reader(path: Path) -> _Reader:
    try:
        return _AnyReader(path)
    except ImportError:
        raise
    except Exception as err:
        first = err
    kind: Literal["mcap", "ros1"] | None = None
    target = path
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if files:
            kind, target = "mcap", files[0]
    elif path.suffix == ".mcap":
        kind = "mcap"
    elif path.suffix == ".bag":
        kind = "ros1"
    if kind is None:
        msg = f"{path}: cannot read this bag: {first}"
        raise SourceError(msg) from first
    try:
        return _SalvageReader(target, kind, str(first))
    except SourceError as err:
        msg = f"{path}: cannot read this bag: {first} (and a record-by-record scan failed: {err})"
        raise SourceError(msg) from first
    except Exception as err:
        msg = f"{path}: cannot read this bag: {first} (and a record-by-record scan failed: {err})"
        raise SourceError(msg) from err


# ---------------------------------------------------------------------------------------------------------------
# topic choice


def _image_kind(reader: _Reader, topic: _Topic) -> str | None:
    """'color', 'depth' or None for an image topic (by its first message, else by its name)."""
    name = topic.name.lower()
    if topic.msgtype == COMPRESSED:
        if "compresseddepth" in name:
            return "depth"
        try:
            first = reader.first(topic.name)
        except Exception:
            first = None
        fmt = str(getattr(first, "format", "")).lower()
        if "compresseddepth" in fmt:
            return "depth"
        return "depth" if "depth" in name and not fmt.startswith(("rgb", "bgr")) else "color"
    if topic.msgtype != IMAGE:
        return None
    try:
        first = reader.first(topic.name)
    except Exception:
        first = None
    enc = str(getattr(first, "encoding", "")).lower()
    if enc in _DEPTH_ENCODINGS:
        return "depth"
    if enc in _COLOR_ENCODINGS:
        return "color"
    return "depth" if "depth" in name else "color"


def _score(name: str, kind: str) -> int:
    n = name.lower()
    s = 0
    if kind == "color":
        s += 10 * any(k in n for k in ("color", "colour", "rgb"))
        s -= 20 * any(k in n for k in ("infra", "/ir", "fisheye", "depth", "confidence"))
        s += 2 * ("image_raw" in n or "image/data" in n)
        s -= 3 * ("rect" in n)
    else:
        s += 10 * ("depth" in n)
        s += 20 * ("aligned_depth_to_color" in n or "aligned_depth_to_colour" in n)
        s += 2 * ("image_raw" in n or "image/data" in n)
        s -= 20 * ("confidence" in n)
    s -= 1 * ("compressed" in n)  # raw wins over compressed when both exist
    return s


def _pick(reader: _Reader, kind: str) -> list[str]:
    cands = []
    for t in reader.topics.values():
        if t.msgtype in (IMAGE, COMPRESSED) and t.count > 0 and _image_kind(reader, t) == kind:
            cands.append(t.name)
    return sorted(cands, key=lambda n: (-_score(n, kind), n))


def _namespace(topic: str) -> str:
    for tail in (
        "/image_raw/compressedDepth",
        "/image_raw/compressed",
        "/image_raw",
        "/image/data",
        "/image_rect_raw",
        "/image_rect_color",
        "/image_rect",
        "/image_color",
        "/image",
        "/compressed",
    ):
        if topic.endswith(tail):
            return topic[: -len(tail)]
    return topic.rsplit("/", 1)[0]


def _sensor_prefix(topic: str) -> str:
    # realsense-viewer: /device_0/sensor_1/Color_0/image/data -> /device_0/sensor_1/Color_0
    ns = _namespace(topic)
    return ns


def _pick_info(reader: _Reader, image_topic: str) -> str | None:
    ns = _sensor_prefix(image_topic)
    infos = [t.name for t in reader.topics.values() if t.msgtype == CAMERA_INFO]
    if not infos:
        return None

    def common(a: str, b: str) -> int:
        n = 0
        for x, y in zip(a.split("/"), b.split("/"), strict=False):
            if x != y:
                break
            n += 1
        return n

    best = max(infos, key=lambda t: (common(t, ns), -len(t)))
    return best if common(best, ns) >= 2 else None


def _pick_scale(reader: _Reader, depth_topic: str | None) -> str | None:
    floats = [t.name for t in reader.topics.values() if t.msgtype in FLOATS]
    for t in floats:
        if t.lower().endswith("depth_scale") or t.lower().endswith("depth_scale/value"):
            return t
    for t in floats:
        if "depth units" in t.lower():
            return t
    return None


# ---------------------------------------------------------------------------------------------------------------
# the source


@dataclass
class _Pending:
    stamp: int
    msg: Any
    topic: str
    log_time: int


@dataclass
class _State:
    intrinsics: CameraIntrinsics | None = None
    depth_intrinsics: CameraIntrinsics | None = None
    depth_scale: float | None = None
    meta: dict[int, dict[str, Any]] = field(default_factory=dict)


class BagSource:
    """Frames from a ROS 1 ``.bag``, a ROS 2 ``.db3`` / ``.mcap`` file or a ROS 2 bag folder.

    >>> import numpy as np, tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> f = Frame(np.zeros((4, 6, 3), np.uint8), np.ones((4, 6), np.uint16), timestamp_ns=10**9)
    >>> write_bag(d / "run.mcap", [f])
    1
    >>> with BagSource(d / "run.mcap") as src:
    ...     [g.depth.sum() for g in src]
    [np.uint64(24)]
    """

    def __init__(
        self,
        path: str | Path,
        *,
        color_topic: str | None = None,
        depth_topic: str | None = None,
        camera_info_topic: str | None = None,
        sync_tolerance_ms: float = 20.0,
        depth_scale: float | None = None,
        unmatched: Literal["drop", "keep"] = "drop",
        use_header_stamp: bool = True,
        no_depth: bool = False,
    ) -> None:
        self.path = Path(path)
        self.name = f"bag:{self.path}"
        if not self.path.exists():
            msg = f"{self.path}: no such bag file or folder"
            raise SourceError(msg)
        self._opts = dict(color=color_topic, depth=depth_topic, info=camera_info_topic)
        self.tolerance_ns = int(sync_tolerance_ms * 1e6)
        self._scale_override = depth_scale
        if unmatched not in ("drop", "keep"):
            msg = f"BagSource unmatched: expected 'drop' or 'keep', found {unmatched!r}"
            raise SourceError(msg)
        self.unmatched = unmatched
        self.use_header_stamp = use_header_stamp
        self.no_depth = no_depth
        self._reader: _Reader | None = None
        self._skipped: list[str] = []
        self.color_topic: str | None = None
        self.depth_topic: str | None = None
        self.camera_info_topic: str | None = None
        self.depth_info_topic: str | None = None
        self.depth_scale_topic: str | None = None
        self.meta_topic: str | None = None
        self._length: int | None = None

    # -- protocol ------------------------------------------------------------------------------------------
    def __enter__(self) -> BagSource:
        self.open()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    @property
    def length(self) -> int | None:
        return self._length

    @property
    def skipped(self) -> list[str]:
        notes = list(self._reader.notes) if self._reader is not None else []
        return notes + self._skipped

    def topics(self) -> dict[str, tuple[str, int]]:
        """Every topic of the bag: name → (message type, message count)."""
        self._check_open()
        assert self._reader is not None
        return {t.name: (t.msgtype, t.count) for t in self._reader.topics.values()}

    def open(self) -> None:
        if self._reader is not None:
            return
        if not self.path.exists():
            msg = f"{self.path}: no such bag file or folder"
            raise SourceError(msg)
        self._reader = _open_reader(self.path)
        try:
            self._choose_topics()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()

    def _check_open(self) -> None:
        if self._reader is None:
            msg = f"{self.name}: the source is not open (use it in a with-block)"
            raise SourceError(msg)

    def _listing(self) -> str:
        assert self._reader is not None
        rows = [
            f"  {t.name}  [{t.msgtype}, {t.count} messages]"
            for t in sorted(self._reader.topics.values(), key=lambda t: t.name)
        ]
        return "\n".join(rows) if rows else "  (no topics)"

    def _choose_topics(self) -> None:
        r = self._reader
        assert r is not None
        for key in ("color", "depth", "info"):
            want = self._opts[key]
            if want is not None and want not in r.topics:
                msg = f"{self.path}: topic {want!r} ({key}) is not in the bag; available topics:\n{self._listing()}"
                raise SourceError(msg)
            if want is not None and key != "info" and r.topics[want].msgtype not in (IMAGE, COMPRESSED):
                msg = (
                    f"{self.path}: topic {want!r} has type {r.topics[want].msgtype}; expected {IMAGE} or "
                    f"{COMPRESSED}; available topics:\n{self._listing()}"
                )
                raise SourceError(msg)
        color = self._opts["color"] or next(iter(_pick(r, "color")), None)
        if color is None:
            msg = f"{self.path}: no colour image topic found (sensor_msgs/Image or CompressedImage); available topics:\n{self._listing()}"
            raise SourceError(msg)
        depth = None if self.no_depth else (self._opts["depth"] or next(iter(_pick(r, "depth")), None))
        self.color_topic, self.depth_topic = color, depth
        self.camera_info_topic = self._opts["info"] or _pick_info(r, color)
        self.depth_info_topic = _pick_info(r, depth) if depth else None
        if self.depth_info_topic == self.camera_info_topic:
            self.depth_info_topic = None
        self.depth_scale_topic = _pick_scale(r, depth)
        meta = DEFAULT_TOPICS["meta"]
        self.meta_topic = meta if meta in r.topics and r.topics[meta].msgtype == STRING else None
        self._length = r.topics[color].count

    # -- iteration -----------------------------------------------------------------------------------------
    def __iter__(self) -> Iterator[Frame]:
        self._check_open()
        r = self._reader
        assert r is not None and self.color_topic is not None
        self._skipped = []
        state = _State(depth_scale=self._scale_override)
        # settings read once, before the images, so the first frames get them
        for topic, kind in (
            (self.camera_info_topic, "info"),
            (self.depth_info_topic, "dinfo"),
            (self.depth_scale_topic, "scale"),
        ):
            if topic is None:
                continue
            with contextlib.suppress(Exception):
                first = r.first(topic)
                if first is not None:
                    self._setting(kind, first, state)
        wanted = {self.color_topic}
        if self.depth_topic:
            wanted.add(self.depth_topic)
        if self.meta_topic:
            wanted.add(self.meta_topic)
        colors: deque[_Pending] = deque()
        depths: deque[_Pending] = deque()
        last_depth = -(2**62)
        last_color = -(2**62)
        counters = {"unmatched": 0, "bad": 0}
        index = 0
        for topic, t, msg in r.messages(wanted):
            if topic == self.meta_topic:
                try:
                    d = json.loads(msg.data)
                    state.meta[int(d["timestamp_ns"])] = d
                except Exception as err:
                    self._skipped.append(f"{topic} at t={t}: unreadable frame metadata ({err})")
                continue
            stamp = _stamp_ns(msg) if self.use_header_stamp else 0
            if stamp == 0:
                stamp = t
            item = _Pending(stamp, msg, topic, t)
            if topic == self.color_topic:
                colors.append(item)
                last_color = max(last_color, stamp)
            else:
                depths.append(item)
                last_depth = max(last_depth, stamp)
            while colors:
                c = colors[0]
                if self.depth_topic:
                    ready = last_depth > c.stamp + self.tolerance_ns and last_color >= c.stamp
                else:
                    ready = last_color > c.stamp
                if not ready and len(colors) < 64:
                    break
                colors.popleft()
                frame = self._make(c, depths, state, index, counters)
                if frame is not None:
                    index += 1
                    yield frame
        while colors:
            frame = self._make(colors.popleft(), depths, state, index, counters)
            if frame is not None:
                index += 1
                yield frame
        if counters["unmatched"]:
            what = "skipped" if self.unmatched == "drop" else "yielded without depth"
            self._skipped.append(
                f"{counters['unmatched']} colour frame(s) on {self.color_topic} had no depth image on "
                f"{self.depth_topic} within {self.tolerance_ns / 1e6:g} ms ({what})"
            )

    def _setting(self, kind: str, msg: Any, state: _State) -> None:
        if kind == "info":
            state.intrinsics = _intrinsics_from_info(msg)
        elif kind == "dinfo":
            state.depth_intrinsics = _intrinsics_from_info(msg)
        elif kind == "scale" and self._scale_override is None:
            v = float(msg.data)
            if v > 0 and math.isfinite(v):
                state.depth_scale = v

    def _decode(self, item: _Pending) -> tuple[str, npt.NDArray[Any]]:
        where = f"{self.path}:{item.topic} t={item.log_time}"
        if hasattr(item.msg, "encoding"):
            return image_msg_to_array(item.msg, where=where)
        fmt = str(getattr(item.msg, "format", "")).lower()
        if "compresseddepth" in fmt or item.topic.lower().endswith("compresseddepth"):
            return "depth", compressed_depth_to_array(item.msg, where=where)
        return "color", compressed_image_to_bgr(item.msg, where=where)

    def _make(
        self, c: _Pending, depths: deque[_Pending], state: _State, index: int, counters: dict[str, int]
    ) -> Frame | None:
        # drop depth images too old for this or any later colour frame
        while depths and depths[0].stamp < c.stamp - self.tolerance_ns:
            depths.popleft()
        try:
            kind, color = self._decode(c)
        except SourceError as err:
            self._skipped.append(str(err))
            return None
        if kind != "color":
            self._skipped.append(f"{self.path}:{c.topic}: holds depth images, not colour; pick color_topic=")
            return None
        depth: npt.NDArray[Any] | None = None
        if self.depth_topic:
            best = None
            for d in depths:
                gap = abs(d.stamp - c.stamp)
                if gap <= self.tolerance_ns and (best is None or gap < abs(best.stamp - c.stamp)):
                    best = d
            if best is None:
                counters["unmatched"] += 1
                if self.unmatched == "drop":
                    return None
            else:
                try:
                    _, depth = self._decode(best)
                except SourceError as err:
                    self._skipped.append(str(err))
                    return None
                depth = self._fit_depth(depth, color, state)
        meta_rec = state.meta.get(c.stamp)
        meta: dict[str, Any] = {"topic": c.topic, "log_time_ns": c.log_time}
        if meta_rec is not None:
            meta = dict(meta_rec.get("meta", {}))
            index = int(meta_rec.get("index", index))
        scale = state.depth_scale if state.depth_scale is not None else 0.001
        try:
            return Frame(
                color,
                depth,
                timestamp_ns=c.stamp,
                index=index,
                depth_scale=scale,
                intrinsics=state.intrinsics,
                meta=meta,
            )
        except Exception as err:
            self._skipped.append(f"{self.path}:{c.topic} t={c.log_time}: {err}")
            return None

    def _fit_depth(self, depth: npt.NDArray[Any], color: npt.NDArray[np.uint8], state: _State) -> npt.NDArray[Any]:
        h, w = color.shape[:2]
        if depth.shape == (h, w):
            return depth
        note = f"depth {depth.shape[1]}×{depth.shape[0]} differs from colour {w}×{h}"
        if state.depth_intrinsics is not None and state.intrinsics is not None:
            if not any(note in s for s in self._skipped):
                self._skipped.append(f"{note}: reprojected into the colour camera (no extrinsics: identity)")
            return align_depth_to_color(
                depth, state.depth_intrinsics, state.intrinsics, depth_scale=state.depth_scale or 0.001
            )
        cv2: Any = require("cv2", "vision")
        if not any(note in s for s in self._skipped):
            self._skipped.append(f"{note}: resized (nearest) without calibration — not a true alignment")
        return np.ascontiguousarray(cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST))


# ---------------------------------------------------------------------------------------------------------------
# writer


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
    if hasattr(x, "__dataclass_fields__"):
        import dataclasses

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
            h, w = fr.color.shape[:2]
            if fr.intrinsics is not None and fr.intrinsics != last_intr:
                k = fr.intrinsics
                kmat = np.array([k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1], np.float64)
                pmat = np.array([k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0], np.float64)
                eye = np.eye(3).reshape(-1)
                kw: dict[str, Any] = (
                    {"D": np.zeros(5), "K": kmat, "R": eye, "P": pmat}
                    if ros1
                    else {"d": np.zeros(5), "k": kmat, "r": eye, "p": pmat}
                )
                roi = ts.types["sensor_msgs/msg/RegionOfInterest"](
                    x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
                )
                info = info_t(
                    header=header(t),
                    height=k.height,
                    width=k.width,
                    distortion_model="plumb_bob",
                    binning_x=0,
                    binning_y=0,
                    roi=roi,
                    **kw,
                )
                put("camera_info", CAMERA_INFO, t, info)
                last_intr = k
            if fr.depth is not None and fr.depth.dtype == np.uint16 and fr.depth_scale != last_scale:
                put("depth_scale", "std_msgs/msg/Float64", t, float64_t(data=float(fr.depth_scale)))
                last_scale = fr.depth_scale
            color = np.ascontiguousarray(fr.color)
            put(
                "color",
                IMAGE,
                t,
                image_t(
                    header=header(t),
                    height=h,
                    width=w,
                    encoding="bgr8",
                    is_bigendian=0,
                    step=w * 3,
                    data=color.reshape(-1).view(np.uint8),
                ),
            )
            if fr.depth is not None:
                d = fr.depth
                if d.dtype == np.uint16:
                    enc, arr = "16UC1", np.ascontiguousarray(d, dtype="<u2")
                else:
                    enc, arr = "32FC1", np.ascontiguousarray(d, dtype="<f4")
                put(
                    "depth",
                    IMAGE,
                    t,
                    image_t(
                        header=header(t),
                        height=h,
                        width=w,
                        encoding=enc,
                        is_bigendian=0,
                        step=w * arr.itemsize,
                        data=arr.reshape(-1).view(np.uint8),
                    ),
                )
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
