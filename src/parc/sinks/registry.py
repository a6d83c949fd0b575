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
from parc.media import VIDEO_WRITE_SUFFIXES
from parc.registry import Registry
from parc.sinks.base import Sink
from parc.uri import parse_options

__all__ = ["SINKS", "SINK_KINDS", "create_sink", "open_sink", "register_sink"]

SinkFactory = Callable[..., Sink]
#: the sink kinds, each a class (or factory) called as ``factory(target, **options)``
SINKS: Registry[Sink] = Registry("sink")
SINKS.register("jsonl", "parc.sinks.jsonl:JsonlSink")
SINKS.register("rerun", "parc.sinks.rerun:RerunSink")
SINKS.register("ros2", "parc.sinks.ros2:Ros2Sink")
SINKS.register("video", "parc.sinks.video:VideoSink")
SINK_KINDS = SINKS.kinds()


def register_sink(kind: str, factory: SinkFactory) -> None:
    """Make ``open_sink("KIND:…")`` / ``create_sink("KIND", …)`` call ``factory(path_or_None, **options)``."""
    SINKS.register(kind, factory)


def _target(kind: str, path: str | None) -> Any:
    """The first argument of the built-in kinds' factories, from the spec's target."""
    if kind in ("jsonl", "video") and not path:
        example = "jsonl:PATH" if kind == "jsonl" else "video:PATH.mp4"
        msg = f"sink {kind}: needs a path ({example})"
        raise ConfigError(msg)
    if kind == "rerun":
        return path or "live"
    if kind == "ros2":
        if path in (None, ""):
            return None
        try:
            return int(str(path))
        except ValueError as err:
            msg = f"sink ros2:{path}: expected a ROS domain id (0..232) after 'ros2:'"
            raise ConfigError(msg) from err
    return path


def create_sink(kind: str, path: str | None = None, **settings: Any) -> Sink:
    """A sink by kind (``jsonl``, ``rerun``, ``ros2``, ``video`` or a registered one) and target."""
    kind = kind.lower()
    if kind not in SINKS:
        raise SINKS.unknown(kind)
    shown = (path or "") if kind == "ros2" else path
    where = f"sink {kind}:{shown}"
    return SINKS.create(kind, _target(kind, path), what=where, **settings)


def open_sink(spec: str, **options: Any) -> Sink:
    """A sink from ``KIND:TARGET[?options]`` or a bare path whose suffix names the kind.

    >>> open_sink("nonsense:x")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    parc.errors.ConfigError: sink 'nonsense': unknown kind; expected one of ...jsonl, rerun, ros2, video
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
        if low.endswith(VIDEO_WRITE_SUFFIXES):
            return create_sink("video", base, **opts)
        if low in ("ros2", "rerun"):
            return create_sink(low, None, **opts)
        msg = (
            f"sink {spec!r}: expected KIND:TARGET (jsonl:PATH, rerun:PATH.rrd, rerun:live, ros2[:DOMAIN], "
            "video:PATH) or a path ending in .jsonl, .rrd or .mp4"
        )
        raise ConfigError(msg)
    return create_sink(kind, target or None, **opts)
