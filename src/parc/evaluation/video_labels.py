"""Labelled videos: per video, when a hand held which object (and, optionally, the goal of the video).

What ``parc eval --videos LABELS`` scores (docs/evaluation.md, "Labelled videos"). Three spellings of one
content, chosen by suffix (``.csv``; ``.json``; ``.yaml``/``.yml``), else by the first character:

- **JSON / YAML, PARC's form**: ``{"library": LIB?, "videos": [{"video": PATH, "goal": GOAL?, "holds":
  [{"start_s": S, "end_s": E, "object": "cup"} | {"start_s": S, "end_s": E, "symbol": "Hold(cup)"}, …]}, …]}``;
  ``"videos"`` may also map each path to its entry (then ``"video"`` is left out), and the top level may be the
  list of entries itself;
- **JSON / YAML, the shared data's form** (``../shared/data/real-video/ground_truth.json``): the top level maps
  each video path to its entry directly; keys starting with ``_`` are comments;
- **CSV**: a header row naming the columns ``video, start_s, end_s, object`` (or ``symbol``; both may be given),
  optionally ``goal`` and ``note``; one hold a row; a row with ``start_s``, ``end_s`` and the object left empty
  declares a video without holds; a video's goal must not change between its rows.

An entry may also carry ``note``, ``kind``, ``hands`` and ``visible_not_held`` (kept, shown in the report).
Paths are relative to the label file's folder. Times are seconds from the first frame, ``0 <= start_s < end_s``.
Every problem is a :class:`~parc.errors.TraceError` naming ``file:line`` (JSON and YAML are read through
:func:`parc.yamllines.load_with_lines`, which knows the line of every field) and the field; a file that cannot be read gives a
:class:`~parc.errors.SourceError`.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> _ = (d / "l.csv").write_text("video,start_s,end_s,object\\nclip.mp4,0.5,2.0,cup\\nempty.mp4,,,\\n")
>>> labels = load_video_labels(d / "l.csv", check_files=False)
>>> [(v.name, [(h.start_s, h.end_s, h.label) for h in v.holds]) for v in labels.videos]
[('clip.mp4', [(0.5, 2.0, 'cup')]), ('empty.mp4', [])]
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from parc import safeyaml
from parc.errors import TraceError
from parc.evaluation.traces import csv_rows
from parc.jsonlines import loads_json
from parc.plan.library import PlanLibrary
from parc.yamllines import load_with_lines

__all__ = ["HoldLabel", "VideoLabel", "VideoLabelSet", "load_video_labels"]

_VIDEO_KEYS = ("video", "goal", "holds", "note", "kind", "hands", "visible_not_held")
_HOLD_KEYS = ("start_s", "end_s", "object", "symbol", "note")
_TOP_KEYS = ("library", "videos", "format", "note")
_CSV_COLUMNS = ("video", "start_s", "end_s", "object", "symbol", "goal", "note")


@dataclass(frozen=True)
class HoldLabel:
    """One true hold: ``[start_s, end_s]`` seconds from the first frame, the object (a detector class such as
    ``cup``) and/or the library symbol (``Hold(cup)``); ``where`` is ``file:line``."""

    start_s: float
    end_s: float
    object: str | None = None
    symbol: str | None = None
    where: str = ""

    @property
    def label(self) -> str:
        """What the report shows: the object as written, else the symbol."""
        return self.object if self.object is not None else (self.symbol or "")


@dataclass(frozen=True)
class VideoLabel:
    """One labelled video: its name as written, its resolved path, its holds (by start) and optional goal."""

    name: str
    path: Path
    holds: tuple[HoldLabel, ...] = ()
    goal: str | None = None
    note: str = ""
    kind: str = ""
    where: str = ""


@dataclass(frozen=True)
class VideoLabelSet:
    """The videos of one label file, in file order; ``library`` when the file names one."""

    path: Path
    videos: tuple[VideoLabel, ...]
    library: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


# -- locating JSON / YAML values ---------------------------------------------------------------------
Path_ = tuple[Any, ...]


class _Doc:
    """Errors at ``file:line: field``: the line of the nearest located value of the path."""

    def __init__(self, name: str, lines: dict[tuple[str, ...], int]) -> None:
        self.name = name
        self.lines = lines

    def where(self, at: Path_) -> str:
        p = tuple(str(x) for x in at)  # parc.yamllines names list items by their index as text
        while p and p not in self.lines:
            p = p[:-1]
        line = self.lines.get(p)
        return f"{self.name}:{line}" if line is not None else self.name

    def err(self, at: Path_, text: str) -> TraceError:
        return TraceError(f"{self.where(at)}: {_show(at)}: {text}" if at else f"{self.where(at)}: {text}")


def _show(at: Path_) -> str:
    out = ""
    for p in at:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def _parse_tree(text: str, name: str, suffix: str) -> tuple[Any, dict[tuple[str, ...], int]]:
    """The document's values and the line of every field (:func:`parc.yamllines.load_with_lines`). JSON that
    YAML cannot read (tab indentation) is read as JSON (:func:`parc.jsonlines.loads_json`): its errors then
    name the field without a line."""
    try:
        return load_with_lines(text, name, error=TraceError)
    except TraceError:
        if suffix != ".json":
            raise
        return loads_json(text, name, expected="a label file", document=True), {}


# -- fields ---------------------------------------------------------------------------------------
def _seconds(doc: _Doc, at: Path_, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
        raise doc.err(at, f"expected a finite number of seconds, found {v!r}")
    if v < 0:
        raise doc.err(at, f"expected seconds from the first frame (>= 0), found {v!r}")
    return float(v)


def _text(doc: _Doc, at: Path_, v: Any, what: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise doc.err(at, f"expected {what} (a non-empty string), found {v!r}")
    return v.strip()


def _unknown(doc: _Doc, at: Path_, d: Mapping[str, Any], known: Sequence[str]) -> None:
    for k in d:
        if not isinstance(k, str) or (k not in known and not k.startswith("_")):
            raise doc.err((*at, k), f"unknown field (expected one of {', '.join(known)})")


def _hold(doc: _Doc, at: Path_, h: Any) -> HoldLabel:
    if not isinstance(h, dict):
        raise doc.err(at, f"expected a hold {{start_s, end_s, object or symbol}}, found {type(h).__name__}")
    _unknown(doc, at, h, _HOLD_KEYS)
    for k in ("start_s", "end_s"):
        if k not in h:
            raise doc.err(at, f"missing {k!r} (expected start_s, end_s and object or symbol)")
    start = _seconds(doc, (*at, "start_s"), h["start_s"])
    end = _seconds(doc, (*at, "end_s"), h["end_s"])
    if end <= start:
        raise doc.err((*at, "end_s"), f"expected end_s > start_s, found {start:g} .. {end:g}")
    obj = _text(doc, (*at, "object"), h["object"], "an object class") if h.get("object") is not None else None
    sym = _text(doc, (*at, "symbol"), h["symbol"], "a library symbol") if h.get("symbol") is not None else None
    if obj is None and sym is None:
        raise doc.err(at, "expected an 'object' (e.g. cup) or a 'symbol' (e.g. Hold(cup)), found neither")
    return HoldLabel(start, end, obj, sym, doc.where(at))


def _video(doc: _Doc, at: Path_, name: str | None, e: Any, base: Path) -> VideoLabel:
    if not isinstance(e, dict):
        raise doc.err(at, f"expected a video entry {{video, holds, goal?}}, found {type(e).__name__}")
    _unknown(doc, at, e, _VIDEO_KEYS if name is None else tuple(k for k in _VIDEO_KEYS if k != "video"))
    if name is None:
        if "video" not in e:
            raise doc.err(at, "missing 'video' (the video file, relative to the label file)")
        name = _text(doc, (*at, "video"), e["video"], "a video path")
    holds_v = e.get("holds", [])
    if holds_v is None:
        holds_v = []
    if not isinstance(holds_v, list):
        raise doc.err((*at, "holds"), f"expected a list of holds ([] for none), found {type(holds_v).__name__}")
    holds = tuple(sorted((_hold(doc, (*at, "holds", i), h) for i, h in enumerate(holds_v)), key=_by_time))
    goal = _text(doc, (*at, "goal"), e["goal"], "a goal name") if e.get("goal") is not None else None
    note = e.get("note") if isinstance(e.get("note"), str) else ""
    kind = e.get("kind") if isinstance(e.get("kind"), str) else ""
    return VideoLabel(name, _resolve(base, name), holds, goal, note or "", kind or "", doc.where(at))


def _by_time(h: HoldLabel) -> tuple[float, float]:
    return (h.start_s, h.end_s)


def _resolve(base: Path, name: str) -> Path:
    p = Path(name).expanduser()
    return p if p.is_absolute() else base / p


def _read_tree(text: str, name: str, suffix: str, base: Path) -> VideoLabelSet:
    data, lines = _parse_tree(text, name, suffix)
    doc = _Doc(name, lines)
    if isinstance(data, list):  # a bare list of video entries
        videos = [_video(doc, (i,), None, e, base) for i, e in enumerate(data)]
        return VideoLabelSet(Path(name), tuple(videos))
    if not isinstance(data, dict):
        found = "nothing" if data is None else type(data).__name__
        raise doc.err((), f"expected a mapping with 'videos' (or video path → entry), found {found}")
    library: str | None = None
    entries: list[tuple[Path_, str | None, Any]] = []
    if "videos" in data:
        _unknown(doc, (), data, _TOP_KEYS)
        if data.get("library") is not None:
            library = _text(doc, ("library",), data["library"], "a plan library name or file")
        vids = data["videos"]
        if isinstance(vids, list):
            entries = [(("videos", i), None, e) for i, e in enumerate(vids)]
        elif isinstance(vids, dict):
            entries = [(("videos", k), str(k), e) for k, e in vids.items()]
        else:
            raise doc.err(("videos",), f"expected a list of video entries, found {type(vids).__name__}")
    else:  # the shared data's form: video path → entry
        entries = [((k,), str(k), e) for k, e in data.items() if not (isinstance(k, str) and k.startswith("_"))]
    videos = [_video(doc, at, nm, e, base) for at, nm, e in entries]
    extra = {k: v for k, v in data.items() if isinstance(k, str) and k.startswith("_")}
    return VideoLabelSet(Path(name), tuple(videos), library, extra)


# -- CSV ------------------------------------------------------------------------------------------
def _read_csv(text: str, name: str, base: Path) -> VideoLabelSet:
    header: list[str] | None = None
    order: list[str] = []
    holds: dict[str, list[HoldLabel]] = {}
    goals: dict[str, tuple[str, str]] = {}
    first: dict[str, str] = {}
    rows = csv.reader(io.StringIO(text, newline=""))
    for lineno, raw in csv_rows(rows, name, expected="label rows (video, start_s, end_s, object or symbol, goal)"):
        cells = [c.strip() for c in raw]
        where = f"{name}:{lineno}"
        if not cells or all(not c for c in cells) or cells[0].startswith("#"):
            continue
        if header is None:
            header = [c.lower() for c in cells]
            bad = [c for c in header if c not in _CSV_COLUMNS]
            if bad or "video" not in header or not {"start_s", "end_s"} <= set(header):
                msg = (
                    f"{where}: expected a header row naming the columns video, start_s, end_s, object (or symbol), "
                    f"optionally goal and note; found {','.join(cells)}"
                )
                raise TraceError(msg)
            if "object" not in header and "symbol" not in header:
                msg = f"{where}: expected a column 'object' or 'symbol' in the header, found {','.join(cells)}"
                raise TraceError(msg)
            continue
        if len(cells) > len(header):
            msg = f"{where}: expected {len(header)} columns ({', '.join(header)}), found {len(cells)}"
            raise TraceError(msg)
        row = dict(zip(header, cells + [""] * (len(header) - len(cells)), strict=True))
        video = row["video"]
        if not video:
            msg = f"{where}: expected a video path in the column 'video', found nothing"
            raise TraceError(msg)
        if video not in holds:
            order.append(video)
            holds[video] = []
            first[video] = where
        goal = row.get("goal", "")
        if goal:
            if video in goals and goals[video][0] != goal:
                msg = f"{where}: video {video!r} has goal {goal!r}, but {goals[video][0]!r} at {goals[video][1]} (expected one goal per video)"
                raise TraceError(msg)
            goals.setdefault(video, (goal, where))
        obj, sym = row.get("object", "") or None, row.get("symbol", "") or None
        s, e = row["start_s"], row["end_s"]
        if not s and not e and obj is None and sym is None:
            continue  # a video without holds
        hold = {"start_s": _csv_number(where, "start_s", s), "end_s": _csv_number(where, "end_s", e)}
        if obj is not None:
            hold["object"] = obj
        if sym is not None:
            hold["symbol"] = sym
        holds[video].append(_hold(_Doc(where, {}), (), hold))
    if header is None:
        msg = f"{name}:1: expected a header row 'video,start_s,end_s,object' and one hold a row, found no rows"
        raise TraceError(msg)
    videos = tuple(
        VideoLabel(
            v, _resolve(base, v), tuple(sorted(holds[v], key=_by_time)), goals.get(v, (None, ""))[0], where=first[v]
        )
        for v in order
    )
    return VideoLabelSet(Path(name), videos)


def _csv_number(where: str, col: str, text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        msg = f"{where}: {col}: expected a number of seconds, found {text!r}"
        raise TraceError(msg) from None


# -- the reader -----------------------------------------------------------------------------------
def load_video_labels(
    path: str | Path, *, library: PlanLibrary | None = None, check_files: bool = True
) -> VideoLabelSet:
    """Read a label file (the module docstring gives the formats).

    ``check_files``: every video must exist (relative paths from the label file's folder). With ``library``,
    every goal must be a goal of it and every ``symbol`` a terminal of it.
    """
    p = Path(path)
    text = safeyaml.read_text(p, error=TraceError, what="video labels")
    name, base, suffix = str(p), p.parent, p.suffix.lower()
    head = text.lstrip().split("\n", 1)[0].lower()
    is_csv = suffix == ".csv" or (suffix not in (".json", ".yaml", ".yml") and head.startswith("video,"))
    labels = _read_csv(text, name, base) if is_csv else _read_tree(text, name, suffix, base)
    if not labels.videos:
        msg = f"{name}: no video is labelled (expected at least one video entry)"
        raise TraceError(msg)
    seen: dict[str, str] = {}
    for v in labels.videos:
        if v.name in seen:
            msg = f"{v.where}: video {v.name!r} is labelled twice (first at {seen[v.name]})"
            raise TraceError(msg)
        seen[v.name] = v.where
        if check_files and not v.path.is_file():
            msg = f"{v.where}: video {v.name!r} not found (looked for {v.path}; paths are relative to the label file)"
            raise TraceError(msg)
    if library is not None:
        _check_library(labels, library)
    return labels


def _check_library(labels: VideoLabelSet, library: PlanLibrary) -> None:
    lib = f" {library.name!r}" if library.name else ""
    for v in labels.videos:
        if v.goal is not None and v.goal not in library.goals:
            msg = f"{v.where}: goal {v.goal!r} is not a goal of the plan library{lib} (expected one of {', '.join(library.goals)})"
            raise TraceError(msg)
        for h in v.holds:
            if h.symbol is not None and h.symbol not in library.terminals:
                shown = ", ".join(library.terminals[:12]) + (" …" if len(library.terminals) > 12 else "")
                msg = f"{h.where}: symbol {h.symbol!r} is not a terminal of the plan library{lib} (expected one of {shown})"
                raise TraceError(msg)
