"""τ_h (SPEC §7): applied to the model, the sliding dynamics must be ṡ = −k s − W sgn(s).

ṡ is computed independently of ismc.py's algebra: s(x, t, z) is rebuilt here from the reference *pose*
as a function of time and the model's kinematics, and differentiated by CasADi's AD along the
closed-loop vector field (ṡ = ∂s/∂x · f(x, τ_h) + ∂s/∂t + ∂s/∂z · e).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from auv_core.backend import CASADI, NUMPY
from auv_core.ismc import IsmcController, IsmcGains, input_matrix, ismc_wrench, sliding_drift, sliding_surface
from auv_core.models import FalconParams, body_to_world_rate, falcon_rhs
from auv_core.reference import SineReference

PARAMS = FalconParams()
GAINS = IsmcGains()


def _surface_rate_by_chain_rule():
    """CasADi function (x, t, z, τ) -> (s, ṡ) built from the sine pose p_D(t) alone."""
    x = ca.SX.sym("x", 6)
    t = ca.SX.sym("t")
    z = ca.SX.sym("z", 3)
    tau = ca.SX.sym("tau", 3)
    xd, yd = 0.5 * t, ca.sin(0.5 * t)
    psi_d = ca.atan2(ca.jacobian(yd, t), ca.jacobian(xd, t))
    pose_d = ca.vertcat(xd, yd, psi_d)
    e = x[:3] - pose_d
    edot = ca.vertcat(*body_to_world_rate(x[2], [x[3], x[4], x[5]], CASADI)) - ca.jacobian(pose_d, t)
    s = ca.DM(GAINS.c) * e + edot + ca.DM(GAINS.lam) * z
    sdot = ca.jacobian(s, x) @ falcon_rhs(x, tau, PARAMS, CASADI) + ca.jacobian(s, t) + ca.jacobian(s, z) @ e
    return ca.Function("sdot", [x, t, z, tau], [s, sdot])


@pytest.mark.parametrize("boundary_layer", [0.0, 0.05])
def test_tau_h_imposes_sliding_dynamics(boundary_layer):
    gains = IsmcGains(boundary_layer=boundary_layer)
    chain = _surface_rate_by_chain_rule()
    ref = SineReference()
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        t = rng.uniform(0.0, 30.0)
        terms = ref.sample([t]).terms[0]
        x = np.array([
            terms[0] + rng.uniform(-2, 2),
            terms[1] + rng.uniform(-2, 2),
            terms[2] + rng.uniform(-3, 3),  # |e_ψ| < π so the wrap does not act
            rng.uniform(-1, 1),
            rng.uniform(-0.5, 0.5),
            rng.uniform(-0.5, 0.5),
        ])
        z = rng.uniform(-1, 1, 3)
        tau_h = np.array(ismc_wrench(x, terms, z, gains, PARAMS))
        s, sdot = (np.array(v).ravel() for v in chain(x, t, z, tau_h))
        np.testing.assert_allclose(s, sliding_surface(x, terms, z, gains), atol=1e-12)
        sw = np.sign(s) if boundary_layer == 0 else np.tanh(s / boundary_layer)
        imposed = -np.array(gains.k) * s - np.array(gains.W) * sw
        worst = max(worst, np.max(np.abs(sdot - imposed) / (1.0 + np.abs(imposed))))
    assert worst < 1e-10, worst


def test_affine_decomposition_matches_rate_at_any_wrench():
    """ṡ = a + G τ for arbitrary τ (what the contraction constraint relies on)."""
    chain = _surface_rate_by_chain_rule()
    ref = SineReference()
    rng = np.random.default_rng(5)
    for _ in range(50):
        t = rng.uniform(0.0, 20.0)
        terms = ref.sample([t]).terms[0]
        x = terms[[0, 1, 2, 3, 3, 7]] + rng.uniform(-0.5, 0.5, 6)
        z = rng.uniform(-1, 1, 3)
        tau = rng.uniform(-1000, 1000, 3)
        _, sdot = chain(x, t, z, tau)
        a = np.array(sliding_drift(x, terms, z, GAINS, PARAMS))
        g = np.array(input_matrix(x[2], PARAMS, NUMPY), dtype=float)
        np.testing.assert_allclose(np.array(sdot).ravel(), a + g @ tau, rtol=1e-10, atol=1e-10)


def test_lyapunov_decreases_under_tau_h():
    """V̇ = sᵀṡ = −Σ(k s² + W|s|) < 0 away from s = 0."""
    ref = SineReference()
    ctrl = IsmcController()
    x = np.array([0.3, -0.2, 1.0, 0.0, 0.1, 0.0])
    terms = ref.sample([1.0]).terms[0]
    s = ctrl.surface(x, terms)
    g = np.array(input_matrix(x[2], PARAMS, NUMPY), dtype=float)
    a = np.array(sliding_drift(x, terms, ctrl.integral, GAINS, PARAMS))
    vdot = s @ (a + g @ ctrl.wrench(x, terms))
    expected = -np.sum(np.array(GAINS.k) * s**2 + np.array(GAINS.W) * np.abs(s))
    assert vdot < 0
    assert vdot == pytest.approx(expected, rel=1e-10)


def test_integral_state_trapezoid_and_reset():
    ctrl = IsmcController()
    terms = np.zeros(9)
    ctrl.advance(0.0, [1.0, 0, 0, 0, 0, 0], terms)
    assert np.all(ctrl.integral == 0.0)
    ctrl.advance(0.5, [3.0, 0, 0, 0, 0, 0], terms)
    assert ctrl.integral[0] == pytest.approx(1.0)  # ½·0.5·(1 + 3)
    ctrl.reset()
    assert np.all(ctrl.integral == 0.0)


@pytest.mark.parametrize(
    "field,value", [("k", (3.0, -1.0, 2.0)), ("W", (0.1, 0.1)), ("boundary_layer", -1.0)]
)
def test_gain_validation_names_field(field, value):
    with pytest.raises(ValueError, match=field):
        IsmcGains(**{field: value})
