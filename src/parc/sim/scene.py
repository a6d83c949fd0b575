"""Geometry and content of the simulated tabletop: camera, table, objects, subjects and layouts.

World frame: metres, ``x`` to the right, ``y`` up (height above the table top), ``z`` away from the
camera along the table. The camera stands at height ``camera_height`` above the table plane at the
origin and looks along ``+z`` pitched down by ``camera_pitch_deg``. A wall closes the table at
``wall_distance``. The person sits across the table, facing the camera: their hand comes from the far
side (top of the image).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from parc.frames import CameraIntrinsics
from parc.plan.library import PlanLibrary, parse_action
from parc.sim.palette import DISTRACTOR_COLORS, HAND_HUE, assign_hues, hsv_to_bgr

__all__ = [
    "DEFAULT_SUBJECTS",
    "HAND_CLASS",
    "Camera",
    "SceneObject",
    "Subject",
    "layout_objects",
    "object_for_action",
    "objects_for_library",
]

HAND_CLASS = "hand"
# horizontal distance (metres) of the single row, the front row and the back row
ROW_Z = (0.8, 0.7, 1.04)
BGR = tuple[int, int, int]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Subject:
    """A simulated person: glove colour (a shade of the hand marker hue), sleeve colour, speed
    (durations are divided by it), handedness and a layout seed (each subject arranges the table their way)."""

    name: str
    hand_bgr: BGR
    sleeve_bgr: BGR = (90, 80, 70)
    speed: float = 1.0
    handedness: str = "right"
    layout_seed: int = 0
    hand_scale: float = 1.0


DEFAULT_SUBJECTS: tuple[Subject, ...] = (
    Subject("subject-1", hsv_to_bgr(HAND_HUE, 200, 210), (90, 80, 70), 1.0, "right", 1, 1.0),
    Subject("subject-2", hsv_to_bgr(HAND_HUE - 3, 170, 240), (60, 60, 60), 1.25, "left", 2, 0.9),
    Subject("subject-3", hsv_to_bgr(HAND_HUE + 3, 230, 180), (120, 110, 100), 0.85, "right", 3, 1.1),
    Subject("subject-4", hsv_to_bgr(HAND_HUE, 150, 230), (40, 50, 80), 1.1, "left", 4, 1.0),
)


@dataclass(frozen=True, slots=True)
class SceneObject:
    """An object class on the table: name (the detector class), marker colour, shape and size (metres)."""

    name: str
    bgr: BGR
    hue: int
    shape: str  # "ball" | "cylinder" | "box"
    width: float
    height: float


# (shape, width m, height m) by keyword in the class name
_SHAPES: tuple[tuple[str, str, float, float], ...] = (
    ("coffeemaker", "box", 0.17, 0.24),
    ("maker", "box", 0.17, 0.24),
    ("kettle", "cylinder", 0.15, 0.19),
    ("pitcher", "cylinder", 0.11, 0.2),
    ("teapot", "cylinder", 0.14, 0.13),
    ("pot", "cylinder", 0.14, 0.13),
    ("teabag", "box", 0.08, 0.06),
    ("bag", "box", 0.08, 0.06),
    ("mug", "cylinder", 0.085, 0.1),
    ("cup", "cylinder", 0.085, 0.1),
    ("milk", "box", 0.075, 0.18),
    ("choco", "box", 0.13, 0.08),
    ("coffee", "cylinder", 0.1, 0.13),
    ("can", "cylinder", 0.066, 0.12),
    ("ball", "ball", 0.075, 0.075),
)


def _shape_for(name: str, hue_named: bool) -> tuple[str, float, float]:
    low = name.lower().replace(" ", "").replace("_", "")
    for key, shape, w, h in _SHAPES:
        if key in low:
            return shape, w, h
    if hue_named:
        return "ball", 0.075, 0.075
    return "box", 0.09, 0.11


def object_for_action(symbol: str) -> str:
    """The object class behind a terminal: ``Hold(mug)`` → ``mug``; any other symbol names its own object."""
    sig = parse_action(symbol)
    if sig.args:
        return sig.args[0]
    return sig.name


def objects_for_library(library: PlanLibrary | Sequence[str]) -> list[SceneObject]:
    """One :class:`SceneObject` per object class of the library's terminals (in terminal order)."""
    terminals = library.terminals if isinstance(library, PlanLibrary) else tuple(library)
    names: list[str] = []
    for t in terminals:
        o = object_for_action(t)
        if o not in names and o != HAND_CLASS:
            names.append(o)
    hues = assign_hues(names)
    out = []
    for n in names:
        from parc.sim.palette import NAMED_HUES

        named = any(w in NAMED_HUES for w in n.lower().replace("_", " ").replace("-", " ").split())
        shape, w, h = _shape_for(n, named)
        out.append(SceneObject(n, hsv_to_bgr(hues[n], 235, 220), hues[n], shape, w, h))
    return out


@dataclass(frozen=True)
class Camera:
    """Pinhole camera over the table (see the module docstring for the frames)."""

    intrinsics: CameraIntrinsics
    height: float = 0.6
    pitch_deg: float = 25.0
    wall_distance: float = 1.8
    _cs: tuple[float, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = math.radians(self.pitch_deg)
        object.__setattr__(self, "_cs", (math.cos(t), math.sin(t)))

    def to_camera(self, p: Vec3) -> Vec3:
        """World point → camera coordinates (x right, y down, z forward)."""
        c, s = self._cs
        rx, ry, rz = p[0], p[1] - self.height, p[2]
        return rx, -c * ry - s * rz, -s * ry + c * rz

    def project(self, p: Vec3) -> tuple[float, float, float]:
        """World point → (u, v, depth z in metres)."""
        k = self.intrinsics
        x, y, z = self.to_camera(p)
        z = max(z, 0.05)
        return k.cx + k.fx * x / z, k.cy + k.fy * y / z, z

    def _ray_distances(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Per image row: the distance along the camera ray (rx, ry, 1) to the table plane and to the wall
        (``inf`` where the ray does not reach it)."""
        k = self.intrinsics
        c, s = self._cs
        v = (np.arange(k.height, dtype=np.float64) - k.cy) / k.fy
        # camera ray (rx, ry, 1): world y-direction = -ry*c - s; world z-direction = -ry*s + c
        down = v * c + s
        fwd = c - v * s
        with np.errstate(divide="ignore"):
            t_table = np.where(down > 1e-6, self.height / np.maximum(down, 1e-6), np.inf)
            t_wall = np.where(fwd > 1e-6, self.wall_distance / np.maximum(fwd, 1e-6), np.inf)
        return t_table, t_wall

    def background_depth(self) -> npt.NDArray[np.float32]:
        """Depth (metres, camera z) of the empty scene: the table plane, closed by the wall."""
        t_table, t_wall = self._ray_distances()
        col = np.minimum(t_table, t_wall).astype(np.float32)
        col = np.minimum(col, 8.0)
        return np.repeat(col[:, None], self.intrinsics.width, axis=1)

    def table_mask(self) -> npt.NDArray[np.bool_]:
        """True where the background is the table (else wall)."""
        t_table, t_wall = self._ray_distances()
        rows = t_table <= t_wall
        return np.repeat(rows[:, None], self.intrinsics.width, axis=1)


def layout_objects(
    objects: Sequence[SceneObject],
    subject: Subject,
    rng: np.random.Generator,
    *,
    camera: Camera | None = None,
    jitter: float = 0.012,
) -> dict[str, Vec3]:
    """Resting positions (world x, 0, z of the base centre) of every object.

    Each subject has a fixed arrangement (a permutation from ``layout_seed``); every sequence adds a small
    jitter. Up to 5 objects stand in one row; more go in two staggered rows (tall objects at the back, which
    holds the larger share because it is wider in view). A row is only as wide as keeps a lifted object
    in view.
    """
    cam = camera or Camera(CameraIntrinsics.default())
    k = cam.intrinsics
    n = len(objects)
    perm = np.random.default_rng(1000 + subject.layout_seed).permutation(n)
    order = [objects[i] for i in perm]
    if n <= 5:
        rows = [(order, ROW_Z[0])]
    else:
        order.sort(key=lambda o: -o.height)
        n_back = math.ceil(0.6 * n)
        back, front = order[:n_back], order[n_back:]
        rng_sub = np.random.default_rng(2000 + subject.layout_seed)
        back = [back[i] for i in rng_sub.permutation(len(back))]
        front = [front[i] for i in rng_sub.permutation(len(front))]
        rows = [(back, ROW_Z[2]), (front, ROW_Z[1])]
    out: dict[str, Vec3] = {}
    for r, (row, z0) in enumerate(rows):
        count = len(row)
        # keep a lifted object (raised, brought towards the camera) inside the image
        zc = cam.to_camera((0.0, 0.17, z0 - 0.1))[2]
        half = zc * min(k.cx, k.width - k.cx) / k.fx - 0.08
        span = min(0.21 * count, 2.0 * half)
        for i, obj in enumerate(row):
            x = -span / 2 + span * (i + 0.5) / count if count > 1 else 0.0
            if len(rows) == 2 and r == 1:
                x += 0.25 * span / count
            x += float(rng.normal(0.0, jitter))
            z = z0 + float(rng.normal(0.0, jitter))
            out[obj.name] = (x, 0.0, z)
    return out


def distractor_positions(
    n: int, taken: Sequence[Vec3], rng: np.random.Generator
) -> list[tuple[Vec3, BGR, float, float]]:
    """Static distractors (unsaturated boxes) at free places: (position, colour, width, height)."""
    out: list[tuple[Vec3, BGR, float, float]] = []
    tries = 0
    while len(out) < n and tries < 200:
        tries += 1
        p = (float(rng.uniform(-0.42, 0.42)), 0.0, float(rng.uniform(0.45, 0.95)))
        if all(abs(p[0] - q[0]) > 0.12 or abs(p[2] - q[2]) > 0.12 for q in [*taken, *(d[0] for d in out)]):
            col = DISTRACTOR_COLORS[int(rng.integers(len(DISTRACTOR_COLORS)))]
            out.append((p, col, float(rng.uniform(0.05, 0.12)), float(rng.uniform(0.04, 0.15))))
    return out
