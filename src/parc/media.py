"""One suffix table per medium: which file suffixes are videos, images, depth images and bags.

Sources (what they read), sinks (what they write) and the runtime (which outputs are files to lock) all ask
this module, so ``-o out.m4v`` is one thing everywhere: a video file the video sink writes and the runtime locks.

>>> ".m4v" in VIDEO_WRITE_SUFFIXES and ".m4v" in VIDEO_READ_SUFFIXES
True
>>> medium_of("run.MCAP"), medium_of("out.mp4"), medium_of("frame.png"), medium_of("notes.txt")
('bag', 'video', 'image', None)
>>> BAG_FORMATS[".db3"]
'sqlite3'
"""

from __future__ import annotations

from pathlib import PurePath

__all__ = [
    "BAG_FORMATS",
    "BAG_SUFFIXES",
    "DEPTH_SUFFIXES",
    "FILE_SINK_SUFFIXES",
    "IMAGE_SUFFIXES",
    "MP4_SUFFIXES",
    "VIDEO_READ_SUFFIXES",
    "VIDEO_WRITE_SUFFIXES",
    "medium_of",
]

#: the MP4 family (ISO base media files: H.264 through ffmpeg, fragmented so that a crash leaves them playable)
MP4_SUFFIXES = (".mp4", ".m4v", ".mov")
#: videos the video writer produces (the MP4 family, else OpenCV's containers)
VIDEO_WRITE_SUFFIXES = (*MP4_SUFFIXES, ".avi", ".mkv", ".webm")
#: videos the video source reads by suffix (everything FFmpeg/OpenCV opens; others by content: sources/video.py)
VIDEO_READ_SUFFIXES = (
    *VIDEO_WRITE_SUFFIXES, ".mpg", ".mpeg", ".wmv", ".flv", ".ogv", ".gif", ".ts", ".mts", ".m2ts", ".3gp",
    ".3g2", ".ogg", ".asf", ".vob", ".dv", ".f4v", ".y4m", ".mjpeg", ".mjpg", ".h264", ".264", ".h265", ".265",
    ".hevc", ".divx", ".xvid", ".rm", ".rmvb", ".nut",
)  # fmt: skip
#: colour images of an image folder
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
#: depth images of an image folder (16-bit PNG/TIFF, NumPy arrays, OpenEXR)
DEPTH_SUFFIXES = (".png", ".tif", ".tiff", ".npy", ".exr")
#: recorded bags, suffix → storage format (rosbags' names)
BAG_FORMATS = {".mcap": "mcap", ".db3": "sqlite3", ".bag": "ros1"}
BAG_SUFFIXES = tuple(BAG_FORMATS)
#: sink outputs that are one file (locked while written): event logs, Rerun recordings, videos
FILE_SINK_SUFFIXES = (".jsonl", ".rrd", *VIDEO_WRITE_SUFFIXES)


def medium_of(path: str | PurePath) -> str | None:
    """``"video"``, ``"image"`` or ``"bag"`` by the suffix of ``path`` (any case), else None."""
    suffix = PurePath(path).suffix.lower()
    if suffix in BAG_FORMATS:
        return "bag"
    if suffix in VIDEO_READ_SUFFIXES:
        return "video"
    if suffix in IMAGE_SUFFIXES:
        return "image"
    return None
