"""Salvage of a damaged MCAP file: its records scanned one by one (Schema, Channel, Message, Chunk)."""

from __future__ import annotations

import contextlib
import struct
from typing import Any

from parc.errors import SourceError
from parc.sources.bag.salvage import SalvageReader, Truncated

__all__ = ["McapSalvageReader"]


class McapSalvageReader(SalvageReader):
    """An MCAP file read record by record, without its index or summary."""

    ros1 = False

    def _scan(self) -> None:
        data = self._map
        if bytes(data[:8]) != b"\x89MCAP0\r\n":
            msg = "not an MCAP file (bad magic)"
            raise SourceError(msg)
        schemas: dict[int, tuple[str, str, str]] = {}
        channels: dict[int, tuple[str, int]] = {}
        self._mcap_records(data, 8, len(data), -1, schemas, channels)

    def _mcap_records(
        self,
        data: Any,
        pos: int,
        end: int,
        cid_now: int,
        schemas: dict[int, tuple[str, str, str]],
        channels: dict[int, tuple[str, int]],
    ) -> None:
        top = cid_now < 0

        def string(p: int) -> tuple[str, int]:
            (n,) = struct.unpack_from("<I", data, p)
            return bytes(data[p + 4 : p + 4 + n]).decode("utf-8", "replace"), p + 4 + n

        while pos + 9 <= end:
            op = data[pos]
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            body = pos + 9
            if body + length > end:
                where = "file" if top else "chunk"
                msg = f"truncated {where}: record at byte {pos} (opcode 0x{op:02x}) is cut off; the rest is lost"
                if op == 0x06 and top:  # a cut chunk: read what its first part still holds
                    with contextlib.suppress(Exception):
                        comp, p = string(body + 28)
                        self._mcap_chunk(p + 8, end - (p + 8), comp, schemas, channels)
                raise Truncated(msg)
            try:
                if op == 0x03:  # Schema
                    (sid,) = struct.unpack_from("<H", data, body)
                    name, p = string(body + 2)
                    enc, p = string(p)
                    (n,) = struct.unpack_from("<I", data, p)
                    schemas[sid] = (name, enc, bytes(data[p + 4 : p + 4 + n]).decode("utf-8", "replace"))
                elif op == 0x04:  # Channel
                    chan, sid = struct.unpack_from("<HH", data, body)
                    topic, _ = string(body + 4)
                    channels[chan] = (topic, sid)
                    if sid in schemas:
                        name, enc, text = schemas[sid]
                        self._types[topic] = name
                        self._defs.setdefault(name, ("idl" if "idl" in enc else "msg", text))
                elif op == 0x05:  # Message
                    chan, _seq, log_time = struct.unpack_from("<HIQ", data, body)
                    if chan in channels:
                        self._records.append((channels[chan][0], int(log_time), cid_now, body + 22, length - 22))
                elif op == 0x06 and top:  # Chunk
                    comp, p = string(body + 28)
                    (clen,) = struct.unpack_from("<Q", data, p)
                    self._mcap_chunk(p + 8, clen, comp, schemas, channels)
                elif op in (0x0F, 0x02):  # DataEnd, Footer
                    return
            except (struct.error, SourceError, OSError, ValueError) as err:
                self.notes.append(f"{self.path}: record at byte {pos} (opcode 0x{op:02x}) is corrupt: {err}")
            pos = body + length

    def _mcap_chunk(
        self,
        off: int,
        length: int,
        comp: str,
        schemas: dict[int, tuple[str, str, str]],
        channels: dict[int, tuple[str, int]],
    ) -> None:
        self._scan_chunk(
            off, length, comp, lambda inner, cid: self._mcap_records(inner, 0, len(inner), cid, schemas, channels)
        )
