"""The phase-1 pieces of issue 12 composed in one managed node process (test/peers/stack_peer.py), in a
namespace with frames that follow it and `odom` as the world frame: driven through its lifecycle, fed
body-frame wrenches over DDS, read back as thrust_cmd (B f = tau within the bounds), changed live
(thrust limits: the effect is seen; an invalid weight and a read-only priority refused with reasons),
and its diagnostics named `node: task` with the vehicle as hardware_id."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from ros_client import client_nodes, set_parameters
from std_msgs.msg import Float64MultiArray
from topic_log import Seen

from auv_core.allocation import ThrustAllocator
from auv_msgs_py import conversions as cv
from auv_msgs_py import topics
from auv_msgs_py.diagnostics import status_owner
from auv_msgs_py.lifecycle import ACTIVE, INACTIVE, LifecycleClient

PEER = Path(__file__).resolve().parent / "peers" / "stack_peer.py"
NODE = "/falcon/stack_peer"
TIMEOUT_S = 30.0
TAU = np.array([400.0, -150.0, 60.0])  # N, N, N m: deliverable by Falcon's four 500 N thrusters


@pytest.fixture
def harness(ros_domain):
    thrust, diags = Seen(), Seen()
    feed = {"tau": TAU, "frame": "falcon/base_link", "t": 0.0}

    def wire(nodes):
        (node,) = nodes
        node.create_subscription(Float64MultiArray, "/falcon/thrust_cmd", thrust, topics.INPUT_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags, topics.INPUT_QOS)
        wrench_pub = node.create_publisher(WrenchStamped, "/falcon/cmd_wrench", topics.CONTROL_QOS)

        def tick():  # a tracker's wrench, 20 Hz (a message lost to discovery is simply sent again)
            feed["t"] += 0.05
            wrench_pub.publish(cv.tau_to_wrench(feed["tau"], feed["t"], feed["frame"]))

        node.create_timer(0.05, tick)

    with client_nodes(ros_domain, "stack_test", setup=wire) as (node,):
        yield node, thrust, diags, feed


def _set(node, name, value):
    (result,) = set_parameters(node, NODE, (name, value), timeout=TIMEOUT_S)
    return result


def _forces(msg):
    return cv.thrust_from_msg(msg, 4)


@pytest.mark.ros
def test_phase1_pieces_compose_in_a_namespaced_managed_node(launch, harness):
    node, thrust, diags, feed = harness
    peer = launch([sys.executable, PEER, "--ros-args", "-r", "__ns:=/falcon", "-p", "autostart:=false",
                   "-p", "frames_follow_namespace:=true", "-p", "world_frame:=odom",
                   "-p", "diagnostics.period:=0.0"], "stack_peer")
    lifecycle = LifecycleClient(node, NODE, timeout=TIMEOUT_S)
    assert lifecycle.configure() == INACTIVE
    assert lifecycle.activate() == ACTIVE

    # the wrench in falcon/base_link, allocated: B f = tau within the bounds
    allocator = ThrustAllocator()
    msg = thrust.wait_for(lambda m: True)
    assert msg is not None, "no thrust_cmd"
    forces = _forces(msg)
    np.testing.assert_allclose(allocator.matrix @ forces, TAU, atol=1e-3)
    assert np.all(np.abs(forces) <= 500.0 + 1e-9)
    status = diags.wait_for(lambda a: any(status_owner(s.name) == ("falcon/stack_peer", "allocation")
                                          for s in a.status))
    assert status is not None and status.status[0].hardware_id == "falcon"
    assert status.status[0].message == "exact"

    # a live change with a visible effect: 100 N thrusters cannot give tau, the forces stay within 100 N
    result = _set(node, "allocation.thrust_limits", [100.0])
    assert result.successful, result.reason
    limited = thrust.wait_for(lambda m: np.max(np.abs(_forces(m))) <= 100.0 + 1e-9)
    assert limited is not None, "the new limits never took effect"
    assert diags.wait_for(lambda a: a.status[0].message == "saturated") is not None
    # invalid and read-only changes are refused with the reason, and nothing changes
    result = _set(node, "allocation.error_weights", [1.0, -1.0, 1.0])
    assert not result.successful and "AllocationParams.error_weights[1] must be > 0" in result.reason
    result = _set(node, "allocation.priority", "direction")
    assert not result.successful and "read-only" in result.reason
    result = _set(node, "world_frame", "map")
    assert not result.successful and "read-only" in result.reason

    # a wrench in another frame is refused, the reason naming both frames, reported in diagnostics
    feed["frame"] = "base_link"
    warned = diags.wait_for(lambda a: "rejected" in a.status[0].message)
    assert warned is not None
    assert "expected frame 'falcon/base_link' (the configured body_frame), got frame 'base_link'" in (
        warned.status[0].message)
    feed["frame"] = "falcon/base_link"

    # deactivate: one zero thrust command goes out
    before = thrust.mark()
    assert lifecycle.deactivate() == INACTIVE
    assert thrust.wait_for(lambda m: not np.any(_forces(m)), since=before) is not None, (
        "no zero thrust on deactivate")
    assert lifecycle.shutdown() == "finalized"
    assert peer.alive()
    lifecycle.close()
