"""Helpers of the timing scripts: the machine line every one prints (benchmarks/_machine.py), bench_filter_ab's belief hash."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import load_benchmark

machine = load_benchmark("_machine")


def test_describe_reads_the_first_processor(tmp_path: Path) -> None:
    info = tmp_path / "cpuinfo"
    info.write_text(
        "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 26\nmodel\t\t: 2\nmodel name\t: AMD EPYC\n"
        "cache size\t: 1024 KB\n\nprocessor\t: 1\nmodel name\t: something else\n"
    )
    line = machine.describe(info)
    assert line.startswith("AMD EPYC (family 26, model 2), ")
    assert "CPUs" in line and "cache 1024 KB" in line and "Python 3." in line
    assert "something else" not in line


def test_describe_without_cpuinfo(tmp_path: Path) -> None:
    line = machine.describe(tmp_path / "missing")
    assert "CPUs" in line and "Python 3." in line and "cache" not in line


def test_ab_digest_tells_the_last_bit() -> None:
    """bench_filter_ab's hash of every belief: equal beliefs hash alike, one last bit or one info entry apart do not."""
    import hashlib
    import math

    from parc.recognition.belief import GoalBelief

    ab = load_benchmark("bench_filter_ab")

    def digest(*beliefs: GoalBelief) -> str:
        h = hashlib.sha256()
        for b in beliefs:
            ab._digest(h, b)
        return h.hexdigest()

    p = 0.3
    b = GoalBelief(goals=("a", "b"), probabilities=(p, 1 - p), info={"threshold": 1e-6})
    same = GoalBelief(goals=("a", "b"), probabilities=(p, 1 - p), info={"threshold": 1e-6})
    bit = GoalBelief(goals=("a", "b"), probabilities=(math.nextafter(p, 1.0), 1 - p), info={"threshold": 1e-6})
    info = GoalBelief(goals=("a", "b"), probabilities=(p, 1 - p), info={"threshold": 2e-6})
    assert digest(b) == digest(same)
    assert digest(b) != digest(bit)
    assert digest(b) != digest(info)
    assert digest(b, same) != digest(b)


def test_ab_quartiles_of_interleaved_passes() -> None:
    """--interleave's summary: median [q1, q3] of the passes (or the one pass, or none)."""
    ab = load_benchmark("bench_filter_ab")
    assert ab._quartiles([1.0, 2.0, 3.0, 4.0, 5.0]) == "3.000 [1.500, 4.500]"
    assert ab._quartiles([0.25]) == "0.250"
    assert ab._quartiles([]) == "–"


def test_scale_against_exact_reads_the_final_answer() -> None:
    """bench_scale's comparison with exact: TV over every observation and at the last one, and the share of
    scenarios whose final most probable goal is exact's (equal top-1 against the truth can hide two swapped answers)."""
    scale = load_benchmark("bench_scale")
    exact = [[[0.5, 0.5], [0.8, 0.2]], [[0.5, 0.5], [0.3, 0.7]]]
    post = [[[0.5, 0.5], [0.7, 0.3]], [[0.5, 0.5], [0.6, 0.4]]]
    r = scale.against_exact(post, exact)
    assert r["tv_mean"] == pytest.approx((0 + 0.1 + 0 + 0.3) / 4) and r["tv_max"] == pytest.approx(0.3)
    assert r["tv_final_mean"] == pytest.approx(0.2) and r["tv_final_max"] == pytest.approx(0.3)
    assert r["agree"] == 0.5  # the second scenario's answer is goal 0, exact's goal 1
    assert scale.against_exact(exact, exact)["agree"] == 1.0 and scale.against_exact(exact, exact)["tv_final_max"] == 0
