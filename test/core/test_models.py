"""The one model definition (SPEC §5) against the original authors' code, and physical sanity."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from auv_core.backend import CASADI
from auv_core.models import (
    FalconParams,
    allocate_thrust,
    falcon_rhs,
    falcon_step,
    kinetic_energy,
    saturate_through_thrusters,
    thrust_to_wrench,
)

PARAMS = FalconParams()
REFERENCE = Path(__file__).parent / "data" / "deriv.csv"  # copy of the shared reference data


def _deriv_table():
    return np.genfromtxt(REFERENCE, delimiter=",", names=True)


def test_derivative_matches_original_code():
    d = _deriv_table()
    x = np.stack([d[k] for k in ("x", "y", "psi", "u", "v", "r")])
    tau = np.stack([d[k] for k in ("tau_u", "tau_v", "tau_r")])
    expected = np.stack([d[k] for k in ("dx", "dy", "dpsi", "du", "dv", "dr")])
    got = falcon_rhs(x, tau, PARAMS)  # batched (6, 50)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_casadi_and_numpy_are_the_same_formula():
    xs, ts = ca.SX.sym("x", 6), ca.SX.sym("t", 3)
    f = ca.Function("f", [xs, ts], [falcon_rhs(xs, ts, PARAMS, CASADI)])
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, tau = rng.uniform(-1, 1, 6), rng.uniform(-500, 500, 3)
        np.testing.assert_allclose(np.array(f(x, tau)).ravel(), falcon_rhs(x, tau, PARAMS), rtol=1e-14,
                                   atol=1e-14)


def test_zero_thrust_never_increases_kinetic_energy():
    """d/dt ½νᵀMν = −νᵀD(ν)ν ≤ 0 (C(ν) is skew-symmetric): exactly, and along an integrated coast."""
    rng = np.random.default_rng(2)
    for _ in range(200):
        x = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-1, 1, 3)])
        nu_dot = falcon_rhs(x, np.zeros(3), PARAMS)[3:]
        assert x[3:] @ (PARAMS.inertia * nu_dot) <= 1e-12
    x = np.array([0.0, 0.0, 0.3, 0.8, -0.3, 0.4])
    energy = [kinetic_energy(x)]
    for _ in range(100):
        x = falcon_step(x, np.zeros(3), 0.05)
        energy.append(kinetic_energy(x))
    assert np.all(np.diff(energy) <= 1e-12) and energy[-1] < 0.2 * energy[0]


def test_mirror_symmetry_about_the_x_axis():
    """Reflecting y → −y maps (y, ψ, v, r, τ_v, τ_r) to their negatives; x, u, τ_u are unchanged."""
    mirror = np.array([1, -1, -1, 1, -1, -1.0])
    rng = np.random.default_rng(4)
    for _ in range(50):
        x, tau = rng.uniform(-1, 1, 6), rng.uniform(-800, 800, 3)
        lhs = falcon_rhs(mirror * x, mirror[3:] * tau, PARAMS)
        np.testing.assert_allclose(lhs, mirror * falcon_rhs(x, tau, PARAMS), rtol=1e-13, atol=1e-13)


def test_rk4_is_fourth_order():
    x0 = np.array([0.0, 0.0, 0.5, 0.6, -0.2, 0.3])
    tau = np.array([300.0, -200.0, 50.0])
    exact = falcon_step(x0, tau, 1.0, substeps=2048)
    errors = [np.linalg.norm(falcon_step(x0, tau, 1.0, substeps=n) - exact) for n in (8, 16, 32, 64)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.8) and np.all(orders < 4.3), orders  # error ∝ h⁴


def test_allocation_reproduces_feasible_wrench_and_saturates():
    rng = np.random.default_rng(6)
    for _ in range(20):
        f = rng.uniform(-400, 400, 4)
        tau = thrust_to_wrench(f)
        f_alloc = allocate_thrust(tau)
        np.testing.assert_allclose(thrust_to_wrench(f_alloc), tau, rtol=1e-10, atol=1e-8)
    corner = np.array([1000.0, 1000.0, 500.0])
    f = allocate_thrust(corner)
    assert np.max(np.abs(f)) == pytest.approx(PARAMS.thrust_max)
    assert np.max(np.abs(np.linalg.pinv(np.array(PARAMS.thrust_matrix)) @ corner)) > PARAMS.thrust_max
    assert np.all(np.abs(saturate_through_thrusters(corner)) < np.abs(corner) + 1e-9)
