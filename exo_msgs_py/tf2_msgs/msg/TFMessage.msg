# tf2_msgs/TFMessage as upstream ROS 2 geometry2 (BSD-3-Clause) defines it, built here because
# the PyPI ROS wheels lack tf2_msgs: same package, name and fields, so the same type.
geometry_msgs/TransformStamped[] transforms
