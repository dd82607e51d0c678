"""rclpy shells around the pipeline's step functions: one node per concern, composed by
:mod:`exo_ros.suite` (``exo run``), plus bag play and record.

Import this package only after ``exo_msgs_py.dds.configure_loopback()`` (or your own DDS
settings) and before ``rclpy.init()``; its modules import rclpy.
"""
