"""The machine a benchmark ran on, in one line: timings of different CPUs are not comparable (issue 21).

The rounds of issue 21 ran on two kinds of 2-vCPU machine (an Intel Xeon until round 8, an AMD EPYC since round 9,
about 2-4x faster on the same code: docs/benchmarks.md, "Round 9"), so every timing script prints this line beside
its figures.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path


def _cpuinfo(path: Path = Path("/proc/cpuinfo")) -> dict[str, str]:
    """The first processor's fields of ``/proc/cpuinfo`` (Linux), or nothing."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return {}
    out: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            if out:
                break
            continue
        key, _, value = line.partition(":")
        out.setdefault(key.strip(), value.strip())
    return out


def describe(path: Path = Path("/proc/cpuinfo")) -> str:
    """``"<CPU model> (family, model), <n> CPUs, cache <size>, Python <version>"`` (the model from ``/proc/cpuinfo`` where there is
    one, else :func:`platform.processor`)."""
    info = _cpuinfo(path)
    model = info.get("model name") or platform.processor() or platform.machine() or "unknown CPU"
    if info.get("cpu family") and info.get("model"):  # (a virtual machine's model name can be as vague as "AMD EPYC")
        model += f" (family {info['cpu family']}, model {info['model']})"
    parts = [model, f"{os.cpu_count() or '?'} CPUs"]
    if info.get("cache size"):
        parts.append(f"cache {info['cache size']}")
    parts.append(f"Python {platform.python_version()}")
    return ", ".join(parts)


if __name__ == "__main__":
    print(describe())
