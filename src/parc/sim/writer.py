"""What ``parc sim`` writes, as a library function: :func:`write_simulation` renders a :class:`SimSource` into
image folders (one per execution) or a ROS bag, with ``sequences.jsonl`` (every execution's goal and plan)
and ``pipeline.yaml`` (a configuration that runs PARC on what was written, with the simulator's marker
colours); beside a bag, also the sidecar that names those colours (:func:`parc.sim.recording.write_sidecar`).

>>> import tempfile, pathlib
>>> from parc.sim import SimSource
>>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
>>> w = write_simulation(SimSource("teadomain", 1, seed=0, width=64, height=48, fps=5), out)
>>> w.kind, w.frames > 0, w.sequences.name, w.config.name
('folder', True, 'sequences.jsonl', 'pipeline.yaml')
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from parc.errors import ConfigError, SinkError
from parc.frames import Frame
from parc.media import BAG_SUFFIXES, FILE_SINK_SUFFIXES, IMAGE_SUFFIXES, VIDEO_READ_SUFFIXES
from parc.sim.folders import sequence_record, write_folders
from parc.sim.source import SimSource

__all__ = ["SimWritten", "simulation_kind", "write_simulation"]


@dataclass(frozen=True)
class SimWritten:
    """What :func:`write_simulation` wrote: frames, the output, its kind (``folder``/``bag``), the plans
    (``sequences.jsonl``) and the configuration to run PARC on it (``pipeline.yaml``)."""

    frames: int
    out: Path
    kind: str
    sequences: Path
    config: Path


#: Suffixes of files ``parc sim`` does not write (it writes an image folder or a bag): refused for ``-o``.
NOT_WRITTEN_SUFFIXES = tuple(dict.fromkeys((*VIDEO_READ_SUFFIXES, ".gif", *IMAGE_SUFFIXES, *FILE_SINK_SUFFIXES)))


def simulation_kind(out: Path, kind: str | None = None, *, library: str | None = None) -> str:
    """``bag`` for a ``.mcap``/``.db3``/``.bag`` output, else ``folder`` (``kind`` forces one). A file
    ``parc sim`` does not write (a video, an image, an event log) is a :class:`~parc.errors.ConfigError`
    naming the command that does, unless ``kind`` is ``folder`` (a folder may be named so on purpose)."""
    if out.suffix.lower() in NOT_WRITTEN_SUFFIXES and kind != "folder":
        msg = (
            f"-o {out}: parc sim writes an image folder or a bag ({', '.join(BAG_SUFFIXES)}), not a "
            f"{out.suffix} file; for an annotated video of the simulator: parc run --source "
            f"sim://{library or 'LIB'} -o {out} (or parc demo)"
        )
        raise ConfigError(msg)
    return kind or ("bag" if out.suffix.lower() in BAG_SUFFIXES else "folder")


def write_simulation(
    src: SimSource,
    out: Path,
    *,
    kind: str | None = None,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    color_format: str = "jpeg",
    jpeg_quality: int = 90,
    start_time_ns: int | None = None,
    png_compression: int = 1,
    library_name: str | None = None,
) -> SimWritten:
    """Render every execution of ``src`` into ``out`` (see the module docstring); ``progress(i)`` after frame i.

    ``library_name``: what ``pipeline.yaml`` names when the source's library has no name (the spec it was
    opened from); ``start_time_ns``: the bag's first timestamp (default: now).
    """
    kind = simulation_kind(out, kind)
    fallback = library_name or ""
    if kind == "bag":
        try:
            from parc.sinks.bag import BagWriter
        except ImportError as err:
            msg = "parc sim --out *.mcap/.db3/.bag needs the ROS bag writer (parc.sinks.bag, extra 'ros')"
            raise SinkError(msg) from err

        def frames() -> Iterator[Frame]:
            for i, f in enumerate(src, start=1):
                if progress is not None:
                    progress(i)
                yield f

        with BagWriter(
            out,
            overwrite=overwrite,
            color_format=color_format,  # type: ignore[arg-type]
            jpeg_quality=jpeg_quality,
            start_time_ns=time.time_ns() if start_time_ns is None else start_time_ns,
        ) as writer:
            n = writer.write_all(frames())
        side = out.with_name(out.name + ".sequences.jsonl")  # beside the bag (a file or a rosbag2 folder)
        with side.open("w", encoding="utf-8") as fh:
            for seq in src.sequences:
                fh.write(json.dumps(sequence_record(src, seq)) + "\n")
        from parc.sim.recording import write_sidecar

        write_sidecar(  # beside the bag: what `parc run --detector marker` needs (its colours)
            out,
            library=src.library.name if src.library is not None else fallback,
            detector_settings=src.detector_settings(),
            sequences=str(side.name),
            goals=[s.goal for s in src.sequences],
        )
    else:
        n = write_folders(src, out, overwrite=overwrite, progress=progress, png_compression=png_compression)
        side = out / "sequences.jsonl"
    return SimWritten(n, out, kind, side, _write_config(src, out, kind, fallback))


def _write_config(src: SimSource, out: Path, kind: str, fallback: str) -> Path:
    """A configuration to run PARC on what was written (marker colours of the simulator)."""
    from parc.config import DetectorConfig, PipelineConfig, save_config

    lib_name: Any = src.library.name if src.library is not None else fallback
    # relative to the configuration file; "." is the folder itself: every execution with its true goal
    first = Path(out.name) if kind == "bag" else Path()
    cfg_path = out.with_name(out.name + ".pipeline.yaml") if kind == "bag" else (out / "pipeline.yaml")
    save_config(
        PipelineConfig(
            library=lib_name if lib_name else fallback,
            source=str(first),
            detector=DetectorConfig("marker", {"palette": "sim"}),
        ),
        cfg_path,
    )
    return cfg_path
