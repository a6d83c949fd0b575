"""The asset registry: model weights and third-party data that PARC downloads instead of shipping.

Each asset is a named group of files; each file has an upstream URL (pinned to a commit) and a sha256.
Files are fetched with `pooch <https://www.fatiando.org/pooch>`_ into the user cache directory
(``platformdirs.user_cache_dir("parc")/assets/<asset>/``, or ``$PARC_CACHE_DIR/assets/<asset>/``), checked
against their sha256, and reused from there. A progress bar is shown while downloading on a terminal.

``PARC_ASSET_MIRROR`` points the registry at a local folder laid out like PARC's shared data folder
(``models/<file>``, ``plan-libraries/parc-pr/<file>``): files are then taken from it (checked against the same
sha256) and nothing is downloaded. Tests and CI set it to ``../shared/data``.

Offline and without a cached copy, :class:`~parc.errors.AssetError` names the asset, the URL and how to fetch it.

>>> sorted(ASSETS)
['parc-pr-exp2', 'yolo-fastest-1.1', 'yolo-fastest-1.1-xl']
>>> ASSETS["yolo-fastest-1.1-xl"].licence
'public domain (Darknet YOLO licence)'
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from parc.errors import AssetError

__all__ = [
    "ASSETS",
    "Asset",
    "AssetFile",
    "asset_dir",
    "cache_root",
    "fetch",
    "fetch_file",
    "is_present",
    "mirror_root",
    "status",
]

_YOLO_COMMIT = "96a2900d163196c396e73f3fdab04ca4dd9a2f70"
_YOLO_URL = f"https://raw.githubusercontent.com/dog-qiuqiu/Yolo-Fastest/{_YOLO_COMMIT}/ModelZoo/yolo-fastest-1.1_coco"
_PARC_PR_COMMIT = "aa7a565a812ddd4fd9d9cde3ff05ba1ab60a670b"
_PARC_PR_URL = f"https://raw.githubusercontent.com/jean-massardi/PARC-PR/{_PARC_PR_COMMIT}/Plans"


@dataclass(frozen=True)
class AssetFile:
    """One file of an asset: its name, upstream URL, sha256 and place in a mirror folder."""

    name: str
    url: str
    sha256: str
    mirror_path: str
    size: int


@dataclass(frozen=True)
class Asset:
    """A named group of files fetched together (a model: cfg + weights + class names; a plan library)."""

    name: str
    description: str
    licence: str
    homepage: str
    files: tuple[AssetFile, ...]

    def file(self, filename: str) -> AssetFile:
        for f in self.files:
            if f.name == filename:
                return f
        msg = f"asset {self.name!r} has no file {filename!r} (its files: {', '.join(f.name for f in self.files)})"
        raise AssetError(msg)

    @property
    def size(self) -> int:
        return sum(f.size for f in self.files)


_COCO_NAMES = AssetFile(
    "coco.names",
    f"{_YOLO_URL}/coco.names",
    "634a1132eb33f8091d60f2c346ababe8b905ae08387037aed883953b7329af84",
    "models/coco.names",
    625,
)


def _yolo(variant: str, cfg_sha: str, w_sha: str, w_size: int, cfg_size: int, map50: str) -> Asset:
    return Asset(
        name=variant,
        description=f"{variant.replace('yolo', 'Yolo').replace('-fastest', '-Fastest')}: tiny YOLOv3-family COCO "
        f"detector, Darknet format (COCO mAP@0.5 {map50})",
        licence="public domain (Darknet YOLO licence)",
        homepage="https://github.com/dog-qiuqiu/Yolo-Fastest",
        files=(
            AssetFile(f"{variant}.cfg", f"{_YOLO_URL}/{variant}.cfg", cfg_sha, f"models/{variant}.cfg", cfg_size),
            AssetFile(
                f"{variant}.weights", f"{_YOLO_URL}/{variant}.weights", w_sha, f"models/{variant}.weights", w_size
            ),
            _COCO_NAMES,
        ),
    )


#: Every asset PARC knows, by name.
ASSETS: Mapping[str, Asset] = {
    a.name: a
    for a in (
        _yolo(
            "yolo-fastest-1.1",
            "f6df5775c1e862998cf69046eba9265be3ae84dfe8b2caab7529823f0795bf70",
            "1c445c42bbd6df63edea2cc69f99667b5650d663ca11e34b116240740cd42890",
            1384268,
            9685,
            "24.4 %",
        ),
        _yolo(
            "yolo-fastest-1.1-xl",
            "c458427acc4fbeabceff4528ef7b65b066c0308ce599460f8ba299eba63abad3",
            "fac5fb41786c1f38f04972a658443b189f48720d7d117f9a044100e98a35b0c5",
            3693964,
            9696,
            "34.3 %",
        ),
        Asset(
            name="parc-pr-exp2",
            description="the PARC authors' experiment-2 plan library (integer format; libraries exp2, exp2-raw)",
            licence="GPL-3.0 (fetched from its repository, never shipped with PARC)",
            homepage="https://github.com/jean-massardi/PARC-PR",
            files=(
                AssetFile(
                    "bibliotheque_plan.txt",
                    f"{_PARC_PR_URL}/bibliotheque_plan.txt",
                    "3281818a762f0c050dda43840753958c7a88862d20b4c2ba230cd1ddb5ad792c",
                    "plan-libraries/parc-pr/bibliotheque_plan.txt",
                    1025,
                ),
            ),
        ),
    )
}


def _asset(name: str) -> Asset:
    try:
        return ASSETS[name]
    except KeyError:
        msg = f"unknown asset {name!r} (expected one of: {', '.join(sorted(ASSETS))})"
        raise AssetError(msg) from None


def cache_root() -> Path:
    """Where downloaded assets are kept: ``$PARC_CACHE_DIR/assets`` or the user cache directory."""
    env = os.environ.get("PARC_CACHE_DIR")
    if env:
        return Path(env).expanduser() / "assets"
    import platformdirs

    return Path(platformdirs.user_cache_dir("parc", appauthor=False)) / "assets"


def mirror_root() -> Path | None:
    """The local mirror folder named by ``PARC_ASSET_MIRROR``, or None."""
    env = os.environ.get("PARC_ASSET_MIRROR")
    return Path(env).expanduser() if env else None


def asset_dir(name: str) -> Path:
    """The cache folder of asset ``name`` (which may not exist yet)."""
    return cache_root() / _asset(name).name


@lru_cache(maxsize=64)
def _sha256(path: Path, mtime_ns: int, size: int) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _verified(path: Path, f: AssetFile) -> bool:
    try:
        st = path.stat()
    except OSError:
        return False
    return path.is_file() and _sha256(path, st.st_mtime_ns, st.st_size) == f.sha256


def _local(a: Asset, f: AssetFile) -> Path | None:
    """A verified local copy of ``f``: in the mirror, else in the cache; None when neither has it."""
    mirror = mirror_root()
    if mirror is not None:
        p = mirror / f.mirror_path
        if p.exists():
            if not _verified(p, f):
                msg = f"{p}: the mirror's copy of asset {a.name!r} file {f.name!r} does not match its sha256 {f.sha256}"
                raise AssetError(msg)
            return p
    cached = cache_root() / a.name / f.name
    return cached if _verified(cached, f) else None


def is_present(name: str) -> bool:
    """Whether every file of asset ``name`` is available locally (mirror or cache), without downloading."""
    a = _asset(name)
    try:
        return all(_local(a, f) is not None for f in a.files)
    except AssetError:
        return False


def status(name: str) -> dict[str, Path | None]:
    """File name → verified local path (or None when missing) for asset ``name``; downloads nothing."""
    a = _asset(name)
    return {f.name: _local(a, f) for f in a.files}


def _download(a: Asset, f: AssetFile, *, progress: bool | None) -> Path:
    import pooch

    dest = cache_root() / a.name
    if progress is None:
        progress = sys.stderr.isatty()
    mirror = mirror_root()
    hint = (
        f"fetch it with `parc models fetch {a.name}` on a machine with network access (it is cached in "
        f"{dest}), or set PARC_ASSET_MIRROR to a folder holding {f.mirror_path}"
    )
    if mirror is not None:
        hint += f" (PARC_ASSET_MIRROR={mirror} has no {f.mirror_path})"
    try:
        dest.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        msg = f"asset {a.name!r}: cannot create the cache folder {dest}: {err.strerror or err} (set PARC_CACHE_DIR)"
        raise AssetError(msg) from err
    try:
        print(f"parc: downloading {a.name} file {f.name} ({f.size / 1e6:.1f} MB) from {f.url}", file=sys.stderr)
        got = pooch.retrieve(
            f.url,
            known_hash=f"sha256:{f.sha256}",
            fname=f.name,
            path=dest,
            progressbar=progress,
        )
    except ValueError as err:  # pooch: hash mismatch
        msg = f"asset {a.name!r}: the download of {f.url} does not match its sha256 {f.sha256}: {err}"
        raise AssetError(msg) from err
    except Exception as err:  # connection, HTTP and write errors (no local copy: say how to get one)
        msg = f"asset {a.name!r}: cannot download {f.name} from {f.url} ({type(err).__name__}: {err}); {hint}"
        raise AssetError(msg) from err
    return Path(got)


def fetch_file(name: str, filename: str, *, progress: bool | None = None) -> Path:
    """Local path of file ``filename`` of asset ``name``, downloading it (once) when needed."""
    a = _asset(name)
    f = a.file(filename)
    local = _local(a, f)
    return local if local is not None else _download(a, f, progress=progress)


def fetch(name: str, *, progress: bool | None = None) -> dict[str, Path]:
    """File name → local path for every file of asset ``name``, downloading what is missing."""
    return {f.name: fetch_file(name, f.name, progress=progress) for f in _asset(name).files}
