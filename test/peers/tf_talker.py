"""Test peer: publishes the transform of a fixed state on /tf at 20 Hz (auv_msgs_py.tf), in the frames
given on the command line, until stopped.

    python tf_talker.py WORLD_FRAME BODY_FRAME
"""

import sys

import rclpy

from auv_msgs_py.frames import Frames
from auv_msgs_py.tf import tf_message, tf_publisher

STATE = (1.5, -2.0, 0.75, 0.3, 0.0, 0.1)


def main() -> None:
    frames = Frames(world=sys.argv[1], body=sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("tf_talker")
    pub = tf_publisher(node)
    ticks = [0]

    def tick():
        ticks[0] += 1
        pub.publish(tf_message(STATE, 0.05 * ticks[0], frames))

    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass


if __name__ == "__main__":
    main()
