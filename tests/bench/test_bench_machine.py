"""The machine line every timing script prints (benchmarks/_machine.py): timings of different CPUs differ 2-4x."""

from __future__ import annotations

from pathlib import Path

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
