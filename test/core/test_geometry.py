"""The one geometry module: wrap, prediction, clearance and rollout agree across numpy and CasADi."""

import math

import casadi as ca
import numpy as np
import pytest

from auv_core.backend import CASADI
from auv_core.geometry import (
    clearance,
    gaps,
    obstacle_array,
    predict_centres,
    predicted_centres,
    unicycle_rollout,
    wrap_angle,
)
from auv_core.obstacles import ObstacleState


@pytest.mark.parametrize("angle", [0.0, 1.0, math.pi, -math.pi, 3 * math.pi, 7.5, -7.5, 1e3])
def test_wrap_angle_lands_in_half_open_interval_and_agrees_with_casadi(angle):
    w = wrap_angle(angle)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(angle), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(angle), abs_tol=1e-9)
    a = ca.SX.sym("a")
    sym = float(ca.Function("w", [a], [wrap_angle(a)])(angle))
    assert math.isclose(math.cos(sym), math.cos(w), abs_tol=1e-9) and math.isclose(sym % (2 * math.pi),
                                                                                       w % (2 * math.pi),
                                                                                       abs_tol=1e-9)
    assert np.allclose(wrap_angle(np.array([angle, angle])), w)


def test_constant_velocity_prediction_is_one_formula_for_states_arrays_and_casadi():
    ob = ObstacleState(3, (1.0, -2.0), 0.4, velocity=(0.5, 0.25))
    assert ob.predicted(2.0).center == (2.0, -1.5)
    ox, oy = predicted_centres(obstacle_array([ob]), [0.0, 2.0])
    assert np.allclose(ox[:, 0], [1.0, 2.0]) and np.allclose(oy[:, 0], [-2.0, -1.5])
    t = ca.SX.sym("t")
    fx, fy = predict_centres(1.0, -2.0, 0.5, 0.25, t)
    assert float(ca.Function("p", [t], [fx])(2.0)) == 2.0 and float(ca.Function("p", [t], [fy])(2.0)) == -1.5


def test_clearance_is_hull_to_surface_and_follows_the_prediction():
    ob = ObstacleState(1, (2.0, 0.0), 0.5, velocity=(-1.0, 0.0))
    assert clearance((0.0, 0.0), [ob], 0.1) == pytest.approx(1.4)
    assert clearance([(0.0, 0.0)], [ob], 0.1, dt=[1.0]) == pytest.approx(0.4)
    assert gaps([(0.0, 0.0), (0.0, 0.0)], [ob], 0.1, dt=[0.0, 2.0]).ravel() == pytest.approx([1.4, -0.6])
    assert clearance((0.0, 0.0), [], 0.1) == math.inf


def test_unicycle_rollout_numpy_and_casadi_agree_and_substeps_refine():
    inputs = np.array([[0.8, 0.3], [0.5, -0.6], [0.0, 0.78]])
    coarse = unicycle_rollout((0.1, -0.2, 0.4), inputs, 0.2)
    fine = unicycle_rollout((0.1, -0.2, 0.4), inputs, 0.2, substeps=5)
    assert coarse.shape == (4, 3) and fine.shape == (16, 3)
    assert np.allclose(fine[::5], coarse, atol=1e-6)  # RK4 is accurate at both step sizes
    p0, w = ca.SX.sym("p0", 3), ca.SX.sym("w", 6)
    sym = unicycle_rollout(p0, [w[0:2], w[2:4], w[4:6]], 0.2, 1, CASADI)
    f = ca.Function("roll", [p0, w], [ca.horzcat(*sym)])
    assert np.allclose(np.array(f([0.1, -0.2, 0.4], inputs.ravel())).T, coarse, atol=1e-14)
    # a straight line at 0.5 m/s for 1 s ends 0.5 m ahead
    assert unicycle_rollout((0.0, 0.0, 0.0), [[0.5, 0.0]], 1.0)[-1] == pytest.approx([0.5, 0.0, 0.0])
