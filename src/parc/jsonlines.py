"""Safe JSON reading, written once: untrusted JSON values and JSON-lines files, every failure a PARC error
naming ``file:line`` (and the column), what was expected and what was wrong.

Beside :mod:`parc.safeyaml` (the YAML side). A hostile input (a 4,301-digit integer, nesting deep enough to
exhaust the parser's recursion) is refused with the same kind of message as a syntax error, never a
traceback; the caller chooses the error class (:class:`~parc.errors.TraceError` for traces,
:class:`~parc.errors.SourceError` for recordings...).

>>> loads_json('{"a": 1}', "x.jsonl:3")
{'a': 1}
>>> loads_json("{oops", "x.jsonl:3", expected="one scenario per line")
Traceback (most recent call last):
...
parc.errors.TraceError: x.jsonl:3: invalid JSON at column 2: Expecting property name enclosed in double quotes (expected one scenario per line)
>>> [(where, v) for where, v in json_lines('{"a": 1}\\n\\n[2]\\n', "x.jsonl")]
[('x.jsonl:1', {'a': 1}), ('x.jsonl:3', [2])]
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

from parc.errors import ParcError, TraceError

__all__ = ["json_lines", "loads_json"]


def loads_json(
    text: str | bytes,
    where: str,
    *,
    error: type[ParcError] = TraceError,
    expected: str = "one JSON value",
    document: bool = False,
) -> Any:
    """``json.loads`` of untrusted ``text``; every failure is an ``error`` naming ``where``.

    ``document``: ``text`` is a whole (multi-line) file, so a syntax error names ``where:line`` too.
    """
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        at = f"{where}:{err.lineno}" if document else where
        msg = f"{at}: invalid JSON at column {err.colno}: {err.msg} (expected {expected})"
        raise error(msg) from None
    except RecursionError:
        msg = f"{where}: JSON nested too deeply (expected {expected})"
        raise error(msg) from None
    except ValueError as err:  # e.g. an integer of more than 4,300 digits
        msg = f"{where}: unreadable JSON value: {str(err).split(';')[0]} (expected {expected})"
        raise error(msg) from None


def json_lines(
    text: str, name: str, *, error: type[ParcError] = TraceError, expected: str = "one JSON value per line"
) -> Iterator[tuple[str, Any]]:
    """``(name:line, value)`` for each non-blank line of JSON-lines ``text``; errors as :func:`loads_json`'s."""
    for lineno, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            where = f"{name}:{lineno}"
            yield where, loads_json(line, where, error=error, expected=expected)
