"""PARC's beliefs out to ROS 2 over DDS with ``cyclonedds`` (extra ``ros``), without rclpy: :class:`Ros2Sink`.

ROS 2 maps a topic ``/a/b`` to the DDS topic ``rt/a/b`` and a message ``pkg/msg/T`` to the DDS type
``pkg::msg::dds_::T_``, serialised as CDR (XCDR1, little-endian) (:mod:`parc.ros.names`, :mod:`parc.ros.idl`).
Speaking that convention directly makes PARC's messages visible to ``ros2 topic echo`` and any ROS 2 node on
the same domain (``ROS_DOMAIN_ID``), with no ROS installation on PARC's side.

Published by :class:`Ros2Sink` (reliable, transient-local, depth 10, so late subscribers get the last ones):

====================== ============================ =====================================================
topic                  type                         when
====================== ============================ =====================================================
``/parc/goal_belief``  ``parc_msgs/msg/GoalBelief`` after every observation (and any other new belief)
``/parc/next_action``  ``parc_msgs/msg/NextAction`` with every belief: the predicted next action
``/parc/activity``     ``parc_msgs/msg/Activity``   every activity sent to goal recognition
====================== ============================ =====================================================

The ``.msg`` definitions ship as a buildable ROS 2 package (:func:`export_msgs_package`).

DDS configuration: ``CYCLONEDDS_URI`` as usual, or ``config=`` (XML text or a file URI) per sink;
``loopback=True`` confines traffic to this machine (:mod:`parc.ros.dds`). On start the sink prints its reach on
stderr — domain id, interfaces, UDP ports, multicast or not (:class:`parc.ros.reach.Reach`).
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from parc.errors import SinkError, require
from parc.events import FrameResult
from parc.recognition.belief import GoalBelief
from parc.ros.dds import domain_id, domain_reach, participant, qos
from parc.ros.idl import header, idl_types, ros_time
from parc.ros.names import dds_topic

__all__ = ["MSG_DIR", "PKG_DIR", "Ros2Sink", "export_msgs_package"]

MSG_DIR = Path(__file__).with_name("ros2_pkg") / "parc_msgs" / "msg"
PKG_DIR = Path(__file__).with_name("ros2_pkg") / "parc_msgs"


def export_msgs_package(dest: str | Path) -> Path:
    """Copy the ``parc_msgs`` ROS 2 package (package.xml, CMakeLists.txt, msg/) into ``dest``; returns its path."""
    target = Path(dest).expanduser() / "parc_msgs"
    if target.exists():
        msg = f"{target}: already exists"
        raise SinkError(msg)
    shutil.copytree(PKG_DIR, target)
    return target


def _same_belief_key(b: GoalBelief) -> tuple[Any, ...]:
    return (b.n_observations, b.probabilities, b.next_actions, b.flags)


class Ros2Sink:
    """Publish goal beliefs, next actions and activities to ROS 2 (see the module docstring).

    ``namespace`` prefixes the topics (``/parc``); ``frame_id`` fills the headers. Stamps are the frame's
    timestamp. ``announce``: print the participant's reach (:attr:`reach`) on stderr.
    """

    def __init__(
        self,
        domain: int | None = None,
        *,
        namespace: str = "/parc",
        frame_id: str = "parc",
        config: str | None = None,
        loopback: bool = False,
        announce: bool = True,
    ) -> None:
        topic_mod: Any = require("cyclonedds.topic", "ros")
        pub: Any = require("cyclonedds.pub", "ros")
        self.types = idl_types()
        self.namespace = "/" + namespace.strip("/") if namespace.strip("/") else ""
        self.frame_id = frame_id
        self.participant = participant(domain, config, loopback, error=SinkError)
        self.domain = domain_id(domain, error=SinkError)
        self.reach = domain_reach(self.domain)
        q = qos(reliable=True, transient=True, depth=10)
        self.topics = {
            "goal_belief": f"{self.namespace}/goal_belief",
            "next_action": f"{self.namespace}/next_action",
            "activity": f"{self.namespace}/activity",
        }
        kinds = {
            "goal_belief": self.types.GoalBelief,
            "next_action": self.types.NextAction,
            "activity": self.types.Activity,
        }
        try:
            self._writers = {
                key: pub.DataWriter(self.participant, topic_mod.Topic(self.participant, dds_topic(name), kinds[key]), q)
                for key, name in self.topics.items()
            }
        except Exception as err:
            msg = f"ROS 2 sink: cannot create the DDS writers: {err}"
            raise SinkError(msg) from err
        if announce:
            where = self.reach.describe() if self.reach is not None else f"DDS domain {self.domain}"
            print(f"parc: ROS 2 sink on {where}; topics {', '.join(self.topics.values())}", file=sys.stderr)
        self._last: GoalBelief | None = None
        self._last_key: tuple[Any, ...] | None = None
        self._closed = False

    def wait_for_subscribers(self, timeout_s: float = 5.0, *, topic: str = "goal_belief") -> bool:
        """Block until a subscriber matches ``topic`` (True) or the timeout passes (False)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self._writers[topic].get_matched_subscriptions():
                return True
            time.sleep(0.02)
        return False

    def publish_belief(self, belief: GoalBelief, t_ns: int) -> None:
        ty = self.types
        hdr = header(t_ns, self.frame_id)
        acts = [ty.ActionProbability(action=s, probability=float(p)) for s, p in belief.next_actions]
        msg = ty.GoalBelief(
            header=hdr,
            n_observations=max(int(belief.n_observations), 0),
            top_goal=belief.top_goal if belief.goals else "",
            goals=[
                ty.GoalProbability(goal=g, probability=float(p))
                for g, p in zip(belief.goals, belief.probabilities, strict=True)
            ],
            next_actions=acts,
            next_symbols=[ty.ActionProbability(action=s, probability=float(p)) for s, p in belief.next_symbols],
            flags=sorted(belief.flags),
        )
        best = belief.next_actions[0] if belief.next_actions else ("", 0.0)
        nxt = ty.NextAction(
            header=hdr,
            action=best[0],
            probability=float(best[1]),
            goal=belief.top_goal if belief.goals else "",
            alternatives=acts,
        )
        self._write("goal_belief", msg)
        self._write("next_action", nxt)

    def _write(self, key: str, msg: Any) -> None:
        try:
            self._writers[key].write(msg)
        except Exception as err:
            text = f"ROS 2 sink: cannot publish on {self.topics[key]}: {err}"
            raise SinkError(text) from err

    def write(self, result: FrameResult) -> None:
        if self._closed:
            msg = "ROS 2 sink: closed"
            raise SinkError(msg)
        t = result.frame.timestamp_ns
        a = result.activity
        if a is not None:
            ty = self.types
            self._write(
                "activity",
                ty.Activity(
                    header=header(t, self.frame_id),
                    symbol=a.symbol,
                    confidence=float(a.confidence),
                    start=ros_time(a.t_start_ns),
                    end=ros_time(a.t_end_ns),
                    frame_start=int(a.frame_start),
                    frame_end=int(a.frame_end),
                ),
            )
        b = result.belief
        if b is not None and b is not self._last:
            key = _same_belief_key(b)
            if a is not None or key != self._last_key:
                self.publish_belief(b, t)
            self._last, self._last_key = b, key

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for w in self._writers.values():
            with contextlib.suppress(Exception):
                w.wait_for_acks(500_000_000)
        self._writers.clear()

    def __enter__(self) -> Ros2Sink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
