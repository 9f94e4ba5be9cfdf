"""What the controllers see: odometry noise statistics, delay, dropouts, obstacle noise, bad settings."""

import numpy as np
import pytest

from auv_core.obstacles import ObstacleState
from auv_core.sensing import SensingParams, Sensor

SIGMA = SensingParams(pose_sigma=(0.05, 0.05, 0.02), twist_sigma=(0.01, 0.02, 0.005), seed=4)


def test_ideal_sensor_reports_the_true_state_exactly():
    sensor = Sensor()
    x = np.array([1.0, -2.0, 0.3, 0.5, 0.0, -0.1])
    np.testing.assert_array_equal(sensor.sample(x), x)
    obstacles = [ObstacleState(1, (1.0, 2.0), 0.3, (0.1, 0.0))]
    assert sensor.obstacles(obstacles) == obstacles


def test_noise_has_the_configured_standard_deviation_and_no_bias():
    sensor = Sensor(SIGMA)
    x = np.array([1.0, -2.0, 0.3, 0.5, 0.0, -0.1])
    errors = np.array([sensor.sample(x) - x for _ in range(20_000)])
    np.testing.assert_allclose(errors.std(axis=0), SIGMA.state_sigma, rtol=0.03)
    assert np.all(np.abs(errors.mean(axis=0)) < 4 * SIGMA.state_sigma / np.sqrt(20_000))


def test_a_delay_of_k_steps_reports_the_state_of_k_steps_ago():
    sensor = Sensor(SensingParams(delay_steps=3))
    states = [np.full(6, float(k)) for k in range(10)]
    reports = [sensor.sample(x) for x in states]
    for k, report in enumerate(reports):
        np.testing.assert_array_equal(report, states[max(0, k - 3)])


def test_dropouts_happen_at_the_configured_rate_and_the_rest_are_reported():
    sensor = Sensor(SensingParams(dropout_probability=0.2, seed=9))
    reports = [sensor.sample(np.zeros(6)) for _ in range(10_000)]
    lost = sum(r is None for r in reports)
    assert abs(lost / 10_000 - 0.2) < 0.015 and sensor.dropouts == lost
    assert sensor.report is None or np.array_equal(sensor.report, np.zeros(6))


def test_the_same_seed_gives_the_same_measurements():
    def run(seed):
        sensor = Sensor(SensingParams(pose_sigma=(0.1, 0.1, 0.1), dropout_probability=0.3, seed=seed))
        return [None if r is None else r.tolist() for r in (sensor.sample(np.zeros(6)) for _ in range(50))]

    assert run(1) == run(1) and run(1) != run(2)


def test_obstacle_noise_perturbs_centre_and_velocity_not_radius():
    sensor = Sensor(SensingParams(obstacle_position_sigma=0.1, obstacle_velocity_sigma=0.02, seed=5))
    true = ObstacleState(3, (1.0, 2.0), 0.3, (0.1, 0.0))
    seen = [sensor.obstacles([true])[0] for _ in range(5000)]
    centres = np.array([o.center for o in seen]) - true.center
    velocities = np.array([o.velocity for o in seen]) - true.velocity
    np.testing.assert_allclose(centres.std(axis=0), 0.1, rtol=0.05)
    np.testing.assert_allclose(velocities.std(axis=0), 0.02, rtol=0.05)
    assert all(o.radius == 0.3 and o.id == 3 for o in seen)


def test_obstacle_noise_does_not_change_the_odometry_stream():
    a = Sensor(SensingParams(pose_sigma=(0.1, 0.1, 0.1), obstacle_position_sigma=0.1, seed=1))
    b = Sensor(SensingParams(pose_sigma=(0.1, 0.1, 0.1), obstacle_position_sigma=0.1, seed=1))
    a.obstacles([ObstacleState(1, (0.0, 0.0), 0.2)] * 5)
    np.testing.assert_array_equal(a.sample(np.zeros(6)), b.sample(np.zeros(6)))


@pytest.mark.parametrize("kwargs, field", [
    ({"pose_sigma": (-0.1, 0.0, 0.0)}, r"SensingParams\.pose_sigma\[0\]"),
    ({"pose_sigma": (0.0, 1e300, 0.0)}, r"SensingParams\.pose_sigma\[1\]"),
    ({"pose_sigma": (0.0, 0.0)}, r"SensingParams\.pose_sigma"),
    ({"twist_sigma": (0.0, 0.0, float("inf"))}, r"SensingParams\.twist_sigma\[2\]"),
    ({"delay_steps": -1}, r"SensingParams\.delay_steps"),
    ({"delay_steps": 1000}, r"SensingParams\.delay_steps"),
    ({"dropout_probability": 2.0}, r"SensingParams\.dropout_probability"),
    ({"dropout_probability": -0.1}, r"SensingParams\.dropout_probability"),
    ({"obstacle_position_sigma": -1.0}, r"SensingParams\.obstacle_position_sigma"),
    ({"obstacle_velocity_sigma": 1e9}, r"SensingParams\.obstacle_velocity_sigma"),
    ({"seed": -3}, r"SensingParams\.seed"),
])
def test_bad_settings_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SensingParams(**kwargs)
