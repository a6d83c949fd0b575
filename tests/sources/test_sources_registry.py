"""open_source: the right source for each URI, options from query strings, clear errors."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from parc.errors import ConfigError, SourceError
from parc.frames import Frame
from parc.sources.base import Source
from parc.sources.registry import SOURCES, create_source, open_source, register_source
from parc.uri import parse_options

cv2 = pytest.importorskip("cv2")


def test_parse_options() -> None:
    assert parse_options("a=1&b=2.5&c=true&d=/cam/rgb&e=none&max-frames=3") == {
        "a": 1,
        "b": 2.5,
        "c": True,
        "d": "/cam/rgb",
        "e": None,
        "max_frames": 3,
    }


def test_dispatch_by_suffix_and_folder(tmp_path: Path) -> None:
    pytest.importorskip("rosbags")
    from parc.sinks.bag import write_bag
    from parc.sources.bag import BagSource
    from parc.sources.folder import PairFolderSource, TumFolderSource
    from parc.sources.video import VideoSource

    frames = [Frame(np.zeros((4, 6, 3), np.uint8), np.ones((4, 6), np.uint16), timestamp_ns=i + 1) for i in range(2)]
    for name in ("a.mcap", "a.db3", "a.bag", "dir"):
        write_bag(tmp_path / name, frames, format="mcap" if name == "dir" else None)
        src = open_source(tmp_path / name)
        assert isinstance(src, BagSource) and isinstance(src, Source)
    src = open_source(f"{tmp_path / 'a.mcap'}?color=/camera/color/image_raw&tolerance_ms=5")
    assert isinstance(src, BagSource) and src.tolerance_ns == 5_000_000
    with src:
        assert len(list(src)) == 2
    pairs = tmp_path / "pairs"
    pairs.mkdir()
    cv2.imwrite(str(pairs / "color_1.png"), np.zeros((4, 6, 3), np.uint8))
    assert isinstance(open_source(pairs), PairFolderSource)
    assert isinstance(open_source(f"folder:{pairs}", fps=15.0), PairFolderSource)
    tum = tmp_path / "tum"
    (tum / "rgb").mkdir(parents=True)
    (tum / "depth").mkdir()
    cv2.imwrite(str(tum / "rgb" / "1.000000.png"), np.zeros((4, 6, 3), np.uint8))
    cv2.imwrite(str(tum / "depth" / "1.000000.png"), np.zeros((4, 6), np.uint16))
    assert isinstance(open_source(tum), TumFolderSource)
    vid = tmp_path / "v.avi"
    w = cv2.VideoWriter(str(vid), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (16, 16))
    w.write(np.zeros((16, 16, 3), np.uint8))
    w.release()
    assert isinstance(open_source(vid), VideoSource)


def test_schemes_and_errors(tmp_path: Path) -> None:
    from parc.sources.realsense import RealSenseSource

    rs = open_source("realsense://123456?width=848&fps=15")
    assert isinstance(rs, RealSenseSource) and rs.serial == "123456" and (rs.width, rs.fps) == (848, 15)
    assert open_source("realsense://").serial is None  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="bad option"):
        open_source("realsense://?colour_depth=1")
    pytest.importorskip("cyclonedds")
    from parc.sources.ros2 import Ros2ImageSource

    r2 = open_source("ros2://42?color=/cam/rgb&depth=none&tolerance_ms=10")
    assert isinstance(r2, Ros2ImageSource)
    assert (r2.domain, r2.color_topic, r2.depth_topic, r2.tolerance_ns) == (42, "/cam/rgb", None, 10_000_000)
    with pytest.raises(SourceError, match="ROS domain id"):
        open_source("ros2://robot")
    with pytest.raises(SourceError, match="unknown source scheme 'http'"):
        open_source("http://example.org/x.bag")
    with pytest.raises(SourceError, match="no such file or folder"):
        open_source(tmp_path / "nothing")
    (tmp_path / "x.txt").write_text("hi")
    with pytest.raises(SourceError, match="unrecognised input"):
        open_source(tmp_path / "x.txt")


def test_register_source_and_sim() -> None:
    seen: list[tuple[str, dict[str, object]]] = []

    def factory(rest: str, **kw: object) -> Source:
        seen.append((rest, kw))
        return open_source("realsense://")

    register_source("mine", factory)
    try:
        open_source("mine://thing?k=2")
        create_source("mine:other")  # every kind is reachable as KIND:TARGET too
    finally:
        SOURCES.unregister("mine")  # leave the registry as the other tests expect it
    assert seen == [("thing", {"k": 2}), ("other", {})]
    assert open_source is not create_source and "mine" not in SOURCES
    sim = pytest.importorskip("parc.sim")
    with warnings.catch_warnings():  # the example library's own lint warnings are not this test's concern
        warnings.simplefilter("ignore")
        src = open_source("sim://teadomain?n=1&seed=3")
    assert isinstance(src, sim.SimSource)
