"""Fuzzing campaign over the ``parc`` command line (issue 14): hostile inputs end in exit 0 or exit 2 with a location.

Each case is a command line of the real entry point :func:`parc.cli.main`, run in-process in a worker
process (forked once, reused; killed and replaced when a case runs past ``--timeout`` seconds, which is
counted as a hang), over:

- ``library``: mutated plan libraries (the shipped YAML libraries, the format page's example, a PARC-PR
  ``.txt`` file) fed to ``library validate/show/sample/convert/draw`` and ``recognize``;
- ``stream``: garbage observation streams (random bytes, mutated plain and JSON lines traces from the
  sampler, deep nesting, 4,301-digit integers, NaN, lone surrogates, UTF-16, NUL bytes, long lines) on
  standard input or in a file, to ``recognize`` with random options (``--json``, ``--exact``, ``--encoding``…);
- ``config``: mutated pipeline configurations (``run --config F --save-config OUT``);
- ``option``: hostile option values (``-1``, ``nan``, ``inf``, 5,000 digits, ``1e309``…) for every numeric
  option of ``recognize``, ``library sample/generate`` and ``run``;
- ``folder``: image folders with a mutated ``intrinsics.json`` / ``timestamps.txt`` (or a damaged frame)
  read by ``run --source DIR --max-frames 2``;
- ``mapping``: mutated class → action mapping files (``--map-file``; alias bombs among them);
- ``uri``: hostile query values in ``--source sim://…?…`` and ``DIR?fps=…``;
- ``setting``: hostile ``--detector-setting KEY=VALUE`` values for the marker detector;
- ``labelled``: mutated labelled traces (plain, CSV, JSON lines) for ``parc eval`` and ``parc library fit``.

A case fails when it exits 1 (internal error), shows a traceback, lets an exception escape ``main``, runs
past the timeout (hang), or exits 2 with an error that names no location (no input path, ``<stdin>``,
``<stdout>`` or option). Run::

    python benchmarks/fuzz_cli.py   # 2,000 libraries, 1,000 streams, and 1,500 cases of the other kinds

and it prints the counts per kind and each failing case (``--show N``); ``--keep DIR`` keeps the failing
inputs. ``tests/cli/test_cli_fuzz.py`` runs a small bounded slice of the same generators in the suite.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import multiprocessing as mp
import os
import re
import resource
import shutil
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# -- cases --------------------------------------------------------------------------------------------


@dataclass
class Case:
    """A command line (``{d}`` stands for the case's folder), the files it needs and its standard input."""

    kind: str
    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    stdin: bytes = b""

    def materialise(self, d: Path) -> list[str]:
        for name, data in self.files.items():
            p = d / name
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        return [a.replace("{d}", str(d)) for a in self.argv]


@dataclass
class Outcome:
    code: int | None  # None: an exception escaped main
    stderr: str
    seconds: float
    escaped: str = ""


SNIPPETS = [
    b"&a ", b"*a", b"!!int ", b"!!float ", b"!!str ", b"!!binary ", b"!!python/object:os.system ",
    b'"\\ud800"', b'"\\udfff x"', b"9" * 4400, b"-" + b"9" * 4400, b"1e999", b".nan", b"-.inf", b"NaN",
    b"[" * 80, b"{" * 80, b"[" * 3000, b"\xff", b"\xc3", b"\xed\xa0\x80", b"\x00", b"\x1b[2J", b"\xef\xbb\xbf",
    b"<", b">", b"[", b"]", b"{", b"}", b",", b": ", b"\n  ", b"\n    - ", b"- ", b"? ", b"#", b"'", b'"',
    b"|", b">-", b"\t", b"\r\n", b"~", b"null", b"true", b"order: [[0, 1]]", b"order: [[0, 0]]",
    b"probability: -1", b"probability: 1e400", b"probability: .nan", b"goal_prior: {G: 1}",
    b"distractors: [z]", b"mode: other", b"after_end: 2", b"G", b"Hold(", b")", b"+", b"*", b"?",
    b"{2,3}", b"{0,99999999}", b"x" * 5000, b"%YAML 1.1\n---\n", b"\n---\n", b"\n...\n",
]


def mutate(data: bytes, rng: np.random.Generator, snippets: list[bytes] = SNIPPETS) -> bytes:
    """1-3 random edits: delete a run, insert a snippet, flip a byte, duplicate or swap a line."""
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        pos = int(rng.integers(0, len(b) + 1))
        kind = int(rng.integers(0, 5))
        if kind == 0 and b:
            del b[pos : pos + int(rng.integers(1, 16))]
        elif kind == 1:
            b[pos:pos] = snippets[int(rng.integers(0, len(snippets)))]
        elif kind == 2 and b:
            b[min(pos, len(b) - 1)] = int(rng.integers(0, 256))
        else:
            lines = bytes(b).split(b"\n")
            i, j = (int(x) for x in rng.integers(0, len(lines), size=2))
            if kind == 3:
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            b = bytearray(b"\n".join(lines))
    return bytes(b)


_TOKEN = re.compile(rb"[A-Za-z_][\w()]*|\d+(?:\.\d+)?")
_NUMBERS = [b"0", b"0.0", b"-0.0", b"1e-300", b"1e308", b"99999", b"1.5", b".nan", b"-1", b"2", b"100000000"]


def mutate_tokens(data: bytes, rng: np.random.Generator) -> bytes:
    """1-3 token swaps (a name for another name of the file, a number for a hostile number): libraries
    that often still validate, so that the sampler, the recognizers and the simulator get to run on them."""
    for _ in range(int(rng.integers(1, 4))):
        tokens = list(_TOKEN.finditer(data))
        if not tokens:
            return data
        t = tokens[int(rng.integers(0, len(tokens)))]
        if rng.random() < 0.7:
            new = tokens[int(rng.integers(0, len(tokens)))].group()
        else:
            new = _NUMBERS[int(rng.integers(0, len(_NUMBERS)))]
        data = data[: t.start()] + new + data[t.end() :]
    return data


def library_seeds() -> list[tuple[str, bytes]]:
    corpus = resources.files("parc.corpus")
    seeds = [("yaml", corpus.joinpath(n).read_bytes()) for n in ("teadomain.yaml", "kitchen-coco.yaml")]
    docs = ROOT / "docs" / "plan-library-format.md"
    if docs.is_file():
        seeds.append(("yaml", docs.read_text(encoding="utf-8").split("```yaml\n", 1)[1].split("```", 1)[0].encode()))
    from parc.datasets import shared_data_or_none

    shared = shared_data_or_none()
    txt = shared / "plan-libraries" / "parc-pr" / "bibliotheque_plan.txt" if shared else None
    if txt is not None and txt.is_file():
        seeds.append(("txt", txt.read_bytes()))
    return seeds


def _sample_lines(n: int = 4) -> bytes:
    from parc.corpus import load_library
    from parc.synth.scenarios import sample_scenarios, scenario_to_dict

    lib = load_library("teadomain")
    scen = sample_scenarios(lib, n, seed=1)
    return b"".join(json.dumps(scenario_to_dict(s)).encode() + b"\n" for s in scen)


_LIB_COMMANDS: list[Callable[[str], list[str]]] = [
    lambda f: ["library", "validate", f],
    lambda f: ["library", "validate", "--json", f],
    lambda f: ["library", "show", f, "--json"],
    lambda f: ["library", "sample", f, "-n", "3", "--seed", "1"],
    lambda f: ["library", "convert", f, "-o", "{d}/out.yaml"],
    lambda f: ["library", "convert", f, "-o", "{d}/out.txt"],
    lambda f: ["library", "draw", f, "-o", "{d}/out.dot"],
    lambda f: ["recognize", f, "{d}/trace.txt", "--particles", "50", "--seed", "0"],
    lambda f: ["recognize", f, "{d}/trace.txt", "--exact", "--json"],
    lambda f: ["recognize", f, "{d}/trace.txt", "--particles", "30", "--sequential", "--explain"],
    lambda f: ["sim", f, "-n", "1", "--width", "64", "--height", "48", "--fps", "5", "-o", "{d}/sim"],
    lambda f: [
        "run", "--source", f"sim://{f}?n=1&width=64&height=48&fps=5", "--library", f, "--max-frames", "30",
        "--no-live", "--json",
    ],
]

TRACE = b"Hold(waterpitcher)\nHold(teakettle)\nHold(teabag)\nHold(mug)\n"


def library_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    seeds = library_seeds()
    for k in range(n):
        suffix, data = seeds[k % len(seeds)]
        argv = _LIB_COMMANDS[int(rng.integers(0, len(_LIB_COMMANDS)))](f"{{d}}/lib.{suffix}")
        mutated = mutate(data, rng) if rng.random() < 0.5 else mutate_tokens(data, rng)
        yield Case("library", argv, {f"lib.{suffix}": mutated, "trace.txt": TRACE})


_STREAM_SNIPPETS = [
    *SNIPPETS,
    b'{"goal": ' + b"[" * 5000,
    b'{"goal": "TeaMaking", "seed": ' + b"9" * 5000 + b"}",
    b'{"goal": NaN}',
    b'{"observed": ["\\ud800"]}',
    b'"observed": [' + b'"Hold(mug)", ' * 50 + b"]",
    b'"seed": -1',
    b'"index": 1e400',
    b'"noise": "other"',
    b"Hold(mug)\n" * 20,
    b"\x00" * 64,
]


def _garbage(rng: np.random.Generator, sample: bytes) -> bytes:
    pick = int(rng.integers(0, 8))
    if pick == 0:
        return rng.integers(0, 256, size=int(rng.integers(0, 3000)), dtype=np.uint8).tobytes()
    if pick == 1:
        return mutate(TRACE * int(rng.integers(1, 5)), rng, _STREAM_SNIPPETS)
    if pick == 2:
        return mutate(sample, rng, _STREAM_SNIPPETS)
    if pick == 3:
        return (TRACE.decode() * 2).encode(["utf-16", "utf-32", "latin-1", "utf-8-sig"][int(rng.integers(0, 4))])
    if pick == 4:
        return b"\n".join(_STREAM_SNIPPETS[int(i)] for i in rng.integers(0, len(_STREAM_SNIPPETS), size=5))
    if pick == 5:
        return b"Hold(" + b"m" * int(rng.integers(4000, 200_000)) + b")\n"
    if pick == 6:
        return bytes(rng.integers(32, 127, size=int(rng.integers(1, 2000)), dtype=np.uint8)).replace(b"~", b"\n")
    return mutate(mutate(sample, rng, _STREAM_SNIPPETS), rng, _STREAM_SNIPPETS)


def stream_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    sample = _sample_lines()
    for _ in range(n):
        data = _garbage(rng, sample)
        opts: list[str] = []
        for flag, p in (("--json", 0.5), ("--sequential", 0.2), ("--explain", 0.2)):
            if rng.random() < p:
                opts.append(flag)
        if rng.random() < 0.25:
            opts.append("--exact")
        else:
            opts += ["--particles", str(int(rng.integers(1, 200))), "--seed", str(int(rng.integers(0, 100)))]
            if rng.random() < 0.3:
                opts += ["--proposal", "bootstrap"]
        if rng.random() < 0.2:
            opts += ["--encoding", ["latin-1", "utf-16", "ascii", "utf-8-sig", "cp1252"][int(rng.integers(0, 5))]]
        if rng.random() < 0.5:
            yield Case("stream", ["recognize", "teadomain", *opts], stdin=data)
        else:
            yield Case("stream", ["recognize", "teadomain", "{d}/obs.txt", *opts], {"obs.txt": data})


def config_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    from parc.config import PipelineConfig, dump_config

    base = dump_config(PipelineConfig(source="sim://teadomain?n=1&width=64&height=48&fps=5", library="teadomain"))
    seeds = [base.encode(), base.replace("settings: {}", "settings: {n_particles: 100}").encode()]
    for _ in range(n):
        data = seeds[int(rng.integers(0, 2))]
        data = mutate(data, rng) if rng.random() < 0.5 else mutate_tokens(data, rng)
        if rng.random() < 0.5:
            argv = ["run", "--config", "{d}/c.yaml", "--save-config", "{d}/out.yaml", "--overwrite"]
        else:  # the pipeline is built and run for a few frames
            argv = ["run", "--config", "{d}/c.yaml", "--max-frames", "3", "--no-live"]
        yield Case("config", argv, {"c.yaml": data})


HOSTILE_NUMBERS = [
    "-1", "0", "-0", "nan", "NaN", "inf", "-inf", "1e309", "9" * 5000, "-" + "9" * 5000, "", " ", "0x10",
    "1_000", "١٢", "+5", "2**64", "18446744073709551616", "1e3", "3.5", "1" * 40, "--", "-1e-400",
]
_OPTION_COMMANDS: list[tuple[list[str], list[str]]] = [
    (["recognize", "teadomain", "{d}/trace.txt"], ["--seed", "--particles", "--top", "--budget-ms"]),
    (["library", "sample", "teadomain", "-o", "{d}/s.jsonl"], ["--seed", "-n"]),
    (
        ["library", "generate", "--actions", "4", "--goals", "2", "-o", "{d}/g.yaml"],
        ["--seed", "--depth", "--and", "--or", "--order-probability", "--goals", "--actions"],
    ),
    (
        ["run", "--source", "sim://teadomain", "--save-config", "{d}/o.yaml", "--overwrite"],
        ["--seed", "--particles", "--max-frames"],
    ),
    (
        ["sim", "teadomain", "-o", "{d}/s.mcap", "--width", "64", "--height", "48", "--fps", "5"],
        ["--start-time", "--seed", "--jpeg-quality", "--distractors", "--speed", "--egomotion", "--png-compression"],
    ),
    (
        ["eval", "teadomain", "{d}/trace.txt", "--workers", "1", "--no-plots", "-o", "{d}/ev"],
        ["--seed", "--smoothing", "--workers"],
    ),
]


def option_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    for _ in range(n):
        base, options = _OPTION_COMMANDS[int(rng.integers(0, len(_OPTION_COMMANDS)))]
        opt = options[int(rng.integers(0, len(options)))]
        value = HOSTILE_NUMBERS[int(rng.integers(0, len(HOSTILE_NUMBERS)))]
        arg = f"{opt}={value}" if opt.startswith("--") else f"{opt}{value}"
        yield Case("option", [*base, arg], {"trace.txt": TRACE})


def _tiny_frames() -> tuple[bytes, bytes]:
    import cv2

    ok1, color = cv2.imencode(".png", np.full((24, 32, 3), 120, np.uint8))
    ok2, depth = cv2.imencode(".png", np.full((24, 32), 900, np.uint16))
    assert ok1 and ok2
    return color.tobytes(), depth.tobytes()


def folder_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    color, depth = _tiny_frames()
    intr = json.dumps({"width": 32, "height": 24, "fx": 30.0, "fy": 30.0, "cx": 16.0, "cy": 12.0}).encode()
    stamps = b"0 0.000\n1 0.033\n"
    deep = b'{"width": ' + b"[" * 100_000
    for _ in range(n):
        files = {"f/color_000000.png": color, "f/depth_000000.png": depth,
                 "f/color_000001.png": color, "f/depth_000001.png": depth}
        pick = int(rng.integers(0, 4))
        files["f/intrinsics.json"] = deep if pick == 0 and rng.random() < 0.3 else mutate(intr, rng) if pick < 2 else intr
        files["f/timestamps.txt"] = mutate(stamps, rng) if pick == 2 else stamps
        if pick == 3:
            files["f/color_000001.png"] = mutate(color, rng)
        argv = ["run", "--source", "{d}/f", "--library", "teadomain", "--detector", "marker", "--max-frames", "2",
                "--no-live", "-o", "{d}/ev.jsonl"]
        yield Case("folder", argv, files)


def billion_laughs(top: bytes = b"x: &l0 [a, a, a, a, a, a, a, a, a, a]\n") -> bytes:
    """A ~500-byte YAML document whose aliases expand to 10**9 values."""
    lines = [top.rstrip(b"\n")]
    for k in range(1, 10):
        lines.append(b"l%d: &l%d [" % (k, k) + b", ".join([b"*l%d" % (k - 1)] * 10) + b"]")
    return b"\n".join(lines) + b"\n"


def _inline_laughs() -> bytes:
    parts = [b"&l0 [a, a, a, a, a, a, a, a, a, a]"]
    parts += [b"&l%d [" % k + b", ".join([b"*l%d" % (k - 1)] * 10) + b"]" for k in range(1, 9)]
    return b"actions: {cup: Hold(mug)}\nignore: [" + b", ".join(parts) + b"]\n"


_MAPPINGS = [
    ("yaml", b"actions:\n  cup: Hold(mug)\n  bottle: Hold(milk)\ndefault: null\nignore: [person]\n"),
    ("yaml", b"cup: Hold(mug)\nbottle: Hold(milk)\n"),
    ("txt", b"cup = Hold(mug)\nbottle = Hold(milk)  # a comment\n"),
]
_SIM = "sim://teadomain?n=1&width=64&height=48&fps=5"


def mapping_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    for _ in range(n):
        suffix, data = _MAPPINGS[int(rng.integers(0, len(_MAPPINGS)))]
        if rng.random() < 0.05:  # an alias bomb, top level or inside one value
            suffix, data = "yaml", billion_laughs() if rng.random() < 0.5 else _inline_laughs()
        else:
            data = mutate(data, rng) if rng.random() < 0.7 else mutate_tokens(data, rng)
        argv = ["run", "--source", _SIM, "--library", "teadomain", "--map-file", f"{{d}}/m.{suffix}"]
        argv += ["--save-config", "{d}/o.yaml"] if rng.random() < 0.5 else ["--max-frames", "3", "--no-live"]
        yield Case("mapping", argv, {f"m.{suffix}": data})


_QUERY = b"n=1&width=64&height=48&fps=5&seed=0&speed=1&egomotion=0&distractors=1"
_QUERY_VALUES = [b"nan", b"inf", b"-inf", b"-1", b"0", b"1e309", b"9" * 5000, b"", b"abc", b"%ff", b"true", b"none"]


def uri_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    """Hostile query values in ``--source sim://…?…`` and an image folder's ``?fps=…``."""
    color, depth = _tiny_frames()
    for _ in range(n):
        if rng.random() < 0.2:
            value = _QUERY_VALUES[int(rng.integers(0, len(_QUERY_VALUES)))].decode("latin-1")
            files = {"f/color_000000.png": color, "f/depth_000000.png": depth}
            argv = ["run", "--source", f"{{d}}/f?fps={value}", "--library", "teadomain", "--detector", "marker"]
            argv += ["--max-frames", "2"]
            yield Case("uri", [*argv, "--no-live"], files)
            continue
        parts = _QUERY.split(b"&")
        k = int(rng.integers(0, len(parts)))
        key = parts[k].split(b"=")[0]
        parts[k] = key + b"=" + _QUERY_VALUES[int(rng.integers(0, len(_QUERY_VALUES)))]
        query = b"&".join(parts).decode("latin-1")
        yield Case("uri", ["run", "--source", f"sim://teadomain?{query}", "--max-frames", "3", "--no-live"])


_SETTINGS = ["min_area", "downscale", "max_per_class", "confidence_threshold", "tolerance", "backend", "colors", "x"]
_SETTING_VALUES = ["nan", "-1", "0", ".inf", "9" * 5000, "[1, 2", "{a: *b}", "!!int x", "[]", "{}", "1e309", "'\ud800'"]


def setting_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    for _ in range(n):
        key = _SETTINGS[int(rng.integers(0, len(_SETTINGS)))]
        value = _SETTING_VALUES[int(rng.integers(0, len(_SETTING_VALUES)))]
        argv = ["run", "--source", _SIM, "--library", "teadomain", "--detector", "marker"]
        yield Case("setting", [*argv, "--detector-setting", f"{key}={value}", "--max-frames", "3", "--no-live"])


_LABELLED = [
    ("txt", b"TeaMaking : Hold(waterpitcher) Hold(teakettle) Hold(teabag)\nCoffeeMaking : Hold(coffee) Hold(mug)\n"),
    ("csv", b"sequence,goal,action\n1,TeaMaking,Hold(teabag)\n1,TeaMaking,Hold(mug)\n2,CoffeeMaking,Hold(coffee)\n"),
]


def labelled_cases(rng: np.random.Generator, n: int) -> Iterator[Case]:
    """Labelled traces (plain, CSV, the sampler's JSON lines) for ``parc eval`` and ``parc library fit``."""
    seeds = [*_LABELLED, ("jsonl", _sample_lines())]
    for _ in range(n):
        suffix, data = seeds[int(rng.integers(0, len(seeds)))]
        if rng.random() < 0.1:
            data = _garbage(rng, data)
        else:
            data = mutate(data, rng, _STREAM_SNIPPETS) if rng.random() < 0.6 else mutate_tokens(data, rng)
        f = f"{{d}}/t.{suffix}"
        if rng.random() < 0.5:
            argv = ["eval", "teadomain", f, "--recognizer", "pf:50", "--workers", "1", "--no-plots", "-o", "{d}/ev"]
            argv += ["--train", f] if rng.random() < 0.5 else []
        else:
            argv = ["library", "fit", "teadomain", f, "-o", "{d}/fit.yaml", "--max-iter", "2", "--workers", "1"]
        yield Case("labelled", argv, {f"t.{suffix}": data})


GENERATORS: dict[str, Callable[[np.random.Generator, int], Iterator[Case]]] = {
    "library": library_cases,
    "stream": stream_cases,
    "config": config_cases,
    "option": option_cases,
    "folder": folder_cases,
    "mapping": mapping_cases,
    "uri": uri_cases,
    "setting": setting_cases,
    "labelled": labelled_cases,
}

# -- running and judging ------------------------------------------------------------------------------


def run_in_process(case: Case, d: Path) -> Outcome:
    """Run ``case`` with :func:`parc.cli.main` in this process (stdin, stdout and stderr redirected)."""
    from parc.cli import main

    argv = case.materialise(d)
    err = io.StringIO()
    stdin = io.TextIOWrapper(io.BytesIO(case.stdin), encoding="utf-8", errors="strict")
    escaped = ""
    t0 = time.monotonic()
    with (
        contextlib.redirect_stdout(io.StringIO()),
        contextlib.redirect_stderr(err),
        _stdin(stdin),
        warnings.catch_warnings(),
    ):
        try:
            code: int | None = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except BaseException as exc:
            code, escaped = None, f"{type(exc).__name__}: {exc}"
    return Outcome(code, err.getvalue(), time.monotonic() - t0, escaped)


@contextlib.contextmanager
def _stdin(stream: io.TextIOWrapper) -> Iterator[None]:
    old = sys.stdin
    sys.stdin = stream
    try:
        yield
    finally:
        sys.stdin = old


# What counts as a location besides the case's own paths: the standard streams, an option of the command
# line, a URI and its option, a named field of a configuration, a named library or detector.
_LOCATION = re.compile(
    r"<stdin>|<stdout>|argument -|(^|[\s(])--?[a-zA-Z]|\w+://|option \w+=|field '\w+'"
    r"|^(plan library|detector|recognizer) '[^']+'|^\w+ detector[.:]|^[A-Z][a-z]+[A-Z]\w*[.:]|^\w+ '[^']+'\.\w+|^\w+: \w+: expected"
)


def problem(out: Outcome, d: Path) -> str | None:
    """None when the outcome keeps the promise (exit 0, or exit 2 with a location); else what went wrong."""
    if out.code is None:
        return f"escaped {out.escaped[:200]}"
    if "Traceback (most recent call last)" in out.stderr:
        return "traceback"
    if out.code == 1 or "internal error" in out.stderr:
        return "internal error"
    if out.code == 0:
        return None
    if out.code != 2:
        return f"exit {out.code}"
    errors = [ln for ln in out.stderr.splitlines() if re.match(r"parc( [a-z0-9 -]+)?: error: ", ln)]
    if not errors:
        return "exit 2 without an error line"
    text = errors[-1]
    if str(d) in text or _LOCATION.search(text.split("error: ", 1)[1]):
        return None
    return "no location"


def _worker(conn: Any, root: str, mem_bytes: int) -> None:
    if mem_bytes:
        resource.setrlimit(resource.RLIMIT_AS, (mem_bytes, mem_bytes))
    os.environ.setdefault("PARC_MAX_INPUT_BYTES", "8M")
    while True:
        msg = conn.recv()
        if msg is None:
            return
        k, case = msg
        d = Path(root) / f"c{k}"
        d.mkdir()
        out = run_in_process(case, d)
        conn.send((k, out, problem(out, d)))
        shutil.rmtree(d, ignore_errors=True)


class Pool:
    """One forked worker at a time; a case past ``timeout`` s kills it (a hang) and a new one is forked.

    ``benchmarks/fuzz_grammar.py`` subclasses it: its own worker (:meth:`_target`), outcome type
    (:meth:`_failed`), message for a dead worker (:attr:`died`), a root cleaned on restart (:meth:`_reset`), how
    long a case may run (:meth:`_wait_s`) and what a hang measured (:meth:`_case_started`, :meth:`_hang`)."""

    died = "crash (worker died)"

    def __init__(self, root: Path, timeout: float, mem_bytes: int) -> None:
        self.root, self.timeout, self.mem = root, timeout, mem_bytes
        self.ctx = mp.get_context("fork")
        self._start()

    def _target(self) -> Callable[[Any, str, int], None]:
        return _worker

    def _failed(self, reason: str) -> Any:
        """The outcome of a case whose worker died or hung (``reason``)."""
        return Outcome(None, "", self.timeout, reason)

    def _reset(self) -> None:
        """Between a killed worker and its successor (nothing here)."""

    def _start(self) -> None:
        self.conn, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=self._target(), args=(child, str(self.root), self.mem), daemon=True)
        self.proc.start()

    def _wait_s(self) -> float:
        """Seconds of wall time a case may take before its worker is killed as a hang."""
        return self.timeout

    def _case_started(self) -> None:
        """Before each case is sent (nothing here)."""

    def _hang(self) -> str:
        """The problem of a case that ran past :meth:`_wait_s` (called before its worker is killed)."""
        return f"hang (> {self.timeout:g} s)"

    def run(self, k: int, case: Any) -> tuple[Any, str | None]:
        self._case_started()
        self.conn.send((k, case))
        if self.conn.poll(self._wait_s()):
            try:
                _, out, prob = self.conn.recv()
                return out, prob
            except EOFError:
                pass  # the worker died (e.g. killed for memory)
            self._restart()
            return self._failed("worker died"), self.died
        problem = self._hang()
        self._restart()
        return self._failed("timeout"), problem

    def _restart(self) -> None:
        self.proc.kill()
        self.proc.join()
        self._reset()
        self._start()

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.send(None)
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()


def campaign(counts: dict[str, int], *, seed: int, timeout: float, mem_gb: float, keep: Path | None, show: int) -> int:
    from parc.cli import build_parser

    build_parser()  # import every command module before forking
    rng = np.random.default_rng(seed)
    root = Path(tempfile.mkdtemp(prefix="parc-fuzz-"))
    pool = Pool(root, timeout, int(mem_gb * 1024**3))
    tally: dict[str, Counter[str]] = {kind: Counter() for kind in counts}
    failures: list[tuple[str, Case, Outcome, str]] = []
    t0 = time.monotonic()
    k = 0
    try:
        for kind, n in counts.items():
            for case in GENERATORS[kind](rng, n):
                out, prob = pool.run(k, case)
                k += 1
                tally[kind]["cases"] += 1
                tally[kind][f"exit {out.code}" if out.code is not None else "no exit"] += 1
                if prob is not None:
                    tally[kind][prob.split(" (")[0].split(" ")[0] if prob.startswith(("hang", "crash")) else prob] += 1
                    failures.append((kind, case, out, prob))
                    if keep is not None:
                        dest = keep / f"{kind}-{k}"
                        dest.mkdir(parents=True, exist_ok=True)
                        case.materialise(dest)
                        (dest / "case.json").write_text(
                            json.dumps({"argv": case.argv, "stdin": case.stdin.decode("latin-1"), "problem": prob,
                                        "stderr": out.stderr[-3000:]}) + "\n"
                        )
            print(f"[{kind}: {tally[kind]['cases']} cases, {time.monotonic() - t0:.0f} s]", file=sys.stderr)
    finally:
        pool.close()
        shutil.rmtree(root, ignore_errors=True)
    wall = time.monotonic() - t0
    print(f"fuzz_cli: {k} cases in {wall:.0f} s (seed {seed}, timeout {timeout:g} s per case)")
    print(f"{'kind':<8} {'cases':>6} {'exit 0':>7} {'exit 2':>7} {'internal':>9} {'hangs':>6} {'no loc.':>8} {'other':>6}")
    for kind, c in tally.items():
        other = sum(v for key, v in c.items() if key.startswith(("escaped", "traceback", "crash", "exit 2 without")))
        print(
            f"{kind:<8} {c['cases']:>6} {c['exit 0']:>7} {c['exit 2']:>7} {c['internal error']:>9} "
            f"{c['hang']:>6} {c['no location']:>8} {other:>6}"
        )
    for kind, case, out, prob in failures[:show]:
        print(f"\n--- {kind}: {prob}: parc {' '.join(a[:60] for a in case.argv)}")
        print("    " + "\n    ".join(out.stderr.strip().splitlines()[-4:])[:1200])
    return 1 if failures else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    p.add_argument("--libraries", type=int, default=2000)
    p.add_argument("--streams", type=int, default=1000)
    p.add_argument("--configs", type=int, default=300)
    p.add_argument("--options", type=int, default=300)
    p.add_argument("--folders", type=int, default=100)
    p.add_argument("--mappings", type=int, default=200)
    p.add_argument("--uris", type=int, default=200)
    p.add_argument("--settings", type=int, default=100)
    p.add_argument("--labelled", type=int, default=300, help="labelled trace files for eval and library fit (300)")
    p.add_argument("--seed", type=int, default=20261215)
    p.add_argument("--timeout", type=float, default=10.0, help="seconds per case before it counts as a hang (10)")
    p.add_argument("--mem-gb", type=float, default=6.0, help="address-space limit of the worker (GB; 0: none)")
    p.add_argument("--keep", type=Path, help="write each failing case's inputs under this folder")
    p.add_argument("--show", type=int, default=30, help="failing cases printed (30)")
    a = p.parse_args()
    counts = {"library": a.libraries, "stream": a.streams, "config": a.configs, "option": a.options,
              "folder": a.folders, "mapping": a.mappings, "uri": a.uris, "setting": a.settings,
              "labelled": a.labelled}
    return campaign(
        {k: v for k, v in counts.items() if v > 0}, seed=a.seed, timeout=a.timeout, mem_gb=a.mem_gb, keep=a.keep,
        show=a.show,
    )


if __name__ == "__main__":
    sys.exit(main())
