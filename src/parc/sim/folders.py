"""Writing the simulator's executions as image folders (``parc sim LIB -n N --out DIR``).

One folder per execution: ``DIR/seq_000/color/000000.png``, 16-bit ``depth/000000.png`` in millimetres,
``gt/000000.json`` ground truth, ``intrinsics.json``, ``timestamps.txt`` and ``sequence.json`` with the true
plan, readable with ``parc run --source DIR/seq_000`` (:class:`parc.sources.folder.FolderSource`), plus
``DIR/sequences.jsonl`` (one :func:`sequence_record` per execution).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from parc.errors import ConfigError, SinkError, require
from parc.sim.source import SimSequence, SimSource

__all__ = ["sequence_record", "write_folders"]


def sequence_record(src: SimSource, seq: SimSequence) -> dict[str, Any]:
    rec: dict[str, Any] = seq.to_dict()
    rec["library"] = src.library.name if src.library is not None else None
    rec["objects"] = [{"name": o.name, "bgr": list(o.bgr), "shape": o.shape} for o in src.objects]
    rec["marker_classes"] = src.marker_classes()
    return rec


def write_folders(
    src: SimSource,
    out: Path,
    *,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    png_compression: int = 1,
) -> int:
    """Write every sequence of ``src`` as an image folder under ``out``; returns the number of frames.

    ``png_compression``: OpenCV's PNG level, 0 (none, fastest) to 9 (smallest)."""
    cv2: Any = require("cv2", "vision")
    if not 0 <= int(png_compression) <= 9:
        msg = f"png_compression: expected a level 0..9, found {png_compression}"
        raise ConfigError(msg)
    if out.exists() and any(p.name != ".parc-lock" for p in out.iterdir()) and not overwrite:
        msg = f"{out}: already exists and is not empty (pass --overwrite to replace its sequences)"
        raise SinkError(msg)
    n = 0
    png = [cv2.IMWRITE_PNG_COMPRESSION, int(png_compression)]
    try:
        out.mkdir(parents=True, exist_ok=True)
        with (out / "sequences.jsonl").open("w", encoding="utf-8") as index:
            for seq in src.sequences:
                d = out / f"seq_{seq.index:03d}"
                for sub in ("color", "depth", "gt"):
                    (d / sub).mkdir(parents=True, exist_ok=True)
                k = src.intrinsics
                (d / "intrinsics.json").write_text(
                    json.dumps(
                        {
                            "width": k.width,
                            "height": k.height,
                            "fx": k.fx,
                            "fy": k.fy,
                            "cx": k.cx,
                            "cy": k.cy,
                            "depth_scale": 0.001,
                        }
                    )
                    + "\n"
                )
                rec = sequence_record(src, seq)
                (d / "sequence.json").write_text(json.dumps(rec, indent=1) + "\n")
                index.write(json.dumps({**rec, "folder": d.name}) + "\n")
                with (d / "timestamps.txt").open("w") as ts:
                    for f in src.frames(seq):
                        gt = f.ground_truth or {}
                        i = gt["frame"]
                        name = f"{i:06d}"
                        if not cv2.imwrite(str(d / "color" / f"{name}.png"), f.color, png):
                            msg = f"{d / 'color' / name}.png: OpenCV could not write the image"
                            raise SinkError(msg)
                        if not cv2.imwrite(str(d / "depth" / f"{name}.png"), f.depth, png):
                            msg = f"{d / 'depth' / name}.png: OpenCV could not write the image"
                            raise SinkError(msg)
                        (d / "gt" / f"{name}.json").write_text(json.dumps(gt) + "\n")
                        ts.write(f"{i} {f.timestamp_ns / 1e9:.6f}\n")
                        n += 1
                        if progress is not None:
                            progress(n)
    except OSError as err:
        msg = f"{out}: cannot write the simulated sequences ({err.strerror or err})"
        raise SinkError(msg) from err
    return n
