"""The worker pool of ``--workers N`` never outlives its parent: after ``kill -9`` of the process that opened it,
the workers end (they used to wait on their task queue forever, each holding its memory)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from parc.scoring.executor import open_executor

_PARENT = """
import os, sys, time
from parc.scoring.executor import open_executor
with open_executor(workers=2, start_method=sys.argv[1]) as ex:
    pids = sorted({ex.submit(os.getpid).result() for _ in range(8)})
    print(" ".join(map(str, pids)), flush=True)
    time.sleep(600)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (ended, not yet reaped by init) counts as gone
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split(")")[-1].split()[0] == "Z")


@pytest.mark.subprocess
@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_workers_end_when_their_parent_is_killed(start_method: str) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    with subprocess.Popen([sys.executable, "-c", _PARENT, start_method], stdout=subprocess.PIPE, text=True, env=env) as proc:
        try:
            assert proc.stdout is not None
            workers = [int(p) for p in proc.stdout.readline().split()]
            assert workers and all(_alive(p) for p in workers)
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
    deadline = time.monotonic() + 60  # the watch checks every second; generous on a loaded machine
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in workers if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed parent"


def test_a_pool_still_runs_and_shuts_down_normally() -> None:
    with open_executor(workers=2) as ex:
        assert sorted(ex.map(abs, [-1, -2, 3])) == [1, 2, 3]
