"""Structured plan library problems: errors and warnings that say which model field or symbols they are about.

:class:`~parc.plan.library.PlanLibrary` raises :class:`LibraryFieldError` and warns with
:class:`PlanLibraryWarning`; both carry ``field`` (the model path, ``rules[3].order[0]``, or None),
``symbols`` (the symbols concerned, most relevant first) and ``detail`` (the text after the field). The YAML
reader and the importers use these to point at the ``file:line`` that wrote the field, without parsing
message text. ``str()`` is the plain message (``rules[3].order: expected …``).

>>> e = LibraryFieldError("rules[0].order", "expected an acyclic partial order")
>>> str(e), e.field
('rules[0].order: expected an acyclic partial order', 'rules[0].order')
"""

from __future__ import annotations

from parc.errors import PlanLibraryError

__all__ = ["LibraryFieldError", "PlanLibraryWarning"]


def _message(field: str | None, detail: str) -> str:
    return f"{field}: {detail}" if field else detail


class LibraryFieldError(PlanLibraryError):
    """A library model error about ``field`` (and/or ``symbols``); ``detail`` is the text after the field."""

    def __init__(self, field: str | None, detail: str, *, symbols: tuple[str, ...] = ()) -> None:
        super().__init__(_message(field, detail))
        self.field = field
        self.detail = detail
        self.symbols = symbols


class PlanLibraryWarning(UserWarning):
    """A plan library problem that is not fatal (normalised probabilities, unreachable symbols)."""

    def __init__(self, detail: str, *, field: str | None = None, symbols: tuple[str, ...] = ()) -> None:
        super().__init__(_message(field, detail))
        self.field = field
        self.detail = detail
        self.symbols = symbols
