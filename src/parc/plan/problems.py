"""Structured plan library problems: errors and warnings that say which model field or symbols they are about.

:class:`~parc.plan.library.PlanLibrary` raises :class:`LibraryFieldError` and warns with
:class:`PlanLibraryWarning` (both defined in :mod:`parc.errors`, with every error and warning); both
carry ``field`` (the model path, ``rules[3].order[0]``, or None), ``symbols`` (the symbols concerned, most relevant first) and ``detail`` (the text after the field). The YAML
reader and the importers use these to point at the ``file:line`` that wrote the field, without parsing
message text. ``str()`` is the plain message (``rules[3].order: expected …``).

>>> e = LibraryFieldError("rules[0].order", "expected an acyclic partial order")
>>> str(e), e.field
('rules[0].order: expected an acyclic partial order', 'rules[0].order')
"""

from __future__ import annotations

from parc.errors import LibraryFieldError, PlanLibraryWarning

__all__ = ["LibraryFieldError", "PlanLibraryWarning"]
