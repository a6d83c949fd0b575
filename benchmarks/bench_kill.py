"""Kill `parc run` (all file sinks) at random moments and check what is left (docs/reliability.md).

For each signal (SIGKILL, SIGTERM) and each trial, `parc run` on the simulator with a JSON-lines log (with
per-frame events), the annotated MP4 and a Rerun recording is stopped after a random delay; then the log is read
back, the video is decoded and the Rerun file is opened. Reports, per signal: logs readable, `end` events, videos
playable, the video's lag behind the log (frames and seconds; the issue's target is ≤ 5 s), Rerun files readable,
exit codes. Run with and without an ffmpeg binary (`PARC_FFMPEG=/path/to/ffmpeg`, or `--no-ffmpeg`).

    python benchmarks/bench_kill.py --trials 10
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from parc.sinks.video_files import count_frames


def _rrd_ok(path: Path) -> bool:
    try:
        from rerun.chunk import RrdReader

        return bool(RrdReader(path).stream().to_chunks())
    except Exception:  # unreadable, or rerun missing
        return False


def trial(sig: int, delay: float, work: Path, env: dict[str, str]) -> dict[str, Any]:
    from parc.sinks.jsonl import read_event_log

    log, video, rrd = work / "events.jsonl", work / "out.mp4", work / "run.rrd"
    cmd = [sys.executable, "-m", "parc", "run", "--source", "sim://teadomain?n=3&seed=1", "--no-live"]
    cmd += ["--sink", f"jsonl:{log}?frames=true", "--sink", str(video), "--sink", f"rerun:{rrd}"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not log.exists() and time.monotonic() < deadline:  # started: count the delay from the first event
        time.sleep(0.05)
    time.sleep(delay)
    proc.send_signal(sig)
    code = proc.wait(timeout=180)
    if sig == signal.SIGKILL:
        time.sleep(2.0)  # an ffmpeg child (H.264 path) finishes the file on its own after PARC died
    try:
        ev = read_event_log(log)
        readable, frames_logged = True, len(ev.of_type("frame"))
        ended = bool(ev.of_type("end"))
    except Exception:
        readable, frames_logged, ended = False, 0, False
    vid = video if video.exists() and count_frames(video) > 0 else video.with_name("out.partial.avi")
    n_video = count_frames(vid) if vid.exists() else 0
    return {
        "code": code,
        "readable": readable,
        "ended": ended,
        "frames_logged": frames_logged,
        "video": vid.name if n_video else None,
        "video_frames": n_video,
        "lag_frames": max(0, frames_logged - n_video),
        "rrd": _rrd_ok(rrd),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--min-s", type=float, default=2.0, help="earliest kill after the first event (s)")
    p.add_argument("--max-s", type=float, default=20.0, help="latest kill after the first event (s)")
    p.add_argument("--no-ffmpeg", action="store_true", help="hide any ffmpeg binary (OpenCV path)")
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    env = dict(os.environ)
    if a.no_ffmpeg:
        env["PARC_FFMPEG"] = "/nonexistent/ffmpeg"
    fps = 30.0
    for sig in (signal.SIGKILL, signal.SIGTERM):
        rows = []
        for _ in range(a.trials):
            with tempfile.TemporaryDirectory() as d:
                rows.append(trial(sig, float(rng.uniform(a.min_s, a.max_s)), Path(d), env))
        lags = np.array([r["lag_frames"] for r in rows], float)
        late = [r for r in rows if r["frames_logged"] >= 5 * fps]  # killed after 5 s of video or more
        name = signal.Signals(sig).name
        print(
            f"{name}: logs readable {sum(r['readable'] for r in rows)}/{len(rows)}, end events "
            f"{sum(r['ended'] for r in rows)}/{len(rows)}, videos playable {sum(r['video_frames'] > 0 for r in rows)}"
            f"/{len(rows)} ({', '.join(sorted({str(r['video']) for r in rows}))}), video lag behind the log "
            f"median {np.median(lags):.0f} / max {lags.max():.0f} frames ({lags.max() / fps:.2f} s), "
            f"rerun readable {sum(r['rrd'] for r in rows)}/{len(rows)}, exit codes {sorted({r['code'] for r in rows})}; "
            f"killed after >= 5 s of video: {len(late)}, of which playable {sum(r['video_frames'] > 0 for r in late)}; "
            f"frames logged at the kill: {sorted(r['frames_logged'] for r in rows)}"
        )
        sys.stdout.flush()


if __name__ == "__main__":
    main()
