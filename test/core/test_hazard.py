"""Hazard A_s (eq. 4), ΔA_s, A_δ (eq. 8) and the fixed-point predictor (SPEC §2, §4)."""

import casadi as ca
import numpy as np
import pytest

from auv_core.hazard import (
    FixedPointPredictor,
    HazardParams,
    collision_hazard,
    collision_hazard_sym,
    hazard_rate,
    hazard_rate_threshold,
)
from auv_core.obstacles import ObstacleState as Obs


def test_hand_computed_hazard():
    # d = 1, d_min = 0.5, q = 2: K_t (0.5/1)^2 = 0.75; relative velocity (0.8 - 0.2, 0 - 0.1)
    obs = [Obs(1, (1.0, 0.0), 0.2, (0.2, 0.1))]
    assert collision_hazard((0.0, 0.0), (0.8, 0.0), obs) == pytest.approx(0.75 * (0.6**2 + 0.1**2))
    # two obstacles add; d = 2 gives (0.25)^2 * 3
    obs.append(Obs(2, (0.0, 2.0), 0.2))
    assert collision_hazard((0.0, 0.0), (0.8, 0.0), obs) == pytest.approx(0.75 * 0.37 + 3 * 0.0625 * 0.64)
    assert collision_hazard((0.0, 0.0), (0.8, 0.0), []) == 0.0


def test_distance_floor_keeps_hazard_finite():
    value = collision_hazard((1.0, 0.0), (1.0, 0.0), [Obs(1, (1.0, 0.0), 0.2)], HazardParams(eps=1e-3))
    assert value == pytest.approx(3.0 * (0.5 / 1e-3) ** 2)


def test_rate_threshold_paper_value():
    assert hazard_rate_threshold([0.0] * 7, v_max=0.8, T=0.2, K_t=3.0) == pytest.approx(67.2)
    # a moving obstacle adds its speed to the closing speed
    assert hazard_rate_threshold([0.2], 0.8, 0.2, 3.0) == pytest.approx(3.0 * 1.0 / 0.2)
    assert hazard_rate(2.0, 1.0, 0.2) == pytest.approx(5.0)


def test_numpy_and_casadi_agree():
    rng = np.random.default_rng(0)
    params = HazardParams()
    m = 6
    ox, oy, wx, wy = (ca.SX.sym(n, m) for n in ("ox", "oy", "wx", "wy"))
    active = ca.SX.sym("a", m)
    p, v = ca.SX.sym("p", 2), ca.SX.sym("v", 2)
    fn = ca.Function("hz", [p, v, ox, oy, wx, wy, active],
                     [collision_hazard_sym(p, v, ox, oy, wx, wy, active, params)])
    for _ in range(20):
        o = rng.uniform(-2, 2, (m, 4))
        pt, vel = rng.uniform(-2, 2, 2), rng.uniform(-1, 1, 2)
        obs = [Obs(i, tuple(o[i, :2]), 0.1, tuple(o[i, 2:])) for i in range(m)]
        num = collision_hazard(pt, vel, obs, params)
        sym = float(fn(pt, vel, o[:, 0], o[:, 1], o[:, 2], o[:, 3], np.ones(m)))
        assert sym == pytest.approx(num, rel=1e-12)
        # a disabled slot contributes nothing
        mask = np.ones(m)
        mask[0] = 0
        assert float(fn(pt, vel, o[:, 0], o[:, 1], o[:, 2], o[:, 3], mask)) == pytest.approx(
            collision_hazard(pt, vel, obs[1:], params), rel=1e-12)


def test_fixed_point_predictor_tracks_constant_velocity_and_ignores_static():
    moving = Obs(1, (1.0, 0.0), 0.2, (0.1, 0.05))
    static = Obs(2, (0.3, 0.3), 0.2)
    pred = FixedPointPredictor((0.0, 0.0))
    pred.reset(2.0, [moving, static])
    seq = pred.sequence(10, 0.2)
    for i in range(1, 11):
        truth = pred.measure([moving.predicted(0.2 * i), static])
        assert seq[i - 1] == pytest.approx(truth, rel=1e-12)
        assert pred.predicted(2.0 + 0.2 * i) == pytest.approx(truth, rel=1e-12)
    # the static obstacle is invisible at A (v_P = 0, w = 0)
    assert pred.measure([static]) == 0.0
    # hand value at t_k: d² = 1, ‖w‖² = 0.0125 -> 3 * 0.25 * 0.0125
    assert pred.predicted(2.0) == pytest.approx(3 * 0.25 * 0.0125)
