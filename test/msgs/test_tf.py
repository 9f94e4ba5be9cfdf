"""/tf: an rclpy publisher in another process and a subscriber here exchange a tf2_msgs/TFMessage over
DDS (tf2_msgs from the ROS install, or built from interfaces/tf2_msgs by make build), carrying the
state's world_frame -> body_frame transform in the configured frames."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from ros_client import client_nodes
from topic_log import Seen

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
    got = Seen()
    with client_nodes(ros_domain, "tf_listener",
                      setup=lambda nodes: nodes[0].create_subscription(TFMessage, topics.TF, got,
                                                                       topics.TF_QOS)):
        assert got.wait_for(lambda msg: True, TIMEOUT_S, since=0) is not None, "no TFMessage on /tf"
    (transform,) = got.items[0].transforms
    assert (transform.header.frame_id, transform.child_frame_id) == ("falcon/odom", "falcon/base_link")
    t = transform.transform
    np.testing.assert_allclose([t.translation.x, t.translation.y, t.translation.z], [1.5, -2.0, 0.0])
    assert math.isclose(cv.yaw_from_quaternion(t.rotation), 0.75, abs_tol=1e-12)
