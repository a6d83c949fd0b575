"""Video files: colour only, timestamps, truncated files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from parc.errors import SourceError
from parc.sources.registry import open_source
from parc.sources.video import VideoSource

cv2 = pytest.importorskip("cv2")


def _write_video(path: Path, n: int = 10, fps: float = 20.0) -> None:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (64, 48))
    assert w.isOpened()
    for i in range(n):
        img = np.zeros((48, 64, 3), np.uint8)
        img[:, :, 2] = 20 * i
        w.write(img)
    w.release()


def test_video_frames_have_no_depth(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    _write_video(path)
    with open_source(path) as src:
        assert isinstance(src, VideoSource)
        assert src.length == 10
        frames = list(src)
        assert src.skipped == []
    assert len(frames) == 10
    assert all(f.depth is None and f.color.shape == (48, 64, 3) for f in frames)
    ts = [f.timestamp_ns for f in frames]
    assert ts == sorted(ts) and len(set(ts)) == 10
    assert ts[1] - ts[0] == pytest.approx(50_000_000, rel=0.05)
    assert abs(int(frames[5].color[0, 0, 2]) - 100) <= 8  # red channel ramps


def test_video_every_and_max_frames(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    _write_video(path)
    with VideoSource(path, every=3, max_frames=3, fps=10.0) as src:
        frames = list(src)
    assert [f.meta["video_frame"] for f in frames] == [0, 3, 6]
    assert [f.index for f in frames] == [0, 1, 2]


def test_video_errors(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no such video"):
        VideoSource(tmp_path / "none.mp4").open()
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"\0" * 1000)
    with pytest.raises(SourceError, match="cannot open this video"):
        VideoSource(bad).open()
