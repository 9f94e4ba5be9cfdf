"""A controller whose reader matched only after the lock-step simulator published step 0 still gets
that step, and the run goes on (auv_msgs_py.lockstep; the CI failure where the tracker's odometry reader
missed step 0 and the mission waited out its start-up timeout)."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from ros_client import client_nodes
from topic_log import Seen

from auv_msgs_py import conversions as cv
from auv_msgs_py import topics
from auv_msgs_py.processes import node_argv, read_json

pytestmark = pytest.mark.ros

TIMEOUT_S = 30.0


def test_a_reader_that_matched_after_step_0_gets_it_again_and_the_run_goes_on(launch, ros_domain,
                                                                               graph_probe, tmp_path):
    outcome = tmp_path / "sim_state.json"
    sim = launch(node_argv("sim", "expected_subscribers:=0", "resend_after_s:=0.3",
                           f"outcome_file:={outcome}"), "sim")
    # Step 0 is out (its outcome is written as it is published) before this test's reader exists.
    assert graph_probe.wait_until(lambda: read_json(outcome) is not None, TIMEOUT_S, [sim]), sim.output()
    assert read_json(outcome)["steps"] == 0

    odom = Seen()

    def wire(nodes):
        (node,) = nodes
        wrench_pub = node.create_publisher(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)

        def answer(msg):  # a tracker: every odometry answered with a zero wrench of its stamp
            odom(msg)
            wrench_pub.publish(cv.tau_to_wrench(np.zeros(3), cv.time_to_sec(msg.header.stamp),
                                                topics.BODY_FRAME))

        node.create_subscription(Odometry, topics.ODOM, answer, topics.INPUT_QOS)

    with client_nodes(ros_domain, "late_controller", setup=wire):
        first = odom.wait_for(lambda m: True, timeout=TIMEOUT_S, since=0)
        assert first is not None, f"step 0 never reached a late reader\n{sim.output()}"
        assert cv.time_to_sec(first.header.stamp) == 0.0
        # ... and its answer moved the plant on: step 1 follows.
        nxt = odom.wait_for(lambda m: cv.time_to_sec(m.header.stamp) > 0.0, timeout=TIMEOUT_S, since=0)
        assert nxt is not None, sim.output()
        assert cv.time_to_sec(nxt.header.stamp) == pytest.approx(0.2)
    assert sim.returncode is None, sim.output()
    assert "publishing the step again" in sim.output()
