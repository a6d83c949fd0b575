"""The whole system: Source → detector → depth (Alg. 1) → affordances (Eq. 1) → activity (segmentation,
Eq. 2) → goal recognizer → sinks, with the recognizer's predicted next actions fed back to activity fusion.

Push one frame at a time with :meth:`Pipeline.update`, or pull from a source with :meth:`Pipeline.run`::

    from parc.pipeline import Pipeline
    from parc.sim import SimSource

    src = SimSource("teadomain", 3, seed=0)
    pipe = Pipeline.for_simulator(src)
    for result in pipe.run(src):          # FrameResult per frame
        if result.activity:
            print(result.activity.symbol, result.belief.top_goal)

Every :class:`~parc.events.FrameResult` carries ``timings_ms`` per stage (``detect``, ``depth``,
``activity``, ``recognize``, ``sinks``, ``total``; ``source`` in pull mode). When a source starts a new
sequence (``frame.meta["sequence_start"]``, the simulator does) the open activity segment is closed and
recognition starts afresh (``reset_on_sequence``).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from parc.choices import (
    COCO_DETECTOR,
    Defaults,
    choose_defaults,
    missing_class_warning,
    resolve_defaults,
    source_facts,
)
from parc.config import PipelineConfig
from parc.defaults import FUSION_WEIGHT
from parc.errors import ConfigError, ParcError, SinkError
from parc.events import FrameResult
from parc.frames import Frame
from parc.pacing import RateAdvice, camera_rate, declared_fps, rate_advice
from parc.perception.activity import ActivityRecognizer
from parc.perception.detectors.base import Detector
from parc.perception.diagnostics import mapping_warning, no_activity_warning
from parc.perception.types import Detections, Observation
from parc.plan.library import PlanLibrary
from parc.recognition.base import GoalRecognizer
from parc.recognition.belief import GoalBelief
from parc.sinks.base import Sink
from parc.stats import PipelineStats, SequenceSummary

if TYPE_CHECKING:
    from parc.sim.capability import SimulatedSource

__all__ = [
    "COCO_DETECTOR",
    "Pipeline",
    "PipelineStats",
    "SequenceSummary",
    "resolve_defaults",
    "source_facts",
]

class Pipeline:
    """PARC end to end (see the module docstring).

    ``detector``: a :class:`~parc.perception.detectors.base.Detector` (``class_names`` and
    ``detect(frame) -> Detections``, see :mod:`parc.perception.detectors`);
    ``activity``: a :class:`~parc.perception.activity.ActivityRecognizer`; ``recognizer``: a
    :class:`~parc.recognition.base.GoalRecognizer` (None: activities only); ``sinks``: receive every result;
    ``feedback``: feed the recognizer's next actions back to activity fusion (Eq. 2).

    Algorithm 1 belongs to the activity stage (its ``depth`` settings): the pipeline calls its depth stage
    (``activity.measure_depth``, timed as ``depth``) and hands the result to ``activity.update`` (timed as
    ``activity``), so depth runs once per frame and its flags (``depth_invalid``, …) reach the result.
    """

    def __init__(
        self,
        detector: Detector,
        activity: ActivityRecognizer,
        recognizer: GoalRecognizer | None = None,
        *,
        sinks: Sequence[Sink] = (),
        feedback: bool = True,
        reset_on_sequence: bool = True,
        library: PlanLibrary | None = None,
    ) -> None:
        self.detector = detector
        self.activity = activity
        self.recognizer = recognizer
        self.sinks: list[Sink] = list(sinks)
        self.feedback = feedback
        self.reset_on_sequence = reset_on_sequence
        self.library = library
        self.stats = PipelineStats()
        self.observations: list[Observation] = []
        self.sequences: list[SequenceSummary] = []
        self._beliefs: list[GoalBelief] = []
        self._belief: GoalBelief | None = None
        self._last_result: FrameResult | None = None
        self._seq_frames = 0
        self._closed = False
        self.camera_fps: float | None = None  # the source's declared rate, seen by run()
        self._build_warnings: list[str] = []
        self.choice: Defaults | None = None  # set by from_config: the automatic choices and why
        classes = tuple(detector.class_names or ())
        mapping = activity.mapping
        if library is not None and classes and mapping is not None:
            w = mapping_warning(mapping, library.terminals, classes)
            if w is not None:
                self._build_warnings.append(w)
        self.reset()

    # -- construction -----------------------------------------------------------------------------
    @classmethod
    def from_config(
        cls,
        config: PipelineConfig,
        *,
        library: PlanLibrary | None = None,
        source: Iterable[Frame] | None = None,
        sinks: Sequence[Sink] = (),
    ) -> Pipeline:
        """Build every stage from a :class:`~parc.config.PipelineConfig`.

        The detector ``auto`` and the mapping's base are chosen by :func:`parc.choices.choose_defaults` from
        the library and the source (:func:`source_facts`); the choice is kept in :attr:`choice` (its
        ``config``, the explicit configuration that builds this same pipeline again, and its ``reason``). With
        a simulated ``source`` and the ``marker`` detector without settings, the detector gets the simulator's
        colours (:meth:`parc.sim.SimSource.detector_settings`); the marker setting ``palette: sim``
        asks for them explicitly. A mapped class that the detector does not have is a warning
        (:attr:`warnings`). No library (``library=`` or ``config.library``) is a :class:`ConfigError`.
        """
        from parc.corpus import load_library
        from parc.perception.activity import ActivityRecognizer
        from parc.perception.detectors.base import create_detector
        from parc.perception.mapping_io import resolve_mapping
        from parc.recognition.factory import create_recognizer
        from parc.sim.capability import marker_settings

        if library is None and not config.library:
            msg = "no plan library: give --library LIB (or 'library:' in the configuration file)"
            raise ConfigError(msg)
        lib = library if library is not None else load_library(str(config.library))
        if not config.library:
            config = replace(config, library=lib.name)
        simulator, recorded = source_facts(config.source, source)
        choice = choose_defaults(config, lib, simulator=simulator, recorded=recorded)
        config = choice.config
        det_settings = dict(config.detector.settings)
        if config.detector.name == "marker":
            det_settings = marker_settings(det_settings, lib, source)
        try:
            detector = create_detector(config.detector.name, **det_settings)
        except (TypeError, ValueError, AttributeError, KeyError, IndexError, OverflowError) as err:
            if isinstance(err, ParcError):
                raise
            msg = f"detector {config.detector.name!r}: a setting has the wrong type or value ({err}); settings given: {sorted(det_settings)}"
            raise ConfigError(msg) from err
        mapping = resolve_mapping(config.mapping or None)
        mapping.check(lib, classes=detector.class_names)
        classes = tuple(detector.class_names)
        absent = sorted(c for c in mapping.actions if c not in classes)
        depth: Any = False if config.depth is False else (config.depth if isinstance(config.depth, dict) else None)
        activity = ActivityRecognizer(
            mapping,
            depth=depth,
            affordance=config.affordance or None,
            segmenter=config.segmenter or None,
            fusion=config.fusion if config.fusion is not True else FUSION_WEIGHT,
            symbols=lib.terminals,
            holds=config.holds or None,
        )
        from parc.sinks.registry import create_sink

        rc = config.recognizer
        rec = create_recognizer(lib, rc.spec, seed=rc.seed, after_end=rc.after_end, mode=rc.mode, **rc.settings)
        all_sinks: list[Sink] = []
        try:
            for s in config.sinks:
                all_sinks.append(create_sink(s.kind, s.path, **dict(s.settings)))
        except BaseException:  # a bad sink or a stop signal while opening: close the ones already open
            for opened in all_sinks:
                with contextlib.suppress(Exception):
                    opened.close()
            raise
        all_sinks += list(sinks)
        pipe = cls(
            detector,
            activity,
            rec,
            sinks=all_sinks,
            feedback=config.fusion is not False,
            reset_on_sequence=config.reset_on_sequence,
            library=lib,
        )
        pipe.choice = choice
        if absent:
            pipe._build_warnings.append(missing_class_warning(absent, config.detector.name, classes))
        return pipe

    @classmethod
    def for_simulator(
        cls,
        source: SimulatedSource,
        *,
        config: PipelineConfig | None = None,
        sinks: Sequence[Sink] = (),
    ) -> Pipeline:
        """The default pipeline for a :class:`~parc.sim.SimSource` (marker detector with its colours)."""
        cfg = config or PipelineConfig(library=source.library.name if source.library is not None else None)
        return cls.from_config(cfg, library=source.library, source=source, sinks=sinks)

    # -- state ------------------------------------------------------------------------------------
    @property
    def warnings(self) -> list[str]:
        """Why no activity can be, or was, observed ("no silent nothing"; ``parc run`` prints them on stderr):
        no class of the detector maps to a terminal of the library (known when the pipeline is built, with a
        ``library``), and, once frames were processed, no activity observed (naming the classes seen). See
        :mod:`parc.perception.diagnostics`."""
        out = list(self._build_warnings)
        mapping = getattr(self.activity, "mapping", None)
        if self.stats.frames and not self.stats.observations and mapping is not None:
            terms = self.library.terminals if self.library is not None else (self.activity.symbols or ())
            out.append(no_activity_warning(mapping, terms, self.stats.classes_seen, self.stats.frames))
        return out

    def rate_advice(self, camera_fps: float | None = None) -> RateAdvice | None:
        """When the stream runs below the camera rate: the slowest stage and the settings that cut it
        (:func:`parc.pacing.rate_advice`). The camera rate: ``camera_fps``, else the source's declared rate
        (seen by :meth:`run`), else the frames' timestamps."""
        fps = camera_rate(camera_fps or self.camera_fps, self.stats.timestamps_ns)
        mean_parts = getattr(self.detector, "mean_part_ms", None)
        parts = mean_parts() if callable(mean_parts) else None
        return rate_advice(self.stats.mean_ms(), fps, detector=self.detector, part_ms=parts)

    @property
    def belief(self) -> GoalBelief | None:
        """The latest goal belief (the prior before any observation)."""
        return self._belief

    def reset(self) -> None:
        """Start afresh: forget segments, observations and the goal belief (sinks stay open)."""
        self.activity.reset()
        self.observations = []
        self._beliefs = []
        if self.recognizer is not None:
            self.recognizer.reset()
            self._belief = self.recognizer.belief
            if self.feedback:
                self.activity.set_predictions(self._belief.next_actions)
        else:
            self._belief = None

    def _observe(self, obs: Observation) -> GoalBelief | None:
        self.observations.append(obs)
        self.stats.observations += 1
        if self.recognizer is None:
            return None
        belief = self.recognizer.observe(obs.symbol, time_ns=obs.t_end_ns)
        self._belief = belief
        self._beliefs.append(belief)
        if self.feedback:
            self.activity.set_predictions(belief.next_actions)
        return belief

    # -- push -------------------------------------------------------------------------------------
    def update(self, frame: Frame, *, source_ms: float | None = None) -> FrameResult:
        """Process one frame; returns its :class:`FrameResult` (also handed to every sink)."""
        if self._closed:
            msg = "Pipeline.update: the pipeline was closed"
            raise SinkError(msg)
        t0 = time.perf_counter()
        timings: dict[str, float] = {}
        if source_ms is not None:
            timings["source"] = source_ms
        error: str | None = None
        if self.reset_on_sequence and frame.meta.get("sequence_start") and self._last_result is not None:
            self._end_sequence()
            self.reset()
        # detection
        t = time.perf_counter()
        try:
            dets = self.detector.detect(frame)
        except ParcError as err:
            error = f"detector: {err}"
            dets = Detections.empty(self.detector.class_names)
        timings["detect"] = (time.perf_counter() - t) * 1000.0
        if len(dets):
            seen = self.stats.classes_seen
            for name in dets.names:
                seen[name] = seen.get(name, 0) + 1
        # depth (Algorithm 1), then affordances, segmentation, fusion on its result
        t = time.perf_counter()
        measured = self.activity.measure_depth(frame, dets)
        timings["depth"] = (time.perf_counter() - t) * 1000.0
        t = time.perf_counter()
        up = self.activity.update(frame, dets, depth=measured)
        timings["activity"] = (time.perf_counter() - t) * 1000.0
        flags = set(up.flags)
        # goal recognition
        t = time.perf_counter()
        belief = self._belief
        if up.observation is not None:
            belief = self._observe(up.observation)
        timings["recognize"] = (time.perf_counter() - t) * 1000.0
        result = FrameResult(
            frame=frame,
            detections=up.detections,
            affordances=up.affordances,
            activity=up.observation,
            belief=belief,
            timings_ms=timings,
            ground_truth=frame.ground_truth,
            evidence=dict(up.evidence),
            candidates=dict(up.candidates),
            depth=up.depth,
            flags=tuple(sorted(flags)),
            error=error,
        )
        t = time.perf_counter()
        self._write(result)
        timings["sinks"] = (time.perf_counter() - t) * 1000.0
        timings["total"] = (time.perf_counter() - t0) * 1000.0
        self.stats.add(timings, frame.timestamp_ns)
        self._last_result = result
        self._seq_frames += 1
        return result

    def _end_sequence(self) -> FrameResult | None:
        """Close the open segment, record the sequence's summary; returns the extra final result, if any."""
        last = self._last_result
        if last is None:
            return None
        obs = self.activity.flush()
        final: FrameResult | None = None
        if obs is not None:
            belief = self._observe(obs)
            final = replace(last, activity=obs, belief=belief, final=True)
            self._write(final)
        gt = last.ground_truth or {}
        self.sequences.append(
            SequenceSummary(
                sequence=last.frame.meta.get("sequence"),
                true_goal=gt.get("goal"),
                observations=tuple(self.observations),
                belief=self._belief,
                beliefs=tuple(self._beliefs),
                frames=self._seq_frames,
            )
        )
        self._last_result = None
        self._seq_frames = 0
        return final

    def finish(self) -> FrameResult | None:
        """End of stream: emit the activity of a segment still open (returned as a final
        :class:`FrameResult` with ``final=True``, also written to the sinks) and record the
        sequence's :class:`SequenceSummary` in :attr:`sequences`."""
        return self._end_sequence()

    def _write(self, result: FrameResult) -> None:
        for s in self.sinks:
            s.write(result)

    # -- pull -------------------------------------------------------------------------------------
    def run(
        self,
        source: Iterable[Frame],
        *,
        max_frames: int | None = None,
        on_result: Callable[[FrameResult], None] | None = None,
    ) -> Iterator[FrameResult]:
        """Iterate over ``source`` (entered as a context manager when it is one), yielding every result.

        At the end of the stream the open segment is flushed: its activity is attached, with the final
        belief, to a copy of the last result, yielded once more with ``final=True``.
        """
        enter = getattr(source, "__enter__", None)
        ctx = source.__enter__() if enter is not None else source  # type: ignore[attr-defined]
        self.camera_fps = declared_fps(ctx)
        last: FrameResult | None = None
        try:
            it = iter(ctx)
            n = 0
            while max_frames is None or n < max_frames:
                t = time.perf_counter()
                try:
                    frame = next(it)
                except StopIteration:
                    break
                src_ms = (time.perf_counter() - t) * 1000.0
                last = self.update(frame, source_ms=src_ms)
                n += 1
                if on_result is not None:
                    on_result(last)
                yield last
        finally:
            exit_ = getattr(ctx, "__exit__", None)
            if exit_ is not None:
                exit_(None, None, None)
        final = self.finish()
        if final is not None:
            if on_result is not None:
                on_result(final)
            yield final

    def process(self, source: Iterable[Frame], **kw: Any) -> list[FrameResult]:
        """:meth:`run` to the end, returning the list of results."""
        return list(self.run(source, **kw))

    def close(self) -> None:
        """Close every sink (idempotent)."""
        if self._closed:
            return
        self._closed = True
        errors = []
        for s in self.sinks:
            try:
                s.close()
            except ParcError as err:
                errors.append(str(err))
        if errors:
            raise SinkError("; ".join(errors))

    def __enter__(self) -> Pipeline:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
