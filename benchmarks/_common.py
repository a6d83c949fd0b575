"""Shared bits of the benchmark scripts: argument parsing and printing."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from parc.bench import ExperimentResult


def parser(description: str, *, trials: int) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--trials", type=int, default=trials, help=f"scenarios per setting (default {trials})")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per CPU)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address")
    p.add_argument("-o", "--out", type=Path, default=Path("parc-out/bench"), help="output root (default parc-out/bench)")
    p.add_argument("--quick", action="store_true", help="a tiny run to check the script works")
    return p


def show(res: ExperimentResult, t0: float) -> None:
    print(res.summary)
    print(f"[{res.name}: {time.monotonic() - t0:.1f} s wall, files in {res.out}]", file=sys.stderr)
    sys.stdout.flush()
