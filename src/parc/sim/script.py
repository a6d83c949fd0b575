"""From a plan execution (a scenario) to a frame-by-frame script of hand and object motion.

Each scenario step becomes an :class:`Episode`: the hand reaches for an object, lifts it, holds it, puts it
back and withdraws. The step's noise decides what the video shows:

- ``correct``: the true action's object is grasped (``kind="grasp"``);
- ``mislabeled``: another object is grasped — the one the scenario says was observed (``"wrong_grasp"``);
- ``missing``: the action happens but cannot be seen: either the object's marker is turned away while it is
  handled (``"missed_hidden"``) or the grasp is too quick to register (``"missed_fast"``);
- ``extraneous``: an extra grasp of the observed symbol's object, the true action follows (``"extra_grasp"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from parc.sim.scene import Subject, Vec3, object_for_action

__all__ = ["Episode", "HandState", "Script", "build_script"]


@dataclass(frozen=True, slots=True)
class Episode:
    """One grasp in the video. Frame numbers are relative to the sequence start; ``end`` is exclusive."""

    index: int
    kind: str
    action: str | None  # the plan's true action (None for an extraneous grasp)
    performed: str  # the action the video shows
    observed: str | None  # what the scenario says should be observed
    obj: str
    start: int  # reach begins
    contact: int  # hand on the object
    release: int  # object back on the table
    end: int  # hand withdrawn

    @property
    def observable(self) -> bool:
        return not self.kind.startswith("missed")

    def to_dict(self) -> dict[str, object]:
        return {
            "index": self.index,
            "kind": self.kind,
            "action": self.action,
            "performed": self.performed,
            "observed": self.observed,
            "object": self.obj,
            "start": self.start,
            "contact": self.contact,
            "release": self.release,
            "end": self.end,
        }


@dataclass(frozen=True, slots=True)
class HandState:
    """Where things are on one frame: hand position (world, None when out of view), held object and its
    offset from its resting place, the current episode (or -1) and its phase."""

    hand: Vec3 | None
    held: str | None
    held_offset: Vec3
    episode: int
    phase: str


@dataclass(frozen=True)
class Script:
    episodes: tuple[Episode, ...]
    states: tuple[HandState, ...]

    @property
    def n_frames(self) -> int:
        return len(self.states)


def _ease(t: float) -> float:
    t = min(max(t, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def _lerp(a: Vec3, b: Vec3, t: float) -> Vec3:
    return (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t)


def _path(a: Vec3, via: Vec3, b: Vec3, n: int, episode: int, phase: str) -> list[HandState]:
    """``n`` hand positions from ``a`` through ``via`` to ``b`` (two eased legs)."""
    n1 = max(1, round(0.55 * n))
    n2 = max(1, n - n1)
    out = []
    for k in range(n1):
        out.append(HandState(_lerp(a, via, _ease((k + 1) / n1)), None, (0.0, 0.0, 0.0), episode, phase))
    for k in range(n2):
        out.append(HandState(_lerp(via, b, _ease((k + 1) / n2)), None, (0.0, 0.0, 0.0), episode, phase))
    return out


def build_script(
    steps: Sequence[tuple[str | None, str, str | None]],
    positions: dict[str, Vec3],
    sizes: dict[str, tuple[float, float]],
    subject: Subject,
    rng: np.random.Generator,
    *,
    fps: float = 30.0,
    speed: float = 1.0,
    hold_s: tuple[float, float] = (0.6, 1.1),
    lead_in_s: float = 0.4,
    tail_s: float = 0.5,
) -> Script:
    """Script for scenario steps ``(true action | None, noise kind, observed | None)``.

    ``positions``: resting base positions of the objects; ``sizes``: (width, height) per object.
    """
    sp = max(speed * subject.speed, 0.05)
    travel_height = max((h for _, h in sizes.values()), default=0.1) + 0.22

    def frames(seconds: float) -> int:
        return max(1, round(seconds * fps / sp))

    side = 1.0 if subject.handedness == "right" else -1.0
    # rest position: behind the table, out of view at the top of the image (the person faces the camera)
    rest: Vec3 = (0.22 * side, 0.55, 1.32)
    states: list[HandState] = [HandState(None, None, (0.0, 0.0, 0.0), -1, "idle")] * frames(lead_in_s)
    episodes: list[Episode] = []
    for i, (action, noise, observed) in enumerate(steps):
        if noise == "correct":
            kind, performed = "grasp", action
        elif noise == "mislabeled":
            kind, performed = "wrong_grasp", observed
        elif noise == "missing":
            kind, performed = ("missed_hidden" if rng.random() < 0.5 else "missed_fast"), action
        elif noise == "extraneous":
            kind, performed = "extra_grasp", observed
        else:
            msg = f"build_script: steps[{i}]: unknown noise kind {noise!r}"
            raise ValueError(msg)
        assert performed is not None
        obj = object_for_action(performed)
        if obj not in positions:
            msg = f"build_script: steps[{i}]: no object {obj!r} on the table for action {performed!r}"
            raise ValueError(msg)
        base = positions[obj]
        w, h = sizes[obj]
        # grasp point: the hand closes over the top of the object, slightly in front of it
        grasp: Vec3 = (base[0] + side * 0.1 * w, base[1] + h + 0.028, base[2] - 0.02)
        # the hand travels high above the table, then comes down onto the object (and leaves the same way)
        above: Vec3 = (grasp[0], travel_height, grasp[2] + 0.04)
        lift = 0.11 + 0.03 * float(rng.random())
        toward = -0.08 - 0.03 * float(rng.random())  # lifted towards the camera
        fast = kind == "missed_fast"
        n_reach = frames(0.5 * (0.6 if fast else 1.0))
        n_lift = 1 if fast else frames(0.25)
        n_hold = 1 if fast else frames(float(rng.uniform(*hold_s)))
        n_put = 1 if fast else frames(0.25)
        n_back = frames(0.45 * (0.6 if fast else 1.0))
        n_gap = frames(float(rng.uniform(0.15, 0.35)))
        start = len(states)
        states.extend(_path(rest, above, grasp, n_reach, i, "reach"))
        contact = len(states)
        wob = float(rng.uniform(0.0, 2 * math.pi))
        for k in range(n_lift):
            t = _ease((k + 1) / n_lift)
            off = (0.0, lift * t, toward * t)
            states.append(HandState((grasp[0], grasp[1] + off[1], grasp[2] + off[2]), obj, off, i, "lift"))
        for k in range(n_hold):
            d = 0.008 * math.sin(wob + 0.35 * k)
            off = (d, lift + 0.5 * d, toward)
            states.append(HandState((grasp[0] + off[0], grasp[1] + off[1], grasp[2] + off[2]), obj, off, i, "hold"))
        for k in range(n_put):
            t = 1.0 - _ease((k + 1) / n_put)
            off = (0.0, lift * t, toward * t)
            states.append(HandState((grasp[0], grasp[1] + off[1], grasp[2] + off[2]), obj, off, i, "put"))
        release = len(states)
        states.extend(_path(grasp, above, rest, n_back, i, "withdraw"))
        end = len(states)
        states.extend([HandState(None, None, (0.0, 0.0, 0.0), -1, "idle")] * n_gap)
        episodes.append(Episode(i, kind, action, performed, observed, obj, start, contact, release, end))
    states.extend([HandState(None, None, (0.0, 0.0, 0.0), -1, "idle")] * frames(tail_s))
    return Script(tuple(episodes), tuple(states))
