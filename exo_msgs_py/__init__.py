"""exo message definitions, topic names, rosbags types and message <-> numpy helpers.

The ``.msg`` files in ``exo_msgs_py/msg/`` are the single source of truth: the set-up builds
them with rosidl into the ROS package ``exo_msgs`` (``from exo_msgs.msg import MarkerSet``)
and :func:`exo_msgs_py.typestore.get_typestore` registers the very same files with rosbags.
Nothing here imports rclpy.
"""

from exo_core.resources import msg_dir

MSG_DIR = msg_dir()
"""Directory holding the ``exo_msgs`` ``.msg`` definitions."""

ROS_PACKAGE = "exo_msgs"
"""Name of the ROS interface package built from :data:`MSG_DIR`."""

__all__ = ["MSG_DIR", "ROS_PACKAGE"]
