"""Bag source and writer: bit-exact round trips, damaged files, topic choice, pairing, encodings."""

from __future__ import annotations

import struct
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from parc.errors import SinkError, SourceError
from parc.frames import CameraIntrinsics, Frame

pytest.importorskip("rosbags")

from parc.ros.images import compressed_depth_to_array, image_msg_to_array
from parc.sinks.bag import write_bag
from parc.sources.bag import BagSource, align_depth_to_color

INTR = CameraIntrinsics(64, 48, 60.0, 61.0, 31.5, 23.5)
LOSSLESS: dict[str, Any] = {"color_format": "png", "depth_format": "png"}  # the default colour is JPEG


def make_frames(n: int, *, depth: str | None = "u16", seed: int = 0, meta: bool = True) -> list[Frame]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        c = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
        d: Any = None
        if depth == "u16":
            d = rng.integers(0, 65535, (48, 64), dtype=np.uint16)
        elif depth == "f32":
            d = rng.random((48, 64), dtype=np.float32) * 4
        m = {"sequence": 0, "step": i} if meta else {}
        gt = {"goal": "Tea", "step": i, "boxes": [[1.5, 2, 3, 4]]} if meta else None
        out.append(
            Frame(
                c,
                d,
                timestamp_ns=1_700_000_000_000_000_000 + i * 33_333_333,
                index=i,
                depth_scale=0.0002,
                intrinsics=INTR,
                meta=m,
                ground_truth=gt,
            )
        )
    return out


def assert_same(a: Frame, b: Frame) -> None:
    assert np.array_equal(a.color, b.color) and a.color.dtype == b.color.dtype
    if a.depth is None:
        assert b.depth is None
    else:
        assert b.depth is not None and b.depth.dtype == a.depth.dtype
        assert np.array_equal(a.depth, b.depth)
        if a.depth.dtype == np.uint16:
            assert b.depth_scale == a.depth_scale
    assert (b.timestamp_ns, b.index, b.intrinsics) == (a.timestamp_ns, a.index, a.intrinsics)


@pytest.mark.parametrize(
    ("name", "fmt"),
    [("run.mcap", None), ("run.db3", None), ("run.bag", None), ("bagdir", "mcap"), ("bagdir", "sqlite3")],
)
@pytest.mark.parametrize("depth", ["u16", "f32"])
@pytest.mark.parametrize("images", ["raw", "png"])
def test_round_trip_is_bit_exact(tmp_path: Path, name: str, fmt: Any, depth: str, images: Any) -> None:
    """Lossless encodings (raw, PNG colour, compressedDepth of uint16) give the frames back bit for bit."""
    frames = make_frames(6, depth=depth)
    path = tmp_path / name
    depth_format = "png" if images == "png" and depth == "u16" else "raw"
    assert write_bag(path, frames, format=fmt, color_format=images, depth_format=depth_format) == 6
    assert path.is_dir() == (name == "bagdir")
    with BagSource(path) as src:
        assert src.length == 6
        got = list(src)
        assert src.skipped == []
    assert len(got) == 6
    for a, b in zip(frames, got, strict=True):
        assert_same(a, b)
        assert b.meta == a.meta and b.ground_truth == a.ground_truth


def test_bags_written_before_ground_truth_was_a_field_still_read(tmp_path: Path) -> None:
    """Bags of PARC 0.2 kept the ground truth inside each frame's ``meta``: it is read back as the field."""
    old = [replace(f, meta={**f.meta, "ground_truth": f.ground_truth}, ground_truth=None) for f in make_frames(3)]
    write_bag(tmp_path / "old.mcap", old, **LOSSLESS)
    with BagSource(tmp_path / "old.mcap") as src:
        got = list(src)
    assert [g.ground_truth for g in got] == [{"goal": "Tea", "step": i, "boxes": [[1.5, 2, 3, 4]]} for i in range(3)]
    assert all("ground_truth" not in g.meta for g in got)


def test_colour_only_frames_round_trip(tmp_path: Path) -> None:
    frames = make_frames(3, depth=None, meta=False)
    write_bag(tmp_path / "c.mcap", frames, **LOSSLESS)
    with BagSource(tmp_path / "c.mcap") as src:
        assert src.depth_topic is None
        got = list(src)
    assert len(got) == 3 and all(f.depth is None for f in got)
    for a, b in zip(frames, got, strict=True):
        assert_same(a, b)


def test_writer_refuses_bad_input(tmp_path: Path) -> None:
    frames = make_frames(2)
    write_bag(tmp_path / "a.mcap", frames)
    with pytest.raises(SinkError, match="already exists"):
        write_bag(tmp_path / "a.mcap", frames)
    write_bag(tmp_path / "a.mcap", frames, overwrite=True)
    same_time = [frames[0], frames[0]]
    with pytest.raises(SinkError, match="not after the previous"):
        write_bag(tmp_path / "b.mcap", same_time)
    assert not (tmp_path / "b.mcap").exists()
    with pytest.raises(SinkError, match="format"):
        write_bag(tmp_path / "c.x", frames, format="zip")  # type: ignore[arg-type]
    with pytest.raises(SinkError, match="unknown keys"):
        write_bag(tmp_path / "d.mcap", frames, topics={"colour": "/x"})


def test_custom_topics_and_selection(tmp_path: Path) -> None:
    frames = make_frames(3)
    rig = {"color": "/rig/rgb/image_raw", "depth": "/rig/depth/image_raw"}
    write_bag(tmp_path / "t.bag", frames, topics=rig, color_format="raw", depth_format="raw")
    with BagSource(tmp_path / "t.bag") as src:
        assert (src.color_topic, src.depth_topic) == ("/rig/rgb/image_raw", "/rig/depth/image_raw")
        assert len(list(src)) == 3
    with pytest.raises(SourceError) as err:
        BagSource(tmp_path / "t.bag", color_topic="/camera/color/image_raw").open()
    text = str(err.value)
    assert "/camera/color/image_raw" in text and "/rig/rgb/image_raw" in text and "sensor_msgs/msg/Image" in text
    with BagSource(tmp_path / "t.bag", no_depth=True) as src:
        assert all(f.depth is None for f in src)


@pytest.mark.parametrize("name", ["run.mcap", "run.bag"])
def test_truncated_bag_reads_what_is_left(tmp_path: Path, name: str) -> None:
    frames = make_frames(12)
    path = tmp_path / name
    write_bag(path, frames, compress=False, **LOSSLESS)  # uncompressed chunks: a cut one keeps its whole records
    cut = tmp_path / f"cut_{name}"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with BagSource(cut) as src:
        got = list(src)
        notes = src.skipped
    assert 0 < len(got) < 12
    for b in got:
        assert_same(frames[b.index], b)
    assert any("record by record" in n for n in notes)
    assert any("truncated" in n for n in notes)


def test_corrupt_bag_gives_a_clear_error(tmp_path: Path) -> None:
    write_bag(tmp_path / "run.db3", make_frames(4))
    data = (tmp_path / "run.db3").read_bytes()
    (tmp_path / "cut.db3").write_bytes(data[: len(data) // 2])
    with pytest.raises(SourceError, match=r"cut\.db3: cannot read this bag"):
        BagSource(tmp_path / "cut.db3").open()
    (tmp_path / "junk.bag").write_bytes(b"not a bag at all" * 10)
    with pytest.raises(SourceError, match=r"junk\.bag"):
        BagSource(tmp_path / "junk.bag").open()
    with pytest.raises(SourceError, match="no such bag"):
        BagSource(tmp_path / "missing.mcap")


# --- bags as other tools write them ------------------------------------------------------------------------


def _ros_writer(path: Path, ros1: bool) -> tuple[Any, Any, Any]:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        from rosbags.rosbag1 import Writer

        return Writer(path), ts, ts.serialize_ros1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    return Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP), ts, ts.serialize_cdr


def _hdr(ts: Any, t: int, ros1: bool) -> Any:
    time_t = ts.types["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
    h = ts.types["std_msgs/msg/Header"]
    return h(seq=0, stamp=time_t, frame_id="f") if ros1 else h(stamp=time_t, frame_id="f")


def _img(ts: Any, t: int, arr: np.ndarray, enc: str, ros1: bool) -> Any:
    h, w = arr.shape[:2]
    raw = np.ascontiguousarray(arr).reshape(-1).view(np.uint8)
    return ts.types["sensor_msgs/msg/Image"](
        header=_hdr(ts, t, ros1), height=h, width=w, encoding=enc, is_bigendian=0, step=raw.size // h, data=raw
    )


def _info(ts: Any, t: int, k: CameraIntrinsics, ros1: bool) -> Any:
    kmat = np.array([k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1.0])
    names = ("D", "K", "R", "P") if ros1 else ("d", "k", "r", "p")
    mats = dict(zip(names, (np.zeros(5), kmat, np.eye(3).reshape(-1), np.zeros(12)), strict=True))
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return ts.types["sensor_msgs/msg/CameraInfo"](
        header=_hdr(ts, t, ros1),
        height=k.height,
        width=k.width,
        distortion_model="plumb_bob",
        binning_x=0,
        binning_y=0,
        roi=roi,
        **mats,
    )


def test_realsense_viewer_layout_rgb8_unaligned_depth(tmp_path: Path) -> None:
    """realsense-viewer's ROS 1 layout: rgb8 colour, mono16 depth of another size, Depth Units option, IR topic."""
    path = tmp_path / "rs.bag"
    writer, ts, ser = _ros_writer(path, ros1=True)
    color_k = CameraIntrinsics(64, 48, 50.0, 50.0, 32.0, 24.0)
    depth_k = CameraIntrinsics(32, 24, 25.0, 25.0, 16.0, 12.0)
    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[..., 0] = 200  # red in RGB order
    depth = np.full((24, 32), 10000, np.uint16)  # 1 m at 0.0001 m/unit
    with writer:
        c_ir = writer.add_connection("/device_0/sensor_0/Infrared_1/image/data", "sensor_msgs/msg/Image", typestore=ts)
        c_d = writer.add_connection("/device_0/sensor_0/Depth_0/image/data", "sensor_msgs/msg/Image", typestore=ts)
        c_c = writer.add_connection("/device_0/sensor_1/Color_0/image/data", "sensor_msgs/msg/Image", typestore=ts)
        c_ci = writer.add_connection(
            "/device_0/sensor_1/Color_0/info/camera_info", "sensor_msgs/msg/CameraInfo", typestore=ts
        )
        c_di = writer.add_connection(
            "/device_0/sensor_0/Depth_0/info/camera_info", "sensor_msgs/msg/CameraInfo", typestore=ts
        )
        c_u = writer.add_connection("/device_0/sensor_0/option/Depth Units/value", "std_msgs/msg/Float32", typestore=ts)
        t0 = 10**9
        writer.write(c_ci, t0, ser(_info(ts, t0, color_k, True), "sensor_msgs/msg/CameraInfo"))
        writer.write(c_di, t0, ser(_info(ts, t0, depth_k, True), "sensor_msgs/msg/CameraInfo"))
        writer.write(c_u, t0, ser(ts.types["std_msgs/msg/Float32"](data=0.0001), "std_msgs/msg/Float32"))
        for i in range(4):
            t = t0 + i * 33_000_000
            writer.write(
                c_ir, t, ser(_img(ts, t, np.zeros((24, 32), np.uint8), "mono8", True), "sensor_msgs/msg/Image")
            )
            writer.write(
                c_d, t + 3_000_000, ser(_img(ts, t + 3_000_000, depth, "mono16", True), "sensor_msgs/msg/Image")
            )
            writer.write(c_c, t, ser(_img(ts, t, rgb, "rgb8", True), "sensor_msgs/msg/Image"))
    with BagSource(path) as src:
        assert src.color_topic == "/device_0/sensor_1/Color_0/image/data"
        assert src.depth_topic == "/device_0/sensor_0/Depth_0/image/data"
        got = list(src)
        notes = src.skipped
    assert len(got) == 4
    f = got[0]
    assert f.color[0, 0].tolist() == [0, 0, 200]  # BGR
    assert f.depth is not None and f.depth.shape == (48, 64)
    assert f.depth_scale == pytest.approx(0.0001)
    assert f.intrinsics == color_k
    dm = f.depth_m()
    assert dm is not None and np.nanmedian(dm) == pytest.approx(1.0, abs=1e-3)
    assert any("reprojected" in n for n in notes)


def test_pairing_tolerance_and_unmatched(tmp_path: Path) -> None:
    path = tmp_path / "p.mcap"
    writer, ts, ser = _ros_writer(path, ros1=False)
    c = np.zeros((4, 6, 3), np.uint8)
    with writer:
        cc = writer.add_connection("/cam/color/image_raw", "sensor_msgs/msg/Image", typestore=ts)
        cd = writer.add_connection("/cam/depth/image_raw", "sensor_msgs/msg/Image", typestore=ts)
        for i in range(5):
            t = 10**9 + i * 100_000_000
            writer.write(cc, t, ser(_img(ts, t, c + i, "bgr8", False), "sensor_msgs/msg/Image"))
            if i != 2:  # frame 2 has no depth; the others lag by 8 ms
                td = t + 8_000_000
                d = np.full((4, 6), i + 1, np.uint16)
                writer.write(cd, td, ser(_img(ts, td, d, "16UC1", False), "sensor_msgs/msg/Image"))
    with BagSource(path) as src:
        got = list(src)
        notes = src.skipped
    assert [int(f.color[0, 0, 0]) for f in got] == [0, 1, 3, 4]
    assert [int(f.depth[0, 0]) for f in got if f.depth is not None] == [1, 2, 4, 5]
    assert any("1 colour frame(s)" in n and "skipped" in n for n in notes)
    with BagSource(path, unmatched="keep") as src:
        kept = list(src)
    assert len(kept) == 5 and kept[2].depth is None
    with BagSource(path, sync_tolerance_ms=5) as src:
        assert list(src) == []
        assert any("5 colour frame(s)" in n for n in src.skipped)


def test_compressed_colour_and_compressed_depth(tmp_path: Path) -> None:
    cv2 = pytest.importorskip("cv2")
    path = tmp_path / "z.mcap"
    writer, ts, ser = _ros_writer(path, ros1=False)
    color = np.zeros((16, 24, 3), np.uint8)
    color[:, :, 1] = 180
    depth = np.arange(16 * 24, dtype=np.uint16).reshape(16, 24) * 7
    jpg = cv2.imencode(".jpg", color)[1].reshape(-1)
    png = cv2.imencode(".png", depth)[1].reshape(-1)
    cd_payload = np.frombuffer(struct.pack("<iff", 0, 0.0, 0.0), np.uint8)
    comp = ts.types["sensor_msgs/msg/CompressedImage"]
    with writer:
        cc = writer.add_connection(
            "/camera/color/image_raw/compressed", "sensor_msgs/msg/CompressedImage", typestore=ts
        )
        cdc = writer.add_connection(
            "/camera/depth/image_raw/compressedDepth", "sensor_msgs/msg/CompressedImage", typestore=ts
        )
        for i in range(3):
            t = 10**9 + i * 50_000_000
            writer.write(
                cc,
                t,
                ser(
                    comp(header=_hdr(ts, t, False), format="bgr8; jpeg compressed bgr8", data=jpg),
                    "sensor_msgs/msg/CompressedImage",
                ),
            )
            writer.write(
                cdc,
                t,
                ser(
                    comp(
                        header=_hdr(ts, t, False),
                        format="16UC1; compressedDepth png",
                        data=np.concatenate([cd_payload, png]),
                    ),
                    "sensor_msgs/msg/CompressedImage",
                ),
            )
    with BagSource(path) as src:
        assert src.depth_topic is not None and src.depth_topic.endswith("compressedDepth")
        got = list(src)
    assert len(got) == 3
    assert np.abs(got[0].color.astype(int) - color).max() <= 3
    assert got[0].depth is not None and np.array_equal(got[0].depth, depth)


def test_compressed_depth_32fc1_inverse_quantisation() -> None:
    cv2 = pytest.importorskip("cv2")
    qa, qb = 100.0, 0.5
    z = np.array([[1.0, 2.0], [4.0, 0.0]], np.float32)
    inv = np.zeros_like(z)
    inv[z > 0] = qa / z[z > 0] + qb
    png = cv2.imencode(".png", np.round(inv).astype(np.uint16))[1].tobytes()
    msg = SimpleNamespace(format="32FC1; compressedDepth png", data=struct.pack("<iff", 0, qa, qb) + png)
    out = compressed_depth_to_array(msg)
    assert out.dtype == np.float32 and out[1, 1] == 0
    assert np.allclose(out[z > 0], z[z > 0], rtol=0.02)


def _msg(arr: np.ndarray, enc: str, *, big: bool = False, pad: int = 0) -> SimpleNamespace:
    h, w = arr.shape[:2]
    a = arr.astype(arr.dtype.newbyteorder(">" if big else "<"))
    rows = a.reshape(h, -1).view(np.uint8)
    rows = np.concatenate([rows, np.zeros((h, pad), np.uint8)], 1)
    return SimpleNamespace(
        height=h, width=w, encoding=enc, is_bigendian=int(big), step=rows.shape[1], data=rows.tobytes()
    )


def test_image_encodings() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    assert np.array_equal(image_msg_to_array(_msg(rgb, "rgb8"))[1], rgb[:, :, ::-1])
    assert np.array_equal(image_msg_to_array(_msg(rgb, "bgr8", pad=5))[1], rgb)
    rgba = np.arange(2 * 3 * 4, dtype=np.uint8).reshape(2, 3, 4)
    assert np.array_equal(image_msg_to_array(_msg(rgba, "bgra8"))[1], rgba[:, :, :3])
    assert np.array_equal(image_msg_to_array(_msg(rgba, "rgba8"))[1], rgba[:, :, 2::-1])
    g = np.array([[1, 2, 3], [4, 5, 6]], np.uint8)
    kind, a = image_msg_to_array(_msg(g, "mono8"))
    assert kind == "color" and a.shape == (2, 3, 3) and a[1, 2].tolist() == [6, 6, 6]
    d16 = np.array([[1, 258, 65535], [0, 7, 9]], np.uint16)
    for big in (False, True):
        kind, a = image_msg_to_array(_msg(d16, "16UC1", big=big))
        assert kind == "depth" and a.dtype == np.uint16 and np.array_equal(a, d16)
    assert np.array_equal(image_msg_to_array(_msg(d16, "mono16"))[1], d16)
    f32 = np.array([[0.5, 1.25, np.nan], [0, 2, 3]], np.float32)
    kind, a = image_msg_to_array(_msg(f32, "32FC1"))
    assert kind == "depth" and a.dtype == np.float32 and np.array_equal(a, f32, equal_nan=True)
    with pytest.raises(SourceError, match="unsupported image encoding 'weird'"):
        image_msg_to_array(_msg(g, "weird"))
    short = SimpleNamespace(height=2, width=3, encoding="bgr8", is_bigendian=0, step=9, data=b"\0" * 10)
    with pytest.raises(SourceError, match="expected 18 bytes"):
        image_msg_to_array(short, where="/cam")


def test_align_depth_identity_and_shift() -> None:
    k = CameraIntrinsics(8, 6, 10.0, 10.0, 4.0, 3.0)
    d = np.zeros((6, 8), np.uint16)
    d[3, 4] = 1000
    assert np.array_equal(align_depth_to_color(d, k, k), d)
    big = CameraIntrinsics(16, 12, 20.0, 20.0, 8.0, 6.0)
    out = align_depth_to_color(d, k, big)
    assert out.shape == (12, 16) and out[6, 8] == 1000 and np.count_nonzero(out) == 1
    moved = align_depth_to_color(d, k, k, translation=np.array([0.1, 0.0, 0.0]))  # 0.1 m right at 1 m = 1 px
    assert moved[3, 5] == 1000


@pytest.mark.parametrize("name", ["z.mcap", "z.bag", "zdir_sqlite"])
def test_compressed_bags_round_trip_and_salvage(tmp_path: Path, name: str) -> None:
    frames = make_frames(30)  # several zstd blocks, so a cut chunk still holds whole ones
    path = tmp_path / name
    write_bag(path, frames, compress=True, format="sqlite3" if "sqlite" in name else None, **LOSSLESS)
    with BagSource(path) as src:
        got = list(src)
    assert len(got) == 30
    for a, b in zip(frames, got, strict=True):
        assert_same(a, b)
    if path.is_file():
        data = path.read_bytes()
        cut = tmp_path / f"cut_{name}"
        cut.write_bytes(data[: len(data) * 2 // 3])
        with BagSource(cut) as src:
            part = list(src)
            assert any("record by record" in n for n in src.skipped)
        assert 0 < len(part) < 30
        for b in part:
            assert_same(frames[b.index], b)
    with pytest.raises(SinkError, match=r"compressed single \.db3"):
        write_bag(tmp_path / "c.db3", frames, compress=True)
