"""Test peer: publishes a known nav_msgs/Path and geometry_msgs/WrenchStamped at 10 Hz."""

import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rclpy.executors import ExternalShutdownException


def main():
    rclpy.init()
    node = rclpy.create_node("path_wrench_talker")
    path_pub = node.create_publisher(Path, "/exchange/path", 10)
    wrench_pub = node.create_publisher(WrenchStamped, "/exchange/wrench", 10)

    def publish():
        path = Path()
        path.header.frame_id = "map"
        for i in range(3):
            pose = PoseStamped()
            pose.header.frame_id = "map"
            pose.header.stamp.sec = i
            pose.pose.position.x = 0.5 * i
            pose.pose.position.y = -0.25 * i
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        path_pub.publish(path)
        wrench = WrenchStamped()
        wrench.header.frame_id = "base_link"
        wrench.wrench.force.x = 12.5
        wrench.wrench.force.y = -3.0
        wrench.wrench.torque.z = 0.75
        wrench_pub.publish(wrench)

    node.create_timer(0.1, publish)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


if __name__ == "__main__":
    main()
