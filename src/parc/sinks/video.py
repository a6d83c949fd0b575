"""Annotated video writer: :class:`VideoSink` draws PARC's results over every frame and writes a video file.

Drawn on each frame: the detection boxes (class and Algorithm 1 depth, on a filled label in the box's colour
with black or white text, whichever contrasts), the depth cells of each box (kept cells in blue, dropped ones
in red, as the paper's Fig. 2), the hand keypoints (the 21 landmarks as small dots joined by the hand's
skeleton, :mod:`parc.sinks.keypoints`), the best hand–object affordance as a line with its probability, the goal
probability bars, the current activity, the predicted next actions (wrapped, never cut off) and, for simulated
input, the ground truth.

Crash safety (see ``docs/reliability.md``). An MP4 target is written

- through an installed ``ffmpeg`` (``$PARC_FFMPEG``, ``ffmpeg`` on the PATH or the ``imageio-ffmpeg`` package) as
  H.264 in *fragmented* MP4, one fragment per second, by an ffmpeg process of its own: it finishes the file even
  when PARC is killed (``kill -9``), so the video plays up to the last frame written;
- otherwise by OpenCV (H.264 when its build has an encoder, else MPEG-4 Part 2 ``mp4v``, said in a
  :class:`VideoCodecWarning`) under a hidden name, put in place at close, together with an AVI copy
  ``NAME.partial.avi`` (MPEG-4 Part 2; AVI stores every frame as it comes, so the copy plays up to its last
  frame when the process is killed); a clean close (also on Ctrl-C, SIGTERM and SIGHUP) removes the copy.

``.avi`` and ``.mkv`` targets are written directly (both read back after a kill; Matroska holds back up to a
cluster, about 2 s). Write errors (full disk,
read-only folder) raise :class:`~parc.errors.SinkError` naming the file: OpenCV's writer drops frames silently,
so the sink checks that the file keeps growing; ffmpeg's own errors are reported with its message.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import SinkError, VideoCodecWarning, require
from parc.events import FrameResult
from parc.media import MP4_SUFFIXES
from parc.sinks.keypoints import connections_for, keypoint_rows
from parc.sinks.video_files import (
    CvVideoFile,
    FfmpegVideoPipe,
    ffmpeg_h264,
    find_ffmpeg,
    h264_available,
    opencv_h264,
    partial_path,
)

__all__ = ["VideoCodecWarning", "VideoSink", "annotate", "find_ffmpeg", "h264_available", "partial_path", "wrap_text"]

_HAND = (200, 60, 210)
_OBJ = (60, 200, 60)
_KEPT = (255, 140, 0)
_DROPPED = (0, 0, 230)
_TEXT = (255, 255, 255)
_PANEL = (30, 30, 30)
_AFF = (0, 255, 255)
_BONE = (230, 120, 240)  # the hand skeleton (a lighter shade of the hand box colour)
_JOINT = (255, 255, 255)  # the keypoints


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


def wrap_text(items: list[str], prefix: str, width_px: int, scale: float) -> list[str]:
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


def _draw_keypoints(img: npt.NDArray[np.uint8], result: FrameResult) -> None:
    """Each detection's keypoints: the skeleton's bones (both ends visible) in the hand colour over a dark
    outline, then the points as small filled dots."""
    cv2 = _cv2()
    for _, pts, visible in keypoint_rows(result.detections):
        xy = np.round(pts).astype(np.int64)
        span = float(np.ptp(pts[visible], axis=0).max()) if visible.sum() > 1 else 0.0
        radius = 2 if span < 120 else 3
        bones = [(a, b) for a, b in connections_for(len(pts)) if visible[a] and visible[b]]
        for a, b in bones:
            cv2.line(img, (int(xy[a, 0]), int(xy[a, 1])), (int(xy[b, 0]), int(xy[b, 1])), (0, 0, 0), 3, cv2.LINE_AA)
        for a, b in bones:
            cv2.line(img, (int(xy[a, 0]), int(xy[a, 1])), (int(xy[b, 0]), int(xy[b, 1])), _BONE, 1, cv2.LINE_AA)
        for k in np.flatnonzero(visible).tolist():
            c = (int(xy[k, 0]), int(xy[k, 1]))
            cv2.circle(img, c, radius + 1, (0, 0, 0), -1, cv2.LINE_AA)
            cv2.circle(img, c, radius, _JOINT, -1, cv2.LINE_AA)


def annotate(
    result: FrameResult,
    *,
    cells: bool = True,
    bars: bool = True,
    ground_truth: bool = True,
    hand_classes: tuple[str, ...] = ("hand",),
    last_activity: str | None = None,
    keypoints: bool = True,
) -> npt.NDArray[np.uint8]:
    """The frame's colour image with PARC's results drawn over it (a new array)."""
    cv2 = _cv2()
    img = result.frame.color.copy()
    h, w = img.shape[:2]
    font = cv2.FONT_HERSHEY_SIMPLEX
    det = result.detections
    names = det.names
    depth = det.depth
    dres = result.depth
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
    if keypoints:
        _draw_keypoints(img, result)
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
        act_lines = wrap_text([act or "-"], "activity: ", panel_w - 8, 0.4)
        nxt_lines = wrap_text([s for s, _ in belief.next_actions[:3]], "next: ", panel_w - 8, 0.4)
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


class VideoSink:
    """Writes every result as an annotated frame to ``path`` (see the module docstring).

    ``fps``: frame rate of the file; None (the default): the source's, measured from the frames' timestamps
    (the first interval, snapped to a common rate within 2 %: 15, 25, 29.97, 30 …; 30 when the frames have no
    timestamps). Frames are placed by their timestamps: a gap in the source (dropped frames, a stalled camera;
    at most :attr:`MAX_GAP_S` seconds) repeats the previous frame, so the video plays at the source's speed.
    ``codec``: a FourCC for OpenCV (default for ``.mp4``/``.mov``/
    ``.m4v``: H.264 through an installed ``ffmpeg``, else OpenCV's ``avc1`` when its build has it, else ``mp4v``;
    ``MJPG`` for ``.avi``/``.mkv``); giving one uses OpenCV. ``every``: keep one frame in ``every`` (smaller files);
    ``cells``/``bars``/``ground_truth``/``keypoints``: what to draw; ``crash_safe``: for MP4 targets written by OpenCV, also keep
    the playable ``NAME.partial.avi`` copy while running (default True; removed at a clean close).

    ``codec_used`` says what was written (e.g. ``"h264 (ffmpeg libx264, fragmented MP4)"`` or ``"mp4v"``);
    ``fps_used`` the rate written (None before the first frames).
    """

    #: Longest gap between two frames' timestamps filled with repeated frames (seconds); beyond it the
    #: video goes on from the next frame (a paused live camera does not make minutes of still video).
    MAX_GAP_S = 10.0
    #: Frame rates an estimate within 2 % snaps to.
    COMMON_RATES = (5.0, 6.0, 10.0, 12.0, 15.0, 20.0, 23.976, 24.0, 25.0, 29.97, 30.0, 48.0, 50.0, 59.94, 60.0)

    def __init__(
        self,
        path: str | Path,
        *,
        fps: float | None = None,
        codec: str | None = None,
        every: int = 1,
        cells: bool = True,
        bars: bool = True,
        ground_truth: bool = True,
        crash_safe: bool = True,
        keypoints: bool = True,
    ) -> None:
        self.path = Path(path)
        if fps is not None and (isinstance(fps, bool) or not isinstance(fps, int | float) or not fps > 0):
            msg = f"VideoSink.fps: expected a frame rate > 0 (or none: the source's), found {fps!r}"
            raise SinkError(msg)
        self.fps: float | None = float(fps) if fps is not None else None
        self.fps_used: float | None = self.fps
        self._pending: tuple[npt.NDArray[np.uint8], int] | None = None  # first frame, until the rate is known
        self._t0: int | None = None  # timestamp of the file's first frame (ns)
        self._slots = 0  # frames in the file (repeats included)
        self._last_img: npt.NDArray[np.uint8] | None = None
        self.mp4 = self.path.suffix.lower() in MP4_SUFFIXES
        if codec is not None and len(codec) != 4:
            msg = f"VideoSink.codec: expected a 4-character FourCC such as 'mp4v' or 'MJPG', found {codec!r}"
            raise SinkError(msg)
        self.codec = codec
        self.crash_safe = bool(crash_safe)
        self.every = max(1, int(every))
        self.cells, self.bars, self.ground_truth = cells, bars, ground_truth
        self.keypoints = bool(keypoints)
        self.codec_used: str | None = None
        self._outs: list[CvVideoFile | FfmpegVideoPipe] = []
        self._size: tuple[int, int] | None = None
        self._count = 0
        self.frames_written = 0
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

    @property
    def partial(self) -> Path | None:
        """The crash-safe copy written alongside an MP4 target (None when there is none)."""
        return partial_path(self.path) if len(self._outs) > 1 else None

    def _open(self, size: tuple[int, int], fps: float) -> None:
        self._size = size
        self.fps_used = fps
        ff = ffmpeg_h264() if self.mp4 and self.codec is None else None
        if ff is not None:
            self._outs = [FfmpegVideoPipe(ff[0], ff[1], self.path, fps, size)]
            self.codec_used = f"h264 (ffmpeg {ff[1]}, fragmented MP4)"
            return
        fourcc = self.codec or "MJPG"
        if self.mp4 and self.codec is None:
            fourcc = "avc1" if opencv_h264(self.path.parent) else "mp4v"
            if fourcc == "mp4v":
                warnings.warn(
                    f"{self.path}: written as MPEG-4 Part 2 (mp4v): this OpenCV build has no H.264 encoder and no "
                    "ffmpeg binary was found; for H.264 install the video extra (pip install 'parc-robotics[video]', an "
                    "ffmpeg binary of its own), an ffmpeg on the PATH, or set PARC_FFMPEG",
                    VideoCodecWarning,
                    stacklevel=4,
                )
        self.codec_used = "h264 (opencv)" if fourcc == "avc1" else fourcc
        if self.mp4 and self.crash_safe:
            # an MP4 is unreadable until closed: write it under a hidden name, renamed at close, and keep a
            # AVI copy meanwhile (it plays up to its last frame when the process is killed)
            self._outs = [
                CvVideoFile(self.path.with_name(f".{self.path.name}.writing{self.path.suffix}"), fourcc, fps, size),
                CvVideoFile(partial_path(self.path), "mp4v", fps, size),
            ]
        else:
            self._outs = [CvVideoFile(self.path, fourcc, fps, size)]

    def write(self, result: FrameResult) -> None:
        if self._closed:
            msg = f"{self.path}: the video sink was closed"
            raise SinkError(msg)
        if result.activity is not None:
            self._last_activity = result.activity.symbol
        if result.frame.meta.get("sequence_start"):
            self._last_activity = None
        if result.final:  # an activity flushed at the end of a sequence: its frame was written
            return
        self._count += 1
        if (self._count - 1) % self.every:
            return
        img = annotate(
            result,
            cells=self.cells,
            bars=self.bars,
            ground_truth=self.ground_truth,
            last_activity=self._last_activity,
            keypoints=self.keypoints,
        )
        t = int(result.frame.timestamp_ns)
        if not self._outs:
            if self.fps is None and self._pending is None:
                self._pending = (img, t)  # the rate comes from the next frame's timestamp
                return
            fps = self.fps if self.fps is not None else self._rate(self._pending, t)
            self._open((img.shape[1], img.shape[0]), fps)
            if self._pending is not None:
                first, self._pending = self._pending, None
                self._place(*first)
        self._place(img, t)

    def _rate(self, first: tuple[npt.NDArray[np.uint8], int] | None, t: int) -> float:
        """The source's frame rate from two timestamps (30 without usable ones), snapped to a common rate."""
        dt = t - first[1] if first is not None and first[1] >= 0 and t >= 0 else 0
        if not 0 < dt < 10**10:
            return 30.0
        fps = 1e9 / dt
        near = min(self.COMMON_RATES, key=lambda r: abs(r - fps))
        return near if abs(near - fps) <= 0.02 * near else round(fps, 3)

    def _place(self, img: npt.NDArray[np.uint8], t: int) -> None:
        """Write ``img`` at its timestamp ``t``: repeat the previous frame over a gap first (see the class)."""
        size = (img.shape[1], img.shape[0])
        if size != self._size:
            cv2 = _cv2()
            assert self._size is not None
            img = cv2.resize(img, self._size)
        fps = self.fps_used or 30.0
        if t >= 0 and self._t0 is None:
            self._t0 = t
        if t >= 0 and self._t0 is not None and self._last_img is not None:
            target = round((t - self._t0) * fps / 1e9)
            gap = target - self._slots
            if gap > fps * self.MAX_GAP_S or target < self._slots - 1:  # a long pause, or time went back
                self._t0 = t - round(self._slots * 1e9 / fps)  # go on from here
            else:
                for _ in range(gap):
                    self._emit(self._last_img)
        self._emit(img)
        self._last_img = img
        self.frames_written += 1

    def _emit(self, img: npt.NDArray[np.uint8]) -> None:
        for out in self._outs:
            out.write(img)
        self._slots += 1

    def close(self) -> None:
        if self._closed:
            return
        if self._pending is not None and not self._outs:  # one frame only: its rate cannot be measured
            try:
                img, t = self._pending
                self._pending = None
                self._open((img.shape[1], img.shape[0]), 30.0)
                self._place(img, t)
            except SinkError:
                self._closed = True
                for out in self._outs:
                    with contextlib.suppress(SinkError, OSError):
                        out.close()
                raise
        self._closed = True
        outs, self._outs = self._outs, []
        errors: list[str] = []
        for k, out in enumerate(outs):
            try:
                if isinstance(out, CvVideoFile):
                    out.close(verify=k == 0 and len(outs) > 1)  # an MP4 that OpenCV wrote: check it is whole
                else:
                    out.close()
            except SinkError as err:
                errors.append(str(err))
        if errors:
            raise SinkError("; ".join(errors))
        if len(outs) > 1:  # the MP4 is complete: put it in place, drop the crash-safe copy
            try:
                outs[0].path.replace(self.path)
            except OSError as err:
                msg = f"{self.path}: cannot move the finished video into place ({err.strerror or err})"
                raise SinkError(msg) from err
            with contextlib.suppress(OSError):
                outs[1].path.unlink()

    def __enter__(self) -> VideoSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
