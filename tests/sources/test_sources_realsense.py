"""RealSense: no camera here, so the error path, the frame conversion, and the loop against a fake device."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import parc.sources.realsense as rsmod
from parc.errors import MissingExtraError, SourceError
from parc.frames import CameraIntrinsics
from parc.sources.realsense import RealSenseSource, frame_from_arrays


def test_frame_from_arrays_formats() -> None:
    rgb = np.zeros((2, 3, 3), np.uint8)
    rgb[..., 0] = 9
    intr = CameraIntrinsics(3, 2, 1.0, 1.0, 1.5, 1.0)
    f = frame_from_arrays(
        rgb,
        np.full((2, 3), 7, np.uint16),
        timestamp_ms=1234.5678,
        index=4,
        depth_scale=0.00025,
        intrinsics=intr,
        color_format="rgb8",
    )
    assert f.color[0, 0].tolist() == [0, 0, 9]
    assert (f.timestamp_ns, f.index, f.depth_scale, f.intrinsics) == (1_234_567_800, 4, 0.00025, intr)
    assert f.depth is not None and f.depth.dtype == np.uint16
    y8 = frame_from_arrays(
        np.full((2, 3), 5, np.uint8),
        None,
        timestamp_ms=0,
        index=0,
        depth_scale=0.001,
        intrinsics=None,
        color_format="y8",
    )
    assert y8.color.shape == (2, 3, 3) and y8.depth is None
    with pytest.raises(SourceError, match="colour format"):
        frame_from_arrays(rgb, None, timestamp_ms=0, index=0, depth_scale=0.001, intrinsics=None, color_format="z16")


def test_no_camera_gives_a_clear_error() -> None:
    try:
        rsmod.import_pyrealsense2()
    except MissingExtraError as err:  # no pyrealsense2 / libusb on this machine: the message says which
        assert "pyrealsense2" in str(err)
        return
    with pytest.raises(SourceError, match="no RealSense camera"):
        RealSenseSource().open()


class _FakeFrame:
    def __init__(self, arr: np.ndarray, t: float, n: int) -> None:
        self.arr, self.t, self.n = arr, t, n

    def __bool__(self) -> bool:
        return True

    def get_data(self) -> np.ndarray:
        return self.arr

    def get_timestamp(self) -> float:
        return self.t

    def get_frame_number(self) -> int:
        return self.n


class _FakeRs:
    """Just enough of pyrealsense2 for RealSenseSource: one device, 3 framesets, then a stall."""

    def __init__(self, devices: int = 1) -> None:
        self.n_devices = devices
        self.stream = SimpleNamespace(color="color", depth="depth")
        self.format = SimpleNamespace(bgr8="bgr8", z16="z16")
        self.camera_info = SimpleNamespace(serial_number="serial")
        outer = self

        class Pipe:
            def __init__(self) -> None:
                self.k = 0

            def start(self, cfg: Any) -> Any:
                intr = SimpleNamespace(width=4, height=3, fx=2.0, fy=2.5, ppx=1.5, ppy=1.0)
                vp = SimpleNamespace(get_intrinsics=lambda: intr)
                sensor = SimpleNamespace(get_depth_scale=lambda: 0.00025)
                return SimpleNamespace(
                    get_device=lambda: SimpleNamespace(first_depth_sensor=lambda: sensor),
                    get_stream=lambda s: SimpleNamespace(as_video_stream_profile=lambda: vp),
                )

            def wait_for_frames(self, timeout: int) -> Any:
                if self.k >= 3:
                    raise RuntimeError("Frame didn't arrive within 5000")
                self.k += 1
                c = _FakeFrame(np.full((3, 4, 3), self.k, np.uint8), 1000.0 + 33.3 * self.k, self.k)
                d = _FakeFrame(np.full((3, 4), 100 * self.k, np.uint16), 0, self.k)
                return SimpleNamespace(get_color_frame=lambda: c, get_depth_frame=lambda: d)

            def stop(self) -> None:
                outer.stopped = True

        self.pipeline = Pipe
        self.config = lambda: SimpleNamespace(enable_stream=lambda *a: None, enable_device=lambda s: None)
        self.align = lambda s: SimpleNamespace(process=lambda fs: fs)
        self.stopped = False

    def context(self) -> Any:
        dev = SimpleNamespace(get_info=lambda k: "123")
        return SimpleNamespace(query_devices=lambda: [dev] * self.n_devices)


def test_frames_from_a_fake_device(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = _FakeRs()
    monkeypatch.setattr(rsmod, "import_pyrealsense2", lambda: fake)
    src = RealSenseSource()
    frames = []
    with pytest.raises(SourceError, match=r"no frames for 5000 ms after 3 frames \(camera unplugged"), src:
        frames.extend(src)
    assert fake.stopped
    assert [int(f.color[0, 0, 0]) for f in frames] == [1, 2, 3]
    assert [int(f.depth[0, 0]) for f in frames if f.depth is not None] == [100, 200, 300]
    assert frames[0].depth_scale == 0.00025
    assert frames[0].intrinsics == CameraIntrinsics(4, 3, 2.0, 2.5, 1.5, 1.0)
    assert frames[1].timestamp_ns == round((1000.0 + 66.6) * 1e6)
    with pytest.raises(SourceError, match="no RealSense camera with serial 999; connected: 123"):
        RealSenseSource("999").open()
    monkeypatch.setattr(rsmod, "import_pyrealsense2", lambda: _FakeRs(devices=0))
    with pytest.raises(SourceError, match="no RealSense camera found"):
        RealSenseSource().open()
