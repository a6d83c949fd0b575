"""JSON-lines event log: every observation and belief, append-only, one flushed line per event.

Each line is one JSON object with a ``"type"``; the records are those of :mod:`parc.events` (the same on
``parc run --json`` and ``parc recognize --json``), described by ``docs/schema/events.schema.json``
(schema version :data:`SCHEMA_VERSION`):

``header``       first line of each run: ``schema`` (2), ``parc`` version, ``started_ns`` (wall clock), ``source``;
                 from ``parc run`` also ``library`` (``name``, ``sha256`` of its canonical YAML), ``detector``,
                 ``mapping``, ``recognizer``, ``config`` (the full resolved configuration) and ``choice`` (why)
``observation``  an activity sent to goal recognition: ``frame``, ``t_ns``, ``symbol``, ``confidence``,
                 ``t_start_ns``, ``t_end_ns``, ``frame_start``, ``frame_end``
``belief``       a new goal belief: ``frame``, ``t_ns`` and :meth:`GoalBelief.to_dict` (``goals``, ``top_goal``,
                 ``next_actions``, ``next_symbols``, ``n_observations``, ``flags``, ``explanations``, ``info``)
``frame``        optional per-frame summary (``frames=True``): ``frame``, ``t_ns``, ``detections`` (class,
                 confidence, box, depth), ``affordances``, ``timings_ms``, ``ground_truth``
``end``          written by :meth:`JsonlSink.close`: ``frames``, ``observations``, ``beliefs``; ``stopped_by``
                 (``SIGINT``, ``SIGTERM``, ``SIGHUP``) when a stop signal ended the run

Every event is written with a single ``write`` call and flushed at once (``fsync=True`` also forces it to
disk), so killing the process loses at most the line being written; :func:`read_events` reads such a log,
drops a final partial line and says so. Non-finite floats become ``null``. ``parc run`` never appends to an
existing log (it is refused without ``--overwrite``, which replaces it); a log that several runs of the API
appended to holds several headers, and :func:`read_observations` / :func:`read_beliefs` read the last run
unless told which (``run=``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import stat
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from parc.errors import SinkError, TraceError, TruncatedLogWarning
from parc.events import SCHEMA_VERSION, FrameResult, belief_record, header_record, observation_record
from parc.perception.types import Observation
from parc.recognition.belief import GoalBelief

__all__ = [
    "SCHEMA_VERSION",
    "EventLog",
    "JsonlSink",
    "TruncatedLogWarning",
    "read_beliefs",
    "read_event_log",
    "read_events",
    "read_observations",
]



def _clean(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if x is None or isinstance(x, bool | int | str):
        return x
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple | set | frozenset):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, np.generic):
        return _clean(x.item())
    if hasattr(x, "to_dict"):
        return _clean(x.to_dict())
    if hasattr(x, "__dataclass_fields__"):
        import dataclasses

        return _clean(dataclasses.asdict(x))
    return str(x)


def observation_event(obs: Observation, *, frame: int, t_ns: int) -> dict[str, Any]:
    return observation_record(obs.symbol, frame=frame, t_ns=t_ns, obs=obs)


def belief_event(belief: GoalBelief, *, frame: int, t_ns: int) -> dict[str, Any]:
    return belief_record(belief, frame=frame, t_ns=t_ns)


def frame_event(result: FrameResult) -> dict[str, Any]:
    det = result.detections
    names = det.names
    depth = det.depth.tolist() if det.depth is not None else [None] * len(det)
    return {
        "type": "frame",
        "frame": result.frame.index,
        "t_ns": result.frame.timestamp_ns,
        "detections": [
            {"class": names[i], "confidence": float(det.confidence[i]), "xyxy": det.xyxy[i].tolist(), "depth": depth[i]}
            for i in range(len(det))
        ],
        "affordances": [
            {"hand": a.hand, "object": a.obj, "probability": a.probability, "action": a.action}
            for a in result.affordances
        ],
        "activity": result.activity.symbol if result.activity is not None else None,
        "top_goal": result.belief.top_goal if result.belief is not None else None,
        "timings_ms": dict(result.timings_ms),
        "ground_truth": result.ground_truth,
    }


class JsonlSink:
    """Append events to a JSON-lines file (see the module docstring); ``truncate=True`` replaces it instead.
    ``run``: what the header records of the run besides the version (``source``, ``library``, ``config``, …).

    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "log.jsonl"
    >>> sink = JsonlSink(p)
    >>> sink.log({"type": "note", "text": "hello"})
    >>> sink.close()
    >>> [e["type"] for e in read_events(p)]
    ['header', 'note', 'end']
    """

    def __init__(
        self,
        path: str | Path | None = None,
        *,
        stream: TextIO | None = None,
        frames: bool = False,
        fsync: bool = False,
        source: str | None = None,
        truncate: bool = False,
        run: Mapping[str, Any] | None = None,
    ) -> None:
        if (path is None) == (stream is None):
            msg = "JsonlSink: expected a path or a stream (one of them)"
            raise SinkError(msg)
        self.path = Path(path) if path is not None else Path(getattr(stream, "name", "<stream>"))
        self._own = stream is None  # a stream given (stdout) is flushed, never closed
        self.frames = frames
        self.fsync = fsync
        self._counts = {"frames": 0, "observations": 0, "beliefs": 0}
        self._last_belief: GoalBelief | None = None
        self._last_key: tuple[Any, ...] | None = None
        if stream is None:
            from parc.runtime import resolved_output

            resolved_output(self.path)  # a dangling symbolic link is refused (it would write into another folder)
        fh: TextIO | None = None
        try:
            if stream is not None:
                fh = stream
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                # opened without truncating, locked, then truncated: another process's log (a hard link, another
                # path to the same file) is refused before anything of it is lost
                fh = self.path.open("a", encoding="utf-8", newline="\n")
                _lock_open_file(fh, self.path)
                if truncate and stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # /dev/full, a FIFO: nothing to cut
                    fh.truncate(0)
        except OSError as err:
            if fh is not None and stream is None:
                fh.close()
            msg = f"{self.path}: cannot open the event log for writing: {err}"
            raise SinkError(msg) from err
        self._fh: TextIO | None = fh
        if run is not None and source is None:
            source = run.get("source")
        try:
            self.log(header_record(source=source, **{k: v for k, v in (run or {}).items() if k != "source"}))
        except SinkError:
            self._abandon()
            raise

    def log(self, event: dict[str, Any]) -> None:
        """Append one event (a JSON-ready dict with a ``type``) and flush it."""
        if self._fh is None:
            msg = f"{self.path}: the event log is closed"
            raise SinkError(msg)
        line = json.dumps(_clean(event), separators=(",", ":"), ensure_ascii=False, allow_nan=False) + "\n"
        try:
            self._fh.write(line)
            self._fh.flush()
            if self.fsync:
                os.fsync(self._fh.fileno())
        except OSError as err:
            msg = f"{self.path}: cannot write to the event log: {err}"
            raise SinkError(msg) from err

    def write(self, result: FrameResult) -> None:
        frame, t = result.frame.index, result.frame.timestamp_ns
        self._counts["frames"] += 1
        if result.activity is not None:
            self.log(observation_event(result.activity, frame=frame, t_ns=t))
            self._counts["observations"] += 1
        b = result.belief
        if b is not None and b is not self._last_belief:
            key = (b.n_observations, b.probabilities, b.next_actions, b.flags)
            if result.activity is not None or key != self._last_key:
                self.log(belief_event(b, frame=frame, t_ns=t))
                self._counts["beliefs"] += 1
            self._last_belief, self._last_key = b, key
        if self.frames:
            self.log(frame_event(result))

    def close(self) -> None:
        if self._fh is None:
            return
        from parc.runtime import stop_reason

        reason = stop_reason()
        try:
            self.log({"type": "end", **self._counts, **({"stopped_by": reason} if reason else {})})
        finally:
            fh, self._fh = self._fh, None
            try:
                if self._own:
                    fh.close()
            except OSError as err:
                self._fh = fh
                self._abandon()
                msg = f"{self.path}: cannot write to the event log: {err}"
                raise SinkError(msg) from err

    def _abandon(self) -> None:
        """Close the file after a write error, dropping what could not be written."""
        fh, self._fh = self._fh, None
        if fh is not None and self._own:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                fh.buffer.raw.close()  # type: ignore[attr-defined]
            with contextlib.suppress(OSError, ValueError):
                fh.close()

    def __enter__(self) -> JsonlSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class EventLog:
    """What :func:`read_event_log` found: the events, and whether the last line was cut off."""

    path: Path
    events: list[dict[str, Any]] = field(default_factory=list)
    truncated: bool = False
    partial_line: str | None = None

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.events)

    def __len__(self) -> int:
        return len(self.events)

    def of_type(self, kind: str, *, run: int | None = None) -> list[dict[str, Any]]:
        """The events of one type; ``run``: only those of that run (0-based, -1 the last)."""
        events = self.events if run is None else self.runs()[run]
        return [e for e in events if e.get("type") == kind]

    def runs(self) -> list[list[dict[str, Any]]]:
        """The events split into runs, each starting at a ``header`` (events before any header: a run of their own)."""
        out: list[list[dict[str, Any]]] = []
        for e in self.events:
            if e.get("type") == "header" or not out:
                out.append([])
            out[-1].append(e)
        return out or [[]]


def read_event_log(path: str | Path) -> EventLog:
    """Read a JSON-lines event log; a final partial line is dropped and flagged (no warning)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        msg = f"{path}: cannot read the event log: {err}"
        raise TraceError(msg) from err
    log = EventLog(path)
    lines = data.split(b"\n")
    last = lines.pop()  # after the final newline: b"" for a complete log
    for n, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        try:
            ev = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            msg = f"{path}:{n}: expected a JSON object per line, found {raw[:60]!r} ({err})"
            raise TraceError(msg) from err
        if not isinstance(ev, dict):
            msg = f"{path}:{n}: expected a JSON object, found {type(ev).__name__}"
            raise TraceError(msg)
        log.events.append(ev)
    if last.strip():
        try:
            ev = json.loads(last)
            if isinstance(ev, dict):
                log.events.append(ev)  # complete object, only its newline is missing
            else:
                raise ValueError
        except (ValueError, UnicodeDecodeError):
            log.truncated = True
            log.partial_line = last.decode("utf-8", "replace")
    return log


def read_events(path: str | Path) -> list[dict[str, Any]]:
    """The events of a log; warns :class:`TruncatedLogWarning` when a final partial line was dropped."""
    log = read_event_log(path)
    if log.truncated:
        n = len(log.partial_line or "")
        warnings.warn(
            f"{log.path}: the last line is incomplete ({n} characters; the writer was interrupted) and was dropped",
            TruncatedLogWarning,
            stacklevel=2,
        )
    return log.events


def _int(v: Any, default: int) -> int:
    return default if v is None else int(v)


def read_observations(path: str | Path, *, run: int = -1) -> list[Observation]:
    """The observations of one run of a log (the last by default; ``run=0`` the first), as
    :class:`Observation` values (for replaying goal recognition). Null span fields (records of ``parc
    recognize``) become 0 / -1, a null confidence 1."""
    return [
        Observation(
            e["symbol"],
            _int(e.get("t_start_ns"), 0),
            _int(e.get("t_end_ns"), 0),
            1.0 if e.get("confidence") is None else float(e["confidence"]),
            _int(e.get("frame_start"), -1),
            _int(e.get("frame_end"), -1),
        )
        for e in read_event_log(path).of_type("observation", run=run)
    ]


def read_beliefs(path: str | Path, *, run: int = -1) -> list[GoalBelief]:
    """The beliefs of one run of a log (the last by default), as :class:`GoalBelief` values."""
    return [GoalBelief.from_dict(e) for e in read_event_log(path).of_type("belief", run=run)]


def _lock_open_file(fh: TextIO, path: Path) -> None:
    """An exclusive ``flock`` on the log's own inode (released when it is closed); held elsewhere: SinkError."""
    import stat

    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return
    if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
        return  # /dev/full, a pipe: nothing to share
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        msg = (
            f"{path}: another process is writing this event log (the same file, perhaps through a link); "
            "choose another output"
        )
        raise SinkError(msg) from None
