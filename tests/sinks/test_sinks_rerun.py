"""Rerun sink: write an .rrd and read it back with rerun's own reader."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from parc.errors import SinkError
from parc.events import Affordance, FrameResult
from parc.frames import Frame
from parc.perception.types import Detections, Observation
from parc.recognition.belief import GoalBelief

pytest.importorskip("rerun")

from parc.sinks.rerun import RerunSink, viewer_config_home


def test_rrd_round_trip(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    path = tmp_path / "run.rrd"
    with RerunSink(str(path), recording_id="test-rec") as sink:
        for i in range(4):
            f = Frame(
                np.full((12, 16, 3), i, np.uint8),
                np.full((12, 16), 800, np.uint16),
                timestamp_ns=2_000_000_000 + i * 50_000_000,
                index=i,
            )
            det = Detections([[1, 1, 5, 5], [8, 2, 12, 6]], [0.9, 0.6], [0, 1], ("hand", "cup"))
            belief = GoalBelief(
                ("Tea", "Coffee"), (0.5 + 0.1 * i, 0.5 - 0.1 * i), (("Hold(cup)", 0.7),), n_observations=i
            )
            act = Observation("Hold(cup)", 0, 1, 0.9) if i == 1 else None
            sink.write(FrameResult(f, det, (Affordance(0, 1, 0.6, "Hold(cup)"),), act, belief, {"detect": 2.0}))
    assert path.stat().st_size > 0
    reader = RrdReader(path)
    recs = reader.recordings()
    assert len(recs) == 1
    chunks = reader.stream().to_chunks()
    entities = {c.entity_path for c in chunks}
    for e in (
        "/camera/image",
        "/camera/depth",
        "/camera/image/detections",
        "/camera/image/affordances",
        "/goals/Tea",
        "/goals/Coffee",
        "/activity",
        "/next_actions",
        "/timings_ms/detect",
    ):
        assert e in entities, e
    tea = [c.to_record_batch() for c in chunks if c.entity_path == "/goals/Tea"]
    frames = [v for rb in tea for v in rb.column("frame").to_pylist()]
    values = [v[0] for rb in tea for v in rb.column("Scalars:scalars").to_pylist()]
    assert frames == [0, 1, 2, 3]
    assert values == pytest.approx([0.5, 0.6, 0.7, 0.8])
    times = [v for rb in tea for v in rb.column("time").cast("int64").to_pylist()]
    assert times == [2_000_000_000 + i * 50_000_000 for i in range(4)]


def test_bad_target_and_private_viewer_config(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(SinkError, match=r"expected a \.rrd path"):
        RerunSink(str(tmp_path / "x.txt"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    home = viewer_config_home()
    assert '"analytics_enabled": false' in (home / "rerun" / "analytics.json").read_text()


def test_encoded_images_and_pinhole_for_the_3d_view(tmp_path: Path) -> None:
    """Colour as JPEG, depth as a lossless 16-bit PNG, and the camera intrinsics as a Pinhole (depth in 3-D)."""
    cv2 = pytest.importorskip("cv2")
    from rerun.chunk import RrdReader

    from parc.frames import CameraIntrinsics

    rng = np.random.default_rng(0)
    color = np.zeros((48, 64, 3), np.uint8)
    color[:, :32] = (40, 120, 220)
    depth = rng.integers(300, 3000, (48, 64), dtype=np.uint16)
    k = CameraIntrinsics(64, 48, 52.0, 51.0, 31.5, 23.5)
    path = tmp_path / "run.rrd"
    with RerunSink(str(path), recording_id="enc") as sink:
        for i in range(2):
            sink.write(FrameResult(Frame(color, depth, index=i, intrinsics=k), Detections.empty(("hand",))))
    chunks = RrdReader(path).stream().to_chunks()
    by = {c.entity_path: c.to_record_batch() for c in chunks if c.entity_path.startswith("/camera")}
    pin = by["/camera"]
    mat = np.asarray(pin.column("Pinhole:image_from_camera").to_pylist()[0][0]).reshape(3, 3, order="F")
    assert mat[0, 0] == pytest.approx(52.0) and mat[1, 1] == pytest.approx(51.0)
    assert mat[0, 2] == pytest.approx(31.5) and mat[1, 2] == pytest.approx(23.5)
    assert pin.column("Pinhole:resolution").to_pylist()[0][0] == [64.0, 48.0]
    img = by["/camera/image"]
    assert img.column("EncodedImage:media_type").to_pylist()[0] == ["image/jpeg"]
    jpeg = bytes(img.column("EncodedImage:blob").to_pylist()[0][0])
    back = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert back.shape == color.shape and np.abs(back.astype(int) - color).mean() < 4
    dep = by["/camera/depth"]
    png = bytes(dep.column("EncodedDepthImage:blob").to_pylist()[0][0])
    assert np.array_equal(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED), depth)  # lossless
    assert dep.column("EncodedDepthImage:meter").to_pylist()[0] == [pytest.approx(1000.0)]
    # raw images on request; bad formats refused
    with RerunSink(str(tmp_path / "raw.rrd"), image_format="raw", depth_format="raw") as sink:
        sink.write(FrameResult(Frame(color, depth, index=0), Detections.empty(("hand",))))
    with pytest.raises(SinkError, match="image_format"):
        RerunSink(str(tmp_path / "x.rrd"), image_format="webp")


def test_hand_keypoints_are_logged_as_points_with_the_skeleton(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    from parc.sinks.keypoints import HAND_CONNECTIONS

    kp = np.zeros((2, 21, 3), np.float32)
    kp[0, :, 0] = np.arange(21) + 2.0
    kp[0, :, 1] = 10.0
    kp[0, :, 2] = 1.0
    kp[0, 7, 2] = 0.0  # landmark 7 not visible: not logged
    boxes = [[1, 1, 30, 20], [20, 2, 30, 8]]
    det = Detections(boxes, [0.9, 0.6], [0, 1], ("hand", "cup"), keypoints=kp, handedness=["right", ""])
    path = tmp_path / "hands.rrd"
    with RerunSink(str(path), images=False) as sink:
        for i in range(3):  # a hand on frames 0 and 1, none on frame 2 (its entity is cleared)
            f = Frame(np.zeros((24, 32, 3), np.uint8), timestamp_ns=i * 33_000_000, index=i)
            frame_det = det if i < 2 else det[np.array([1])]
            sink.write(FrameResult(f, frame_det, (), None, None, {}))
    chunks = RrdReader(path).stream().to_chunks()
    hand = [c.to_record_batch() for c in chunks if c.entity_path == "/camera/image/hands/0"]
    assert hand, {c.entity_path for c in chunks}
    assert "/camera/image/hands/1" not in {c.entity_path for c in chunks}  # the cup row has no keypoints
    cols = {name for rb in hand for name in rb.schema.names}
    pos_col = next(n for n in cols if n.endswith("positions"))
    ids_col = next(n for n in cols if n.endswith("keypoint_ids"))
    points = [rb for rb in hand if pos_col in rb.schema.names]
    positions = [v for rb in points for v in rb.column(pos_col).to_pylist() if v is not None]
    ids = [v for rb in points for v in rb.column(ids_col).to_pylist() if v is not None]
    assert len(positions) == 2 and len(ids) == 2  # frames 0 and 1
    expected = [k for k in range(21) if k != 7]
    assert ids[0] == expected
    assert [p[0] for p in positions[0]] == pytest.approx([k + 2.0 for k in expected])
    frames = [f for rb in hand for f in rb.column("frame").to_pylist()]
    assert 2 in frames  # the Clear on the frame without a hand
    ctx = [c.to_record_batch() for c in chunks if c.entity_path == "/camera/image/hands"]
    ctx_col, ctx_rb = next((n, rb) for rb in ctx for n in rb.schema.names if "context" in n.lower())
    desc = next(v for v in ctx_rb.column(ctx_col).to_pylist() if v)
    hand_class = desc[0][0]["class_description"]  # one row: a list of (class id, description)
    assert hand_class["info"]["label"] == "hand" and len(hand_class["keypoint_annotations"]) == 21
    pairs = {(e["keypoint0"], e["keypoint1"]) for e in hand_class["keypoint_connections"]}
    assert pairs == set(HAND_CONNECTIONS)
