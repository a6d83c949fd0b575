"""Are the seeded outputs of PARC's commands unchanged? Runs the same seeded commands with an older checkout
and with this tree and compares what they write, bit for bit where the seed fixes it.

    python benchmarks/check_seeded_outputs.py --old /tmp/parc-0.2            # a checkout (git worktree) of the old tree
    python benchmarks/check_seeded_outputs.py --old /tmp/parc-0.2 --keep DIR  # keep both runs' files in DIR

Each tree runs as ``python -m parc`` with its own ``src`` first on ``PYTHONPATH`` (same interpreter), in its own
empty working directory, with the same relative paths, so the outputs may be compared byte for byte. Compared:

- ``parc library sample`` (teadomain, paper-exp2; the traces every later command reads are the *new* tree's,
  so a difference in sampling is reported once, not in every command after it);
- ``parc recognize --json`` (exact, ``pf:200 --seed 3``, ``pf:200:bootstrap``) on those traces;
- ``parc eval --json`` (exact and ``pf:100`` beside the two baselines) and its ``results.json``;
- ``parc bench fig7`` (teadomain and paper-exp2, exact and ``pf:100``, clean and paper noise, 20 trials) and
  its ``trials.csv``-like files;
- ``parc sim teadomain -n 1`` (a 160×120 image folder): every file, images and ground truth included;
- ``parc run --config`` on that folder: the event log with every frame (its ground truth included);
- ``parc sim … -o run.mcap`` (its sidecars; the bag's bytes hold the version), then ``parc run`` of *both*
  trees on the bag the old tree wrote: a recording written before still reads, ground truth included.

Timings, the machine, dates and the version are not fixed by a seed: JSON keys and CSV columns named like
them (``ms``, ``elapsed``, ``seconds``, ``wall``, ``cpu``, ``time``, ``machine``, ``version``, ``created``,
``date``, ``timings``, ``fps``, ``load``) are dropped before comparing; everything else must be equal. A
command that fails in one tree and not the other is a difference; one that fails in the old tree because it
did not exist there yet is reported as ``n/a (old)``.

Prints one line per output: ``same``; ``format only: …`` (the same values, with fields added or gone, or a
run header line: a format change, not a figure); ``DIFFERENT: …`` (values differ: how many, the first). Exits 1
when any value differs.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1]
VOLATILE = re.compile(
    r"(^|_)(ms|elapsed|seconds|wall|cpu|time|times|machine|version|created|date|timings|fps|load|"
    r"started|finished|duration_s|host|python|platform|pid|s_per|per_s|rss|memory)(_|$)|_ms(_|$)|timings_ms",
    re.I,
)


@dataclass(frozen=True)
class Case:
    name: str
    argv: list[str]
    outputs: list[str]  # "stdout" or a file path / glob relative to the working directory
    inputs_from_new: list[str]  # files the new tree made that this command reads (copied into the old tree)
    inputs_from_old: tuple[str, ...] = ()  # files the old tree made that the new tree reads (old files still read)


def _strip(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if not VOLATILE.search(str(k))}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def _normal_json_lines(data: bytes) -> bytes:
    text = data.decode("utf-8")
    try:
        return json.dumps(_strip(json.loads(text)), sort_keys=True, indent=1).encode()  # one JSON document
    except ValueError:
        pass
    out = []
    for line in text.splitlines():
        if not line.strip():
            continue
        try:
            out.append(json.dumps(_strip(json.loads(line)), sort_keys=True))
        except ValueError:
            out.append(line)
    return "\n".join(out).encode()


def _normal_csv(data: bytes) -> bytes:
    rows = list(csv.reader(io.StringIO(data.decode("utf-8"))))
    if not rows:
        return data
    keep = [i for i, h in enumerate(rows[0]) if not VOLATILE.search(h)]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([r[i] for i in keep if i < len(r)])
    return buf.getvalue().encode()


def _normal_md(data: bytes) -> bytes:
    # Markdown tables: drop the columns whose header looks volatile
    lines = data.decode("utf-8").splitlines()
    out, drop = [], []
    for line in lines:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            header = not set("".join(cells)) <= set("-: ")
            if header and not drop and any(VOLATILE.search(c.replace(" ", "_")) for c in cells):
                drop = [i for i, c in enumerate(cells) if VOLATILE.search(c.replace(" ", "_"))]
            out.append("|".join(c for i, c in enumerate(cells) if i not in drop))
        else:
            drop = []
            if not re.search(r"\b(\d+(\.\d+)? ?(s|ms)|UTC|load|machine:|parc \d)", line):
                out.append(line)
    return "\n".join(out).encode()


def normalise(name: str, data: bytes) -> bytes:
    if name.endswith((".json", ".jsonl")) or name == "stdout":
        return _normal_json_lines(data)
    if name.endswith(".csv"):
        return _normal_csv(data)
    if name.endswith(".md"):
        return _normal_md(data)
    if name.endswith((".yaml", ".txt")):
        return data
    return hashlib.sha256(data).hexdigest().encode()  # images and other binaries: bit for bit


def cases() -> list[Case]:
    pf_eval = ["--recognizer", "exact", "--recognizer", "pf:100"]
    fig7 = ["--library", "teadomain", "--library", "paper-exp2", "--recognizers", "exact,pf:100"]
    fig7 += ["--noise", "clean", "--noise", "paper", "--trials", "20", "--seed", "0", "--workers", "1"]
    return [
        Case("sample teadomain", ["library", "sample", "teadomain", "-n", "40", "--seed", "7"], ["stdout"], []),
        Case("sample paper-exp2", ["library", "sample", "paper-exp2", "-n", "40", "--seed", "11"], ["stdout"], []),
        Case(
            "sample to files",
            ["library", "sample", "teadomain", "-n", "60", "--seed", "3", "-o", "train.jsonl", "--overwrite"],
            ["train.jsonl"],
            [],
        ),
        Case(
            "sample test traces",
            ["library", "sample", "teadomain", "-n", "40", "--seed", "4", "-o", "test.jsonl", "--overwrite"],
            ["test.jsonl"],
            [],
        ),
        Case(
            "recognize exact",
            ["recognize", "teadomain", "test.jsonl", "-r", "exact", "--json"],
            ["stdout"],
            ["test.jsonl"],
        ),
        Case(
            "recognize pf:200 seed 3",
            ["recognize", "teadomain", "test.jsonl", "-r", "pf:200", "--seed", "3", "--json"],
            ["stdout"],
            ["test.jsonl"],
        ),
        Case(
            "recognize pf:200:bootstrap seed 5",
            ["recognize", "teadomain", "test.jsonl", "-r", "pf:200:bootstrap", "--seed", "5", "--json"],
            ["stdout"],
            ["test.jsonl"],
        ),
        Case(
            "eval",
            ["eval", "teadomain", "test.jsonl", "--train", "train.jsonl", *pf_eval, "--seed", "0"]
            + ["--workers", "1", "--json", "--no-plots", "--no-progress", "-o", "eval", "--overwrite"],
            ["stdout", "eval/results.json", "eval/summary.csv", "eval/confusion_*.csv"],
            ["test.jsonl", "train.jsonl"],
        ),
        Case(
            "bench fig7",
            ["bench", "fig7", *fig7, "--no-plots", "--no-progress", "--quiet", "-o", "fig7", "--overwrite"],
            ["fig7/**/*.csv", "fig7/**/*.json", "fig7/**/*.jsonl", "fig7/**/*.md"],
            [],
        ),
        Case(
            "sim -n 1",
            [
                "sim",
                "teadomain",
                "-n",
                "1",
                "--seed",
                "2",
                "--width",
                "160",
                "--height",
                "120",
                "-o",
                "simrun",
                "--overwrite",
            ],
            ["simrun/**/*"],
            [],
        ),
        Case(
            "run on the sim folder",
            [
                "run",
                "--config",
                "simrun/pipeline.yaml",
                "--no-live",
                "-o",
                "jsonl:events.jsonl?frames=true",
                "--overwrite",
            ],
            ["events.jsonl"],
            [],  # each tree runs on its own recording (the folders are compared above)
        ),
        Case(
            "sim -n 1 to a bag",
            [
                "sim",
                "teadomain",
                "-n",
                "1",
                "--seed",
                "2",
                "--width",
                "160",
                "--height",
                "120",
                "-o",
                "run.mcap",
                "--start-time",
                "2026-01-01T00:00:00Z",
            ]
            + ["--overwrite"],
            ["run.mcap.sequences.jsonl", "run.mcap.parc.yaml"],
            [],
        ),
        Case(
            "run on the old tree's bag",
            ["run", "--source", "run.mcap", "--library", "teadomain", "--detector", "marker", "--no-live"]
            + ["-o", "jsonl:bag-events.jsonl?frames=true", "--overwrite"],
            ["bag-events.jsonl"],
            [],
            ("run.mcap", "run.mcap.parc.yaml", "run.mcap.sequences.jsonl", "run.mcap.pipeline.yaml"),
        ),
    ]


def run_tree(src: Path, case: Case, cwd: Path) -> tuple[int, bytes, str]:
    env = {**os.environ, "PYTHONPATH": str(src / "src"), "PARC_NO_PROGRESS": "1", "COLUMNS": "120"}
    env.pop("PARC_DEBUG", None)
    p = subprocess.run(
        [sys.executable, "-m", "parc", *case.argv], cwd=cwd, env=env, capture_output=True, timeout=900, check=False
    )
    return p.returncode, p.stdout, p.stderr.decode("utf-8", "replace")


def collect(case: Case, cwd: Path, stdout: bytes) -> dict[str, bytes]:
    got: dict[str, bytes] = {}
    for spec in case.outputs:
        if spec == "stdout":
            got["stdout"] = normalise("stdout", stdout)
            continue
        for p in sorted(cwd.glob(spec)):
            if p.is_file() and ".lock" not in p.name:
                rel = str(p.relative_to(cwd))
                got[rel] = normalise(p.name, p.read_bytes())
    return got


def first_difference(a: bytes, b: bytes) -> str:
    la, lb = a.splitlines(), b.splitlines()
    for i, (x, y) in enumerate(zip(la, lb, strict=False)):
        if x != y:
            return f"line {i + 1}: old {x[:160]!r} / new {y[:160]!r}"
    return f"{len(la)} vs {len(lb)} lines"


def _records(name: str, data: bytes) -> list[dict[str, Any]] | None:
    """The output as flat records (path → value), or None when it is not JSON or CSV."""
    text = data.decode("utf-8", "replace")
    if name.endswith(".csv"):
        return [dict(r) for r in csv.DictReader(io.StringIO(text))]
    if not (name.endswith((".json", ".jsonl")) or name.rpartition("/")[2] == "stdout"):
        return None
    try:
        docs = [json.loads(text)]
    except ValueError:
        try:
            docs = [json.loads(line) for line in text.splitlines() if line.strip()]
        except ValueError:
            return None
    if len(docs) == 1 and isinstance(docs[0], list):
        docs = docs[0]

    def flat(x: Any, at: str, out: dict[str, Any]) -> dict[str, Any]:
        if isinstance(x, dict) and x:
            for k, v in x.items():
                flat(v, f"{at}.{k}" if at else str(k), out)
        elif isinstance(x, list) and x and all(isinstance(v, dict) for v in x):
            for i, v in enumerate(x):
                flat(v, f"{at}[{i}]", out)
        else:
            out[at] = x
        return out

    # a run header (new since 0.2 in parc recognize --json; richer in parc run's log) is a format, not a figure
    return [flat(d, "", {}) for d in docs if not _is_header(d)]


def _is_header(d: Any) -> bool:
    return isinstance(d, dict) and (
        d.get("type") == "header" or ({"parc", "library", "recognizer"} <= d.keys() and "goals" not in d)
    )


def _by_kind(records: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Records by kind (an event log's ``type``; a 0.2 ``parc recognize`` belief had none), in order."""
    out: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        kind = str(r.get("type") or ("belief" if any(k.startswith("goals") for k in r) else "record"))
        out.setdefault(kind, []).append({k: v for k, v in r.items() if k != "type"})
    return out


def describe(name: str, a: bytes, b: bytes) -> tuple[bool, str]:
    """(do the *values* differ, what differs) for two normalised outputs."""
    ra, rb = _records(name, a), _records(name, b)
    if ra is None or rb is None:
        return True, first_difference(a, b)
    added: set[str] = set()
    removed: set[str] = set()
    diffs: list[str] = []
    kinds_a, kinds_b = _by_kind(ra), _by_kind(rb)
    only = sorted(set(kinds_a) ^ set(kinds_b))  # a kind of record one tree writes and the other does not
    for kind in sorted(set(kinds_a) & set(kinds_b)):
        xs, ys = kinds_a[kind], kinds_b[kind]
        if len(xs) != len(ys):
            diffs.append(f"{len(xs)} vs {len(ys)} {kind} records")
        for i, (x, y) in enumerate(zip(xs, ys, strict=False)):
            added |= {re.sub(r"\[\d+\]", "[]", k) for k in y.keys() - x.keys()}
            removed |= {re.sub(r"\[\d+\]", "[]", k) for k in x.keys() - y.keys()}
            for k in sorted(x.keys() & y.keys()):
                if x[k] != y[k]:
                    row = ",".join(str(v) for v in list(x.values())[:3]) if name.endswith(".csv") else f"{kind} {i + 1}"
                    diffs.append(f"{row}: {k} {x[k]!r} → {y[k]!r}")
    parts = [f"records only in the {'new' if k in kinds_b else 'old'} tree: {k}" for k in only]
    if diffs:
        parts.append(f"{len(diffs)} values differ (first: {diffs[0][:200]})")
    if added:
        parts.append("new fields: " + ", ".join(sorted(added)[:8]) + (" …" if len(added) > 8 else ""))
    if removed:
        parts.append("fields gone: " + ", ".join(sorted(removed)[:8]) + (" …" if len(removed) > 8 else ""))
    return bool(diffs), "; ".join(parts) or "the same records (formatting only)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--old", type=Path, required=True, help="the old checkout (its src/ is used)")
    ap.add_argument("--new", type=Path, default=HERE, help="the new checkout (default: this tree)")
    ap.add_argument("--keep", type=Path, default=None, help="keep both trees' outputs in this folder")
    ap.add_argument("--only", default=None, help="run only the cases whose name contains this text")
    args = ap.parse_args(argv)
    root = Path(tempfile.mkdtemp(prefix="parc-seeded-")) if args.keep is None else args.keep
    work = {"old": root / "old", "new": root / "new"}
    for d in work.values():
        d.mkdir(parents=True, exist_ok=True)
    differ = 0
    show: Callable[[str], None] = print
    for case in cases():
        if args.only and args.only not in case.name:
            continue
        for rel in case.inputs_from_new:  # the old tree reads the new tree's inputs: one difference, reported once
            src, dst = work["new"] / rel, work["old"] / rel
            if src.exists():
                if dst.is_dir():
                    shutil.rmtree(dst)
                elif dst.exists():
                    dst.unlink()
                (shutil.copytree if src.is_dir() else shutil.copy2)(src, dst)
        for d in work.values():  # a fresh start: what an earlier run of this case wrote is removed first
            for spec in case.outputs:
                for p in [] if spec == "stdout" else d.glob(spec):
                    if p.is_file():
                        p.unlink()
        rc_old, out_old, err_old = run_tree(args.old, case, work["old"])
        for rel in case.inputs_from_old:  # both trees read the old tree's files (written by the old tree)
            src, dst = work["old"] / rel, work["new"] / rel
            if src.exists():
                shutil.copy2(src, dst)
        rc_new, out_new, err_new = run_tree(args.new, case, work["new"])
        slug = re.sub(r"\W+", "-", case.name).strip("-")
        (work["old"] / f"{slug}.stdout").write_bytes(out_old)  # kept with the outputs, for a closer look
        (work["new"] / f"{slug}.stdout").write_bytes(out_new)
        if rc_old != 0 and rc_new == 0 and ("invalid choice" in err_old or "unrecognized arguments" in err_old):
            show(f"{case.name:36} n/a (old): {err_old.strip().splitlines()[-1][:120]}")
            continue
        if rc_old != rc_new:
            differ += 1
            why = (err_old if rc_old else err_new).strip().splitlines()[-1:] or [""]
            show(f"{case.name:36} DIFFERENT: exit {rc_old} (old) vs {rc_new} (new): {why[0][:160]}")
            continue
        if rc_new != 0:
            show(f"{case.name:36} both fail alike (exit {rc_new}): {err_new.strip().splitlines()[-1][:120]}")
            continue
        a, b = collect(case, work["old"], out_old), collect(case, work["new"], out_new)
        names = sorted(set(a) | set(b))
        bad = [n for n in names if a.get(n) != b.get(n)]
        if not names:
            differ += 1
            show(f"{case.name:36} DIFFERENT: no output found")
            continue
        if not bad:
            show(f"{case.name:36} same ({len(names)} output{'s' if len(names) > 1 else ''})")
            continue
        values = False
        for n in bad:
            if n not in a or n not in b:
                values = True
                show(f"{case.name:36} DIFFERENT: {n} only in the {'new' if n in b else 'old'} tree")
                continue
            v, what = describe(n, a[n], b[n])
            values |= v
            show(f"{case.name:36} {'DIFFERENT' if v else 'format only'}: {n}: {what}")
        if len(bad) < len(names):
            show(f"{case.name:36} ({len(names) - len(bad)} other outputs the same)")
        differ += values
    print(f"[outputs in {root}]", file=sys.stderr)
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
