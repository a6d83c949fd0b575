"""Labelled observation traces: what ``parc eval`` scores and ``parc library fit`` learns from.

A :class:`LabelledTrace` is a goal label and the sequence of observed symbols. Three file formats are
read (detected by suffix, then by content):

- **plain** (``.txt`` or anything else): one trace per line, ``goal : a1 a2 …``; symbols are separated
  by whitespace, except inside parentheses (``Pour(water, mug)`` is one symbol); blank lines and lines
  starting with ``#`` are skipped;
- **JSON lines** (``.jsonl``/``.json``, or a first line starting with ``{``): the scenario sampler's
  records (:func:`parc.synth.scenarios.scenario_to_dict`); the true actions behind the observations are
  kept (``actions``);
- **CSV** (``.csv``): rows ``sequence, goal, action`` (one observation per row, a header row with these
  names is optional); rows of one sequence need not be adjacent, the sequences keep the order of their
  first row, and a sequence's goal must not change.

Every format error is a :class:`~parc.errors.TraceError` naming ``file:line`` and what was expected; a file
that cannot be read, is not UTF-8 or is over the input limit gives a :class:`~parc.errors.SourceError`
(:func:`parc.safeyaml.read_text`).

>>> t = parse_plain_line("Tea : Hold(kettle) Pour(water, mug)", "x.txt:1")
>>> t.goal, t.observed
('Tea', ('Hold(kettle)', 'Pour(water, mug)'))
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from parc.errors import TraceError
from parc.plan.library import PlanLibrary
from parc.safeyaml import read_text

__all__ = [
    "LabelledTrace",
    "TraceFormat",
    "check_goals",
    "csv_rows",
    "detect_format",
    "load_traces",
    "parse_plain_line",
    "save_plain",
    "split_symbols",
]

TraceFormat = Literal["plain", "jsonl", "csv"]


@dataclass(frozen=True, slots=True)
class LabelledTrace:
    """One labelled trace: its true goal, observed symbols, and where it was read (``file:line``).

    ``actions`` holds the true actions when the file records them (the sampler's JSON lines), else None.
    """

    goal: str
    observed: tuple[str, ...]
    where: str = ""
    actions: tuple[str, ...] | None = None


def split_symbols(text: str) -> list[str]:
    """Split on whitespace outside parentheses: ``"a Pour(x, y) b"`` → ``['a', 'Pour(x, y)', 'b']``."""
    out: list[str] = []
    cur: list[str] = []
    depth = 0
    for ch in text:
        if ch == "(":
            depth += 1
        elif ch == ")":
            depth = max(0, depth - 1)
        if ch.isspace() and depth == 0:
            if cur:
                out.append("".join(cur))
                cur = []
            continue
        cur.append(ch)
    if cur:
        out.append("".join(cur))
    return out


def parse_plain_line(line: str, where: str) -> LabelledTrace:
    """One ``goal : a1 a2 …`` line (see the module docstring)."""
    goal, sep, rest = line.partition(":")
    if not sep:
        msg = f"{where}: expected 'goal : action action …', found no ':' in {line.strip()!r}"
        raise TraceError(msg)
    goal = goal.strip()
    if not goal:
        msg = f"{where}: expected a goal name before ':', found nothing"
        raise TraceError(msg)
    return LabelledTrace(goal, tuple(split_symbols(rest)), where)


def detect_format(path: Path, first_line: str) -> TraceFormat:
    """``csv`` / ``jsonl`` by suffix, else ``jsonl`` when the first non-blank line starts with ``{``, else plain."""
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in (".jsonl", ".json", ".ndjson"):
        return "jsonl"
    return "jsonl" if first_line.lstrip().startswith("{") else "plain"


def _read_plain(text: str, name: str) -> list[LabelledTrace]:
    out = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        out.append(parse_plain_line(line, f"{name}:{lineno}"))
    return out


def _read_jsonl(text: str, name: str) -> list[LabelledTrace]:
    from parc.synth.scenarios import loads_scenarios

    return [LabelledTrace(sc.goal, sc.observed, where, sc.actions) for where, sc in loads_scenarios(text, name)]


def _read_csv(text: str, name: str) -> list[LabelledTrace]:
    rows = csv.reader(io.StringIO(text, newline=""))
    order: list[str] = []
    goals: dict[str, tuple[str, str]] = {}
    symbols: dict[str, list[str]] = {}
    for lineno, row in csv_rows(rows, name):
        cells = [c.strip() for c in row]
        if not cells or all(not c for c in cells) or cells[0].startswith("#"):
            continue
        if lineno == 1 and [c.lower() for c in cells] == ["sequence", "goal", "action"]:
            continue
        where = f"{name}:{lineno}"
        if len(cells) != 3:
            msg = f"{where}: expected 3 columns 'sequence, goal, action', found {len(cells)}: {row!r}"
            raise TraceError(msg)
        seq, goal, action = cells
        if not seq or not goal or not action:
            empty = [n for n, c in zip(("sequence", "goal", "action"), cells, strict=True) if not c]
            msg = f"{where}: expected a non-empty {' and '.join(empty)} (columns sequence, goal, action)"
            raise TraceError(msg)
        if seq not in goals:
            order.append(seq)
            goals[seq] = (goal, where)
            symbols[seq] = []
        elif goals[seq][0] != goal:
            first, at = goals[seq]
            msg = f"{where}: sequence {seq!r} has goal {goal!r}, but {first!r} at {at} (expected one goal per sequence)"
            raise TraceError(msg)
        symbols[seq].append(action)
    return [LabelledTrace(goals[s][0], tuple(symbols[s]), goals[s][1]) for s in order]


def csv_rows(
    rows: Iterator[list[str]], name: str, *, expected: str = "'sequence, goal, action' rows"
) -> Iterator[tuple[int, list[str]]]:
    """``(line, row)``; a row the csv module refuses (a field over its size limit) is a :class:`TraceError`
    naming ``name:line`` and what was ``expected`` (shared by the trace and the video-label readers)."""
    lineno = 0
    while True:
        try:
            row = next(rows)
        except StopIteration:
            return
        except csv.Error as err:
            msg = f"{name}:{lineno + 1}: unreadable CSV row ({err}); expected {expected}"
            raise TraceError(msg) from None
        lineno += 1
        yield lineno, row


def load_traces(
    path: str | Path, *, fmt: TraceFormat | None = None, library: PlanLibrary | None = None
) -> list[LabelledTrace]:
    """Read a trace file in any of the three formats (``fmt`` forces one); with ``library``, every trace's
    goal must be one of its goals (:func:`check_goals`)."""
    traces = _read(path, fmt)
    if library is not None:
        check_goals(traces, library)
    return traces


def _read(path: str | Path, fmt: TraceFormat | None) -> list[LabelledTrace]:
    p = Path(path)
    text = read_text(p, error=TraceError, what="traces")  # size limit, strict UTF-8 with line and byte offset
    first = next((ln for ln in text.splitlines() if ln.strip()), "")
    kind = fmt or detect_format(p, first)
    name = str(p)
    if kind == "csv":
        return _read_csv(text, name)
    if kind == "jsonl":
        return _read_jsonl(text, name)
    return _read_plain(text, name)


def check_goals(traces: Sequence[LabelledTrace], library: PlanLibrary) -> None:
    """:class:`TraceError` naming ``file:line`` for the first trace whose goal the library does not have."""
    known = set(library.goals)
    for t in traces:
        if t.goal not in known:
            name = f" {library.name!r}" if library.name else ""
            msg = (
                f"{t.where}: goal {t.goal!r} is not a goal of the plan library{name} "
                f"(expected one of {', '.join(library.goals)})"
            )
            raise TraceError(msg)


def save_plain(path: str | Path, traces: Sequence[LabelledTrace]) -> Path:
    """Write traces in the plain format (one ``goal : a1 a2 …`` line each)."""
    from parc.errors import SinkError

    p = Path(path)
    try:
        p.write_text("".join(f"{t.goal} : {' '.join(t.observed)}\n" for t in traces), encoding="utf-8")
    except OSError as err:
        msg = f"{p}: cannot write traces ({err.strerror or err})"
        raise SinkError(msg) from err
    return p
