"""The tracker node's disturbance estimate (issue 11 contract): with ``disturbance_estimation`` its per-step
/diagnostics values carry ``disturbance_estimate`` = "fx,fy,mz" (body FLU, N, N, N m); without, no such
key. The node is built in this process and stepped directly (its publishers captured)."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.signals import SignalHandlerOptions
from topic_log import Capture

pytestmark = pytest.mark.ros


def values_of(array) -> dict:
    (status,) = array.status
    return {kv.key: kv.value for kv in status.values}


def make_node(*params: str):
    from auv_tracker.tracker_node import TrackerNode

    args = ["--ros-args"] + [a for p in params for a in ("-p", p)]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = TrackerNode()
    node.wrench_pub, node.diag_pub = Capture(WrenchStamped), Capture(DiagnosticArray)
    return node


@pytest.mark.parametrize("enabled", [True, False])
def test_disturbance_estimate_in_diagnostics(ros_domain, enabled):
    node = make_node(f"disturbance_estimation:={'true' if enabled else 'false'}",
                     "observer.time_constant:=0.5")
    try:
        assert node.tracker.params.disturbance_estimation is enabled
        node.odom.stamp = 0.0
        node._on_odom(np.zeros(6))  # holds station at the origin
        # the vehicle drifts to port although the thrust holds it: a disturbance pushing +y
        for k in range(1, 8):
            node._control(0.2 * k, np.array([0.0, 0.002 * k * k, 0.0, 0.0, 0.02 * k, 0.0]))
        values = values_of(node.diag_pub[-1])
        if not enabled:
            assert "disturbance_estimate" not in values
            return
        fx, fy, mz = (float(v) for v in values["disturbance_estimate"].split(","))
        assert fy > 1.0 and np.isfinite(fx) and np.isfinite(mz), values["disturbance_estimate"]
        assert values["observer_rejected"] == "0"
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()
