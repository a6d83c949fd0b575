"""DDS plumbing over ``cyclonedds`` (extra ``ros``): domain ids, participants, QoS, loopback configuration.

A participant follows ``CYCLONEDDS_URI`` as usual, unless ``config=`` (CycloneDDS XML text or a ``file://``
URI) or ``loopback=True`` (:func:`loopback_config`) gives this domain its own configuration. The domain id is
the argument, else ``ROS_DOMAIN_ID``, else 0.
"""

from __future__ import annotations

import os
import threading
from typing import Any

from parc.errors import ParcError, require

__all__ = ["domain_id", "loopback_config", "participant", "qos"]

_DOMAINS: dict[tuple[int, str], Any] = {}
_LOCK = threading.Lock()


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
    """A ``DomainParticipant`` on ``domain`` (see the module docstring); failures raise ``error``."""
    dom: Any = require("cyclonedds.domain", "ros")
    did = domain_id(domain, error=error)
    cfg = loopback_config() if loopback and config is None else config
    try:
        with _LOCK:
            if cfg is not None and (did, cfg) not in _DOMAINS:
                _DOMAINS[(did, cfg)] = dom.Domain(did, cfg)
            return dom.DomainParticipant(did)
    except Exception as err:
        msg = f"DDS domain {did}: cannot create a participant ({err}); check CYCLONEDDS_URI / the config"
        raise error(msg) from err


def qos(*, reliable: bool, transient: bool, depth: int) -> Any:
    """ROS-compatible QoS: reliable or best effort, transient-local or volatile, keep last ``depth``, XCDR1."""
    core: Any = require("cyclonedds.core", "ros")
    qos_mod: Any = require("cyclonedds.qos", "ros")
    pol = qos_mod.Policy
    dur = pol.Durability.TransientLocal if transient else pol.Durability.Volatile
    rel = pol.Reliability.Reliable(max_blocking_time=100_000_000) if reliable else pol.Reliability.BestEffort
    return core.Qos(rel, dur, pol.History.KeepLast(depth), pol.DataRepresentation(use_cdrv0_representation=True))
