"""YOLOv3-family detectors (YOLOv3, YOLOv3-tiny, Yolo-Fastest) from Darknet cfg + weights + names, run with
OpenCV DNN on the CPU — the paper's model family.

Needs ``opencv-python-headless<5`` (OpenCV 5 removed ``cv2.dnn.readNetFromDarknet``). Everything is checked
at construction: the files exist, the class list has as many names as the cfg's ``[yolo] classes=``, and the
weights file has exactly the size the cfg implies (OpenCV silently accepts a truncated weights file).

Pre-processing: the BGR frame is resized (stretched, as Darknet does) to ``input_size``, scaled to [0, 1] and
converted to RGB. A row's score is OpenCV's class confidence (objectness × class probability); boxes above
``confidence`` go through class-aware NMS with IoU ``nms``.

Model files are given as paths (``cfg``, ``weights``, ``names``) or as an asset of :mod:`parc.assets`
(``model="yolo-fastest-1.1-xl"``: cfg, weights and ``coco.names`` are fetched once into the user cache and
reused; a path given as well overrides that file). With neither, ``model`` defaults to
``yolo-fastest-1.1-xl`` (COCO, 80 classes), the real-camera default.

Example (Yolo-Fastest-XL on COCO, at the real-camera input size)::

    det = create_detector("darknet", model="yolo-fastest-1.1-xl", input_size=320, confidence=0.3)
    det = create_detector("darknet", cfg="my.cfg", weights="my.weights", names="my.names")
    dets = det.detect(frame)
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

__all__ = ["DarknetDetector", "darknet_weight_count", "parse_darknet_cfg"]


def parse_darknet_cfg(path: str | Path) -> list[tuple[str, dict[str, str]]]:
    """The sections of a Darknet cfg as (type, options) in order."""
    p = Path(path)
    sections: list[tuple[str, dict[str, str]]] = []
    try:
        lines = p.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as err:
        msg = f"{p}: cannot read the Darknet cfg: {err.strerror or err}"
        raise PerceptionError(msg) from err
    for lineno, raw in enumerate(lines, 1):
        line = raw.split("#", 1)[0].strip()
        if not line or line.startswith(";"):
            continue
        if line.startswith("[") and line.endswith("]"):
            sections.append((line[1:-1].strip().lower(), {}))
        elif "=" in line and sections:
            k, v = line.split("=", 1)
            sections[-1][1][k.strip()] = v.strip()
        else:
            msg = f"{p}:{lineno}: expected '[section]' or 'key=value' in a Darknet cfg, found {raw.strip()!r}"
            raise PerceptionError(msg)
    if not sections or sections[0][0] not in ("net", "network"):
        msg = f"{p}: expected a Darknet cfg starting with a [net] section, found {sections[0][0] if sections else 'nothing'!r}"
        raise PerceptionError(msg)
    return sections


def darknet_weight_count(sections: list[tuple[str, dict[str, str]]]) -> int | None:
    """Number of float32 parameters the cfg implies, or None when a layer type is not understood."""
    channels: list[int] = []
    c = int(sections[0][1].get("channels", 3))
    total = 0
    for kind, opt in sections[1:]:
        if kind in ("convolutional", "conv"):
            filters = int(opt.get("filters", 1))
            size = int(opt.get("size", 1))
            groups = int(opt.get("groups", 1))
            bn = int(opt.get("batch_normalize", 0))
            total += filters + filters * (c // groups) * size * size + (3 * filters if bn else 0)
            c = filters
        elif kind == "route":
            idx = len(channels)
            layers = [int(x) for x in opt["layers"].split(",")]
            c = sum(channels[x if x >= 0 else idx + x] for x in layers) // int(opt.get("groups", 1))
        elif kind in ("shortcut", "upsample", "maxpool", "dropout", "yolo", "avgpool", "region", "scale_channels"):
            pass
        else:
            return None
        channels.append(c)
    return total


@register_detector("darknet")
class DarknetDetector:
    """OpenCV-DNN Darknet detector (see the module docstring).

    ``model`` (an asset name, see :mod:`parc.assets`) or ``cfg``, ``weights``, ``names`` (file or list);
    ``input_size`` (int or (w, h), multiples of 32; default: the cfg's); ``confidence`` threshold; ``nms``
    IoU threshold; ``keep_classes``: only report these classes.
    """

    DEFAULT_MODEL = "yolo-fastest-1.1-xl"

    def __init__(
        self,
        cfg: str | Path | None = None,
        weights: str | Path | None = None,
        names: str | Path | Sequence[str] | None = None,
        *,
        model: str | None = None,
        input_size: int | tuple[int, int] | None = None,
        confidence: float = 0.25,
        nms: float = 0.45,
        keep_classes: Sequence[str] | None = None,
        max_detections: int = 100,
    ) -> None:
        if model is None and cfg is None and weights is None:
            model = self.DEFAULT_MODEL
        if model is not None:
            cfg, weights, names = _asset_files(model, cfg, weights, names)
        if cfg is None or weights is None or names is None:
            missing = [k for k, v in (("cfg", cfg), ("weights", weights), ("names", names)) if v is None]
            msg = f"darknet: expected cfg, weights and names (or model=ASSET), missing {missing}"
            raise ConfigError(msg)
        self.model = model
        cfg_p = check_file(cfg, "Darknet cfg")
        w_p = check_file(weights, "Darknet weights")
        self._names = read_class_names(names)
        sections = parse_darknet_cfg(cfg_p)
        yolo_classes = {int(o.get("classes", -1)) for k, o in sections if k in ("yolo", "region")}
        if not yolo_classes:
            msg = f"{cfg_p}: expected a YOLO detector cfg with [yolo] layers, found none"
            raise PerceptionError(msg)
        if yolo_classes != {len(self._names)}:
            msg = f"{names}: expected {sorted(yolo_classes)} class names as the cfg's [yolo] classes= says ({cfg_p}), found {len(self._names)}"
            raise PerceptionError(msg)
        expected = darknet_weight_count(sections)
        if expected is not None:
            with w_p.open("rb") as fh:
                head = np.frombuffer(fh.read(12), np.int32)
            if head.size < 3:
                msg = f"{w_p}: expected a Darknet weights file, found {w_p.stat().st_size} bytes"
                raise PerceptionError(msg)
            major, minor = int(head[0]), int(head[1])
            header = 20 if (major * 10 + minor >= 2 and major < 1000 and minor < 1000) else 16
            want = header + 4 * expected
            have = w_p.stat().st_size
            if have != want:
                msg = f"{w_p}: expected {want} bytes for the cfg {cfg_p.name} ({expected} parameters), found {have} (truncated, corrupt or another model's weights)"
                raise PerceptionError(msg)
        net_opt = sections[0][1]
        if input_size is None:
            size = (int(net_opt.get("width", 416)), int(net_opt.get("height", 416)))
        elif isinstance(input_size, int):
            size = (input_size, input_size)
        else:
            size = (int(input_size[0]), int(input_size[1]))
        if size[0] <= 0 or size[1] <= 0 or size[0] % 32 or size[1] % 32:
            msg = f"darknet.input_size: expected positive multiples of 32, found {input_size!r}"
            raise ConfigError(msg)
        if not (0 <= confidence <= 1) or not (0 < nms <= 1):
            msg = f"darknet: expected confidence in [0, 1] and nms in (0, 1], found confidence={confidence!r}, nms={nms!r}"
            raise ConfigError(msg)
        cv2: Any = require("cv2", "vision")
        if not hasattr(cv2.dnn, "readNetFromDarknet"):
            msg = f"OpenCV {cv2.__version__} has no Darknet loader (removed in OpenCV 5): install opencv-python-headless<5"
            raise PerceptionError(msg)
        try:
            net = cv2.dnn.readNetFromDarknet(str(cfg_p), str(w_p))
        except cv2.error as err:
            msg = f"{cfg_p} + {w_p}: OpenCV cannot load this Darknet model: {str(err).strip().splitlines()[-1]}"
            raise PerceptionError(msg) from err
        if net.empty():
            msg = f"{cfg_p} + {w_p}: OpenCV loaded an empty network"
            raise PerceptionError(msg)
        net.setPreferableBackend(cv2.dnn.DNN_BACKEND_OPENCV)
        net.setPreferableTarget(cv2.dnn.DNN_TARGET_CPU)
        self._cv2 = cv2
        self._net = net
        self._out_names = list(net.getUnconnectedOutLayersNames())
        self.input_size = size
        self.confidence = float(confidence)
        self.nms = float(nms)
        self.max_detections = int(max_detections)
        self.cfg, self.weights = cfg_p, w_p
        self._keep: npt.NDArray[np.bool_] | None = None
        if keep_classes is not None:
            unknown = sorted(set(keep_classes) - set(self._names))
            if unknown:
                msg = f"darknet.keep_classes: unknown classes {unknown}; the model's classes are {list(self._names)}"
                raise ConfigError(msg)
            self._keep = np.array([n in keep_classes for n in self._names], bool)

    @property
    def class_names(self) -> tuple[str, ...]:
        return self._names

    def raw_outputs(self, frame: Frame) -> list[npt.NDArray[np.float32]]:
        """The network's output rows (cx, cy, w, h normalised; objectness; per-class confidences)."""
        blob = self._cv2.dnn.blobFromImage(frame.color, 1 / 255.0, self.input_size, swapRB=True, crop=False)
        self._net.setInput(blob)
        return list(self._net.forward(self._out_names))

    def detect(self, frame: Frame) -> Detections:
        outs = self.raw_outputs(frame)
        rows = np.concatenate([o.reshape(-1, o.shape[-1]) for o in outs], 0)
        rows = rows[rows[:, 4] >= max(self.confidence, 1e-6)]  # class confidence ≤ objectness: a cheap pre-filter
        return decode_rows(
            rows[:, :4],
            rows[:, 5:],
            frame.size,
            self._names,
            confidence=self.confidence,
            iou=self.nms,
            keep=self._keep,
            max_detections=self.max_detections,
        )


def _asset_files(
    model: str,
    cfg: str | Path | None,
    weights: str | Path | None,
    names: str | Path | Sequence[str] | None,
) -> tuple[str | Path, str | Path, str | Path | Sequence[str]]:
    """cfg, weights and names of a model asset (``parc.assets``); files given explicitly win."""
    from parc import assets

    if model not in assets.ASSETS:
        msg = f"darknet.model: unknown asset {model!r}; expected one of {sorted(assets.ASSETS)} (or give cfg/weights/names)"
        raise ConfigError(msg)
    files = {f.name for f in assets.ASSETS[model].files}

    def pick(ext: str) -> Path:
        found = sorted(f for f in files if f.endswith(ext))
        if not found:
            msg = f"darknet.model: asset {model!r} has no {ext} file (its files: {sorted(files)})"
            raise ConfigError(msg)
        return assets.fetch_file(model, found[0])

    return (
        cfg if cfg is not None else pick(".cfg"),
        weights if weights is not None else pick(".weights"),
        names if names is not None else pick(".names"),
    )


def decode_rows(
    cxcywh: npt.NDArray[Any],
    scores: npt.NDArray[Any],
    size: tuple[int, int],
    names: tuple[str, ...],
    *,
    confidence: float,
    iou: float,
    keep: npt.NDArray[np.bool_] | None = None,
    max_detections: int = 100,
) -> Detections:
    """Normalised (cx, cy, w, h) rows with per-class scores → thresholded, NMS-ed pixel Detections."""
    if keep is not None:
        scores = np.where(keep[None, :], scores, 0.0)
    cid = scores.argmax(axis=1) if scores.shape[0] else np.zeros(0, np.int64)
    conf = scores[np.arange(scores.shape[0]), cid] if scores.shape[0] else np.zeros(0)
    sel = conf >= max(confidence, 1e-6)
    if not sel.any():
        return Detections.empty(names)
    b, cid, conf = cxcywh[sel].astype(np.float64), cid[sel], conf[sel]
    w, h = size
    xyxy = np.stack(
        [
            (b[:, 0] - b[:, 2] / 2) * w,
            (b[:, 1] - b[:, 3] / 2) * h,
            (b[:, 0] + b[:, 2] / 2) * w,
            (b[:, 1] + b[:, 3] / 2) * h,
        ],
        1,
    )
    xyxy[:, [0, 2]] = np.clip(xyxy[:, [0, 2]], 0, w)
    xyxy[:, [1, 3]] = np.clip(xyxy[:, [1, 3]], 0, h)
    idx = nms(xyxy, conf, iou, cid, max_detections=max_detections)
    return Detections(xyxy[idx], conf[idx], cid[idx], names)
