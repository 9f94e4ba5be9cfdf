"""The one model definition (SPEC §5) against the original authors' code, and physical sanity."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from auv_core.backend import CASADI, NUMPY
from auv_core.models import (
    DEFAULT_FALCON,
    FalconParams,
    allocate_thrust,
    body_to_world_rate,
    falcon_accel,
    falcon_rhs,
    falcon_step,
    falcon_wrench,
    hydrodynamic_forces,
    input_matrix,
    kinetic_energy,
    saturate_through_thrusters,
    solve_input_matrix,
    thrust_to_wrench,
)

PARAMS = FalconParams()
MODIFIED = FalconParams(M_x=350.0, M_y=520.0, M_psi=35.0, X_u=40.0, Y_v=20.0, N_r=6.0, D_u=300.0, D_v=450.0,
                        D_r=60.0)
MODELS = pytest.mark.parametrize("params", [PARAMS, MODIFIED], ids=["falcon", "modified"])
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


def test_default_model_is_the_spec_falcon():
    assert DEFAULT_FALCON == PARAMS
    np.testing.assert_array_equal(PARAMS.inertia, [283.6, 593.2, 29.0])


@MODELS
def test_inverse_dynamics_round_trip_numpy(params):
    """falcon_wrench is the inverse of falcon_accel at any velocity: τ -> ν̇ -> τ and ν̇ -> τ -> ν̇."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        nu, tau, nudot = rng.uniform(-2, 2, 3), rng.uniform(-1000, 1000, 3), rng.uniform(-3, 3, 3)
        accel = falcon_accel(nu, tau, params, NUMPY)
        np.testing.assert_allclose(falcon_wrench(nu, accel, params, NUMPY), tau, rtol=1e-12, atol=1e-9)
        wrench = falcon_wrench(nu, nudot, params, NUMPY)
        np.testing.assert_allclose(falcon_accel(nu, wrench, params, NUMPY), nudot, rtol=1e-12, atol=1e-12)
        # τ = n(ν) holds the velocity: n is exactly the τ-free force the thrusters must cancel
        np.testing.assert_allclose(falcon_accel(nu, hydrodynamic_forces(nu, params, NUMPY), params, NUMPY),
                                   0.0, atol=1e-12)
        # n(ν)·ν = νᵀD(ν)ν ≥ 0: C(ν) is skew-symmetric and does no work
        assert np.dot(hydrodynamic_forces(nu, params, NUMPY), nu) >= 0.0


@MODELS
def test_inverse_dynamics_round_trip_casadi(params):
    nu, tau, nudot = ca.SX.sym("nu", 3), ca.SX.sym("tau", 3), ca.SX.sym("nudot", 3)
    round_trip = ca.Function("rt", [nu, tau], [ca.vertcat(*falcon_wrench(
        [nu[0], nu[1], nu[2]], falcon_accel(nu, tau, params, CASADI), params, CASADI))])
    wrench = ca.Function("w", [nu, nudot], [ca.vertcat(*falcon_wrench(nu, nudot, params, CASADI))])
    # ∂τ/∂ν̇ of the inverse dynamics is M, for every ν
    mass = ca.Function("m", [nu, nudot], [ca.jacobian(wrench(nu, nudot), nudot)])
    np.testing.assert_allclose(np.array(mass([0.3, -0.2, 0.1], [0, 0, 0])), np.diag(params.inertia),
                               rtol=1e-15)
    rng = np.random.default_rng(12)
    for _ in range(50):
        v, t, a = rng.uniform(-2, 2, 3), rng.uniform(-1000, 1000, 3), rng.uniform(-3, 3, 3)
        np.testing.assert_allclose(np.array(round_trip(v, t)).ravel(), t, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(np.array(wrench(v, a)).ravel(), falcon_wrench(v, a, params, NUMPY),
                                   rtol=1e-14, atol=1e-12)


@MODELS
def test_input_matrix_and_its_inverse(params):
    """G(ψ)·G(ψ)⁻¹ = I, and G = ∂η̈/∂τ = R(ψ)·∂ν̇/∂τ of the model (by AD), numpy and CasADi."""
    psi, w = ca.SX.sym("psi"), ca.SX.sym("w", 3)
    nu, tau = ca.SX.sym("nu", 3), ca.SX.sym("tau", 3)
    g_rows = [ca.horzcat(*row) for row in input_matrix(psi, params, CASADI)]
    g_sym = ca.Function("g", [psi], [ca.vertcat(*g_rows)])
    solve_sym = ca.Function("gi", [psi, w], [ca.vertcat(*solve_input_matrix(psi, w, params, CASADI))])
    world_accel = ca.vertcat(*body_to_world_rate(psi, falcon_accel(nu, tau, params, CASADI), CASADI))
    g_ad = ca.Function("g_ad", [psi, nu, tau], [ca.jacobian(world_accel, tau)])
    rng = np.random.default_rng(13)
    for p in np.append(rng.uniform(-2 * np.pi, 2 * np.pi, 30), [0.0, np.pi, -np.pi / 2]):
        g = np.array(input_matrix(p, params, NUMPY), dtype=float)
        g_inv = np.column_stack([solve_input_matrix(p, col, params, NUMPY) for col in np.eye(3)])
        np.testing.assert_allclose(g @ g_inv, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(g_inv @ g, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(np.array(g_sym(p)), g, rtol=1e-15, atol=1e-18)
        w_val = rng.uniform(-5, 5, 3)
        np.testing.assert_allclose(np.array(solve_sym(p, w_val)).ravel(), g_inv @ w_val, rtol=1e-13,
                                   atol=1e-10)
        np.testing.assert_allclose(np.array(g_ad(p, rng.uniform(-1, 1, 3), rng.uniform(-500, 500, 3))), g,
                                   rtol=1e-14, atol=1e-18)


def test_changed_coefficient_changes_every_derived_quantity():
    """One definition: the forward and inverse dynamics and G all read the same FalconParams fields."""
    nu, nudot, psi = [0.4, -0.1, 0.2], [0.1, 0.05, -0.3], 0.7
    for field, value in [("M_x", 300.0), ("M_y", 600.0), ("M_psi", 30.0), ("X_u", 30.0), ("Y_v", 40.0),
                         ("N_r", 4.0), ("D_u", 250.0), ("D_v", 510.0), ("D_r", 80.0)]:
        changed = dataclasses.replace(PARAMS, **{field: value})
        before, after = falcon_wrench(nu, nudot, PARAMS, NUMPY), falcon_wrench(nu, nudot, changed, NUMPY)
        assert not np.allclose(after, before, rtol=1e-9, atol=0), field
        np.testing.assert_allclose(
            falcon_accel(nu, falcon_wrench(nu, nudot, changed, NUMPY), changed, NUMPY), nudot, atol=1e-12
        )
        if field.startswith("M_"):
            assert not np.allclose(np.array(input_matrix(psi, changed, NUMPY), dtype=float),
                                   np.array(input_matrix(psi, PARAMS, NUMPY), dtype=float)), field


# --- the current and model mismatch (issue 11) ------------------------------------------------------

from auv_core.models import (  # noqa: E402
    FALCON_RIGID_BODY_INERTIA,
    falcon_accel_in_current,
    scaled_falcon,
)


def test_no_current_is_the_still_water_model_exactly():
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, tau = rng.uniform(-1, 1, 6), rng.uniform(-500, 500, 3)
        np.testing.assert_array_equal(falcon_rhs(x, tau, PARAMS, NUMPY, current=(0.0, 0.0))[3:],
                                      falcon_rhs(x, tau, PARAMS)[3:])


def test_moving_with_the_water_feels_no_hydrodynamic_force():
    # ν_r = 0: the water exerts nothing; without thrust the ground velocity stays the current (in ENU).
    for psi in (0.0, 0.7, -2.0):
        c, s = np.cos(psi), np.sin(psi)
        vc = np.array([0.15, -0.1])
        nu_c = [c * vc[0] + s * vc[1], -s * vc[0] + c * vc[1], 0.0]
        x = np.array([0.0, 0.0, psi, *nu_c])
        xdot = falcon_rhs(x, np.zeros(3), PARAMS, NUMPY, current=vc)
        np.testing.assert_allclose(xdot[:2], vc, atol=1e-15)
        np.testing.assert_allclose(xdot[3:], 0.0, atol=1e-15)


def test_the_current_model_is_one_formula_for_numpy_and_casadi():
    xs, ts, cs = ca.SX.sym("x", 6), ca.SX.sym("t", 3), ca.SX.sym("c", 2)
    f = ca.Function("f", [xs, ts, cs], [falcon_rhs(xs, ts, PARAMS, CASADI, current=cs)])
    rng = np.random.default_rng(2)
    for _ in range(20):
        x, tau, vc = rng.uniform(-1, 1, 6), rng.uniform(-500, 500, 3), rng.uniform(-0.3, 0.3, 2)
        np.testing.assert_allclose(np.array(f(x, tau, vc)).ravel(), falcon_rhs(x, tau, PARAMS, current=vc),
                                   rtol=1e-13, atol=1e-13)
    nu = [0.3, 0.1, 0.2]
    assert len(falcon_accel_in_current(0.1, nu, [0, 0, 0], [0.1, 0.0], PARAMS, NUMPY)) == 3


def test_scaled_falcon_scales_added_mass_and_damping_only():
    plant = scaled_falcon(PARAMS, added_mass=1.2, damping=0.8)
    for name, rigid in zip(("M_x", "M_y", "M_psi"), FALCON_RIGID_BODY_INERTIA, strict=True):
        assert getattr(plant, name) == pytest.approx(rigid + 1.2 * (getattr(PARAMS, name) - rigid))
    assert plant.M_x == pytest.approx(116.0 + 1.2 * 167.6)
    for name in ("X_u", "Y_v", "N_r", "D_u", "D_v", "D_r"):
        assert getattr(plant, name) == pytest.approx(0.8 * getattr(PARAMS, name))
    assert plant.thrust_matrix == PARAMS.thrust_matrix and plant.thrust_max == PARAMS.thrust_max
    assert scaled_falcon(PARAMS) == PARAMS
    with pytest.raises(ValueError, match="added_mass"):
        scaled_falcon(PARAMS, added_mass=0.0)
    with pytest.raises(ValueError, match="damping"):
        scaled_falcon(PARAMS, damping=1e9)
