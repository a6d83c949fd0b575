"""What docs/reliability.md promises, checked with real processes and real signals.

- kill -9 at a moment: the event log reads back (at most a partial last line), the video plays up to the kill;
- SIGTERM / SIGHUP: handled like Ctrl-C: outputs flushed, ``end`` event (with ``stopped_by``), Rerun recording
  complete, MP4 finished, exit 128 + n;
- write errors (full disk, /dev/full): non-zero exit and the path in the message, never exit 0;
- one writer per output folder: a second run into the same ``--out`` is refused with a clear message, unless
  ``--force``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from conftest import tiny_tmpfs
from parc.runtime import OutputLock, OutputLockedError, sink_output_path
from parc.sinks.jsonl import read_event_log
from parc.sinks.video_files import count_frames

cv2 = pytest.importorskip("cv2")

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    env["PARC_FFMPEG"] = "/nonexistent/ffmpeg"  # the OpenCV path unless a test asks for ffmpeg
    env.update(extra)
    return env


def _parc(*args: str, **env: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "parc", *args],
        env=_env(**env),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def _wait_for(pred: object, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():  # type: ignore[operator]
            return
        time.sleep(0.05)
    pytest.fail("the run did not get far enough in time")


def _observations(log: Path) -> int:
    try:
        return log.read_bytes().count(b'"type":"observation"')
    except OSError:
        return 0


@contextlib.contextmanager
def _reaped(proc: subprocess.Popen[str]) -> Iterator[subprocess.Popen[str]]:
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=60)


@pytest.mark.subprocess
@pytest.mark.slow
@pytest.mark.parametrize("ffmpeg", [False, True], ids=["opencv", "ffmpeg"])
def test_kill_9_leaves_a_readable_log_and_a_playable_video(tmp_path: Path, ffmpeg: bool) -> None:
    from parc.sinks.video import find_ffmpeg

    env: dict[str, str] = {}
    if ffmpeg:
        exe = find_ffmpeg()
        if exe is None:
            pytest.skip("no ffmpeg binary installed (PARC_FFMPEG, PATH or imageio-ffmpeg)")
        env["PARC_FFMPEG"] = exe
    out = tmp_path / "demo"
    with _reaped(_parc("demo", "--headless", "--out", str(out), "-n", "2", **env)) as proc:
        _wait_for(lambda: _observations(out / "events.jsonl") >= 2)
        time.sleep(1.0)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    if ffmpeg:
        time.sleep(2.0)  # the ffmpeg child finishes the file on its own once PARC is gone
    log = read_event_log(out / "events.jsonl")  # readable: at most a partial last line, dropped
    assert len(log.of_type("observation")) >= 2 and not log.of_type("end")
    video = out / "annotated.mp4" if ffmpeg else out / "annotated.partial.avi"
    assert count_frames(video) >= 30  # plays up to (about) the kill: buffered frames only are lost
    if not ffmpeg:
        assert not (out / "annotated.mp4").exists()  # no unplayable MP4 at the promised path


@pytest.mark.subprocess
@pytest.mark.slow
def test_sigterm_flushes_every_sink_and_exits_143(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    log, video, rrd = tmp_path / "events.jsonl", tmp_path / "out.mp4", tmp_path / "run.rrd"
    args = ["run", "--source", "sim://teadomain?n=2&seed=1", "--sink", str(log), "--sink", str(video)]
    with _reaped(_parc(*args, "--sink", f"rerun:{rrd}", "--no-live")) as proc:
        _wait_for(lambda: _observations(log) >= 1)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted (SIGTERM)" in err and "Traceback" not in err
    events = read_event_log(log)
    assert not events.truncated
    (end,) = events.of_type("end")
    assert end["stopped_by"] == "SIGTERM" and end["frames"] > 0
    assert count_frames(video) >= end["frames"] - 1 and not (tmp_path / "out.partial.avi").exists()
    entities = {c.entity_path for c in RrdReader(rrd).stream().to_chunks()}
    assert "/camera/image" in entities and "/goals/TeaMaking" in entities


@pytest.mark.subprocess
@pytest.mark.slow
def test_sighup_is_handled_like_ctrl_c(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    with _reaped(_parc("demo", "--headless", "--out", str(out), "-n", "2", "--no-video")) as proc:
        _wait_for(lambda: _observations(out / "events.jsonl") >= 1)
        proc.send_signal(signal.SIGHUP)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGHUP, err
    (end,) = read_event_log(out / "events.jsonl").of_type("end")
    assert end["stopped_by"] == "SIGHUP"


@pytest.mark.subprocess
def test_event_log_on_a_full_device_fails_with_the_path(tmp_path: Path) -> None:
    proc = _parc("run", "--source", "sim://teadomain?n=1", "--sink", "jsonl:/dev/full", "--no-live")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and "/dev/full" in err and "No space left" in err
    assert "Traceback" not in err and "internal error" not in err


@pytest.mark.subprocess
@pytest.mark.slow
@pytest.mark.parametrize("name", ["out.avi", "out.mp4"])
def test_video_on_a_full_disk_fails_with_the_path(tmp_path: Path, name: str) -> None:
    with tiny_tmpfs(tmp_path / "mnt", "300k") as mnt:
        proc = _parc("run", "--source", "sim://teadomain?n=1", "--sink", str(mnt / name), "--no-live")
        _, err = proc.communicate(timeout=180)
    assert proc.returncode == 2, err
    assert "no space left on the device" in err and str(mnt) in err


@pytest.mark.subprocess
def test_read_only_output_folder_fails_with_the_path(tmp_path: Path) -> None:
    with tiny_tmpfs(tmp_path / "mnt", "1m", ro=True) as mnt:
        proc = _parc("demo", "--headless", "--out", str(mnt / "demo"), "-n", "1")
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2 and str(mnt / "demo") in err and "Read-only" in err, err


@pytest.mark.subprocess
@pytest.mark.slow
def test_second_run_into_the_same_folder_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    with _reaped(_parc("demo", "--headless", "--out", str(out), "-n", "2", "--no-video")) as first:
        _wait_for(lambda: (out / ".parc-lock").is_file() and (out / "events.jsonl").is_file())
        second = _parc("demo", "--headless", "--out", str(out), "-n", "1", "--no-video")
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2
        assert "another PARC run is writing into this output folder" in err and f"pid {first.pid}" in err
        assert "--force" in err
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=120)
    log = read_event_log(out / "events.jsonl")  # one writer: every line whole
    assert not log.truncated and [e["type"] for e in log].count("header") == 1
    assert not (out / ".parc-lock").exists()  # released at the end


def test_lock_is_exclusive_released_and_forcible(tmp_path: Path) -> None:
    with OutputLock(tmp_path, folder=True) as lock:
        assert lock.held and lock.path == tmp_path / ".parc-lock"
        with pytest.raises(OutputLockedError, match=f"pid {os.getpid()}"):
            OutputLock(tmp_path, folder=True).acquire()
        with pytest.warns(UserWarning, match="writing anyway"):
            forced = OutputLock(tmp_path, folder=True, force=True).acquire()
        assert not forced.held
    assert not lock.held and not (tmp_path / ".parc-lock").exists()
    with OutputLock(tmp_path / "events.jsonl", folder=False) as lk:  # a file: a hidden lock beside it
        assert lk.path == tmp_path / ".events.jsonl.parc-lock"


def test_sink_output_paths() -> None:
    assert sink_output_path("events.jsonl") == Path("events.jsonl")
    assert sink_output_path("jsonl:log.txt?frames=true") == Path("log.txt")
    assert sink_output_path("rerun:run.rrd") == Path("run.rrd")
    assert sink_output_path("video:out.mp4") == Path("out.mp4")
    assert sink_output_path("rerun:live") is None and sink_output_path("ros2:7") is None
