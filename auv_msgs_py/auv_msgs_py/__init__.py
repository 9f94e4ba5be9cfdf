"""auv_msgs_py: the one place for topics, QoS, frames and core-type <-> ROS message conversions."""
