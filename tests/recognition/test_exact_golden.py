"""The exact recognizer gives the numbers it gave before its hot path was made faster (issue 22).

``tests/recognition/data/exact_golden.jsonl`` was written by PARC 0.2's exact recognizer
(``python benchmarks/exact_bits.py --small``): every belief of a fixed set of runs on teadomain and kitchen-coco
(own noise and the paper's, with and without sequential goals, one long trace and fresh beliefs). On the machine
that made the change the numbers are byte-identical (``benchmarks/exact_bits.py`` on the five shipped
libraries); here they are compared to 1e-12 (another CPU may round numpy's vector loops differently).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from conftest import load_benchmark

GOLDEN = Path(__file__).with_name("data") / "exact_golden.jsonl"


def _close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300)


def _same_pairs(got: tuple[tuple[str, float], ...], want: list[list[object]]) -> bool:
    return len(got) == len(want) and all(s == w[0] and _close(p, float(w[1])) for (s, p), w in zip(got, want, strict=True))  # type: ignore[arg-type]


@pytest.mark.filterwarnings("ignore::parc.errors.RecognitionWarning", "ignore::parc.errors.PlanLibraryWarning")
def test_exact_beliefs_match_the_golden_file() -> None:
    want = [json.loads(line) for line in GOLDEN.read_text(encoding="utf-8").splitlines()]
    got = [(run, b) for run, b in load_benchmark("exact_bits").beliefs(("teadomain", "kitchen-coco"), 2) if not isinstance(b, list)]  # type: ignore[attr-defined]
    assert len(got) == len(want)
    for (run, b), w in zip(got, want, strict=True):
        where = f"{run} t={b.n_observations}"
        assert [run, b.n_observations] == w[:2], where
        assert all(_close(p, q) for p, q in zip(b.probabilities, w[2], strict=True)), where
        assert _same_pairs(b.next_actions, w[3]), where
        assert _same_pairs(b.next_symbols, w[4]), where
        assert sorted(b.flags) == w[5], where
        assert _close(b.info["log_evidence"], w[6]) and _close(b.info["p_end"], w[7]), where
