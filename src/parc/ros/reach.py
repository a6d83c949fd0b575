"""Who can reach a DDS participant: the UDP sockets it actually holds, read from the operating system.

Cyclone DDS binds its *receiving* sockets to the wildcard address (``0.0.0.0:7410`` …) whatever interfaces its
configuration names — no setting changes that (upstream issues eclipse-cyclonedds/cyclonedds#1923 and #2090);
only its sending sockets are bound to the chosen interface. So PARC reads the sockets a new participant opened
(Linux: ``/proc/self/fd`` and ``/proc/net/udp``/``udp6``) and, for a loopback-only participant, restricts each
wildcard-bound one to the loopback device (``SO_BINDTODEVICE lo``, allowed without privileges since Linux 5.7):
the kernel then delivers to it only datagrams that came in on ``lo``. :class:`Reach` describes the result.
"""

from __future__ import annotations

import contextlib
import os
import socket
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Reach", "UdpSocket", "interface_names", "restrict_to_loopback", "udp_sockets"]

_WILDCARD = ("0.0.0.0", "::")
_LOOPBACK_DEVICE = "lo"


@dataclass(frozen=True)
class UdpSocket:
    """A UDP socket of this process: where it is bound, and the device it is restricted to (None: any)."""

    inode: str
    fd: int
    address: str
    port: int
    device: str | None

    @property
    def wildcard(self) -> bool:
        return self.address in _WILDCARD

    @property
    def loopback(self) -> bool:
        """Bound to a loopback address, or restricted to the loopback device."""
        return self.address.startswith("127.") or self.address == "::1" or self.device == _LOOPBACK_DEVICE


def _hex_address(text: str) -> str:
    raw = bytes.fromhex(text)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, raw[::-1])
    # /proc/net/udp6 prints the address as four host-order 32-bit words
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
    return socket.inet_ntop(socket.AF_INET6, words)


def _device(fd: int) -> str | None:
    try:
        with socket.socket(fileno=os.dup(fd)) as s:
            name = s.getsockopt(socket.SOL_SOCKET, socket.SO_BINDTODEVICE, 16)
    except OSError:
        return None
    text = name.split(b"\0", 1)[0].decode("ascii", "replace")
    return text or None


def udp_sockets() -> list[UdpSocket]:
    """This process's UDP sockets (Linux); an empty list where ``/proc`` does not tell."""
    fds: dict[str, int] = {}
    fd_dir = Path("/proc/self/fd")
    if not fd_dir.is_dir():
        return []
    for entry in fd_dir.iterdir():
        with contextlib.suppress(OSError, ValueError):
            target = str(entry.readlink())
            if target.startswith("socket:["):
                fds[target[8:-1]] = int(entry.name)
    out: list[UdpSocket] = []
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            if len(cols) < 10 or cols[9] not in fds:
                continue
            addr, port = cols[1].split(":")
            fd = fds[cols[9]]
            out.append(UdpSocket(cols[9], fd, _hex_address(addr), int(port, 16), _device(fd)))
    return out


def restrict_to_loopback(sockets: list[UdpSocket]) -> list[str]:
    """Restrict every wildcard-bound socket to the loopback device; returns the failures, in words."""
    failures = []
    for s in sockets:
        if not s.wildcard or s.device == _LOOPBACK_DEVICE:
            continue
        try:
            with socket.socket(fileno=os.dup(s.fd)) as dup:
                dup.setsockopt(socket.SOL_SOCKET, socket.SO_BINDTODEVICE, _LOOPBACK_DEVICE.encode())
        except OSError as err:
            failures.append(f"UDP port {s.port}: {err.strerror or err}")
    return failures


def interface_names() -> dict[str, str]:
    """Interface address → interface name (``{"127.0.0.1": "lo", "192.0.2.2": "eth0"}``) where the OS tells."""
    out: dict[str, str] = {}
    if sys.platform.startswith("linux"):
        import fcntl

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for _, name in socket.if_nameindex():
                with contextlib.suppress(OSError):
                    req = struct.pack("256s", name.encode()[:15])
                    res = fcntl.ioctl(s.fileno(), 0x8915, req)  # SIOCGIFADDR
                    out[socket.inet_ntoa(res[20:24])] = name
        with contextlib.suppress(OSError):
            for line in Path("/proc/net/if_inet6").read_text().splitlines():
                cols = line.split()
                raw = bytes.fromhex(cols[0])
                out[socket.inet_ntop(socket.AF_INET6, raw)] = cols[-1]
    return out


@dataclass(frozen=True)
class Reach:
    """What a DDS participant exposes: the addresses it sends from, the UDP ports it receives on, multicast."""

    domain: int
    send_from: tuple[str, ...]
    receive: tuple[UdpSocket, ...]
    multicast: bool
    inspected: bool = True

    @classmethod
    def of(cls, domain: int, sockets: list[UdpSocket], *, multicast_ports: tuple[int, int]) -> Reach:
        send = tuple(sorted({s.address for s in sockets if not s.wildcard}))
        recv = tuple(sorted((s for s in sockets if s.wildcard), key=lambda s: s.port))
        mc = any(s.port in multicast_ports for s in recv)
        return cls(domain, send, recv, mc, inspected=bool(sockets))

    @property
    def loopback_only(self) -> bool:
        """Sends from loopback addresses only and receives only on the loopback device."""
        sends = all(a.startswith("127.") or a == "::1" for a in self.send_from)
        return self.inspected and sends and all(s.loopback for s in self.receive)

    def describe(self) -> str:
        """One line for people: domain, interfaces, ports, multicast, and who can reach it."""
        head = f"DDS domain {self.domain}"
        if not self.inspected:
            return f"{head}: network sockets not inspected on this system (Cyclone DDS binds them to all interfaces)"
        names = interface_names()
        sends = ", ".join(f"{names[a]} {a}" if a in names else a for a in self.send_from) or "?"
        ports = ", ".join(str(s.port) for s in self.receive) or "none"
        mc = "multicast on" if self.multicast else "no multicast"
        if self.loopback_only:
            return f"{head}: loopback only — sends from {sends}, receives on UDP {ports} restricted to lo, {mc}"
        return (
            f"{head}: interfaces {sends}, receives on UDP {ports} of every interface, {mc} — reachable from "
            "the network (loopback=true keeps it on this machine)"
        )
