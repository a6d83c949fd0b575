"""Video files through OpenCV: colour only, so frames have ``depth=None`` (the pipeline's no-depth mode).

Anything OpenCV's FFmpeg backend decodes is a video: MP4/MOV, AVI, Matroska/WebM, GIF (animated or not),
MPEG-PS/TS, Ogg, FLV, ASF/WMV, Y4M, raw H.264/HEVC, … A file is recognised by its suffix
(:data:`VIDEO_SUFFIXES`) or, whatever its name, by its content: :func:`sniff_video` reads the container's
magic bytes, and :func:`is_video_file` falls back to asking OpenCV to decode a frame (so ``clip.gif``,
``clip.webm`` and a download saved as ``clip.bin`` or without a suffix all open).

Timestamps come from the container (``CAP_PROP_POS_MSEC``) when it gives increasing values, else
``index / fps``. A frame that fails to decode ends the video early; the note is in :attr:`VideoSource.skipped`
when fewer frames were read than the container announced.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from parc.errors import SourceError, require
from parc.frames import CameraIntrinsics, Frame
from parc.media import VIDEO_READ_SUFFIXES
from parc.sources.base import SourceBase

__all__ = ["VIDEO_SUFFIXES", "VideoSource", "is_video_file", "sniff_video"]

VIDEO_SUFFIXES = VIDEO_READ_SUFFIXES  # the table is parc.media's
#: still-image formats (magic bytes): never probed as videos (a folder of them is a source, one is not)
_STILL_MAGIC = (b"\xff\xd8\xff", b"\x89PNG", b"BM", b"II*\x00", b"MM\x00*")


def sniff_video(path: str | Path) -> str | None:
    """The video container named by the first bytes of ``path`` (``"gif"``, ``"matroska"`` (WebM and MKV),
    ``"mp4"`` (MP4, MOV, 3GP), ``"avi"``, ``"ogg"``, ``"mpeg-ps"``, ``"mpeg-ts"``, ``"flv"``, ``"asf"``,
    ``"y4m"``), or None when they name none of these (or the file cannot be read)."""
    try:
        with Path(path).open("rb") as fh:
            head = fh.read(400)
    except OSError:
        return None
    if head[:6] in (b"GIF87a", b"GIF89a"):
        return "gif"
    if head[:4] == b"\x1a\x45\xdf\xa3":
        return "matroska"
    if head[4:8] in (b"ftyp", b"moov", b"mdat", b"wide", b"free", b"skip"):
        return "mp4"
    if head[:4] == b"RIFF" and head[8:12] in (b"AVI ", b"AVIX"):
        return "avi"
    if head[:4] == b"OggS":
        return "ogg"
    if head[:4] in (b"\x00\x00\x01\xba", b"\x00\x00\x01\xb3"):
        return "mpeg-ps"
    if len(head) >= 377 and head[0] == head[188] == head[376] == 0x47:
        return "mpeg-ts"
    if head[:3] == b"FLV":
        return "flv"
    if head[:8] == b"\x30\x26\xb2\x75\x8e\x66\xcf\x11":
        return "asf"
    if head[:9] == b"YUV4MPEG2":
        return "y4m"
    return None


def _is_text(head: bytes) -> bool:
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        try:  # a multi-byte character cut at the end of the sample
            text = head[:-3].decode("utf-8")
        except UnicodeDecodeError:
            return False
    return all(c.isprintable() or c in "\t\n\r\f\v" for c in text)


def is_video_file(path: str | Path, *, probe: bool = True) -> bool:
    """Whether ``path`` is a video file: a :data:`VIDEO_SUFFIXES` suffix, a container's magic bytes
    (:func:`sniff_video`), or — with ``probe`` — OpenCV's FFmpeg backend decodes a frame of it (still
    images and text files excepted: a single photograph is not a video)."""
    p = Path(path)
    if not p.is_file():
        return False
    if p.suffix.lower() in VIDEO_SUFFIXES or sniff_video(p) is not None:
        return True
    if not probe:
        return False
    try:
        with p.open("rb") as fh:
            head = fh.read(512)
    except OSError:
        return False
    if not head or head.startswith(_STILL_MAGIC) or (head[:4] == b"RIFF" and head[8:12] == b"WEBP"):
        return False
    if _is_text(head):  # FFmpeg's "tty" demuxer renders any text file as a video: a text file is not one
        return False
    try:
        import cv2
    except ImportError:
        return False
    cap = cv2.VideoCapture(str(p), cv2.CAP_FFMPEG)
    try:
        return bool(cap.isOpened()) and bool(cap.read()[0])
    finally:
        cap.release()


class VideoSource(SourceBase):
    """Colour frames from a video file.

    ``fps`` overrides the container's rate for timestamps; ``every`` keeps one frame in ``every``;
    ``max_frames`` stops early; ``intrinsics`` are attached to every frame when given.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        fps: float | None = None,
        every: int = 1,
        max_frames: int | None = None,
        intrinsics: CameraIntrinsics | None = None,
    ) -> None:
        self.path = Path(path)
        self.name = f"video:{self.path}"
        if every < 1:
            msg = f"VideoSource every: expected >= 1, found {every}"
            raise SourceError(msg)
        self.every = every
        self.max_frames = max_frames
        self.intrinsics = intrinsics
        self._fps_opt = fps
        self.fps: float = 0.0
        self._cap: Any = None
        self._count: int | None = None
        self._skipped: list[str] = []

    def open(self) -> None:
        cv2: Any = require("cv2", "vision")
        if not self.path.is_file():
            msg = f"{self.path}: no such video file"
            raise SourceError(msg)
        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            msg = f"{self.path}: OpenCV cannot open this video (unsupported codec or not a video)"
            raise SourceError(msg)
        self._cap = cap
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = float(self._fps_opt) if self._fps_opt else (fps if 0 < fps < 1000 else 30.0)
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self._count = n if n > 0 else None

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    @property
    def length(self) -> int | None:
        if self._count is None:
            return None
        n = (self._count + self.every - 1) // self.every
        return min(n, self.max_frames) if self.max_frames is not None else n

    def __iter__(self) -> Iterator[Frame]:
        cv2: Any = require("cv2", "vision")
        if self._cap is None:
            msg = f"{self.name}: the source is not open (use it in a with-block)"
            raise SourceError(msg)
        self._skipped = []
        cap = self._cap
        cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        raw_index = 0
        out = 0
        last_t = -1
        while self.max_frames is None or out < self.max_frames:
            ok, img = cap.read()
            if not ok or img is None:
                break
            pos_ms = float(cap.get(cv2.CAP_PROP_POS_MSEC) or 0.0)
            if raw_index % self.every == 0:
                t = round(pos_ms * 1e6) if self._fps_opt is None else -1
                if t <= last_t:
                    t = round(raw_index / self.fps * 1e9)
                if t <= last_t:
                    t = last_t + 1
                last_t = t
                if img.ndim == 2:
                    img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
                elif img.shape[2] == 4:
                    img = img[:, :, :3]
                yield Frame(
                    np.ascontiguousarray(img, dtype=np.uint8),
                    None,
                    timestamp_ns=t,
                    index=out,
                    intrinsics=self.intrinsics,
                    meta={"video_frame": raw_index},
                )
                out += 1
            raw_index += 1
        if self._count is not None and raw_index < self._count and (self.max_frames is None or out < self.max_frames):
            self._skipped.append(
                f"{self.path}: the container announced {self._count} frames but only {raw_index} could be decoded "
                "(truncated or damaged file?)"
            )
