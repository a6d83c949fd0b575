"""write_bag's default recordings: compressed images as image_transport writes them, CameraInfo, /tf_static, time."""

from __future__ import annotations

import struct
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from parc.frames import CameraIntrinsics, Frame

pytest.importorskip("rosbags")
pytest.importorskip("cv2")

from parc.ros.images import compress_color, compress_depth, compressed_depth_to_array
from parc.sinks.bag import write_bag
from parc.sources.bag import BagSource

INTR = CameraIntrinsics(64, 48, 60.0, 61.0, 31.5, 23.5)


def smooth_frames(n: int) -> list[Frame]:
    """Camera-like frames (smooth colour, depth with some noise), which JPEG keeps close."""
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:48, 0:64]
    out = []
    for i in range(n):
        c = np.stack([xx * 3 + i, yy * 4, (xx + yy) * 2], axis=2).astype(np.uint8)
        d = (800 + 5 * xx + rng.integers(0, 4, (48, 64))).astype(np.uint16)
        d[:4, :4] = 0  # a hole
        out.append(Frame(c, d, timestamp_ns=i * 33_333_333, index=i, intrinsics=INTR, meta={"gt": i}))
    return out


def _messages(path: Path) -> dict[str, list[tuple[int, Any]]]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        for con, t, raw in r.messages():
            out.setdefault(con.topic, []).append((t, r.deserialize(raw, con.msgtype)))
        qos = {c.topic: getattr(c.ext, "offered_qos_profiles", None) for c in r.connections}
    out["__qos__"] = [(0, qos)]
    return out


def test_default_recording_is_compressed_and_standard(tmp_path: Path) -> None:
    frames = smooth_frames(5)
    path = tmp_path / "run.mcap"
    start = 1_765_000_000_000_000_000
    assert write_bag(path, frames, start_time_ns=start) == 5
    msgs = _messages(path)
    color = msgs["/camera/color/image_raw/compressed"]
    depth = msgs["/camera/aligned_depth_to_color/image_raw/compressedDepth"]
    assert [m.format for _, m in color] == ["bgr8; jpeg compressed bgr8"] * 5
    assert [m.format for _, m in depth] == ["16UC1; compressedDepth png"] * 5
    assert bytes(depth[0][1].data[:12]) == struct.pack("<iff", 0, 0.0, 0.0)  # compressedDepth's ConfigHeader
    assert bytes(depth[0][1].data[12:16]) == b"\x89PNG"
    assert [t for t, _ in color] == [start + i * 33_333_333 for i in range(5)]  # wall-clock start, same spacing
    assert color[0][1].header.frame_id == "camera_color_optical_frame"
    assert depth[0][1].header.frame_id == "camera_depth_optical_frame"
    for topic, frame_id in (
        ("/camera/color/camera_info", "camera_color_optical_frame"),
        ("/camera/aligned_depth_to_color/camera_info", "camera_depth_optical_frame"),
    ):
        infos = msgs[topic]
        assert len(infos) == 5 and infos[0][1].header.frame_id == frame_id
        assert list(infos[0][1].k) == [60.0, 0.0, 31.5, 0.0, 61.0, 23.5, 0.0, 0.0, 1.0]
    ((t_tf, tf),) = msgs["/tf_static"]
    assert t_tf == start
    pairs = [(x.header.frame_id, x.child_frame_id) for x in tf.transforms]
    assert pairs == [
        ("camera_link", "camera_color_optical_frame"),
        ("camera_color_optical_frame", "camera_depth_optical_frame"),
    ]
    q = tf.transforms[0].transform.rotation
    assert (q.x, q.y, q.z, q.w) == (-0.5, 0.5, -0.5, 0.5)
    tf_qos = msgs["__qos__"][0][1]["/tf_static"]
    assert tf_qos and tf_qos[0].durability.name == "TRANSIENT_LOCAL"
    with BagSource(path) as src:
        assert src.color_topic == "/camera/color/image_raw/compressed"
        got = list(src)
    assert len(got) == 5
    for a, b in zip(frames, got, strict=True):
        assert b.depth is not None and np.array_equal(a.depth, b.depth)  # compressedDepth is lossless for uint16
        assert np.abs(a.color.astype(int) - b.color.astype(int)).mean() < 2.0  # JPEG 90
        assert b.timestamp_ns == a.timestamp_ns + start and b.meta == a.meta and b.intrinsics == INTR


def test_raw_and_compressed_recordings_read_alike(tmp_path: Path) -> None:
    frames = smooth_frames(4)
    write_bag(tmp_path / "raw.bag", frames, color_format="raw", depth_format="raw", static_tf=False)
    write_bag(tmp_path / "png.bag", frames, color_format="png", png_level=6)
    with BagSource(tmp_path / "raw.bag") as a, BagSource(tmp_path / "png.bag") as b:
        assert a.color_topic == "/camera/color/image_raw" and b.color_topic.endswith("/compressed")
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x.color, y.color) and np.array_equal(x.depth, y.depth)
    with BagSource(tmp_path / "raw.bag") as a:
        assert "/tf_static" not in a.topics()


def test_float_depth_uses_image_transports_inverse_depth_quantisation() -> None:
    z = np.array([[0.0, 0.5, 1.0, 2.5], [4.0, 9.9, 12.0, np.nan]], np.float32)
    m = compress_depth(z)
    assert m["format"] == "32FC1; compressedDepth png"
    _, qa, qb = struct.unpack("<iff", bytes(m["data"][:12]))
    assert qa == pytest.approx(100 * 101) and qb == pytest.approx(1 - 100 * 101 / 10)
    back = compressed_depth_to_array(SimpleNamespace(format=m["format"], data=m["data"]))
    ok = (z > 0) & (z < 10)
    assert np.allclose(back[ok], z[ok], rtol=2e-3)  # quantised: error grows with depth
    assert np.all(back[~ok] == 0)  # beyond 10 m, holes and NaN: no depth


def test_bad_encoding_settings_are_refused(tmp_path: Path) -> None:
    from parc.errors import SinkError

    frames = smooth_frames(1)
    for kw in ({"color_format": "webp"}, {"depth_format": "rvl"}, {"jpeg_quality": 0}, {"png_level": 10}):
        with pytest.raises(SinkError, match="write_bag"):
            write_bag(tmp_path / "x.mcap", frames, **kw)
    with pytest.raises(
        SinkError, match=r"write_bag: unknown option\(s\) \['colour_format'\]; expected some of \['format'"
    ):
        write_bag(tmp_path / "x.mcap", frames, colour_format="png")
    assert not (tmp_path / "x.mcap").exists()
    assert compress_color(frames[0].color, "png")["format"] == "bgr8; png compressed bgr8"


def test_the_writer_class_writes_what_write_bag_writes(tmp_path: Path) -> None:
    from parc.sinks.bag import BagWriter
    from parc.sources.bag import BagSource

    frames = smooth_frames(3)
    with BagWriter(tmp_path / "w.mcap", color_format="png") as writer:
        assert writer.write_all(frames[:2]) == 2
        writer.write(frames[2])
    assert write_bag(tmp_path / "f.mcap", frames, color_format="png") == 3
    with BagSource(tmp_path / "w.mcap") as a, BagSource(tmp_path / "f.mcap") as b:
        got_a, got_b = list(a), list(b)
    assert len(got_a) == len(got_b) == 3
    assert all((x.color == y.color).all() for x, y in zip(got_a, got_b, strict=True))


def test_parc_sim_start_time_and_colour_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import time

    from parc.cli import main

    bag = tmp_path / "run.mcap"
    args = ["sim", "teadomain", "-n", "1", "--out", str(bag), "--speed", "4", "--width", "160", "--height", "120"]
    before = time.time_ns()
    assert main(args) == 0
    with BagSource(bag) as src:
        first = next(iter(src))
        assert src.color_topic == "/camera/color/image_raw/compressed"
    assert before <= first.timestamp_ns <= time.time_ns()  # wall-clock start by default
    assert main([*args, "--overwrite", "--start-time", "2025-01-31T12:00:00Z", "--color-format", "png"]) == 0
    with BagSource(bag) as src:
        first = next(iter(src))
    assert first.timestamp_ns == 1_738_324_800 * 10**9
    with pytest.raises(SystemExit) as stop:
        main([*args, "--overwrite", "--start-time", "yesterday"])
    assert stop.value.code == 2
    assert "--start-time" in capsys.readouterr().err
