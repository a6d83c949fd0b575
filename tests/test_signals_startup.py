"""Issue 22 item 5: stop signals are handled from the first instruction of PARC's code (``parc.__main__``). A SIGTERM / SIGHUP / SIGINT at any moment
after exec ends ``parc run`` with 128 + n and no traceback; when the event log was opened, it ends with ``end``;
no ``ResourceWarning`` on any path."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONWARNINGS"] = "always::ResourceWarning"
    return env


def _stop_after(delay: float, sig: int, log: Path) -> tuple[int, str]:
    args = [sys.executable, "-m", "parc", "run", "--source", "sim://teadomain?n=1&seed=3", "--sink", str(log), "--no-live"]
    proc = subprocess.Popen(args, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        time.sleep(delay)
        if proc.poll() is None:
            proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=30)
    return proc.returncode, err


@pytest.mark.subprocess
@pytest.mark.parametrize(
    ("delay", "sig"),
    [(0.0, signal.SIGTERM), (0.02, signal.SIGTERM), (0.15, signal.SIGHUP), (0.4, signal.SIGINT), (1.2, signal.SIGTERM), (2.0, signal.SIGHUP), (3.5, signal.SIGTERM)],
)
def test_stop_at_any_moment_after_exec(delay: float, sig: int, tmp_path: Path) -> None:
    log = tmp_path / "events.jsonl"
    code, err = _stop_after(delay, sig, log)
    assert "Traceback" not in err and "ResourceWarning" not in err and "internal error" not in err, err
    if code == 0:  # the run ended before the signal (a fast machine): nothing to check but the log
        assert json.loads(log.read_text().splitlines()[-1])["type"] == "end"
        return
    if code == -sig:  # the signal came while the interpreter itself started, before any PARC code ran (how long
        # that takes depends on the machine's load): the promise is that no output was opened yet
        assert not log.exists(), err
        return
    assert code == 128 + sig, err
    if log.exists() and log.stat().st_size:
        last = json.loads(log.read_text().splitlines()[-1])
        assert last["type"] == "end" and last.get("stopped_by") == signal.Signals(sig).name, log.read_text()[-300:]


def test_entry_installs_the_handlers_before_importing_the_cli(monkeypatch: pytest.MonkeyPatch) -> None:
    import parc.__main__ as entry_module
    from parc import runtime

    seen: list[object] = []

    def fake_main() -> int:
        seen.append(signal.getsignal(signal.SIGTERM))
        raise runtime.StopRequested(signal.SIGTERM)

    import parc.cli

    monkeypatch.setattr(parc.cli, "main", fake_main)
    old = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)}
    try:
        assert entry_module.entry() == 143
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    assert seen and seen[0] is runtime._handler


_EXIT_PATHS = {
    "exit 0": ["library", "validate", "teadomain"],
    "exit 2, bad input": ["recognize", "teadomain", "{d}/missing.txt"],
    "exit 2, event log on a full device": ["run", "--source", "sim://teadomain?n=1&width=64&height=48", "--sink",
                                           "jsonl:/dev/full", "--no-live"],
    "exit 2, locked output": ["run", "--source", "sim://teadomain?n=1&width=64&height=48", "--sink",
                              "{d}/events.jsonl", "--no-live", "--max-frames", "5"],
    "exit 2, bag refused by --max-frames": ["sim", "teadomain", "-o", "{d}/run.mcap", "--max-frames", "5"],
    "exit 0, video and event log": ["run", "--source", "sim://teadomain?n=1&width=64&height=48", "--sink",
                                    "{d}/events.jsonl", "-o", "{d}/out.avi", "--no-live", "--max-frames", "20"],
}


@pytest.mark.subprocess
@pytest.mark.parametrize("path", sorted(_EXIT_PATHS))
def test_no_resource_warning_on_any_exit_path(path: str, tmp_path: Path) -> None:
    """Round 2: with every ResourceWarning shown (``PYTHONWARNINGS=always::ResourceWarning``), no exit path of the
    CLI leaves a file, a socket or a subprocess unclosed (a success, an input error, a full device, a lock held by
    another run, a refused simulation, a run writing a video)."""
    from parc.runtime import OutputLock

    args = [a.replace("{d}", str(tmp_path)) for a in _EXIT_PATHS[path]]
    with OutputLock(tmp_path / "events.jsonl", folder=False) if "locked" in path else contextlib.nullcontext():
        proc = subprocess.run([sys.executable, "-m", "parc", *args], env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == (0 if path.startswith("exit 0") else 2), proc.stderr[-2000:]
    assert "ResourceWarning" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]
