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


# --- magnitude limits (issue 10): every refusal names the field and the limit's parameter ---------------


def _odom(**set_):
    msg = cv.state_to_odometry(np.zeros(6), 1.0)
    for path, value in set_.items():
        target = msg
        *parents, leaf = path.split("__")
        for p in parents:
            target = getattr(target, p)
        setattr(target, leaf, value)
    return msg


@pytest.mark.parametrize(
    "path, value, field, parameter",
    [
        ("pose__pose__position__x", 1e300, "pose.pose.position.x", "work_area"),
        ("pose__pose__position__y", -1000.5, "pose.pose.position.y", "work_area"),
        ("twist__twist__linear__x", 1e300, "twist.twist.linear.x", "max_speed"),
        ("twist__twist__linear__y", -10.5, "twist.twist.linear.y", "max_speed"),
        ("twist__twist__angular__z", 1e300, "twist.twist.angular.z", "max_yaw_rate"),
        ("pose__pose__orientation__w", 1e300, "pose.pose.orientation", None),
    ],
)
def test_odometry_beyond_the_limits_is_refused(path, value, field, parameter):
    with pytest.raises(cv.MessageRejected) as err:
        cv.state_from_odometry(_odom(**{path: value}))
    assert err.value.field == field
    if parameter:
        assert f"input_limits.{parameter}" in err.value.reason


def test_limits_are_configurable_and_validated():
    small = cv.InputLimits(work_area=(-5.0, -2.0, 5.0, 2.0), max_speed=0.5)
    ok = _odom(pose__pose__position__x=4.0, twist__twist__linear__x=0.4)
    cv.state_from_odometry(ok, limits=small)
    with pytest.raises(cv.MessageRejected, match=r"y in \[-2, 2\] m"):
        cv.state_from_odometry(_odom(pose__pose__position__y=2.5), limits=small)
    with pytest.raises(cv.MessageRejected, match="twist.twist.linear.x"):
        cv.state_from_odometry(_odom(twist__twist__linear__x=0.6), limits=small)
    for bad in ({"work_area": (1.0, 0.0, -1.0, 1.0)}, {"work_area": (0.0, 0.0, math.inf, 1.0)},
                {"work_area": (0.0, 1.0)}, {"max_force": 0.0}, {"max_torque": math.inf},
                {"max_obstacle_speed": -1.0}):
        with pytest.raises(ValueError, match="InputLimits."):
            cv.InputLimits(**bad)


def test_the_default_limits_are_generous_but_finite():
    lim = cv.DEFAULT_INPUT_LIMITS
    values = [*lim.work_area, lim.max_speed, lim.max_yaw_rate, lim.max_force, lim.max_torque,
              lim.max_obstacle_radius, lim.max_obstacle_speed]
    assert all(math.isfinite(v) for v in values)
    # Every shipped scene and the Falcon's thrusters fit inside them.
    from auv_core.models import FalconParams
    from auv_core.scene import SCENE_LIMITS
    from auv_core.simulator import wrench_envelope

    assert lim.work_area == (-SCENE_LIMITS.coordinate,) * 2 + (SCENE_LIMITS.coordinate,) * 2
    assert lim.max_obstacle_radius >= SCENE_LIMITS.radius and lim.max_obstacle_speed >= SCENE_LIMITS.speed
    envelope = wrench_envelope(FalconParams())
    assert lim.max_force >= max(envelope[:2]) and lim.max_torque >= envelope[2]


def test_wrench_beyond_the_limits_is_refused():
    for index, field in enumerate(("wrench.force.x", "wrench.force.y", "wrench.torque.z")):
        tau = [0.0, 0.0, 0.0]
        tau[index] = 1e6
        with pytest.raises(cv.MessageRejected) as err:
            cv.tau_from_wrench(cv.tau_to_wrench(tau, 0.0))
        assert err.value.field == field and err.value.value == 1e6
    at_limit = [1e4, -1e4, 1e4]
    np.testing.assert_array_equal(cv.tau_from_wrench(cv.tau_to_wrench(at_limit, 0.0)), at_limit)


def test_obstacles_beyond_the_limits_are_refused():
    """An arrow velocity of 1e300 once raised ValueError inside the planner's hazard (planner exit)."""
    def markers(**kw):
        ob = dict(id=3, center=(1.0, 2.0), radius=0.3, velocity=(0.1, 0.0))
        ob.update(kw)
        return cv.obstacles_to_markers([ObstacleState(**ob)], 0.0)

    cases = [
        (markers(velocity=(1e300, 0.0)), "markers[2].points", "max_obstacle_speed"),
        (markers(velocity=(8.0, 8.0)), "markers[2].points", "max_obstacle_speed"),
        (markers(radius=1e300), "markers[1].scale.x", "max_obstacle_radius"),
        (markers(center=(1e300, 0.0)), "markers[1].pose.position.x", "work_area"),
    ]
    overflow = markers()
    overflow.markers[2].points[0].x, overflow.markers[2].points[1].x = -1.7e308, 1.7e308  # b - a = inf
    cases.append((overflow, "markers[2].points", "max_obstacle_speed"))
    for msg, field, parameter in cases:
        with pytest.raises(cv.MessageRejected) as err:
            cv.obstacles_from_markers(msg)
        assert err.value.field == field and f"input_limits.{parameter}" in err.value.reason, err.value


def test_path_and_goal_positions_outside_the_work_area_are_refused():
    path = cv.plan_to_path(Plan([0.0, 0.2], np.array([[0.0, 0.0, 0.0], [1e300, 0.0, 0.0]])))
    with pytest.raises(cv.MessageRejected, match=r"poses\[1\].pose.position.x"):
        cv.path_poses_from_msg(path)
    with pytest.raises(cv.MessageRejected, match=r"poses\[1\].pose.position.x"):
        cv.plan_from_path_msg(path)
    goal = cv.plan_to_path(Plan([0.0], np.array([[0.0, -2000.0, 0.0]]))).poses[0]
    with pytest.raises(cv.MessageRejected, match="pose.position.y"):
        cv.pose_from_pose_stamped(goal)
