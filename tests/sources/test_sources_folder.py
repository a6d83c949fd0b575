"""Image folders: a TUM RGB-D sequence built from the shared frame, numbered pairs, damaged files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from parc.errors import SourceError
from parc.frames import CameraIntrinsics
from parc.sources.folder import PairFolderSource, TumFolderSource, open_folder

cv2 = pytest.importorskip("cv2")


@pytest.fixture
def tum_folder(tmp_path: Path, shared_data: Path) -> Path:
    """rgb/ + depth/ with lists; depth lags colour by 10 ms; one colour image has no depth (the last)."""
    root = tmp_path / "tum"
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rgb_lines, depth_lines = ["# color images", "# file: 'x.bag'", "# timestamp filename"], ["# depth maps"]
    for i in range(4):
        t = 1305031102.175304 + i * 0.1
        shutil.copy(shared_data / "rgbd" / "tum_color.png", root / "rgb" / f"{t:.6f}.png")
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        if i < 3:
            td = t + 0.01
            shutil.copy(shared_data / "rgbd" / "tum_depth.png", root / "depth" / f"{td:.6f}.png")
            depth_lines.append(f"{td:.6f} depth/{td:.6f}.png")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    return root


def test_tum_folder_from_the_shared_frame(tum_folder: Path, shared_data: Path) -> None:
    with open_folder(tum_folder) as src:
        assert isinstance(src, TumFolderSource)
        assert src.length == 3
        frames = list(src)
        assert any("1 colour image(s) had no depth" in s for s in src.skipped)
    assert len(frames) == 3
    f = frames[0]
    assert f.color.shape == (480, 640, 3) and f.depth is not None and f.depth.dtype == np.uint16
    assert f.depth_scale == pytest.approx(1 / 5000)
    assert f.timestamp_ns == round(1305031102.175304 * 1e9)
    expected = cv2.imread(str(shared_data / "rgbd" / "tum_depth.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(f.depth, expected)
    dm = f.depth_m()
    assert dm is not None
    med = float(np.nanmedian(dm))
    assert 0.3 < med < 5.0  # an office table seen from a person's height
    assert [g.index for g in frames] == [0, 1, 2]


def test_tum_folder_without_lists_and_with_intrinsics(tum_folder: Path) -> None:
    (tum_folder / "rgb.txt").unlink()
    (tum_folder / "depth.txt").unlink()
    (tum_folder / "intrinsics.json").write_text(
        json.dumps({"width": 640, "height": 480, "fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5})
    )
    with TumFolderSource(tum_folder) as src:
        frames = list(src)
    assert len(frames) == 3
    assert frames[0].intrinsics == CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5)


def test_tum_damaged_and_missing_files(tum_folder: Path) -> None:
    first_depth = sorted((tum_folder / "depth").iterdir())[0]
    first_depth.write_bytes(b"\x89PNG broken")
    last_rgb = sorted((tum_folder / "rgb").iterdir())[1]
    last_rgb.unlink()
    with TumFolderSource(tum_folder) as src:
        frames = list(src)
        notes = src.skipped
    assert len(frames) == 1
    assert any("could not be decoded" in n and first_depth.name in n for n in notes)
    assert any("listed but missing" in n for n in notes)
    (tum_folder / "rgb.txt").write_text("1.0\n")
    with pytest.raises(SourceError, match=r"rgb\.txt:1: expected 'timestamp filename'"):
        TumFolderSource(tum_folder)


def _write_pair(folder: Path, color_name: str, depth_name: str | None, value: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / color_name).parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / color_name), np.full((6, 8, 3), value, np.uint8))
    if depth_name:
        (folder / depth_name).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(folder / depth_name), np.full((6, 8), 1000 + value, np.uint16))


@pytest.mark.parametrize(
    ("color", "depth"),
    [
        ("color_{:06d}.png", "depth_{:06d}.png"),
        ("rgb-{:04d}.jpg", "depth-{:04d}.png"),
        ("frame{:05d}.png", "depth{:05d}.png"),
        ("{:06d}_color.png", "{:06d}_depth.png"),
        ("color/{:06d}.png", "depth/{:06d}.png"),
        ("rgb/{:03d}.png", "depth/{:03d}.png"),
    ],
)
def test_numbered_pairs_patterns(tmp_path: Path, color: str, depth: str) -> None:
    root = tmp_path / "pairs"
    for n in (3, 1, 2):
        _write_pair(root, color.format(n), depth.format(n), 10 * n)
    with open_folder(root, fps=10.0) as src:
        assert isinstance(src, PairFolderSource)
        frames = list(src)
    assert [f.timestamp_ns for f in frames] == [100_000_000, 200_000_000, 300_000_000]
    assert [int(f.depth[0, 0]) for f in frames if f.depth is not None] == [1010, 1020, 1030]
    assert all(f.depth_scale == 0.001 for f in frames)


def test_pairs_npy_depth_missing_depth_and_size_mismatch(tmp_path: Path) -> None:
    root = tmp_path / "p"
    _write_pair(root, "color_1.png", None, 1)
    np.save(root / "depth_1.npy", np.full((6, 8), 1.5, np.float32))
    _write_pair(root, "color_2.png", None, 2)  # no depth: yielded without depth
    _write_pair(root, "color_3.png", None, 3)
    cv2.imwrite(str(root / "depth_3.png"), np.zeros((3, 4), np.uint16))  # wrong size: skipped
    (root / "timestamps.txt").write_text("1 5.0\n2 5.5\n3 6.0\n")
    with PairFolderSource(root) as src:
        frames = list(src)
        notes = src.skipped
    assert [f.timestamp_ns for f in frames] == [5_000_000_000, 5_500_000_000]
    assert frames[0].depth is not None and frames[0].depth.dtype == np.float32
    assert frames[1].depth is None
    assert any("have no depth file" in n for n in notes)
    assert any("differs from colour" in n for n in notes)


def test_not_an_image_folder(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(SourceError, match="not a recognised image folder"):
        open_folder(tmp_path)
