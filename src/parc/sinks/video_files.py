"""Video files for :class:`parc.sinks.video.VideoSink`: an OpenCV writer that checks its file keeps growing, an
``ffmpeg`` pipe writing fragmented H.264 MP4, and the probes that choose between them (see ``docs/reliability.md``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import SinkError, require
from parc.native import quiet_native_stderr

__all__ = [
    "CvVideoFile",
    "FfmpegVideoPipe",
    "count_frames",
    "ffmpeg_h264",
    "find_ffmpeg",
    "h264_available",
    "opencv_h264",
    "partial_path",
]

# frames written without the file growing before a write error is reported: the encoder and the muxer (a Matroska cluster)
# buffer up to a few seconds of video (a cluster) before writing
_STALL_FRAMES = 600
_FULL_DISK_FRAMES = 30  # ... or this many when the disk has less than 64 KiB free


def _cv2() -> Any:
    return require("cv2", "vision")


def partial_path(path: str | Path) -> Path:
    """The crash-safe copy of an MP4 target written alongside it by the OpenCV backend: ``NAME.partial.avi``."""
    p = Path(path)
    return p.with_name(p.stem + ".partial.avi")


def count_frames(path: str | Path) -> int:
    """How many frames of the video file ``path`` decode (0 when it does not open): what "playable" means in
    docs/reliability.md."""
    cap = _cv2().VideoCapture(str(path))
    n = 0
    try:
        while cap.read()[0]:
            n += 1
    finally:
        cap.release()
    return n


_PROBE: dict[str, Any] = {}
_H264_ENCODERS = ("libx264", "libopenh264", "h264_nvenc", "h264_vaapi")


def find_ffmpeg() -> str | None:
    """An ``ffmpeg`` binary: ``$PARC_FFMPEG``, then ``ffmpeg`` on the PATH, then the ``imageio-ffmpeg`` package's."""
    env = os.environ.get("PARC_FFMPEG")
    if env:  # set: that binary or none at all
        return shutil.which(env)
    exe = shutil.which("ffmpeg")
    if exe:
        return exe
    try:
        import imageio_ffmpeg  # type: ignore[import-not-found,unused-ignore]

        found: str = imageio_ffmpeg.get_ffmpeg_exe()
        return found
    except Exception:  # not installed, or it has no binary for this platform
        return None


def ffmpeg_h264() -> tuple[str, str] | None:
    """(ffmpeg binary, H.264 encoder name) when an installed ``ffmpeg`` can encode H.264 (probed once)."""
    exe = find_ffmpeg()
    key = f"ffmpeg:{exe}"
    if key not in _PROBE:
        found: tuple[str, str] | None = None
        if exe:
            try:
                out = subprocess.run(
                    [exe, "-hide_banner", "-encoders"], capture_output=True, text=True, timeout=20, check=False
                ).stdout
            except (OSError, subprocess.SubprocessError):
                out = ""
            for enc in _H264_ENCODERS:
                if f" {enc} " in out:
                    found = (exe, enc)
                    break
        _PROBE[key] = found
    value: tuple[str, str] | None = _PROBE[key]
    return value


def opencv_h264(folder: Path) -> bool:
    """Whether this OpenCV build opens an H.264 (``avc1``) MP4 writer (probed once, quietly)."""
    if "opencv" not in _PROBE:
        cv2 = _cv2()
        probe = folder / f".parc-h264-probe-{os.getpid()}.mp4"
        ok = False
        try:
            with quiet_native_stderr():
                wr = cv2.VideoWriter(str(probe), cv2.VideoWriter_fourcc(*"avc1"), 30.0, (64, 48))
                ok = bool(wr.isOpened())
                if ok:
                    wr.write(np.zeros((48, 64, 3), np.uint8))
                wr.release()
            ok = ok and probe.is_file() and probe.stat().st_size > 0
        except Exception:  # any failure of the probe means: no H.264 here
            ok = False
        finally:
            with contextlib.suppress(OSError):
                probe.unlink()
        _PROBE["opencv"] = ok
    return bool(_PROBE["opencv"])


def h264_available(folder: str | Path = ".") -> str | None:
    """How H.264 would be written here (``"ffmpeg libx264"``, ``"opencv"``) or None."""
    ff = ffmpeg_h264()
    if ff is not None:
        return f"ffmpeg {ff[1]}"
    return "opencv" if opencv_h264(Path(folder)) else None


class CvVideoFile:
    """One OpenCV writer and the check that its file keeps growing (OpenCV drops frames silently on errors)."""

    def __init__(self, path: Path, fourcc: str, fps: float, size: tuple[int, int]) -> None:
        cv2 = _cv2()
        self.path = path
        with contextlib.suppress(OSError):
            path.unlink()  # a previous run's leftover (this run holds the output)
        with quiet_native_stderr() if fourcc == "avc1" else contextlib.nullcontext():
            self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, size)
        if not self.writer.isOpened():
            msg = f"{path}: OpenCV cannot open a video writer with codec {fourcc!r} (try an .avi path with MJPG)"
            raise SinkError(msg)
        self.frames = 0
        self._size = 0
        self._grown_at = 0

    def write(self, img: npt.NDArray[np.uint8]) -> None:
        self.writer.write(img)
        self.frames += 1
        try:
            st = self.path.stat()
        except OSError as err:
            msg = f"{self.path}: the video file disappeared while writing ({err.strerror or err})"
            raise SinkError(msg) from err
        if not self.path.is_file():
            return  # a device or pipe: nothing to measure
        if st.st_size > self._size:
            self._size, self._grown_at = st.st_size, self.frames
            return
        stalled = self.frames - self._grown_at
        if stalled >= _STALL_FRAMES or (stalled >= _FULL_DISK_FRAMES and (stalled - _FULL_DISK_FRAMES) % 10 == 0):
            free = shutil.disk_usage(self.path.parent).free
            if stalled < _STALL_FRAMES and free >= 1 << 16:
                return  # buffered by the muxer, and there is room
            why = "no space left on the device" if free < 1 << 16 else "the writer stopped writing"
            msg = (
                f"{self.path}: cannot write the video ({why}: {self.frames - self._grown_at} frames written "
                f"without the file growing past {st.st_size} bytes; {free} bytes free)"
            )
            raise SinkError(msg)

    def close(self, *, verify: bool = False) -> None:
        """Release the writer; ``verify``: read the file's header back and check it holds every frame."""
        self.writer.release()
        if not self.path.is_file():
            return  # a device or pipe
        if self.path.stat().st_size == 0:
            msg = f"{self.path}: the video file is empty after writing {self.frames} frames (write error?)"
            raise SinkError(msg)
        if verify:
            cv2 = _cv2()
            with quiet_native_stderr():
                cap = cv2.VideoCapture(str(self.path))
                n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
                cap.release()
            if n < self.frames:
                free = shutil.disk_usage(self.path.parent).free
                msg = (
                    f"{self.path}: the finished video holds {n} of the {self.frames} frames written "
                    f"(write error? {free} bytes free)"
                )
                raise SinkError(msg)


class FfmpegVideoPipe:
    """Raw BGR frames piped to an ``ffmpeg`` process writing fragmented MP4 with H.264 (one fragment per second).

    ffmpeg runs in its own session: a Ctrl-C or hang-up sent to the terminal's process group reaches PARC only,
    which then closes the pipe; when PARC is killed (``kill -9``) ffmpeg sees the end of its input and finishes
    the file itself, so the video is complete up to the last frame PARC wrote.
    """

    def __init__(self, exe: str, encoder: str, path: Path, fps: float, size: tuple[int, int]) -> None:
        import tempfile

        self.path = path
        self.frames = 0
        self._log = tempfile.TemporaryFile()  # noqa: SIM115 - ffmpeg's messages (read on failure)
        w, h = size
        gop = max(1, round(fps))
        cmd = [exe, "-nostdin", "-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "bgr24"]
        cmd += ["-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "pipe:0", "-an", "-c:v", encoder]
        if encoder == "libx264":
            cmd += ["-preset", "veryfast", "-crf", "23"]
        cmd += ["-pix_fmt", "yuv420p", "-g", str(gop), "-movflags", "+frag_keyframe+empty_moov+default_base_moof"]
        cmd += ["-f", "mp4", str(path)]
        try:
            self.proc = subprocess.Popen(
                cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log, start_new_session=True
            )
        except OSError as err:
            msg = f"{path}: cannot start {exe} ({err.strerror or err})"
            raise SinkError(msg) from err

    def _error(self, what: str) -> SinkError:
        if self.proc.stdin is not None:
            with contextlib.suppress(OSError):
                self.proc.stdin.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(timeout=10)
        tail: list[str] = []
        if not self._log.closed:
            self._log.seek(0)
            tail = self._log.read().decode("utf-8", "replace").strip().splitlines()[-3:]
            self._log.close()
        return SinkError(f"{self.path}: cannot write the video ({what}; ffmpeg: {' | '.join(tail) or 'no message'})")

    def write(self, img: npt.NDArray[np.uint8]) -> None:
        assert self.proc.stdin is not None
        try:
            self.proc.stdin.write(np.ascontiguousarray(img).tobytes())
        except (BrokenPipeError, OSError) as err:
            raise self._error(f"ffmpeg stopped after {self.frames} frames") from err
        self.frames += 1

    def close(self) -> None:
        assert self.proc.stdin is not None
        with contextlib.suppress(OSError):
            self.proc.stdin.close()
        try:
            code = self.proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        if code != 0:
            raise self._error(f"ffmpeg exited with code {code}")
        self._log.close()
