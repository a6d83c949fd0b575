"""Image folders: the TUM RGB-D layout and plain numbered colour/depth pairs.

TUM RGB-D (:class:`TumFolderSource`)
    ``rgb/`` and ``depth/`` with ``rgb.txt`` / ``depth.txt`` (``timestamp filename`` lines, ``#`` comments);
    without the lists, file names are the timestamps (``1305031102.175304.png``). Colour and depth are
    associated by nearest timestamp within ``max_difference_s`` (0.02 s, as TUM's ``associate.py``), each
    depth image used at most once. Depth is 16-bit PNG, 5000 units per metre (``depth_scale`` 0.0002).

Numbered pairs (:class:`PairFolderSource`)
    Colour and depth files that share a number, in one folder or in two sub-folders. Recognised names
    (case-insensitive, any number of digits, extensions ``.png .jpg .jpeg .bmp .tif .tiff`` and ``.npy``):
    ``color_000001.png`` / ``depth_000001.png`` (also ``colour_``, ``rgb_``, ``image_``, ``frame_`` for colour,
    and ``-`` or no separator), ``000001_color.png`` / ``000001_depth.png``, and ``color/000001.png`` /
    ``depth/000001.png`` (sub-folders ``color``, ``colour``, ``rgb``, ``image``, ``images`` and ``depth``).
    Depth: 16-bit PNG/TIFF in ``depth_scale`` units (default 0.001, millimetres), or float32 metres
    (``.npy`` or 32-bit TIFF). Frames without a depth file get ``depth=None``; a folder with colour only runs
    in no-depth mode. Timestamps are ``number / fps`` unless a ``timestamps.txt`` (``number timestamp_s``
    lines) is present.

Both read an optional ``intrinsics.json`` (or ``camera.json``) in the folder: ``{"width", "height", "fx",
"fy", "cx", "cy"}`` and optionally ``"depth_scale"``.
"""

from __future__ import annotations

import bisect
import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import SourceError, require
from parc.frames import CameraIntrinsics, Frame
from parc.jsonlines import loads_json
from parc.media import DEPTH_SUFFIXES, IMAGE_SUFFIXES
from parc.safeimage import decode_image_bytes
from parc.safeyaml import read_text
from parc.sources.base import SourceBase

__all__ = ["PairFolderSource", "TumFolderSource", "is_pair_folder", "is_tum_folder", "open_folder"]

IMAGE_EXT = IMAGE_SUFFIXES  # the tables are parc.media's
DEPTH_EXT = DEPTH_SUFFIXES
COLOR_WORDS = ("color", "colour", "rgb", "image", "img", "frame")
COLOR_DIRS = ("color", "colour", "rgb", "image", "images")


def _read_json(p: Path) -> Any:
    """The JSON value of ``p`` (read through :func:`parc.safeyaml.read_text`: size limit, strict UTF-8);
    every failure, a hostile nesting included, is a :class:`SourceError` naming the file."""
    text = read_text(p, error=SourceError, what="the JSON file")
    return loads_json(text, str(p), error=SourceError, expected="a flat object", document=True)


def _number(d: dict[str, Any], key: str, p: Path, *, whole: bool = False) -> float:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0 or v > 1e9:
        kind = "a positive whole number" if whole else "a positive number"
        msg = f"{p}: field {key!r}: expected {kind}, found {str(v)[:40] if v is not None else 'nothing'}"
        raise SourceError(msg)
    if whole and v != int(v):
        msg = f"{p}: field {key!r}: expected a whole number of pixels, found {v}"
        raise SourceError(msg)
    return float(v)


def _read_intrinsics(folder: Path) -> tuple[CameraIntrinsics | None, float | None]:
    for name in ("intrinsics.json", "camera.json"):
        p = folder / name
        if p.is_file():
            d = _read_json(p)
            if not isinstance(d, dict):
                msg = f"{p}: expected a JSON object with width, height, fx, fy, cx, cy; found {type(d).__name__}"
                raise SourceError(msg)
            w, h = (int(_number(d, k, p, whole=True)) for k in ("width", "height"))
            fx, fy = (_number(d, k, p) for k in ("fx", "fy"))
            cx, cy = (_number(d, k, p) if d.get(k) != 0 else 0.0 for k in ("cx", "cy"))
            intr = CameraIntrinsics(w, h, fx, fy, cx, cy)
            scale = _number(d, "depth_scale", p) if d.get("depth_scale") is not None else None
            return intr, scale
    return None, None


def _text_lines(p: Path) -> list[str]:
    return read_text(p, error=SourceError, what="the list").splitlines()


def _seconds(text: str, where: str, expected: str) -> float:
    try:
        t = float(text)
    except ValueError as err:
        msg = f"{where}: expected {expected}, found {text[:40]!r}"
        raise SourceError(msg) from err
    if not math.isfinite(t) or abs(t) > 1e10:  # NaN, inf, or beyond year 2286
        msg = f"{where}: expected {expected} (a finite time in seconds), found {text[:40]!r}"
        raise SourceError(msg)
    return t


def _imread(path: Path, *, depth: bool) -> npt.NDArray[Any]:
    if path.suffix.lower() == ".npy":
        try:
            a = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as err:
            msg = f"{path}: unreadable .npy ({err})"
            raise SourceError(msg) from err
        if a.dtype not in (np.uint16, np.float32):
            a = a.astype(np.float32)
        return np.ascontiguousarray(a)
    cv2: Any = require("cv2", "vision")
    flag = cv2.IMREAD_UNCHANGED if depth else cv2.IMREAD_COLOR
    try:
        data = path.read_bytes()
    except OSError as err:
        msg = f"{path}: cannot read the image ({err.strerror or err})"
        raise SourceError(msg) from err
    # the header's size is checked before OpenCV decodes anything (a 65535×65535 header must never reach it)
    img = decode_image_bytes(data, flag, where=str(path), error=SourceError)
    if img is None:
        msg = f"{path}: could not be decoded as an image (truncated or not an image?)"
        raise SourceError(msg)
    if depth:
        if img.ndim == 3:
            msg = f"{path}: expected a single-channel depth image, found {img.shape[2]} channels"
            raise SourceError(msg)
        if img.dtype not in (np.uint16, np.float32):
            if img.dtype == np.float64:
                img = img.astype(np.float32)
            else:
                msg = f"{path}: expected 16-bit or 32-bit float depth, found {img.dtype}"
                raise SourceError(msg)
    return np.ascontiguousarray(img)


def _existing_folder(folder: str | Path) -> Path:
    path = Path(folder)
    if not path.is_dir():
        msg = f"{path}: not a folder"
        raise SourceError(msg)
    return path


class _FolderBase(SourceBase):
    name: str

    def __init__(self, folder: Path, *, depth_scale: float | None, intrinsics: CameraIntrinsics | None) -> None:
        self.folder = folder
        file_intr, file_scale = _read_intrinsics(folder)
        self.intrinsics = intrinsics or file_intr
        self._scale_opt = depth_scale if depth_scale is not None else file_scale
        self._items: list[tuple[int, Path, Path | None, int]] = []  # (timestamp_ns, colour, depth, number)
        self._notes: list[str] = []  # found while listing the folder
        self._skipped: list[str] = []  # found while reading it

    @property
    def length(self) -> int | None:
        return len(self._items)

    @property
    def skipped(self) -> list[str]:
        return self._notes + self._skipped

    def _scale(self) -> float:
        raise NotImplementedError

    def __iter__(self) -> Iterator[Frame]:
        self._skipped = []
        scale = self._scale()
        index = 0
        for t, cpath, dpath, number in self._items:
            try:
                color = _imread(cpath, depth=False)
                depth = _imread(dpath, depth=True) if dpath is not None else None
                if depth is not None and depth.shape != color.shape[:2]:
                    msg = (
                        f"{dpath}: depth size {depth.shape[1]}×{depth.shape[0]} differs from colour "
                        f"{cpath.name} {color.shape[1]}×{color.shape[0]}"
                    )
                    raise SourceError(msg)
                frame = Frame(
                    color,
                    depth,
                    timestamp_ns=t,
                    index=index,
                    depth_scale=scale,
                    intrinsics=self.intrinsics,
                    meta={"color_path": str(cpath), "depth_path": str(dpath) if dpath else None, "number": number},
                )
            except (SourceError, ValueError) as err:
                self._skipped.append(f"{err} (frame skipped)")
                continue
            index += 1
            yield frame


def _tum_list(folder: Path, sub: str) -> list[tuple[float, Path]]:
    listing = folder / f"{sub}.txt"
    out: list[tuple[float, Path]] = []
    if listing.is_file():
        for n, line in enumerate(_text_lines(listing), 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.split()
            if len(parts) < 2:
                msg = f"{listing}:{n}: expected 'timestamp filename', found {line[:80]!r}"
                raise SourceError(msg)
            out.append((_seconds(parts[0], f"{listing}:{n}", "'timestamp filename'"), folder / parts[1]))
        return out
    for p in sorted((folder / sub).iterdir()):
        if p.suffix.lower() in IMAGE_EXT:
            try:
                stamp = float(p.stem)
            except ValueError:
                continue
            if math.isfinite(stamp) and abs(stamp) <= 1e10:
                out.append((stamp, p))
    return out


def is_tum_folder(folder: Path) -> bool:
    return (
        (folder / "rgb").is_dir()
        and (folder / "depth").is_dir()
        and (
            (folder / "rgb.txt").is_file() or any(re.fullmatch(r"\d+\.\d+", p.stem) for p in (folder / "rgb").iterdir())
        )
    )


class TumFolderSource(_FolderBase):
    """A TUM RGB-D sequence folder (``rgb/``, ``depth/``, ``rgb.txt``, ``depth.txt``).

    >>> import tempfile, pathlib, numpy as np, cv2
    >>> d = pathlib.Path(tempfile.mkdtemp()); (d / "rgb").mkdir(); (d / "depth").mkdir()
    >>> _ = cv2.imwrite(str(d / "rgb/1.000000.png"), np.zeros((4, 6, 3), np.uint8))
    >>> _ = cv2.imwrite(str(d / "depth/1.010000.png"), np.full((4, 6), 5000, np.uint16))
    >>> with TumFolderSource(d) as src:
    ...     [(f.timestamp_ns, float(np.nanmean(f.depth_m()))) for f in src]
    [(1000000000, 1.0)]
    """

    def __init__(
        self,
        folder: str | Path,
        *,
        max_difference_s: float = 0.02,
        depth_scale: float | None = None,
        intrinsics: CameraIntrinsics | None = None,
    ) -> None:
        folder = _existing_folder(folder)
        super().__init__(folder, depth_scale=depth_scale, intrinsics=intrinsics)
        self.name = f"tum:{folder}"
        rgb = _tum_list(folder, "rgb")
        depth = _tum_list(folder, "depth")
        if not rgb:
            msg = f"{folder}: no colour images listed in rgb.txt or found in rgb/"
            raise SourceError(msg)
        dts = [t for t, _ in depth]
        used: set[int] = set()
        unmatched = 0
        for t, p in rgb:
            i = bisect.bisect_left(dts, t)
            best = None
            for j in (i - 1, i):
                if (
                    0 <= j < len(dts)
                    and j not in used
                    and abs(dts[j] - t) <= max_difference_s
                    and (best is None or abs(dts[j] - t) < abs(dts[best] - t))
                ):
                    best = j
            if best is None:
                unmatched += 1
                continue
            used.add(best)
            if not p.is_file() or not depth[best][1].is_file():
                missing = p if not p.is_file() else depth[best][1]
                self._notes.append(f"{missing}: listed but missing (frame skipped)")
                continue
            self._items.append((round(t * 1e9), p, depth[best][1], len(self._items)))
        if unmatched:
            self._notes.append(
                f"{unmatched} colour image(s) had no depth image within {max_difference_s:g} s (skipped)"
            )
        if not self._items:
            msg = f"{folder}: no colour image could be associated with a depth image within {max_difference_s:g} s"
            raise SourceError(msg)

    def _scale(self) -> float:
        return self._scale_opt if self._scale_opt is not None else 1.0 / 5000.0


_NUM_PATTERNS = [
    # (regex on the file name, kind group or fixed kind)
    re.compile(r"^(?P<kind>color|colour|rgb|image|img|frame|depth)[_\-]?(?P<num>\d+)$", re.IGNORECASE),
    re.compile(r"^(?P<num>\d+)[_\-\.]?(?P<kind>color|colour|rgb|image|img|depth)$", re.IGNORECASE),
]


def _pairs_in(folder: Path) -> tuple[dict[int, Path], dict[int, Path]]:
    colors: dict[int, Path] = {}
    depths: dict[int, Path] = {}
    for p in sorted(folder.iterdir()):
        if not p.is_file():
            continue
        ext = p.suffix.lower()
        for pat in _NUM_PATTERNS:
            m = pat.match(p.stem)
            if m:
                num = int(m["num"])
                if m["kind"].lower() == "depth":
                    if ext in DEPTH_EXT:
                        depths[num] = p
                elif ext in IMAGE_EXT:
                    colors[num] = p
                break
    if colors:
        return colors, depths
    for cdir in COLOR_DIRS:
        if (folder / cdir).is_dir():
            for p in sorted((folder / cdir).iterdir()):
                if p.suffix.lower() in IMAGE_EXT and p.stem.isdigit():
                    colors[int(p.stem)] = p
            break
    if (folder / "depth").is_dir():
        for p in sorted((folder / "depth").iterdir()):
            if p.suffix.lower() in DEPTH_EXT and p.stem.isdigit():
                depths[int(p.stem)] = p
    return colors, depths


def is_pair_folder(folder: Path) -> bool:
    return bool(_pairs_in(folder)[0])


class PairFolderSource(_FolderBase):
    """A folder of numbered colour/depth pairs (see the module docstring for the recognised names)."""

    def __init__(
        self,
        folder: str | Path,
        *,
        fps: float = 30.0,
        depth_scale: float | None = None,
        intrinsics: CameraIntrinsics | None = None,
    ) -> None:
        folder = _existing_folder(folder)
        if not (math.isfinite(fps) and fps > 0):
            msg = f"{folder}: option fps={fps}: expected a finite number > 0"
            raise SourceError(msg)
        super().__init__(folder, depth_scale=depth_scale, intrinsics=intrinsics)
        self.name = f"folder:{folder}"
        colors, depths = _pairs_in(folder)
        if not colors:
            msg = (
                f"{folder}: no numbered colour images found (expected e.g. color_000001.png + depth_000001.png, "
                "000001_color.png + 000001_depth.png, or color/000001.png + depth/000001.png)"
            )
            raise SourceError(msg)
        stamps: dict[int, int] = {}
        tfile = folder / "timestamps.txt"
        if tfile.is_file():
            for n, line in enumerate(_text_lines(tfile), 1):
                parts = line.split()
                if not parts or parts[0].startswith("#"):
                    continue
                if len(parts) < 2 or not parts[0].isdecimal() or len(parts[0]) > 18:
                    msg = f"{tfile}:{n}: expected 'number timestamp_s', found {line[:80]!r}"
                    raise SourceError(msg)
                stamps[int(parts[0])] = round(_seconds(parts[1], f"{tfile}:{n}", "'number timestamp_s'") * 1e9)
        missing_depth = 0
        for num in sorted(colors):
            d = depths.get(num)
            if d is None and depths:
                missing_depth += 1
            t = stamps.get(num, round(num / fps * 1e9))
            self._items.append((t, colors[num], d, num))
        if missing_depth:
            self._notes.append(f"{missing_depth} colour image(s) have no depth file (yielded without depth)")

    def _scale(self) -> float:
        return self._scale_opt if self._scale_opt is not None else 0.001


def open_folder(folder: str | Path, **options: Any) -> TumFolderSource | PairFolderSource:
    """The right folder source for ``folder`` (TUM layout first, then numbered pairs)."""
    folder = Path(folder)
    if is_tum_folder(folder):
        return TumFolderSource(folder, **options)
    if is_pair_folder(folder):
        return PairFolderSource(folder, **options)
    msg = (
        f"{folder}: not a recognised image folder: expected a TUM RGB-D layout (rgb/, depth/, rgb.txt) or numbered "
        "pairs (color_000001.png + depth_000001.png, 000001_color.png + 000001_depth.png, color/ + depth/)"
    )
    raise SourceError(msg)
