"""/tf: an rclpy publisher in another process and a subscriber here exchange a tf2_msgs/TFMessage over
DDS (tf2_msgs from the ROS install, or built from interfaces/tf2_msgs by make build), carrying the
state's world_frame -> body_frame transform in the configured frames."""

from __future__ import annotations

import math
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.signals import SignalHandlerOptions

from auv_msgs_py import conversions as cv
from auv_msgs_py import topics

PEER = Path(__file__).resolve().parents[1] / "peers" / "tf_talker.py"
TIMEOUT_S = 30.0


def test_state_to_transform_is_the_pose_in_the_world():
    msg = cv.state_to_transform([1.5, -2.0, 0.75, 9.0, 9.0, 9.0], 3.25, "falcon/odom", "falcon/base_link")
    assert (msg.header.frame_id, msg.child_frame_id) == ("falcon/odom", "falcon/base_link")
    assert cv.time_to_sec(msg.header.stamp) == pytest.approx(3.25)
    assert (msg.transform.translation.x, msg.transform.translation.y, msg.transform.translation.z) == (
        1.5, -2.0, 0.0)
    assert cv.yaw_from_quaternion(msg.transform.rotation) == pytest.approx(0.75)
    with pytest.raises(cv.MessageRejected, match="non-finite state"):
        cv.state_to_transform([float("nan"), 0.0, 0.0], 0.0)


@pytest.mark.ros
def test_tf_message_crosses_the_process_boundary(launch, ros_domain):
    from tf2_msgs.msg import TFMessage

    launch([sys.executable, PEER, "falcon/odom", "falcon/base_link"], "tf_talker")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("tf_listener", context=context)
    got: list = []
    done = threading.Event()

    def on_tf(msg):
        got.append(msg)
        done.set()

    node.create_subscription(TFMessage, topics.TF, on_tf, topics.TF_QOS)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        assert done.wait(TIMEOUT_S), "no TFMessage on /tf"
    finally:
        executor.shutdown()
        thread.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    (transform,) = got[0].transforms
    assert (transform.header.frame_id, transform.child_frame_id) == ("falcon/odom", "falcon/base_link")
    t = transform.transform
    np.testing.assert_allclose([t.translation.x, t.translation.y, t.translation.z], [1.5, -2.0, 0.0])
    assert math.isclose(cv.yaw_from_quaternion(t.rotation), 0.75, abs_tol=1e-12)
