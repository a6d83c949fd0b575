"""Streaming ``parc eval`` and ``parc library fit`` (issue 22, item 2): the traces are read as they are scored,
the report is the one computed from every score at once, nothing piles up with the number of traces."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import math
import pickle
import random
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from parc.cli import main
from parc.corpus import load_library
from parc.errors import TraceError
from parc.evaluation import scoring
from parc.evaluation.fit import fit_library
from parc.evaluation.scoring import (
    CHUNK,
    FRACTIONS,
    PER_TRACE_COLUMNS,
    EvalTask,
    TraceScore,
    _seed,
    evaluate,
    run_eval_task,
)
from parc.evaluation.traces import LabelledTrace, iter_traces, load_traces, text_lines
from parc.plan.library import PlanLibrary
from parc.safeyaml import read_text
from parc.scoring.executor import SerialExecutor, stream_tasks
from parc.scoring.metrics import mean_and_se
from parc.synth.scenarios import sample_scenarios, save_scenarios

_PIECES = [b"a", b"b", b" ", b"\n", b"\r", b"\r\n", b"\x0b", b"\x1c", "\u2028".encode(), b"\xc2\x85", b"\xef\xbb\xbf"]


@pytest.mark.parametrize("invalid", [False, True])
def test_the_block_reader_gives_the_lines_and_messages_of_read_text(tmp_path: Path, invalid: bool) -> None:
    rng = random.Random(7 + invalid)
    p = tmp_path / "t.txt"
    for _ in range(300):
        data = b"".join(rng.choice([*_PIECES, b"\xff"] if invalid else _PIECES) for _ in range(rng.randint(0, 40)))
        p.write_bytes(data)
        try:
            want: Any = list(enumerate(read_text(p, error=TraceError).splitlines(), start=1))
        except TraceError as err:
            want = str(err)
        for block in (1, 2, 5, 4096):
            try:
                got: Any = list(text_lines(p, block=block))
            except TraceError as err:
                got = str(err)
            assert got == want, (data, block)


def test_a_line_over_the_input_limit_is_refused_not_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PARC_MAX_INPUT_BYTES", "64")
    p = tmp_path / "t.txt"
    p.write_text("G : a b\n" * 50, encoding="utf-8")  # 400 bytes: over the limit as a file, not as lines
    assert len(list(iter_traces(p))) == 50
    p.write_text("G : a\n" + "G :" + " a" * 100 + "\n", encoding="utf-8")
    with pytest.raises(TraceError, match=r"t\.txt:2: a line larger than the input limit of 64 bytes"):
        list(text_lines(p, block=16))


def test_iter_traces_gives_load_traces_traces_and_errors(tmp_path: Path) -> None:
    lib = load_library("exp2")
    save_scenarios(tmp_path / "s.jsonl", sample_scenarios(lib, 7, seed=3))
    plain = tmp_path / "p.txt"
    plain.write_text("\n\n# c\nGoal1 : Hold(red) Pour(a, b)\r\nGoal2 :\rGoal1 : x\n", encoding="utf-8")
    rows = tmp_path / "r.csv"
    rows.write_text("sequence,goal,action\n1,Goal1,a\n2,Goal2,b\n1,Goal1,c\n", encoding="utf-8")
    for f in (tmp_path / "s.jsonl", plain, rows):
        assert list(iter_traces(f)) == load_traces(f)
    bad = tmp_path / "bad.txt"
    bad.write_text("Goal1 : a\nTea : b\n", encoding="utf-8")
    with pytest.raises(TraceError) as want:
        load_traces(bad, library=lib)
    stream = iter_traces(bad, library=lib)
    assert next(stream).goal == "Goal1"  # streamed: the first trace comes before the second is read
    with pytest.raises(TraceError) as got:
        next(stream)
    assert str(got.value) == str(want.value) and "bad.txt:2" in str(got.value)


def _reference(
    lib: PlanLibrary, traces: Sequence[LabelledTrace], labels: Sequence[str], seed: int
) -> tuple[list[dict[str, Any]], dict[str, list[list[float]]]]:
    """The report as PARC 0.2 computed it: every score of a recognizer in a list, then summed and averaged."""
    from parc.recognition.factory import parse_spec

    rows, conf = [], {}
    indexed = list(enumerate(traces))
    for label in labels:
        scores: list[TraceScore] = []
        for c in range(0, len(indexed), CHUNK):
            task = EvalTask(
                lib, label, tuple(indexed[c : c + CHUNK]), _seed(seed, label, c // CHUNK), None, parse_spec(label)
            )
            scores.extend(run_eval_task(task))
        n_obs = sum(s.n_observations for s in scores)
        row: dict[str, Any] = {"recognizer": label, "traces": len(scores), "observations": n_obs}
        for k, f in enumerate(FRACTIONS):
            m, se, _ = mean_and_se(s.top1_at[k] for s in scores)
            row[f"top1_{round(f * 100)}"] = m
            if f == 1.0:
                row["top1_100_se"] = se
        row["ever_first"] = mean_and_se(s.ever_first for s in scores)[0]
        row["mean_log_p_true"] = sum(s.log_p_sum for s in scores) / n_obs
        n_next = sum(s.n_next for s in scores)
        row["next1"] = sum(s.next1_sum for s in scores) / n_next
        row["next3"] = sum(s.next3_sum for s in scores) / n_next
        gi = {g: i for i, g in enumerate(lib.goals)}
        mat = np.zeros((len(lib.goals), len(lib.goals)))
        for s in scores:
            mat[gi[s.goal]] += np.asarray(s.final_credit)
        totals = mat.sum(axis=1, keepdims=True)
        conf[label] = np.divide(mat, totals, out=np.zeros_like(mat), where=totals > 0).tolist()
        rows.append(row)
    return rows, conf


def _without_time(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "ms_per_obs"} for r in rows]


@pytest.mark.parametrize("workers", [1, 2])
def test_the_streamed_report_is_the_one_computed_from_every_score(tmp_path: Path, workers: int) -> None:
    lib = load_library("teadomain")
    traces = [LabelledTrace(s.goal, s.observed, f"t:{i}") for i, s in enumerate(sample_scenarios(lib, 130, seed=8))]
    labels = ["exact", "pf:30"]
    want_rows, want_conf = _reference(lib, traces, labels, seed=5)
    ev = evaluate(lib, iter(traces), labels, seed=5, workers=workers, per_trace=tmp_path / "per_trace.csv")
    assert _without_time(ev.rows) == want_rows  # equal, not approximately: the same sums in the same order
    assert ev.confusion == want_conf and ev.n_traces == 130
    with (tmp_path / "per_trace.csv").open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(PER_TRACE_COLUMNS) and len(rows) == 2 * 130
    exact = [r for r in rows if r["recognizer"] == "exact"]
    assert [int(r["trace"]) for r in exact] == list(range(130)) and exact[3]["where"] == "t:3"
    assert float(exact[7]["top1_100"]) in (0.0, 1.0, 0.5, 1 / 3)
    assert math.fsum(float(r["top1_100"]) for r in exact) / 130 == pytest.approx(ev.rows[0]["top1_100"], abs=1e-12)


def test_evaluate_holds_one_chunk_of_traces_at_a_time() -> None:
    """Structural, not timed: the traces are pulled from the generator only as the chunks before them are
    scored and added up (in-process: at most one chunk read ahead), and nothing in the result grows with them."""
    lib = load_library("teadomain")
    base = [LabelledTrace(s.goal, s.observed) for s in sample_scenarios(lib, 20, seed=2)]
    scored = [0]
    ahead: list[int] = []
    original = scoring._Running.add

    def counting_add(self: Any, s: TraceScore) -> None:
        if self.label == "exact":
            scored[0] += 1
        original(self, s)

    def stream(n: int) -> Iterator[LabelledTrace]:
        for i in range(n):
            ahead.append(i - scored[0])
            yield base[i % len(base)]

    mp = pytest.MonkeyPatch()
    mp.setattr(scoring._Running, "add", counting_add)
    try:
        small = evaluate(lib, stream(120), ["exact"], workers=1)
        ahead.clear()
        scored[0] = 0
        big = evaluate(lib, stream(480), ["exact"], workers=1)
    finally:
        mp.undo()
    assert max(ahead) < CHUNK  # never more than the chunk being filled is held
    assert big.n_traces == 480 and small.n_traces == 120
    assert abs(len(pickle.dumps(big)) - len(pickle.dumps(small))) < 64  # 4x the traces, the same size of result


def test_stream_tasks_keeps_at_most_window_tasks_in_flight_and_their_order() -> None:
    pulled = [0]

    def tasks() -> Iterator[int]:
        for i in range(40):
            pulled[0] += 1
            yield i

    seen, gaps = [], []
    with cf.ThreadPoolExecutor(3) as ex:
        for t, r in stream_tasks(ex, lambda x: x * x, tasks(), window=5):
            gaps.append(pulled[0] - len(seen))
            seen.append((t, r))
    assert seen == [(i, i * i) for i in range(40)] and max(gaps) <= 5
    assert list(stream_tasks(SerialExecutor(), str, [1, 2])) == [(1, "1"), (2, "2")]


def test_fit_reads_a_stream_once_and_fits_what_the_list_fits() -> None:
    lib = load_library("teadomain")
    traces = [LabelledTrace(s.goal, s.observed) for s in sample_scenarios(lib, 120, seed=9)]
    passes = [0]

    def stream() -> Iterator[LabelledTrace]:
        passes[0] += 1
        yield from traces

    want = fit_library(lib, traces, max_iter=3, workers=1)
    got = fit_library(lib, stream(), max_iter=3, workers=2)  # the --workers path: the same sums, in chunk order
    assert passes[0] == 1 and got.n_traces == 120
    assert got.log_likelihood == want.log_likelihood and got.library == want.library


def test_cli_eval_writes_the_per_trace_file_as_it_goes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = load_library("exp2")
    save_scenarios(tmp_path / "test.jsonl", sample_scenarios(lib, 60, seed=4))
    out = tmp_path / "out"
    rc = main(
        [
            "eval",
            "exp2",
            str(tmp_path / "test.jsonl"),
            "--recognizer",
            "exact",
            "-o",
            str(out),
            "--workers",
            "1",
            "--no-plots",
        ]
    )
    assert rc == 0
    lines = (out / "per_trace.csv").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 61 and lines[1].startswith("exact,0,")
    assert "wrote 5 files" in capsys.readouterr().err


def test_a_stopped_evaluation_keeps_the_scores_of_the_chunks_done(tmp_path: Path) -> None:
    lib = load_library("teadomain")
    base = [LabelledTrace(s.goal, s.observed) for s in sample_scenarios(lib, 10, seed=1)]

    def stopped() -> Iterator[LabelledTrace]:
        for i in range(2 * CHUNK + 7):
            yield base[i % len(base)]
        raise KeyboardInterrupt  # Ctrl-C while the third chunk is read

    with pytest.raises(KeyboardInterrupt):
        evaluate(lib, stopped(), ["exact"], workers=1, per_trace=tmp_path / "per_trace.csv")
    lines = (tmp_path / "per_trace.csv").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 1 + 2 * CHUNK and lines[-1].startswith(f"exact,{2 * CHUNK - 1},")
