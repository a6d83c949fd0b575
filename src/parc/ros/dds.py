"""DDS plumbing over ``cyclonedds`` (extra ``ros``): domain ids, participants, QoS, loopback configuration.

A participant follows ``CYCLONEDDS_URI`` as usual, unless ``config=`` (CycloneDDS XML text or a ``file://``
URI) or ``loopback=True`` gives this domain its own configuration. The domain id is the argument, else
``ROS_DOMAIN_ID``, else 0.

``loopback=True`` means loopback only, checked rather than hoped for: :func:`loopback_config` makes Cyclone
send from 127.0.0.1 only, with no multicast and 127.0.0.1 as the only discovery peer; its receiving sockets,
which Cyclone always binds to all interfaces, are then restricted to the loopback device
(:mod:`parc.ros.reach`), and a participant whose sockets are not all on loopback is refused. What a domain's
participants expose is :func:`domain_reach`.
"""

from __future__ import annotations

import os
import threading
from typing import Any

from parc.errors import ParcError, require
from parc.ros.reach import Reach, restrict_to_loopback, udp_sockets

__all__ = [
    "discovery_ports",
    "domain_id",
    "domain_reach",
    "localhost_only_env",
    "loopback_config",
    "participant",
    "qos",
]

_DOMAINS: dict[tuple[int, str], Any] = {}
_REACH: dict[int, Reach] = {}
_LOCK = threading.Lock()


def discovery_ports(domain: int) -> tuple[int, int]:
    """The RTPS multicast ports of a domain (discovery, user data): ``7400 + 250 × domain`` and the next."""
    base = 7400 + 250 * domain
    return base, base + 1


def localhost_only_env() -> bool:
    """Whether ROS 2's environment asks for localhost-only traffic.

    ``ROS_LOCALHOST_ONLY=1`` (Humble) or ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (Iron and later).
    """
    return (
        os.environ.get("ROS_LOCALHOST_ONLY", "").strip() == "1"
        or os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip().upper() == "LOCALHOST"
    )


def domain_reach(domain: int | None) -> Reach | None:
    """What this process's participants on ``domain`` expose (None before the first participant)."""
    return _REACH.get(domain_id(domain))


def domain_id(domain: int | None, *, error: type[ParcError] = ParcError) -> int:
    """The ROS domain id to use: ``domain``, else ``ROS_DOMAIN_ID``, else 0; checked to be 0..232."""
    text = os.environ.get("ROS_DOMAIN_ID", "0") if domain is None else str(domain)
    try:
        did = int(text)
    except ValueError as err:
        msg = f"ROS_DOMAIN_ID: expected a ROS domain id (0..232), found {text!r}"
        raise error(msg) from err
    if not 0 <= did <= 232:
        msg = f"ROS 2 domain id: expected 0..232, found {did}"
        raise error(msg)
    return did


def loopback_config(*, max_participants: int = 64) -> str:
    """A CycloneDDS XML configuration that keeps all traffic on the loopback interface (no multicast)."""
    return (
        '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any">'
        '<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>{max_participants}</MaxAutoParticipantIndex>"
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
        "</Domain></CycloneDDS>"
    )


def participant(
    domain: int | None, config: str | None = None, loopback: bool = False, *, error: type[ParcError] = ParcError
) -> Any:
    """A ``DomainParticipant`` on ``domain`` (see the module docstring); failures raise ``error``.

    Without ``config``, ROS 2's localhost-only environment (:func:`localhost_only_env`) implies ``loopback``.
    """
    dom: Any = require("cyclonedds.domain", "ros")
    did = domain_id(domain, error=error)
    loopback = loopback or (config is None and localhost_only_env())
    cfg = loopback_config() if loopback and config is None else config
    with _LOCK:
        before = {s.inode for s in udp_sockets()}
        try:
            if cfg is not None and (did, cfg) not in _DOMAINS:
                _DOMAINS[(did, cfg)] = dom.Domain(did, cfg)
            part = dom.DomainParticipant(did)
        except Exception as err:
            msg = f"DDS domain {did}: cannot create a participant ({err}); check CYCLONEDDS_URI / the config"
            raise error(msg) from err
        new = [s for s in udp_sockets() if s.inode not in before]
        if new or did not in _REACH:  # the domain's first participant in this process opened its sockets
            failures = restrict_to_loopback(new) if loopback else []
            if failures:
                msg = (
                    f"DDS domain {did}: loopback=true, but the receiving sockets cannot be restricted to the "
                    f"loopback device ({'; '.join(failures)}); this needs Linux 5.7 or later"
                )
                raise error(msg)
            after = {s.inode: s for s in udp_sockets()}
            _REACH[did] = Reach.of(did, [after.get(s.inode, s) for s in new], multicast_ports=discovery_ports(did))
        reach = _REACH.get(did)
    if loopback and reach is not None and reach.inspected and not reach.loopback_only:
        msg = (
            f"DDS domain {did}: loopback=true, but this process already uses the domain with another configuration "
            f"({reach.describe()}); use loopback=true for every participant of the domain, or another domain"
        )
        raise error(msg)
    return part


def qos(*, reliable: bool, transient: bool, depth: int) -> Any:
    """ROS-compatible QoS: reliable or best effort, transient-local or volatile, keep last ``depth``, XCDR1."""
    core: Any = require("cyclonedds.core", "ros")
    qos_mod: Any = require("cyclonedds.qos", "ros")
    pol = qos_mod.Policy
    dur = pol.Durability.TransientLocal if transient else pol.Durability.Volatile
    rel = pol.Reliability.Reliable(max_blocking_time=100_000_000) if reliable else pol.Reliability.BestEffort
    return core.Qos(rel, dur, pol.History.KeepLast(depth), pol.DataRepresentation(use_cdrv0_representation=True))
