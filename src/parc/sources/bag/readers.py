"""Opening a bag: rosbags' ``AnyReader``, or — when the index or summary is unreadable — a record-by-record scan."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from parc.errors import SourceError, require
from parc.sources.bag.base import Reader, Topic
from parc.sources.bag.salvage import SalvageReader
from parc.sources.bag.salvage_mcap import McapSalvageReader
from parc.sources.bag.salvage_ros1 import Ros1SalvageReader

__all__ = ["RosbagsReader", "open_reader"]


class RosbagsReader(Reader):
    """A bag read through ``rosbags.highlevel.AnyReader`` (ROS 1, ROS 2 SQLite and MCAP, files or folders)."""

    def __init__(self, path: Path) -> None:
        hl: Any = require("rosbags.highlevel", "ros")
        ts: Any = require("rosbags.typesys", "ros")
        self.path = path
        self.notes = []
        self._reader = hl.AnyReader([path], default_typestore=ts.get_typestore(ts.Stores.ROS2_HUMBLE))
        self._reader.open()
        self.topics = {
            name: Topic(name, str(info.msgtype), int(info.msgcount)) for name, info in self._reader.topics.items()
        }

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        conns = [c for c in self._reader.connections if c.topic in topics]
        if not conns:
            return
        gen = self._reader.messages(connections=conns)
        while True:
            try:
                con, t, raw = next(gen)
            except StopIteration:
                return
            except Exception as err:  # corrupt chunk / page: keep what was read
                self.notes.append(f"{self.path}: stopped reading at a damaged part of the bag: {err}")
                return
            try:
                msg = self._reader.deserialize(raw, con.msgtype)
            except Exception as err:
                self.notes.append(f"{self.path}: {con.topic} message at t={t} ns could not be decoded: {err}")
                continue
            yield con.topic, int(t), msg

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._reader.close()


def open_reader(path: Path) -> Reader:
    """A reader for the bag at ``path``; a damaged MCAP or ROS 1 file is scanned record by record."""
    try:
        return RosbagsReader(path)
    except ImportError:
        raise
    except Exception as err:
        first = err
    salvage: type[SalvageReader] | None = None
    target = path
    if path.is_dir():
        files = sorted(path.glob("*.mcap"))
        if files:
            salvage, target = McapSalvageReader, files[0]
    elif path.suffix == ".mcap":
        salvage = McapSalvageReader
    elif path.suffix == ".bag":
        salvage = Ros1SalvageReader
    if salvage is None:
        msg = f"{path}: cannot read this bag: {first}"
        raise SourceError(msg) from first
    try:
        return salvage(target, str(first))
    except Exception as err:  # the cause: the reader's own error when the scan's is ours, else the scan's
        msg = f"{path}: cannot read this bag: {first} (and a record-by-record scan failed: {err})"
        raise SourceError(msg) from (first if isinstance(err, SourceError) else err)
