"""Hostile library, configuration and setting inputs (issue 14): bounded YAML, file:line on every error, a fuzz test."""

from __future__ import annotations

import re
import time
import warnings
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from parc.config import PipelineConfig, dump_config, load_config, loads_config, parse_setting
from parc.corpus import load_library
from parc.datasets import shared_data
from parc.errors import ConfigError, ParcError, PlanLibraryError
from parc.plan.importers.parc_pr import loads_parc_pr
from parc.plan.io import loads_library
from parc.plan.library import PlanLibraryWarning
from parc.safeyaml import DEFAULT_MAX_INPUT_BYTES, max_input_bytes

HEAD = "terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n"


def _billion_laughs(top: str) -> str:
    lines = [top, "  L0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
    for k in range(1, 9):
        lines.append(f"  L{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]")
    lines += ["  ? *l8", "  : a"]
    return "\n".join(lines) + "\n"


def _err(text: str, source: str = "lib.yaml") -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlanLibraryWarning)
        with pytest.raises(PlanLibraryError) as info:
            loads_library(text, source=source)
    return str(info.value)


# -- YAML that cannot blow up ----------------------------------------------------------------------------
def test_billion_laughs_library_is_refused_quickly() -> None:
    t0 = time.process_time()
    msg = _err(_billion_laughs("terminals: [a]\ngoals: [G]\nrules:\n  G: a"))
    assert re.match(r"lib\.yaml:\d+:\d+: YAML document refused: the aliases of this document expand to more than", msg)
    assert time.process_time() - t0 < 5  # generous: the point is "not minutes"


def test_billion_laughs_config_and_setting_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"^c\.yaml:\d+: YAML document refused: the aliases"):
        loads_config(_billion_laughs("library: teadomain\ndetector:\n  settings:"), source="c.yaml")
    value = "[" + ", ".join(["&a [x, x, x, x, x, x, x, x, x, x]"] + ["*a"] * 9) + "]"
    assert len(parse_setting(value, where="--detector-setting k")) == 10  # small aliases are fine
    nested = "".join(f"- &l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]\n" for k in range(1, 9))
    with pytest.raises(ConfigError, match=r"^--detector-setting k:\d+: YAML document refused"):
        parse_setting("- &l0 [x, x, x, x, x, x, x, x, x, x]\n" + nested, where="--detector-setting k")
    with pytest.raises(ConfigError, match=r"^--detector-setting k:\d+: invalid YAML"):
        parse_setting("[a, b", where="--detector-setting k")


def test_recursive_alias_and_deep_nesting() -> None:
    assert _err("terminals: &a [*a]\ngoals: [G]\nrules:\n  G: a\n").startswith(
        "lib.yaml:1:16: YAML document refused: the alias *a refers to the node that contains it"
    )
    deep = HEAD + "noise: " + "[" * 3000 + "]" * 3000 + "\n"
    assert _err(deep).startswith("lib.yaml:5:")
    assert "nested more than 64 levels deep" in _err(deep)
    with pytest.raises(ConfigError, match=r"c\.yaml:\d+: YAML document refused: nested more than"):
        loads_config("detector:\n  settings: " + "{a: " * 100 + "1" + "}" * 100 + "\n", source="c.yaml")


def test_a_collection_as_key_is_reported_without_expanding_it() -> None:
    text = (
        HEAD + "  L0: &l0 [x, x, x, x, x, x, x, x, x, x]\n  L1: &l1 [" + ", ".join(["*l0"] * 10) + "]\n  ? *l1\n  : a\n"
    )
    # an alias stands for its anchored node, so the line is where that list is written
    assert _err(text) == "lib.yaml:6: rules: expected a name as key, found a list"


def test_size_limit_is_settable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert max_input_bytes() == DEFAULT_MAX_INPUT_BYTES
    f = tmp_path / "lib.yaml"
    f.write_text(HEAD + "#" + "x" * 2000 + "\n")
    monkeypatch.setenv("PARC_MAX_INPUT_BYTES", "1k")
    assert max_input_bytes() == 1024
    with pytest.raises(PlanLibraryError, match=r"lib\.yaml: the plan library is larger than the input limit of 1,024"):
        load_library(f)
    c = tmp_path / "c.yaml"
    c.write_text(dump_config(PipelineConfig()) + "#" + "x" * 2000 + "\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: the configuration is larger than the input limit"):
        load_config(c)
    monkeypatch.setenv("PARC_MAX_INPUT_BYTES", "lots")
    with pytest.raises(ParcError, match="PARC_MAX_INPUT_BYTES: expected a positive number of bytes"):
        load_library(f)


# -- every input error is a PlanLibraryError with file:line ----------------------------------------------
def test_invalid_utf8_names_the_byte_offset(tmp_path: Path) -> None:
    f = tmp_path / "lib.yaml"
    f.write_bytes(b"terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, \xff\xfeb\n")
    with pytest.raises(PlanLibraryError, match=r"lib\.yaml:4: invalid UTF-8 at byte 44 "):
        load_library(f)
    t = tmp_path / "lib.txt"
    t.write_bytes(b"Goals(0)\nTerminals(1)\xc3\n")
    with pytest.raises(PlanLibraryError, match=r"lib\.txt:2: invalid UTF-8 at byte 21 "):
        load_library(t)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            HEAD.replace("G: a, b", "G: {body: a, probability: " + "9" * 5000 + "}"),
            "lib.yaml:4: cannot read the value !!int",
        ),
        (HEAD.replace("G: a, b", "G: {body: a, probability: !!int x}"), "lib.yaml:4: cannot read the value !!int 'x'"),
        (HEAD.replace("G: a, b", "G: {body: a, probability: !!float x}"), "lib.yaml:4: cannot read the value !!float"),
        (
            'terminals: ["\\ud800", b]\ngoals: [G]\nrules:\n  G: b\n',
            "lib.yaml:1:",  # libyaml refuses the escape itself (column 16); PyYAML's parser: "holds a lone surrogate"
        ),
        (HEAD + "\x07\n", "lib.yaml:5: YAML syntax error: the character '\\x07' is not allowed"),
        (
            HEAD.replace("G: a, b", "G: {body: a, probability: 1.0e+999}"),
            "lib.yaml:4: rules.G.probability: expected a finite",
        ),
    ],
)
def test_value_errors_name_the_line(text: str, expected: str) -> None:
    assert _err(text).startswith(expected)


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("Goals(0)\nTerminals(1)\nRules(5(0(1,1),((0,1),(1,0))))", 3),  # cyclic order
        ("Goals(0)\nTerminals(1)\nRules(5(0(2),()) 6(2(0),()))", 1),  # recursion with no way out
        ("Goals(0)\nTerminals(1)\nRules(5(0(1),())\n6(3(1),()))\n", 4),  # unreachable (kept): a warning, below
        ("Goals(0,0)\nTerminals(1)\nRules(5(0(1),()))", 1),
        ("Goals(0)\nTerminals(1)\nRules(5(0(" + "9" * 5000 + "),()))", 3),
        ("Goals(0)\nTerminals(1)\nNonTerminals(7)\nRules(5(0(1),()))", 3),  # 7 has no rule (kept: no pruning)
    ],
)
def test_integer_format_errors_name_the_file_and_line(text: str, line: int | None) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            loads_parc_pr(text, source="lib.txt", prune_unreachable=False)
        except PlanLibraryError as e:
            assert line is not None
            assert str(e).startswith(f"lib.txt:{line}: "), str(e)
            return
    messages = [str(w.message) for w in caught]
    assert all(re.match(r"lib\.txt:\d+: ", m) for m in messages), messages
    if line is not None:
        assert any(m.startswith(f"lib.txt:{line}: ") for m in messages)


# -- recursion -------------------------------------------------------------------------------------------
def test_recursion_errors_name_the_cycle() -> None:
    msg = _err("terminals: [a]\ngoals: [G]\nrules:\n  G: H, a\n  H: G\n")
    assert msg.startswith("lib.yaml:4: rules: recursion with no way out: 'G' -> 'H' -> 'G'")
    msg = _err(
        "terminals: [a]\ngoals: [G]\nrules:\n  G:\n    - {body: 'a, G', probability: 1}\n    - {body: a, probability: 0}\n"
    )
    assert msg.startswith("lib.yaml:4: rules: recursion whose way out has probability 0: 'G' -> 'G'")


def test_recursion_with_a_way_out_validates() -> None:
    for body in ('["G, a", b]', '["a, G", b]', '["<G, a>", b]', "[H, b]\n  H: G, a"):
        lib = loads_library(f"terminals: [a, b]\ngoals: [G]\nrules:\n  G: {body}\n")
        assert lib.is_recursive and "G" in lib.recursive_symbols


def test_growing_recursion_warns() -> None:
    text = "terminals: [a]\ngoals: [G]\nrules:\n  G:\n    - {body: 'G, G', probability: 0.7}\n    - {body: a, probability: 0.3}\n"
    with pytest.warns(
        PlanLibraryWarning, match=r"^lib\.yaml:4: rules: recursion through 'G' expands on average into 1\.4"
    ):
        loads_library(text, source="lib.yaml")


# -- fuzz: a seeded mutator over real library files ------------------------------------------------------
_SNIPPETS = [
    b"&a ",
    b"*a",
    b"!!int ",
    b"!!str ",
    b"!!python/object:os.system ",
    b'"\\ud800"',
    b"9" * 4400,
    b"[" * 80,
    b"{" * 80,
    b"\xff",
    b"\xc3",
    b"\x00",
    b"<",
    b">",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
    b": ",
    b"\n  ",
    b"- ",
    b"? ",
    b"#",
    b"'",
    b'"',
    b"|",
    b"order: [[0, 1]]",
    b"probability: -1",
    b"G",
    b"Hold(",
    b")",
    b"+",
    b"*",
    b"?",
    b"{2,3}",
    b"\t",
    b"goal_prior: {G: 1}",
    b"distractors: [z]",
    b"mode: other",
    b"after_end: 2",
]


def _mutate(data: bytes, rng: np.random.Generator) -> bytes:
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        pos = int(rng.integers(0, len(b) + 1))
        kind = int(rng.integers(0, 4))
        if kind == 0 and b:
            del b[pos : pos + int(rng.integers(1, 12))]
        elif kind == 1:
            b[pos:pos] = _SNIPPETS[int(rng.integers(0, len(_SNIPPETS)))]
        elif kind == 2 and b:
            b[min(pos, len(b) - 1)] = int(rng.integers(0, 256))
        else:
            lines = bytes(b).split(b"\n")
            k = int(rng.integers(0, len(lines)))
            lines.insert(int(rng.integers(0, len(lines) + 1)), lines[k])
            b = bytearray(b"\n".join(lines))
    return bytes(b)


def _seeds() -> list[tuple[str, bytes]]:
    corpus = resources.files("parc.corpus")
    docs = Path(__file__).resolve().parents[2] / "docs" / "plan-library-format.md"
    block = docs.read_text(encoding="utf-8").split("```yaml\n", 1)[1].split("```", 1)[0]
    return [
        ("yaml", corpus.joinpath("teadomain.yaml").read_bytes()),
        ("yaml", corpus.joinpath("kitchen-coco.yaml").read_bytes()),
        ("yaml", block.encode()),
        ("txt", shared_data("plan-libraries", "parc-pr", "bibliotheque_plan.txt").read_bytes()),
    ]


def test_fuzzed_libraries_fail_with_a_location_or_load(tmp_path: Path) -> None:
    """Seeded and bounded (at most 600 files or 40 s of CPU time, so that the count does not fall with the load):
    every outcome is a library or a located PlanLibraryError."""
    rng = np.random.default_rng(20261215)
    seeds = _seeds()
    deadline = time.process_time() + 40
    tried = failed = 0
    while tried < 600 and time.process_time() < deadline:
        suffix, data = seeds[tried % len(seeds)]
        path = tmp_path / f"m{tried}.{suffix}"
        path.write_bytes(_mutate(data, rng))
        tried += 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PlanLibraryWarning)
            try:
                load_library(path)
            except PlanLibraryError as e:
                failed += 1
                assert re.match(re.escape(str(path)) + r":\d+(:\d+)?: \S", str(e)), (path.read_bytes()[:2000], str(e))
    assert tried >= 100 and 0 < failed < tried


def test_fuzzed_configs_fail_with_a_location_or_load() -> None:
    rng = np.random.default_rng(7)
    base = dump_config(PipelineConfig()).encode()
    for k in range(300):
        text = _mutate(base, rng).decode("utf-8", errors="replace")
        try:
            loads_config(text, source="c.yaml")
        except ConfigError as e:
            assert str(e).startswith("c.yaml"), str(e)
        except ParcError as e:  # pragma: no cover - shows the input that escaped
            pytest.fail(f"input {k}: {type(e).__name__}: {e}")
