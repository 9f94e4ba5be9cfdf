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
from auv_core.ismc import IsmcController, IsmcGains, evaluate, tracking_errors
from auv_core.models import FalconParams, body_to_world_rate, falcon_rhs, input_matrix
from auv_core.reference import SineReference

PARAMS = FalconParams()
#: Every coefficient changed: τ_h, G and the reference's τ_D must all follow the model they are given.
MODIFIED = FalconParams(M_x=350.0, M_y=520.0, M_psi=35.0, X_u=40.0, Y_v=20.0, N_r=6.0, D_u=300.0, D_v=450.0,
                        D_r=60.0)
GAINS = IsmcGains()


def _surface_rate_by_chain_rule(params=PARAMS):
    """CasADi function (x, t, z, τ) -> (s, ṡ) built from the sine pose p_D(t) and the plant ``params``."""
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
    sdot = ca.jacobian(s, x) @ falcon_rhs(x, tau, params, CASADI) + ca.jacobian(s, t) + ca.jacobian(s, z) @ e
    return ca.Function("sdot", [x, t, z, tau], [s, sdot])


@pytest.mark.parametrize("params", [PARAMS, MODIFIED], ids=["falcon", "modified"])
@pytest.mark.parametrize("boundary_layer", [0.0, 0.05])
def test_tau_h_imposes_sliding_dynamics(boundary_layer, params):
    """τ = τ_h applied to the model τ_h was built with gives ṡ + k s + W sgn(s) = 0 (any coefficients)."""
    gains = IsmcGains(boundary_layer=boundary_layer)
    chain = _surface_rate_by_chain_rule(params)
    ref = SineReference(params=params)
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
        law = evaluate(x, terms, z, gains, params)
        s, sdot = (np.array(v).ravel() for v in chain(x, t, z, np.array(law.tau_h)))
        np.testing.assert_allclose(s, law.s, atol=1e-12)
        sw = np.sign(s) if boundary_layer == 0 else np.tanh(s / boundary_layer)
        imposed = -np.array(gains.k) * s - np.array(gains.W) * sw
        worst = max(worst, np.max(np.abs(sdot - imposed) / (1.0 + np.abs(imposed))))
    assert worst < 1e-10, worst


@pytest.mark.parametrize("params", [PARAMS, MODIFIED], ids=["falcon", "modified"])
def test_affine_decomposition_matches_rate_at_any_wrench(params):
    """ṡ = a + G τ for arbitrary τ (what the contraction constraint relies on), G = ∂ṡ/∂τ by AD."""
    chain = _surface_rate_by_chain_rule(params)
    tau_sym = ca.SX.sym("tau", 3)
    x_sym, t_sym, z_sym = ca.SX.sym("x", 6), ca.SX.sym("t"), ca.SX.sym("z", 3)
    dsdot_dtau = ca.Function("g", [x_sym, t_sym, z_sym, tau_sym],
                             [ca.jacobian(chain(x_sym, t_sym, z_sym, tau_sym)[1], tau_sym)])
    ref = SineReference(params=params)
    rng = np.random.default_rng(5)
    for _ in range(50):
        t = rng.uniform(0.0, 20.0)
        terms = ref.sample([t]).terms[0]
        x = terms[[0, 1, 2, 3, 3, 7]] + rng.uniform(-0.5, 0.5, 6)
        z = rng.uniform(-1, 1, 3)
        tau = rng.uniform(-1000, 1000, 3)
        _, sdot = chain(x, t, z, tau)
        law = evaluate(x, terms, z, GAINS, params)
        g = np.array(law.G, dtype=float)
        np.testing.assert_allclose(np.array(sdot).ravel(), np.array(law.a) + g @ tau, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(g, np.array(dsdot_dtau(x, t, z, tau)), rtol=1e-12, atol=1e-15)


def test_changed_coefficient_changes_the_law_and_its_input_matrix():
    """The law reads the model it is given: no coefficient is cached or typed in ismc."""
    ref = SineReference()
    terms = ref.sample([3.0]).terms[0]
    x = np.array([1.4, 0.9, 0.5, 0.4, 0.1, -0.2])
    z = np.array([0.1, -0.2, 0.05])
    falcon, modified = evaluate(x, terms, z, GAINS, PARAMS), evaluate(x, terms, z, GAINS, MODIFIED)
    np.testing.assert_array_equal(falcon.s, modified.s)  # s is kinematic: the model enters through a, G
    assert np.all(np.abs(np.subtract(falcon.tau_h, modified.tau_h)) > 1e-3)
    assert not np.allclose(falcon.a, modified.a)
    np.testing.assert_allclose(np.array(modified.G, dtype=float),
                               np.array(input_matrix(x[2], MODIFIED, NUMPY), dtype=float), rtol=0)


def test_casadi_evaluation_is_the_numpy_one():
    """The tracker's contraction row (CasADi) and the numeric fallback (numpy) are one formula."""
    xs, ts, zs = ca.SX.sym("x", 6), ca.SX.sym("terms", 9), ca.SX.sym("z", 3)
    law = evaluate(xs, ts, zs, GAINS, MODIFIED, CASADI)
    f = ca.Function("law", [xs, ts, zs], [ca.vertcat(*field) if name != "G" else
                                          ca.vertcat(*[ca.horzcat(*row) for row in field])
                                          for name, field in law._asdict().items()])
    ref = SineReference(params=MODIFIED)
    rng = np.random.default_rng(8)
    for _ in range(20):
        terms = ref.sample([rng.uniform(0, 20)]).terms[0]
        x = terms[[0, 1, 2, 3, 3, 7]] + rng.uniform(-0.5, 0.5, 6)
        x[2] += rng.choice([-2 * np.pi, 0.0, 2 * np.pi])  # the heading error wraps in both evaluators
        z = rng.uniform(-1, 1, 3)
        numeric = evaluate(x, terms, z, GAINS, MODIFIED, NUMPY)
        for name, value in zip(numeric._fields, f(x, terms, z), strict=True):
            np.testing.assert_allclose(np.array(value).reshape(np.shape(getattr(numeric, name))),
                                       np.array(getattr(numeric, name), dtype=float), rtol=1e-12,
                                       atol=1e-12, err_msg=name)
        assert abs(numeric.e[2]) <= np.pi


def test_lyapunov_decreases_under_tau_h():
    """V̇ = sᵀṡ = −Σ(k s² + W|s|) < 0 away from s = 0."""
    ref = SineReference()
    ctrl = IsmcController()
    x = np.array([0.3, -0.2, 1.0, 0.0, 0.1, 0.0])
    law = ctrl.step(1.0, x, ref.sample([1.0]).terms[0])
    s = np.array(law.s)
    vdot = s @ (np.array(law.a) + np.array(law.G, dtype=float) @ np.array(law.tau_h))
    expected = -np.sum(np.array(GAINS.k) * s**2 + np.array(GAINS.W) * np.abs(s))
    assert vdot < 0
    assert vdot == pytest.approx(expected, rel=1e-10)


def test_controller_step_is_advance_then_evaluate():
    """One pass: the integral advanced with this step's e, then the law with the new z (bit for bit)."""
    ref = SineReference()
    one, two = IsmcController(), IsmcController()
    rng = np.random.default_rng(9)
    for k in range(5):
        t = 0.2 * k
        terms = ref.sample([t]).terms[0]
        x = terms[[0, 1, 2, 3, 3, 7]] + rng.uniform(-0.3, 0.3, 6)
        law = one.step(t, x, terms)
        e = two.advance(t, x, terms)
        np.testing.assert_array_equal(e, tracking_errors(x, terms, NUMPY)[0])
        np.testing.assert_array_equal(one.integral, two.integral)
        assert law == evaluate(x, terms, two.integral, GAINS, PARAMS)
    assert np.any(one.integral != 0.0)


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
