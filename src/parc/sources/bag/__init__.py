"""ROS bags in: ROS 1 ``.bag``, ROS 2 SQLite ``.db3`` and MCAP (files or bag folders), via ``rosbags``.

- :mod:`~parc.sources.bag.source`: :class:`BagSource`, frames from a bag;
- :mod:`~parc.sources.bag.topics`: which topics are colour, depth, CameraInfo and depth scale;
- :mod:`~parc.sources.bag.readers`: rosbags' reader, or a record-by-record salvage scan of a damaged file
  (:mod:`~parc.sources.bag.salvage_mcap`, :mod:`~parc.sources.bag.salvage_ros1`);
- :mod:`~parc.sources.bag.align`: depth reprojected into the colour camera.

Writing bags is a sink: :func:`parc.sinks.bag.write_bag`.
"""

from __future__ import annotations

from parc.ros.names import DEFAULT_TOPICS
from parc.sources.bag.align import align_depth_to_color
from parc.sources.bag.source import BagSource

__all__ = ["DEFAULT_TOPICS", "BagSource", "align_depth_to_color"]
