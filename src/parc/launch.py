"""A run of the whole pipeline, as ``parc run`` does it: inputs checked before any output is touched.

:func:`plan_run` checks the inputs and makes the automatic choices, without opening a camera or writing
anything: a source is given, a plan library is named (``--library``, ``library:``, or the simulator's own for a
``sim:`` source), the library loads, the defaults are chosen by :func:`parc.choices.choose_defaults` (an error
names the ``--detector`` / ``--map`` to give). Its :class:`RunPlan` holds the resolved configuration
(``--save-config`` writes it: it builds the same pipeline again) and the one-line reason.

:func:`open_run` then, in this order: builds the pipeline (detector and models included), enters the source (a
missing or unreadable file fails here),
refuses every output file that exists unless ``overwrite`` (then a log is replaced, never appended to), takes
the output locks (:func:`parc.runtime.lock_outputs`), and only then opens the sinks: the event log's header
records the PARC version, the source, the library (name and sha256 of its canonical YAML), the detector, the
mapping, the recognizer, the full resolved configuration and the reason; a video is written at the source's
frame rate. Whatever fails, everything opened so far is closed, and an output file created by this run is
removed (an output of an earlier run is never touched). :class:`RunSession` closes the sinks, the source and the
locks on every exit path.
"""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from parc.choices import Defaults, choose_defaults, source_facts
from parc.config import PipelineConfig, SinkConfig
from parc.errors import ConfigError, ParcError, SinkError
from parc.media import VIDEO_WRITE_SUFFIXES

if TYPE_CHECKING:
    from parc.pipeline import Pipeline
    from parc.plan.library import PlanLibrary
    from parc.sinks.base import Sink

__all__ = ["RunPlan", "RunSession", "library_digest", "open_run", "output_files", "plan_run"]

_FILE_SINKS = ("jsonl", "video", "rerun")


@dataclass(frozen=True)
class RunPlan:
    """What a run will do: ``config`` resolved (explicit detector and mapping, the source path as opened),
    the loaded ``library``, the ``choice`` (:class:`~parc.choices.Defaults`, with its ``reason``) and the
    extra ``outputs`` (sink specs, ``-o``)."""

    config: PipelineConfig
    library: PlanLibrary
    choice: Defaults
    outputs: tuple[str, ...] = ()
    source: Any = None  # the source opened (not entered) by plan_run(open=True), handed to open_run

    @property
    def reason(self) -> str:
        return self.choice.reason


def _beside_config(source: str, config_file: Path | None) -> str:
    """A relative source path that does not exist from here, looked up beside the configuration file."""
    if config_file is None or "://" in source:
        return source
    path = Path(source.split("?", 1)[0])
    if str(path) == ".":
        return str(config_file.parent)  # `source: .`: the folder of the configuration
    if not path.is_absolute() and not path.exists() and (config_file.parent / path).exists():
        return str(config_file.parent / source)
    return source


def _simulator_library(uri: str, opened: Any, recording: bool) -> PlanLibrary | None:
    """The library a ``sim:`` source or a recording of ``parc sim`` simulates (``opened``, or opened here and
    closed), or None for other sources."""
    if opened is not None:
        return getattr(opened, "library", None)
    if not (uri.lower().startswith("sim:") or recording):
        return None
    from parc.sources.registry import create_source

    src = create_source(uri)
    try:
        return getattr(src, "library", None)
    finally:
        _close_quietly(src)


def override_config(
    config: PipelineConfig,
    *,
    source: str | None = None,
    library: str | None = None,
    detector: str | None = None,
    detector_settings: Mapping[str, Any] | None = None,
    map_file: str | None = None,
    map_items: Sequence[str] = (),
    recognizer: str | None = None,
    particles: int | None = None,
    seed: int | None = None,
) -> PipelineConfig:
    """``config`` with the command line's choices on top (``parc run``'s options): a new ``detector`` starts
    from ``detector_settings`` alone, the same detector adds them to its settings; ``map_file`` / ``map_items``
    add to the mapping (:func:`parc.perception.mapping_io.mapping_config`); ``particles`` and ``seed`` go to the
    recognizer, whose spec ``recognizer`` replaces the configured one."""
    from parc.config import DetectorConfig
    from parc.perception.mapping_io import mapping_config

    cfg = config
    if source:
        cfg = replace(cfg, source=source)
    if library:
        cfg = replace(cfg, library=library)
    given = dict(detector_settings or {})
    if detector or given:
        settings = {**(cfg.detector.settings if not detector else {}), **given}
        cfg = replace(cfg, detector=DetectorConfig(detector or cfg.detector.kind, settings))
    if map_file or map_items:
        cfg = replace(cfg, mapping=mapping_config(cfg.mapping, file=map_file, items=list(map_items)))
    rec = cfg.recognizer
    if recognizer or particles is not None or seed is not None:
        rec_settings = dict(rec.settings)
        if particles is not None:
            rec_settings["n_particles"] = particles
        rec = replace(
            rec, kind=recognizer or rec.kind, seed=seed if seed is not None else rec.seed, settings=rec_settings
        )
        cfg = replace(cfg, recognizer=rec)
    return cfg


def plan_run(
    config: PipelineConfig, *, config_file: Path | None = None, outputs: Sequence[str] = (), open: bool = False
) -> RunPlan:
    """Check the inputs of a run and make its automatic choices (see the module docstring); nothing is written.

    ``open``: also open the source (not entered; its errors come first) and keep it in :attr:`RunPlan.source`
    for :func:`open_run`, which then must be called (it closes the source on every path). Without it
    (``--save-config``) no camera or file is opened but the index of a ``parc sim`` recording.
    """
    return _plan(config, config_file, outputs, open)


def _plan(config: PipelineConfig, config_file: Path | None, outputs: Sequence[str], open_: bool) -> RunPlan:
    from parc.corpus import load_library

    if not config.source:
        where = (
            f"{config_file}: no source (add 'source: URI' to the file or pass --source)"
            if config_file
            else ("parc run: give --source URI or --config FILE (e.g. --source sim://teadomain)")
        )
        raise ConfigError(where)
    source = config.source if config_file is None else _beside_config(config.source, config_file)
    cfg = replace(config, source=source)
    opened = None
    if open_:
        from parc.sources.registry import create_source

        opened = create_source(source)
    try:
        simulator, recorded = source_facts(source, opened)
        lib = None
        if not cfg.library:
            lib = _simulator_library(source, opened, recorded is not None)
            if lib is None:
                msg = (
                    f"parc run: no plan library for {source}: give --library LIB (a shipped example such as "
                    "kitchen-coco or teadomain, or a plan library file), or 'library:' in the configuration file"
                )
                raise ConfigError(msg)
            cfg = replace(cfg, library=lib.name)
        elif source.lower().startswith("sim:") or opened is not None:
            sim_lib = _simulator_library(source, opened, False)
            lib = sim_lib if sim_lib is not None and sim_lib.name == cfg.library else None
        if lib is None:
            lib = load_library(str(cfg.library))
        choice = choose_defaults(cfg, lib, simulator=simulator, recorded=recorded)
    except BaseException:
        _close_quietly(opened)
        raise
    sinks, rest = _output_sinks(outputs)
    resolved = replace(choice.config, sinks=(*choice.config.sinks, *sinks))
    return RunPlan(resolved, lib, choice, rest, opened)


def _output_sinks(specs: Sequence[str]) -> tuple[tuple[SinkConfig, ...], tuple[str, ...]]:
    """``-o`` specs as configuration sinks (so ``--save-config`` and the log's header record them), and the
    specs left as they are (a kind registered by another package, or one :func:`create_sink` will refuse)."""
    from parc.uri import parse_options

    sinks: list[SinkConfig] = []
    rest: list[str] = []
    for spec in specs:
        base, _, query = spec.partition("?")
        kind = _spec_kind(spec)
        colon = ":" in base and not (len(base.partition(":")[0]) == 1 and base[0].isalpha())
        target = base.partition(":")[2] if colon else base
        if (
            kind in ("jsonl", "video")
            or (kind == "rerun" and target)
            or (kind is None and base.lower().endswith(".rrd"))
        ):
            sinks.append(SinkConfig(kind or "rerun", target or None, parse_options(query) if query else {}))
        elif kind in ("ros2", "rerun") or base.lower() in ("ros2", "rerun"):
            where = target if colon and target else None
            sinks.append(SinkConfig(kind or base.lower(), where, parse_options(query) if query else {}))
        else:
            rest.append(spec)
    return tuple(sinks), tuple(rest)


def library_digest(library: PlanLibrary) -> str:
    """sha256 of the library's canonical YAML (:func:`parc.plan.writer.dump_library`): the same library gives the
    same digest whatever file or name it came from."""
    from parc.plan.writer import dump_library

    return hashlib.sha256(dump_library(library).encode("utf-8")).hexdigest()


def output_files(plan: RunPlan) -> list[Path]:
    """The files the run's sinks write (configuration sinks and ``-o`` specs; not ``ros2`` or ``rerun:live``)."""
    from parc.runtime import sink_output_path

    files = [Path(s.path) for s in plan.config.sinks if s.path and s.type.lower() in _FILE_SINKS]
    files += [p for p in (sink_output_path(s) for s in plan.outputs) if p is not None]
    out: list[Path] = []
    for f in files:
        if f.suffix and f not in out and not str(f).startswith("/dev/"):
            out.append(f)
    return out


def run_header(plan: RunPlan, *, detector_classes: Sequence[str] = ()) -> dict[str, Any]:
    """What the event log's header records of a run (besides the version and start time)."""
    cfg = plan.config
    lib = plan.library
    library: dict[str, Any] = {"name": lib.name, "sha256": library_digest(lib)}
    if cfg.library and Path(cfg.library).is_file():
        library["path"] = str(Path(cfg.library).resolve())
    return {
        "source": cfg.source,
        "library": library,
        "detector": {"name": cfg.detector.kind, "settings": cfg.to_dict()["detector"]["settings"]},
        "mapping": cfg.to_dict()["mapping"],
        # the event schema's header names the recognizer's spec `type` (the configuration's `kind`)
        "recognizer": {"type": cfg.recognizer.kind, **{k: v for k, v in cfg.to_dict()["recognizer"].items() if k != "kind"}},
        "config": cfg.to_dict(),
        "choice": plan.reason,
        **({"detector_classes": list(detector_classes)} if detector_classes else {}),
    }


@dataclass
class RunSession:
    """An open run: ``source`` (opened and entered), ``pipeline`` with its sinks; run it with
    ``pipeline.run(session.frames)``. Use it as a context manager; :meth:`close` closes the sinks, the source and
    the locks (idempotent)."""

    plan: RunPlan
    source: Any
    pipeline: Pipeline
    entered: Any = None  # the source entered (what it returned): iterate :attr:`frames`
    _stack: contextlib.ExitStack = field(default_factory=contextlib.ExitStack)

    @property
    def frames(self) -> Any:
        """The frames of the entered source, for :meth:`Pipeline.run` (it does not enter them again; the
        session exits the source)."""
        return iter(self.entered if self.entered is not None else self.source)

    def close(self) -> None:
        self._stack.close()

    def __enter__(self) -> RunSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _refuse_existing(files: Sequence[Path], overwrite: bool) -> None:
    for f in files:
        if f.exists() and not overwrite:
            msg = f"{f}: the output file already exists (pass --overwrite to replace it)"
            raise SinkError(msg)
        if f.exists() and f.is_dir():
            msg = f"{f}: expected an output file, found a folder"
            raise SinkError(msg)


def _close_quietly(obj: Any) -> None:
    close = getattr(obj, "close", None)
    if close is not None:
        with contextlib.suppress(ParcError, OSError):
            close()


def open_run(
    plan: RunPlan, *, overwrite: bool = False, force: bool = False, json_stream: TextIO | None = None
) -> RunSession:
    """Open the source, build the pipeline, then open the outputs (see the module docstring).

    ``overwrite``: replace output files that exist (refused otherwise, a :class:`~parc.errors.SinkError` naming
    the file); ``force``: write even where another PARC run holds the lock; ``json_stream``: also write the
    event records there (``parc run --json``: standard output).
    """
    from parc.pipeline import Pipeline
    from parc.runtime import lock_outputs
    from parc.sinks.jsonl import JsonlSink
    from parc.sinks.registry import create_sink
    from parc.sources.registry import create_source

    cfg = plan.config
    files = output_files(plan)
    stack = contextlib.ExitStack()
    created: list[Path] = []
    try:
        if plan.source is not None:
            stack.callback(_close_quietly, plan.source)
        _refuse_existing(files, overwrite)  # before an output is opened: a refused run writes nothing
        source = plan.source if plan.source is not None else create_source(str(cfg.source))
        stack.callback(_close_quietly, source)
        pipe = Pipeline.from_config(replace(cfg, sinks=()), library=plan.library, source=source)
        stack.callback(_close_quietly, pipe)
        enter = getattr(source, "__enter__", None)
        frames = stack.enter_context(source) if enter is not None else source  # a missing file fails here
        _refuse_existing(files, overwrite)
        stack.enter_context(lock_outputs(files=files, force=force))
        created = [f for f in files if not f.exists()]
        header = run_header(plan, detector_classes=tuple(getattr(pipe.detector, "class_names", ()) or ()))
        fps = getattr(source, "fps", None)
        fps = float(fps) if isinstance(fps, int | float) and not isinstance(fps, bool) and fps > 0 else None
        sinks: list[Sink] = []
        for s in cfg.sinks:
            settings = dict(s.settings)
            if s.kind.lower() == "jsonl":
                settings = {"truncate": True, "run": header, **settings}
            elif s.kind.lower() == "video" and fps is not None:
                settings.setdefault("fps", fps)
            sinks.append(create_sink(s.kind, s.path, **settings))
            pipe.sinks.append(sinks[-1])
        for spec in plan.outputs:
            kind = _spec_kind(spec)
            opts: dict[str, Any] = {}
            if kind == "jsonl":
                opts = {"truncate": True, "run": header}
            elif kind == "video" and fps is not None and "fps=" not in spec:
                opts = {"fps": fps}
            pipe.sinks.append(create_sink(spec, **opts))
        if json_stream is not None:
            pipe.sinks.append(JsonlSink(stream=json_stream, run=header))
    except BaseException:
        stack.close()  # closes what was opened: the source, the sinks (pipeline), the locks
        for f in created:
            with contextlib.suppress(OSError):
                f.unlink()
        raise
    return RunSession(plan, source, pipe, frames, stack)


def _spec_kind(spec: str) -> str | None:
    """``jsonl`` / ``video`` / other kind of a sink spec (as :func:`parc.sinks.registry.create_sink` reads it)."""
    base = spec.partition("?")[0]
    kind, sep, _ = base.partition(":")
    if sep and not (len(kind) == 1 and kind.isalpha()):
        return kind.lower()
    low = base.lower()
    if low.endswith(".jsonl"):
        return "jsonl"
    if low.endswith(VIDEO_WRITE_SUFFIXES):  # parc.media's table: the video sink writes exactly these
        return "video"
    return None
