"""open_sink / create_sink: specs, suffixes, options, errors."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from parc.errors import ConfigError
from parc.sinks.base import Sink
from parc.sinks.jsonl import JsonlSink
from parc.sinks.registry import SINKS, create_sink, open_sink, register_sink


def test_jsonl_specs(tmp_path: Path) -> None:
    for spec in (f"jsonl:{tmp_path / 'a.jsonl'}", str(tmp_path / "b.jsonl"), f"jsonl:{tmp_path / 'c.log'}?frames=1"):
        sink = open_sink(spec)
        assert isinstance(sink, JsonlSink) and isinstance(sink, Sink)
        sink.close()
    sink = open_sink(f"jsonl:{tmp_path / 'd.log'}?frames=true")
    assert sink.frames is True  # type: ignore[attr-defined]
    sink.close()
    with pytest.raises(ConfigError, match="needs a path"):
        open_sink("jsonl:")
    with pytest.raises(ConfigError, match="bad option"):
        open_sink(f"jsonl:{tmp_path / 'e.jsonl'}?colour=1")


@pytest.mark.dds
def test_rerun_and_ros2_specs(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    from parc.sinks.rerun import RerunSink

    for spec in (f"rerun:{tmp_path / 'a.rrd'}", str(tmp_path / "b.rrd")):
        sink = open_sink(spec)
        assert isinstance(sink, RerunSink)
        sink.close()
    pytest.importorskip("cyclonedds")
    from parc.sinks.ros2 import Ros2Sink

    domain = 150 + (os.getpid() + 20) % 80
    sink = open_sink(f"ros2:{domain}?loopback=1&namespace=/robot/parc")
    assert isinstance(sink, Ros2Sink) and sink.topics["goal_belief"] == "/robot/parc/goal_belief"
    sink.close()
    with pytest.raises(ConfigError, match="ROS domain id"):
        open_sink("ros2:abc")


def test_unknown_and_registered_kinds(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="unknown kind"):
        create_sink("nope", "x")
    with pytest.raises(ConfigError, match="expected KIND:TARGET"):
        open_sink("out.txt")
    made: list[str | None] = []

    def factory(path: str | None, **kw: object) -> Sink:
        made.append(path)
        return JsonlSink(tmp_path / "r.jsonl")

    register_sink("custom", factory)
    try:
        open_sink("custom:target").close()
    finally:
        SINKS.unregister("custom")  # leave the registry as the other tests expect it
    assert made == ["target"]
