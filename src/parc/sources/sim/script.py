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

from parc.sources.sim.scene import Subject, Vec3, object_for_action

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
        # grasp point: the object's side facing the person's hand, at mid height, slightly in front
        grasp: Vec3 = (base[0] + side * (0.5 * w + 0.015), base[1] + 0.55 * h, base[2] - 0.01)
        lift = 0.11 + 0.03 * float(rng.random())
        toward = -0.06 - 0.03 * float(rng.random())  # lifted towards the camera a little
        fast = kind == "missed_fast"
        n_reach = frames(0.45 * (0.6 if fast else 1.0))
        n_lift = 1 if fast else frames(0.25)
        n_hold = 1 if fast else frames(float(rng.uniform(*hold_s)))
        n_put = 1 if fast else frames(0.25)
        n_back = frames(0.4 * (0.6 if fast else 1.0))
        n_gap = frames(float(rng.uniform(0.15, 0.35)))
        start = len(states)
        for k in range(n_reach):
            t = _ease((k + 1) / n_reach)
            p = _lerp(rest, grasp, t)
            bump = 0.08 * math.sin(math.pi * t)  # arc over the other objects
            states.append(HandState((p[0], p[1] + bump, p[2]), None, (0.0, 0.0, 0.0), i, "reach"))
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
        for k in range(n_back):
            t = _ease((k + 1) / n_back)
            p = _lerp(grasp, rest, t)
            states.append(
                HandState((p[0], p[1] + 0.05 * math.sin(math.pi * t), p[2]), None, (0.0, 0.0, 0.0), i, "withdraw")
            )
        end = len(states)
        states.extend([HandState(None, None, (0.0, 0.0, 0.0), -1, "idle")] * n_gap)
        episodes.append(Episode(i, kind, action, performed, observed, obj, start, contact, release, end))
    states.extend([HandState(None, None, (0.0, 0.0, 0.0), -1, "idle")] * frames(tail_s))
    return Script(tuple(episodes), tuple(states))
