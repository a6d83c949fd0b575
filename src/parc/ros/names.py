"""ROS names: message types, the topics PARC records, and the ROS 2 → DDS name mapping.

ROS 2 maps a topic ``/a/b`` to the DDS topic ``rt/a/b`` and a message ``pkg/msg/T`` to the DDS type
``pkg::msg::dds_::T_``.
"""

from __future__ import annotations

from parc.errors import ConfigError

__all__ = [
    "CAMERA_INFO",
    "COMPRESSED",
    "COMPRESSED_SUFFIX",
    "DEFAULT_TOPICS",
    "FLOATS",
    "IMAGE",
    "STRING",
    "TF_MESSAGE",
    "dds_topic",
    "dds_type_name",
]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
FLOATS = ("std_msgs/msg/Float32", "std_msgs/msg/Float64")
STRING = "std_msgs/msg/String"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"

#: The topics PARC writes (keys: the ``topics=`` argument of :func:`parc.sinks.bag.write_bag`), laid out like
#: the RealSense ROS 2 driver's. Compressed images go to image_transport's sub-topics of ``color`` and ``depth``
#: (:data:`COMPRESSED_SUFFIX`).
DEFAULT_TOPICS: dict[str, str] = {
    "color": "/camera/color/image_raw",
    "depth": "/camera/aligned_depth_to_color/image_raw",
    "camera_info": "/camera/color/camera_info",
    "depth_camera_info": "/camera/aligned_depth_to_color/camera_info",
    "depth_scale": "/camera/aligned_depth_to_color/depth_scale",
    "tf_static": "/tf_static",
    "meta": "/parc/frame_meta",
}


#: image_transport's sub-topic for each compressed stream
COMPRESSED_SUFFIX = {"color": "/compressed", "depth": "/compressedDepth"}


def dds_topic(ros_topic: str) -> str:
    """ROS 2 topic name → DDS topic name: ``/parc/goal_belief`` → ``rt/parc/goal_belief``.

    >>> dds_topic("camera//color/image_raw/")
    'rt/camera/color/image_raw'
    """
    name = "/".join(p for p in ros_topic.split("/") if p)
    if not name:
        msg = f"ROS 2 topic name: expected a non-empty name, found {ros_topic!r}"
        raise ConfigError(msg)
    return "rt/" + name


def dds_type_name(ros_type: str) -> str:
    """ROS 2 type → DDS type name: ``sensor_msgs/msg/Image`` → ``sensor_msgs::msg::dds_::Image_``."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"
