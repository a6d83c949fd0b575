"""The simulator as a :class:`~parc.sources.base.Source`: :class:`SimSource` and its :class:`SimConfig`."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, fields, replace
from types import TracebackType
from typing import Any, Literal

import numpy as np

from parc.errors import ConfigError
from parc.frames import CameraIntrinsics, Frame
from parc.plan.library import PlanLibrary, parse_action
from parc.plan.noise import NoiseModel
from parc.sim.palette import HAND_HUE
from parc.sim.render import RenderSettings, SequenceRenderer
from parc.sim.scene import (
    DEFAULT_SUBJECTS,
    HAND_CLASS,
    Camera,
    SceneObject,
    Subject,
    distractor_positions,
    layout_objects,
    object_for_action,
    objects_for_library,
)
from parc.sim.script import Episode, Script, build_script

__all__ = ["SimConfig", "SimSequence", "SimSource", "marker_classes_for"]

StepT = tuple[str | None, str, str | None]


@dataclass(frozen=True)
class SimConfig:
    """Options of the simulator (all seeded through the source's ``seed``).

    - ``width``, ``height``, ``fps``: image size and frame rate (default 640×480 at 30 fps);
    - ``speed``: global speed factor (each subject has its own on top; 2 = twice as fast);
    - ``egomotion``: share of sequences filmed by a moving camera (paper: half), ``egomotion_px`` its
      amplitude, ``motion_blur`` whether the motion blurs the colour image;
    - ``depth_noise`` (σ = ``depth_noise_k``·z²), ``depth_holes`` (share of invalid blobs) and IR shadows;
    - ``lighting``: ± range of the per-sequence brightness and left-right gradient; ``flicker`` per frame;
    - ``distractors``: unsaturated objects on the table that are not in the library;
    - ``subjects``: the people (hand colour, layout, speed, handedness) — sequence ``i`` gets subject
      ``i mod len(subjects)``;
    - ``plan_noise``: ``"none"`` (the person performs the true plan; perception makes its own errors),
      ``"library"`` (the library's noise model decides missed, wrong and extra grasps) or a
      :class:`~parc.plan.noise.NoiseModel`.
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    speed: float = 1.0
    egomotion: float = 0.0
    egomotion_px: float = 40.0
    motion_blur: bool = True
    depth_noise: bool = True
    depth_noise_k: float = 0.0025
    depth_holes: float = 0.01
    lighting: float = 0.15
    flicker: float = 0.0
    distractors: int = 2
    subjects: tuple[Subject, ...] = DEFAULT_SUBJECTS
    plan_noise: Literal["none", "library"] | NoiseModel = "none"
    hold_s: tuple[float, float] = (0.6, 1.1)

    def __post_init__(self) -> None:
        if self.width < 64 or self.height < 48:
            msg = f"SimConfig.width/height: expected at least 64×48, found {self.width}×{self.height}"
            raise ConfigError(msg)
        if not self.fps > 0 or not self.speed > 0:
            msg = f"SimConfig: expected fps > 0 and speed > 0, found fps={self.fps}, speed={self.speed}"
            raise ConfigError(msg)
        if not 0.0 <= self.egomotion <= 1.0:
            msg = f"SimConfig.egomotion: expected a share in [0, 1], found {self.egomotion}"
            raise ConfigError(msg)
        if not self.subjects:
            msg = "SimConfig.subjects: expected at least one subject, found none"
            raise ConfigError(msg)
        if isinstance(self.plan_noise, str) and self.plan_noise not in ("none", "library"):
            msg = f"SimConfig.plan_noise: expected 'none', 'library' or a NoiseModel, found {self.plan_noise!r}"
            raise ConfigError(msg)

    @classmethod
    def from_dict(cls, d: dict[str, Any], *, where: str = "sim") -> SimConfig:
        """From plain settings (YAML); unknown keys raise :class:`ConfigError` naming them."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            msg = f"{where}: unknown simulator setting(s) {unknown}; expected some of {sorted(names)}"
            raise ConfigError(msg)
        kw = dict(d)
        for f in fields(cls):  # sim://lib?fps=abc: bad input that names the setting
            v = kw.get(f.name)
            if isinstance(v, str) and isinstance(f.default, int | float) and not isinstance(f.default, bool):
                msg = f"{where}: {f.name}={v!r}: expected a number"
                raise ConfigError(msg)
        if "subjects" in kw:
            subs = []
            for i, s in enumerate(kw["subjects"]):
                if isinstance(s, Subject):
                    subs.append(s)
                    continue
                kws: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in s.items()}
                try:
                    subs.append(Subject(**kws))
                except TypeError as err:
                    msg = f"{where}.subjects[{i}]: {err}"
                    raise ConfigError(msg) from err
            kw["subjects"] = tuple(subs)
        if isinstance(kw.get("plan_noise"), dict):
            kw["plan_noise"] = NoiseModel(**kw["plan_noise"])
        if "hold_s" in kw:
            kw["hold_s"] = tuple(kw["hold_s"])
        try:
            return cls(**kw)
        except TypeError as err:
            msg = f"{where}: {err}"
            raise ConfigError(msg) from err


@dataclass(frozen=True)
class SimSequence:
    """One simulated execution: the plan, what the video shows, and where it sits in the stream."""

    index: int
    goal: str
    plan: tuple[str, ...]  # the true actions, in order
    observed: tuple[str, ...]  # what a perfect perception would report (the scenario's observed symbols)
    steps: tuple[StepT, ...]
    subject: Subject
    egomotion: bool
    script: Script
    positions: dict[str, tuple[float, float, float]]
    start_frame: int
    seed: np.random.SeedSequence = field(repr=False)

    @property
    def n_frames(self) -> int:
        return self.script.n_frames

    @property
    def episodes(self) -> tuple[Episode, ...]:
        return self.script.episodes

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "goal": self.goal,
            "plan": list(self.plan),
            "observed": list(self.observed),
            "steps": [{"action": a, "noise": n, "observed": o} for a, n, o in self.steps],
            "subject": self.subject.name,
            "egomotion": self.egomotion,
            "start_frame": self.start_frame,
            "n_frames": self.n_frames,
            "episodes": [e.to_dict() for e in self.episodes],
        }


def _hold_range(symbol: str, default: tuple[float, float]) -> tuple[float, float]:
    name = parse_action(symbol).name.lower()
    if "short" in name:
        return (0.5, 0.9)
    if "long" in name:
        return (1.5, 2.2)
    return default


class SimSource:
    """Simulated RGB-D executions of a plan library: a :class:`~parc.sources.base.Source` with ground truth.

    Plans come from the scenario sampler (``library`` and ``n``), from given ``scenarios``, or from explicit
    ``plans`` (lists of action symbols, with ``goals``); ``cycle_goals`` makes sampled execution ``i`` pursue
    goal ``i mod |G|`` (tea, chocolate, coffee, tea, …). Every frame carries ``Frame.ground_truth``
    (boxes of every visible object and of the hand, their depths, visible shares, the held object, the
    current action, the action the video shows, the episode and the goal), ``meta["sequence"]`` and
    ``meta["sequence_start"]`` (True on the first frame of each execution).

    >>> src = SimSource(plans=[["Hold(mug)", "Hold(milk)"]], goals=["Snack"], seed=0)
    >>> src.length == src.sequences[0].n_frames, [o.name for o in src.objects]
    (True, ['mug', 'milk'])
    """

    def __init__(
        self,
        library: PlanLibrary | str | None = None,
        n: int = 1,
        *,
        seed: int | np.random.Generator | None = None,
        config: SimConfig | None = None,
        scenarios: Sequence[Any] | None = None,
        plans: Sequence[Sequence[str]] | None = None,
        goals: Sequence[str] | None = None,
        cycle_goals: bool = False,
        **settings: Any,
    ) -> None:
        cfg = config or SimConfig()
        if settings:
            cfg = SimConfig.from_dict({**_config_dict(cfg), **settings})
        self.config = cfg
        lib: PlanLibrary | None = None
        if isinstance(library, str):
            from parc.corpus import load_library

            lib = load_library(library)
        else:
            lib = library
        self.library = lib
        if isinstance(seed, np.random.Generator):
            root = np.random.SeedSequence(int(seed.integers(2**63)))
        else:
            root = np.random.SeedSequence(seed)
        self.seed = seed if not isinstance(seed, np.random.Generator) else None
        # what to execute
        specs: list[tuple[str, tuple[StepT, ...], tuple[str, ...], tuple[str, ...]]] = []
        if plans is not None:
            gl = list(goals) if goals is not None else ["?"] * len(plans)
            if len(gl) != len(plans):
                msg = f"SimSource: expected one goal per plan, found {len(gl)} goals for {len(plans)} plans"
                raise ConfigError(msg)
            for g, p in zip(gl, plans, strict=True):
                acts = tuple(p)
                specs.append((g, tuple((a, "correct", a) for a in acts), acts, acts))
        elif scenarios is not None:
            for s in scenarios:
                steps = tuple((st.action, st.noise, st.observed) for st in s.steps)
                specs.append((s.goal, steps, tuple(s.actions), tuple(s.observed)))
        else:
            if lib is None:
                msg = "SimSource: expected a plan library (or scenarios, or plans), found none"
                raise ConfigError(msg)
            specs.extend(self._sample(lib, n, root, cycle_goals=cycle_goals))
        terminals: list[str] = list(lib.terminals) if lib is not None else []
        for _, steps, _, _ in specs:
            for a, _, o in steps:
                for t in (a, o):
                    if t is not None and t not in terminals:
                        terminals.append(t)
        self.objects: list[SceneObject] = objects_for_library(terminals)
        self.terminals = tuple(terminals)
        k = CameraIntrinsics.default(cfg.width, cfg.height)
        self.intrinsics = k
        self.camera = Camera(k)
        self.name = f"sim:{lib.name if lib is not None and lib.name else 'plans'}"
        seqs: list[SimSequence] = []
        start = 0
        children = root.spawn(len(specs))
        sizes = {o.name: (o.width, o.height) for o in self.objects}
        for i, (goal, steps, plan, observed) in enumerate(specs):
            subject = cfg.subjects[i % len(cfg.subjects)]
            ego = math.floor((i + 1) * cfg.egomotion + 1e-9) > math.floor(i * cfg.egomotion + 1e-9)
            layout_ss, script_ss, render_ss = children[i].spawn(3)
            positions = layout_objects(self.objects, subject, np.random.default_rng(layout_ss), camera=self.camera)
            hold = cfg.hold_s
            if steps and all(a is None or _hold_range(a, hold) == hold for a, _, _ in steps):
                script = build_script(
                    steps,
                    positions,
                    sizes,
                    subject,
                    np.random.default_rng(script_ss),
                    fps=cfg.fps,
                    speed=cfg.speed,
                    hold_s=hold,
                )
            else:
                script = self._script_with_holds(steps, positions, sizes, subject, script_ss)
            seqs.append(SimSequence(i, goal, plan, observed, steps, subject, ego, script, positions, start, render_ss))
            start += script.n_frames
        self.sequences: list[SimSequence] = seqs
        self._skipped: list[str] = []

    def _script_with_holds(
        self,
        steps: tuple[StepT, ...],
        positions: dict[str, tuple[float, float, float]],
        sizes: dict[str, tuple[float, float]],
        subject: Subject,
        ss: np.random.SeedSequence,
    ) -> Script:
        """Per-action hold durations (``HoldShort``/``HoldLong`` terminals): episodes scripted one by one."""
        cfg = self.config
        rng = np.random.default_rng(ss)
        episodes: list[Episode] = []
        states: list[Any] = []
        for j, st in enumerate(steps):
            shown = st[0] if st[1] in ("correct", "missing") else st[2]
            hold = _hold_range(shown or "", cfg.hold_s)
            part = build_script(
                [st],
                positions,
                sizes,
                subject,
                rng,
                fps=cfg.fps,
                speed=cfg.speed,
                hold_s=hold,
                lead_in_s=0.4 if j == 0 else 0.0,
                tail_s=0.5 if j == len(steps) - 1 else 0.0,
            )
            off = len(states)
            for e in part.episodes:
                episodes.append(
                    replace(
                        e,
                        index=j,
                        start=e.start + off,
                        contact=e.contact + off,
                        release=e.release + off,
                        end=e.end + off,
                    )
                )
            states.extend(replace(s, episode=j) if s.episode >= 0 else s for s in part.states)
        return Script(tuple(episodes), tuple(states))

    def _sample(
        self, lib: PlanLibrary, n: int, root: np.random.SeedSequence, *, cycle_goals: bool = False
    ) -> list[tuple[str, tuple[StepT, ...], tuple[str, ...], tuple[str, ...]]]:
        import warnings

        from parc.plan.library import PlanLibraryWarning
        from parc.synth.scenarios import sample_scenario

        pn = self.config.plan_noise
        with warnings.catch_warnings():  # the library was checked when loaded; its copy needs no second report
            warnings.simplefilter("ignore", PlanLibraryWarning)
            if pn == "none":
                lib_s = lib.with_noise(NoiseModel())
            elif pn == "library":
                lib_s = lib
            else:
                assert isinstance(pn, NoiseModel)
                lib_s = lib.with_noise(pn)
        rng = np.random.default_rng(root.spawn(1)[0])
        out = []
        for i in range(n):
            s = sample_scenario(lib_s, rng)
            if cycle_goals:  # execution i pursues goal i mod |G| (redraw until it does)
                want = lib.goals[i % len(lib.goals)]
                for _ in range(1000):
                    if s.goal == want:
                        break
                    s = sample_scenario(lib_s, rng)
            steps = tuple((st.action, str(st.noise), st.observed) for st in s.steps)
            out.append((s.goal, steps, tuple(s.actions), tuple(s.observed)))
        return out

    # -- what perception needs to know --------------------------------------------------------------
    def marker_classes(self, *, hue_tolerance: int = 6) -> list[dict[str, Any]]:
        """Marker detector classes matching the rendered colours (``create_detector("marker", classes=...)``)."""
        return _marker_classes(self.objects, hue_tolerance)

    def detector_settings(self) -> dict[str, Any]:
        """Settings of the ``marker`` detector for this scene."""
        return {"classes": self.marker_classes()}

    def action_map(self) -> dict[str, str]:
        """Object class → action symbol (the first terminal using that object)."""
        out: dict[str, str] = {}
        for t in self.terminals:
            out.setdefault(object_for_action(t), t)
        return out

    # -- Source protocol ------------------------------------------------------------------------
    def __enter__(self) -> SimSource:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        return None

    @property
    def length(self) -> int | None:
        return sum(s.n_frames for s in self.sequences)

    @property
    def skipped(self) -> list[str]:
        return list(self._skipped)

    def renderer(self, seq: SimSequence) -> SequenceRenderer:
        """A fresh renderer of ``seq`` (same frames every time)."""
        cfg = self.config
        rng = np.random.default_rng(seq.seed)
        lr = cfg.lighting
        settings = RenderSettings(
            egomotion=seq.egomotion,
            egomotion_px=cfg.egomotion_px,
            motion_blur=cfg.motion_blur,
            depth_noise=cfg.depth_noise,
            depth_noise_k=cfg.depth_noise_k,
            depth_holes=cfg.depth_holes,
            lighting_gain=float(1.0 + rng.uniform(-lr, lr)),
            lighting_gradient=float(rng.uniform(-lr, lr)),
            flicker=cfg.flicker,
        )
        taken = list(seq.positions.values())
        distr = distractor_positions(cfg.distractors, taken, rng)
        return SequenceRenderer(
            self.camera,
            self.objects,
            seq.positions,
            seq.subject,
            seq.script,
            rng,
            settings=settings,
            distractors=distr,
            fps=cfg.fps,
        )

    def frames(self, seq: SimSequence) -> Iterator[Frame]:
        """The frames of one sequence."""
        r = self.renderer(seq)
        dt = 1e9 / self.config.fps
        for k in range(seq.n_frames):
            color, depth, gt = r.render(k)
            g = seq.start_frame + k
            gt["goal"] = seq.goal
            gt["sequence"] = seq.index
            gt["frame"] = k
            meta = {
                "source": self.name,
                "sequence": seq.index,
                "sequence_start": k == 0,
                "sequence_end": k == seq.n_frames - 1,
                "subject": seq.subject.name,
                "egomotion": seq.egomotion,
            }
            yield Frame(
                color,
                depth,
                timestamp_ns=round(g * dt),
                index=g,
                depth_scale=0.001,
                intrinsics=self.intrinsics,
                meta=meta,
                ground_truth=gt,
            )

    def __iter__(self) -> Iterator[Frame]:
        for seq in self.sequences:
            yield from self.frames(seq)


def _marker_classes(objects: Sequence[SceneObject], hue_tolerance: int = 6) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for o in objects:
        lo, hi = (o.hue - hue_tolerance) % 180, (o.hue + hue_tolerance) % 180
        out.append({"name": o.name, "hsv_low": [lo, 150, 60], "hsv_high": [hi, 255, 255], "min_area": 150})
    lo, hi = HAND_HUE - 9, HAND_HUE + 9
    out.append({"name": HAND_CLASS, "hsv_low": [lo, 110, 90], "hsv_high": [hi, 255, 255], "min_area": 300})
    return out


def marker_classes_for(library: PlanLibrary | Sequence[str], *, hue_tolerance: int = 6) -> list[dict[str, Any]]:
    """The marker classes of the simulator's colours for a library's objects (and the hand)."""
    return _marker_classes(objects_for_library(library), hue_tolerance)


def _config_dict(cfg: SimConfig) -> dict[str, Any]:
    return {f.name: getattr(cfg, f.name) for f in fields(cfg)}
