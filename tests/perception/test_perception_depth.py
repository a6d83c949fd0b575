"""Algorithm 1 (depth mean clustering): synthetic scenes and the shared TUM RGB-D frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from parc.errors import ConfigError, PerceptionError
from parc.frames import Frame
from parc.perception.depth import DepthFeatures, depth_features
from parc.perception.types import Detections


def _wall_scene(dtype: type = np.float32) -> Frame:
    depth = np.full((240, 320), 2.5, np.float32)  # far wall
    depth[80:160, 100:180] = 1.0  # near object
    color = np.zeros((240, 320, 3), np.uint8)
    if dtype is np.uint16:
        return Frame(color, (depth * 1000).astype(np.uint16), depth_scale=0.001)
    return Frame(color, depth)


@pytest.mark.parametrize("dtype", [np.float32, np.uint16])
def test_near_object_in_front_of_far_wall(dtype: type) -> None:
    f = _wall_scene(dtype)
    box = [[70, 50, 210, 190]]  # the object plus a generous margin of wall around it
    r = depth_features(f, Detections(box, [1.0], [0]))
    assert r.depth[0] == pytest.approx(1.0, abs=1e-3)
    assert r.kept.shape == (1, 5, 5)
    assert r.kept[0, 2, 2] and not r.kept[0, 0, 0]  # the centre is kept, the wall corner dropped
    assert r.reference[0] == pytest.approx(1.0)
    whole_mean = float(np.asarray(f.depth_m())[50:190, 70:210].mean())
    assert whole_mean > 1.4  # what a plain mean would say


def test_threshold_in_metres_and_grid() -> None:
    depth = np.full((100, 100), 1.3, np.float32)
    depth[30:70, 30:70] = 1.0
    f = Frame(np.zeros((100, 100, 3), np.uint8), depth)
    box = Detections([[10, 10, 90, 90]], [1.0], [0])
    loose = depth_features(f, box)  # 0.3 m apart: within the paper's 0.5 m, the wall is averaged in
    tight = depth_features(f, box, threshold_m=0.2)
    assert loose.depth[0] > 1.1
    assert tight.depth[0] == pytest.approx(1.0, abs=1e-3)
    g = DepthFeatures(grid=(3, 7), threshold_m=0.2)(f, box)
    assert g.kept.shape == (1, 3, 7) and g.depth[0] == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(ConfigError, match="threshold_m"):
        DepthFeatures(threshold_m=0)
    with pytest.raises(ConfigError, match="grid"):
        DepthFeatures(grid=0)


def test_unknown_is_nan_never_zero_and_boxes_are_clipped() -> None:
    depth = np.full((100, 100), 2.0, np.float32)
    depth[:, :20] = 0.0  # no readings on the left
    depth[0:10, 90:100] = np.nan
    f = Frame(np.zeros((100, 100, 3), np.uint8), depth)
    boxes = Detections(
        [[0, 0, 15, 50], [-50, -50, 200, 200], [150, 150, 180, 190], [85, -20, 130, 40], [10, 10, 10, 10]],
        [1] * 5,
        [0] * 5,
    )
    r = depth_features(f, boxes)
    assert np.isnan(r.depth[0])  # box over the region without readings
    assert r.depth[1] == pytest.approx(2.0)  # covers the whole frame, partly outside
    assert np.isnan(r.depth[2])  # entirely outside the frame
    assert r.depth[3] == pytest.approx(2.0)  # clipped, NaN pixels ignored
    assert np.isnan(r.depth[4])  # empty box
    assert not r.kept[0].any() and not r.known[0]
    assert (r.boxes[1] == [0, 0, 100, 100]).all()


def test_centre_cell_without_reading_falls_back_to_median() -> None:
    depth = np.full((100, 100), 1.5, np.float32)
    depth[40:60, 40:60] = 0.0  # a hole in the middle (e.g. a mug's opening)
    depth[:, 80:] = 3.0
    f = Frame(np.zeros((100, 100, 3), np.uint8), depth)
    r = depth_features(f, Detections([[0, 0, 100, 100]], [1.0], [0]))
    assert r.reference[0] == pytest.approx(1.5)
    assert r.depth[0] == pytest.approx(1.5)
    assert not r.kept[0, 2, 2]


def test_without_depth_or_boxes() -> None:
    f = Frame(np.zeros((10, 10, 3), np.uint8))
    r = depth_features(f, Detections([[0, 0, 5, 5]], [1.0], [0]))
    assert np.isnan(r.depth).all() and r.kept.shape == (1, 5, 5)
    assert len(depth_features(_wall_scene(), Detections.empty()).depth) == 0
    with pytest.raises(PerceptionError, match="H×W"):
        DepthFeatures()(np.zeros((4, 4, 3), np.float32), np.zeros((1, 4)))
    raw = np.full((20, 20), 500, np.uint16)
    assert DepthFeatures()(raw, np.array([[0, 0, 20, 20]]), depth_scale=0.002).depth[0] == pytest.approx(1.0)


def test_tum_frame_with_detector_boxes(shared_data: Path) -> None:
    cv2 = pytest.importorskip("cv2")
    from parc.perception.detectors import create_detector

    m = shared_data / "models"
    det = create_detector(
        "darknet", cfg=m / "yolo-fastest-1.1-xl.cfg", weights=m / "yolo-fastest-1.1-xl.weights", names=m / "coco.names",
        input_size=320, confidence=0.3,
    )  # fmt: skip
    color = cv2.imread(str(shared_data / "rgbd" / "tum_color.png"))
    depth = cv2.imread(str(shared_data / "rgbd" / "tum_depth.png"), cv2.IMREAD_UNCHANGED)
    assert depth.dtype == np.uint16
    f = Frame(color, depth, depth_scale=1 / 5000)  # TUM: 5000 units per metre
    dets = det.detect(f)
    r = depth_features(f, dets)
    assert r.known.all()
    for i, box in enumerate(dets.xyxy.astype(int)):
        x0, y0, x1, y1 = box
        crop = depth[y0:y1, x0:x1].astype(np.float64) / 5000
        crop = crop[crop > 0]
        assert crop.min() <= r.depth[i] <= crop.max()
    names = np.array(dets.names)
    bottles = r.depth[names == "bottle"]
    assert len(bottles) >= 3 and ((bottles > 2.2) & (bottles < 3.0)).all()  # on the table, ≈2.5 m away
    # the front chair's box also holds floor and table further away: Alg. 1 drops those cells
    chair = int(np.argmax(np.where(names == "chair", dets.confidence, -1)))
    x0, y0, x1, y1 = dets.xyxy[chair].astype(int)
    crop = depth[y0:y1, x0:x1].astype(np.float64) / 5000
    assert r.kept[chair].sum() < r.kept[chair].size
    assert r.depth[chair] < crop[crop > 0].mean() - 0.1


def test_cell_boxes_tile_the_clipped_box() -> None:
    r = depth_features(_wall_scene(), Detections([[70, 50, 210, 190], [-10, 0, 20, 30]], [1, 1], [0, 0]))
    cells = r.cell_boxes()
    assert cells.shape == (2, 5, 5, 4)
    assert cells[0, 0, 0].tolist() == [70, 50, 98, 78]
    assert cells[0, 4, 4].tolist() == [182, 162, 210, 190]
    assert cells[1, 0, 0, 0] == 0  # clipped to the frame
