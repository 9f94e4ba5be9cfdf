"""No exception escapes a step (issue 10): the planner and tracker nodes built in this process, their
step made to raise, their outputs captured. Deterministic counterparts of the DDS tests in
test_input_boundary.py (which cannot choose what raises inside the core)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Path
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray, Header
from topic_log import Capture

from auv_core.obstacles import ObstacleState
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag

pytestmark = pytest.mark.ros


def status_of(array) -> tuple[int, str, dict]:
    (status,) = array.status
    return status.level, status.message, {kv.key: kv.value for kv in status.values}


@pytest.fixture
def ros_args(ros_domain):
    """rclpy's default context on the test's private domain, with ``args`` for the node."""
    started = []

    def init(*params: str):
        args = ["--ros-args"] + [a for p in params for a in ("-p", p)]
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        started.append(True)

    yield init
    if started:
        rclpy.try_shutdown()


@pytest.fixture
def planner(ros_args):
    from auv_planner.planner_node import PlannerNode

    ros_args("goal:=[2.5, 2.0, 0.0]")
    node = PlannerNode()
    node.path_pub, node.step_pub, node.diag_pub = Capture(Path), Capture(Header), Capture(DiagnosticArray)
    yield node
    node.close()
    node.destroy_node()


@pytest.fixture
def tracker(ros_args):
    from auv_tracker.tracker_node import TrackerNode

    ros_args()
    node = TrackerNode()
    node.wrench_pub, node.diag_pub = Capture(WrenchStamped), Capture(DiagnosticArray)
    yield node
    node.close()
    node.destroy_node()


def boom(*_args, **_kwargs):
    raise RuntimeError("injected failure")


OBSTACLES = [ObstacleState(1, (1.2, 1.0), 0.3)]


def test_planner_step_exception_keeps_a_last_plan_that_is_still_clear(planner):
    planner.planner.set_goal((2.5, 2.0, 0.0), OBSTACLES)
    x = np.zeros(6)
    planner._step(0.0, x, OBSTACLES)  # a real solve: a plan is published
    assert len(planner.path_pub) == 1 and planner.planner.plan is not None
    planner.planner.step = boom
    planner._step(0.2, x, OBSTACLES)
    level, message, values = status_of(planner.diag_pub[-1])
    assert level == diag.ERROR and "keeping the last plan" in message, message
    assert values["step_exceptions"] == "1" and "injected failure" in values["step_error"]
    assert len(planner.path_pub) == 1, "kept: nothing new for the tracker"
    assert [cv.time_to_sec(n.stamp) for n in planner.step_pub] == [0.0, 0.2], "the step's note is published"


def test_planner_step_exception_stops_when_the_last_plan_is_not_clear(planner):
    planner.planner.set_goal((2.5, 2.0, 0.0), OBSTACLES)
    x = np.array([0.3, 0.1, 0.2, 0.0, 0.0, 0.0])
    planner._step(0.0, np.zeros(6), OBSTACLES)
    planner.planner.step = boom
    # An obstacle now sits on the planned path: the last plan is not clear, so the planner stops.
    first = cv.path_poses_from_msg(planner.path_pub[0])[1]
    blocking = [ObstacleState(2, tuple(first[3][:2]), 0.3)]
    planner._step(0.2, x, blocking)
    level, message, _values = status_of(planner.diag_pub[-1])
    assert level == diag.ERROR and "stopped" in message, message
    stamps, poses = cv.path_poses_from_msg(planner.path_pub[-1])
    assert len(poses) == 1 and np.allclose(poses[0], x[:3]), "the one-pose hold path at the current pose"
    planner._step(0.4, x, blocking)  # still failing: the hold path is not sent again
    assert len(planner.path_pub) == 2 and planner.step_exceptions == 2


def test_planner_absurd_obstacle_speed_stops_instead_of_exiting(planner):
    planner.planner.set_goal((2.5, 2.0, 0.0), OBSTACLES)
    planner._step(0.0, np.zeros(6), OBSTACLES)
    absurd = [ObstacleState(1, (1.2, 1.0), 0.3, (1e300, 0.0))]
    planner._step(0.2, np.zeros(6), absurd)  # whatever the core does with it, nothing escapes
    level, message, _values = status_of(planner.diag_pub[-1])
    if planner.step_exceptions:
        assert level == diag.ERROR and "stopped" in message  # 1e300 m/s: the last plan is not clear
    assert [cv.time_to_sec(n.stamp) for n in planner.step_pub] == [0.0, 0.2]


def test_planner_goal_check_exception_is_a_refusal(planner, monkeypatch):
    monkeypatch.setattr(planner.planner, "set_goal", boom)
    planner._set_goal(np.array([1.0, 1.0, 0.0]))
    assert "injected failure" in planner.goal_refusal


def test_tracker_step_exception_applies_sat_tau_h(tracker):
    x0 = np.zeros(6)
    tracker.odom.stamp = 1.0
    tracker._on_odom(x0)  # holds station at the origin
    tracker.tracker.step = boom
    x = np.array([0.4, -0.2, 0.3, 0.0, 0.0, 0.0])
    tracker._control(1.2, x)
    tau = cv.tau_from_wrench(tracker.wrench_pub[-1])
    assert np.all(np.isfinite(tau)) and np.any(tau != 0.0), tau
    assert np.all(np.abs(tau) <= np.asarray(tracker.tracker.params.tau_max) + 1e-9)
    assert cv.time_to_sec(tracker.wrench_pub[-1].header.stamp) == pytest.approx(1.2)
    level, message, values = status_of(tracker.diag_pub[-1])
    assert level == diag.ERROR and "sat(tau_h)" in message and values["step_exceptions"] == "1"
    # The same as the law evaluated by hand: sat(τ_h) pushes back towards the station.
    assert tau[0] < 0.0


def test_tracker_odometry_of_1e300_falls_back_instead_of_a_casadi_error(tracker):
    tracker.odom.stamp = 1.0
    tracker._on_odom(np.zeros(6))
    tracker._control(1.2, np.array([1e300, 0.0, 0.0, 0.0, 0.0, 0.0]))  # the real core raises here
    tau = cv.tau_from_wrench(tracker.wrench_pub[-1])
    # τ_h is finite (huge): sat(τ_h) is full thrust back towards the station, as SPEC §7 says.
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= np.asarray(tracker.tracker.params.tau_max))
    level, message, values = status_of(tracker.diag_pub[-1])
    assert level == diag.ERROR and "step failed" in message and values["step_exceptions"] == "1"
    # The absurd error the failed step integrated is gone: the next good state is tracked normally.
    assert np.all(tracker.tracker.integral == 0.0)
    # The default LMPC penalises changes of τ (R_Δ, docs/TRACKING.md): from the fallback's full thrust it
    # comes back to the station's zero within a few steps, never through another error.
    sizes = [float(np.max(np.abs(tau)))]
    for k in range(4):
        tracker._control(1.4 + 0.2 * k, np.zeros(6))
        level, _message, _values = status_of(tracker.diag_pub[-1])
        assert level != diag.ERROR
        sizes.append(float(np.max(np.abs(cv.tau_from_wrench(tracker.wrench_pub[-1])))))
    assert all(b < 0.1 * a for a, b in zip(sizes, sizes[1:], strict=False)), sizes
    assert sizes[-1] < 1e-3, f"at the station after 4 steps: {sizes}"


def test_tracker_fallback_is_zero_thrust_when_tau_h_is_not_finite(tracker):
    tracker.odom.stamp = 1.0
    tracker._on_odom(np.zeros(6))
    tracker._control(1.2, np.array([np.inf, 0.0, 0.0, 0.0, 0.0, 0.0]))  # (conversions refuse this)
    assert np.all(cv.tau_from_wrench(tracker.wrench_pub[-1]) == 0.0)
    level, message, _values = status_of(tracker.diag_pub[-1])
    assert level == diag.ERROR and "zero thrust" in message


def test_tracker_acks_are_bounded(tracker):
    from auv_tracker.tracker_node import MAX_ACKS

    for k in range(1000):
        tracker._on_planner_step((0.2 * k, f"{k}.000000000"))
    assert len(tracker.acks) == MAX_ACKS and min(tracker.acks) == pytest.approx(0.2 * (1000 - MAX_ACKS))


def test_tracker_fallback_without_a_reference_is_zero_thrust(tracker):
    tau, applied = tracker.tracker.recover(0.0, np.zeros(6))
    assert applied == "zero thrust" and np.all(tau == 0.0)
    assert math.isfinite(float(np.sum(tau)))


def test_tracker_answers_a_repeated_step_again_with_the_same_wrench(tracker):
    """The lock-step simulator publishes a step again while its wrench is awaited (auv_msgs_py.lockstep):
    the tracker's answer to it may be what was lost, so it goes out again, unchanged, and only for that
    step and at a bounded rate."""
    from auv_tracker.tracker_node import REANSWER_MIN_S

    tracker.thrust_pub = Capture(Float64MultiArray)
    tracker.odom.stamp = 1.0
    tracker._on_odom(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert len(tracker.wrench_pub) == 1
    tracker._on_odom_repeat(1.0)  # at once: within REANSWER_MIN_S of the answer
    assert len(tracker.wrench_pub) == 1
    t, wrench, thrust, at = tracker.answer
    tracker.answer = (t, wrench, thrust, at - REANSWER_MIN_S)
    tracker._on_odom_repeat(0.8)  # a step it did not answer last: nothing
    assert len(tracker.wrench_pub) == 1
    tracker._on_odom_repeat(1.0)
    assert len(tracker.wrench_pub) == 2 and tracker.wrench_pub[1] == tracker.wrench_pub[0]
    assert len(tracker.thrust_pub) == 2 and tracker.thrust_pub[1] == tracker.thrust_pub[0]
    assert tracker.answers_repeated == 1 and tracker.tracker.step_count == 1  # not computed again


def test_tracker_holding_a_lockstep_odometry_as_it_activates_answers_it(ros_args):
    """An odometry taken in while inactive, and held only after activate_node ran (the input and the
    lifecycle service are different threads), is still answered: activation always leaves the control
    thread a look at what is held."""
    from auv_tracker.tracker_node import TrackerNode

    ros_args("wait_for_planner:=true", "autostart:=false")
    node = TrackerNode()
    try:
        node.configure_node()
        node.wrench_pub, node.diag_pub = Capture(WrenchStamped), Capture(DiagnosticArray)
        posted = []
        node.loop.post = lambda key, fn, *args, **kw: posted.append((fn, args))
        node.activate_node()  # the odometry callback had seen the node inactive ...
        node.odom.stamp = 0.0
        node.held = np.zeros(6)  # ... and holds the odometry just after
        node._on_planner_step((0.0, ""))  # the planner's note for step 0 (no new plan)
        for fn, args in posted:  # the control thread, after the odometry callback
            fn(*args)
        assert len(node.wrench_pub) == 1 and cv.time_to_sec(node.wrench_pub[0].header.stamp) == 0.0
    finally:
        node.close()
        node.destroy_node()


def test_an_unconfigured_simulator_waits_without_an_error_and_closes(ros_args):
    """autostart false: the lock-step watch runs every 50 ms while the node waits for its lifecycle
    manager; it found no outcome writer (an AttributeError each time, which ended the node after 1000)."""
    from auv_sim.sim_node import SimNode

    ros_args("autostart:=false", "mode:=lockstep")
    node = SimNode()
    try:
        for _ in range(3):
            node._fatal_on_error(node._lockstep_watch)()
        assert node.sim is None and not node.started
    finally:
        node.close()
        node.destroy_node()


def test_tracker_deactivated_during_a_step_publishes_nothing_after_its_zero_wrench(tracker):
    """Deactivation (the lifecycle service's thread) and a control step (the control thread) overlap: the
    step that finishes after the zero wrench does not publish (its wrench would be the last command)."""
    tracker.thrust_pub = Capture(Float64MultiArray)
    tracker.odom.stamp = 1.0
    tracker._on_odom(np.zeros(6))  # holds station here
    tracker._control(1.2, np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]))
    assert np.any(cv.tau_from_wrench(tracker.wrench_pub[-1]) != 0.0)
    tracker.deactivate_node()
    assert np.all(cv.tau_from_wrench(tracker.wrench_pub[-1]) == 0.0)
    assert np.all(cv.thrust_from_msg(tracker.thrust_pub[-1], 4) == 0.0)
    count = len(tracker.wrench_pub), len(tracker.thrust_pub)
    tracker._publish(np.array([100.0, 0.0, 0.0]), 1.4)  # the step that was running
    assert (len(tracker.wrench_pub), len(tracker.thrust_pub)) == count
