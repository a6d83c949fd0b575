"""Run lifetime: stop signals handled like Ctrl-C, and one writer per output (lock files).

:func:`stop_signals` turns SIGTERM and SIGHUP (what systemd, docker, ``ros2 launch`` and a closed terminal send)
into :class:`StopRequested`, a :class:`KeyboardInterrupt`, so the code that already cleans up after Ctrl-C
(``finally`` blocks closing the sinks: the log's ``end`` event, the Rerun footer, the video's last segment)
runs for them too. The first signal stops the run; later ones are ignored while it cleans up (``kill -9``
still ends it at once). :func:`exit_code` gives the shell convention 128 + signal number (130 for Ctrl-C,
143 for SIGTERM, 129 for SIGHUP) and :func:`stop_reason` the signal's name (the event log's ``end`` event
records it).

:class:`OutputLock` keeps two PARC runs from writing into the same output: an exclusive ``flock`` on a small
hidden file (``DIR/.parc-lock`` for a folder, ``.NAME.parc-lock`` beside a file) that names the holder's
pid, host, start time and command. The kernel releases the lock when the holder dies, even by ``kill -9``, so a
stale file never blocks; ``force=True`` writes anyway (with a warning).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import sys
import time
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import FrameType
from typing import Any

from parc.errors import OutputLockedError, OutputLockWarning, SinkError, StopRequested
from parc.media import FILE_SINK_SUFFIXES

__all__ = [
    "OutputLock",
    "OutputLockedError",
    "StopRequested",
    "exit_code",
    "install_stop_handlers",
    "lock_outputs",
    "resolved_output",
    "sink_output_path",
    "stop_exit_code",
    "stop_reason",
    "stop_signals",
]

STOP_SIGNALS: tuple[int, ...] = tuple(
    s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None
)

_state: dict[str, Any] = {"signal": None, "stopping": False}


def _stopping(signum: int) -> None:
    _state["stopping"] = True
    _state["signal"] = signum
    # A stop raised while Python's import machinery reads a module (a stop during start-up, or during a lazy
    # import) can land between its open and its ``with``: that file, CPython's and not one of PARC's outputs, is
    # then closed by the garbage collector with a ResourceWarning. Only that origin is silenced, only once stopping.
    warnings.filterwarnings("ignore", category=ResourceWarning, module=r"importlib\._bootstrap")


def _handler(signum: int, frame: FrameType | None) -> None:
    if _state["stopping"]:
        return  # already cleaning up: let it finish (kill -9 ends it at once)
    _stopping(signum)
    raise StopRequested(signum)


def _sigint(signum: int, frame: FrameType | None) -> None:
    if _state["stopping"]:
        return
    _stopping(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def stop_signals(signals: Iterable[int] = STOP_SIGNALS) -> Iterator[None]:
    """Within the block, SIGTERM / SIGHUP raise :class:`StopRequested` (and Ctrl-C ``KeyboardInterrupt``) once;
    further stop signals are ignored until the block ends. Outside the main thread it does nothing."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _state["signal"], _state["stopping"] = None, False
    old: dict[int, Any] = {}
    for s in (*signals, signal.SIGINT):
        try:
            old[s] = signal.signal(s, _sigint if s == signal.SIGINT else _handler)
        except (OSError, ValueError):  # pragma: no cover - not settable here
            continue
    try:
        yield
    finally:
        for s, h in old.items():
            with contextlib.suppress(OSError, ValueError, TypeError):
                signal.signal(s, h)
        _state["stopping"] = False


def install_stop_handlers(signals: Iterable[int] = STOP_SIGNALS) -> None:
    """Handle SIGTERM / SIGHUP / SIGINT from process start (``parc.__main__`` calls it before importing the CLI):
    the first raises :class:`StopRequested` (``KeyboardInterrupt`` for SIGINT), later ones are ignored, exactly as
    inside :func:`stop_signals`, which takes over while a run writes its outputs. Main thread only."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return
    for s in (*signals, signal.SIGINT):
        with contextlib.suppress(OSError, ValueError):
            signal.signal(s, _sigint if s == signal.SIGINT else _handler)


def stop_exit_code(err: BaseException) -> int:
    """128 + n for a :class:`StopRequested` of signal n, 130 for a plain ``KeyboardInterrupt``."""
    return 128 + err.signum if isinstance(err, StopRequested) else 128 + int(signal.SIGINT)


def stop_reason() -> str | None:
    """The name of the signal that stopped the current run (``SIGTERM``, ``SIGINT`` …), or None."""
    s = _state["signal"]
    return signal.Signals(s).name if s is not None else None


def exit_code(err: BaseException | None = None) -> int:
    """128 + the number of the signal that stopped the run (130 for a plain Ctrl-C)."""
    if isinstance(err, StopRequested):
        return 128 + err.signum
    s = _state["signal"]
    return 128 + (int(s) if s is not None else int(signal.SIGINT))


def _lock_file(target: Path, *, folder: bool) -> Path:
    return target / ".parc-lock" if folder else target.parent / f".{target.name}.parc-lock"


def resolved_output(target: str | Path) -> Path:
    """The file or folder an output path really names: symbolic links and ``..`` resolved, so that two paths to
    one file take one lock. A dangling symbolic link is refused (writing through it would create a file in
    another folder): :class:`~parc.errors.SinkError` naming both."""
    p = Path(target)
    if p.is_symlink() and not p.exists():
        try:
            dest = str(p.readlink())
        except OSError:
            dest = "?"
        msg = (
            f"{p}: the output is a dangling symbolic link (to {dest}); expected a file or folder, or a new path "
            "(remove the link or point it at an existing file)"
        )
        raise SinkError(msg)
    return Path(os.path.realpath(p))


def _inode_lock_dir() -> Path:
    import tempfile

    return Path(tempfile.gettempdir()) / f"parc-locks-{os.getuid() if hasattr(os, 'getuid') else 0}"


class OutputLock:
    """An exclusive lock on an output folder (``folder=True``) or file (see the module docstring).

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with OutputLock(d, folder=True):
    ...     try:
    ...         OutputLock(d, folder=True).acquire()
    ...     except OutputLockedError as err:
    ...         print("locked")
    locked
    """

    def __init__(self, target: str | Path, *, folder: bool = True, force: bool = False) -> None:
        self.target = Path(target)
        self.folder = folder
        self.force = force
        self.real = resolved_output(self.target)
        self.path = _lock_file(self.real, folder=folder)
        self._fd: int | None = None
        self._extra: list[tuple[int, Path | None]] = []  # (fd, lock file to remove if last) of the extra locks

    def acquire(self) -> OutputLock:
        import fcntl

        what = "folder" if self.folder else "file"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            msg = f"{self.path.parent}: cannot create the output folder ({err.strerror or err})"
            raise SinkError(msg) from err
        for _ in range(5):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as err:
                msg = f"{self.path}: cannot create the lock file of the output {what} ({err.strerror or err})"
                raise SinkError(msg) from err
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = _read_holder(fd)
                os.close(fd)
                if self.force:
                    warnings.warn(
                        f"{self.target}: another PARC run ({holder}) is writing into this output {what}; "
                        "writing anyway (--force): the outputs may be mixed",
                        OutputLockWarning,
                        stacklevel=2,
                    )
                    return self
                msg = (
                    f"{self.target}: another PARC run is writing into this output {what} ({holder}); "
                    f"wait for it to end, choose another output, or pass --force to write anyway (lock: {self.path})"
                )
                raise OutputLockedError(msg) from None
            try:  # the file we locked must still be the one at the path (a finishing holder removes it)
                same = os.fstat(fd).st_ino == self.path.stat().st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            info = {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%d %H:%M:%S"),
                "command": " ".join(sys.argv)[:300],
            }
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
                os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
            self._fd = fd
            try:
                self._extra_locks(fcntl)
            except BaseException:
                self.release()
                raise
            return self
        msg = f"{self.path}: could not take the lock (it kept changing)"
        raise OutputLockedError(msg)

    def _extra_locks(self, fcntl: Any) -> None:
        """A file's lock also takes (1) a lock on its inode when it exists, so a hard link to a file another run
        writes is refused, and (2) a shared lock on its folder's ``.parc-lock``, so a command that owns the
        folder (``parc demo --out DIR``, ``parc sim --out DIR``) and a run writing a file in it exclude each
        other; a folder's lock is exclusive, so it also waits for no shared holder. It is also registered
        (:meth:`_register`), so that a hard link made later to the file this run creates is refused too."""
        if self.folder or self.force:
            return
        self._register(fcntl)
        if self.real.exists():
            st = self.real.stat()
            d = _inode_lock_dir()
            with contextlib.suppress(OSError):
                d.mkdir(mode=0o700, exist_ok=True)
            ino = d / f"{st.st_dev}-{st.st_ino}.lock"
            self._flock_extra(fcntl, ino, fcntl.LOCK_EX, f"the same file (hard link or other path: {self.real})")
        folder_lock = self.real.parent / ".parc-lock"
        self._flock_extra(fcntl, folder_lock, fcntl.LOCK_SH, f"its folder {self.real.parent}")

    def _register(self, fcntl: Any) -> None:
        """Register the file's resolved path in the per-user registry of outputs being written
        (``out-<hash>.lock`` under :func:`_inode_lock_dir`, locked for the run), then refuse when the target
        exists and is the same file (device and inode) as an output another live run registered, or one of the
        files its sink writes meanwhile (:func:`_companions`). The inode lock of :meth:`_extra_locks` covers a file
        that existed when both runs started; this covers one that a run created after taking its lock (an event
        log, a video) and that was then hard-linked to the path of a second run."""
        import hashlib

        d = _inode_lock_dir()
        with contextlib.suppress(OSError):
            d.mkdir(mode=0o700, exist_ok=True)
        mine = d / f"out-{hashlib.sha1(str(self.real).encode()).hexdigest()[:20]}.lock"
        try:
            fd = os.open(mine, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError:
            return  # no registry here: the path and inode locks still hold
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)  # the same path is registered by another run: its own lock refuses that case
            return
        info = {"path": str(self.real), "pid": os.getpid(), "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%d %H:%M:%S"), "command": " ".join(sys.argv)[:300]}
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
        self._extra.append((fd, mine))
        try:
            st = self.real.stat()
        except OSError:
            return  # a new file: nothing can be linked to it yet
        for entry in d.glob("out-*.lock"):
            if entry == mine:
                continue
            other = _live_registration(fcntl, entry)
            if other is None:
                continue
            for q in _companions(Path(other["path"])):
                try:
                    qs = q.stat()
                except OSError:
                    continue
                if (qs.st_dev, qs.st_ino) == (st.st_dev, st.st_ino):
                    holder = _holder_text(other)
                    msg = (
                        f"{self.target}: another PARC run is writing into the same file (hard link or other path: {q}) "
                        f"({holder}); wait for it to end, choose another output, or pass --force to write anyway"
                    )
                    raise OutputLockedError(msg)

    def _flock_extra(self, fcntl: Any, path: Path, mode: int, what: str) -> None:
        for _ in range(5):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError:
                return  # a folder we cannot write a lock into: the file's own lock still holds
            try:
                fcntl.flock(fd, mode | fcntl.LOCK_NB)
            except OSError:
                holder = _read_holder(fd)
                os.close(fd)
                msg = (
                    f"{self.target}: another PARC run is writing into {what} ({holder}); wait for it to end, "
                    f"choose another output, or pass --force to write anyway (lock: {path})"
                )
                raise OutputLockedError(msg) from None
            try:  # still the file at the path (its last holder may have just removed it)
                same = os.fstat(fd).st_ino == path.stat().st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._extra.append((fd, path))
                return
            os.close(fd)

    def release(self) -> None:
        for efd, epath in reversed(self._extra):
            import fcntl

            try:  # the last holder removes the extra lock file
                fcntl.flock(efd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                if epath is not None:
                    with contextlib.suppress(OSError):
                        epath.unlink()
            except OSError:
                pass
            with contextlib.suppress(OSError):
                os.close(efd)
        self._extra = []
        fd, self._fd = self._fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        with contextlib.suppress(OSError):
            os.close(fd)

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _companions(path: Path) -> list[Path]:
    """The files a sink writes for the output ``path`` while it runs: the path itself, and for a video the hidden
    MP4 renamed into place at the end (``.NAME.writing.mp4``) and its crash-safe copy (``STEM.partial.avi``), as
    :mod:`parc.sinks.video` names them."""
    out = [path]
    if path.suffix.lower() in (".mp4", ".avi", ".mkv", ".mov", ".webm"):
        out += [path.with_name(f".{path.name}.writing{path.suffix}"), path.with_name(path.stem + ".partial.avi")]
    return out


def _live_registration(fcntl: Any, entry: Path) -> dict[str, Any] | None:
    """The registration in ``entry`` when a live run holds it (its flock is taken), else None."""
    try:
        fd = os.open(entry, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:  # held: a live run
            try:
                info = json.loads(os.pread(fd, 4096, 0).decode("utf-8", "replace") or "{}")
            except (OSError, ValueError):
                return None
            return info if isinstance(info, dict) and isinstance(info.get("path"), str) else None
        return None  # nobody holds it: a run that ended (its file is removed by the last holder)
    finally:
        os.close(fd)


def _read_holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode("utf-8", "replace") or "{}")
    except (OSError, ValueError):
        info = {}
    return _holder_text(info)


def _holder_text(info: Any) -> str:
    if not isinstance(info, dict) or "pid" not in info:
        return "holder unknown"
    cmd = f", command: {info['command']}" if info.get("command") else ""
    return f"pid {info['pid']} on {info.get('host', '?')}, since {info.get('started', '?')}{cmd}"


def sink_output_path(spec: str) -> Path | None:
    """The file a sink spec (``events.jsonl``, ``jsonl:PATH``, ``video:PATH``, ``rerun:PATH.rrd``) writes, or None
    (``ros2``, ``rerun:live`` …)."""
    base = spec.partition("?")[0]
    kind, sep, target = base.partition(":")
    if sep and not (len(kind) == 1 and kind.isalpha()):
        if kind.lower() not in ("jsonl", "video", "rerun") or not target:
            return None
        if kind.lower() == "rerun" and not target.lower().endswith(".rrd"):
            return None
        return Path(target)
    return Path(base) if base.lower().endswith(FILE_SINK_SUFFIXES) else None


@contextlib.contextmanager
def lock_outputs(
    *, folders: Iterable[Path] = (), files: Iterable[Path] = (), force: bool = False
) -> Iterator[list[OutputLock]]:
    """Hold :class:`OutputLock` on every folder and file for the block (released at its end, in any case); a
    folder that the lock itself created is removed at the end when the block left it empty (a refused run)."""
    locks: list[OutputLock] = []
    made: list[Path] = []
    try:
        seen: set[Path] = set()
        for p, is_folder in [*((Path(f), True) for f in folders), *((Path(f), False) for f in files)]:
            key = resolved_output(p)
            if key in seen or str(key).startswith("/dev/"):
                continue
            seen.add(key)
            if is_folder and not key.exists():
                made.append(key)
            locks.append(OutputLock(p, folder=is_folder, force=force).acquire())
        yield locks
    finally:
        for lk in locks:
            lk.release()
        for d in made:
            with contextlib.suppress(OSError):
                d.rmdir()  # only when empty
