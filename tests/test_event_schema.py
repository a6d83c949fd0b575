"""One event schema (issue 18): the records on ``parc run --json`` stdout, in ``events.jsonl`` and from ``parc
recognize --json`` have one shape, versioned, published as ``docs/schema/events.schema.json`` and checked here
against real outputs of each command.

The check is a small validator of the JSON Schema keywords the published schema uses (``jsonschema`` is not a
dependency of PARC); a test makes sure it rejects what it must.
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from typing import Any

import pytest

from parc.cli import main

SCHEMA_PATH = Path(__file__).resolve().parents[1] / "docs" / "schema" / "events.schema.json"
SIM = "sim://teadomain?n=1&width=320&height=240&speed=2"


def _schema() -> dict[str, Any]:
    if not SCHEMA_PATH.is_file():
        pytest.skip(f"{SCHEMA_PATH} is not here (a copy of the package without docs/)")
    return json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))


def _type_ok(value: Any, kind: str) -> bool:
    if kind == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    if kind == "number":
        return isinstance(value, int | float) and not isinstance(value, bool)
    return {
        "string": isinstance(value, str),
        "object": isinstance(value, dict),
        "array": isinstance(value, list),
        "boolean": isinstance(value, bool),
        "null": value is None,
    }[kind]


def errors(value: Any, schema: dict[str, Any], root: dict[str, Any], where: str = "$") -> list[str]:
    """Where ``value`` breaks ``schema`` (the keywords of docs/schema/events.schema.json), as messages."""
    out: list[str] = []
    if "$ref" in schema:
        node: Any = root
        for part in schema["$ref"].removeprefix("#/").split("/"):
            node = node[part]
        out += errors(value, node, root, where)
    if "type" in schema:
        kinds = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        if not any(_type_ok(value, k) for k in kinds):
            return [*out, f"{where}: expected {kinds}, found {value!r:.60}"]
    if "const" in schema and value != schema["const"]:
        out.append(f"{where}: expected {schema['const']!r}, found {value!r:.60}")
    if "enum" in schema and value not in schema["enum"]:
        out.append(f"{where}: expected one of {schema['enum']}, found {value!r:.60}")
    if isinstance(value, int | float) and not isinstance(value, bool):
        if "minimum" in schema and value < schema["minimum"]:
            out.append(f"{where}: below {schema['minimum']}")
        if "maximum" in schema and value > schema["maximum"]:
            out.append(f"{where}: above {schema['maximum']}")
    if isinstance(value, str) and "pattern" in schema and not re.search(schema["pattern"], value):
        out.append(f"{where}: {value!r:.60} does not match {schema['pattern']}")
    if isinstance(value, dict):
        for key in schema.get("required", []):
            if key not in value:
                out.append(f"{where}: missing {key!r}")
        props = schema.get("properties", {})
        for key, v in value.items():
            if key in props:
                out += errors(v, props[key], root, f"{where}.{key}")
            elif schema.get("additionalProperties") is False:
                out.append(f"{where}: unexpected key {key!r}")
            elif isinstance(schema.get("additionalProperties"), dict):
                out += errors(v, schema["additionalProperties"], root, f"{where}.{key}")
    if isinstance(value, list):
        if len(value) < schema.get("minItems", 0) or len(value) > schema.get("maxItems", len(value)):
            out.append(f"{where}: {len(value)} items")
        prefix = schema.get("prefixItems", [])
        for i, v in enumerate(value):
            sub = prefix[i] if i < len(prefix) else schema.get("items")
            if isinstance(sub, dict):
                out += errors(v, sub, root, f"{where}[{i}]")
    for sub in schema.get("allOf", []):
        out += errors(value, sub, root, where)
    if "if" in schema and not errors(value, schema["if"], root, where) and "then" in schema:
        out += errors(value, schema["then"], root, where)
    return out


def _check_stream(lines: list[dict[str, Any]], what: str) -> None:
    schema = _schema()
    assert lines, f"{what}: no records"
    assert lines[0]["type"] == "header" and lines[0]["schema"] == 2, what
    for k, rec in enumerate(lines):
        bad = errors(rec, schema, schema)
        assert not bad, f"{what}, record {k} ({rec.get('type')}): {bad}"


def _jsonl(text: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_the_validator_rejects_what_it_must() -> None:
    schema = _schema()
    good = {"type": "end", "frames": 1, "observations": 0, "beliefs": 0}
    assert errors(good, schema, schema) == []
    assert errors({"type": "note", "text": "custom events only need a type"}, schema, schema) == []
    assert errors({**good, "frames": "1"}, schema, schema)
    assert errors({**good, "extra": 1}, schema, schema)
    obs = {"type": "observation", "frame": 1, "t_ns": 0, "symbol": "Hold(mug)", "confidence": 0.5}
    assert any("missing 't_start_ns'" in e for e in errors(obs, schema, schema))
    assert errors({"type": "header", "schema": 1, "parc": "0.2.0", "started_ns": 0, "source": None}, schema, schema)
    assert errors({"frames": 1}, schema, schema)  # no type


def test_schema_version_is_the_published_one() -> None:
    from parc.events import SCHEMA_VERSION

    assert _schema()["$defs"]["header"]["properties"]["schema"]["const"] == SCHEMA_VERSION == 2


def test_run_json_stdout_and_events_jsonl_hold_the_same_records(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "events.jsonl"
    argv = ["run", "--source", SIM, "--library", "teadomain", "--json", "--no-live", "-o", str(log)]
    assert main(argv) == 0
    stdout = _jsonl(capsys.readouterr().out)
    from_file = _jsonl(log.read_text(encoding="utf-8"))
    _check_stream(stdout, "parc run --json")
    _check_stream(from_file, "events.jsonl")
    assert any(r["type"] == "observation" for r in stdout) and any(r["type"] == "belief" for r in stdout)
    body = [r for r in stdout if r["type"] in ("observation", "belief")]
    assert body == [r for r in from_file if r["type"] in ("observation", "belief")]  # the same records
    assert stdout[-1]["type"] == from_file[-1]["type"] == "end"
    head_out, head_file = stdout[0], from_file[0]
    assert {k: v for k, v in head_out.items() if k != "started_ns"} == {
        k: v for k, v in head_file.items() if k != "started_ns"
    }


def test_frame_records_of_the_log_follow_the_schema(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "frames.jsonl"
    argv = ["run", "--source", SIM, "--library", "teadomain", "--no-live", "--max-frames", "40"]
    assert main([*argv, "-o", f"jsonl:{log}?frames=true"]) == 0
    recs = _jsonl(log.read_text(encoding="utf-8"))
    _check_stream(recs, "events.jsonl with frames")
    assert sum(r["type"] == "frame" for r in recs) >= 40  # one per frame (and the final flush)


def test_recognize_json_follows_the_schema(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("sys.stdin", io.StringIO("Hold(mug)\nHold(teabag)\n"))
    assert main(["recognize", "teadomain", "--json", "--exact"]) == 0
    recs = _jsonl(capsys.readouterr().out)
    _check_stream(recs, "parc recognize --json")
    assert [r["type"] for r in recs] == ["header", "observation", "belief", "observation", "belief"]
    assert recs[0]["library"]["name"] == "teadomain" and len(recs[0]["library"]["sha256"]) == 64
    assert recs[1]["symbol"] == "Hold(mug)" and recs[2]["n_observations"] == 1

    from parc.corpus import load_library
    from parc.synth.scenarios import sample_scenarios, save_scenarios

    scs = sample_scenarios(load_library("teadomain"), 2, seed=1)
    path = tmp_path / "s.jsonl"
    save_scenarios(path, scs)
    assert main(["recognize", "teadomain", str(path), "--json", "--exact", "--explain"]) == 0
    recs = _jsonl(capsys.readouterr().out)
    _check_stream(recs, "parc recognize --json on scenarios")
    beliefs = [r for r in recs if r["type"] == "belief"]
    assert all(r["true_goal"] == scs[r["scenario"]].goal for r in beliefs) and beliefs[0]["explanations"]


def test_the_same_observation_reads_back_from_each_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An events.jsonl of `parc run` replays through `parc recognize` (its symbols) and read_observations."""
    from parc.sinks.jsonl import read_observations

    log = tmp_path / "events.jsonl"
    assert main(["run", "--source", SIM, "--library", "teadomain", "--no-live", "-o", str(log)]) == 0
    capsys.readouterr()
    obs = read_observations(log)
    assert obs and all(o.t_end_ns >= o.t_start_ns for o in obs)
    symbols = tmp_path / "symbols.txt"
    symbols.write_text("".join(o.symbol + "\n" for o in obs), encoding="utf-8")
    assert main(["recognize", "teadomain", str(symbols), "--json", "--exact"]) == 0
    recs = _jsonl(capsys.readouterr().out)
    assert [r["symbol"] for r in recs if r["type"] == "observation"] == [o.symbol for o in obs]
