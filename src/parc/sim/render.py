"""Rendering of one simulated sequence: colour (BGR uint8), depth (uint16 mm) and per-frame ground truth.

Fast by construction: the empty scene (table texture, lighting, depth of the table plane and the wall) is
rendered once per sequence; each frame copies it and draws the objects, the forearm and the hand with
OpenCV's filled primitives (painter's order, far to near) into the colour, depth and label images, then
applies camera egomotion (a translation, with motion blur along the velocity) and RealSense-like depth
noise (σ ∝ z², spatially correlated, plus holes and IR shadows at the left edges of near objects).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from parc.errors import require
from parc.sim.scene import HAND_CLASS, Camera, SceneObject, Subject, Vec3
from parc.sim.script import HandState, Script

__all__ = ["RenderSettings", "SequenceRenderer"]

LABEL_HAND = 254
LABEL_ARM = 253
LABEL_DISTRACTOR = 200


@dataclass(frozen=True, slots=True)
class RenderSettings:
    """Per-sequence rendering options (the simulator's configuration fills them)."""

    egomotion: bool = False
    egomotion_px: float = 40.0
    motion_blur: bool = True
    depth_noise: bool = True
    depth_noise_k: float = 0.0025  # σ = k·z² metres (D435 ≈ 2 % at 2 m … 0.25 % at 1 m)
    depth_holes: float = 0.01  # share of randomly invalid depth (blobs of 4×4 pixels)
    lighting_gain: float = 1.0
    lighting_gradient: float = 0.0  # left-to-right brightness change (share)
    flicker: float = 0.0  # per-frame brightness variation (share)


def _cv2() -> Any:
    return require("cv2", "vision")


class SequenceRenderer:
    """Renders every frame of one sequence (see the module docstring)."""

    def __init__(
        self,
        camera: Camera,
        objects: Sequence[SceneObject],
        positions: dict[str, Vec3],
        subject: Subject,
        script: Script,
        rng: np.random.Generator,
        *,
        settings: RenderSettings = RenderSettings(),
        distractors: Sequence[tuple[Vec3, tuple[int, int, int], float, float]] = (),
        fps: float = 30.0,
    ) -> None:
        self.cv2 = _cv2()
        self.camera = camera
        self.objects = list(objects)
        self.by_name = {o.name: o for o in self.objects}
        self.positions = dict(positions)
        self.subject = subject
        self.script = script
        self.settings = settings
        self.fps = fps
        self.rng = rng
        self.distractors = list(distractors)
        k = camera.intrinsics
        self.w, self.h = k.width, k.height
        self._side = 1.0 if subject.handedness == "right" else -1.0
        g = settings.lighting_gain
        self._obj_bgr = {o.name: self._lit(o.bgr, g) for o in self.objects}
        hidden = {o.name: self._lit((128, 128, 128), g) for o in self.objects}
        self._hidden_bgr = hidden
        self._hand_bgr = self._lit(subject.hand_bgr, g)
        self._sleeve_bgr = self._lit(subject.sleeve_bgr, g)
        self._bg_color, self._bg_depth = self._background(rng)
        self._ego = self._egomotion_path(script.n_frames, rng) if settings.egomotion else None

    # -- set-up ---------------------------------------------------------------------------------
    @staticmethod
    def _lit(bgr: tuple[int, int, int], gain: float) -> tuple[int, int, int]:
        return (min(255, round(bgr[0] * gain)), min(255, round(bgr[1] * gain)), min(255, round(bgr[2] * gain)))

    def _background(self, rng: np.random.Generator) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]:
        cv2 = self.cv2
        depth = self.camera.background_depth()
        table = self.camera.table_mask()
        color = np.empty((self.h, self.w, 3), np.uint8)
        wood = np.array([100, 118, 138], np.float32)  # BGR light wood (hue ≈ 15, low saturation)
        wall = np.array([205, 210, 212], np.float32)
        base = np.where(table[..., None], wood, wall)
        # texture: low-frequency blotches + grain, made at a quarter of the resolution
        tex = rng.normal(0.0, 1.0, (self.h // 8 + 1, self.w // 8 + 1)).astype(np.float32)
        tex = cv2.resize(tex, (self.w, self.h), interpolation=cv2.INTER_CUBIC)
        grain = rng.normal(0.0, 1.0, (self.h // 2, self.w // 2)).astype(np.float32)
        grain = cv2.resize(grain, (self.w, self.h), interpolation=cv2.INTER_NEAREST)
        shade = 1.0 + 0.05 * tex + 0.025 * grain
        # darker far away (falloff) and the lighting of this sequence
        shade *= np.clip(1.15 - 0.12 * depth, 0.7, 1.1)
        s = self.settings
        ramp = 1.0 + s.lighting_gradient * (np.arange(self.w, dtype=np.float32) / self.w - 0.5)
        shade *= s.lighting_gain * ramp[None, :]
        color[:] = np.clip(base * shade[..., None], 0, 255).astype(np.uint8)
        # distractors are part of the static scene
        for p, bgr, w, h in self.distractors:
            box = self._box_for(p, w, h)
            x1, y1, x2, y2 = (round(v) for v in box[:4])
            cv2.rectangle(color, (x1, y1), (x2, y2), self._lit(bgr, s.lighting_gain), -1)
            cv2.rectangle(depth, (x1, y1), (x2, y2), float(box[4]), -1)
        return color, depth

    def _egomotion_path(self, n: int, rng: np.random.Generator) -> npt.NDArray[np.float64]:
        """Per frame (dx, dy, vx, vy) in pixels: the robot moves horizontally and vertically."""
        t = np.arange(n + 1, dtype=np.float64) / self.fps
        a = self.settings.egomotion_px
        f = rng.uniform(0.2, 0.45, 4)
        ph = rng.uniform(0.0, 2 * math.pi, 4)
        dx = a * np.sin(2 * math.pi * f[0] * t + ph[0]) + 0.4 * a * np.sin(2 * math.pi * 2.3 * f[1] * t + ph[1])
        dy = 0.5 * a * np.sin(2 * math.pi * f[2] * t + ph[2]) + 0.25 * a * np.sin(2 * math.pi * 2.1 * f[3] * t + ph[3])
        dx -= dx[0]
        dy -= dy[0]
        v = np.diff(np.stack([dx, dy], 1), axis=0)
        return np.concatenate([np.stack([dx[:-1], dy[:-1]], 1), v], 1)

    # -- geometry -------------------------------------------------------------------------------
    def _box_for(self, base: Vec3, w: float, h: float) -> tuple[float, float, float, float, float]:
        """(x1, y1, x2, y2, front depth) of an upright object of width ``w``, height ``h`` standing at ``base``."""
        ub, vb, zb = self.camera.project(base)
        _ut, vt, zt = self.camera.project((base[0], base[1] + h, base[2]))
        z = 0.5 * (zb + zt)
        half = 0.5 * self.camera.intrinsics.fx * w / z
        return ub - half, min(vt, vb), ub + half, max(vt, vb), z - 0.35 * w

    # -- drawing --------------------------------------------------------------------------------
    def _draw_object(
        self,
        img: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32],
        label: npt.NDArray[np.uint8],
        obj: SceneObject,
        base: Vec3,
        bgr: tuple[int, int, int],
        lab: int,
    ) -> tuple[float, float, float, float, float, float]:
        cv2 = self.cv2
        x1, y1, x2, y2, z = self._box_for(base, obj.width, obj.height)
        cx, cy = 0.5 * (x1 + x2), 0.5 * (y1 + y2)
        if obj.shape == "ball":
            r = max(1, round(0.5 * (x2 - x1)))
            c = (round(cx), round(cy))
            for im, val in ((img, bgr), (depth, z), (label, lab)):
                cv2.circle(im, c, r, val, -1)
            area = math.pi * r * r
            return cx - r, cy - r, cx + r, cy + r, z, area
        p1, p2 = (round(x1), round(y1)), (round(x2), round(y2))
        if obj.shape == "cylinder":
            ry = max(1, round(0.12 * (x2 - x1)))
            top = (round(cx), round(y1) + ry)
            bot = (round(cx), round(y2) - ry)
            axes = (max(1, round(0.5 * (x2 - x1))), ry)
            cap = (min(255, bgr[0] + 25), min(255, bgr[1] + 25), min(255, bgr[2] + 25))
            for im, val, capv in ((img, bgr, cap), (depth, z, z), (label, lab, lab)):
                cv2.rectangle(im, (p1[0], p1[1] + ry), (p2[0], p2[1] - ry), val, -1)
                cv2.ellipse(im, bot, axes, 0, 0, 360, val, -1)
                cv2.ellipse(im, top, axes, 0, 0, 360, capv, -1)
            area = (x2 - x1) * (y2 - y1) - (4 - math.pi) * axes[0] * ry
            return x1, y1, x2, y2, z, area
        for im, val in ((img, bgr), (depth, z), (label, lab)):
            cv2.rectangle(im, p1, p2, val, -1)
        return x1, y1, x2, y2, z, (x2 - x1) * (y2 - y1)

    def _hand_geometry(
        self, hand: Vec3
    ) -> tuple[tuple[float, float, float], tuple[int, int], tuple[float, float, float], int]:
        s = self.subject.hand_scale
        elbow = (hand[0] + 0.06 * self._side, hand[1] + 0.2, hand[2] + 0.26)
        uh, vh, zh = self.camera.project(hand)
        ue, ve, ze = self.camera.project(elbow)
        fx = self.camera.intrinsics.fx
        axes = (max(2, round(fx * 0.042 * s / zh)), max(2, round(fx * 0.05 * s / zh)))
        width = max(2, round(fx * 0.065 * s / (0.5 * (zh + ze))))
        return (uh, vh, zh), axes, (ue, ve, 0.5 * (zh + ze)), width

    def render(self, k: int) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint16], dict[str, Any]]:
        """Colour, depth and ground truth of frame ``k`` of the sequence."""
        cv2 = self.cv2
        st: HandState = self.script.states[k]
        ep = self.script.episodes[st.episode] if st.episode >= 0 else None
        img = self._bg_color.copy()
        depth = self._bg_depth.copy()
        label = np.zeros((self.h, self.w), np.uint8)
        # painter's order: (depth, kind, payload)
        items: list[tuple[float, int, Any]] = []
        for i, o in enumerate(self.objects):
            p = self.positions[o.name]
            if st.held == o.name:
                p = (p[0] + st.held_offset[0], p[1] + st.held_offset[1], p[2] + st.held_offset[2])
            zc = self._box_for(p, o.width, o.height)[4]
            items.append((zc, 0, (i, o, p)))
        hand_geo = None
        if st.hand is not None:
            hand_geo = self._hand_geometry(st.hand)
            (uh, vh, zh), axes, (ue, ve, za), width = hand_geo
            items.append((za, 1, None))
            items.append((zh - 0.05, 2, None))  # the hand is in front of what it holds
        items.sort(key=lambda t: -t[0])
        drawn: dict[str, tuple[float, float, float, float, float, float]] = {}
        hide = ep is not None and ep.kind == "missed_hidden" and ep.contact - 3 <= k < ep.release + 3
        for _, kind, payload in items:
            if kind == 0:
                i, o, p = payload
                bgr = (
                    self._hidden_bgr[o.name] if hide and ep is not None and o.name == ep.obj else self._obj_bgr[o.name]
                )
                drawn[o.name] = self._draw_object(img, depth, label, o, p, bgr, i + 1)
            elif kind == 1 and hand_geo is not None:
                (uh, vh, zh), axes, (ue, ve, za), width = hand_geo
                a, b = (round(uh), round(vh)), (round(ue), round(ve))
                for im, val in ((img, self._sleeve_bgr), (depth, za), (label, LABEL_ARM)):
                    cv2.line(im, a, b, val, width)
            elif kind == 2 and hand_geo is not None:
                (uh, vh, zh), axes, _, _ = hand_geo
                c = (round(uh), round(vh))
                for im, val in ((img, self._hand_bgr), (depth, zh), (label, LABEL_HAND)):
                    cv2.ellipse(im, c, axes, 0, 0, 360, val, -1)
        # egomotion: translate everything, blur along the motion
        dx = dy = 0.0
        if self._ego is not None:
            dx, dy, vx, vy = (float(v) for v in self._ego[k])
            mat = np.array([[1.0, 0.0, dx], [0.0, 1.0, dy]], np.float32)
            size = (self.w, self.h)
            img = cv2.warpAffine(img, mat, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            depth = cv2.warpAffine(depth, mat, size, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
            label = cv2.warpAffine(label, mat, size, flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
            speed = math.hypot(vx, vy)
            if self.settings.motion_blur and speed >= 1.5:
                n = min(31, round(speed * 1.5) | 1)
                kern = np.zeros((n, n), np.float32)
                m = n // 2
                ex, ey = vx / speed * m, vy / speed * m
                cv2.line(kern, (round(m - ex), round(m - ey)), (round(m + ex), round(m + ey)), 1.0, 1)
                kern /= max(float(kern.sum()), 1e-6)
                img = cv2.filter2D(img, -1, kern, borderType=cv2.BORDER_REPLICATE)
        if self.settings.flicker > 0:
            gain = 1.0 + self.settings.flicker * math.sin(2 * math.pi * 0.7 * k / self.fps + 1.3)
            img = cv2.convertScaleAbs(img, alpha=gain)
        depth_mm = self._depth_to_mm(depth, drawn, dx)
        gt = self._ground_truth(k, st, ep, drawn, label, dx, dy, hand_geo)
        return img, depth_mm, gt

    def _depth_to_mm(
        self,
        depth: npt.NDArray[np.float32],
        drawn: dict[str, tuple[float, float, float, float, float, float]],
        dx: float,
    ) -> npt.NDArray[np.uint16]:
        cv2 = self.cv2
        s = self.settings
        if s.depth_noise:
            small = self.rng.standard_normal((self.h // 4, self.w // 4), dtype=np.float32)
            noise = cv2.resize(small, (self.w, self.h), interpolation=cv2.INTER_LINEAR)
            depth = depth + noise * (s.depth_noise_k * depth * depth)
        mm = np.clip(depth * 1000.0 + 0.5, 0, 65535).astype(np.uint16)
        if s.depth_noise and s.depth_holes > 0:
            holes = self.rng.random((self.h // 4, self.w // 4), dtype=np.float32) < s.depth_holes
            if holes.any():
                big = np.repeat(np.repeat(holes, 4, 0), 4, 1)
                mm[: big.shape[0], : big.shape[1]][big] = 0
            # IR shadow: a thin invalid strip on the left edge of every object
            for x1, y1, _x2, y2, _, _ in drawn.values():
                a, b = round(x1 + dx) - 3, round(x1 + dx)
                r1, r2 = max(0, round(y1)), min(self.h, round(y2))
                if b > 0 and a < self.w and r2 > r1:
                    mm[r1:r2, max(0, a) : min(self.w, b)] = 0
        return np.asarray(mm, np.uint16)

    def _ground_truth(
        self,
        k: int,
        st: HandState,
        ep: Any,
        drawn: dict[str, tuple[float, float, float, float, float, float]],
        label: npt.NDArray[np.uint8],
        dx: float,
        dy: float,
        hand_geo: Any,
    ) -> dict[str, Any]:
        boxes: dict[str, list[float]] = {}
        depths: dict[str, float] = {}
        visible: dict[str, float] = {}
        for i, o in enumerate(self.objects):
            if o.name not in drawn:
                continue
            x1, y1, x2, y2, z, area = drawn[o.name]
            bx = [x1 + dx, y1 + dy, x2 + dx, y2 + dy]
            cx1, cy1 = max(0, round(bx[0])), max(0, round(bx[1]))
            cx2, cy2 = min(self.w, round(bx[2])), min(self.h, round(bx[3]))
            if cx2 <= cx1 or cy2 <= cy1:
                continue
            count = int(np.count_nonzero(label[cy1:cy2, cx1:cx2] == i + 1))
            boxes[o.name] = [
                round(v, 1) for v in (max(0.0, bx[0]), max(0.0, bx[1]), min(self.w, bx[2]), min(self.h, bx[3]))
            ]
            depths[o.name] = round(z, 4)
            visible[o.name] = round(min(1.0, count / max(area, 1.0)), 3)
        hand_box = None
        hand_depth = None
        if hand_geo is not None:
            (uh, vh, zh), axes, _, _ = hand_geo
            hb = [uh - axes[0] + dx, vh - axes[1] + dy, uh + axes[0] + dx, vh + axes[1] + dy]
            if hb[2] > 0 and hb[3] > 0 and hb[0] < self.w and hb[1] < self.h:
                hand_box = [
                    round(v, 1) for v in (max(0.0, hb[0]), max(0.0, hb[1]), min(self.w, hb[2]), min(self.h, hb[3]))
                ]
                hand_depth = round(zh, 4)
        if hand_box is not None:
            boxes[HAND_CLASS] = hand_box
            assert hand_depth is not None
            depths[HAND_CLASS] = hand_depth
        in_contact = ep is not None and ep.contact <= k < ep.release
        return {
            "boxes": boxes,
            "depths": depths,
            "visible": visible,
            "held": st.held,
            "phase": st.phase,
            "episode": st.episode,
            "action": ep.action if ep is not None else None,
            "performed": ep.performed if ep is not None and in_contact else None,
            "noise": ep.kind if ep is not None else None,
            "camera_offset": [round(dx, 2), round(dy, 2)],
        }
