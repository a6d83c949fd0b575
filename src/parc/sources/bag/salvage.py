"""The record-by-record scan of a damaged bag (shared part; one module per format scans its records).

The scan trusts neither the file's index nor its summary. It keeps only offsets (the file is memory-mapped;
chunks are decompressed again when read, the last few kept in a small cache), so a damaged multi-gigabyte
recording does not need that much memory. A chunk cut short is decompressed as far as it goes.
"""

from __future__ import annotations

import bz2
import contextlib
import mmap
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from parc.errors import SourceError, require
from parc.sources.bag.base import Reader, Topic

__all__ = ["SalvageReader", "Truncated", "partial_decompress"]


def partial_decompress(name: str, data: bytes) -> bytes:
    """As much of a cut-off compressed block as can be decoded."""
    name = name.lower()
    if name in ("", "none"):
        return data
    if name == "lz4":
        lz4f: Any = require("lz4.frame", "ros")
        return bytes(lz4f.LZ4FrameDecompressor().decompress(data))
    if name == "bz2":
        return bz2.BZ2Decompressor().decompress(data)
    if name == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            zstd = require("backports.zstd", "ros")
        return bytes(zstd.ZstdDecompressor().decompress(data))
    return b""


class Truncated(Exception):
    """The file (or a chunk) ends inside a record; the message says where."""


class SalvageReader(Reader):
    """Sequential scan of an MCAP or ROS 1 file that trusts neither its index nor its summary.

    The scan keeps only offsets (the file is memory-mapped; chunks are decompressed again when read, the
    last few kept in a small cache), so a damaged multi-gigabyte recording does not need that much memory.
    """

    #: ROS 1 serialisation (else CDR); set by the format's subclass
    ros1: bool = False

    def __init__(self, path: Path, why: str) -> None:
        ts: Any = require("rosbags.typesys", "ros")
        self.path = path
        self.notes = [f"{path}: index unreadable ({why}); scanned the file record by record"]
        # (topic, time, chunk id or -1 for the file itself, offset, length)
        self._records: list[tuple[str, int, int, int, int]] = []
        self._chunks: list[tuple[int, int, str]] = []  # (offset in file, compressed length, compression)
        self._cache: dict[int, bytes] = {}
        self._types: dict[str, str] = {}  # topic -> msgtype
        self._typestore = ts.get_typestore(ts.Stores.EMPTY)
        self._fallback = ts.get_typestore(ts.Stores.ROS1_NOETIC if self.ros1 else ts.Stores.ROS2_HUMBLE)
        self._defs: dict[str, tuple[str, str]] = {}  # msgtype -> (format, text)
        self._fh = path.open("rb")
        try:
            self._map: Any = mmap.mmap(self._fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:  # empty file
            self._map = b""
        try:
            self._scan()
        except Truncated as err:
            self.notes.append(f"{path}: {err}")
        except BaseException:
            self.close()
            raise
        self._register()
        counts: dict[str, int] = {}
        for rec in self._records:
            counts[rec[0]] = counts.get(rec[0], 0) + 1
        self.topics = {t: Topic(t, self._types[t], counts.get(t, 0)) for t in self._types}
        self._records.sort(key=lambda r: r[1])

    def close(self) -> None:
        with contextlib.suppress(Exception):
            if not isinstance(self._map, bytes):
                self._map.close()
        with contextlib.suppress(Exception):
            self._fh.close()

    def _register(self) -> None:
        ts: Any = require("rosbags.typesys", "ros")
        types: dict[str, Any] = {}
        for msgtype, (fmt, text) in self._defs.items():
            try:
                if fmt == "idl":
                    types.update(ts.get_types_from_idl(text))
                else:
                    types.update(ts.get_types_from_msg(text, msgtype))
            except Exception as err:
                self.notes.append(f"{self.path}: definition of {msgtype} unreadable ({err}); using the default one")
        with contextlib.suppress(Exception):
            self._typestore.register(types)

    def _deserialize(self, raw: bytes, msgtype: str) -> Any:
        for store in (self._typestore, self._fallback):
            if msgtype in store.types:
                if self.ros1:
                    return store.deserialize_ros1(raw, msgtype)
                return store.deserialize_cdr(raw, msgtype)
        msg = f"no definition for message type {msgtype}"
        raise SourceError(msg)

    def _chunk(self, cid: int) -> bytes:
        got = self._cache.get(cid)
        if got is None:
            off, length, comp = self._chunks[cid]
            got = partial_decompress(comp, bytes(self._map[off : off + length]))
            if len(self._cache) >= 4:
                self._cache.pop(next(iter(self._cache)))
            self._cache[cid] = got
        return got

    def _payload(self, cid: int, off: int, length: int) -> bytes:
        if cid < 0:
            return bytes(self._map[off : off + length])
        return self._chunk(cid)[off : off + length]

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        for topic, t, cid, off, length in self._records:
            if topic not in topics:
                continue
            try:
                msg = self._deserialize(self._payload(cid, off, length), self._types[topic])
            except Exception as err:
                self.notes.append(f"{self.path}: {topic} message at t={t} ns could not be decoded: {err}")
                continue
            yield topic, t, msg

    def _scan_chunk(self, off: int, length: int, comp: str, records: Callable[[bytes, int], None]) -> None:
        """Register the chunk at ``off`` and scan its records with ``records(decompressed, chunk id)``."""
        cid = len(self._chunks)
        self._chunks.append((off, length, comp))
        try:
            inner = self._chunk(cid)
        except Exception as err:
            self.notes.append(f"{self.path}: chunk at byte {off} could not be decompressed ({err}); skipped")
            return
        try:
            records(inner, cid)
        except Truncated as err:
            self.notes.append(f"{self.path}: chunk at byte {off}: {err}")
        finally:
            self._cache.pop(cid, None)

    def _scan(self) -> None:
        """Fill ``_records``, ``_chunks``, ``_types`` and ``_defs`` from the file (raise Truncated where it ends)."""
        raise NotImplementedError
