"""``open_source(uri, **options)``: the right :class:`~parc.sources.base.Source` for a URI, path or suffix.

==========================================  ===============================================================
URI                                         source
==========================================  ===============================================================
``realsense://`` / ``realsense://SERIAL``   live RealSense camera (:mod:`parc.sources.realsense`)
``PATH.bag`` / ``PATH.db3`` / ``PATH.mcap``  ROS 1 bag, ROS 2 SQLite / MCAP file (:mod:`parc.sources.bag`)
ROS 2 bag folder (has ``metadata.yaml``)    ROS 2 bag (:mod:`parc.sources.bag`)
TUM folder (``rgb/``, ``depth/``, lists)    TUM RGB-D sequence (:mod:`parc.sources.folder`)
folder of numbered pairs                    colour/depth pairs (:mod:`parc.sources.folder`)
``PATH.mp4`` ``.webm`` ``.gif`` …           video, colour only (:mod:`parc.sources.video`)
any file FFmpeg decodes (by content)        video, whatever its name (magic bytes, then OpenCV tries it)
``ros2://[DOMAIN]``                         live ROS 2 images over DDS (:mod:`parc.sources.ros2`)
``sim://LIB``                               the RGB-D simulator (:mod:`parc.sim`)
``bag:PATH`` ``tum:PATH`` ``folder:PATH``   force a kind regardless of the suffix
``video:PATH``
==========================================  ===============================================================

Options come as keyword arguments or as a query string (``run.bag?color=/cam/rgb&tolerance_ms=30``);
query values are parsed as int, float or boolean where they look like one. Short option names are accepted
for bags and ``ros2://`` (``color``, ``depth``, ``info``, ``tolerance_ms``). Other packages add schemes with
:func:`register_source`.
"""

from __future__ import annotations

import importlib
import inspect
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from parc.errors import ConfigError, ParcError, SourceError
from parc.media import BAG_SUFFIXES, VIDEO_READ_SUFFIXES
from parc.sources.base import Source
from parc.uri import call_with_options, split_options

__all__ = ["SOURCE_SCHEMES", "open_source", "register_source"]

SourceFactory = Callable[..., Source]
_EXTRA: dict[str, SourceFactory] = {}

_BAG_ALIASES = {
    "color": "color_topic",
    "colour": "color_topic",
    "depth": "depth_topic",
    "info": "camera_info_topic",
    "camera_info": "camera_info_topic",
    "tolerance_ms": "sync_tolerance_ms",
    "tolerance": "sync_tolerance_ms",
}

SOURCE_SCHEMES = ("realsense://", "ros2://", "sim://", "bag:", "tum:", "folder:", "video:")


def register_source(scheme: str, factory: SourceFactory) -> None:
    """Make ``open_source("SCHEME://…")`` call ``factory(rest, **options)``."""
    _EXTRA[scheme.rstrip(":/").lower()] = factory


def _bag(path: str, opts: dict[str, Any]) -> Source:
    from parc.sources.bag import BagSource

    kw = {_BAG_ALIASES.get(k, k): v for k, v in opts.items()}
    return _call(BagSource, f"bag source {path}", path, **kw)


def _parameters(factory: Callable[..., Any]) -> dict[str, tuple[str, Any]]:
    """``{name: (annotation text, default)}`` of ``factory`` (and of the simulator's ``SimConfig`` fields)."""
    out: dict[str, tuple[str, Any]] = {}
    try:
        for name, par in inspect.signature(factory).parameters.items():
            ann = par.annotation if isinstance(par.annotation, str) else getattr(par.annotation, "__name__", "")
            out[name] = (ann, par.default)
    except (TypeError, ValueError):
        return out
    if getattr(factory, "__name__", "") == "SimSource":  # its **settings are SimConfig fields
        import dataclasses

        for f in dataclasses.fields(_simulator("SimConfig")):
            out.setdefault(f.name, (f.type if isinstance(f.type, str) else "", f.default))
    return out


def _check_numbers(factory: Callable[..., Any], what: str, kw: dict[str, Any]) -> None:
    """A value that cannot be a numeric parameter (``sim://lib?n=abc``, ``fps=nan``, ``width=1e309``,
    ``n=none``, ``width=2.5``) is bad input that names the option."""
    params = _parameters(factory)
    for key, value in kw.items():
        if key not in params:
            continue
        ann, default = params[key]
        numeric = (isinstance(default, int | float) and not isinstance(default, bool)) or (
            "str" not in ann and ("int" in ann or "float" in ann)
        )
        if not numeric or isinstance(value, list | tuple | dict):
            continue
        whole = "int" in ann and "float" not in ann if ann else isinstance(default, int)
        expected = ""
        if value is None:
            expected = "" if default is None or "None" in ann else "a number"
        elif isinstance(value, str | bool):
            expected = "a number"
        elif isinstance(value, float) and not math.isfinite(value):
            expected = "a finite number"
        elif whole and isinstance(value, float):
            expected = "a whole number"
        elif key == "seed" and value < 0:
            expected = "a seed >= 0"
        if expected:
            msg = f"{what}: option {key}={value!r}: expected {expected}"
            raise ConfigError(msg)


def _call(factory: Callable[..., Source], what: str, *args: Any, **kw: Any) -> Source:
    _check_numbers(factory, what, kw)
    try:
        return call_with_options(factory, what, *args, **kw)
    except ParcError as err:  # name the source the error is about (``sim://lib: unknown setting …``)
        if what in str(err) or str(args[0] if args else "") in str(err):
            raise
        raise type(err)(f"{what}: {err}") from err


#: the simulator is a source registered here by its module path (``sim://``): parc.sim stands above the sources
#: (it reads image folders and plan libraries), so this floor names it without importing it
SIMULATOR = "parc.sim"


def _simulator(attr: str) -> Any:
    return getattr(importlib.import_module(SIMULATOR), attr)


def _sim(rest: str, opts: dict[str, Any]) -> Source:
    """``sim://LIB`` (a live simulator) or ``sim://DIR`` (a folder written by ``parc sim``: every execution)."""
    sim_source_class = _simulator("sim_source_class")
    # the class itself, not open_sim: _call checks numeric options against its signature
    return _call(sim_source_class(rest), f"sim://{rest}", rest, **opts)


def open_source(uri: str | Path, **options: Any) -> Source:
    """Open (but do not enter) the source named by ``uri``; keyword options override query options.

    >>> open_source("nowhere.bag")
    Traceback (most recent call last):
    ...
    parc.errors.SourceError: nowhere.bag: no such bag file or folder
    """
    text = str(uri)
    base, opts = split_options(text)
    opts.update(options)
    low = base.lower()
    if "://" in low:
        scheme, rest = base.split("://", 1)
        scheme = scheme.lower()
        rest = unquote(rest)
        if scheme == "realsense":
            from parc.sources.realsense import RealSenseSource

            return _call(RealSenseSource, text, rest.strip("/") or None, **opts)
        if scheme == "ros2":
            from parc.sources.ros2 import Ros2ImageSource

            try:
                domain = int(rest.strip("/")) if rest.strip("/") else None
            except ValueError as err:
                msg = f"{text}: expected ros2://DOMAIN with a ROS domain id (0..232), found {rest!r}"
                raise SourceError(msg) from err
            kw = {_BAG_ALIASES.get(k, k): v for k, v in opts.items()}
            return _call(Ros2ImageSource, text, domain=domain, **kw)
        if scheme == "sim":
            return _sim(rest, opts)
        if scheme == "file":
            return open_source(rest, **opts)
        if scheme in _EXTRA:
            return _call(_EXTRA[scheme], text, rest, **opts)
        msg = f"{text}: unknown source scheme {scheme!r}; expected one of {', '.join(SOURCE_SCHEMES)} or a path"
        raise SourceError(msg)
    for prefix in ("bag:", "tum:", "folder:", "video:"):
        if low.startswith(prefix) and len(base) > len(prefix) + 1:  # not a Windows drive letter
            return _by_kind(prefix[:-1], base[len(prefix) :], opts)
    path = Path(base)
    suffix = path.suffix.lower()
    if suffix in BAG_SUFFIXES:
        return _bag(base, opts)
    if suffix in VIDEO_READ_SUFFIXES:
        return _by_kind("video", base, opts)
    if path.is_dir():
        if (path / "sequences.jsonl").is_file():  # written by `parc sim`: every execution, with its true goal
            return _sim(base, opts)
        if (path / "metadata.yaml").is_file() or any(path.glob("*.mcap")) or any(path.glob("*.db3")):
            return _bag(base, opts)
        from parc.sources.folder import open_folder

        return _call(open_folder, text, path, **opts)
    if not path.exists():
        msg = (
            f"{text}: no such file or folder (expected a bag, an image folder, a video, realsense://, ros2:// or "
            "sim://LIB)"
        )
        raise SourceError(msg)
    from parc.sources.video import is_video_file

    if is_video_file(path):  # recognised by content: GIF, WebM, … under any name (parc.sources.video)
        return _by_kind("video", base, opts)
    msg = (
        f"{text}: unrecognised input (suffix {suffix or 'none'!r}, and neither a known container's content nor "
        "anything OpenCV/FFmpeg decodes); expected .bag, .db3, .mcap, a video or a folder"
    )
    raise SourceError(msg)


def _by_kind(kind: str, path: str, opts: dict[str, Any]) -> Source:
    if kind == "bag":
        return _bag(path, opts)
    if kind == "video":
        from parc.sources.video import VideoSource

        return _call(VideoSource, f"video:{path}", path, **opts)
    from parc.sources.folder import PairFolderSource, TumFolderSource

    cls = TumFolderSource if kind == "tum" else PairFolderSource
    return _call(cls, f"{kind}:{path}", path, **opts)
