"""Video files: colour only, timestamps, truncated files."""

from __future__ import annotations

from collections.abc import Callable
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


# -- GIF, WebM and other FFmpeg containers, by suffix and by content (issue 17) ----------------------------------


def _ramp(n: int) -> list[np.ndarray]:
    out = []
    for i in range(n):
        img = np.zeros((48, 64, 3), np.uint8)
        img[:, :, 2] = 20 * i
        out.append(img)
    return out


def _write_webm(path: Path, n: int = 8, fps: float = 10.0) -> None:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"VP80"), fps, (64, 48))
    if not w.isOpened():
        pytest.skip("this OpenCV build cannot write WebM (VP8)")
    for img in _ramp(n):
        w.write(img)
    w.release()


def _write_gif(path: Path, n: int = 8, fps: float = 10.0) -> None:
    """An animated GIF written by the bundled ffmpeg binary (imageio-ffmpeg) from an MJPG clip made here."""
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    import subprocess

    src = path.with_suffix(".src.avi")
    _write_video(src, n=n, fps=fps)
    exe = imageio_ffmpeg.get_ffmpeg_exe()
    subprocess.run([exe, "-y", "-loglevel", "error", "-i", str(src), "-f", "gif", str(path)], check=True)
    src.unlink()


@pytest.mark.parametrize(
    ("writer", "suffix", "container"), [(_write_gif, ".gif", "gif"), (_write_webm, ".webm", "matroska")]
)
def test_gif_and_webm_by_suffix_and_by_content(
    tmp_path: Path, writer: Callable[[Path], None], suffix: str, container: str
) -> None:
    from parc.sources.video import is_video_file, sniff_video

    named = tmp_path / f"clip{suffix}"
    writer(named)
    assert sniff_video(named) == container
    with open_source(named) as src:  # by suffix
        frames = list(src)
    assert isinstance(src, VideoSource) and len(frames) >= 6
    assert all(f.depth is None and f.color.shape == (48, 64, 3) for f in frames)
    ts = [f.timestamp_ns for f in frames]
    assert ts == sorted(ts) and len(set(ts)) == len(ts)
    assert abs(int(frames[5].color[24, 32, 2]) - 100) <= 24  # the red ramp survives the codec (GIF: a palette)
    hidden = tmp_path / "download.bin"  # the same bytes under a name that says nothing
    hidden.write_bytes(named.read_bytes())
    bare = tmp_path / "clip"
    bare.write_bytes(named.read_bytes())
    for p in (hidden, bare):
        assert is_video_file(p)
        with open_source(str(p)) as src2:
            assert isinstance(src2, VideoSource)
            assert len(list(src2)) == len(frames)


def test_content_probe_decodes_a_container_without_magic_table_entry(tmp_path: Path) -> None:
    """A container the magic-byte table does not name is still found by letting OpenCV/FFmpeg try it."""
    from parc.sources.video import is_video_file, sniff_video

    avi = tmp_path / "clip.avi"
    _write_video(avi)
    raw = tmp_path / "stream.dat"  # an MJPEG elementary stream: JPEG frames back to back, not a container
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    import subprocess

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    subprocess.run([exe, "-y", "-loglevel", "error", "-i", str(avi), "-c", "copy", "-f", "mjpeg", str(raw)], check=True)
    assert sniff_video(raw) is None
    assert not is_video_file(raw)  # its first bytes are a JPEG's: a still image is never probed
    h264 = tmp_path / "stream.raw"
    r = subprocess.run(
        [exe, "-y", "-loglevel", "error", "-i", str(avi), "-c:v", "libx264", "-f", "h264", str(h264)], check=False
    )
    if r.returncode != 0:
        pytest.skip("the bundled ffmpeg has no H.264 encoder")
    assert sniff_video(h264) is None and is_video_file(h264)
    with open_source(str(h264)) as src:
        assert isinstance(src, VideoSource) and len(list(src)) == 10


def test_files_that_are_not_videos_are_refused_with_the_reason(tmp_path: Path) -> None:
    from parc.sources.video import is_video_file

    text = tmp_path / "notes.txt"
    text.write_text("not a video\n" * 50)
    photo = tmp_path / "photo.dat"
    ok, buf = cv2.imencode(".png", np.zeros((8, 8, 3), np.uint8))
    assert ok
    photo.write_bytes(buf.tobytes())
    for p in (text, photo):
        assert not is_video_file(p)
        with pytest.raises(SourceError, match=r"unrecognised input.*OpenCV/FFmpeg"):
            open_source(str(p))
    fake = tmp_path / "fake.gif"  # a video suffix with content that is none: the video source says so
    fake.write_bytes(b"\0" * 500)
    with pytest.raises(SourceError, match="cannot open this video"):
        open_source(str(fake)).open()


def test_parc_run_reads_a_gif(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`parc run --source clip.gif` is no longer refused (the issue's report): every frame is processed."""
    from parc.cli import main

    gif = tmp_path / "clip.gif"
    _write_gif(gif)
    code = main(["run", "--source", str(gif), "--library", "teadomain", "--detector", "marker", "--no-live"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "parc: 8 frames in" in out
