"""Where trials run: in-process, on a process pool (default) or on a Dask distributed cluster.

Every backend is a :class:`concurrent.futures.Executor`; results are put back in trial order, so the
output is identical whatever the executor (each trial carries its own seed).

>>> from parc.scoring.executor import open_executor
>>> with open_executor(workers=1) as ex:
...     ex.submit(sum, [1, 2]).result()
3
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, TypeVar

from parc.errors import ConfigError, require
from parc.scoring.progress import Progress

__all__ = ["SerialExecutor", "default_workers", "exit_with_parent", "open_executor", "run_tasks", "stream_tasks"]

T = TypeVar("T")
R = TypeVar("R")


class SerialExecutor(cf.Executor):
    """Runs each call at submit time in the calling process (``--workers 1``).

    Errors are delivered by ``.result()``, like any executor's; an interrupt (Ctrl-C) stops at once.
    """

    def submit(self, fn: Callable[..., R], /, *args: Any, **kwargs: Any) -> cf.Future[R]:
        fut: cf.Future[R] = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as err:
            fut.set_exception(err)
        return fut


def exit_with_parent(parent: int, period_s: float = 1.0) -> None:
    """Worker initializer: end this worker process once ``parent`` (the process that started it) is gone.

    A pool's workers wait on their task queue, whose pipe they also hold open: when ``parc eval --workers 2`` is
    killed (``kill -9``, or a crash that skips the pool's shutdown) they would wait there forever, each holding
    its memory. A daemon thread checks the parent every ``period_s`` seconds (negligible work) and exits.
    """

    def watch() -> None:
        while True:
            time.sleep(period_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="parc-parent-watch", daemon=True).start()


def default_workers() -> int:
    """One worker per CPU the process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def open_executor(
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout_s: float = 10.0,
    start_method: str | None = None,
) -> Iterator[cf.Executor]:
    """An executor: Dask cluster at ``scheduler``; else ``workers`` processes (1 → in-process).

    ``start_method``: how worker processes start (``"spawn"`` for work whose native libraries are not safe to
    fork once loaded, e.g. MediaPipe and OpenCV's DNN threads in the video evaluation); None: the platform's."""
    if scheduler:
        distributed: Any = require("distributed", "bench")
        try:
            client = distributed.Client(scheduler, timeout=f"{connect_timeout_s}s", set_as_default=False)
        except (OSError, TimeoutError) as err:
            msg = f"--scheduler {scheduler}: cannot connect to a Dask scheduler there ({err})"
            raise ConfigError(msg) from err
        try:
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    n = default_workers() if workers is None else workers
    if n < 1:
        msg = f"--workers: expected a number of worker processes >= 1, found {n}"
        raise ConfigError(msg)
    if n == 1:
        yield SerialExecutor()
        return
    import multiprocessing

    ctx = multiprocessing.get_context(start_method) if start_method else None
    # each worker ends when this process is gone (kill -9 leaves no worker waiting on its queue)
    pool = cf.ProcessPoolExecutor(
        max_workers=n, mp_context=ctx, initializer=exit_with_parent, initargs=(os.getpid(),)
    )
    try:
        yield pool
    except BaseException:  # interrupted or failed: do not wait for the batches still running
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def run_tasks(
    executor: cf.Executor,
    fn: Callable[[T], list[R]],
    tasks: Sequence[T],
    *,
    sizes: Sequence[int] | None = None,
    progress: Progress | None = None,
    on_done: Callable[[int, list[R]], None] | None = None,
) -> list[R]:
    """``fn`` over ``tasks`` on ``executor``; the concatenated results in task order.

    ``sizes`` (trials per task) drives the progress bar; by default each task counts 1. ``on_done(i,
    results)`` is called in this process as each task finishes (e.g. to save partial results).
    """
    out: list[list[R] | None] = [None] * len(tasks)
    if isinstance(executor, SerialExecutor):  # one at a time, each reported as soon as it is done
        for i, t in enumerate(tasks):
            res = fn(t)
            out[i] = res
            if on_done is not None:
                on_done(i, res)
            if progress is not None:
                progress.update(sizes[i] if sizes is not None else 1)
        return [r for part in out if part is not None for r in part]
    futures = {executor.submit(fn, t): i for i, t in enumerate(tasks)}
    try:
        for fut in cf.as_completed(futures):
            i = futures[fut]
            res = fut.result()
            out[i] = res
            if on_done is not None:
                on_done(i, res)
            if progress is not None:
                progress.update(sizes[i] if sizes is not None else 1)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise
    return [r for part in out if part is not None for r in part]


def stream_tasks(
    executor: cf.Executor, fn: Callable[[T], R], tasks: Iterable[T], *, window: int = 8
) -> Iterator[tuple[T, R]]:
    """``(task, fn(task))`` for each of ``tasks`` in their order, with at most ``window`` tasks submitted and not
    yet given back: ``tasks`` may be a generator (read as the work goes), and neither the tasks nor the results
    pile up, whatever their number (memory bounded by ``window``). A task that finished early waits for the ones
    before it, so the caller sees the order of ``tasks`` (what makes sums over the results reproducible). When
    the caller stops (an error, an interrupt, ``close()``), the tasks still queued are cancelled."""
    if isinstance(executor, SerialExecutor):  # nothing to overlap: one at a time, no future kept
        for t in tasks:
            yield t, fn(t)
        return
    pending: deque[tuple[T, cf.Future[R]]] = deque()
    try:
        for t in tasks:
            pending.append((t, executor.submit(fn, t)))
            if len(pending) >= max(1, window):
                t0, fut = pending.popleft()
                yield t0, fut.result()
        while pending:
            t0, fut = pending.popleft()
            yield t0, fut.result()
    finally:
        for _, fut in pending:
            fut.cancel()
