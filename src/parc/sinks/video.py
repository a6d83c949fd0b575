"""Annotated video writer: :class:`VideoSink` draws PARC's results over every frame and writes a video file.

Drawn on each frame: the detection boxes (class and Algorithm 1 depth, on a filled label in the box's colour
with black or white text, whichever contrasts), the depth cells of each box (kept cells in blue, dropped ones
in red, as the paper's Fig. 2), the best hand–object affordance as a line with its probability, the goal
probability bars, the current activity, the predicted next actions (wrapped, never cut off) and, for simulated
input, the ground truth.

Crash safety (see ``docs/reliability.md``): frames are first written to a Matroska file of Motion-JPEG frames
(``NAME.partial.mkv`` beside the target), a container that stays playable up to its last frame when the process
is killed (``kill -9`` included). :meth:`VideoSink.close` (also run on Ctrl-C, SIGTERM and SIGHUP) then writes the
target: H.264 through an installed ``ffmpeg`` binary (or OpenCV when its build has an H.264 encoder), else
MPEG-4 Part 2 (``mp4v``, said once in a warning), and removes the partial file. ``.mkv`` and ``.avi`` targets
are written directly (both read back after a kill). Write errors (full disk, read-only folder) raise
:class:`~parc.errors.SinkError` naming the file: OpenCV's writer drops frames silently, so the sink checks that
the file keeps growing.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import SinkError, require
from parc.events import FrameResult

__all__ = ["VideoCodecWarning", "VideoSink", "annotate", "h264_available", "partial_path"]

_HAND = (200, 60, 210)
_OBJ = (60, 200, 60)
_KEPT = (255, 140, 0)
_DROPPED = (0, 0, 230)
_TEXT = (255, 255, 255)
_PANEL = (30, 30, 30)
_AFF = (0, 255, 255)
_STALL_FRAMES = 10  # frames written without the file growing before the sink reports a write error


class VideoCodecWarning(UserWarning):
    """The annotated video is written as MPEG-4 Part 2 (``mp4v``): no H.264 encoder is available."""


def _cv2() -> Any:
    return require("cv2", "vision")


def _contrast(bgr: tuple[int, int, int]) -> tuple[int, int, int]:
    """Black or white, whichever reads better on ``bgr`` (relative luminance)."""
    b, g, r = bgr
    return (0, 0, 0) if 0.0722 * b + 0.7152 * g + 0.2126 * r > 140 else (255, 255, 255)


def _label(
    img: npt.NDArray[np.uint8], text: str, x: int, y: int, bg: tuple[int, int, int], scale: float = 0.45
) -> None:
    """``text`` on a filled ``bg`` rectangle whose bottom-left corner is near (x, y), moved inside the image."""
    cv2 = _cv2()
    h, w = img.shape[:2]
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x = max(0, min(x, w - tw - 4))
    y = max(th + 4, min(y, h - base - 2))
    cv2.rectangle(img, (x, y - th - 4), (x + tw + 4, y + base), bg, -1)
    cv2.putText(img, text, (x + 2, y - 2), cv2.FONT_HERSHEY_SIMPLEX, scale, _contrast(bg), 1, cv2.LINE_AA)


def _wrap(items: list[str], prefix: str, width_px: int, scale: float) -> list[str]:
    """``prefix`` + the items joined by ", ", wrapped into lines no wider than ``width_px``."""
    cv2 = _cv2()
    lines: list[str] = []
    cur = prefix
    for k, it in enumerate(items):
        piece = it if cur in (prefix, "  ") else f", {it}"
        if (
            cur not in (prefix, "  ")
            and cv2.getTextSize(cur + piece, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] > width_px
        ):
            lines.append(cur + ("," if k < len(items) else ""))
            cur, piece = "  ", it
        cur += piece
    lines.append(cur if items else prefix + "-")
    return lines


def annotate(
    result: FrameResult,
    *,
    cells: bool = True,
    bars: bool = True,
    ground_truth: bool = True,
    hand_classes: tuple[str, ...] = ("hand",),
    last_activity: str | None = None,
) -> npt.NDArray[np.uint8]:
    """The frame's colour image with PARC's results drawn over it (a new array)."""
    cv2 = _cv2()
    img = result.frame.color.copy()
    h, w = img.shape[:2]
    font = cv2.FONT_HERSHEY_SIMPLEX
    det = result.detections
    names = det.names
    depth = det.depth
    dres = result.extras.get("depth")
    if cells and dres is not None and len(dres.boxes) == len(det):
        gy, gx = dres.kept.shape[1:]
        show = {i for i, n in enumerate(names) if n in hand_classes} | {a.obj for a in result.affordances[:1]}
        for i in sorted(show):
            x1, y1, x2, y2 = (int(v) for v in dres.boxes[i])
            if x2 - x1 < 4 or y2 - y1 < 4:
                continue
            xs = np.linspace(x1, x2, gx + 1).astype(int)
            ys = np.linspace(y1, y2, gy + 1).astype(int)
            known = np.isfinite(dres.cell_depth[i])
            for r in range(gy):
                for c in range(gx):
                    if not known[r, c]:
                        continue
                    col = _KEPT if dres.kept[i, r, c] else _DROPPED
                    cv2.rectangle(img, (xs[c] + 1, ys[r] + 1), (xs[c + 1] - 1, ys[r + 1] - 1), col, 1)
    for i in range(len(det)):
        x1, y1, x2, y2 = (round(float(v)) for v in det.xyxy[i])
        col = _HAND if names[i] in hand_classes else _OBJ
        cv2.rectangle(img, (x1, y1), (x2, y2), col, 2)
        label = names[i]
        if depth is not None and np.isfinite(depth[i]):
            label += f" {float(depth[i]):.2f}m"
        _label(img, label, x1, y1 - 2 if y1 >= 18 else y1 + 18, col, 0.42)
    if result.affordances:
        a = result.affordances[0]
        if a.hand < len(det) and a.obj < len(det):
            ctr = det.centers
            p1 = (int(ctr[a.hand, 0]), int(ctr[a.hand, 1]))
            p2 = (int(ctr[a.obj, 0]), int(ctr[a.obj, 1]))
            thick = 1 + int(3 * a.probability)
            cv2.line(img, p1, p2, (0, 0, 0), thick + 2, cv2.LINE_AA)
            cv2.line(img, p1, p2, _AFF, thick, cv2.LINE_AA)
            mid = ((p1[0] + p2[0]) // 2 + 4, (p1[1] + p2[1]) // 2)
            _label(img, f"{a.probability:.2f}", mid[0], mid[1], _AFF, 0.45)
    belief = result.belief
    if bars and belief is not None:
        ranking = belief.ranking()[:6]
        x0, y0, row = 8, 8, 18
        panel_w = min(w - 2 * x0, 300)
        act = result.activity.symbol if result.activity is not None else last_activity
        act_lines = _wrap([act or "-"], "activity: ", panel_w - 8, 0.4)
        nxt_lines = _wrap([s for s, _ in belief.next_actions[:3]], "next: ", panel_w - 8, 0.4)
        panel_h = row * (len(ranking) + len(act_lines) + len(nxt_lines)) + 10
        sub = img[y0 : min(h, y0 + panel_h), x0 : min(w, x0 + panel_w)]
        sub[:] = (sub.astype(np.uint16) * 1 // 4 + np.array(_PANEL, np.uint16) * 3 // 4).astype(np.uint8)
        y = y0 + 16
        name_w = max(40, panel_w * 92 // 250)
        bar_w = max(20, panel_w - name_w - 44)
        for g, p in ranking:
            cv2.rectangle(img, (x0 + name_w, y - 10), (x0 + name_w + int(bar_w * p), y), (0, 200, 255), -1)
            chars = max(4, (name_w - 6) // 8)
            cv2.putText(img, f"{g[:chars]}", (x0 + 4, y), font, 0.4, _TEXT, 1, cv2.LINE_AA)
            cv2.putText(img, f"{p:.2f}", (x0 + name_w + bar_w + 4, y), font, 0.4, _TEXT, 1, cv2.LINE_AA)
            y += row
        for line in act_lines:
            cv2.putText(img, line, (x0 + 4, y), font, 0.4, (120, 255, 120), 1, cv2.LINE_AA)
            y += row
        for line in nxt_lines:
            cv2.putText(img, line, (x0 + 4, y), font, 0.4, _TEXT, 1, cv2.LINE_AA)
            y += row
    gt = result.ground_truth
    if ground_truth and gt:
        txt = f"truth: {gt.get('goal', '?')} | {gt.get('performed') or gt.get('action') or '-'}"
        if gt.get("noise") not in (None, "grasp"):
            txt += f" ({gt['noise']})"
        _label(img, txt, 6, h - 8, (20, 20, 20), 0.45)
    return img


def partial_path(path: str | Path) -> Path:
    """The crash-safe working file of a video target: ``NAME.partial.mkv`` beside it."""
    p = Path(path)
    return p.with_name(p.stem + ".partial.mkv")


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence C-level stderr (FFmpeg's encoder probing prints to fd 2)."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with Path(os.devnull).open("w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


_PROBE: dict[str, Any] = {}


def _ffmpeg_h264() -> tuple[str, str] | None:
    """(ffmpeg binary, H.264 encoder name) when an installed ``ffmpeg`` can encode H.264."""
    if "ffmpeg" not in _PROBE:
        exe = shutil.which("ffmpeg")
        found: tuple[str, str] | None = None
        if exe:
            try:
                out = subprocess.run(
                    [exe, "-hide_banner", "-encoders"], capture_output=True, text=True, timeout=20, check=False
                ).stdout
            except (OSError, subprocess.SubprocessError):
                out = ""
            for enc in ("libx264", "libopenh264", "h264_nvenc", "h264_vaapi"):
                if f" {enc} " in out:
                    found = (exe, enc)
                    break
        _PROBE["ffmpeg"] = found
    value: tuple[str, str] | None = _PROBE["ffmpeg"]
    return value


def _opencv_h264(folder: Path) -> bool:
    """Whether this OpenCV build opens an H.264 (``avc1``) MP4 writer (probed once, quietly)."""
    if "opencv" not in _PROBE:
        cv2 = _cv2()
        probe = folder / f".parc-h264-probe-{os.getpid()}.mp4"
        ok = False
        try:
            with _quiet_stderr():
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
    ff = _ffmpeg_h264()
    if ff is not None:
        return f"ffmpeg {ff[1]}"
    return "opencv" if _opencv_h264(Path(folder)) else None


class VideoSink:
    """Writes every result as an annotated frame to ``path`` (see the module docstring).

    ``fps``: frame rate of the file (default 30); ``codec``: a FourCC for the final file (default: H.264 where
    available, else ``mp4v`` for ``.mp4``/``.mov``/``.m4v``; ``MJPG`` for ``.avi``/``.mkv``); ``every``: keep one
    frame in ``every`` (smaller files); ``cells``/``bars``/``ground_truth``: what to draw; ``crash_safe``: write
    through the ``.partial.mkv`` working file (default True for MP4 targets); ``quality``: JPEG quality of the
    working file (default 90).

    After :meth:`close`: ``frames_written``, ``codec_used`` (e.g. ``"h264 (ffmpeg libx264)"`` or ``"mp4v"``).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        fps: float = 30.0,
        codec: str | None = None,
        every: int = 1,
        cells: bool = True,
        bars: bool = True,
        ground_truth: bool = True,
        crash_safe: bool = True,
        quality: int = 90,
    ) -> None:
        self.path = Path(path)
        self.fps = float(fps)
        if not self.fps > 0:
            msg = f"VideoSink.fps: expected a frame rate > 0, found {fps}"
            raise SinkError(msg)
        suffix = self.path.suffix.lower()
        self.mp4 = suffix in (".mp4", ".m4v", ".mov")
        if codec is not None and len(codec) != 4:
            msg = f"VideoSink.codec: expected a 4-character FourCC such as 'mp4v' or 'MJPG', found {codec!r}"
            raise SinkError(msg)
        self.codec = codec or ("auto" if self.mp4 else "MJPG")
        self.crash_safe = bool(crash_safe) and self.mp4
        self.quality = int(quality)
        self.every = max(1, int(every))
        self.cells, self.bars, self.ground_truth = cells, bars, ground_truth
        self.working = partial_path(self.path) if self.crash_safe else self.path
        self.codec_used: str | None = None
        self._writer: Any = None
        self._size: tuple[int, int] | None = None
        self._count = 0
        self.frames_written = 0
        self._last_size = 0
        self._grown_at = 0
        self._last_activity: str | None = None
        self._closed = False
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            msg = f"{self.path}: cannot create the folder for the video ({err.strerror or err})"
            raise SinkError(msg) from err
        if not os.access(self.path.parent, os.W_OK):
            msg = f"{self.path}: cannot write the video: the folder {self.path.parent} is not writable"
            raise SinkError(msg)

    def _fourcc_direct(self) -> str:
        return "mp4v" if self.codec == "auto" else self.codec

    def _open(self, size: tuple[int, int]) -> None:
        cv2 = _cv2()
        fourcc = "MJPG" if self.crash_safe else self._fourcc_direct()
        with contextlib.suppress(OSError):
            self.working.unlink()  # a previous run's leftover (this run holds the output)
        writer = cv2.VideoWriter(str(self.working), cv2.VideoWriter_fourcc(*fourcc), self.fps, size)
        if not writer.isOpened():
            msg = (
                f"{self.working}: OpenCV cannot open a video writer with codec {fourcc!r} (try an .avi path with MJPG)"
            )
            raise SinkError(msg)
        if self.crash_safe:
            with contextlib.suppress(Exception):
                writer.set(cv2.VIDEOWRITER_PROP_QUALITY, float(self.quality))
        self._writer = writer
        self._size = size

    def _check_growth(self) -> None:
        """OpenCV's writer drops frames silently on a write error: the file must keep growing."""
        try:
            st = self.working.stat()
        except OSError as err:
            msg = f"{self.working}: the video file disappeared while writing ({err.strerror or err})"
            raise SinkError(msg) from err
        if not self.working.is_file():
            return  # a device or pipe: nothing to measure
        if st.st_size > self._last_size:
            self._last_size, self._grown_at = st.st_size, self.frames_written
        elif self.frames_written - self._grown_at >= _STALL_FRAMES:
            free = shutil.disk_usage(self.working.parent).free
            why = "no space left on the device" if free < 1 << 20 else "the writer stopped writing"
            msg = (
                f"{self.working}: cannot write the video ({why}: {self.frames_written - self._grown_at} frames "
                f"written without the file growing past {st.st_size} bytes; {free} bytes free)"
            )
            raise SinkError(msg)

    def write(self, result: FrameResult) -> None:
        if self._closed:
            msg = f"{self.path}: the video sink was closed"
            raise SinkError(msg)
        if result.activity is not None:
            self._last_activity = result.activity.symbol
        if result.frame.meta.get("sequence_start"):
            self._last_activity = None
        if result.extras.get("final"):  # an activity flushed at the end of a sequence: its frame was written
            return
        self._count += 1
        if (self._count - 1) % self.every:
            return
        img = annotate(
            result, cells=self.cells, bars=self.bars, ground_truth=self.ground_truth, last_activity=self._last_activity
        )
        size = (img.shape[1], img.shape[0])
        if self._writer is None:
            self._open(size)
        elif size != self._size:
            cv2 = _cv2()
            assert self._size is not None
            img = cv2.resize(img, self._size)
        self._writer.write(img)
        self.frames_written += 1
        self._check_growth()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._writer is None:
            return
        self._writer.release()
        self._writer = None
        if not self.working.is_file() or self.working.stat().st_size == 0:
            msg = f"{self.working}: the video file is empty after writing {self.frames_written} frames (write error?)"
            raise SinkError(msg)
        if not self.crash_safe:
            self.codec_used = self._fourcc_direct()
            return
        self._finalise()

    def _finalise(self) -> None:
        """Write the target from the working file, then remove the working file."""
        tmp = self.path.with_name(f".{self.path.stem}.writing{self.path.suffix}")
        try:
            if self.codec == "auto" and _ffmpeg_h264() is not None:
                self._ffmpeg(tmp)
            else:
                self._reencode(tmp)
            tmp.replace(self.path)
        except OSError as err:
            with contextlib.suppress(OSError):
                tmp.unlink()
            msg = f"{self.path}: cannot write the video ({err.strerror or err}); the frames are kept in {self.working}"
            raise SinkError(msg) from err
        with contextlib.suppress(OSError):
            self.working.unlink()

    def _ffmpeg(self, tmp: Path) -> None:
        ff = _ffmpeg_h264()
        assert ff is not None
        exe, enc = ff
        cmd = [exe, "-nostdin", "-y", "-hide_banner", "-loglevel", "error", "-i", str(self.working), "-c:v", enc]
        cmd += ["-pix_fmt", "yuv420p", "-movflags", "+faststart", str(tmp)]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0 or not tmp.is_file():
            msg = f"ffmpeg failed ({res.stderr.strip()[-300:]})"
            raise OSError(msg)
        self.codec_used = f"h264 (ffmpeg {enc})"

    def _reencode(self, tmp: Path) -> None:
        cv2 = _cv2()
        assert self._size is not None
        fourcc = self.codec
        if fourcc == "auto":
            fourcc = "avc1" if _opencv_h264(self.path.parent) else "mp4v"
            if fourcc == "mp4v":
                warnings.warn(
                    f"{self.path}: written as MPEG-4 Part 2 (mp4v): this OpenCV build has no H.264 encoder and no "
                    "ffmpeg binary with one is installed (install ffmpeg for H.264)",
                    VideoCodecWarning,
                    stacklevel=3,
                )
        cap = cv2.VideoCapture(str(self.working))
        with _quiet_stderr() if fourcc == "avc1" else contextlib.nullcontext():
            out = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*fourcc), self.fps, self._size)
        if not out.isOpened():
            cap.release()
            msg = f"OpenCV cannot open a {fourcc!r} writer for {tmp}"
            raise OSError(msg)
        n = 0
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                out.write(img)
                n += 1
        finally:
            cap.release()
            out.release()
        if n == 0 or not tmp.is_file() or tmp.stat().st_size == 0:
            msg = f"no frame could be written to {tmp} (write error?)"
            raise OSError(msg)
        self.codec_used = "h264 (opencv)" if fourcc == "avc1" else fourcc
