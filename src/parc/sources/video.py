"""Video files through OpenCV: colour only, so frames have ``depth=None`` (the pipeline's no-depth mode).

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

__all__ = ["VIDEO_SUFFIXES", "VideoSource"]

VIDEO_SUFFIXES = VIDEO_READ_SUFFIXES  # the table is parc.media's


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
