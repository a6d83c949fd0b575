"""Grammar-aware fuzzing of the ``parc`` command line (issue 22): Hypothesis builds inputs from PARC's grammars.

Where ``benchmarks/fuzz_cli.py`` mutates shipped files, this campaign *builds* its inputs with Hypothesis
strategies from the formats' grammars, including the corners an independent campaign broke on PARC 0.2:

========================  ==================================================================================
family                    what is built (and the oracle beyond "exit 0, or exit 2 with a location, in time")
========================  ==================================================================================
``grammar``               libraries in the full rule-body notation (sequences, ``< >``, ``( )``, ``[ ]``,
                          ``+ * ? {m,n}``, recursion, names with spaces and parentheses), run through
                          ``library validate``, ``recognize`` (a trace drawn from the terminals), ``library
                          sample`` and ``sim``
``dup_names``             keys equal once stripped (``{G: 1, "G ": 0}``) in goals, goal_prior, rules, confusion,
                          extraneous_distribution, noise.actions: must be refused (exit 2)
``one_action_noise``      ``mislabeled > 0`` on a one-action library: must be refused
``huge_numbers``          priors / OR probabilities / weights near 1.8e308: ``library sample`` must draw every
                          goal of equal prior
``line_ends``             traces with LF, CR LF and lone CR line ends: ``recognize --json`` must print one line
                          per symbol
``deep_bodies``           bodies nested 30-600 levels with ``( ) < > [ ]``
``encodings``             ``recognize --encoding`` with every kind of codec (punycode, idna, utf-7, …) on
                          random bytes
``images``                image folders whose PNG / JPEG headers claim up to 65535×65535 pixels (``parc run``)
``sidecars``              ``run.mcap.parc.yaml`` sidecars nested deep, with 5,000-digit integers, aliases, bad
                          bytes, beside a real bag (``parc run``)
``self_repetition``       a goal inside a repetition or any-order group of its own body (``G0{1,3}``)
``expansion``             nested repetitions (``((a{20}){20}){20}``) and long comma lists
``aliases``               one anchor (a body, a name, a label) aliased thousands of times
``wide``                  any-order bodies of 500-6,000 items; 10^4-10^5 terminals with and without noise
``mutation``              byte-level mutations of valid built libraries and traces
========================  ==================================================================================

Each case runs in a forked worker under an address-space limit (``resource.setrlimit``); a case fails when it
exits 1, shows a traceback, uses more than ``--timeout`` (10) CPU seconds (``slow``; CPU time because the machine
is shared: its wall time is measured and tallied beside, ``>10s wall``), runs past ``--kill-after`` (60) wall
seconds (``hang``: the worker is killed), dies (memory), exits 2 without a location, or breaks its family's
oracle. Run::

    python benchmarks/fuzz_grammar.py --cases 10000            # the campaign of docs/benchmarks.md
    PYTHONPATH=/tmp/wt-old/src python benchmarks/fuzz_grammar.py --cases 600   # the same against PARC 0.2

``tests/test_fuzz_grammar.py`` runs the same strategies with a small budget in the test suite.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import io
import json
import os
import resource
import shutil
import struct
import sys
import tempfile
import time
import warnings
import zlib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]


def _load_fuzz_cli() -> Any:
    spec = importlib.util.spec_from_file_location("parc_fuzz_cli", ROOT / "benchmarks" / "fuzz_cli.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


fuzz_cli = _load_fuzz_cli()


@dataclass
class Case:
    """A command line (``{d}``: the case's folder), its files and standard input, and its family's oracle."""

    family: str
    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    stdin: bytes = b""
    oracle: str = ""  # "refuse", "lines=N", "goals=G,H" or ""

    def materialise(self, d: Path) -> list[str]:
        for name, data in self.files.items():
            p = d / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        return [a.replace("{d}", str(d)) for a in self.argv]


@dataclass
class Outcome:
    code: int | None
    stdout: str
    stderr: str
    seconds: float
    escaped: str = ""
    cpu: float = 0.0  # the case's CPU time (user + system, its child processes included), beside ``seconds`` (wall)


def _cpu_now() -> float:
    self_, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return self_.ru_utime + self_.ru_stime + kids.ru_utime + kids.ru_stime


def _proc_cpu(pid: int) -> float:
    """CPU seconds (user + system) a live process has used so far, from ``/proc`` (0 where unreadable)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return 0.0


# -- strategies ---------------------------------------------------------------------------------------
_IDENT = st.from_regex(r"\A[A-Za-z][A-Za-z0-9_]{0,5}\Z")
TERMINAL = st.one_of(
    _IDENT,
    st.builds(lambda a, b: f"{a}({b})", _IDENT, _IDENT),
    st.builds(lambda a, b, c: f"{a}({b}, {c})", _IDENT, _IDENT, _IDENT),
    st.builds(lambda a, b: f"{a} {b}", _IDENT, _IDENT),  # a name with a space inside
)
SUFFIX = st.sampled_from(["+", "*", "?", "{2}", "{1,3}", "{0,2}", "{3,5}", "{20}", "{1,20}"])


def q(text: str) -> str:
    """A YAML double-quoted scalar (JSON strings are YAML)."""
    return json.dumps(text, ensure_ascii=False)


def bodies(symbols: list[str]) -> st.SearchStrategy[str]:
    """Rule bodies in the full notation over ``symbols``."""
    leaf = st.sampled_from(symbols)

    def extend(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        items = st.lists(inner, min_size=1, max_size=4)
        return st.one_of(
            items.map(lambda xs: "(" + ", ".join(xs) + ")"),
            items.map(lambda xs: "<" + ", ".join(xs) + ">"),
            inner.map(lambda x: "[" + x + "]"),
            st.tuples(items, SUFFIX).map(lambda t: "(" + ", ".join(t[0]) + ")" + t[1]),
            st.tuples(leaf, SUFFIX).map(lambda t: t[0] + t[1]),
        )

    part = st.recursive(leaf, extend, max_leaves=10)
    # one required item first (a body whose items are all optional is refused, rightly): more bodies get through
    return st.tuples(leaf, st.lists(part, max_size=3)).map(lambda t: ", ".join([t[0], *t[1]]))


@st.composite
def grammar_library(draw: st.DrawFn, recursive: bool = True) -> tuple[str, list[str], list[str]]:
    """``(YAML text, terminals, goals)`` of a library built from the grammar."""
    terms = draw(st.lists(TERMINAL, min_size=1, max_size=6, unique_by=lambda s: s.strip()))
    n_goals = draw(st.integers(1, 3))
    goals = [f"G{k}" for k in range(n_goals)]
    subs = [f"S{k}" for k in range(draw(st.integers(0, 2)))]
    lines = ["terminals: [" + ", ".join(q(t) for t in terms) + "]"]
    if draw(st.booleans()):
        prior = st.one_of(st.integers(0, 5), st.floats(0, 1e308, allow_nan=False), st.just(1.7e308))
        lines.append("goals: {" + ", ".join(f"{g}: {_num(draw(prior))}" for g in goals) + "}")
    else:
        lines.append("goals: [" + ", ".join(goals) + "]")
    lines.append("rules:")
    for nt in goals + subs:
        pool = terms + (subs if nt in goals else []) + ([nt] + goals if recursive and draw(st.integers(0, 2)) == 0 else [])
        alts = draw(st.lists(bodies(pool), min_size=1, max_size=3))
        if len(alts) == 1 or draw(st.booleans()):
            lines.append(f"  {nt}: [" + ", ".join(q(a) for a in alts) + ", " + q(terms[0]) + "]")
        else:
            lines.append(f"  {nt}:")
            for a in alts:
                p = draw(st.one_of(st.floats(0, 1), st.just(1.7e308), st.integers(0, 3)))
                lines.append(f"    - {{body: {q(a)}, probability: {_num(p)}}}")
    if draw(st.booleans()):
        mis = draw(st.one_of(st.just(0.0), st.floats(0, 0.5), st.just(0.95)))
        ext = draw(st.one_of(st.just(0.0), st.floats(0, 0.3)))
        lines.append(f"noise: {{mislabeled: {_num(mis)}, missing: 0.0{draw(st.integers(0, 4))}, extraneous: {_num(min(ext, 0.95 - mis))}}}")
    return "\n".join(lines) + "\n", terms, goals


def _num(x: float) -> str:
    if isinstance(x, int):
        return str(x)
    text = repr(float(x))
    if "e" in text and "." not in text.split("e")[0]:
        m, e = text.split("e")
        text = f"{m}.0e{e}"
    return text.replace("e3", "e+3").replace("e2", "e+2").replace("e1", "e+1")


def _trace(draw: st.DrawFn, terms: list[str], n: int = 6) -> bytes:
    syms = draw(st.lists(st.sampled_from(terms), min_size=0, max_size=n))
    return ("\n".join(syms) + "\n").encode()


@st.composite
def grammar_cases(draw: st.DrawFn) -> Case:
    text, terms, _goals = draw(grammar_library())
    cmd = draw(st.sampled_from(["validate"] * 4 + ["recognize"] * 4 + ["sample"] * 2 + ["sim"]))
    files = {"lib.yaml": text.encode()}
    if cmd == "validate":
        return Case("grammar", ["library", "validate", "{d}/lib.yaml"], files)
    if cmd == "sample":
        return Case("grammar", ["library", "sample", "{d}/lib.yaml", "-n", "5", "--seed", "1"], files)
    if cmd == "sim":
        argv = ["sim", "{d}/lib.yaml", "-o", "{d}/out", "-n", "1", "--width", "64", "--height", "48", "--fps", "5"]
        return Case("grammar", argv, files)
    return Case("grammar", ["recognize", "--json", "{d}/lib.yaml"], files, _trace(draw, terms))


@st.composite
def dup_cases(draw: st.DrawFn) -> Case:
    pad = draw(st.sampled_from([" ", "  ", "\t", " \t"]))
    where = draw(st.sampled_from(["goal_prior", "goals", "rules", "confusion", "extraneous", "actions"]))

    def twin(name: str) -> str:
        return q(draw(st.sampled_from([name + pad, pad + name, pad + name + pad])))

    head = "terminals: [a, b]\n"
    if where == "goal_prior":
        text = head + f"goals: [G, H]\ngoal_prior: {{G: 1, {twin('G')}: 0, H: 1}}\nrules:\n  G: a\n  H: b\n"
    elif where == "goals":
        text = head + f"goals: {{G: 1, {twin('G')}: 0, H: 1}}\nrules:\n  G: a\n  H: b\n"
    elif where == "rules":
        text = head + f"goals: [G]\nrules:\n  G: a\n  {twin('G')}: b\n"
    elif where == "confusion":
        text = head + f"goals: [G]\nrules:\n  G: a, b\nnoise:\n  mislabeled: 0.2\n  actions:\n    a: {{confusion: {{b: 1, {twin('b')}: 2}}}}\n"
    elif where == "extraneous":
        text = head + f"goals: [G]\nrules:\n  G: a, b\nnoise:\n  extraneous: 0.1\n  extraneous_distribution: {{a: 1, {twin('a')}: 5}}\n"
    else:
        text = head + f"goals: [G]\nrules:\n  G: a, b\nnoise:\n  actions: {{a: {{missing: 0.1}}, {twin('a')}: {{missing: 0.5}}}}\n"
    cmd = draw(st.sampled_from([["library", "validate", "{d}/lib.yaml"], ["recognize", "{d}/lib.yaml"]]))
    return Case("dup_names", cmd, {"lib.yaml": text.encode()}, b"a\n", oracle="refuse")


@st.composite
def one_action_noise_cases(draw: st.DrawFn) -> Case:
    rate = draw(st.floats(0.01, 1.0))
    name = draw(TERMINAL)
    text = f"terminals: [{q(name)}]\ngoals: [G]\nrules:\n  G: {q(name)}\nnoise: {{mislabeled: {_num(rate)}}}\n"
    return Case("one_action_noise", ["library", "validate", "{d}/lib.yaml"], {"lib.yaml": text.encode()}, oracle="refuse")


@st.composite
def huge_number_cases(draw: st.DrawFn) -> Case:
    big = draw(st.sampled_from([1.7e308, 1.0e308, 9.0e307, 1.79e308]))
    n = draw(st.integers(2, 4))
    goals = [f"G{k}" for k in range(n)]
    terms = [f"t{k}" for k in range(n)]
    where = draw(st.sampled_from(["goals", "goal_prior", "or"]))
    lines = ["terminals: [" + ", ".join(terms) + "]"]
    if where == "goals":
        lines.append("goals: {" + ", ".join(f"{g}: {_num(big)}" for g in goals) + "}")
    else:
        lines.append("goals: [" + ", ".join(goals) + "]")
        if where == "goal_prior":
            lines.append("goal_prior: {" + ", ".join(f"{g}: {_num(big)}" for g in goals) + "}")
    lines.append("rules:")
    for g, t in zip(goals, terms, strict=True):
        if where == "or":
            lines.append(f"  {g}:\n    - {{body: {t}, probability: {_num(big)}}}\n    - {{body: {terms[0]}, probability: {_num(big)}}}")
        else:
            lines.append(f"  {g}: {t}")
    files = {"lib.yaml": ("\n".join(lines) + "\n").encode()}
    if where == "or" or draw(st.booleans()):
        return Case("huge_numbers", ["recognize", "--json", "{d}/lib.yaml"], files, b"t0\nt1\n")
    return Case("huge_numbers", ["library", "sample", "{d}/lib.yaml", "-n", "300", "--seed", "2"], files,
                oracle="goals=" + ",".join(goals))


@st.composite
def line_end_cases(draw: st.DrawFn) -> Case:
    syms = draw(st.lists(st.sampled_from(["a", "b"]), min_size=1, max_size=8))
    ends = draw(st.lists(st.sampled_from(["\n", "\r\n", "\r"]), min_size=len(syms), max_size=len(syms)))
    data = "".join(s + e for s, e in zip(syms, ends, strict=True))
    if draw(st.booleans()):
        data = data.rstrip("\r\n")
    files = {"lib.yaml": b"terminals: [a, b]\ngoals: [G, H]\nrules:\n  G: a, b\n  H: [b, a]\n", "t.txt": data.encode()}
    if draw(st.booleans()):
        return Case("line_ends", ["recognize", "--json", "{d}/lib.yaml", "{d}/t.txt"], files, oracle=f"lines={len(syms)}")
    return Case("line_ends", ["recognize", "--json", "{d}/lib.yaml"], files, data.encode(), oracle=f"lines={len(syms)}")


@st.composite
def deep_cases(draw: st.DrawFn) -> Case:
    n = draw(st.integers(30, 600))
    kinds = draw(st.lists(st.sampled_from(["()", "<>", "[]"]), min_size=1, max_size=3))
    opens = "".join(kinds[k % len(kinds)][0] for k in range(n))
    closes = "".join(kinds[k % len(kinds)][1] for k in reversed(range(n)))
    body = opens + draw(st.sampled_from(["a", "a, b", "a+"])) + closes + ", b"
    text = f"terminals: [a, b]\ngoals: [G]\nrules:\n  G: {q(body)}\n"
    cmd = draw(st.sampled_from([["library", "validate"], ["recognize"], ["library", "sample", "-n", "2"]]))
    argv = [*cmd[:2], "{d}/lib.yaml", *cmd[2:]] if cmd[0] == "library" else [cmd[0], "{d}/lib.yaml"]
    return Case("deep_bodies", argv, {"lib.yaml": text.encode()}, b"a\nb\n")


@st.composite
def encoding_cases(draw: st.DrawFn) -> Case:
    enc = draw(st.sampled_from(["punycode", "idna", "utf-7", "utf-16", "utf-32", "latin-1", "cp1252", "unicode_escape",
                                "raw_unicode_escape", "utf-8-sig", "cp037", "shift_jis", "utf-16-be", "ascii"]))
    data = draw(st.one_of(st.binary(max_size=40), st.sampled_from([b"a\n", b"a\nb\n", b"\\N{x}\n", b"+\xff-\n", b"\xff\xfe"])))
    files = {"lib.yaml": b"terminals: [a, b]\ngoals: [G]\nrules:\n  G: a, b\n"}
    if draw(st.booleans()):
        files["t.txt"] = data
        return Case("encodings", ["recognize", "--encoding", enc, "{d}/lib.yaml", "{d}/t.txt"], files)
    return Case("encodings", ["recognize", "--encoding", enc, "{d}/lib.yaml"], files, data)


def _png(w: int, h: int, body: bytes = b"") -> bytes:
    def chunk(t: bytes, d: bytes) -> bytes:
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) + chunk(
        b"IDAT", zlib.compress(body or b"\0" * 64)
    ) + chunk(b"IEND", b"")


def _jpeg(w: int, h: int) -> bytes:
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, h, w, 1) + b"\x01\x11\x00"
    return b"\xff\xd8\xff\xe0" + struct.pack(">H", 16) + b"JFIF\0\x01\x01\0\0\x01\0\x01\0\0" + sof + b"\xff\xd9"


_TINY: dict[str, bytes] = {}


def _tiny_png(depth: bool) -> bytes:
    key = "d" if depth else "c"
    if key not in _TINY:
        import cv2
        import numpy as np

        img = np.zeros((24, 32), np.uint16) + 900 if depth else np.zeros((24, 32, 3), np.uint8)
        _TINY[key] = cv2.imencode(".png", img)[1].tobytes()
    return _TINY[key]


@st.composite
def image_cases(draw: st.DrawFn) -> Case:
    w = draw(st.sampled_from([0, 1, 32, 65535, 40000, 2**31 - 1]))
    h = draw(st.sampled_from([0, 1, 24, 65535, 50000]))
    kind = draw(st.sampled_from(["png", "jpg"]))
    bad = _png(w, h) if kind == "png" else _jpeg(min(w, 65535), h)  # JPEG sizes are 16-bit
    files = {}
    for k in range(2):
        files[f"imgs/color_{k:06d}.{kind if k == 1 else 'png'}"] = bad if k == 1 else _tiny_png(False)
        files[f"imgs/depth_{k:06d}.png"] = _png(w, h) if draw(st.booleans()) and k == 0 else _tiny_png(True)
    argv = ["run", "--source", "{d}/imgs", "--library", "teadomain", "--max-frames", "2", "--no-live", "--detector", "marker"]
    return Case("images", argv, files)


_BAG: dict[str, bytes] = {}


def _bag() -> bytes:
    """A small real bag written by ``parc sim`` once per process (for sidecar cases)."""
    if "b" not in _BAG:
        from parc.cli import main

        d = Path(tempfile.mkdtemp(prefix="parc-fuzz-bag-"))
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            main(["sim", "teadomain", "-o", str(d / "run.mcap"), "-n", "1", "--width", "64", "--height", "48", "--fps", "3"])
        _BAG["b"] = (d / "run.mcap").read_bytes() if (d / "run.mcap").exists() else b""
        shutil.rmtree(d, ignore_errors=True)
    return _BAG["b"]


@st.composite
def sidecar_cases(draw: st.DrawFn) -> Case:
    kind = draw(st.sampled_from(["deep", "digits", "alias", "bytes", "laughs", "types"]))
    n = draw(st.integers(70, 100_000))
    text = {
        "deep": "parc_recording: 1\ndetector: " + "[" * n + "]" * n + "\n",
        "digits": "parc_recording: 1\ndetector: {name: marker, settings: {x: " + "7" * draw(st.integers(4301, 6000)) + "}}\n",
        "alias": "parc_recording: 1\ndetector: &a {name: marker, settings: *a}\n",
        "bytes": "parc_recording: 1\ndetector: \udcff\n",
        "laughs": fuzz_cli.billion_laughs(b"parc_recording: 1\nx: &l0 [a, a, a, a, a, a, a, a, a, a]\n").decode(),
        "types": "parc_recording: 1\ndetector: {name: marker, settings: [1, 2]}\n",
    }[kind]
    files = {"run.mcap": _bag(), "run.mcap.parc.yaml": text.encode("utf-8", "surrogateescape")}
    return Case("sidecars", ["run", "--source", "{d}/run.mcap", "--max-frames", "2", "--no-live"], files)


@st.composite
def self_repetition_cases(draw: st.DrawFn) -> Case:
    g = "G0"
    inner = draw(st.sampled_from([f"{g}{{1,3}}", f"(({g}{{2}})+)", f"({g}+, a)", f"<{g}, a>*", f"(({g}{{1,3}}), G1?)",
                                  f"<{g}*, b>", f"({g}, {g})", f"[{g}], a"]))
    exit_ = draw(st.sampled_from(["a", "b", "a, b"]))
    bodies_ = [inner] + ([exit_] if draw(st.integers(0, 5)) else [])
    text = ("terminals: [a, b]\ngoals: [G0, G1]\nrules:\n  G0: [" + ", ".join(q(b) for b in bodies_) + "]\n  G1: b\n")
    cmd = draw(st.sampled_from([["recognize", "{d}/lib.yaml"], ["library", "validate", "{d}/lib.yaml"],
                                ["library", "sample", "{d}/lib.yaml", "-n", "3"]]))
    return Case("self_repetition", cmd, {"lib.yaml": text.encode()}, b"a\nb\na\nb\na\n")


@st.composite
def expansion_cases(draw: st.DrawFn) -> Case:
    if draw(st.booleans()):
        body = "a"
        for _ in range(draw(st.integers(2, 4))):
            body = f"({body}){{{draw(st.integers(5, 20))}}}"
    else:
        body = ", ".join(["a", "b"] * draw(st.integers(500, 20_000)))
    text = f"terminals: [a, b]\ngoals: [G]\nrules:\n  G: {q(body)}\n"
    cmd = draw(st.sampled_from([["library", "validate", "{d}/lib.yaml"], ["recognize", "{d}/lib.yaml"],
                                ["sim", "{d}/lib.yaml", "-o", "{d}/out", "-n", "1", "--width", "64", "--height", "48"]]))
    return Case("expansion", cmd, {"lib.yaml": text.encode()}, b"a\nb\n")


@st.composite
def alias_cases(draw: st.DrawFn) -> Case:
    kind = draw(st.sampled_from(["body", "name", "label"]))
    n = draw(st.integers(1000, 50_000))
    if kind == "body":
        body = ", ".join(["a"] * draw(st.integers(100, 700)))
        text = f"terminals: [a]\ngoals: [R0]\nrules:\n  R0: &b {q(body)}\n" + "".join(f"  R{k}: *b\n" for k in range(1, n))
    elif kind == "name":
        text = "terminals: [&n " + "x" * draw(st.integers(10_000, 100_000)) + "]\ngoals: [G]\nrules:\n  G: {body: *n}\n"
        text += "".join(f"  G{k}: {{body: *n}}\n" for k in range(min(n, 5000)))
    else:
        text = "terminals: [a, b]\ngoals: [G]\nrules:\n  G:\n    - {body: a, label: &l " + "y" * draw(st.integers(10_000, 1_000_000)) + "}\n"
        text += "    - {body: b, label: *l}\n" * min(n, 2000)
    return Case("aliases", ["library", "validate", "{d}/lib.yaml"], {"lib.yaml": text.encode()})


@st.composite
def wide_cases(draw: st.DrawFn) -> Case:
    if draw(st.booleans()):
        n = draw(st.integers(500, 6000))
        ts = [f"t{k}" for k in range(n)]
        text = "terminals: [" + ", ".join(ts) + "]\ngoals: [G]\nrules:\n  G: \"<" + ", ".join(ts) + ">\"\n"
        trace = b"t0\nt1\n"
    else:
        n = draw(st.sampled_from([10_000, 30_000, 100_000]))
        ts = [f"t{k}" for k in range(n)]
        noise = draw(st.sampled_from(["", "noise: {mislabeled: 0.1}\n", "noise: {extraneous: 0.1}\n"]))
        text = "terminals: [" + ", ".join(ts) + "]\ngoals: [G, H]\nrules:\n  G: t0, t1\n  H: t2, t3\n" + noise
        trace = b"t0\nt1\n"
    cmd = draw(st.sampled_from([["recognize", "{d}/lib.yaml"], ["library", "sample", "{d}/lib.yaml", "-n", "2"],
                                ["library", "validate", "{d}/lib.yaml"]]))
    return Case("wide", cmd, {"lib.yaml": text.encode()}, trace)


@st.composite
def mutation_cases(draw: st.DrawFn) -> Case:
    text, terms, _ = draw(grammar_library(recursive=False))
    data = bytearray(text.encode())
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "dup"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip" and data:
            data[i] = draw(st.integers(0, 255))
        elif op == "insert":
            data[i:i] = draw(st.sampled_from(fuzz_cli.SNIPPETS + [b"\r", b"\x00", b"  ", b"{20}", b"(", b"<"]))
        elif op == "delete":
            del data[i : i + draw(st.integers(1, 20))]
        else:
            data[i:i] = data[i : i + draw(st.integers(1, 200))] * draw(st.integers(1, 50))
    trace = _trace(draw, terms).replace(b"\n", draw(st.sampled_from([b"\n", b"\r", b"\r\n"])))
    cmd = draw(st.sampled_from([["library", "validate", "{d}/lib.yaml"], ["recognize", "{d}/lib.yaml"],
                                ["library", "sample", "{d}/lib.yaml", "-n", "3"]]))
    return Case("mutation", cmd, {"lib.yaml": bytes(data)}, trace)


FAMILIES: dict[str, Callable[[], st.SearchStrategy[Case]]] = {
    "grammar": grammar_cases,
    "dup_names": dup_cases,
    "one_action_noise": one_action_noise_cases,
    "huge_numbers": huge_number_cases,
    "line_ends": line_end_cases,
    "deep_bodies": deep_cases,
    "encodings": encoding_cases,
    "images": image_cases,
    "sidecars": sidecar_cases,
    "self_repetition": self_repetition_cases,
    "expansion": expansion_cases,
    "aliases": alias_cases,
    "wide": wide_cases,
    "mutation": mutation_cases,
}
#: Share of the campaign per family (the expensive ones, which run the pipeline, get fewer cases).
WEIGHTS = {"grammar": 34, "mutation": 18, "dup_names": 6, "one_action_noise": 3, "huge_numbers": 6, "line_ends": 6,
           "deep_bodies": 6, "encodings": 6, "images": 1.5, "sidecars": 1.5, "self_repetition": 5, "expansion": 3,
           "aliases": 2, "wide": 2}


# -- running and judging -----------------------------------------------------------------------------
def run_in_process(case: Case, d: Path) -> Outcome:
    from parc.cli import main

    argv = case.materialise(d)
    out, err = io.StringIO(), io.StringIO()
    stdin = io.TextIOWrapper(io.BytesIO(case.stdin), encoding="utf-8", errors="strict")
    escaped = ""
    t0, c0 = time.monotonic(), _cpu_now()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), fuzz_cli._stdin(stdin), warnings.catch_warnings():
        try:
            code: int | None = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except BaseException as exc:
            code, escaped = None, f"{type(exc).__name__}: {exc}"
    return Outcome(code, out.getvalue(), err.getvalue(), time.monotonic() - t0, escaped, _cpu_now() - c0)


def _record_type(line: str) -> str | None:
    """The ``type`` of one JSON record printed by ``--json`` (``belief`` for a record without one, as 0.2
    printed them), None for a line that is not a JSON object."""
    try:
        rec = json.loads(line)
    except ValueError:
        return None
    return str(rec.get("type", "belief")) if isinstance(rec, dict) else None


def problem(case: Case, out: Outcome, d: Path, limit: float = 10.0) -> str | None:
    """None when the outcome keeps every promise; else what went wrong (the family's oracle included).

    A case that ended but used more than ``limit`` CPU seconds is ``slow (CPU ...)``: the target is judged on CPU
    time, which the load of a shared machine does not inflate; wall time over ``limit`` is tallied apart."""
    if out.code is not None and out.cpu > limit:
        return f"slow (CPU {out.cpu:.1f} s > {limit:g} s; wall {out.seconds:.1f} s)"
    generic = fuzz_cli.problem(fuzz_cli.Outcome(out.code, out.stderr, out.seconds, out.escaped), d)
    if generic is not None:
        return generic
    if case.oracle == "refuse" and out.code == 0:
        return "wrong answer (accepted an input that must be refused)"
    if case.oracle.startswith("lines=") and out.code == 0:
        want = int(case.oracle.split("=")[1])
        # one belief record per observed symbol (PARC 0.2 printed bare belief lines with no "type")
        got = sum(_record_type(ln) == "belief" for ln in out.stdout.splitlines() if ln.strip())
        if got != want:
            return f"wrong answer ({got} observations for {want} symbols)"
    if case.oracle.startswith("goals=") and out.code == 0:
        want = set(case.oracle.split("=")[1].split(","))
        got = {json.loads(ln).get("goal") for ln in out.stdout.splitlines() if ln.startswith("{")}
        if got != want:
            return f"wrong answer (sampled goals {sorted(got)} of {sorted(want)} with equal priors)"
    return None


def _worker(conn: Any, root: str, mem_bytes: int, limit: float = 10.0) -> None:
    sys.setrecursionlimit(1000)  # Python's default: a worker forked inside Hypothesis would inherit its higher limit
    if mem_bytes:
        resource.setrlimit(resource.RLIMIT_AS, (mem_bytes, mem_bytes))
    while True:
        msg = conn.recv()
        if msg is None:
            return
        k, case = msg
        d = Path(root) / f"c{k}"
        d.mkdir()
        out = run_in_process(case, d)
        conn.send((k, out, problem(case, out, d, limit)))
        shutil.rmtree(d, ignore_errors=True)


class Pool(fuzz_cli.Pool):
    """fuzz_cli's forked worker, running this campaign's cases; the root is cleaned when a worker is replaced.

    ``timeout`` is the limit of the target (10 s), judged on each case's CPU time; a worker is killed only after
    ``kill_after`` s of wall time (a hang), so that a case slowed by the machine's load is measured, not killed."""

    died = "crash (worker died: memory?)"

    def __init__(self, root: Path, timeout: float, mem_bytes: int, kill_after: float | None = None) -> None:
        self.kill_after = kill_after if kill_after is not None else 6 * timeout
        super().__init__(root, timeout, mem_bytes)

    def _target(self) -> Callable[[Any, str, int], None]:
        return lambda conn, root, mem: _worker(conn, root, mem, self.timeout)

    def _failed(self, reason: str) -> Outcome:
        return Outcome(None, "", "", self.kill_after, reason, self._cpu_at_kill)

    def _wait_s(self) -> float:
        return self.kill_after

    def _case_started(self) -> None:
        self._cpu_at_kill = 0.0
        self._cpu_at_start = _proc_cpu(self.proc.pid)

    def _hang(self) -> str:
        self._cpu_at_kill = _proc_cpu(self.proc.pid) - self._cpu_at_start
        return f"hang (> {self.kill_after:g} s wall, CPU {self._cpu_at_kill:.1f} s)"

    def _reset(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)
        self.root.mkdir(parents=True, exist_ok=True)


def campaign(
    n_cases: int, *, seed: int, timeout: float, mem_gb: float, families: list[str], show: int, keep: Path | None,
    kill_after: float | None = None,
) -> int:
    from hypothesis import seed as hseed

    from parc.cli import build_parser

    build_parser()
    if "sidecars" in families:
        _bag()
    if "images" in families:
        _tiny_png(False), _tiny_png(True)
    root = Path(tempfile.mkdtemp(prefix="parc-fuzzg-"))
    pool = Pool(root, timeout, int(mem_gb * 1024**3), kill_after)
    tally: dict[str, Counter[str]] = {f: Counter() for f in families}
    failures: list[tuple[Case, Outcome, str]] = []
    total = sum(WEIGHTS[f] for f in families)
    t0 = time.monotonic()
    k = [0]
    loads: list[float] = []
    try:
        for fam in families:
            n = max(1, round(n_cases * WEIGHTS[fam] / total))

            @hseed(seed)
            @settings(max_examples=n, database=None, deadline=None, phases=[Phase.generate],
                      suppress_health_check=list(HealthCheck))
            @given(FAMILIES[fam]())
            def one(case: Case) -> None:
                out, prob = pool.run(k[0], case)
                k[0] += 1
                if k[0] % 100 == 0:  # a running tally, so that a campaign cut short still reports
                    _table(tally, time.monotonic() - t0, k[0], sys.stderr, timeout, loads)
                tally[case.family]["cases"] += 1
                tally[case.family][f"exit {out.code}"] += 1
                tally[case.family]["over cpu"] += out.cpu > timeout
                tally[case.family]["over wall"] += out.seconds > timeout
                loads.append(os.getloadavg()[0])
                if prob is not None:
                    key = prob.split(" (")[0]
                    tally[case.family][key] += 1
                    failures.append((case, out, prob))
                    if keep is not None:
                        dest = keep / f"{case.family}-{k[0]}"
                        dest.mkdir(parents=True, exist_ok=True)
                        case.materialise(dest)
                        (dest / "case.json").write_text(json.dumps({"argv": case.argv, "problem": prob,
                                                                     "stdin": case.stdin.decode("latin-1"),
                                                                     "stderr": out.stderr[-3000:]}) + "\n")

            one()
            print(f"[{fam}: {tally[fam]['cases']} cases, {time.monotonic() - t0:.0f} s]", file=sys.stderr, flush=True)
    finally:
        pool.close()
        shutil.rmtree(root, ignore_errors=True)
    wall = time.monotonic() - t0
    print(f"fuzz_grammar: seed {seed}, limit {timeout:g} s (CPU), killed after {pool.kill_after:g} s wall, "
          f"memory {mem_gb:g} GB")
    _table(tally, wall, k[0], sys.stdout, timeout, loads)
    for case, out, prob in failures[:show]:
        print(f"\n--- {case.family}: {prob}: parc {' '.join(a[:60] for a in case.argv)}")
        print("    " + "\n    ".join((out.stderr.strip().splitlines() or [""])[-3:])[:800])
    return 1 if failures else 0


def _table(tally: dict[str, Counter[str]], wall: float, n: int, out: Any, limit: float = 10.0,
           loads: list[float] | None = None) -> None:
    """Counts per family: ``slow`` = ended over ``limit`` CPU seconds, ``hangs`` = killed; ``>cpu`` / ``>wall``
    count every case over ``limit`` CPU / wall seconds (hangs included), so the machine's load shows apart."""
    ls = sorted(loads or [0.0])
    print(f"fuzz_grammar: {n} cases in {wall:.0f} s; load average (1 min) median {ls[len(ls) // 2]:.1f}, "
          f"max {ls[-1]:.1f}", file=out)
    print(f"{'family':<17} {'cases':>6} {'exit 0':>7} {'exit 2':>7} {'internal':>9} {'wrong':>6} {'crash':>6} "
          f"{'hangs':>6} {'slow':>5} {'other':>6} {f'>{limit:g}s cpu':>10} {f'>{limit:g}s wall':>11}", file=out)
    found = 0
    total: Counter[str] = Counter()
    for fam, c in tally.items():
        total.update(c)
        bad = sum(v for key, v in c.items() if key not in ("cases", "over cpu", "over wall") and not key.startswith("exit "))
        found += bad > 0
        other = bad - c["internal error"] - c["hang"] - c["crash"] - c["wrong answer"] - c["slow"]
        print(f"{fam:<17} {c['cases']:>6} {c['exit 0']:>7} {c['exit 2']:>7} {c['internal error']:>9} {c['wrong answer']:>6} "
              f"{c['crash']:>6} {c['hang']:>6} {c['slow']:>5} {other:>6} {c['over cpu']:>10} {c['over wall']:>11}", file=out)
    c = total
    print(f"{'all':<17} {c['cases']:>6} {c['exit 0']:>7} {c['exit 2']:>7} {c['internal error']:>9} {c['wrong answer']:>6} "
          f"{c['crash']:>6} {c['hang']:>6} {c['slow']:>5} {'':>6} {c['over cpu']:>10} {c['over wall']:>11}", file=out)
    print(f"families with a failure: {found} of {len(tally)}", file=out, flush=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--cases", type=int, default=10_000, help="cases in all, shared by the families (10,000)")
    p.add_argument("--families", default=",".join(FAMILIES), help="comma-separated families (all)")
    p.add_argument("--seed", type=int, default=22)
    p.add_argument("--timeout", type=float, default=10.0,
                   help="CPU seconds per case over which it is slow, a failure (10); wall time over it is tallied apart")
    p.add_argument("--kill-after", type=float, default=60.0, help="wall seconds after which a case is a hang (60)")
    p.add_argument("--mem-gb", type=float, default=2.0, help="address-space limit of the worker (2 GB)")
    p.add_argument("--show", type=int, default=40)
    p.add_argument("--keep", type=Path, help="write each failing case's inputs under this folder")
    a = p.parse_args()
    fams = [f for f in a.families.split(",") if f]
    unknown = [f for f in fams if f not in FAMILIES]
    if unknown:
        p.error(f"unknown families: {', '.join(unknown)} (expected some of {', '.join(FAMILIES)})")
    os.environ.setdefault("PARC_MAX_INPUT_BYTES", "8M")
    return campaign(a.cases, seed=a.seed, timeout=a.timeout, mem_gb=a.mem_gb, families=fams, show=a.show, keep=a.keep,
                    kill_after=a.kill_after)


if __name__ == "__main__":
    sys.exit(main())
