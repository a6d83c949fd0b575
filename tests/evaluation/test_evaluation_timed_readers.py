"""The timed-trace and segments readers read JSON lines through parc.jsonlines: every bad line is located."""

from __future__ import annotations

from pathlib import Path

import pytest

from parc.errors import TraceError
from parc.evaluation.timed import read_segments, read_timed_traces


@pytest.mark.parametrize("bad", ["{oops", "[" * 100_000, "1" * 5000, '{"symbol": "a"}'])
def test_a_bad_timed_line_is_located(tmp_path: Path, bad: str) -> None:
    p = tmp_path / "t.jsonl"
    p.write_text('{"symbol": "a", "t_start": 0, "t_end": 1}\n\n' + bad + "\n", encoding="utf-8")
    with pytest.raises(TraceError, match=r"t\.jsonl:3: .*expected a JSON object with symbol"):
        read_timed_traces(p)


@pytest.mark.parametrize("bad", ["{oops", "[" * 100_000, '{"person": "P03"}'])
def test_a_bad_segments_line_is_located(tmp_path: Path, bad: str) -> None:
    p = tmp_path / "s.jsonl"
    p.write_text(bad + "\n", encoding="utf-8")
    with pytest.raises(TraceError, match=r"s\.jsonl:1: .*expected a JSON object with person, goal, fps"):
        read_segments(p)
