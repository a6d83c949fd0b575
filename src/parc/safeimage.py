"""Decoding untrusted images without blowing up: the header's size is checked before any decoder runs.

An image of a few bytes can claim 65535×65535 pixels in its header; OpenCV then allocates 12 GiB or fails an
internal assertion. :func:`image_size` reads width and height from the header bytes of PNG, JPEG, BMP, GIF,
WebP, TIFF and PNM files (no decoder involved), and :func:`check_image_header` refuses an image larger than
:func:`max_image_pixels` (``PARC_MAX_IMAGE_PIXELS``, default :data:`DEFAULT_MAX_IMAGE_PIXELS` = 100
megapixels) or one whose header is damaged, naming the file. :func:`decode_image_bytes` is the guarded
``cv2.imdecode`` that the folder sources and the ROS image decoding use; OpenCV's own errors become the
caller's error class too.

>>> import struct, zlib
>>> png = b"\\x89PNG\\r\\n\\x1a\\n" + struct.pack(">I", 13) + b"IHDR" + struct.pack(">II", 65535, 65535) + b"\\x08\\x02\\0\\0\\0"
>>> image_size(png)
(65535, 65535)
"""

from __future__ import annotations

import os
import struct
from typing import Any

from parc.errors import ParcError

__all__ = ["DEFAULT_MAX_IMAGE_PIXELS", "check_image_header", "decode_image_bytes", "image_size", "max_image_pixels"]

#: Largest image accepted by default: 100 megapixels (a 10,000×10,000 image; a 4K camera frame is 8.3 MP).
DEFAULT_MAX_IMAGE_PIXELS = 100_000_000
_ENV = "PARC_MAX_IMAGE_PIXELS"

_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def max_image_pixels() -> int:
    """The pixel limit for decoded images: ``PARC_MAX_IMAGE_PIXELS`` (a positive integer) or the default."""
    raw = os.environ.get(_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_IMAGE_PIXELS
    if not raw.isdigit() or len(raw) > 15 or int(raw) <= 0:
        msg = f"environment variable {_ENV}: expected a positive number of pixels (e.g. 100000000), found {raw[:40]!r}"
        raise ParcError(msg)
    return int(raw)


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    i = 2
    n = len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:  # no length
            i += 2
            continue
        (length,) = struct.unpack(">H", data[i + 2 : i + 4])
        if length < 2:
            return None
        if marker in _JPEG_SOF:
            if i + 9 > n:
                return None
            h, w = struct.unpack(">HH", data[i + 5 : i + 9])
            return w, h
        if marker in (0xD9, 0xDA):  # end of image / start of scan before any frame header
            return None
        i += 2 + length
    return None


def _tiff_size(data: bytes) -> tuple[int, int] | None:
    end = "<" if data[:2] == b"II" else ">"
    try:
        (ifd,) = struct.unpack(end + "I", data[4:8])
        (count,) = struct.unpack(end + "H", data[ifd : ifd + 2])
        found: dict[int, int] = {}
        for k in range(min(count, 4096)):
            e = ifd + 2 + 12 * k
            tag, typ = struct.unpack(end + "HH", data[e : e + 4])
            if tag in (256, 257):
                fmt = end + ("H" if typ == 3 else "I")
                (found[tag],) = struct.unpack_from(fmt, data, e + 8)
        if 256 in found and 257 in found:
            return found[256], found[257]
    except struct.error:
        return None
    return None


def _pnm_size(data: bytes) -> tuple[int, int] | None:
    fields: list[int] = []
    for line in data[2:4096].split(b"\n"):
        line = line.split(b"#")[0]
        for tok in line.split():
            if not tok.isdigit():
                return None
            fields.append(int(tok))
            if len(fields) == 2:
                return fields[0], fields[1]
    return None


def image_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from the header bytes of an image, or None when the format is not known here or the
    header is cut short (the decoder then decides)."""
    try:
        if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
            w, h = struct.unpack(">II", data[16:24])
            return w, h
        if data[:2] == b"\xff\xd8":
            return _jpeg_size(data)
        if data[:2] == b"BM" and len(data) >= 26:
            (hsize,) = struct.unpack("<I", data[14:18])
            if hsize == 12:
                w, h = struct.unpack("<HH", data[18:22])
            else:
                w, h = struct.unpack("<ii", data[18:26])
            return abs(w), abs(h)
        if data[:6] in (b"GIF87a", b"GIF89a"):
            w, h = struct.unpack("<HH", data[6:10])
            return w, h
        if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
            chunk = data[12:16]
            if chunk == b"VP8X":
                w = 1 + int.from_bytes(data[24:27], "little")
                h = 1 + int.from_bytes(data[27:30], "little")
                return w, h
            if chunk == b"VP8 ":
                w, h = struct.unpack("<HH", data[26:30])
                return w & 0x3FFF, h & 0x3FFF
            if chunk == b"VP8L":
                b = int.from_bytes(data[21:25], "little")
                return (b & 0x3FFF) + 1, ((b >> 14) & 0x3FFF) + 1
            return None
        if data[:4] in (b"II*\x00", b"MM\x00*"):
            return _tiff_size(data)
        if data[:1] == b"P" and data[1:2] in b"123456" and len(data) > 2:
            return _pnm_size(data)
    except struct.error:
        return None
    return None


def check_image_header(data: bytes, *, where: str, error: type[ParcError]) -> None:
    """Raise ``error`` naming ``where`` when the header of ``data`` claims more than :func:`max_image_pixels`
    pixels (or a zero size)."""
    size = image_size(data)
    if size is None:
        return
    w, h = size
    limit = max_image_pixels()
    if w <= 0 or h <= 0:
        msg = f"{where}: the image header claims a size of {w}×{h} pixels (expected a positive width and height)"
        raise error(msg)
    if w * h > limit:
        msg = (
            f"{where}: the image header claims {w}×{h} = {w * h:,} pixels, more than the limit of {limit:,} "
            f"(expected a camera frame; set {_ENV} to decode larger images)"
        )
        raise error(msg)


def decode_image_bytes(data: bytes, flag: int, *, where: str, error: type[ParcError]) -> Any:
    """``cv2.imdecode`` of ``data`` after :func:`check_image_header`; None when OpenCV cannot decode it; an
    OpenCV failure (its assertions, memory) raises ``error`` naming ``where``."""
    check_image_header(data, where=where, error=error)
    import numpy as np

    from parc.errors import require

    cv2: Any = require("cv2", "vision")
    try:
        return cv2.imdecode(np.frombuffer(data, np.uint8), flag)
    except (cv2.error, MemoryError, ValueError) as err:
        first = str(err).strip().splitlines()[-1][:200] if str(err).strip() else type(err).__name__
        msg = f"{where}: could not be decoded as an image ({first})"
        raise error(msg) from None
