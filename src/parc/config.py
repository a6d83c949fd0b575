"""One YAML file describes a whole pipeline: :class:`PipelineConfig`.

.. code-block:: yaml

    source: sim://teadomain?n=3&seed=0    # a source URI (parc run); optional
    library: teadomain                     # example name or plan library file (a run needs one)
    detector:
      kind: auto                           # auto (default: parc.choices) | marker | darknet | onnx | darknet+mediapipe | …
      settings: {}                         # the detector's settings (marker + simulator: empty = the sim's colours)
    mapping: {hands: [hand], actions: {}, default: "Hold({class})", ignore: []}
    # or a shipped mapping / mapping file: `mapping: coco-kitchen`, `mapping: {from: my.map, actions: {...}}`
    depth: {grid: 5, threshold_m: 0.5, samples_per_cell: 4}   # or false: colour only
    affordance: {grasp_overlap: 0.1, sigma_depth_m: 0.1}
    segmenter: {min_frames: 3, release_frames: 5}
    fusion: 0.2                            # Eq. 2 weight λ; false turns fusion off
    holds: {tracking: true, unknown: 1.0}  # hold evidence from tracks (parc.perception.holds); tracking: false = per-frame labels
    recognizer:
      kind: auto                           # auto (default) | exact | pf:N[:proposal[:resampling]] | particle
      seed: 0
      after_end: null                      # P(one more observation after a plan ends); null: the library's
      mode: null                           # next-action law: authors | uniform; null: the library's
      settings: {}                         # e.g. {n_particles: 1000, budget_ms: 5}
    reset_on_sequence: true                # reset recognition when a source starts a new sequence
    sinks:
      - {kind: jsonl, path: parc-out/run/events.jsonl}
      - {kind: video, path: parc-out/run/annotated.mp4}

Every plug-in is named by its ``kind`` (a :class:`~parc.registry.Registry` kind; files written before issue 19
say ``name:`` for the detector and ``type:`` for the recognizer and the sinks, still read). Unknown keys and wrong
types raise :class:`~parc.errors.ConfigError` naming ``file:line`` and the field; the recognizer's spec is parsed
here, once (:attr:`RecognizerConfig.spec`, what the pipeline builds), and its options are checked here against
the recognizer's signature.
:func:`load_config` and :func:`save_config` round-trip (``load_config(save_config(c)) == c``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from parc.defaults import FUSION_WEIGHT
from parc.errors import ConfigError, SinkError, SourceError
from parc.yamllines import load_with_lines

if TYPE_CHECKING:
    from parc.recognition.factory import RecognizerSpec

__all__ = [
    "AUTO_DETECTOR",
    "DetectorConfig",
    "PipelineConfig",
    "RecognizerConfig",
    "SinkConfig",
    "dump_config",
    "load_config",
    "loads_config",
    "parse_setting",
    "save_config",
]

RECOGNIZER_TYPES = ("auto", "exact", "pf", "particle")  # heads of a spec (parc.recognition.factory)


AUTO_DETECTOR = "auto"


@dataclass(frozen=True)
class DetectorConfig:
    """A detector by registered kind with its settings. ``auto``: chosen when the pipeline is built, from the
    source and the plan library (:func:`parc.choices.choose_defaults`)."""

    kind: str = AUTO_DETECTOR
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        """The older name of :attr:`kind`."""
        return self.kind


@dataclass(frozen=True)
class RecognizerConfig:
    """The goal recognizer: ``kind`` is its spec as written (``auto``, ``pf:1000``…), parsed once, on
    construction, into ``spec`` (a :class:`parc.recognition.factory.RecognizerSpec`, what the pipeline builds);
    a bad spec is a :class:`ConfigError` here, not when the pipeline is built."""

    kind: str = "auto"
    seed: int | None = 0
    settings: dict[str, Any] = field(default_factory=dict)
    after_end: float | None = None
    mode: str | None = None
    spec: RecognizerSpec = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        from parc.recognition.factory import parse_spec

        object.__setattr__(self, "spec", parse_spec(self.kind))

    @property
    def type(self) -> str:
        """The older name of :attr:`kind`."""
        return self.kind


@dataclass(frozen=True)
class SinkConfig:
    """A sink by kind (``jsonl``, ``video``, ``rerun``, ``ros2``, …) with its path and settings."""

    kind: str
    path: str | None = None
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def type(self) -> str:
        """The older name of :attr:`kind`."""
        return self.kind


@dataclass(frozen=True)
class PipelineConfig:
    """The whole pipeline (see the module docstring). ``depth`` / ``fusion`` accept ``False`` to turn off.
    ``library``: None until one is named (a run needs one: ``--library``, ``library:``, or a simulated source's)."""

    library: str | None = None
    source: str | None = None
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    mapping: dict[str, Any] = field(default_factory=dict)
    depth: dict[str, Any] | bool = field(default_factory=dict)
    affordance: dict[str, Any] = field(default_factory=dict)
    segmenter: dict[str, Any] = field(default_factory=dict)
    fusion: float | bool = FUSION_WEIGHT
    holds: dict[str, Any] = field(default_factory=dict)
    recognizer: RecognizerConfig = field(default_factory=RecognizerConfig)
    reset_on_sequence: bool = True
    sinks: tuple[SinkConfig, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "library": self.library,
            "detector": {"kind": self.detector.kind, "settings": _plain(self.detector.settings)},
            "mapping": _plain(self.mapping),
            "depth": _plain(self.depth),
            "affordance": _plain(self.affordance),
            "segmenter": _plain(self.segmenter),
            "fusion": self.fusion,
            "holds": _plain(self.holds),
            "recognizer": {
                "kind": self.recognizer.kind,
                "seed": self.recognizer.seed,
                "settings": _plain(self.recognizer.settings),
                "after_end": self.recognizer.after_end,
                "mode": self.recognizer.mode,
            },
            "reset_on_sequence": self.reset_on_sequence,
            "sinks": [
                {"kind": s.kind, **({"path": s.path} if s.path is not None else {}), "settings": _plain(s.settings)}
                for s in self.sinks
            ],
        }

    @classmethod
    def from_dict(
        cls, data: Any, *, where: str = "config", lines: Mapping[tuple[str, ...], int] | None = None
    ) -> PipelineConfig:
        """Build from plain data; ``lines`` maps field paths to line numbers for messages (``where:line``)."""
        return _Builder(where, lines or {}).pipeline(data)


def _plain(v: Any) -> Any:
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


class _Builder:
    def __init__(self, where: str, lines: Mapping[tuple[str, ...], int]) -> None:
        self.where = where
        self.lines = lines

    def at(self, path: tuple[str, ...]) -> str:
        """``file:line: field a.b`` for messages (the nearest known line)."""
        p = path
        while p and p not in self.lines:
            p = p[:-1]
        line = self.lines.get(p)
        loc = f"{self.where}:{line}" if line is not None else self.where
        name = ".".join(path) if path else "(top level)"
        return f"{loc}: field {name}"

    def fail(self, path: tuple[str, ...], expected: str, found: Any) -> ConfigError:
        return ConfigError(f"{self.at(path)}: expected {expected}, found {found!r}")

    def mapping(self, v: Any, path: tuple[str, ...], allowed: tuple[str, ...] | None = None) -> dict[str, Any]:
        if v is None:
            return {}
        if not isinstance(v, Mapping):
            raise self.fail(path, "a mapping", v)
        d = {str(k): x for k, x in v.items()}
        if allowed is not None:
            extra = [k for k in d if k not in allowed]
            if extra:
                k = extra[0]
                msg = f"{self.at((*path, k))}: unknown key {k!r}; expected some of {list(allowed)}"
                raise ConfigError(msg)
        return d

    def string(self, v: Any, path: tuple[str, ...], *, optional: bool = False) -> Any:
        if v is None and optional:
            return None
        if not isinstance(v, str) or not v:
            raise self.fail(path, "a non-empty string", v)
        return v

    def kind(self, d: Mapping[str, Any], path: tuple[str, ...], old: str) -> str:
        """The key ``d`` names its plug-in by: ``kind``, or its older name ``old`` (``name``, ``type``); both at
        once is an error."""
        if old not in d:
            return "kind"
        if "kind" in d:
            msg = f"{self.at((*path, old))}: give kind or {old} (its older name), not both"
            raise ConfigError(msg)
        return old

    def recognizer_options(self, rc: RecognizerConfig) -> None:
        """The recognizer's settings checked here, once, against its kind's signature (``file:line`` named)."""
        try:
            rc.spec.check(seed=rc.seed, after_end=rc.after_end, mode=rc.mode, **rc.settings)
        except ConfigError as err:
            msg = f"{self.at(('recognizer', 'settings'))}: {err}"
            raise ConfigError(msg) from None

    def action_mapping(self, v: Any) -> dict[str, Any]:
        """``mapping``: a mapping, or a shipped mapping name / mapping file (``from``); a relative file is
        looked up beside the configuration file first. Checked (and a file read) here."""
        from parc.perception.mapping_io import resolve_mapping

        if isinstance(v, str):
            v = {"from": v}
        m = self.mapping(v, ("mapping",))
        src = m.get("from")
        here = Path(self.where).parent
        beside = isinstance(src, str) and Path(self.where).is_file() and not Path(src).is_absolute()
        if beside and (here / str(src)).is_file():
            m["from"] = str(here / str(src))
        resolve_mapping(m, where=self.at(("mapping",)))
        return m

    def pipeline(self, data: Any) -> PipelineConfig:
        names = tuple(f.name for f in fields(PipelineConfig))
        d = self.mapping(data, (), names)
        kw: dict[str, Any] = {}
        if "library" in d:
            kw["library"] = self.string(d["library"], ("library",), optional=True)
        if "source" in d:
            kw["source"] = self.string(d["source"], ("source",), optional=True)
        if "detector" in d:
            det = d["detector"]
            if isinstance(det, str):
                det = {"kind": det}
            dd = self.mapping(det, ("detector",), ("kind", "name", "settings"))
            key = self.kind(dd, ("detector",), "name")
            kw["detector"] = DetectorConfig(
                self.string(dd.get(key, AUTO_DETECTOR), ("detector", key)),
                self.mapping(dd.get("settings"), ("detector", "settings")),
            )
        for key in ("affordance", "segmenter", "holds"):
            if key in d:
                kw[key] = self.mapping(d[key], (key,))
        if "mapping" in d:
            kw["mapping"] = self.action_mapping(d["mapping"])
        if "depth" in d:
            v = d["depth"]
            if isinstance(v, bool):
                if v:
                    v = {}
                kw["depth"] = v
            else:
                kw["depth"] = self.mapping(v, ("depth",), ("grid", "threshold_m", "samples_per_cell"))
        if "fusion" in d:
            v = d["fusion"]
            if isinstance(v, bool):
                kw["fusion"] = FUSION_WEIGHT if v else False
            elif isinstance(v, int | float) and 0 <= v < 1:
                kw["fusion"] = float(v)
            else:
                raise self.fail(("fusion",), "false or a weight λ in [0, 1)", v)
        if "recognizer" in d:
            r = d["recognizer"]
            if isinstance(r, str):
                r = {"kind": r}
            rd = self.mapping(r, ("recognizer",), ("kind", "type", "seed", "settings", "after_end", "mode"))
            key = self.kind(rd, ("recognizer",), "type")
            typ = self.string(rd.get(key, "auto"), ("recognizer", key))
            after_end = rd.get("after_end")
            if after_end is not None and (
                isinstance(after_end, bool) or not isinstance(after_end, int | float) or not 0 <= after_end <= 1
            ):
                raise self.fail(("recognizer", "after_end"), "a probability in [0, 1] or null", after_end)
            mode = rd.get("mode")
            if mode is not None and mode not in ("authors", "uniform"):
                raise self.fail(("recognizer", "mode"), "authors, uniform or null", mode)
            seed = rd.get("seed", 0)
            if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool) or seed < 0):
                raise self.fail(("recognizer", "seed"), "an integer >= 0 or null", seed)
            settings = self.mapping(rd.get("settings"), ("recognizer", "settings"))
            try:  # the spec is parsed here, once: the pipeline builds config.recognizer.spec
                kw["recognizer"] = RecognizerConfig(
                    typ, seed, settings, None if after_end is None else float(after_end), mode
                )
            except ConfigError:
                raise self.fail(
                    ("recognizer", key), f"a recognizer spec: {' | '.join(RECOGNIZER_TYPES)}, pf:N[:...]", typ
                ) from None
            self.recognizer_options(kw["recognizer"])
        if "reset_on_sequence" in d:
            v = d["reset_on_sequence"]
            if not isinstance(v, bool):
                raise self.fail(("reset_on_sequence",), "true or false", v)
            kw["reset_on_sequence"] = v
        if "sinks" in d:
            raw = d["sinks"] or []
            if not isinstance(raw, list):
                raise self.fail(("sinks",), "a list of sinks", raw)
            sinks = []
            for i, s in enumerate(raw):
                path = ("sinks", str(i))
                if isinstance(s, str):
                    s = {"kind": s}
                sd = self.mapping(s, path, ("kind", "type", "path", "settings"))
                key = self.kind(sd, path, "type")
                sinks.append(
                    SinkConfig(
                        self.string(sd.get(key), (*path, key)),
                        self.string(sd.get("path"), (*path, "path"), optional=True),
                        self.mapping(sd.get("settings"), (*path, "settings")),
                    )
                )
            kw["sinks"] = tuple(sinks)
        return PipelineConfig(**kw)


def loads_config(text: str, *, source: str = "<config>") -> PipelineConfig:
    """Parse a pipeline configuration from YAML text (``source`` names it in messages)."""
    data, lines = load_with_lines(text, source, error=ConfigError)
    return PipelineConfig.from_dict(data if data is not None else {}, where=source, lines=lines)


def load_config(path: str | Path) -> PipelineConfig:
    """Read a pipeline configuration file (at most :func:`parc.safeyaml.max_input_bytes`, UTF-8)."""
    from parc import safeyaml

    p = Path(path)
    try:
        text = safeyaml.read_text(p, error=SourceError, what="the configuration")
    except SourceError as err:
        if isinstance(err.__cause__, OSError):
            raise
        raise ConfigError(str(err)) from None
    return loads_config(text, source=str(p))


def parse_setting(text: str, *, where: str) -> Any:
    """A setting value written as YAML on the command line (``--detector-setting key=VALUE``), bounded.

    >>> parse_setting("[1, 2]", where="--detector-setting x")
    [1, 2]
    """
    from parc import safeyaml

    if len(text) > 100_000:
        msg = f"{where}: expected a value of at most 100,000 characters, found {len(text):,}"
        raise ConfigError(msg)
    if safeyaml.has_surrogates(text):
        msg = f"{where}: the value holds characters that are not valid Unicode (lone surrogates)"
        raise ConfigError(msg)
    node = safeyaml.compose(text, source=where, error=ConfigError, syntax="invalid YAML", column=False)
    return None if node is None else safeyaml.construct(node, source=where, error=ConfigError)


def dump_config(config: PipelineConfig) -> str:
    """YAML text of ``config`` (tidy, keys in a fixed order)."""
    import yaml

    header = "# PARC pipeline configuration (see docs/pipeline.md)\n"
    return header + yaml.safe_dump(config.to_dict(), sort_keys=False, allow_unicode=True, default_flow_style=None)


def save_config(config: PipelineConfig, path: str | Path) -> Path:
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(dump_config(config), encoding="utf-8")
    except OSError as err:
        msg = f"{p}: cannot write the configuration ({err.strerror or err})"
        raise SinkError(msg) from err
    return p
