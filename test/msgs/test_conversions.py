"""Round trips between core types and standard messages, and the rejections of bad input."""

import math

import numpy as np
import pytest
from visualization_msgs.msg import Marker

from auv_core.obstacles import ObstacleState
from auv_core.plan import Plan
from auv_msgs_py import conversions as cv
from auv_msgs_py.topics import OBSTACLE_NS, VELOCITY_NS


def test_odometry_round_trip():
    x = np.array([1.5, -2.25, 2.9, 0.4, -0.1, 0.3])
    msg = cv.state_to_odometry(x, 12.3)
    assert msg.header.frame_id == "map" and msg.child_frame_id == "base_link"
    assert cv.time_to_sec(msg.header.stamp) == pytest.approx(12.3, abs=1e-9)
    np.testing.assert_allclose(cv.state_from_odometry(msg), x, atol=1e-12)


@pytest.mark.parametrize("psi", [-math.pi + 1e-9, -2.0, 0.0, 1.0, math.pi])
def test_yaw_quaternion_round_trip(psi):
    got = cv.yaw_from_quaternion(cv.quaternion_from_yaw(psi))
    assert math.isclose(math.cos(got - psi), 1.0, abs_tol=1e-12)


def test_odometry_rejections_name_the_field():
    msg = cv.state_to_odometry(np.zeros(6), 0.0)
    msg.twist.twist.linear.x = float("nan")
    with pytest.raises(cv.MessageRejected, match="twist.twist.linear.x"):
        cv.state_from_odometry(msg)
    msg = cv.state_to_odometry(np.zeros(6), 0.0)
    msg.pose.pose.orientation.w = 0.0
    with pytest.raises(cv.MessageRejected, match="zero norm"):
        cv.state_from_odometry(msg)
    msg = cv.state_to_odometry(np.zeros(6), 0.0)
    msg.header.frame_id = ""
    with pytest.raises(cv.MessageRejected, match="header.frame_id"):
        cv.state_from_odometry(msg)
    msg.header.frame_id = "odom"
    with pytest.raises(cv.MessageRejected, match="expected frame 'map'"):
        cv.state_from_odometry(msg)


def test_path_round_trip_keeps_planned_times():
    times = 4.0 + 0.2 * np.arange(11)
    poses = np.column_stack([np.linspace(0, 1, 11), np.sin(np.arange(11)), np.linspace(-3, 3, 11)])
    path = cv.plan_to_path(Plan(times, poses))
    plan = cv.plan_from_path_msg(path)
    np.testing.assert_allclose(plan.times, times, atol=1e-9)
    np.testing.assert_allclose(plan.poses[:, :2], poses[:, :2], atol=1e-12)
    np.testing.assert_allclose(np.cos(plan.poses[:, 2] - poses[:, 2]), 1.0, atol=1e-12)


def test_path_rejections():
    path = cv.plan_to_path(Plan([0.0, 0.2, 0.4], np.zeros((3, 3))))
    path.poses[2].header.stamp = path.poses[1].header.stamp
    with pytest.raises(cv.MessageRejected, match=r"poses\[2\].header.stamp"):
        cv.path_poses_from_msg(path)
    path.poses = []
    with pytest.raises(cv.MessageRejected, match="empty path"):
        cv.path_poses_from_msg(path)


def test_zero_stamp_path_is_accepted_as_poses():
    path = cv.plan_to_path(Plan([1.0, 2.0], np.array([[0, 0, 0], [1, 0, 0]])))
    for p in path.poses:
        p.header.stamp.sec = 0
        p.header.stamp.nanosec = 0
    stamps, poses = cv.path_poses_from_msg(path)
    assert np.all(stamps == 0.0) and poses.shape == (2, 3)


def test_obstacles_round_trip_with_velocities():
    obs = [ObstacleState(3, (1.0, -0.5), 0.25, (0.025, 0.0)), ObstacleState(7, (0.0, 2.0), 0.4)]
    msg = cv.obstacles_to_markers(obs, 5.0)
    assert msg.markers[0].action == Marker.DELETEALL
    cyl = [m for m in msg.markers if m.ns == OBSTACLE_NS]
    arrows = [m for m in msg.markers if m.ns == VELOCITY_NS]
    assert [m.id for m in cyl] == [3, 7] and [m.id for m in arrows] == [3, 7]
    back = cv.obstacles_from_markers(msg)
    assert [o.id for o in back] == [3, 7]
    for a, b in zip(obs, back, strict=True):
        np.testing.assert_allclose(a.center, b.center, atol=1e-12)
        np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-12)
        assert a.radius == pytest.approx(b.radius)


def test_obstacle_marker_rejections():
    msg = cv.obstacles_to_markers([ObstacleState(1, (0.0, 0.0), 0.3)], 0.0)
    msg.markers[1].scale.x = 0.0
    with pytest.raises(cv.MessageRejected, match="radius must be > 0"):
        cv.obstacles_from_markers(msg)
    msg = cv.obstacles_to_markers([ObstacleState(1, (0.0, 0.0), 0.3)], 0.0)
    msg.markers[2].points[1].x = float("inf")
    with pytest.raises(cv.MessageRejected, match="points"):
        cv.obstacles_from_markers(msg)


def test_wrench_round_trip_and_nan_refused():
    tau = np.array([120.0, -35.5, 4.25])
    msg = cv.tau_to_wrench(tau, 1.0)
    assert msg.header.frame_id == "base_link"
    np.testing.assert_array_equal(cv.tau_from_wrench(msg), tau)
    with pytest.raises(cv.MessageRejected, match="non-finite"):
        cv.tau_to_wrench([0.0, float("nan"), 0.0], 1.0)


def test_time_conversion_round_trip():
    for t in (0.0, 0.2, 23.999999999, 1e5 + 0.123456789):
        assert cv.time_to_sec(cv.sec_to_time(t)) == pytest.approx(t, abs=1e-9)


def test_non_finite_state_is_refused_at_the_publisher():
    with pytest.raises(cv.MessageRejected, match="non-finite state"):
        cv.state_to_odometry([0.0, np.inf, 0.0, 0.0, 0.0, 0.0], 0.0)
