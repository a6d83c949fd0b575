"""ROS conventions shared by PARC's sources and sinks (neither imports the other; both import this).

- :mod:`parc.ros.names`: ROS message type names, the topics PARC writes, ROS 2 → DDS name mapping;
- :mod:`parc.ros.images`: ``sensor_msgs/Image``, ``CompressedImage`` and ``compressedDepth`` ⇄ arrays;
- :mod:`parc.ros.camera_info`: ``sensor_msgs/CameraInfo`` ⇄ :class:`~parc.frames.CameraIntrinsics`;
- :mod:`parc.ros.idl`: cyclonedds IDL types of the messages PARC speaks, with a fast CDR codec for images;
- :mod:`parc.ros.dds`: DDS participants (domain, loopback, configuration), QoS and a participant's reach;
- :mod:`parc.ros.camera`: frames published as ROS 2 camera topics (:class:`Ros2ImagePublisher`).

Heavy dependencies (``cyclonedds``, OpenCV) are imported lazily through :func:`parc.errors.require`.
"""
