"""Rerun sink (``rerun-sdk``, extra ``rerun``): what PARC sees and believes, as time series.

Entities (timelines ``frame`` = frame index and ``time`` = frame timestamp):

=================================  ==================================================================
``camera``                         ``Pinhole`` with the frame's intrinsics (RDF camera axes): the depth shows in 3-D
``camera/image``                   colour image, JPEG-encoded (``EncodedImage``; ``image_format="raw"``: BGR pixels)
``camera/depth``                   depth, 16-bit PNG-encoded (``EncodedDepthImage``; ``DepthImage`` for float depth
                                   or ``depth_format="raw"``), ``meter`` from the frame's depth scale
``camera/image/detections``        detection boxes, labelled ``class 0.87`` (class ids kept)
``camera/image/affordances``       hand → object segments, labelled ``Hold(mug) 0.62``
``camera/image/hands/<k>``         the ``k``-th hand's keypoints (``Points2D``, one keypoint id per landmark;
                                   the ``AnnotationContext`` on ``camera/image/hands`` names the 21 landmarks and
                                   gives the skeleton's connections, which the viewer draws as lines)
``goals/<goal>``                   P(goal) after each belief (one scalar series per goal)
``next_actions``                   text log of the predicted next actions
``activity``                       text log of each activity sent to goal recognition
``timings_ms/<stage>``             per-stage latency
=================================  ==================================================================

Targets: ``rerun:PATH.rrd`` (or ``PATH.rrd``) saves a recording file; ``rerun:live`` streams to a viewer
already running on this machine (``rerun`` listening on ``rerun+http://127.0.0.1:9876/proxy``);
``rerun:live@HOST:PORT`` or ``rerun:rerun+http://…/proxy`` to another; ``rerun:spawn`` starts a viewer bound to
127.0.0.1 and streams to it.

Privacy: PARC sets ``TELEMETRY_ENABLED=false`` (Rerun's OpenTelemetry tracing) unless the user set it, never
starts a server bound beyond 127.0.0.1, and starts a spawned viewer with a private configuration folder in
which Rerun's anonymous usage analytics are disabled. Saving to a file starts no viewer and no server.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from parc.errors import SinkError, require
from parc.events import FrameResult
from parc.sinks.keypoints import HAND_CONNECTIONS, HAND_KEYPOINT_NAMES, keypoint_rows

__all__ = ["RerunSink", "viewer_config_home"]


def _rerun() -> Any:
    os.environ.setdefault("TELEMETRY_ENABLED", "false")
    return require("rerun", "rerun")


def viewer_config_home() -> Path:
    """A PARC-owned XDG config folder whose ``rerun/analytics.json`` disables Rerun's usage analytics."""
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "parc" / "rerun-viewer-config"
    cfg = base / "rerun" / "analytics.json"
    if not cfg.is_file():
        cfg.parent.mkdir(parents=True, exist_ok=True)
        cfg.write_text(json.dumps({"analytics_enabled": False, "analytics_id": "parc-disabled", "metadata": {}}))
    return base


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: Free space under which a closed ``.rrd`` counts as cut short by a full disk (the SDK reports no write error).
_FULL_DISK_BYTES = 256 * 1024


class RerunSink:
    """Log every :class:`FrameResult` to Rerun (see the module docstring for entities and targets).

    ``images`` / ``depth`` turn the image entities off (a lighter recording); ``image_every`` logs one image
    in N frames (boxes and beliefs are logged on every frame); ``image_format`` ``"jpeg"`` (default) or ``"raw"``,
    ``jpeg_quality`` (default 85); ``depth_format`` ``"png"`` (default, lossless) or ``"raw"``; ``pinhole``: log
    the camera intrinsics (default True; frames without intrinsics get the RealSense-like default for their size).
    """

    def __init__(
        self,
        target: str = "parc.rrd",
        *,
        application_id: str = "parc",
        recording_id: str | None = None,
        images: bool = True,
        depth: bool = True,
        image_every: int = 1,
        image_format: str = "jpeg",
        jpeg_quality: int = 85,
        depth_format: str = "png",
        pinhole: bool = True,
        spawn_timeout_s: float = 10.0,
    ) -> None:
        if image_format not in ("jpeg", "raw") or depth_format not in ("png", "raw"):
            msg = (
                f"rerun sink: expected image_format 'jpeg' or 'raw' and depth_format 'png' or 'raw', found "
                f"{image_format!r} and {depth_format!r}"
            )
            raise SinkError(msg)
        if not 1 <= int(jpeg_quality) <= 100:
            msg = f"rerun sink: jpeg_quality: expected 1..100, found {jpeg_quality}"
            raise SinkError(msg)
        rr = _rerun()
        self.rr = rr
        self.images, self.depth = images, depth
        self.image_every = max(1, int(image_every))
        self.image_format, self.depth_format = image_format, depth_format
        self.jpeg_quality = int(jpeg_quality)
        self.pinhole = pinhole
        self._intrinsics: Any = None
        self._viewer: subprocess.Popen[bytes] | None = None
        self._closed = False
        self._last_belief: Any = None
        self._hands_logged = 0  # hand entities written on the previous frame (cleared when fewer now)
        self._hands_context = False
        self.target = target
        try:
            self.rec = rr.RecordingStream(application_id=application_id, recording_id=recording_id or str(uuid.uuid4()))
        except Exception as err:
            msg = f"rerun sink: cannot create a recording: {err}"
            raise SinkError(msg) from err
        try:
            if target == "spawn":
                port = _free_port()
                self._viewer = self._spawn(port)
                url = f"rerun+http://127.0.0.1:{port}/proxy"
                self._wait_port(port, spawn_timeout_s)
                self.rec.connect_grpc(url)
                self.where = url
            elif target == "live" or target.startswith(("live@", "rerun://", "rerun+http://", "rerun+https://")):
                url = "rerun+http://127.0.0.1:9876/proxy"
                if target.startswith("live@"):
                    url = f"rerun+http://{target[5:]}/proxy"
                elif target != "live":
                    url = target
                self.rec.connect_grpc(url)
                self.where = url
            else:
                path = Path(target)
                if path.suffix.lower() != ".rrd":
                    msg = f"rerun sink: expected a .rrd path, 'live', 'live@HOST:PORT' or 'spawn', found {target!r}"
                    raise SinkError(msg)
                path.parent.mkdir(parents=True, exist_ok=True)
                self.rec.save(str(path))
                self.where = str(path)
        except SinkError:
            self.close()
            raise
        except Exception as err:
            self.close()
            msg = f"rerun sink {target!r}: {err}"
            raise SinkError(msg) from err

    def _spawn(self, port: int) -> subprocess.Popen[bytes]:
        exe = shutil.which("rerun")
        cmd = [exe] if exe else [sys.executable, "-m", "rerun"]
        env = dict(os.environ, XDG_CONFIG_HOME=str(viewer_config_home()), TELEMETRY_ENABLED="false")
        try:
            return subprocess.Popen(
                [*cmd, "--bind", "127.0.0.1", "--port", str(port)],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        except OSError as err:
            msg = f"rerun sink: cannot start the Rerun viewer ({err})"
            raise SinkError(msg) from err

    def _wait_port(self, port: int, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self._viewer is not None and self._viewer.poll() is not None:
                msg = f"rerun sink: the spawned viewer exited with code {self._viewer.returncode} (no display?)"
                raise SinkError(msg)
            with socket.socket() as s:
                s.settimeout(0.2)
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    return
            time.sleep(0.1)
        msg = f"rerun sink: the spawned viewer did not listen on 127.0.0.1:{port} within {timeout_s:g} s"
        raise SinkError(msg)

    def write(self, result: FrameResult) -> None:
        if self._closed:
            msg = "rerun sink: closed"
            raise SinkError(msg)
        rr, rec = self.rr, self.rec
        fr = result.frame
        try:
            rec.set_time("frame", sequence=int(fr.index))
            rec.set_time("time", timestamp=np.datetime64(int(fr.timestamp_ns), "ns"))
            if self.images and fr.index % self.image_every == 0:
                self._log_images(fr)
            det = result.detections
            if len(det):
                names = det.names
                labels = [f"{n} {c:.2f}" for n, c in zip(names, det.confidence.tolist(), strict=True)]
                rec.log(
                    "camera/image/detections",
                    rr.Boxes2D(array=det.xyxy, array_format=rr.Box2DFormat.XYXY, labels=labels, class_ids=det.class_id),
                )
            else:
                rec.log("camera/image/detections", rr.Clear(recursive=False))
            if result.affordances and len(det):
                centers = det.centers
                strips = [
                    [centers[a.hand].tolist(), centers[a.obj].tolist()]
                    for a in result.affordances
                    if 0 <= a.hand < len(det) and 0 <= a.obj < len(det)
                ]
                labels = [
                    f"{a.action} {a.probability:.2f}"
                    for a in result.affordances
                    if 0 <= a.hand < len(det) and 0 <= a.obj < len(det)
                ]
                if strips:
                    rec.log("camera/image/affordances", rr.LineStrips2D(strips, labels=labels))
            self._log_keypoints(result)
            if result.activity is not None:
                a = result.activity
                rec.log("activity", rr.TextLog(f"{a.symbol} ({a.confidence:.2f})", level="INFO"))
            b = result.belief
            if b is not None and b is not self._last_belief:
                self._last_belief = b
                for g, p in zip(b.goals, b.probabilities, strict=True):
                    rec.log(f"goals/{rr.escape_entity_path_part(g)}", rr.Scalars(float(p)))
                if b.next_actions:
                    text = ", ".join(f"{s} {p:.2f}" for s, p in b.next_actions)
                    rec.log("next_actions", rr.TextLog(text, level="INFO"))
            for stage, ms in result.timings_ms.items():
                rec.log(f"timings_ms/{rr.escape_entity_path_part(stage)}", rr.Scalars(float(ms)))
        except Exception as err:
            msg = f"rerun sink ({self.where}): cannot log frame {fr.index}: {err}"
            raise SinkError(msg) from err

    def _log_keypoints(self, result: FrameResult) -> None:
        """Each detection's keypoints as ``Points2D`` under ``camera/image/hands/<k>`` (see the module table)."""
        rr, rec = self.rr, self.rec
        rows = list(keypoint_rows(result.detections))
        if rows and not self._hands_context:
            self._hands_context = True
            hand = rr.ClassDescription(
                info=rr.AnnotationInfo(id=0, label="hand", color=(210, 60, 200)),
                keypoint_annotations=[rr.AnnotationInfo(id=k, label=n) for k, n in enumerate(HAND_KEYPOINT_NAMES)],
                keypoint_connections=list(HAND_CONNECTIONS),
            )
            rec.log("camera/image/hands", rr.AnnotationContext([hand]), static=True)
        hd = result.detections.handedness
        for k, (row, pts, visible) in enumerate(rows):
            ids = np.flatnonzero(visible)
            side = str(hd[row]) if hd is not None and hd[row] else ""
            rec.log(
                f"camera/image/hands/{k}",
                rr.Points2D(
                    pts[visible],
                    radii=2.5,
                    class_ids=np.zeros(len(ids), np.uint16),
                    keypoint_ids=ids.astype(np.uint16),
                    labels=[f"{side} hand".strip() if i == 0 else "" for i in ids] if side else None,
                    show_labels=False,
                ),
            )
        for k in range(len(rows), self._hands_logged):
            rec.log(f"camera/image/hands/{k}", rr.Clear(recursive=False))
        self._hands_logged = len(rows)

    def _log_images(self, fr: Any) -> None:
        rr, rec = self.rr, self.rec
        if self.pinhole:
            from parc.frames import CameraIntrinsics

            h, w = fr.color.shape[:2]
            k = fr.intrinsics or CameraIntrinsics.default(w, h)
            if k != self._intrinsics:
                self._intrinsics = k
                rec.log(
                    "camera",
                    rr.Pinhole(
                        focal_length=[float(k.fx), float(k.fy)],
                        principal_point=[float(k.cx), float(k.cy)],
                        width=int(k.width),
                        height=int(k.height),
                        camera_xyz=rr.ViewCoordinates.RDF,
                        image_plane_distance=0.5,
                    ),
                )
        if self.image_format == "jpeg":
            cv2: Any = require("cv2", "vision")
            ok, buf = cv2.imencode(".jpg", fr.color, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            if not ok:
                msg = f"frame {fr.index}: OpenCV could not JPEG-encode the colour image"
                raise SinkError(msg)
            rec.log("camera/image", rr.EncodedImage(contents=buf.tobytes(), media_type="image/jpeg"))
        else:
            rec.log("camera/image", rr.Image(fr.color, color_model="BGR"))
        if self.depth and fr.depth is not None:
            if fr.depth.dtype == np.uint16 and self.depth_format == "png":
                cv2 = require("cv2", "vision")
                ok, buf = cv2.imencode(".png", fr.depth, [cv2.IMWRITE_PNG_COMPRESSION, 1])
                if not ok:
                    msg = f"frame {fr.index}: OpenCV could not PNG-encode the depth image"
                    raise SinkError(msg)
                rec.log(
                    "camera/depth",
                    rr.EncodedDepthImage(
                        blob=buf.tobytes(), media_type=rr.components.MediaType.PNG, meter=1.0 / fr.depth_scale
                    ),
                )
            else:
                meter = 1.0 / fr.depth_scale if fr.depth.dtype == np.uint16 else 1.0
                rec.log("camera/depth", rr.DepthImage(fr.depth, meter=meter))

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        rec = getattr(self, "rec", None)
        if rec is not None:
            with contextlib.suppress(Exception):  # closing must not fail
                rec.flush()
            with contextlib.suppress(Exception):
                rec.disconnect()
        where = Path(getattr(self, "where", ""))
        if rec is not None and where.suffix.lower() == ".rrd" and where.parent.is_dir():
            try:
                size = where.stat().st_size
            except OSError as err:
                msg = f"{where}: the Rerun recording was not written ({err.strerror or err})"
                raise SinkError(msg) from err
            free = shutil.disk_usage(where.parent).free
            if size == 0:
                msg = f"{where}: the Rerun recording is empty after closing (write error? {free} bytes free)"
                raise SinkError(msg)
            if free < _FULL_DISK_BYTES:  # the SDK writes in the background and reports no error: a full disk
                msg = (
                    f"{where}: cannot write the Rerun recording: the disk is full ({free:,} bytes free after "
                    f"{size:,} bytes written), so the recording is probably truncated (No space left on device)"
                )
                raise SinkError(msg)

    def __enter__(self) -> RerunSink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
