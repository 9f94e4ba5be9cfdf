"""The ocean current: the Gauss–Markov process's statistics, determinism, limits and bad settings."""

import math

import numpy as np
import pytest

from auv_core.water import CurrentParams, OceanCurrent


def _speeds(params, dt, steps):
    current = OceanCurrent(params)
    return np.array([math.hypot(*current.step(dt)) for _ in range(steps)])


def test_constant_current_stays_the_mean():
    current = OceanCurrent(CurrentParams(velocity=(0.1, -0.2)))
    for _ in range(100):
        assert current.step(0.2) == (0.1, -0.2)


def test_gauss_markov_mean_std_and_correlation_time_do_not_depend_on_dt():
    # T_c = 5 s, σ = 0.03 m/s about 0.2 m/s; 4000 correlation times per run.
    for dt in (0.2, 1.0):
        params = CurrentParams(velocity=(0.2, 0.0), sigma=0.03, time_constant=5.0, seed=3)
        s = _speeds(params, dt, int(20_000 / dt))
        assert abs(s.mean() - 0.2) < 0.003, dt
        assert abs(s.std() - 0.03) < 0.003, dt
        d = s - s.mean()
        lag = int(round(5.0 / dt))  # one time constant: autocorrelation e^-1
        rho = float(d[:-lag] @ d[lag:]) / float(d @ d)
        assert abs(rho - math.exp(-1.0)) < 0.05, (dt, rho)


def test_the_same_seed_gives_the_same_current_and_another_seed_another():
    a = _speeds(CurrentParams(velocity=(0.2, 0.1), sigma=0.05, direction_sigma=0.2, seed=7), 0.2, 200)
    b = _speeds(CurrentParams(velocity=(0.2, 0.1), sigma=0.05, direction_sigma=0.2, seed=7), 0.2, 200)
    c = _speeds(CurrentParams(velocity=(0.2, 0.1), sigma=0.05, direction_sigma=0.2, seed=8), 0.2, 200)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_speed_limits_hold():
    s = _speeds(CurrentParams(velocity=(0.2, 0.0), sigma=0.5, time_constant=1.0, speed_min=0.1,
                              speed_max=0.3, seed=1), 0.2, 2000)
    assert s.min() >= 0.1 - 1e-12 and s.max() <= 0.3 + 1e-12
    assert s.min() < 0.11 and s.max() > 0.29  # the limits are reached, so they were exercised


def test_direction_varies_about_the_mean_direction():
    current = OceanCurrent(CurrentParams(velocity=(0.0, 0.2), direction_sigma=0.1, time_constant=2.0,
                                         seed=2))
    angles = np.array([math.atan2(*reversed(current.step(0.5))) for _ in range(4000)])
    assert abs(angles.mean() - math.pi / 2) < 0.02 and abs(angles.std() - 0.1) < 0.02


@pytest.mark.parametrize("kwargs, field", [
    ({"velocity": (1e300, 0.0)}, "CurrentParams.velocity[0]"),
    ({"velocity": (float("nan"), 0.0)}, "CurrentParams.velocity[0]"),
    ({"velocity": (0.1,)}, "CurrentParams.velocity"),
    ({"sigma": -0.1}, "CurrentParams.sigma"),
    ({"sigma": 100.0}, "CurrentParams.sigma"),
    ({"time_constant": -1.0}, "CurrentParams.time_constant"),
    ({"time_constant": 0.0}, "CurrentParams.time_constant"),
    ({"direction_sigma": 10.0}, "CurrentParams.direction_sigma"),
    ({"speed_min": 0.5, "speed_max": 0.4}, "CurrentParams.speed_min"),
    ({"velocity": (0.5, 0.0), "speed_max": 0.4}, "CurrentParams.velocity"),
    ({"seed": -1}, "CurrentParams.seed"),
    ({"seed": 1.5}, "CurrentParams.seed"),
])
def test_bad_settings_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.").replace("[", r"\[").replace("]", r"\]")):
        CurrentParams(**kwargs)
