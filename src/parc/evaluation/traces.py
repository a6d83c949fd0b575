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
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import Literal

from parc.errors import ParcError, TraceError
from parc.plan.library import PlanLibrary
from parc.safeyaml import max_input_bytes, read_text

__all__ = [
    "LabelledTrace",
    "TraceFormat",
    "check_goals",
    "csv_rows",
    "detect_format",
    "iter_traces",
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


def _plain(lines: Iterable[tuple[int, str]], name: str) -> Iterator[LabelledTrace]:
    for lineno, raw in lines:
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        yield parse_plain_line(line, f"{name}:{lineno}")


def _jsonl(lines: Iterable[tuple[int, str]], name: str) -> Iterator[LabelledTrace]:
    from parc.jsonlines import loads_json
    from parc.synth.scenarios import scenario_from_dict

    for lineno, line in lines:
        if line.strip():
            where = f"{name}:{lineno}"
            sc = scenario_from_dict(
                loads_json(line, where, error=TraceError, expected="one scenario object per line"), where
            )
            yield LabelledTrace(sc.goal, sc.observed, where, sc.actions)


def _read_plain(text: str, name: str) -> list[LabelledTrace]:
    return list(_plain(enumerate(text.splitlines(), start=1), name))


def _read_jsonl(text: str, name: str) -> list[LabelledTrace]:
    return list(_jsonl(enumerate(text.splitlines(), start=1), name))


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


def check_goals(traces: Iterable[LabelledTrace], library: PlanLibrary) -> None:
    """:class:`TraceError` naming ``file:line`` for the first trace whose goal the library does not have."""
    for _ in _checked(traces, library):
        pass


def _checked(traces: Iterable[LabelledTrace], library: PlanLibrary) -> Iterator[LabelledTrace]:
    known = set(library.goals)
    for t in traces:
        if t.goal not in known:
            name = f" {library.name!r}" if library.name else ""
            msg = (
                f"{t.where}: goal {t.goal!r} is not a goal of the plan library{name} "
                f"(expected one of {', '.join(library.goals)})"
            )
            raise TraceError(msg)
        yield t


# -- streaming: the traces of a file one at a time, in memory that does not grow with the file ----------------
_BREAKS = tuple(bytes([c]) for c in b"\n\r\x0b\x0c\x1c\x1d\x1e")  # the one-byte line ends of str.splitlines
BLOCK = 1 << 20  # bytes read at a time


def text_lines(
    path: str | Path, *, error: type[ParcError] = TraceError, what: str = "traces", block: int | None = None
) -> Iterator[tuple[int, str]]:
    """``(line number, line)`` of a UTF-8 file read :data:`BLOCK` bytes at a time: the lines (and numbers) of
    ``read_text(path).splitlines()``, with its messages for a bad byte (``file:line: invalid UTF-8 at byte N``),
    but no limit on the file's size: only a *line* longer than the input limit is refused."""
    p = Path(path)
    limit = max_input_bytes()
    size = block or BLOCK
    try:
        fh = p.open("rb")
    except OSError as err:
        msg = f"{p}: cannot read {what} ({err.strerror or err})"
        raise error(msg) from err
    with fh:
        carry, offset, newlines, lineno, first = b"", 0, 0, 0, True
        while True:
            try:
                data = fh.read(size)
            except OSError as err:
                msg = f"{p}: cannot read {what} ({err.strerror or err})"
                raise error(msg) from err
            buf = carry + data
            if data:
                end = len(buf) - 1 if buf.endswith(b"\r") else len(buf)  # a CR may be the first half of CR LF
                cut = max(buf.rfind(b, 0, end) for b in _BREAKS)
                if cut < 0:
                    if len(buf) > limit:
                        msg = (
                            f"{p}:{lineno + 1}: a line larger than the input limit of {limit:,} bytes "
                            "(set PARC_MAX_INPUT_BYTES to read longer lines)"
                        )
                        raise error(msg)
                    carry = buf
                    continue
                part, carry = buf[: cut + 1], buf[cut + 1 :]
            else:
                part, carry = buf, b""
            try:
                text = part.decode("utf-8")
            except UnicodeDecodeError as err:
                line = newlines + part.count(b"\n", 0, err.start) + 1
                bad = part[err.start : min(err.end, err.start + 4)]
                msg = f"{p}:{line}: invalid UTF-8 at byte {offset + err.start} ({bad!r}: {err.reason}); expected UTF-8 text"
                raise error(msg) from None
            if first:
                text, first = text.removeprefix("\ufeff"), False
            for line_text in text.splitlines():
                lineno += 1
                yield lineno, line_text
            newlines += part.count(b"\n")
            offset += len(part)
            if not data:
                return


def iter_traces(
    path: str | Path, *, fmt: TraceFormat | None = None, library: PlanLibrary | None = None
) -> Iterator[LabelledTrace]:
    """The traces of :func:`load_traces`, one at a time (the same traces, checks and messages). Plain and JSON
    lines files are streamed (memory does not grow with the file, and its size is not limited, only a line's);
    a CSV file is read whole (the rows of one sequence need not be adjacent), under the input limit."""
    p = Path(path)
    kind = fmt or ("csv" if p.suffix.lower() == ".csv" else None)
    if kind == "csv":
        traces: Iterable[LabelledTrace] = _read(p, "csv")
    else:
        lines = text_lines(p)
        head = [(n, ln) for n, ln in _until_text(lines)]
        first = head[-1][1] if head else ""
        kind = kind or detect_format(p, first)
        both = chain(head, lines)
        traces = _jsonl(both, str(p)) if kind == "jsonl" else _plain(both, str(p))
    return _checked(traces, library) if library is not None else iter(traces)


def _until_text(lines: Iterator[tuple[int, str]]) -> Iterator[tuple[int, str]]:
    """The lines up to and including the first one that is not blank."""
    for n, ln in lines:
        yield n, ln
        if ln.strip():
            return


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
