"""Replaying what ``parc sim`` wrote: :class:`SimRecordingSource` and the recordings' sidecar metadata.

``parc sim LIB -n N --out DIR`` writes one image folder per execution (``DIR/seq_000`` …) and ``DIR/sequences.jsonl``
(one line per execution: goal, plan, objects, marker classes). :class:`SimRecordingSource` plays every execution
of such a folder in turn, each frame carrying its ground truth (``Frame.ground_truth``, with the true goal),
``meta["sequence"]`` and ``meta["sequence_start"]`` on the first frame of each execution, exactly like the live
simulator, so goal recognition restarts per execution and each is scored against its own goal. It also knows the
marker detector's colours (:meth:`SimRecordingSource.detector_settings`) and the library. Open it with
``sim://DIR`` or, through the source registry, with the folder itself (``parc run --source DIR``).

Bags written by ``parc sim`` (``run.mcap``) get a sidecar ``run.mcap.parc.yaml`` naming the library and the
marker classes; :func:`recorded_detector_settings` finds it, so ``--detector marker`` needs no
``--detector-setting palette=sim`` on them.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Any

import yaml

from parc import safeyaml
from parc.errors import SourceError
from parc.frames import Frame
from parc.jsonlines import json_lines
from parc.plan.library import PlanLibrary

__all__ = [
    "INDEX_NAME",
    "SimRecordingSource",
    "is_sim_recording",
    "read_sidecar",
    "recorded_detector_settings",
    "sidecar_path",
    "write_sidecar",
]

INDEX_NAME = "sequences.jsonl"
SIDECAR_SUFFIX = ".parc.yaml"


def is_sim_recording(path: str | Path) -> bool:
    """Whether ``path`` is a folder written by ``parc sim`` (it has ``sequences.jsonl``)."""
    p = Path(path)
    return p.is_dir() and (p / INDEX_NAME).is_file()


def _read_index(folder: Path) -> list[dict[str, Any]]:
    index = folder / INDEX_NAME
    out: list[dict[str, Any]] = []
    text = safeyaml.read_text(index, error=SourceError, what="the index of the simulated executions")
    for at, rec in json_lines(text, str(index), error=SourceError, expected="one JSON object per execution"):
        if not isinstance(rec, dict) or not isinstance(rec.get("folder"), str):
            line = json.dumps(rec)
            msg = f"{at}: expected an object with a 'folder' (e.g. \"seq_000\"), found {line[:60]!r}"
            raise SourceError(msg)
        sub = Path(rec["folder"])
        if sub.is_absolute() or ".." in sub.parts:
            msg = f"{at}: 'folder' must name a sub-folder of {folder}, found {rec['folder']!r}"
            raise SourceError(msg)
        out.append(rec)
    if not out:
        msg = f"{index}: no execution listed"
        raise SourceError(msg)
    return out


class SimRecordingSource:
    """Every execution of a ``parc sim`` folder in turn, with its ground truth (see the module docstring).

    ``sequences``: play only these execution numbers (0-based; default all). Other options go to each
    execution's :class:`~parc.sources.folder.PairFolderSource`.
    """

    def __init__(self, folder: str | Path, *, sequences: list[int] | None = None, **options: Any) -> None:
        from parc.sources.folder import PairFolderSource

        self.folder = Path(folder)
        if not is_sim_recording(self.folder):
            msg = f"{self.folder}: not a folder written by `parc sim` (no {INDEX_NAME})"
            raise SourceError(msg)
        records = _read_index(self.folder)
        if sequences is not None:
            records = [r for k, r in enumerate(records) if k in set(sequences)]
        self.records = records
        self.name = f"sim-recording:{self.folder}"
        self._parts = [PairFolderSource(self.folder / r["folder"], **options) for r in records]
        self._skipped: list[str] = []
        self._library: PlanLibrary | None = None
        first = self._parts[0]
        self.intrinsics = first.intrinsics

    @property
    def goals(self) -> list[str | None]:
        """The true goal of each execution."""
        return [r.get("goal") for r in self.records]

    @property
    def length(self) -> int | None:
        return sum(p.length or 0 for p in self._parts)

    @property
    def skipped(self) -> list[str]:
        return [*self._skipped, *(s for p in self._parts for s in p.skipped)]

    @property
    def library(self) -> PlanLibrary | None:
        """The plan library the executions were simulated from (loaded by name; None when unknown)."""
        if self._library is None:
            name = next((r.get("library") for r in self.records if r.get("library")), None)
            if name:
                import warnings

                from parc.corpus import load_library
                from parc.errors import ParcError

                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        self._library = load_library(str(name))
                except ParcError:
                    self._library = None
        return self._library

    def detector_settings(self) -> dict[str, Any]:
        """Settings of the ``marker`` detector for the recorded scene (its colours)."""
        for r in self.records:
            if r.get("marker_classes"):
                return {"classes": r["marker_classes"]}
        msg = f"{self.folder / INDEX_NAME}: no marker classes recorded"
        raise SourceError(msg)

    def __enter__(self) -> SimRecordingSource:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        return None

    def __iter__(self) -> Iterator[Frame]:
        self._skipped = []
        index = 0
        for k, (rec, part) in enumerate(zip(self.records, self._parts, strict=True)):
            seq_folder = self.folder / rec["folder"]
            first = True
            for frame in part:
                number = frame.meta.get("number")
                gt: dict[str, Any] = {}
                gt_file = seq_folder / "gt" / f"{int(number):06d}.json" if number is not None else None
                if gt_file is not None and gt_file.is_file():
                    try:
                        loaded = json.loads(gt_file.read_text(encoding="utf-8"))
                        gt = loaded if isinstance(loaded, dict) else {}
                    except (OSError, ValueError, RecursionError) as err:
                        self._skipped.append(f"{gt_file}: unreadable ground truth ({err}); frame kept without it")
                gt.setdefault("goal", rec.get("goal"))
                gt.setdefault("sequence", k)
                meta = {**frame.meta, "sequence": k, "sequence_start": first}
                first = False
                yield replace(frame, index=index, meta=meta, ground_truth=gt)
                index += 1


def sidecar_path(recording: str | Path) -> Path:
    """``run.mcap`` → ``run.mcap.parc.yaml`` (the metadata ``parc sim`` writes beside a recording)."""
    p = Path(recording)
    return p.with_name(p.name + SIDECAR_SUFFIX)


def write_sidecar(
    recording: str | Path, *, library: str | None, detector_settings: dict[str, Any], **extra: Any
) -> Path:
    """Write the sidecar of a recording: the library and the marker detector's settings (its colours)."""
    path = sidecar_path(recording)
    data = {
        "parc_recording": 1,
        "producer": "parc sim",
        "library": library,
        "detector": {"name": "marker", "settings": detector_settings},
        **extra,
    }
    text = "# what PARC needs to run on this recording (written by `parc sim`)\n" + yaml.safe_dump(
        data, sort_keys=False, default_flow_style=None, width=120
    )
    path.write_text(text, encoding="utf-8")
    return path


def read_sidecar(recording: str | Path) -> dict[str, Any] | None:
    """The sidecar of a recording, or None when it has none; a sidecar that cannot be read is a
    :class:`~parc.errors.SourceError` naming it (``run.mcap.parc.yaml:3: …``)."""
    path = sidecar_path(recording)
    if not path.is_file():
        return None
    # read like every untrusted YAML (parc.safeyaml: size limit, strict UTF-8, bounded nesting and aliases,
    # integers of at most 4,300 digits): a damaged sidecar is an error naming it, not a crash or a silent skip
    text = safeyaml.read_text(path, error=SourceError, what="the recording's sidecar")
    node = safeyaml.compose(text, source=str(path), error=SourceError, syntax="invalid YAML", column=False)
    data = safeyaml.construct(node, source=str(path), error=SourceError) if node is not None else None
    return data if isinstance(data, dict) and data.get("parc_recording") else None


def recorded_detector_settings(source: str) -> tuple[dict[str, Any], Path] | None:
    """The marker settings recorded for a source (a ``parc sim`` folder or a bag with a sidecar), and where they
    came from; None for any other source."""
    base = source.split("?", 1)[0]
    for prefix in ("sim://", "file://", "bag:", "folder:"):
        if base.startswith(prefix):
            base = base[len(prefix) :]
    if "://" in base:
        return None
    path = Path(base)
    if is_sim_recording(path):
        try:
            return SimRecordingSource(path).detector_settings(), path / INDEX_NAME
        except SourceError:
            return None
    side = read_sidecar(path)
    if side is None:
        return None
    det = side.get("detector")
    if isinstance(det, dict) and det.get("name") == "marker" and isinstance(det.get("settings"), dict):
        return dict(det["settings"]), sidecar_path(path)
    return None
