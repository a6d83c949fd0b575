"""Detectors: registry, NMS, marker (cv2 and numpy paths), darknet (shared Yolo-Fastest), onnx (tiny built graph)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from parc.errors import ConfigError, PerceptionError
from parc.frames import Frame
from parc.perception.detectors import Detector, available_detectors, create_detector, nms
from parc.perception.detectors.marker import DEFAULT_MARKERS, MarkerClass, MarkerDetector, bgr_to_hsv

# ---------------------------------------------------------------------------------------------- registry


def test_registry_lists_builtins_and_rejects_unknown() -> None:
    assert {"marker", "darknet", "onnx"} <= set(available_detectors())
    with pytest.raises(ConfigError, match=r"detector 'yolo9': unknown kind; expected one of darknet, marker"):
        create_detector("yolo9")
    with pytest.raises(ConfigError, match=r"detector 'marker': bad option 'colour' \(expected classes, colors"):
        create_detector("marker", colour={"a": (0, 0, 255)})


def test_nms_class_aware() -> None:
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [0, 0, 10, 10], [50, 50, 60, 60]], np.float32)
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    assert nms(boxes, scores, 0.5).tolist() == [0, 3]
    assert nms(boxes, scores, 0.5, np.array([0, 0, 1, 0])).tolist() == [0, 2, 3]
    assert nms(np.zeros((0, 4)), np.zeros(0), 0.5).tolist() == []


# ---------------------------------------------------------------------------------------------- marker


def _scene() -> np.ndarray:
    img = np.full((480, 640, 3), 200, np.uint8)  # light grey table
    img[100:200, 300:380] = (0, 0, 220)  # red block (BGR)
    img[300:360, 100:140] = (200, 60, 20)  # blue block
    yy, xx = np.mgrid[0:480, 0:640]
    img[(yy - 300) ** 2 + (xx - 500) ** 2 < 40**2] = (20, 200, 20)  # green disc
    img[250:330, 250:300] = (90, 140, 210)  # skin-like hand
    return img


@pytest.mark.parametrize("backend", ["cv2", "numpy"])
def test_marker_from_colors_finds_each_block(backend: str) -> None:
    colors = {"mug": (0, 0, 220), "kettle": (200, 60, 20), "ball": (20, 200, 20), "hand": (90, 140, 210)}
    det = MarkerDetector.from_colors(colors, backend=backend)
    assert isinstance(det, Detector)
    assert det.backend == backend
    d = det.detect(Frame(_scene()))
    got = {n: box for n, box in zip(d.names, d.xyxy.tolist(), strict=True)}
    assert sorted(got) == ["ball", "hand", "kettle", "mug"]
    assert got["mug"] == [300, 100, 380, 200]
    assert got["kettle"] == [100, 300, 140, 360]
    assert got["hand"] == [248, 248, 300, 332] or np.allclose(got["hand"], [250, 250, 300, 330], atol=4)
    assert np.allclose(got["ball"], [460, 260, 540, 340], atol=4)
    conf = dict(zip(d.names, d.confidence.tolist(), strict=True))
    assert conf["mug"] == pytest.approx(1.0)
    assert 0.7 < conf["ball"] < 0.85  # a disc fills π/4 of its box


def test_marker_backends_agree_and_hsv_matches_opencv() -> None:
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    ours = bgr_to_hsv(img).astype(int)
    ref = cv2.cvtColor(img, cv2.COLOR_BGR2HSV).astype(int)
    dh = np.abs(ours[..., 0] - ref[..., 0])
    assert np.minimum(dh, 180 - dh).max() <= 1
    assert np.abs(ours[..., 1:] - ref[..., 1:]).max() <= 1
    scene = _scene()
    scene[10:40, 10:30] = (0, 0, 220)  # a second red block
    a = MarkerDetector(DEFAULT_MARKERS, backend="cv2").detect(Frame(scene))
    b = MarkerDetector(DEFAULT_MARKERS, backend="numpy").detect(Frame(scene))
    ka = sorted(zip(a.names, map(tuple, a.xyxy.tolist()), strict=True))
    kb = sorted(zip(b.names, map(tuple, b.xyxy.tolist()), strict=True))
    assert ka == kb
    assert sum(n == "red" for n, _ in ka) == 2


def test_marker_min_area_max_per_class_and_hue_wrap() -> None:
    img = np.zeros((120, 160, 3), np.uint8)
    img[10:50, 10:50] = (0, 0, 255)  # pure red: hue 0, the wrap-around range must catch it
    img[60:64, 60:64] = (0, 0, 255)  # a speck: below min_area
    img[80:110, 100:150] = (60, 0, 255)  # red-magenta: hue ≈ 173
    det = MarkerDetector([MarkerClass("red", (170, 100, 100), (5, 255, 255), min_area=100)], downscale=2)
    d = det.detect(Frame(img))
    assert len(d) == 2
    det1 = MarkerDetector([MarkerClass("red", (170, 100, 100), (5, 255, 255), min_area=100)], max_per_class=1)
    one = det1.detect(Frame(img))
    assert len(one) == 1 and one.xyxy[0].tolist() == [100, 80, 152, 112]  # the larger one, snapped to the 4-grid


def test_marker_config_errors_and_dicts() -> None:
    with pytest.raises(ConfigError, match="hsv_low"):
        MarkerClass("x", (200, 0, 0), (10, 255, 255))
    with pytest.raises(ConfigError, match=r"expected a \(B, G, R\) triple"):
        MarkerClass.from_bgr("x", (0, 0, 300))
    with pytest.raises(ConfigError, match="at least one marker class"):
        MarkerDetector([])
    det = create_detector("marker", classes=[{"name": "mug", "bgr": [0, 0, 220]}, DEFAULT_MARKERS[0].to_dict()])
    assert det.class_names == ("mug", "blue")
    grey = MarkerClass.from_bgr("white", (240, 240, 240))
    assert (grey.hsv_low[0], grey.hsv_high[0]) == (0, 179)


def test_marker_empty_frame_gives_empty_detections() -> None:
    d = MarkerDetector().detect(Frame(np.zeros((48, 64, 3), np.uint8)))
    assert len(d) == 0 and d.class_names == tuple(m.name for m in DEFAULT_MARKERS)


# ---------------------------------------------------------------------------------------------- darknet


def _yolo(shared_data: Path, name: str = "yolo-fastest-1.1-xl") -> dict[str, Path]:
    m = shared_data / "models"
    return {"cfg": m / f"{name}.cfg", "weights": m / f"{name}.weights", "names": m / "coco.names"}


@pytest.fixture(scope="module")
def darknet_xl(shared_data: Path) -> Detector:
    pytest.importorskip("cv2")
    return create_detector("darknet", **_yolo(shared_data), input_size=320, confidence=0.3)


def test_darknet_finds_bottles_on_tum(darknet_xl: Detector, shared_data: Path) -> None:
    import cv2

    color: Any = cv2.imread(str(shared_data / "rgbd" / "tum_color.png"))
    frame = Frame(color)
    d = darknet_xl.detect(frame)
    bottles = sorted(d.confidence[np.array(d.names) == "bottle"].tolist(), reverse=True)
    chairs = sorted(d.confidence[np.array(d.names) == "chair"].tolist(), reverse=True)
    assert len(bottles) >= 3
    assert bottles[:3] == pytest.approx([0.85, 0.74, 0.60], abs=0.03)
    assert chairs[0] == pytest.approx(0.95, abs=0.03)
    assert (d.xyxy[:, 2] <= 640).all() and (d.xyxy[:, 3] <= 480).all() and (d.xyxy >= 0).all()


def test_darknet_bad_files(shared_data: Path, tmp_path: Path) -> None:
    pytest.importorskip("cv2")
    files = _yolo(shared_data)
    with pytest.raises(PerceptionError, match=r"nope\.weights: Darknet weights not found"):
        create_detector("darknet", **{**files, "weights": tmp_path / "nope.weights"})
    trunc = tmp_path / "trunc.weights"
    trunc.write_bytes(files["weights"].read_bytes()[:100_000])
    with pytest.raises(PerceptionError, match=r"trunc.weights: expected 3693964 bytes"):
        create_detector("darknet", **{**files, "weights": trunc})
    with pytest.raises(PerceptionError, match="another model's weights"):  # the small model's weights
        create_detector("darknet", **{**files, "weights": _yolo(shared_data, "yolo-fastest-1.1")["weights"]})
    with pytest.raises(PerceptionError, match=r"expected \[80\] class names.*found 3"):
        create_detector("darknet", **{**files, "names": ["hand", "mug", "kettle"]})
    bad_cfg = tmp_path / "bad.cfg"
    bad_cfg.write_text("[net]\nwidth=320\nthis is not a cfg line\n")
    with pytest.raises(PerceptionError, match=r"bad.cfg:3: expected '\[section\]'"):
        create_detector("darknet", **{**files, "cfg": bad_cfg})
    with pytest.raises(ConfigError, match="multiples of 32"):
        create_detector("darknet", **files, input_size=300)


def test_darknet_model_asset_resolves_files_and_finds_objects_on_tum(shared_data: Path) -> None:
    cv2 = pytest.importorskip("cv2")
    det: Any = create_detector("darknet", model="yolo-fastest-1.1-xl", input_size=320, confidence=0.3)
    assert det.model == "yolo-fastest-1.1-xl" and det.cfg.name == "yolo-fastest-1.1-xl.cfg"
    assert len(det.class_names) == 80 and det.class_names[0] == "person"
    d = det.detect(Frame(cv2.imread(str(shared_data / "rgbd" / "tum_color.png"))))
    assert sum(n == "bottle" for n in d.names) >= 3 and "chair" in d.names
    default: Any = create_detector("darknet", input_size=320)  # no files and no model: the real-camera default
    assert default.model == "yolo-fastest-1.1-xl"
    small: Any = create_detector("darknet", model="yolo-fastest-1.1", names=["x"] * 80)  # a file given wins
    assert small.cfg.name == "yolo-fastest-1.1.cfg" and small.class_names[0] == "x"
    with pytest.raises(ConfigError, match=r"unknown asset 'yolo-huge'.*yolo-fastest-1.1-xl"):
        create_detector("darknet", model="yolo-huge")
    with pytest.raises(ConfigError, match=r"missing \['names'\]"):
        create_detector("darknet", cfg=shared_data / "models" / "yolo-fastest-1.1.cfg", weights="w")


# ---------------------------------------------------------------------------------------------- onnx


def _tiny_yolo_onnx(path: Path, rows: np.ndarray, *, layout: str, size: int = 64) -> Path:
    """An ONNX graph whose output is the constant ``rows`` (+ 0 × mean(image)), in the v8 or v5 layout."""
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper, numpy_helper

    out = rows.T[None] if layout == "v8" else rows[None]
    const = numpy_helper.from_array(out.astype(np.float32), "const")
    zero = numpy_helper.from_array(np.zeros((), np.float32), "zero")
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["m"], keepdims=0),
        helper.make_node("Mul", ["m", "zero"], ["z"]),
        helper.make_node("Add", ["const", "z"], ["output0"]),
    ]
    graph = helper.make_graph(
        nodes,
        "tiny_yolo",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, size, size])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(out.shape))],
        initializer=[const, zero],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


# rows in input pixels (64×64 input): cx, cy, w, h, score(hand), score(mug)
_V8_ROWS = np.array(
    [
        [20, 20, 10, 10, 0.9, 0.0],  # hand, kept
        [21, 20, 10, 10, 0.8, 0.0],  # duplicate hand: suppressed by NMS
        [20, 20, 10, 10, 0.0, 0.7],  # mug on the same spot: another class, kept
        [50, 40, 8, 8, 0.0, 0.1],  # below the confidence threshold
    ],
    np.float32,
)


def test_onnx_v8_decoding_letterbox_and_nms(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    model = _tiny_yolo_onnx(tmp_path / "v8.onnx", _V8_ROWS, layout="v8")
    det = create_detector("onnx", model=model, names=["hand", "mug"], confidence=0.25, nms=0.45)
    assert det.layout == "v8"  # type: ignore[attr-defined]
    # 128×64 frame → scale 0.5, letterboxed with 16 px padding above and below
    d = det.detect(Frame(np.zeros((64, 128, 3), np.uint8)))
    assert d.names == ["hand", "mug"]
    assert d.confidence.tolist() == pytest.approx([0.9, 0.7])
    assert d.xyxy.tolist() == [[30.0, 0.0, 50.0, 18.0], [30.0, 0.0, 50.0, 18.0]]  # y: (15-16)/0.5 → 0, (25-16)/0.5
    d2 = det.detect(Frame(np.zeros((128, 128, 3), np.uint8)))  # scale 0.5, no padding
    assert d2.xyxy.tolist()[0] == [30.0, 30.0, 50.0, 50.0]


def test_onnx_v5_layout_uses_objectness(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    rows = np.array([[32, 32, 16, 16, 0.5, 0.9, 0.1], [10, 10, 4, 4, 0.2, 1.0, 0.0]], np.float32)
    model = _tiny_yolo_onnx(tmp_path / "v5.onnx", rows, layout="v5")
    det = create_detector("onnx", model=model, names=["hand", "mug"], confidence=0.25)
    assert det.layout == "v5"  # type: ignore[attr-defined]
    d = det.detect(Frame(np.zeros((64, 64, 3), np.uint8)))
    assert d.names == ["hand"] and d.confidence.tolist() == pytest.approx([0.45])
    assert d.xyxy.tolist() == [[24.0, 24.0, 40.0, 40.0]]


def test_onnx_errors(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    model = _tiny_yolo_onnx(tmp_path / "v8.onnx", _V8_ROWS, layout="v8")
    with pytest.raises(PerceptionError, match=r"does not match 3 class names: expected \(1, 4\+3=7, K\)"):
        create_detector("onnx", model=model, names=["hand", "mug", "kettle"])
    bad = tmp_path / "corrupt.onnx"
    bad.write_bytes(b"this is not a protobuf" * 10)
    with pytest.raises(PerceptionError, match=r"corrupt\.onnx: ONNX Runtime cannot load"):
        create_detector("onnx", model=bad, names=["hand", "mug"])
    with pytest.raises(PerceptionError, match=r"missing\.onnx: ONNX model not found"):
        create_detector("onnx", model=tmp_path / "missing.onnx", names=["hand", "mug"])
    names = tmp_path / "names.txt"
    names.write_text("hand\nmug\n")
    det = create_detector("onnx", model=model, names=names)
    assert det.class_names == ("hand", "mug")
    with pytest.raises(ConfigError, match="input is fixed at 64×64"):
        create_detector("onnx", model=model, names=names, input_size=320)


def test_onnx_end_to_end_layout(tmp_path: Path) -> None:
    pytest.importorskip("onnxruntime")
    rows = np.array([[10, 10, 30, 30, 0.9, 2], [0, 0, 5, 5, 0.1, 0], [40, 40, 60, 60, 0.8, 1]], np.float32)
    model = _tiny_yolo_onnx(tmp_path / "e2e.onnx", rows, layout="v5")  # (1, K, 6): x1 y1 x2 y2 score class
    det = create_detector("onnx", model=model, names=["hand", "mug", "kettle"])
    assert det.layout == "e2e"  # type: ignore[attr-defined]
    d = det.detect(Frame(np.zeros((128, 128, 3), np.uint8)))
    assert d.names == ["kettle", "mug"]
    assert d.xyxy.tolist() == [[20, 20, 60, 60], [80, 80, 120, 120]]
    bad = _tiny_yolo_onnx(tmp_path / "bad.onnx", np.array([[1, 1, 9, 9, 0.9, 7]], np.float32), layout="v5")
    det2 = create_detector("onnx", model=bad, names=["hand", "mug", "kettle"], layout="e2e")
    with pytest.raises(PerceptionError, match="class id 7 in the output, but only 3 class names"):
        det2.detect(Frame(np.zeros((64, 64, 3), np.uint8)))
