"""Image messages ⇄ arrays: ``sensor_msgs/Image``, ``CompressedImage`` and image_transport's ``compressedDepth``.

Pure functions on duck-typed messages (rosbags' dataclasses, cyclonedds' IDL structs or anything with the same
fields), used by the bag and ROS 2 sources and by the bag writer and ROS 2 publisher.

Decoding gives ``("color", H×W×3 BGR uint8)`` or ``("depth", H×W)``: depth stays ``uint16`` for
``16UC1``/``mono16`` and becomes ``float32`` metres for ``32FC1``/``64FC1``. Encoding: :func:`image_fields`
gives the fields of a raw ``Image`` (colour ``bgr8``, depth ``16UC1`` or ``32FC1``); :func:`compress_color`
and :func:`compress_depth` give those of a ``CompressedImage`` as image_transport's ``compressed`` (JPEG or PNG,
format ``bgr8; jpeg compressed bgr8``) and ``compressedDepth`` (format ``16UC1; compressedDepth png``: a
12-byte header ``int32 format, float32 depthQuantA, depthQuantB`` then a 16-bit PNG) plugins write them.
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import SourceError, require
from parc.safeimage import decode_image_bytes

__all__ = [
    "COLOR_ENCODINGS",
    "DEPTH_ENCODINGS",
    "as_bytes",
    "compress_color",
    "compress_depth",
    "compressed_depth_to_array",
    "compressed_image_to_bgr",
    "decode_image",
    "image_fields",
    "image_msg_to_array",
    "stamp_ns",
]

COLOR_ENCODINGS = frozenset(
    {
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
)
DEPTH_ENCODINGS = frozenset({"16uc1", "mono16", "32fc1", "64fc1", "16sc1"})
COLOR_FORMATS = ("jpeg", "png")

# image_transport's compressedDepth defaults for float depth: inverse depth quantised up to 10 m
_DEPTH_MAX_M = 10.0
_DEPTH_QUANTIZATION = 100.0


def as_bytes(data: Any) -> npt.NDArray[np.uint8]:
    """A message's ``data`` field (bytes, a list of ints or an array) as a flat ``uint8`` array."""
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1)
    return np.frombuffer(bytes(data), dtype=np.uint8)


def stamp_ns(msg: Any) -> int:
    """A message's header stamp in nanoseconds (ROS 1 ``secs``/``nsecs`` or ROS 2 ``sec``/``nanosec``); 0 without."""
    hdr = getattr(msg, "header", None)
    if hdr is None:
        return 0
    st = hdr.stamp
    sec = getattr(st, "sec", getattr(st, "secs", 0))
    nsec = getattr(st, "nanosec", getattr(st, "nsecs", 0))
    return int(sec) * 1_000_000_000 + int(nsec)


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
    raw = as_bytes(msg.data)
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
    known = sorted(COLOR_ENCODINGS | DEPTH_ENCODINGS)
    m = f"{where}: unsupported image encoding {msg.encoding!r}; expected one of {', '.join(known)}"
    raise SourceError(m)


def compressed_image_to_bgr(msg: Any, *, where: str = "image") -> npt.NDArray[np.uint8]:
    """Decode a ``sensor_msgs/CompressedImage`` (JPEG or PNG) into H×W×3 BGR ``uint8``."""
    cv2: Any = require("cv2", "vision")
    buf = as_bytes(msg.data)
    img = decode_image_bytes(buf.tobytes(), cv2.IMREAD_UNCHANGED, where=where, error=SourceError)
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
    buf = as_bytes(msg.data)
    fmt = str(getattr(msg, "format", "")).lower()
    header = 12
    if buf.size < header + 8:
        m = f"{where}: compressedDepth payload too short ({buf.size} bytes)"
        raise SourceError(m)
    _, qa, qb = struct.unpack("<iff", buf[:header].tobytes())
    png = buf[header:]
    if png[:4].tobytes() != b"\x89PNG":  # some encoders omit the header
        png, qa, qb = buf, 0.0, 0.0
    img = decode_image_bytes(png.tobytes(), cv2.IMREAD_UNCHANGED, where=where, error=SourceError)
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


def decode_image(msg: Any, topic: str, *, where: str = "image") -> tuple[str, npt.NDArray[Any]]:
    """Any image message (raw ``Image``, ``CompressedImage`` or ``compressedDepth``) → ``(kind, array)``."""
    if hasattr(msg, "encoding"):
        return image_msg_to_array(msg, where=where)
    fmt = str(getattr(msg, "format", "")).lower()
    if "compresseddepth" in fmt or topic.lower().endswith("compresseddepth"):
        return "depth", compressed_depth_to_array(msg, where=where)
    return "color", compressed_image_to_bgr(msg, where=where)


def image_fields(image: npt.NDArray[Any]) -> dict[str, Any]:
    """The fields of a raw ``sensor_msgs/Image`` (less ``header``) for a colour or depth array.

    H×W×3 ``uint8`` → ``bgr8``; H×W ``uint16`` → ``16UC1``; any other H×W → ``32FC1`` (float32, metres).
    ``data`` is a flat ``uint8`` array (little-endian).
    """
    h, w = image.shape[:2]
    if image.ndim == 3:
        enc, arr = "bgr8", np.ascontiguousarray(image, dtype=np.uint8)
    elif image.dtype == np.uint16:
        enc, arr = "16UC1", np.ascontiguousarray(image, dtype="<u2")
    else:
        enc, arr = "32FC1", np.ascontiguousarray(image, dtype="<f4")
    step = w * arr.itemsize * (arr.shape[2] if arr.ndim == 3 else 1)
    return {
        "height": h,
        "width": w,
        "encoding": enc,
        "is_bigendian": 0,
        "step": step,
        "data": arr.reshape(-1).view(np.uint8),
    }


def _png_params(cv2: Any, level: int) -> list[int]:
    """PNG settings: Paeth prediction and Huffman-only coding (as small as zlib's best on noisy sensor images, 3× faster)."""
    if not 0 <= level <= 9:
        msg = f"PNG compression level: expected 0..9, found {level}"
        raise ValueError(msg)
    if level == 0:
        return [cv2.IMWRITE_PNG_COMPRESSION, 0]
    return [
        cv2.IMWRITE_PNG_COMPRESSION,
        level,
        cv2.IMWRITE_PNG_FILTER,
        cv2.IMWRITE_PNG_FILTER_PAETH,
        cv2.IMWRITE_PNG_STRATEGY,
        cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY if level <= 3 else cv2.IMWRITE_PNG_STRATEGY_DEFAULT,
    ]


def compress_color(
    color: npt.NDArray[np.uint8], fmt: str = "jpeg", *, jpeg_quality: int = 90, png_level: int = 1
) -> dict[str, Any]:
    """The ``format`` and ``data`` of a ``CompressedImage`` holding a BGR colour image (JPEG or PNG).

    >>> import numpy as np
    >>> m = compress_color(np.zeros((4, 6, 3), np.uint8), "png")
    >>> m["format"], bytes(m["data"][:4])
    ('bgr8; png compressed bgr8', b'\\x89PNG')
    """
    cv2: Any = require("cv2", "vision")
    if fmt == "jpeg":
        if not 1 <= jpeg_quality <= 100:
            msg = f"JPEG quality: expected 1..100, found {jpeg_quality}"
            raise ValueError(msg)
        ok, buf = cv2.imencode(".jpg", color, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    elif fmt == "png":
        ok, buf = cv2.imencode(".png", color, _png_params(cv2, png_level))
    else:
        msg = f"colour compression: expected one of {', '.join(COLOR_FORMATS)}, found {fmt!r}"
        raise ValueError(msg)
    if not ok:
        msg = f"OpenCV could not encode a {color.shape[1]}×{color.shape[0]} colour image as {fmt}"
        raise ValueError(msg)
    return {"format": f"bgr8; {fmt} compressed bgr8", "data": np.asarray(buf, np.uint8).reshape(-1)}


def compress_depth(depth: npt.NDArray[Any], *, png_level: int = 1) -> dict[str, Any]:
    """The ``format`` and ``data`` of an image_transport ``compressedDepth`` message (lossless for ``uint16``).

    ``uint16`` depth is stored as it is (``16UC1``); float depth in metres as image_transport's quantised inverse
    depth (``32FC1``, up to 10 m, lossy). Decoded by :func:`compressed_depth_to_array`.
    """
    cv2: Any = require("cv2", "vision")
    qa = qb = 0.0
    if depth.dtype == np.uint16:
        enc, img = "16UC1", depth
    else:
        enc = "32FC1"
        z = np.asarray(depth, np.float32)
        qa = _DEPTH_QUANTIZATION * (_DEPTH_QUANTIZATION + 1.0)
        qb = 1.0 - qa / _DEPTH_MAX_M
        ok = np.isfinite(z) & (z > 0) & (z < _DEPTH_MAX_M)
        inv = np.zeros(z.shape, np.float64)
        inv[ok] = np.float32(qa) / z[ok] + np.float32(qb)
        img = np.clip(inv, 0, 65535).astype(np.uint16)
    ok_, buf = cv2.imencode(".png", np.ascontiguousarray(img), _png_params(cv2, png_level))
    if not ok_:
        msg = f"OpenCV could not encode a {img.shape[1]}×{img.shape[0]} depth image as PNG"
        raise ValueError(msg)
    header = np.frombuffer(struct.pack("<iff", 0, qa, qb), np.uint8)
    return {"format": f"{enc}; compressedDepth png", "data": np.concatenate([header, np.asarray(buf, np.uint8).reshape(-1)])}
