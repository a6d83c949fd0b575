"""Reading observation traces: the observed symbols a recognizer is fed, from a plain or JSON lines stream.

- plain text: one observed symbol per line (blank lines and lines starting with ``#`` are skipped);
- JSON lines (the first non-blank line starts with ``{``): scenario records as written by
  :func:`parc.synth.scenarios.save_scenarios`; each record's ``observed`` list is one trace, with its
  true ``goal``.

Inputs are untrusted (a pipe from another program, a file someone sent), so reading follows the rules of
:mod:`parc.safeyaml`: a file is at most :func:`~parc.safeyaml.max_input_bytes` bytes (``PARC_MAX_INPUT_BYTES``),
a line of a stream (standard input, a pipe, which may run for hours) at most as long; text is decoded
strictly (UTF-8 unless ``encoding`` says otherwise) and a bad byte is reported with its line and byte offset
(``<stdin>:3: invalid utf-8 at byte 41 …``); a JSON line that is nested too deeply, holds an integer of more
than 4,300 digits or a lone surrogate, and a plain symbol longer than :data:`MAX_SYMBOL_CHARS`, are
:class:`~parc.errors.TraceError` naming ``where:line``.

>>> import io
>>> list(read_observations(io.StringIO("# a trace\\nHold(mug)\\n\\nHold(kettle)\\n"), "<text>"))
[(None, None, 'Hold(mug)'), (None, None, 'Hold(kettle)')]
>>> list(read_observations(io.BytesIO(b"Hold(mug)\\n\\xff\\n"), "<stdin>"))
Traceback (most recent call last):
...
parc.errors.TraceError: <stdin>:2: invalid utf-8 at byte 10 (b'\\xff': invalid start byte); expected utf-8 text (--encoding names another)
"""

from __future__ import annotations

import codecs
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from parc.errors import SourceError, TraceError
from parc.jsonlines import loads_json
from parc.safeyaml import has_surrogates, max_input_bytes
from parc.synth.scenarios import scenario_from_dict

__all__ = ["MAX_SYMBOL_CHARS", "loads_json_line", "open_observations", "read_lines", "read_observations"]

#: Longest observed symbol accepted on a plain line (``Hold(mug)`` is 9; a longer line is not a symbol).
MAX_SYMBOL_CHARS = 4096


def _ascii_compatible(encoding: str) -> bool:
    """True when newlines and ASCII are single bytes in ``encoding`` (lines can then be split as bytes)."""
    try:
        return "a\n#{".encode(encoding) == b"a\n#{"
    except (LookupError, UnicodeError):
        return False


def _decode(data: bytes, *, encoding: str, where: str, lineno: int, offset: int) -> str:
    try:
        return data.decode(encoding)
    except (UnicodeError, LookupError, ValueError, TypeError) as err:  # codecs such as punycode raise others
        if not isinstance(err, UnicodeDecodeError):
            reason = " ".join(str(err).split())
            msg = f"{where}:{lineno}: cannot decode the text as {encoding} ({reason}); expected {encoding} text (--encoding names another)"
            raise TraceError(msg) from None
        line = lineno + data.count(b"\n", 0, err.start)
        bad = data[err.start : min(err.end, err.start + 4)]
        msg = (
            f"{where}:{line}: invalid {encoding} at byte {offset + err.start} ({bad!r}: {err.reason}); "
            f"expected {encoding} text (--encoding names another)"
        )
        raise TraceError(msg) from None


def read_lines(
    stream: IO[bytes] | IO[str], where: str, *, encoding: str = "utf-8", total_limit: bool = False
) -> Iterator[tuple[int, str]]:
    """``(line number, text)`` of each line of ``stream``, decoded strictly, as the lines arrive.

    A binary stream is decoded here (bad bytes reported with their offset); a text stream is trusted to
    decode itself (its decoding errors are still reported with the line). Each line is at most
    :func:`~parc.safeyaml.max_input_bytes` bytes; with ``total_limit`` (a regular file) the whole input too.
    """
    lineno = 0
    for _, text in _raw_lines(stream, where, encoding=encoding, total_limit=total_limit):
        # a line end is LF, CR LF or a lone CR (old Mac files, some serial loggers): each CR ends a line too
        if "\r" in text:
            for part in text.replace("\r\n", "\n").replace("\r", "\n").splitlines(keepends=True):
                lineno += 1
                yield lineno, part
            continue
        lineno += 1
        yield lineno, text


def _raw_lines(
    stream: IO[bytes] | IO[str], where: str, *, encoding: str, total_limit: bool
) -> Iterator[tuple[int, str]]:
    codec = codecs.lookup(encoding).name
    limit = max_input_bytes()
    if isinstance(stream.read(0), str):
        yield from _text_lines(stream, where, codec)  # type: ignore[arg-type]
        return
    raw: IO[bytes] = stream  # type: ignore[assignment]
    if not _ascii_compatible(codec):  # UTF-16/32: decoded as a whole (a file: bounded by the limit)
        data = raw.read(limit + 1)
        if len(data) > limit:
            msg = f"{where}: the observations are larger than the input limit of {limit:,} bytes (set PARC_MAX_INPUT_BYTES)"
            raise TraceError(msg)
        text = _decode(data, encoding=codec, where=where, lineno=1, offset=0)
        yield from enumerate(text.removeprefix("\ufeff").splitlines(keepends=True), start=1)
        return
    offset = 0
    lineno = 0
    while True:
        data = raw.readline(limit + 1)
        if not data:
            return
        lineno += 1
        if len(data) > limit or (total_limit and offset + len(data) > limit):
            what = "a line" if len(data) > limit else "the observations"
            msg = f"{where}:{lineno}: {what} larger than the input limit of {limit:,} bytes (set PARC_MAX_INPUT_BYTES)"
            raise TraceError(msg)
        text = _decode(data, encoding=codec, where=where, lineno=lineno, offset=offset)
        if lineno == 1:
            text = text.removeprefix("\ufeff")
        offset += len(data)
        yield lineno, text


def _text_lines(stream: IO[str], where: str, codec: str) -> Iterator[tuple[int, str]]:
    lineno = 0
    limit = max_input_bytes()
    while True:
        try:
            text = stream.readline(limit + 1)
        except (UnicodeError, LookupError, ValueError, TypeError) as err:
            reason = err.reason if isinstance(err, UnicodeDecodeError) else str(err)
            msg = f"{where}:{lineno + 1}: invalid {codec} ({reason}); expected {codec} text"
            raise TraceError(msg) from None
        if not text:
            return
        lineno += 1
        if len(text) > limit:
            msg = f"{where}:{lineno}: a line larger than the input limit of {limit:,} characters (set PARC_MAX_INPUT_BYTES)"
            raise TraceError(msg)
        yield lineno, text


def loads_json_line(line: str, where: str, *, expected: str = "one scenario per line") -> Any:
    """``json.loads`` of one untrusted line; every failure is a :class:`TraceError` naming ``where``
    (:func:`parc.jsonlines.loads_json`)."""
    return loads_json(line, where, error=TraceError, expected=expected)


def read_observations(
    stream: IO[str] | IO[bytes], where: str, *, encoding: str = "utf-8", total_limit: bool = False
) -> Iterator[tuple[int | None, str | None, str]]:
    """Yield ``(scenario index, true goal, symbol)`` for each observation of a plain or JSON lines input.

    Plain input has scenario index None. A scenario with no observation yields ``(index, goal, "")``
    once, so that its (prior) belief can still be reported. ``where`` names the input in messages
    (``where:line: …``). Lines are read as they arrive (a pipe is followed live); a binary ``stream`` is
    decoded with ``encoding`` (see :func:`read_lines`).
    """
    mode: str | None = None
    count = 0
    for lineno, raw in read_lines(stream, where, encoding=encoding, total_limit=total_limit):
        line = raw.strip()
        if not line or (mode != "json" and line.startswith("#")):
            continue
        if mode is None:
            mode = "json" if line.startswith("{") else "plain"
        if mode == "plain":
            if len(line) > MAX_SYMBOL_CHARS:
                at = f"{where}:{lineno}"
                msg = (
                    f"{at}: a line of {len(line):,} characters is not an observed symbol (expected one symbol "
                    f"such as Hold(mug) per line, at most {MAX_SYMBOL_CHARS:,} characters)"
                )
                raise TraceError(msg)
            yield None, None, line
            continue
        at = f"{where}:{lineno}"
        sc = scenario_from_dict(loads_json_line(line, at), at)
        if any(has_surrogates(s) for s in (sc.goal, sc.library, *sc.observed)):
            msg = f"{at}: a lone surrogate (\\ud800-\\udfff) in a symbol (expected valid Unicode text)"
            raise TraceError(msg)
        idx = count
        count += 1
        if not sc.observed:
            yield idx, sc.goal, ""
        for s in sc.observed:
            yield idx, sc.goal, s


@contextmanager
def open_observations(
    source: str | Path | None, *, encoding: str = "utf-8"
) -> Iterator[tuple[IO[bytes] | IO[str], str]]:
    """``(stream, where)`` for ``source``: a file, or standard input for None or ``"-"`` (``<stdin>``).

    A file that cannot be opened is a :class:`~parc.errors.SourceError`, a regular file over the input
    limit a :class:`TraceError`; the
    file is closed on exit. Standard input is read as bytes when it has a byte layer (so that its
    decoding follows ``encoding``, whatever the locale says).
    """
    if source is None or str(source) == "-":
        yield getattr(sys.stdin, "buffer", sys.stdin), "<stdin>"
        return
    path = Path(source)
    try:
        fh = path.open("rb")
    except OSError as err:
        msg = f"{path}: cannot read the observations ({err.strerror or err})"
        raise SourceError(msg) from err
    with fh:
        try:
            size = os.fstat(fh.fileno()).st_size
        except OSError:
            size = 0
        limit = max_input_bytes()
        if size > limit:
            msg = f"{path}: the observations are larger than the input limit of {limit:,} bytes (set PARC_MAX_INPUT_BYTES)"
            raise TraceError(msg)
        yield fh, str(path)
