"""Reading untrusted text and YAML without blowing up: size limits, strict UTF-8, bounded YAML.

Every file PARC reads can come from someone else (a recording folder carries a ``pipeline.yaml``), so:

- :func:`read_text` reads at most :func:`max_input_bytes` bytes (environment variable
  ``PARC_MAX_INPUT_BYTES``, default :data:`DEFAULT_MAX_INPUT_BYTES` = 64 MiB) and decodes strict UTF-8; a
  bad byte is reported with its byte offset and line (``lib.yaml:3: invalid UTF-8 at byte 41 …``);
- :func:`compose` parses one YAML document into its node tree with PyYAML's safe loader, but refuses
  documents nested deeper than :data:`MAX_DEPTH` levels, aliases that point into themselves, and
  documents whose aliases would expand to more than :data:`MAX_EXPANDED_NODES` nodes ("billion
  laughs"), with ``source:line:column``. The node tree it returns can be walked, constructed or printed
  without any risk of exponential work;
- :func:`construct` turns a node of such a tree into plain Python values, with tag and range errors
  (``!!int x``, integers over 4,300 digits, lone surrogates) reported at the node's line.

Each function takes the :class:`~parc.errors.ParcError` subclass its caller raises (``PlanLibraryError``
for libraries, ``ConfigError`` for configurations), so the messages stay in the caller's vocabulary.

>>> from parc.errors import ConfigError
>>> compose("a: &x [1, 2]\\nb: *x\\n", source="c.yaml", error=ConfigError).value[1][1].value[0].value
'1'
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.events import AliasEvent
from yaml.resolver import Resolver

from parc.errors import ParcError

__all__ = [
    "DEFAULT_MAX_INPUT_BYTES",
    "MAX_ALIAS_CHARS",
    "MAX_DEPTH",
    "MAX_EXPANDED_NODES",
    "compose",
    "construct",
    "decode_utf8",
    "has_surrogates",
    "max_input_bytes",
    "read_text",
]

#: Default limit on the size of a file PARC reads (64 MiB); ``PARC_MAX_INPUT_BYTES`` overrides it.
DEFAULT_MAX_INPUT_BYTES = 64 * 1024 * 1024
#: Deepest YAML nesting accepted (a plan library needs 5 levels, a pipeline configuration about 6).
MAX_DEPTH = 64
#: Most YAML nodes a document may stand for once every alias is expanded.
MAX_EXPANDED_NODES = 200_000
#: Most characters of text that aliases may add to a document (each use of an alias counts its text again): a
#: 2 kB body aliased by 50,000 rules or a 1 MB label aliased 2,000 times stands for gigabytes of work.
MAX_ALIAS_CHARS = 250_000

_ENV = "PARC_MAX_INPUT_BYTES"


def max_input_bytes() -> int:
    """The size limit for input files: ``PARC_MAX_INPUT_BYTES`` (bytes, ``k``/``M``/``G`` suffixes allowed)."""
    raw = os.environ.get(_ENV, "").strip()
    if not raw:
        return DEFAULT_MAX_INPUT_BYTES
    scale = {"k": 1024, "m": 1024**2, "g": 1024**3}.get(raw[-1].lower(), 1)
    digits = raw[:-1] if scale > 1 else raw
    if not digits.isdigit() or len(digits) > 18 or int(digits) <= 0:
        msg = f"environment variable {_ENV}: expected a positive number of bytes (e.g. 1000000 or 64M), found {raw!r}"
        raise ParcError(msg)
    return int(digits) * scale


def read_text(path: str | Path, *, error: type[ParcError], what: str = "the file") -> str:
    """The UTF-8 text of ``path`` (at most :func:`max_input_bytes` bytes); ``error`` names the path and why."""
    p = Path(path)
    limit = max_input_bytes()
    try:
        with p.open("rb") as f:
            data = f.read(limit + 1)
    except OSError as err:
        msg = f"{p}: cannot read {what} ({err.strerror or err})"
        raise error(msg) from err
    if len(data) > limit:
        msg = f"{p}: {what} is larger than the input limit of {limit:,} bytes (set {_ENV} to read larger files)"
        raise error(msg)
    return decode_utf8(data, source=str(p), error=error)


def decode_utf8(data: bytes, *, source: str, error: type[ParcError]) -> str:
    """Strict UTF-8 decoding; a bad byte is reported as ``source:line: invalid UTF-8 at byte N``."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        bad = data[err.start : min(err.end, err.start + 4)]
        msg = f"{source}:{line}: invalid UTF-8 at byte {err.start} ({bad!r}: {err.reason}); expected UTF-8 text"
        raise error(msg) from None
    return text.removeprefix("\ufeff")


def has_surrogates(text: str) -> bool:
    """True when ``text`` holds a lone surrogate (``"\\ud800"``), which no file or terminal can encode."""
    return any("\ud800" <= c <= "\udfff" for c in text)


_CParser: Any = getattr(yaml, "CParser", None)  # libyaml's parser: 30x faster than PyYAML's pure-Python scanner
if _CParser is None:
    try:
        from yaml._yaml import CParser as _CParser
    except ImportError:  # pragma: no cover - PyYAML built without libyaml
        _CParser = None


class _Events:
    """The event stream of a document: libyaml's C parser when PyYAML has it, else PyYAML's own parser."""

    def __init__(self, stream: str) -> None:
        self._p: Any = _CParser(stream) if _CParser is not None else yaml.SafeLoader(stream)

    def check_event(self, *choices: Any) -> bool:
        return bool(self._p.check_event(*choices))

    def peek_event(self) -> Any:
        return self._p.peek_event()

    def get_event(self) -> Any:
        return self._p.get_event()

    def dispose(self) -> None:
        self._p.dispose()


class _BoundedLoader(_Events, Composer, SafeConstructor, Resolver):
    """PyYAML's safe composer with a nesting limit and an alias-expansion budget (checked while composing)."""

    def __init__(self, stream: str) -> None:
        _Events.__init__(self, stream)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)
        self.depth = 0
        self.expanded = 0
        self.chars = 0  # characters of scalar text, aliases expanded
        self.alias_chars = 0
        self.sizes: dict[int, tuple[int, int]] = {}
        self.problem: tuple[str, yaml.Mark | None] | None = None

    def fail(self, text: str, mark: yaml.Mark | None) -> None:
        self.problem = (text, mark)
        raise yaml.YAMLError(text)

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        if self.check_event(AliasEvent):
            event = self.peek_event()  # type: ignore[no-untyped-call]
            node = super().compose_node(parent, index)
            known = self.sizes.get(id(node))
            if known is None:
                self.fail(
                    f"the alias *{event.anchor} refers to the node that contains it (a recursive alias)",
                    event.start_mark,
                )
            size, chars = known or (0, 0)
            self.expanded += size
            self.chars += chars
            self.alias_chars += chars
            if self.alias_chars > MAX_ALIAS_CHARS:
                self.fail(
                    f"the aliases of this document expand to more than {MAX_ALIAS_CHARS:,} characters of text "
                    f"(the alias *{event.anchor} here, {chars:,} characters each time); write the values out or "
                    "use fewer aliases",
                    event.start_mark,
                )
            if self.expanded > MAX_EXPANDED_NODES:
                self.fail(
                    f"the aliases of this document expand to more than {MAX_EXPANDED_NODES:,} values "
                    f"(the alias *{event.anchor} here); write the values out or use fewer aliases",
                    event.start_mark,
                )
            return node
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.fail(
                f"nested more than {MAX_DEPTH} levels deep (expected a flatter document)",
                self.peek_event().start_mark,  # type: ignore[no-untyped-call]
            )
        before, chars_before = self.expanded, self.chars
        node = super().compose_node(parent, index)
        self.depth -= 1
        self.expanded += 1
        if isinstance(node, yaml.ScalarNode):
            self.chars += len(node.value)
        self.sizes[id(node)] = (self.expanded - before, self.chars - chars_before)
        if self.expanded > MAX_EXPANDED_NODES:
            self.fail(f"more than {MAX_EXPANDED_NODES:,} values in one document", node.start_mark if node else None)
        return node


def _where(source: str, mark: yaml.Mark | None, column: bool = True, last_line: int | None = None) -> str:
    if mark is None:
        return source
    line = mark.line if last_line is None else min(mark.line, last_line)  # libyaml puts EOF a line further
    return f"{source}:{line + 1}:{mark.column + 1}" if column else f"{source}:{line + 1}"


def compose(
    text: str,
    *,
    source: str,
    error: type[ParcError],
    syntax: str = "YAML syntax error",
    column: bool = True,
    hint: Callable[[int], str] | None = None,
) -> yaml.Node | None:
    """The node tree of the single YAML document ``text`` (None when empty), bounded as the module says.

    Syntax errors and limits raise ``error`` with ``source:line:column`` (``source:line`` without ``column``);
    ``hint(line)`` (0-based lines of the problem and its context) may add advice to a syntax error.
    """
    loader: _BoundedLoader | None = None
    last = text.count("\n")  # the last line (an end-of-input error is reported on it)
    try:
        loader = _BoundedLoader(text)
        return loader.get_single_node()  # type: ignore[no-any-return]
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        if "maximum nesting depth" in str(e.problem):  # libyaml's own limit (1,000 levels), met while scanning ahead
            msg = f"{_where(source, mark, column, last)}: YAML document refused: nested more than {MAX_DEPTH} levels deep (expected a flatter document)"
            raise error(msg) from None
        detail = " ".join(x for x in (e.context, e.problem) if x)
        if hint is not None:
            lines = {m.line for m in (e.context_mark, e.problem_mark) if m is not None}
            detail += "".join(h for h in dict.fromkeys(hint(n) for n in sorted(lines)) if h)
        msg = f"{_where(source, mark, column, last)}: {syntax}: {detail}"
        raise error(msg) from None
    except yaml.YAMLError as e:
        if loader is not None and loader.problem is not None:
            text_, mark = loader.problem
            msg = f"{_where(source, mark, column, last)}: YAML document refused: {text_}"
            raise error(msg) from None
        if isinstance(e, yaml.reader.ReaderError):
            line = text.count("\n", 0, e.position) + 1
            msg = f"{source}:{line}: {syntax}: the character {chr(e.character)!r} is not allowed in YAML (position {e.position})"
            raise error(msg) from None
        msg = f"{source}: {syntax}: {e}"
        raise error(msg) from None
    except RecursionError:  # pragma: no cover - MAX_DEPTH keeps the composer far from the limit
        msg = f"{source}: YAML document refused: nested too deeply"
        raise error(msg) from None
    finally:
        if loader is not None:
            loader.dispose()


_CONSTRUCTOR_ERRORS = (yaml.YAMLError, ValueError, TypeError, OverflowError, AttributeError, IndexError, KeyError)


def construct(node: yaml.Node, *, source: str, error: type[ParcError]) -> Any:
    """Plain Python values of ``node`` (a tree from :func:`compose`); bad tagged values name ``source:line``."""
    constructor = SafeConstructor()  # no reader or scanner: cheap enough for one call per scalar
    try:
        value = constructor.construct_object(node, deep=True)
    except _CONSTRUCTOR_ERRORS as e:
        detail = str(e).splitlines()[0].split(";")[0] if str(e) else type(e).__name__
        if isinstance(e, yaml.MarkedYAMLError):
            detail = " ".join(x for x in (e.context, e.problem) if x)
        at = _first_bad_scalar(node, constructor) if not isinstance(node, yaml.ScalarNode) else node
        msg = f"{source}:{at.start_mark.line + 1}: cannot read the value {_preview(at)} ({detail})"
        raise error(msg) from None
    if isinstance(node, yaml.ScalarNode) and isinstance(value, str) and has_surrogates(value):
        msg = f"{source}:{node.start_mark.line + 1}: the text {_preview(node)} holds a lone surrogate (expected valid Unicode)"
        raise error(msg)
    return value


def _first_bad_scalar(node: yaml.Node, constructor: SafeConstructor) -> yaml.Node:
    """The first scalar under ``node`` that cannot be constructed (for the line of the message), else ``node``."""
    stack, seen = [node], set[int]()
    while stack:
        n = stack.pop()
        if id(n) in seen:
            continue
        seen.add(id(n))
        if isinstance(n, yaml.ScalarNode):
            try:
                constructor.construct_object(n)
            except _CONSTRUCTOR_ERRORS:
                return n
        elif isinstance(n, yaml.MappingNode):
            stack.extend(x for kv in reversed(n.value) for x in reversed(kv))
        elif isinstance(n, yaml.SequenceNode):
            stack.extend(reversed(n.value))
    return node


def _preview(node: yaml.Node) -> str:
    """A short printable form of a node, never expanding it."""
    if isinstance(node, yaml.ScalarNode):
        v = str(node.value)
        shown = ascii(v[:60] + ("..." if len(v) > 60 else ""))
        tag = node.tag.replace("tag:yaml.org,2002:", "!!")
        return shown if tag == "!!str" else f"{tag} {shown}"
    return "(a mapping)" if isinstance(node, yaml.MappingNode) else "(a list)"
