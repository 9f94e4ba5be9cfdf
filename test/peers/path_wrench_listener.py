"""Test peer: prints the first Path and WrenchStamped it receives as one JSON line, then exits."""

import json

import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Path


def main():
    rclpy.init()
    node = rclpy.create_node("path_wrench_listener")
    got = {}

    def on_path(msg):
        got["path"] = [[p.pose.position.x, p.pose.position.y, p.header.stamp.sec] for p in msg.poses]

    def on_wrench(msg):
        w = msg.wrench
        got["wrench"] = [w.force.x, w.force.y, w.torque.z, msg.header.frame_id]

    node.create_subscription(Path, "/exchange/path", on_path, 10)
    node.create_subscription(WrenchStamped, "/exchange/wrench", on_wrench, 10)
    while rclpy.ok() and len(got) < 2:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(json.dumps(got), flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
