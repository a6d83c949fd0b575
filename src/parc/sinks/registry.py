"""``create_sink(spec, **options)``: a :class:`~parc.sinks.base.Sink` from a short spec (``--sink`` on the CLI).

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
``ros2:7?namespace=/robot/parc&loopback=1``); ``create_sink(KIND, PATH, **settings)`` is the configuration-file
form (``kind``, ``path``, settings). Every kind is a :class:`~parc.registry.Registry` entry of :data:`SINKS`, its
options checked once against its signature. Other packages add kinds with :func:`register_sink`
(docs/plugins.md). ``open_sink`` is the older name of :func:`create_sink`.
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


def register_sink(kind: str, factory: SinkFactory | str) -> None:
    """Make ``create_sink("KIND:…")`` / ``create_sink("KIND", PATH)`` call ``factory(path_or_None, **options)``;
    ``factory`` may be a ``"package.module:attribute"`` path, imported on first use."""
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


def _create(kind: str, path: str | None, options: dict[str, Any]) -> Sink:
    kind = kind.lower()
    if kind not in SINKS:
        raise SINKS.unknown(kind)
    shown = (path or "") if kind == "ros2" else path
    where = f"sink {kind}:{shown}"
    return SINKS.create(kind, _target(kind, path), what=where, **options)


def create_sink(spec: str, path: str | None = None, **options: Any) -> Sink:
    """A sink from ``KIND:TARGET[?options]``, a bare path whose suffix names the kind, or a kind (``jsonl``,
    ``rerun``, ``ros2``, ``video`` or a registered one) and its ``path`` (the configuration-file form: ``kind``,
    ``path``, settings). Options are checked once against the kind's signature.

    >>> create_sink("nonsense:x")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    parc.errors.ConfigError: sink 'nonsense': unknown kind; expected one of ...jsonl, rerun, ros2, video
    >>> create_sink("jsonl")
    Traceback (most recent call last):
    ...
    parc.errors.ConfigError: sink jsonl: needs a path (jsonl:PATH)
    """
    if path is not None:
        return _create(spec, path, options)
    base, _, query = spec.partition("?")
    opts = parse_options(query) if query else {}
    opts.update(options)
    kind, sep, target = base.partition(":")
    low = base.lower()
    if not sep or (len(kind) == 1 and kind.isalpha()):  # bare path (or a Windows drive letter)
        if low.endswith(".jsonl"):
            return _create("jsonl", base, opts)
        if low.endswith(".rrd"):
            return _create("rerun", base, opts)
        if low.endswith(VIDEO_WRITE_SUFFIXES):
            return _create("video", base, opts)
        if low in SINKS:
            return _create(low, None, opts)
        msg = (
            f"sink {spec!r}: expected KIND:TARGET (jsonl:PATH, rerun:PATH.rrd, rerun:live, ros2[:DOMAIN], "
            "video:PATH) or a path ending in .jsonl, .rrd or .mp4"
        )
        raise ConfigError(msg)
    return _create(kind, target or None, opts)


def open_sink(spec: str, **options: Any) -> Sink:
    """The older name of :func:`create_sink` (kept for existing code; new code calls ``create_sink``)."""
    return create_sink(spec, **options)
