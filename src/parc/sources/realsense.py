"""Live Intel RealSense camera through ``pyrealsense2`` (extra ``realsense``; Debian needs ``libusb-1.0-0``).

Depth is aligned to the colour stream on the host (``rs.align``); the depth scale and the colour intrinsics
are read from the device, so every :class:`~parc.frames.Frame` carries ``depth`` in raw ``uint16``
units with the device's ``depth_scale`` and the intrinsics of the (aligned) colour image. A camera that is
missing, busy or unplugged mid-stream raises :class:`~parc.errors.SourceError` saying so.

``realsense://`` picks the first camera, ``realsense://SERIAL`` a given one; options ``width``, ``height``,
``fps`` (default 640×480 at 30), ``timeout_ms`` (5000) and ``max_frames``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import MissingExtraError, SourceError
from parc.frames import CameraIntrinsics, Frame
from parc.sources.base import SourceBase

__all__ = ["RealSenseSource", "frame_from_arrays", "import_pyrealsense2"]


def import_pyrealsense2() -> Any:
    """Import ``pyrealsense2`` with a message that tells a missing package from a missing libusb."""
    try:
        import pyrealsense2 as rs  # type: ignore[import-not-found,unused-ignore]
    except ImportError as err:
        text = str(err)
        if "libusb" in text:
            msg = (
                f"pyrealsense2 is installed but cannot load: {text}; install the USB library "
                "(Debian/Ubuntu: apt-get install libusb-1.0-0)"
            )
        else:
            msg = (
                "the RealSense source needs the optional module 'pyrealsense2', which is not installed: "
                "install it with  pip install 'parc-robotics[realsense]'"
            )
        raise MissingExtraError(msg) from err
    return rs


def frame_from_arrays(
    color: npt.NDArray[Any],
    depth: npt.NDArray[Any] | None,
    *,
    timestamp_ms: float,
    index: int,
    depth_scale: float,
    intrinsics: CameraIntrinsics | None,
    color_format: str = "bgr8",
    meta: dict[str, Any] | None = None,
) -> Frame:
    """Build a Frame from the arrays a RealSense frameset gives (``np.asanyarray(f.get_data())``).

    ``color_format`` is the stream format: ``bgr8`` (used by this source), ``rgb8``, ``bgra8``, ``rgba8``,
    ``y8`` or ``yuyv``; the device's millisecond timestamp becomes integer nanoseconds.

    >>> import numpy as np
    >>> f = frame_from_arrays(np.zeros((2, 3, 3), np.uint8), np.ones((2, 3), np.uint16), timestamp_ms=1.5,
    ...                       index=0, depth_scale=0.001, intrinsics=None, color_format="rgb8")
    >>> f.timestamp_ns, f.depth_scale
    (1500000, 0.001)
    """
    fmt = color_format.lower()
    c = np.asarray(color)
    if fmt == "bgr8":
        bgr = c
    elif fmt == "rgb8":
        bgr = c[:, :, ::-1]
    elif fmt == "bgra8":
        bgr = c[:, :, :3]
    elif fmt == "rgba8":
        bgr = c[:, :, 2::-1]
    elif fmt == "y8":
        bgr = np.repeat(c.reshape(c.shape[0], c.shape[1], 1), 3, axis=2)
    elif fmt == "yuyv":
        import cv2  # type: ignore[import-not-found,unused-ignore]

        bgr = cv2.cvtColor(c.reshape(c.shape[0], c.shape[1], 2), cv2.COLOR_YUV2BGR_YUY2)
    else:
        msg = f"RealSense colour format: expected bgr8, rgb8, bgra8, rgba8, y8 or yuyv, found {color_format!r}"
        raise SourceError(msg)
    d = None if depth is None else np.ascontiguousarray(np.asarray(depth), dtype=np.uint16)
    return Frame(
        np.ascontiguousarray(bgr, dtype=np.uint8),
        d,
        timestamp_ns=round(float(timestamp_ms) * 1e6),
        index=index,
        depth_scale=float(depth_scale),
        intrinsics=intrinsics,
        meta=meta or {},
    )


class RealSenseSource(SourceBase):
    """A live RealSense RGB-D camera (D400 series and similar)."""

    def __init__(
        self,
        serial: str | None = None,
        *,
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        timeout_ms: int = 5000,
        max_frames: int | None = None,
        align: bool = True,
    ) -> None:
        self.serial = serial or None
        self.name = f"realsense://{self.serial or ''}"
        self.width, self.height, self.fps = int(width), int(height), int(fps)
        self.timeout_ms = int(timeout_ms)
        self.max_frames = max_frames
        self.align = align
        self._pipe: Any = None
        self._align: Any = None
        self.depth_scale = 0.001
        self.intrinsics: CameraIntrinsics | None = None
        self._skipped: list[str] = []

    @property
    def length(self) -> int | None:
        return None

    def open(self) -> None:
        rs = import_pyrealsense2()
        try:
            devices = list(rs.context().query_devices())
        except RuntimeError as err:
            msg = f"{self.name}: cannot list RealSense devices: {err}"
            raise SourceError(msg) from err
        serials = []
        for dev in devices:
            try:
                serials.append(str(dev.get_info(rs.camera_info.serial_number)))
            except RuntimeError:
                serials.append("?")
        if not devices:
            msg = (
                f"{self.name}: no RealSense camera found (is it plugged in, on a USB 3 port, and readable by this "
                "user? see the udev rules of librealsense)"
            )
            raise SourceError(msg)
        if self.serial is not None and self.serial not in serials:
            msg = f"{self.name}: no RealSense camera with serial {self.serial}; connected: {', '.join(serials)}"
            raise SourceError(msg)
        pipe = rs.pipeline()
        cfg = rs.config()
        if self.serial is not None:
            cfg.enable_device(self.serial)
        cfg.enable_stream(rs.stream.color, self.width, self.height, rs.format.bgr8, self.fps)
        cfg.enable_stream(rs.stream.depth, self.width, self.height, rs.format.z16, self.fps)
        try:
            profile = pipe.start(cfg)
        except RuntimeError as err:
            msg = (
                f"{self.name}: the camera refused {self.width}×{self.height} at {self.fps} fps colour+depth "
                f"(busy in another program, or an unsupported mode?): {err}"
            )
            raise SourceError(msg) from err
        self._pipe = pipe
        try:
            self.depth_scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
            vp = profile.get_stream(rs.stream.color).as_video_stream_profile()
            i = vp.get_intrinsics()
            self.intrinsics = CameraIntrinsics(
                int(i.width), int(i.height), float(i.fx), float(i.fy), float(i.ppx), float(i.ppy)
            )
        except RuntimeError as err:
            self.close()
            msg = f"{self.name}: could not read depth scale / intrinsics from the device: {err}"
            raise SourceError(msg) from err
        self._align = rs.align(rs.stream.color) if self.align else None

    def close(self) -> None:
        if self._pipe is not None:
            with contextlib.suppress(RuntimeError):
                self._pipe.stop()
            self._pipe = None

    def __iter__(self) -> Iterator[Frame]:
        if self._pipe is None:
            msg = f"{self.name}: the source is not open (use it in a with-block)"
            raise SourceError(msg)
        index = 0
        while self.max_frames is None or index < self.max_frames:
            try:
                frames = self._pipe.wait_for_frames(self.timeout_ms)
            except RuntimeError as err:
                msg = (
                    f"{self.name}: no frames for {self.timeout_ms} ms after {index} frames (camera unplugged or "
                    f"stalled?): {err}"
                )
                raise SourceError(msg) from err
            if self._align is not None:
                frames = self._align.process(frames)
            cf = frames.get_color_frame()
            df = frames.get_depth_frame()
            if not cf:
                self._skipped.append(f"frameset {index}: no colour frame (skipped)")
                continue
            color = np.asanyarray(cf.get_data())
            depth = np.asanyarray(df.get_data()) if df else None
            if depth is not None and depth.shape != color.shape[:2]:
                depth = None
                self._skipped.append(f"frameset {index}: depth not aligned to colour (frame kept without depth)")
            yield frame_from_arrays(
                color,
                depth,
                timestamp_ms=float(cf.get_timestamp()),
                index=index,
                depth_scale=self.depth_scale,
                intrinsics=self.intrinsics,
                meta={"frame_number": int(cf.get_frame_number())},
            )
            index += 1
