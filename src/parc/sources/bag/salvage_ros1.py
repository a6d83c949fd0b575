"""Salvage of a damaged ROS 1 bag (v2.0): its records scanned one by one (connection, message data, chunk)."""

from __future__ import annotations

import contextlib
import struct
from typing import Any

from parc.errors import SourceError
from parc.sources.bag.salvage import SalvageReader, Truncated

__all__ = ["Ros1SalvageReader", "normalize_msgtype", "normalize_topic", "ros1_fields"]


def ros1_fields(raw: bytes | memoryview) -> dict[str, bytes]:
    """The ``name=value`` fields of a ROS 1 record header (each prefixed by its length)."""
    out: dict[str, bytes] = {}
    p = 0
    while p + 4 <= len(raw):
        (n,) = struct.unpack_from("<I", raw, p)
        item = bytes(raw[p + 4 : p + 4 + n])
        key, _, value = item.partition(b"=")
        out[key.decode("utf-8", "replace")] = value
        p += 4 + n
    return out


def normalize_topic(name: str) -> str:
    """``a//b/`` → ``a/b`` (ROS 1 connection headers may carry such names)."""
    return ("/" if name.startswith("/") else "") + "/".join(x for x in name.split("/") if x)


def normalize_msgtype(name: str) -> str:
    """ROS 1 ``pkg/T`` → ROS 2 ``pkg/msg/T``."""
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else name


class Ros1SalvageReader(SalvageReader):
    """A ROS 1 bag read record by record, without its index."""

    ros1 = True

    def _scan(self) -> None:
        data = self._map
        magic = b"#ROSBAG V2.0\n"
        if bytes(data[: len(magic)]) != magic:
            msg = "not a ROS 1 bag (expected '#ROSBAG V2.0')"
            raise SourceError(msg)
        conns: dict[int, str] = {}
        self._ros1_records(data, len(magic), len(data), -1, conns)

    def _ros1_records(self, data: Any, pos: int, end: int, cid_now: int, conns: dict[int, str]) -> None:
        top = cid_now < 0
        where = "file" if top else "chunk"
        while pos < end:
            start = pos
            if pos + 4 > end:
                msg = f"truncated {where}: record at byte {start} is cut off; the rest is lost"
                raise Truncated(msg)
            (hlen,) = struct.unpack_from("<I", data, pos)
            if pos + 4 + hlen + 4 > end:
                msg = f"truncated {where}: record at byte {start} is cut off (header); the rest is lost"
                raise Truncated(msg)
            header = ros1_fields(data[pos + 4 : pos + 4 + hlen])
            (dlen,) = struct.unpack_from("<I", data, pos + 4 + hlen)
            dpos = pos + 8 + hlen
            op = header.get("op", b"\x00")[:1]
            if dpos + dlen > end:
                msg = (
                    f"truncated {where}: record at byte {start} is cut off (needed {dlen} bytes of data, found "
                    f"{end - dpos}); the rest is lost"
                )
                if top and op == b"\x05":  # a cut chunk: read what its first part still holds
                    with contextlib.suppress(Exception):
                        self._ros1_chunk(dpos, end - dpos, header, conns)
                raise Truncated(msg)
            pos = dpos + dlen
            try:
                if op == b"\x05" and top:  # chunk
                    self._ros1_chunk(dpos, dlen, header, conns)
                elif op == b"\x07":  # connection
                    (cid,) = struct.unpack("<I", header["conn"])
                    topic = normalize_topic(header["topic"].decode())
                    fields = ros1_fields(data[dpos : dpos + dlen])
                    msgtype = normalize_msgtype(fields["type"].decode())
                    conns[cid] = topic
                    self._types[topic] = msgtype
                    self._defs.setdefault(msgtype, ("msg", fields.get("message_definition", b"").decode()))
                elif op == b"\x02":  # message data
                    (cid,) = struct.unpack("<I", header["conn"])
                    sec, nsec = struct.unpack("<II", header["time"])
                    if cid in conns:
                        self._records.append((conns[cid], sec * 1_000_000_000 + nsec, cid_now, dpos, dlen))
            except (KeyError, struct.error, UnicodeDecodeError) as err:
                self.notes.append(f"{self.path}: record at byte {start} is corrupt ({err}); skipped")

    def _ros1_chunk(self, off: int, length: int, header: dict[str, bytes], conns: dict[int, str]) -> None:
        comp = header.get("compression", b"none").decode()
        self._scan_chunk(off, length, comp, lambda inner, cid: self._ros1_records(inner, 0, len(inner), cid, conns))
