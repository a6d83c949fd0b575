"""The one rule for PARC's automatic choices: which detector ``auto`` means and which mapping goes with it.

:func:`choose_defaults` states it, returns the choice with a one-line reason (``parc run`` prints it, the event
log's header and ``--save-config`` record it). The rule, in order:

1. **A detector named** (``--detector``, ``detector: {name: …}``) is kept as it is (``darknet+mediapipe`` gets
   :data:`COCO_DETECTOR`'s settings under the ones given, as ``auto`` would). ``marker`` without settings
   on a simulated source gets the simulator's colours (from a ``parc sim`` recording: the colours it recorded).
2. **``auto`` on a simulated source** (``sim://…``, a folder or bag written by ``parc sim``) → ``marker`` with
   the simulator's colours.
3. **``auto`` with a library over COCO objects** (at least half of its terminals are produced from COCO classes
   by the mapping in effect: ``coco-kitchen`` with the ``--map`` items on top, or the mapping file given)
   → :data:`COCO_DETECTOR` (Yolo-Fastest-1.1-XL + MediaPipe hands).
4. **``auto`` otherwise** (a real camera or recording, a library of other symbols) → a
   :class:`~parc.errors.ConfigError` naming the ``--detector`` / ``--map`` to give: PARC does not guess a
   detector that cannot see the library's objects.

The mapping follows from the detector, whoever named it: with a **COCO detector** (a ``darknet`` part with its
registry model, i.e. no ``cfg``/``names`` of its own) a mapping without ``from`` is laid **over**
``coco-kitchen`` (``--map`` items and ``actions`` are added to it, ``hands``/``default``/``ignore`` replace its
own); with any other detector it is laid over the default ``Hold({class})``. A mapping with ``from`` (``--map-file``)
is the base itself. A mapped class that the detector does not have is a warning (:func:`missing_class_warning`,
given the detector's classes once it is built).

>>> from parc.plan.library import PlanLibrary, Rule
>>> lib = PlanLibrary(("Hold(cup)", "Hold(bottle)"), ("Drink",), ("Drink",), (Rule("Drink", ("Hold(bottle)", "Hold(cup)")),))
>>> d = choose_defaults(PipelineConfig(library="drink"), lib)
>>> d.config.detector.name, d.config.mapping
('darknet+mediapipe', {'from': 'coco-kitchen'})
>>> choose_defaults(PipelineConfig(mapping={"actions": {"cup": "Hold(cup)"}}), lib).config.mapping
{'actions': {'cup': 'Hold(cup)'}, 'from': 'coco-kitchen'}
>>> choose_defaults(PipelineConfig(), lib, simulator=True).config.detector.name
'marker'
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from parc.config import AUTO_DETECTOR, DetectorConfig, PipelineConfig
from parc.errors import ConfigError

if TYPE_CHECKING:
    from parc.perception.mapping import ActionMapping
    from parc.plan.library import PlanLibrary

__all__ = [
    "COCO_CLASSES",
    "COCO_DETECTOR",
    "COCO_MAPPING",
    "Defaults",
    "choose_defaults",
    "is_coco_detector",
    "missing_class_warning",
    "resolve_defaults",
    "source_facts",
]

#: The real-camera default detector: COCO objects from Yolo-Fastest-1.1-XL at 320×320 (OpenCV's Darknet
#: loader, the model fetched through :mod:`parc.assets`) plus MediaPipe hands (``hand``).
COCO_DETECTOR = DetectorConfig("darknet+mediapipe", {"darknet": {"model": "yolo-fastest-1.1-xl", "input_size": 320}})
COCO_MAPPING = "coco-kitchen"

#: The 80 classes of COCO (the detection benchmark; the Darknet models of the asset registry), in its order.
COCO_CLASSES: tuple[str, ...] = (
    "person", "bicycle", "car", "motorbike", "aeroplane", "bus", "train", "truck", "boat", "traffic light",
    "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog", "horse", "sheep", "cow",
    "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella", "handbag", "tie", "suitcase", "frisbee",
    "skis", "snowboard", "sports ball", "kite", "baseball bat", "baseball glove", "skateboard", "surfboard",
    "tennis racket", "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple",
    "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "sofa",
    "pottedplant", "bed", "diningtable", "toilet", "tvmonitor", "laptop", "mouse", "remote", "keyboard",
    "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book", "clock", "vase", "scissors",
    "teddy bear", "hair drier", "toothbrush",
)  # fmt: skip


@dataclass(frozen=True)
class Defaults:
    """What :func:`choose_defaults` chose: ``config`` with an explicit detector and mapping (never ``auto``; the
    same config chooses the same again, so ``--save-config`` reproduces the run), ``reason``: one line saying
    what and why."""

    config: PipelineConfig
    reason: str


def is_coco_detector(detector: DetectorConfig) -> bool:
    """Whether ``detector`` reports COCO classes: it has a ``darknet`` part that uses a model of the asset
    registry (all of them COCO models), i.e. no ``cfg`` or ``names`` of its own.

    >>> is_coco_detector(COCO_DETECTOR), is_coco_detector(DetectorConfig("marker"))
    (True, False)
    >>> is_coco_detector(DetectorConfig("darknet", {"cfg": "m.cfg", "weights": "m.weights", "names": "m.names"}))
    False
    """
    parts = detector.name.split("+")
    if "darknet" not in parts:
        return False
    s = detector.settings
    if len(parts) == 1:
        own = dict(s)
    else:
        nested = s.get("darknet")
        own = dict(nested) if isinstance(nested, Mapping) else {}
        own.update({k.partition(".")[2]: v for k, v in s.items() if k.startswith("darknet.")})
    return not ({"cfg", "names"} & set(own))


def _with_base(mapping: Mapping[str, Any], coco: bool) -> dict[str, Any]:
    """The mapping configuration with its base made explicit (``from: coco-kitchen`` for a COCO detector)."""
    out = dict(mapping)
    if coco and "from" not in out:
        out["from"] = COCO_MAPPING
    return out


def _mapping(cfg: Mapping[str, Any]) -> ActionMapping:
    from parc.perception.mapping_io import resolve_mapping

    return resolve_mapping(dict(cfg) or None, where="mapping")


def _coco_share(library: PlanLibrary, mapping: ActionMapping) -> tuple[int, int]:
    """(terminals produced from COCO classes by ``mapping``, terminals)."""
    terms = set(library.terminals)
    produced = {a for c in COCO_CLASSES if (a := mapping.action_for(c)) in terms}
    return len(produced), len(terms)


def _describe_mapping(cfg: Mapping[str, Any]) -> str:
    base = cfg.get("from")
    n = len(cfg.get("actions") or {})
    other = sorted(k for k in cfg if k not in ("from", "actions"))
    parts = [f"mapping {base}" if base else "mapping Hold({class})"]
    if n:
        parts.append(f"+ {n} --map item{'s' if n > 1 else ''}")
    if other:
        parts.append(f"({', '.join(other)} given)")
    return " ".join(parts)


def _fail_not_coco(library: PlanLibrary, name: str, produced: int, total: int) -> ConfigError:
    terms = sorted(library.terminals)
    shown = ", ".join(terms[:8]) + (f", … (+{len(terms) - 8})" if len(terms) > 8 else "")
    example = terms[0] if terms else "Hold(x)"
    msg = (
        f"no --detector given and none can be chosen for library {name!r}: the source is not simulated and "
        f"the library is not over COCO objects ({produced} of {total} terminals come from COCO classes through "
        f"{COCO_MAPPING}); its terminals are {shown}. Name a detector that sees them and map its classes: "
        f"--detector darknet+mediapipe --map 'COCO_CLASS={example}' (COCO objects, one --map per terminal), "
        f"--detector onnx --detector-setting model=M.onnx --detector-setting names=N.txt --map 'CLASS={example}', "
        "or --detector marker --detector-setting palette=sim (the coloured markers of `parc sim`); "
        "docs/perception.md, 'Defaults'"
    )
    return ConfigError(msg)


def choose_defaults(
    config: PipelineConfig,
    library: PlanLibrary,
    *,
    simulator: bool = False,
    recorded: tuple[dict[str, Any], str] | None = None,
) -> Defaults:
    """Make the automatic choices of ``config`` (see the module docstring for the rule).

    ``simulator``: the source is the simulator or a recording of it; ``recorded``: the marker settings such a
    recording names and the file they came from. Settings given with ``auto`` are laid over the chosen
    detector's (nested or dotted for a composite).
    """
    det = config.detector
    name = config.library or getattr(library, "name", "") or "the library"
    user = dict(det.settings)
    why: str
    coco = False  # the automatic choice is the COCO detector
    if det.name == COCO_DETECTOR.name:  # named or not, the real-camera default is one configuration
        chosen = DetectorConfig(COCO_DETECTOR.name, {**COCO_DETECTOR.settings, **user})
        why = "given"
    elif det.name != AUTO_DETECTOR:
        chosen = det
        why = "given"
        if det.name == "marker" and not user and recorded is not None:
            chosen = DetectorConfig("marker", dict(recorded[0]))
            why = f"given; the simulator's colours from {recorded[1]}"
        elif det.name == "marker" and not user and simulator:
            why = "given; the simulator's colours"
    elif simulator or recorded is not None:
        if recorded is not None:
            chosen = DetectorConfig("marker", {**recorded[0], **user})
            why = f"auto: a recording of the simulator, its colours from {recorded[1]}"
        else:
            chosen = DetectorConfig("marker", user)
            why = "auto: a simulated source, the simulator's colours"
    else:
        produced, total = _coco_share(library, _mapping(_with_base(config.mapping, coco=True)))
        if not (total and 2 * produced >= total):
            raise _fail_not_coco(library, name, produced, total)
        chosen = DetectorConfig(COCO_DETECTOR.name, {**COCO_DETECTOR.settings, **user})
        coco = True
        why = (
            f"auto: library {name} is over COCO objects ({produced} of {total} terminals are COCO classes) "
            "and the source is not simulated"
        )
    mapping = _with_base(config.mapping, coco=coco or is_coco_detector(chosen))
    resolved = replace(config, detector=chosen, mapping=mapping)
    reason = f"detector {chosen.name} ({why}); {_describe_mapping(mapping)}"
    return Defaults(resolved, reason)


def resolve_defaults(
    config: PipelineConfig,
    library: PlanLibrary,
    *,
    simulator: bool = False,
    recorded: tuple[dict[str, Any], str] | None = None,
) -> PipelineConfig:
    """:func:`choose_defaults`' configuration alone."""
    return choose_defaults(config, library, simulator=simulator, recorded=recorded).config


def missing_class_warning(classes: Sequence[str], detector: str, known: Sequence[str]) -> str:
    """The message for mapped ``classes`` that the ``detector`` (whose classes are ``known``) never reports."""
    shown = ", ".join(known[:90]) + (f", … (+{len(known) - 90})" if len(known) > 90 else "")
    return (
        f"mapped class{'es' if len(classes) > 1 else ''} {', '.join(repr(c) for c in classes)} "
        f"{'are' if len(classes) > 1 else 'is'} not a class of the detector {detector}, so "
        f"{'they' if len(classes) > 1 else 'it'} can never be observed; its classes are: {shown}"
    )


def source_facts(uri: str | None, source: object = None) -> tuple[bool, tuple[dict[str, Any], str] | None]:
    """What the rule of defaults needs to know of a source: whether it is simulated (an open ``source`` that
    knows the simulator's colours, or a ``sim:`` URI), and the marker settings a recording of ``parc sim``
    names with the file they came from (None for any other source). Reads at most a small index file."""
    from parc.sim.capability import SimulatedSource, recorded_marker_settings

    simulator = isinstance(source, SimulatedSource) or (
        source is None and uri is not None and uri.lower().startswith("sim:")
    )
    found = recorded_marker_settings(uri, source) if uri else None
    return simulator, None if found is None else (found[0], str(found[1]))
