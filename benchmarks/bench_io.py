"""I/O throughput: writing and reading 640×480 RGB-D frames as bags, the JSON-lines log, DDS publish.

    python benchmarks/bench_io.py [--frames 60]

Prints frames per second for each bag format (write, then read back through BagSource), events per second
for the JSON-lines sink, and frames per second for DDS image publish → subscribe on loopback (one process).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from parc.events import FrameResult
from parc.frames import CameraIntrinsics, Frame
from parc.perception.types import Detections, Observation
from parc.recognition.belief import GoalBelief


def frames(n: int) -> list[Frame]:
    rng = np.random.default_rng(0)
    color = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    depth = rng.integers(300, 4000, (480, 640), dtype=np.uint16)
    k = CameraIntrinsics.default()
    return [Frame(color, depth, timestamp_ns=i * 33_333_333, index=i, intrinsics=k) for i in range(n)]


def bench_bags(fs: list[Frame], root: Path) -> None:
    from parc.sinks.bag import write_bag
    from parc.sources.bag import BagSource

    for name in ("run.mcap", "run.db3", "run.bag"):
        path = root / name
        t0 = time.perf_counter()
        write_bag(path, fs)
        tw = time.perf_counter() - t0
        t0 = time.perf_counter()
        with BagSource(path) as src:
            n = sum(1 for _ in src)
        tr = time.perf_counter() - t0
        size = path.stat().st_size / 1e6
        print(f"bag {name:9s} write {len(fs) / tw:7.1f} fps   read {n / tr:7.1f} fps   {size / len(fs):.2f} MB/frame")


def bench_jsonl(root: Path, n: int = 5000) -> None:
    from parc.sinks.jsonl import JsonlSink, read_events

    f = Frame(np.zeros((4, 4, 3), np.uint8), None)
    b = GoalBelief(("Tea", "Coffee", "Chocolate"), (0.5, 0.3, 0.2), (("Hold(mug)", 0.6), ("Hold(kettle)", 0.3)))
    obs = Observation("Hold(mug)", 0, 1, 0.9)
    path = root / "log.jsonl"
    t0 = time.perf_counter()
    with JsonlSink(path) as sink:
        for i in range(n):
            sink.write(FrameResult(f, Detections.empty(), activity=obs, belief=b if i % 2 else None))
    tw = time.perf_counter() - t0
    t0 = time.perf_counter()
    events = read_events(path)
    tr = time.perf_counter() - t0
    print(f"jsonl     write {len(events) / tw:8.0f} events/s (flushed each)   read {len(events) / tr:8.0f} events/s")


def bench_dds(fs: list[Frame]) -> None:
    import threading

    from parc.ros.camera import Ros2ImagePublisher
    from parc.sources.ros2 import Ros2ImageSource

    domain = 150 + os.getpid() % 80
    n = len(fs)
    with Ros2ImageSource(domain, loopback=True, first_timeout_s=20, idle_timeout_s=1.0) as src:
        pub = Ros2ImagePublisher(domain, loopback=True)
        pub.wait_for_subscribers(10)
        spent: list[float] = []

        def run() -> None:
            t0 = time.perf_counter()
            for f in fs:
                pub.publish(f)
                time.sleep(1 / 30)  # a 30 fps camera
            spent.append(time.perf_counter() - t0)

        th = threading.Thread(target=run)
        th.start()
        got = sum(1 for _ in src)
        th.join()
    busy = spent[0] - n / 30
    print(f"dds       640x480 RGB-D at 30 fps: {got}/{n} frames received; publish cost {busy / n * 1000:.1f} ms/frame")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    args = ap.parse_args()
    fs = frames(args.frames)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        bench_bags(fs, root)
        bench_jsonl(root)
        bench_dds(fs)


if __name__ == "__main__":
    main()
