"""Which topics of a bag are the colour, depth, CameraInfo and depth-scale streams.

Image topics are classified by their first message (encoding / ``format``), then by name; colour prefers names
with ``color``/``rgb`` and avoids ``infra``, ``depth``, ``fisheye``; depth prefers ``aligned_depth_to_color``;
raw beats ``compressed``. The CameraInfo is the one sharing most of the image topic's namespace.
"""

from __future__ import annotations

from parc.ros.images import COLOR_ENCODINGS, DEPTH_ENCODINGS
from parc.ros.names import CAMERA_INFO, COMPRESSED, FLOATS, IMAGE
from parc.sources.bag.base import Reader, Topic

__all__ = ["image_kind", "namespace", "pick", "pick_info", "pick_scale", "score"]


def image_kind(reader: Reader, topic: Topic) -> str | None:
    """'color', 'depth' or None for an image topic (by its first message, else by its name)."""
    name = topic.name.lower()
    if topic.msgtype == COMPRESSED:
        if "compresseddepth" in name:
            return "depth"
        try:
            first = reader.first(topic.name)
        except Exception:
            first = None
        fmt = str(getattr(first, "format", "")).lower()
        if "compresseddepth" in fmt:
            return "depth"
        return "depth" if "depth" in name and not fmt.startswith(("rgb", "bgr")) else "color"
    if topic.msgtype != IMAGE:
        return None
    try:
        first = reader.first(topic.name)
    except Exception:
        first = None
    enc = str(getattr(first, "encoding", "")).lower()
    if enc in DEPTH_ENCODINGS:
        return "depth"
    if enc in COLOR_ENCODINGS:
        return "color"
    return "depth" if "depth" in name else "color"


def score(name: str, kind: str) -> int:
    n = name.lower()
    s = 0
    if kind == "color":
        s += 10 * any(k in n for k in ("color", "colour", "rgb"))
        s -= 20 * any(k in n for k in ("infra", "/ir", "fisheye", "depth", "confidence"))
        s += 2 * ("image_raw" in n or "image/data" in n)
        s -= 3 * ("rect" in n)
    else:
        s += 10 * ("depth" in n)
        s += 20 * ("aligned_depth_to_color" in n or "aligned_depth_to_colour" in n)
        s += 2 * ("image_raw" in n or "image/data" in n)
        s -= 20 * ("confidence" in n)
    s -= 1 * ("compressed" in n)  # raw wins over compressed when both exist
    return s


def pick(reader: Reader, kind: str) -> list[str]:
    cands = []
    for t in reader.topics.values():
        if t.msgtype in (IMAGE, COMPRESSED) and t.count > 0 and image_kind(reader, t) == kind:
            cands.append(t.name)
    return sorted(cands, key=lambda n: (-score(n, kind), n))


def namespace(topic: str) -> str:
    for tail in (
        "/image_raw/compressedDepth",
        "/image_raw/compressed",
        "/image_raw",
        "/image/data",
        "/image_rect_raw",
        "/image_rect_color",
        "/image_rect",
        "/image_color",
        "/image",
        "/compressed",
    ):
        if topic.endswith(tail):
            return topic[: -len(tail)]
    return topic.rsplit("/", 1)[0]


def pick_info(reader: Reader, image_topic: str) -> str | None:
    ns = namespace(image_topic)  # realsense-viewer: /device_0/sensor_1/Color_0/image/data -> …/Color_0
    infos = [t.name for t in reader.topics.values() if t.msgtype == CAMERA_INFO]
    if not infos:
        return None

    def common(a: str, b: str) -> int:
        n = 0
        for x, y in zip(a.split("/"), b.split("/"), strict=False):
            if x != y:
                break
            n += 1
        return n

    best = max(infos, key=lambda t: (common(t, ns), -len(t)))
    return best if common(best, ns) >= 2 else None


def pick_scale(reader: Reader) -> str | None:
    """A depth-scale topic: a Float topic ending in ``depth_scale``, else RealSense's ``Depth Units`` option."""
    floats = [t.name for t in reader.topics.values() if t.msgtype in FLOATS]
    for t in floats:
        if t.lower().endswith("depth_scale") or t.lower().endswith("depth_scale/value"):
            return t
    for t in floats:
        if "depth units" in t.lower():
            return t
    return None
