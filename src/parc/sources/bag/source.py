"""Frames from ROS bags: :class:`BagSource` over ROS 1 ``.bag``, ROS 2 ``.db3`` / ``.mcap`` files and bag folders.

Colour and depth topics are found automatically (:mod:`parc.sources.bag.topics`) or named; colour frames drive
the output, each paired with the depth image of nearest stamp within ``sync_tolerance_ms``
(:class:`parc.sources.sync.NearestStampSync`). Raw, compressed and ``compressedDepth`` images are decoded
(:mod:`parc.ros.images`); intrinsics come from the colour stream's ``CameraInfo``; depth scale from a
``*depth_scale`` Float topic, RealSense's ``Depth Units`` option or the ROS convention (16-bit depth in
millimetres). A damaged bag is read as far as it goes (:mod:`parc.sources.bag.readers`) and what was lost is
listed in :attr:`BagSource.skipped`.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from parc.errors import SourceError, require
from parc.frames import CameraIntrinsics, Frame
from parc.ros.camera_info import intrinsics_from_info
from parc.ros.images import decode_image, stamp_ns
from parc.ros.names import COMPRESSED, COMPRESSED_SUFFIX, DEFAULT_TOPICS, IMAGE, STRING
from parc.sources.bag.align import align_depth_to_color
from parc.sources.bag.base import Reader
from parc.sources.bag.readers import open_reader
from parc.sources.bag.topics import pick, pick_info, pick_scale
from parc.sources.base import SourceBase
from parc.sources.sync import NearestStampSync

__all__ = ["BagSource"]


@dataclass
class _Pending:
    stamp: int
    msg: Any
    topic: str
    log_time: int


@dataclass
class _State:
    intrinsics: CameraIntrinsics | None = None
    depth_intrinsics: CameraIntrinsics | None = None
    depth_scale: float | None = None
    meta: dict[int, dict[str, Any]] = field(default_factory=dict)


class BagSource(SourceBase):
    """Frames from a ROS 1 ``.bag``, a ROS 2 ``.db3`` / ``.mcap`` file or a ROS 2 bag folder.

    Options: see docs/io.md; ``decode_threads`` (2) decode the images of the next frames while the current one
    is used (0: decode in the caller's thread).

    >>> with BagSource("run.mcap", sync_tolerance_ms=30) as src:  # doctest: +SKIP
    ...     print(src.color_topic, src.depth_topic, src.length)
    ...     for frame in src:
    ...         ...
    """

    def __init__(
        self,
        path: str | Path,
        *,
        color_topic: str | None = None,
        depth_topic: str | None = None,
        camera_info_topic: str | None = None,
        sync_tolerance_ms: float = 20.0,
        depth_scale: float | None = None,
        unmatched: Literal["drop", "keep"] = "drop",
        use_header_stamp: bool = True,
        no_depth: bool = False,
        decode_threads: int = 2,
    ) -> None:
        self.path = Path(path)
        self.name = f"bag:{self.path}"
        if not self.path.exists():
            msg = f"{self.path}: no such bag file or folder"
            raise SourceError(msg)
        self._opts = dict(color=color_topic, depth=depth_topic, info=camera_info_topic)
        self.tolerance_ns = int(sync_tolerance_ms * 1e6)
        self._scale_override = depth_scale
        if unmatched not in ("drop", "keep"):
            msg = f"BagSource unmatched: expected 'drop' or 'keep', found {unmatched!r}"
            raise SourceError(msg)
        self.unmatched = unmatched
        self.use_header_stamp = use_header_stamp
        self.no_depth = no_depth
        self.decode_threads = max(int(decode_threads), 0)
        self._reader: Reader | None = None
        self._skipped: list[str] = []
        self.color_topic: str | None = None
        self.depth_topic: str | None = None
        self.camera_info_topic: str | None = None
        self.depth_info_topic: str | None = None
        self.depth_scale_topic: str | None = None
        self.meta_topic: str | None = None
        self._length: int | None = None

    @property
    def length(self) -> int | None:
        return self._length

    @property
    def skipped(self) -> list[str]:
        notes = list(self._reader.notes) if self._reader is not None else []
        return notes + self._skipped

    def topics(self) -> dict[str, tuple[str, int]]:
        """Every topic of the bag: name → (message type, message count)."""
        self._check_open()
        assert self._reader is not None
        return {t.name: (t.msgtype, t.count) for t in self._reader.topics.values()}

    def open(self) -> None:
        if self._reader is not None:
            return
        if not self.path.exists():
            msg = f"{self.path}: no such bag file or folder"
            raise SourceError(msg)
        self._reader = open_reader(self.path)
        try:
            self._choose_topics()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()

    def _check_open(self) -> None:
        if self._reader is None:
            msg = f"{self.name}: the source is not open (use it in a with-block)"
            raise SourceError(msg)

    def _listing(self) -> str:
        assert self._reader is not None
        rows = [
            f"  {t.name}  [{t.msgtype}, {t.count} messages]"
            for t in sorted(self._reader.topics.values(), key=lambda t: t.name)
        ]
        return "\n".join(rows) if rows else "  (no topics)"

    def _choose_topics(self) -> None:
        r = self._reader
        assert r is not None
        for key in ("color", "depth", "info"):
            want = self._opts[key]
            sub = COMPRESSED_SUFFIX.get(key)
            if want is not None and want not in r.topics and sub and want.rstrip("/") + sub in r.topics:
                want = self._opts[key] = want.rstrip("/") + sub  # the image_transport sub-topic of a raw name
            if want is not None and want not in r.topics:
                msg = f"{self.path}: topic {want!r} ({key}) is not in the bag; available topics:\n{self._listing()}"
                raise SourceError(msg)
            if want is not None and key != "info" and r.topics[want].msgtype not in (IMAGE, COMPRESSED):
                msg = (
                    f"{self.path}: topic {want!r} has type {r.topics[want].msgtype}; expected {IMAGE} or "
                    f"{COMPRESSED}; available topics:\n{self._listing()}"
                )
                raise SourceError(msg)
        color = self._opts["color"] or next(iter(pick(r, "color")), None)
        if color is None:
            msg = f"{self.path}: no colour image topic found (sensor_msgs/Image or CompressedImage); available topics:\n{self._listing()}"
            raise SourceError(msg)
        depth = None if self.no_depth else (self._opts["depth"] or next(iter(pick(r, "depth")), None))
        self.color_topic, self.depth_topic = color, depth
        self.camera_info_topic = self._opts["info"] or pick_info(r, color)
        self.depth_info_topic = pick_info(r, depth) if depth else None
        if self.depth_info_topic == self.camera_info_topic:
            self.depth_info_topic = None
        self.depth_scale_topic = pick_scale(r)
        meta = DEFAULT_TOPICS["meta"]
        self.meta_topic = meta if meta in r.topics and r.topics[meta].msgtype == STRING else None
        self._length = r.topics[color].count

    # -- iteration -----------------------------------------------------------------------------------------
    def __iter__(self) -> Iterator[Frame]:
        self._check_open()
        r = self._reader
        assert r is not None and self.color_topic is not None
        self._skipped = []
        state = _State(depth_scale=self._scale_override)
        # settings read once, before the images, so the first frames get them
        for topic, kind in (
            (self.camera_info_topic, "info"),
            (self.depth_info_topic, "dinfo"),
            (self.depth_scale_topic, "scale"),
        ):
            if topic is None:
                continue
            with contextlib.suppress(Exception):
                first = r.first(topic)
                if first is not None:
                    self._setting(kind, first, state)
        wanted = {self.color_topic}
        if self.depth_topic:
            wanted.add(self.depth_topic)
        if self.meta_topic:
            wanted.add(self.meta_topic)
        sync: NearestStampSync[_Pending, _Pending] = NearestStampSync(self.tolerance_ns, depth=bool(self.depth_topic))
        unmatched = 0
        index = 0

        # images are decoded on a few threads (OpenCV releases the GIL), a few frames ahead of the consumer
        pool = ThreadPoolExecutor(self.decode_threads) if self.decode_threads > 0 else None
        decoding: deque[tuple[_Pending, Future[Any] | None, _Pending | None]] = deque()

        def finish(keep: int) -> Iterator[Frame]:
            nonlocal index
            while len(decoding) > keep:
                c, fut, d = decoding.popleft()
                images = fut.result() if fut is not None else self._decode_pair(c, d, state)
                frame = self._frame(c, images, state, index) if images is not None else None
                if frame is not None:
                    index += 1
                    yield frame

        def frames(pairs: Iterator[tuple[int, _Pending, _Pending | None]]) -> Iterator[Frame]:
            nonlocal unmatched
            for _, c, d in pairs:
                if self.depth_topic and d is None:
                    unmatched += 1
                    if self.unmatched == "drop":
                        continue
                fut = pool.submit(self._decode_pair, c, d, state) if pool is not None else None
                decoding.append((c, fut, d))
                yield from finish(2 * self.decode_threads)

        try:
            yield from self._frames(r, wanted, sync, state, frames)
            yield from finish(0)
        finally:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
        if unmatched:
            what = "skipped" if self.unmatched == "drop" else "yielded without depth"
            self._skipped.append(
                f"{unmatched} colour frame(s) on {self.color_topic} had no depth image on "
                f"{self.depth_topic} within {self.tolerance_ns / 1e6:g} ms ({what})"
            )

    def _frames(
        self,
        r: Reader,
        wanted: set[str],
        sync: NearestStampSync[_Pending, _Pending],
        state: _State,
        frames: Callable[[Iterator[tuple[int, _Pending, _Pending | None]]], Iterator[Frame]],
    ) -> Iterator[Frame]:
        """The bag's messages in time order: metadata kept, images paired and handed to ``frames``."""
        for topic, t, msg in r.messages(wanted):
            if topic == self.meta_topic:
                try:
                    rec = json.loads(msg.data)
                    state.meta[int(rec["timestamp_ns"])] = rec
                except Exception as err:
                    self._skipped.append(f"{topic} at t={t}: unreadable frame metadata ({err})")
                continue
            stamp = stamp_ns(msg) if self.use_header_stamp else 0
            if stamp == 0:
                stamp = t
            item = _Pending(stamp, msg, topic, t)
            if topic == self.color_topic:
                sync.add_color(stamp, item)
            else:
                sync.add_depth(stamp, item)
            yield from frames(sync.ready())
        yield from frames(sync.flush())

    def _setting(self, kind: str, msg: Any, state: _State) -> None:
        if kind == "info":
            state.intrinsics = intrinsics_from_info(msg)
        elif kind == "dinfo":
            state.depth_intrinsics = intrinsics_from_info(msg)
        elif kind == "scale" and self._scale_override is None:
            v = float(msg.data)
            if v > 0 and math.isfinite(v):
                state.depth_scale = v

    def _decode(self, item: _Pending) -> tuple[str, npt.NDArray[Any]]:
        return decode_image(item.msg, item.topic, where=f"{self.path}:{item.topic} t={item.log_time}")

    def _decode_pair(
        self, c: _Pending, d: _Pending | None, state: _State
    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[Any] | None] | None:
        """Colour and (fitted) depth of a pair; None, with a note, if either cannot be decoded."""
        try:
            kind, color = self._decode(c)
        except SourceError as err:
            self._skipped.append(str(err))
            return None
        if kind != "color":
            self._skipped.append(f"{self.path}:{c.topic}: holds depth images, not colour; pick color_topic=")
            return None
        depth: npt.NDArray[Any] | None = None
        if d is not None:
            try:
                _, depth = self._decode(d)
            except SourceError as err:
                self._skipped.append(str(err))
                return None
            depth = self._fit_depth(depth, color, state)
        return color, depth

    def _frame(
        self,
        c: _Pending,
        images: tuple[npt.NDArray[np.uint8], npt.NDArray[Any] | None],
        state: _State,
        index: int,
    ) -> Frame | None:
        color, depth = images
        meta_rec = state.meta.get(c.stamp)
        meta: dict[str, Any] = {"topic": c.topic, "log_time_ns": c.log_time}
        truth: Any = None
        if meta_rec is not None:
            meta = dict(meta_rec.get("meta", {}))
            index = int(meta_rec.get("index", index))
            # the frame's ground truth; bags written before it was a field of Frame kept it in the metadata
            truth = meta_rec["ground_truth"] if "ground_truth" in meta_rec else meta.pop("ground_truth", None)
        scale = state.depth_scale if state.depth_scale is not None else 0.001
        try:
            return Frame(
                color,
                depth,
                timestamp_ns=c.stamp,
                index=index,
                depth_scale=scale,
                intrinsics=state.intrinsics,
                meta=meta,
                ground_truth=truth if isinstance(truth, dict) else None,
            )
        except Exception as err:
            self._skipped.append(f"{self.path}:{c.topic} t={c.log_time}: {err}")
            return None

    def _fit_depth(self, depth: npt.NDArray[Any], color: npt.NDArray[np.uint8], state: _State) -> npt.NDArray[Any]:
        h, w = color.shape[:2]
        if depth.shape == (h, w):
            return depth
        note = f"depth {depth.shape[1]}×{depth.shape[0]} differs from colour {w}×{h}"
        if state.depth_intrinsics is not None and state.intrinsics is not None:
            if not any(note in s for s in self._skipped):
                self._skipped.append(f"{note}: reprojected into the colour camera (no extrinsics: identity)")
            return align_depth_to_color(
                depth, state.depth_intrinsics, state.intrinsics, depth_scale=state.depth_scale or 0.001
            )
        cv2: Any = require("cv2", "vision")
        if not any(note in s for s in self._skipped):
            self._skipped.append(f"{note}: resized (nearest) without calibration — not a true alignment")
        return np.ascontiguousarray(cv2.resize(depth, (w, h), interpolation=cv2.INTER_NEAREST))
