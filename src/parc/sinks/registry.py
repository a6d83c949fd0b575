"""``open_sink(spec, **options)``: a :class:`~parc.sinks.base.Sink` from a short spec (``--sink`` on the CLI).

================================  ===========================================================
spec                              sink
================================  ===========================================================
``jsonl:PATH`` / ``PATH.jsonl``   JSON-lines event log (:mod:`parc.sinks.jsonl`)
``rerun:PATH.rrd`` / ``PATH.rrd``  Rerun recording file (:mod:`parc.sinks.rerun`)
``rerun:live[@HOST:PORT]``        stream to a running Rerun viewer (default 127.0.0.1:9876)
``rerun:spawn``                   start a Rerun viewer (bound to 127.0.0.1) and stream to it
``ros2`` / ``ros2:DOMAIN``        publish to ROS 2 over DDS (:mod:`parc.sinks.ros2`)
``video:PATH`` / ``PATH.mp4``     annotated video (:mod:`parc.sinks.video`)
================================  ===========================================================

Options: keyword arguments, or a query string (``jsonl:run.jsonl?frames=true``,
``ros2:7?namespace=/robot/parc&loopback=1``). :func:`create_sink` is the configuration-file form
(``type``, ``path``, settings). Other packages add kinds with :func:`register_sink`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from parc.errors import ConfigError
from parc.sinks.base import Sink
from parc.uri import call_with_options, parse_options

__all__ = ["SINK_KINDS", "create_sink", "open_sink", "register_sink"]

SinkFactory = Callable[..., Sink]
_EXTRA: dict[str, SinkFactory] = {}
SINK_KINDS = ("jsonl", "rerun", "ros2", "video")
_VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".webm")


def register_sink(kind: str, factory: SinkFactory) -> None:
    """Make ``open_sink("KIND:…")`` / ``create_sink("KIND", …)`` call ``factory(path_or_None, **options)``."""
    _EXTRA[kind.lower()] = factory


def _build(factory: Callable[..., Sink], what: str, *args: Any, **kw: Any) -> Sink:
    return call_with_options(factory, f"sink {what}", *args, **kw)


def create_sink(kind: str, path: str | None = None, **settings: Any) -> Sink:
    """A sink by kind (``jsonl``, ``rerun``, ``ros2``, ``video`` or a registered one) and target."""
    kind = kind.lower()
    if kind == "jsonl":
        from parc.sinks.jsonl import JsonlSink

        if not path:
            msg = "sink jsonl: needs a path (jsonl:PATH)"
            raise ConfigError(msg)
        return _build(JsonlSink, f"jsonl:{path}", path, **settings)
    if kind == "rerun":
        from parc.sinks.rerun import RerunSink

        return _build(RerunSink, f"rerun:{path}", path or "live", **settings)
    if kind == "ros2":
        from parc.sinks.ros2 import Ros2Sink

        domain: int | None = None
        if path not in (None, ""):
            try:
                domain = int(str(path))
            except ValueError as err:
                msg = f"sink ros2:{path}: expected a ROS domain id (0..232) after 'ros2:'"
                raise ConfigError(msg) from err
        return _build(Ros2Sink, f"ros2:{path or ''}", domain, **settings)
    if kind == "video":
        from parc.sinks.video import VideoSink

        if not path:
            msg = "sink video: needs a path (video:PATH.mp4)"
            raise ConfigError(msg)
        return _build(VideoSink, f"video:{path}", path, **settings)
    if kind in _EXTRA:
        return _build(_EXTRA[kind], f"{kind}:{path}", path, **settings)
    msg = f"sink {kind!r}: unknown kind; expected one of {', '.join((*SINK_KINDS, *_EXTRA))}"
    raise ConfigError(msg)


def open_sink(spec: str, **options: Any) -> Sink:
    """A sink from ``KIND:TARGET[?options]`` or a bare path whose suffix names the kind.

    >>> open_sink("nonsense:x")
    Traceback (most recent call last):
    ...
    parc.errors.ConfigError: sink 'nonsense': unknown kind; expected one of jsonl, rerun, ros2, video
    """
    base, _, query = spec.partition("?")
    opts = parse_options(query) if query else {}
    opts.update(options)
    kind, sep, target = base.partition(":")
    low = base.lower()
    if not sep or (len(kind) == 1 and kind.isalpha()):  # bare path (or a Windows drive letter)
        if low.endswith(".jsonl"):
            return create_sink("jsonl", base, **opts)
        if low.endswith(".rrd"):
            return create_sink("rerun", base, **opts)
        if low.endswith(_VIDEO_SUFFIXES):
            return create_sink("video", base, **opts)
        if low in ("ros2", "rerun"):
            return create_sink(low, None, **opts)
        msg = (
            f"sink {spec!r}: expected KIND:TARGET (jsonl:PATH, rerun:PATH.rrd, rerun:live, ros2[:DOMAIN], "
            "video:PATH) or a path ending in .jsonl, .rrd or .mp4"
        )
        raise ConfigError(msg)
    return create_sink(kind, target or None, **opts)
