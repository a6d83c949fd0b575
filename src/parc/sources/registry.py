"""``create_source(uri, **options)``: the right :class:`~parc.sources.base.Source` for a URI, path or suffix.

==========================================  ===============================================================
URI                                         source (kind in :data:`SOURCES`)
==========================================  ===============================================================
``realsense://`` / ``realsense://SERIAL``   live RealSense camera (``realsense``, :mod:`parc.sources.realsense`)
``PATH.bag`` / ``PATH.db3`` / ``PATH.mcap``  ROS 1 bag, ROS 2 SQLite / MCAP file (``bag``, :mod:`parc.sources.bag`)
ROS 2 bag folder (has ``metadata.yaml``)    ROS 2 bag (``bag``)
TUM folder (``rgb/``, ``depth/``, lists)    TUM RGB-D sequence (``tum``, :mod:`parc.sources.folder`)
folder of numbered pairs                    colour/depth pairs (``folder``, :mod:`parc.sources.folder`)
``PATH.mp4`` ``.webm`` ``.gif`` …           video, colour only (``video``, :mod:`parc.sources.video`)
any file FFmpeg decodes (by content)        video, whatever its name (magic bytes, then OpenCV tries it)
``ros2://[DOMAIN]``                         live ROS 2 images over DDS (``ros2``, :mod:`parc.sources.ros2`)
``sim://LIB``                               the RGB-D simulator (``sim``, :mod:`parc.sim`)
``sim://DIR`` / a ``parc sim`` folder       its executions replayed (``sim-recording``, :mod:`parc.sim`)
``KIND:PATH`` / ``KIND://TARGET``           force a kind regardless of the suffix (``bag:``, ``tum:``,
                                            ``folder:``, ``video:``, or any registered kind)
==========================================  ===============================================================

Every kind is a :class:`~parc.registry.Registry` entry of :data:`SOURCES`, a factory called as
``factory(target, **options)``; its options are checked once against its signature (an unknown option, or a
value that cannot be a numeric parameter, is a :class:`~parc.errors.ConfigError` naming the source and the
option). Options come as keyword arguments or as a query string (``run.bag?color=/cam/rgb&tolerance_ms=30``);
query values are parsed as int, float or boolean where they look like one. Short option names are accepted
for bags and ``ros2://`` (``color``, ``depth``, ``info``, ``tolerance_ms``). Other packages add kinds with
:func:`register_source` (docs/plugins.md). ``open_source`` is the older name of :func:`create_source`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import unquote

from parc.errors import ParcError, SourceError
from parc.media import BAG_SUFFIXES, VIDEO_READ_SUFFIXES
from parc.registry import Registry
from parc.sources.base import Source
from parc.uri import split_options

__all__ = ["SOURCES", "SOURCE_SCHEMES", "create_source", "open_source", "register_source", "source_schemes"]

SourceFactory = Callable[..., Source]

#: the source kinds, each a class (or factory) called as ``factory(target, **options)``; the simulator is
#: registered by its module path: ``parc.sim`` stands above the sources, so this floor names it without importing it
SOURCES: Registry[Source] = Registry("source")
SOURCES.register("bag", "parc.sources.bag:BagSource")
SOURCES.register("tum", "parc.sources.folder:TumFolderSource")
SOURCES.register("folder", "parc.sources.folder:PairFolderSource")
SOURCES.register("video", "parc.sources.video:VideoSource")
SOURCES.register("realsense", "parc.sources.realsense:RealSenseSource")
SOURCES.register("ros2", "parc.sources.ros2:Ros2ImageSource")
SOURCES.register("sim", "parc.sim:SimSource", options="parc.sim:SimConfig")
SOURCES.register("sim-recording", "parc.sim:SimRecordingSource")

#: the short option names of the kinds that read ROS topics
_TOPIC_ALIASES = {
    "color": "color_topic",
    "colour": "color_topic",
    "depth": "depth_topic",
    "info": "camera_info_topic",
    "camera_info": "camera_info_topic",
    "tolerance_ms": "sync_tolerance_ms",
    "tolerance": "sync_tolerance_ms",
}
_ALIASED = ("bag", "ros2")
#: the kinds written ``KIND://TARGET`` (devices and the simulator); the others are ``KIND:PATH``
_SCHEMES = ("realsense", "ros2", "sim")
#: the kinds of a file or a folder, written ``KIND:PATH``
_PATHS = ("bag", "tum", "folder", "video")
SOURCE_SCHEMES = (*(f"{k}://" for k in _SCHEMES), *(f"{k}:" for k in _PATHS))


def source_schemes() -> tuple[str, ...]:
    """How each kind is written: :data:`SOURCE_SCHEMES` and then the registered kinds (``KIND://``)."""
    extra = (f"{k}://" for k in SOURCES if k not in _PATHS and k not in _SCHEMES and k != "sim-recording")
    return (*SOURCE_SCHEMES, *extra)


def register_source(kind: str, factory: SourceFactory | str) -> None:
    """Make ``create_source("KIND://…")`` (and ``"KIND:…"``) call ``factory(rest, **options)``; ``factory``
    may be a ``"package.module:attribute"`` path, imported on first use."""
    SOURCES.register(kind.rstrip(":/"), factory)


def _target(kind: str, rest: str, text: str) -> Any:
    """The first argument of ``kind``'s factory, from the URI's target."""
    if kind == "realsense":
        return rest.strip("/") or None
    if kind == "ros2":
        try:
            return int(rest.strip("/")) if rest.strip("/") else None
        except ValueError as err:
            msg = f"{text}: expected ros2://DOMAIN with a ROS domain id (0..232), found {rest!r}"
            raise SourceError(msg) from err
    return rest


def _create(kind: str, target: Any, what: str, opts: dict[str, Any]) -> Source:
    """``SOURCES.create(kind, target, **opts)``; a ``ParcError`` that does not name the source is made to."""
    if kind in _ALIASED:
        opts = {_TOPIC_ALIASES.get(k, k): v for k, v in opts.items()}
    try:
        return SOURCES.create(kind, target, what=what, **opts)
    except ParcError as err:  # name the source the error is about (``sim://lib: unknown setting …``)
        if what in str(err) or str(target if target is not None else "") in str(err):
            raise
        raise type(err)(f"{what}: {err}") from err


def _is_sim_recording(path: str) -> bool:
    return bool(importlib.import_module("parc.sim").is_sim_recording(path))


def _by_kind(kind: str, rest: str, text: str, opts: dict[str, Any]) -> Source:
    """The source of a kind the URI names (``KIND://REST`` or ``KIND:REST``)."""
    if kind == "sim":
        kind = "sim-recording" if _is_sim_recording(rest) else "sim"
        return _create(kind, rest, f"sim://{rest}", opts)
    if kind not in _PATHS:
        return _create(kind, _target(kind, rest, text), text, opts)
    what = f"bag source {rest}" if kind == "bag" else f"{kind}:{rest}"
    return _create(kind, rest, what, opts)


def create_source(uri: str | Path, **options: Any) -> Source:
    """Open (but do not enter) the source named by ``uri``; keyword options override query options.

    >>> create_source("nowhere.bag")
    Traceback (most recent call last):
    ...
    parc.errors.SourceError: nowhere.bag: no such bag file or folder
    >>> create_source("realsense://?colour_depth=1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    parc.errors.ConfigError: realsense://?colour_depth=1: bad option 'colour_depth' (expected width, height, ...)
    """
    text = str(uri)
    base, opts = split_options(text)
    opts.update(options)
    low = base.lower()
    if "://" in low:
        scheme, rest = base.split("://", 1)
        scheme = scheme.lower()
        rest = unquote(rest)
        if scheme == "file":
            return create_source(rest, **opts)
        if scheme in SOURCES:
            return _by_kind(scheme, rest, text, opts)
        msg = f"{text}: unknown source scheme {scheme!r}; expected one of {', '.join(source_schemes())} or a path"
        raise SourceError(msg)
    kind, sep, rest = base.partition(":")
    if sep and len(kind) > 1 and kind.lower() in SOURCES and rest:  # bag:PATH, tum:PATH … (not a drive letter)
        return _by_kind(kind.lower(), rest, text, opts)
    path = Path(base)
    suffix = path.suffix.lower()
    if suffix in BAG_SUFFIXES:
        return _by_kind("bag", base, text, opts)
    if suffix in VIDEO_READ_SUFFIXES:
        return _by_kind("video", base, text, opts)
    if path.is_dir():
        return _folder(path, base, text, opts)
    if not path.exists():
        msg = (
            f"{text}: no such file or folder (expected a bag, an image folder, a video, realsense://, ros2:// or "
            "sim://LIB)"
        )
        raise SourceError(msg)
    from parc.sources.video import is_video_file

    if is_video_file(path):  # recognised by content: GIF, WebM, … under any name (parc.sources.video)
        return _by_kind("video", base, text, opts)
    msg = (
        f"{text}: unrecognised input (suffix {suffix or 'none'!r}, and neither a known container's content nor "
        "anything OpenCV/FFmpeg decodes); expected .bag, .db3, .mcap, a video or a folder"
    )
    raise SourceError(msg)


def _folder(path: Path, base: str, text: str, opts: dict[str, Any]) -> Source:
    """A folder by its content: a ``parc sim`` recording, a ROS 2 bag, a TUM sequence or numbered pairs."""
    if (path / "sequences.jsonl").is_file():  # written by `parc sim`: every execution, with its true goal
        return _create("sim-recording", base, f"sim://{base}", opts)
    if (path / "metadata.yaml").is_file() or any(path.glob("*.mcap")) or any(path.glob("*.db3")):
        return _by_kind("bag", base, text, opts)
    from parc.sources.folder import is_pair_folder, is_tum_folder, open_folder

    if is_tum_folder(path):
        return _create("tum", path, text, opts)
    if is_pair_folder(path):
        return _create("folder", path, text, opts)
    return open_folder(path)  # neither: its error names both layouts


def open_source(uri: str | Path, **options: Any) -> Source:
    """The older name of :func:`create_source` (kept for existing code; new code calls ``create_source``)."""
    return create_source(uri, **options)
