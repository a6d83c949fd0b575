"""JSON-lines event log: content, flushing, a killed writer, the reader's tolerance."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from parc.errors import TraceError
from parc.events import Affordance, FrameResult
from parc.frames import Frame
from parc.perception.types import Detections, Observation
from parc.recognition.belief import GoalBelief
from parc.sinks.jsonl import (
    JsonlSink,
    TruncatedLogWarning,
    read_beliefs,
    read_event_log,
    read_events,
    read_observations,
)


def _result(i: int, belief: GoalBelief | None, activity: Observation | None = None) -> FrameResult:
    frame = Frame(np.zeros((4, 6, 3), np.uint8), None, timestamp_ns=1000 + i, index=i)
    det = Detections([[0, 0, 2, 2], [3, 1, 5, 3]], [0.9, 0.7], [0, 1], ("hand", "mug"), depth=[0.5, math.nan])
    return FrameResult(
        frame,
        det,
        (Affordance(0, 1, 0.8, "Hold(mug)"),),
        activity,
        belief,
        {"detect": 1.25},
        ground_truth={"action": "Hold(mug)"},
    )


def test_observations_and_beliefs_are_logged_once(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    b1 = GoalBelief(("Tea", "Coffee"), (0.6, 0.4), (("Hold(mug)", 0.5),), n_observations=1)
    b2 = GoalBelief(("Tea", "Coffee"), (0.9, 0.1), (), n_observations=2, flags=frozenset({"rebuilt"}))
    obs1 = Observation("Hold(mug)", 10, 20, 0.8, 0, 3)
    obs2 = Observation("Hold(kettle)", 30, 40, 0.7, 4, 6)
    with JsonlSink(path, frames=True, source="sim://teadomain") as sink:
        sink.write(_result(0, None))
        sink.write(_result(1, b1, obs1))
        sink.write(_result(2, b1))  # same belief: not logged again
        sink.write(_result(3, b2, obs2))
    events = read_events(path)
    types = [e["type"] for e in events]
    assert types[0] == "header" and types[-1] == "end"
    assert types.count("observation") == 2 and types.count("belief") == 2 and types.count("frame") == 4
    assert events[0]["source"] == "sim://teadomain" and events[0]["schema"] == 2
    assert events[-1] == {"type": "end", "frames": 4, "observations": 2, "beliefs": 2}
    frame_ev = next(e for e in events if e["type"] == "frame")
    assert frame_ev["detections"][1]["depth"] is None  # NaN → null: strict JSON
    assert frame_ev["affordances"][0]["action"] == "Hold(mug)"
    assert read_observations(path) == [obs1, obs2]
    beliefs = read_beliefs(path)
    assert [b.probabilities for b in beliefs] == [(0.6, 0.4), (0.9, 0.1)]
    assert beliefs[1].flags == frozenset({"rebuilt"})


def test_appends_runs_and_flushes_every_event(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    sink = JsonlSink(path)
    sink.log({"type": "note", "n": 1})
    assert path.read_text().count("\n") == 2  # header + note on disk before close
    sink.close()
    sink.close()  # idempotent
    with JsonlSink(path) as again:
        again.log({"type": "note", "n": 2})
    assert [e["type"] for e in read_events(path)] == ["header", "note", "end", "header", "note", "end"]


WRITER = textwrap.dedent(
    """
    import sys, time
    from parc.sinks.jsonl import JsonlSink
    sink = JsonlSink(sys.argv[1], fsync=False)
    i = 0
    while True:
        sink.log({"type": "note", "i": i, "pad": "x" * 200})
        i += 1
        time.sleep(0.001)
    """
)


def test_log_survives_a_killed_writer(tmp_path: Path) -> None:
    path = tmp_path / "killed.jsonl"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)])
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if path.exists() and path.read_bytes().count(b"\n") >= 51:  # the header and 50 notes
                break
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(10)
    assert proc.returncode == -signal.SIGKILL
    log = read_event_log(path)
    notes = log.of_type("note")
    assert len(notes) >= 50
    assert [e["i"] for e in notes] == list(range(len(notes)))  # nothing lost before the last line
    assert log.of_type("end") == []
    # the last line may be cut if the kill landed mid-write; simulate exactly that
    with path.open("ab") as f:
        f.write(b'{"type":"note","i":')
    with pytest.warns(TruncatedLogWarning, match="incomplete"):
        events = read_events(path)
    assert [e["i"] for e in events if e["type"] == "note"] == [e["i"] for e in notes]
    cut = read_event_log(path)
    assert cut.truncated and cut.partial_line == '{"type":"note","i":'


def test_reader_rejects_a_corrupt_middle_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.jsonl"
    path.write_text('{"type":"header"}\nnot json\n{"type":"end"}\n')
    with pytest.raises(TraceError, match=r"bad\.jsonl:2: expected a JSON object"):
        read_events(path)
    ok = tmp_path / "nonl.jsonl"
    ok.write_text('{"type":"header"}\n{"type":"end"}')  # complete object, final newline missing
    assert [e["type"] for e in read_events(ok)] == ["header", "end"]


def test_a_log_of_several_runs_is_read_run_by_run(tmp_path: Path) -> None:
    """0.2: read_observations mixed the observations of every run appended to a log."""
    from parc.events import FrameResult
    from parc.frames import Frame
    from parc.perception.types import Detections

    path = tmp_path / "log.jsonl"
    img = np.zeros((4, 4, 3), np.uint8)
    for symbol in ("Hold(mug)", "Hold(kettle)"):
        with JsonlSink(path, source=f"run of {symbol}") as sink:
            obs = Observation(symbol, 0, 10, 0.9, 0, 1)
            sink.write(FrameResult(Frame(img, None, 10, 1), Detections.empty(()), activity=obs))
    assert [o.symbol for o in read_observations(path)] == ["Hold(kettle)"]  # the last run
    assert [o.symbol for o in read_observations(path, run=0)] == ["Hold(mug)"]
    log = read_event_log(path)
    assert [r[0]["source"] for r in log.runs()] == ["run of Hold(mug)", "run of Hold(kettle)"]
    with JsonlSink(path, truncate=True, run={"source": "s", "library": {"name": "x", "sha256": "0" * 64}}):
        pass
    (head,) = read_event_log(path).of_type("header")
    assert head["source"] == "s" and head["library"]["name"] == "x" and head["schema"] == 2
