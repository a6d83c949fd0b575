"""Reading observation traces: the observed symbols a recognizer is fed, from a plain or JSON lines stream.

- plain text: one observed symbol per line (blank lines and lines starting with ``#`` are skipped);
- JSON lines (the first non-blank line starts with ``{``): scenario records as written by
  :func:`parc.synth.scenarios.save_scenarios`; each record's ``observed`` list is one trace, with its
  true ``goal``.

>>> import io
>>> list(read_observations(io.StringIO("# a trace\\nHold(mug)\\n\\nHold(kettle)\\n"), "<text>"))
[(None, None, 'Hold(mug)'), (None, None, 'Hold(kettle)')]
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import IO

from parc.errors import TraceError
from parc.synth.scenarios import scenario_from_dict

__all__ = ["read_observations"]


def read_observations(stream: IO[str], where: str) -> Iterator[tuple[int | None, str | None, str]]:
    """Yield ``(scenario index, true goal, symbol)`` for each observation of a plain or JSON lines input.

    Plain input has scenario index None. A scenario with no observation yields ``(index, goal, "")``
    once, so that its (prior) belief can still be reported. ``where`` names the input in messages
    (``where:line: …``). Lines are read as they arrive (a pipe is followed live).
    """
    mode: str | None = None
    count = 0
    for lineno, raw in enumerate(stream, start=1):
        line = raw.strip()
        if not line or (mode != "json" and line.startswith("#")):
            continue
        if mode is None:
            mode = "json" if line.startswith("{") else "plain"
        if mode == "plain":
            yield None, None, line
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as err:
            msg = f"{where}:{lineno}: invalid JSON at column {err.colno}: {err.msg} (expected one scenario per line)"
            raise TraceError(msg) from err
        sc = scenario_from_dict(d, f"{where}:{lineno}")
        idx = count
        count += 1
        if not sc.observed:
            yield idx, sc.goal, ""
        for s in sc.observed:
            yield idx, sc.goal, s
