"""nav_msgs/Odometry covariance from the sensing σ (issue 11): σ² where measured, zeros for the ideal."""

import numpy as np

from auv_msgs_py import conversions as cv


def test_covariance_holds_the_variances_of_x_y_yaw_and_u_v_r():
    pose, twist = cv.odometry_covariance((0.05, 0.04, 0.0175), (0.01, 0.02, 0.005))
    p, t = np.array(pose).reshape(6, 6), np.array(twist).reshape(6, 6)
    np.testing.assert_allclose(np.diag(p), [0.05**2, 0.04**2, 1e6, 1e6, 1e6, 0.0175**2])
    np.testing.assert_allclose(np.diag(t), [0.01**2, 0.02**2, 1e6, 1e6, 1e6, 0.005**2])
    assert np.count_nonzero(p - np.diag(np.diag(p))) == 0 and np.count_nonzero(t - np.diag(np.diag(t))) == 0
    msg = cv.state_to_odometry([1.0, 2.0, 0.3, 0.1, 0.0, 0.0], 1.0, covariance=(pose, twist))
    np.testing.assert_array_equal(np.array(msg.pose.covariance), pose)
    np.testing.assert_array_equal(np.array(msg.twist.covariance), twist)
    np.testing.assert_allclose(cv.state_from_odometry(msg), [1.0, 2.0, 0.3, 0.1, 0.0, 0.0])


def test_the_ideal_plant_publishes_zero_covariance():
    pose, twist = cv.odometry_covariance((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert pose == [0.0] * 36 and twist == [0.0] * 36
    msg = cv.state_to_odometry([0.0] * 6, 0.0)
    assert list(msg.pose.covariance) == [0.0] * 36
