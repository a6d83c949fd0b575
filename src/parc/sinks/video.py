"""Annotated video writer: :class:`VideoSink` draws PARC's results over every frame and writes a video file.

Drawn on each frame: the detection boxes (class and Algorithm 1 depth), the depth cells of each box
(kept cells in blue, dropped ones in red, as the paper's Fig. 2), the best hand–object affordance as a
line with its probability, the goal probability bars, the current activity, the predicted next actions and,
for simulated input, the ground truth. Uses OpenCV's ``VideoWriter`` (``mp4v`` for ``.mp4``, ``MJPG`` for
``.avi``; set ``codec`` to choose).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import SinkError, require
from parc.events import FrameResult

__all__ = ["VideoSink", "annotate"]

_HAND = (200, 60, 210)
_OBJ = (60, 200, 60)
_KEPT = (255, 140, 0)
_DROPPED = (0, 0, 230)
_TEXT = (255, 255, 255)
_PANEL = (30, 30, 30)


def _cv2() -> Any:
    return require("cv2", "vision")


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
        cv2.putText(img, label, (x1 + 2, max(12, y1 - 4)), font, 0.4, col, 1, cv2.LINE_AA)
    if result.affordances:
        a = result.affordances[0]
        if a.hand < len(det) and a.obj < len(det):
            ctr = det.centers
            p1 = (int(ctr[a.hand, 0]), int(ctr[a.hand, 1]))
            p2 = (int(ctr[a.obj, 0]), int(ctr[a.obj, 1]))
            thick = 1 + int(3 * a.probability)
            cv2.line(img, p1, p2, (0, 255, 255), thick, cv2.LINE_AA)
            mid = ((p1[0] + p2[0]) // 2 + 4, (p1[1] + p2[1]) // 2)
            cv2.putText(img, f"{a.probability:.2f}", mid, font, 0.45, (0, 255, 255), 1, cv2.LINE_AA)
    belief = result.belief
    if bars and belief is not None:
        ranking = belief.ranking()[:6]
        panel_h = 18 * (len(ranking) + 3) + 8
        x0, y0 = 8, 8
        sub = img[y0 : min(h, y0 + panel_h), x0 : min(w, x0 + 250)]
        sub[:] = (sub.astype(np.uint16) * 2 // 5 + np.array(_PANEL, np.uint16) * 3 // 5).astype(np.uint8)
        y = y0 + 16
        for g, p in ranking:
            cv2.rectangle(img, (x0 + 92, y - 10), (x0 + 92 + int(120 * p), y), (0, 200, 255), -1)
            cv2.putText(img, f"{g[:13]}", (x0 + 4, y), font, 0.4, _TEXT, 1, cv2.LINE_AA)
            cv2.putText(img, f"{p:.2f}", (x0 + 216, y), font, 0.4, _TEXT, 1, cv2.LINE_AA)
            y += 18
        act = result.activity.symbol if result.activity is not None else last_activity
        cv2.putText(img, f"activity: {act or '-'}", (x0 + 4, y), font, 0.4, (120, 255, 120), 1, cv2.LINE_AA)
        y += 18
        nxt = ", ".join(s for s, _ in belief.next_actions[:3]) or "-"
        cv2.putText(img, f"next: {nxt}"[:44], (x0 + 4, y), font, 0.38, _TEXT, 1, cv2.LINE_AA)
    gt = result.ground_truth
    if ground_truth and gt:
        txt = f"truth: {gt.get('goal', '?')} | {gt.get('performed') or gt.get('action') or '-'}"
        if gt.get("noise") not in (None, "grasp"):
            txt += f" ({gt['noise']})"
        cv2.putText(img, txt, (8, h - 10), font, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, txt, (8, h - 10), font, 0.45, _TEXT, 1, cv2.LINE_AA)
    return img


class VideoSink:
    """Writes every result as an annotated frame to ``path`` (see the module docstring).

    ``fps``: frame rate of the file (default 30); ``codec``: a FourCC (default ``mp4v`` for ``.mp4``/``.mov``,
    ``MJPG`` otherwise); ``every``: keep one frame in ``every`` (smaller files); ``cells``/``bars``/
    ``ground_truth``: what to draw.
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
    ) -> None:
        self.path = Path(path)
        self.fps = float(fps)
        suffix = self.path.suffix.lower()
        self.codec = codec or ("mp4v" if suffix in (".mp4", ".m4v", ".mov") else "MJPG")
        if len(self.codec) != 4:
            msg = f"VideoSink.codec: expected a 4-character FourCC such as 'mp4v' or 'MJPG', found {self.codec!r}"
            raise SinkError(msg)
        self.every = max(1, int(every))
        self.cells, self.bars, self.ground_truth = cells, bars, ground_truth
        self._writer: Any = None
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

    def _open(self, size: tuple[int, int]) -> None:
        cv2 = _cv2()
        writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*self.codec), self.fps, size)
        if not writer.isOpened():
            msg = (
                f"{self.path}: OpenCV cannot open a video writer with codec {self.codec!r} (try an .avi path with MJPG)"
            )
            raise SinkError(msg)
        self._writer = writer
        self._size = size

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

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._writer is not None:
            self._writer.release()
            self._writer = None
