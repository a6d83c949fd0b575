"""YOLO detectors exported to ONNX (YOLOv5, YOLOv8, YOLO11 layouts) run with ONNX Runtime on the CPU — how
users bring their own classes: train with the tool of their choice, export ONNX, give the class-name list.

Output layouts (``layout="auto"`` tells them apart from the output shape and the number of class names N):

- ``v8`` (YOLOv8 / YOLO11): ``1 × (4 + N) × K``, rows ``cx, cy, w, h, score_1..N`` in input pixels;
- ``v5`` (YOLOv5 / YOLOv7): ``1 × K × (5 + N)``, rows ``cx, cy, w, h, objectness, p_1..N`` (score =
  objectness × p);
- ``e2e`` (exports with NMS built in, YOLOv10 / ``nms=True``): ``1 × K × 6``, rows
  ``x1, y1, x2, y2, score, class_id``; a class id outside the name list raises :class:`PerceptionError`.

Pre-processing: the BGR frame is letterboxed (aspect kept, grey 114 padding, as Ultralytics does) to the
model's input size, converted to RGB, scaled to [0, 1], CHW. Boxes are mapped back to frame pixels, then
thresholded at ``confidence`` and suppressed with class-aware NMS at IoU ``nms``. At construction the model
is loaded and run once on a blank image, so a corrupt file or a class list that does not match the model's
outputs fails there, with the file named.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import ConfigError, PerceptionError, require
from parc.frames import Frame
from parc.perception.detectors.base import check_file, nms, read_class_names, register_detector
from parc.perception.types import Detections

__all__ = ["OnnxDetector", "letterbox"]


def letterbox(
    image: npt.NDArray[np.uint8], size: tuple[int, int], *, pad_value: int = 114
) -> tuple[npt.NDArray[np.uint8], float, tuple[int, int]]:
    """Resize keeping the aspect ratio into ``size`` = (w, h), padding centred. Returns (image, scale, (px, py))."""
    h0, w0 = image.shape[:2]
    tw, th = size
    r = min(tw / w0, th / h0)
    nw, nh = max(1, round(w0 * r)), max(1, round(h0 * r))
    try:
        import cv2

        resized = cv2.resize(image, (nw, nh), interpolation=cv2.INTER_LINEAR) if (nw, nh) != (w0, h0) else image
    except ImportError:
        ys = np.minimum(((np.arange(nh) + 0.5) / r).astype(np.int64), h0 - 1)
        xs = np.minimum(((np.arange(nw) + 0.5) / r).astype(np.int64), w0 - 1)
        resized = image[ys[:, None], xs[None, :]]
    px, py = (tw - nw) // 2, (th - nh) // 2
    out = np.full((th, tw, 3), pad_value, np.uint8)
    out[py : py + nh, px : px + nw] = resized
    return out, r, (px, py)


@register_detector("onnx")
class OnnxDetector:
    """ONNX Runtime YOLO detector (see the module docstring).

    ``model`` (.onnx file), ``names`` (file or list, in the model's class order); ``input_size`` (int or
    (w, h); required only when the model's input size is dynamic, default 640); ``confidence``; ``nms`` (IoU);
    ``layout`` (``auto`` | ``v5`` | ``v8`` | ``e2e``); ``keep_classes``; ``threads`` (ONNX Runtime intra-op threads).
    """

    def __init__(
        self,
        model: str | Path,
        names: str | Path | Sequence[str],
        *,
        input_size: int | tuple[int, int] | None = None,
        confidence: float = 0.25,
        nms: float = 0.45,
        layout: str = "auto",
        keep_classes: Sequence[str] | None = None,
        max_detections: int = 100,
        threads: int | None = None,
    ) -> None:
        path = check_file(model, "ONNX model")
        self._names = read_class_names(names)
        if layout not in ("auto", "v5", "v8", "e2e"):
            msg = f"onnx.layout: expected 'auto', 'v5', 'v8' or 'e2e', found {layout!r}"
            raise ConfigError(msg)
        if not (0 <= confidence <= 1) or not (0 < nms <= 1):
            msg = f"onnx: expected confidence in [0, 1] and nms in (0, 1], found confidence={confidence!r}, nms={nms!r}"
            raise ConfigError(msg)
        ort: Any = require("onnxruntime", "onnx")
        opts = ort.SessionOptions()
        opts.log_severity_level = 3
        if threads is not None:
            opts.intra_op_num_threads = int(threads)
        try:
            sess = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own pybind exception types
            msg = f"{path}: ONNX Runtime cannot load this model: {str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__}"
            raise PerceptionError(msg) from err
        inputs = sess.get_inputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4:
            shapes = [tuple(i.shape) for i in inputs]
            msg = f"{path}: expected one image input of shape (1, 3, H, W), found inputs {shapes}"
            raise PerceptionError(msg)
        ishape = inputs[0].shape
        static_hw = isinstance(ishape[2], int) and isinstance(ishape[3], int)
        if static_hw:
            size = (int(ishape[3]), int(ishape[2]))
            if input_size is not None and _size(input_size) != size:
                msg = f"{path}: the model's input is fixed at {size[0]}×{size[1]}, found input_size={input_size!r}"
                raise ConfigError(msg)
        else:
            size = _size(input_size if input_size is not None else 640)
        self._sess = sess
        self._r, self._pad = 1.0, (0, 0)
        self._input = inputs[0].name
        self._dtype = np.float16 if "float16" in inputs[0].type else np.float32
        self.model = path
        self.input_size = size
        self.confidence = float(confidence)
        self.nms = float(nms)
        self.max_detections = int(max_detections)
        self._keep: npt.NDArray[np.bool_] | None = None
        if keep_classes is not None:
            unknown = sorted(set(keep_classes) - set(self._names))
            if unknown:
                msg = f"onnx.keep_classes: unknown classes {unknown}; the model's classes are {list(self._names)}"
                raise ConfigError(msg)
            self._keep = np.array([n in keep_classes for n in self._names], bool)
        # run once: validates the model end to end and fixes the layout against the class list
        try:
            out = self._run(np.full((size[1], size[0], 3), 114, np.uint8))
        except Exception as err:
            msg = f"{path}: running the model on a blank {size[0]}×{size[1]} image failed: {err}"
            raise PerceptionError(msg) from err
        self.layout = self._layout(out, layout)

    @property
    def class_names(self) -> tuple[str, ...]:
        return self._names

    def _layout(self, out: npt.NDArray[Any], layout: str) -> str:
        n = len(self._names)
        shape = tuple(out.shape)
        if len(shape) == 3 and shape[0] == 1:
            fits = {"v8": shape[1] == 4 + n, "v5": shape[2] == 5 + n, "e2e": shape[2] == 6}
            if layout != "auto" and fits[layout]:
                return layout
            if layout == "auto":
                which = [k for k, ok in fits.items() if ok]
                if len(which) == 1:
                    return which[0]
                if len(which) > 1:
                    msg = f"{self.model}: output {shape} fits the layouts {which} for {n} classes: set layout"
                    raise ConfigError(msg)
        msg = (
            f"{self.model}: output shape {shape} does not match {n} class names: expected (1, 4+{n}={4 + n}, K) "
            f"(YOLOv8/11), (1, K, 5+{n}={5 + n}) (YOLOv5) or (1, K, 6) (with NMS){'' if layout == 'auto' else f' for layout {layout!r}'}"
        )
        raise PerceptionError(msg)

    def _run(self, color: npt.NDArray[np.uint8]) -> npt.NDArray[Any]:
        img, self._r, self._pad = letterbox(color, self.input_size)
        blob = np.ascontiguousarray(img[:, :, ::-1].transpose(2, 0, 1)[None], dtype=np.float32) * np.float32(1 / 255.0)
        out = self._sess.run(None, {self._input: blob.astype(self._dtype, copy=False)})[0]
        return np.asarray(out)

    def detect(self, frame: Frame) -> Detections:
        out = self._run(frame.color).astype(np.float32)
        n = len(self._names)
        if self.layout == "e2e":
            return self._end_to_end(out[0], frame)
        if self.layout == "v8":
            rows = out[0].T
            boxes, scores = rows[:, :4], rows[:, 4 : 4 + n]
        else:
            rows = out[0]
            boxes, scores = rows[:, :4], rows[:, 4:5] * rows[:, 5 : 5 + n]
        if self._keep is not None:
            scores = np.where(self._keep[None, :], scores, 0.0)
        if scores.shape[0] == 0:
            return Detections.empty(self._names)
        cid = scores.argmax(axis=1)
        conf = scores[np.arange(scores.shape[0]), cid]
        sel = conf >= max(self.confidence, 1e-6)
        if not sel.any():
            return Detections.empty(self._names)
        b, cid, conf = boxes[sel].astype(np.float64), cid[sel], conf[sel]
        px, py = self._pad
        r = self._r
        w, h = frame.size
        xyxy = np.stack(
            [
                (b[:, 0] - b[:, 2] / 2 - px) / r,
                (b[:, 1] - b[:, 3] / 2 - py) / r,
                (b[:, 0] + b[:, 2] / 2 - px) / r,
                (b[:, 1] + b[:, 3] / 2 - py) / r,
            ],
            1,
        )
        xyxy[:, [0, 2]] = np.clip(xyxy[:, [0, 2]], 0, w)
        xyxy[:, [1, 3]] = np.clip(xyxy[:, [1, 3]], 0, h)
        idx = nms(xyxy, conf, self.nms, cid, max_detections=self.max_detections)
        return Detections(xyxy[idx], conf[idx], cid[idx], self._names)

    def _end_to_end(self, rows: npt.NDArray[np.float32], frame: Frame) -> Detections:
        conf = rows[:, 4]
        cid = np.rint(rows[:, 5]).astype(np.int64)
        sel = conf >= max(self.confidence, 1e-6)
        if self._keep is not None:
            sel &= self._keep[np.clip(cid, 0, len(self._names) - 1)]
        if not sel.any():
            return Detections.empty(self._names)
        rows, conf, cid = rows[sel], conf[sel], cid[sel]
        if cid.min() < 0 or cid.max() >= len(self._names):
            msg = f"{self.model}: class id {int(cid.max())} in the output, but only {len(self._names)} class names were given"
            raise PerceptionError(msg)
        xyxy = rows[:, :4].astype(np.float64)
        _unletterbox(xyxy, self._r, self._pad, frame.size)
        order = np.argsort(-conf, kind="stable")[: self.max_detections]
        return Detections(xyxy[order], conf[order], cid[order], self._names)


def _unletterbox(xyxy: npt.NDArray[np.float64], r: float, pad: tuple[int, int], size: tuple[int, int]) -> None:
    xyxy[:, [0, 2]] = np.clip((xyxy[:, [0, 2]] - pad[0]) / r, 0, size[0])
    xyxy[:, [1, 3]] = np.clip((xyxy[:, [1, 3]] - pad[1]) / r, 0, size[1])


def _size(s: int | tuple[int, int] | Sequence[int]) -> tuple[int, int]:
    if isinstance(s, int):
        out = (s, s)
    else:
        vals = tuple(int(x) for x in s)
        if len(vals) != 2:
            msg = f"onnx.input_size: expected an int or (w, h), found {s!r}"
            raise ConfigError(msg)
        out = (vals[0], vals[1])
    if out[0] <= 0 or out[1] <= 0:
        msg = f"onnx.input_size: expected positive sizes, found {s!r}"
        raise ConfigError(msg)
    return out
