"""The condensed roll-out (auv_core.condensing): the tracker's residual Jacobians, stage by stage, equal
CasADi's own derivative of the same roll-out; on a linear model, the closed form."""

import casadi as ca
import numpy as np
import pytest

from auv_core.condensing import Block, condensed_residuals, stage_function
from auv_core.tracker import LmpcTracker, TrackerParams

CONFIGS = {
    "paper OCP, R_Δ": {},
    "thruster lag": {"thruster_time_constant": 0.15},
    "split, observer": {"rti_split": True, "disturbance_estimation": True},
    "split, observer, lag, no R_Δ": {"rti_split": True, "disturbance_estimation": True,
                                     "thruster_time_constant": 0.15, "input_rate_weights": (0.0, 0.0, 0.0)},
}


def _discrete(rhs, x, f, _dt):
    """A model that is its own discrete step: x⁺ = rhs(x, f)."""
    return rhs(x, f)


def _error(x, ref):
    return x - ref


def _derivatives(function: ca.Function, wrt_par: list[int]):
    """(residual, Jacobian in u, Jacobian in the entries ``wrt_par`` of the parameters) by CasADi's AD
    of ``function``'s own residual output."""
    u, par = ca.MX.sym("u", function.nnz_in(0)), ca.MX.sym("par", function.nnz_in(1))
    res = function(u, par)[0]
    return ca.Function("ad", [u, par], [res, ca.jacobian(res, u), ca.jacobian(res, par)[:, wrt_par]])


@pytest.mark.parametrize("settings", CONFIGS.values(), ids=CONFIGS.keys())
def test_the_step_data_jacobians_are_the_derivative_of_its_residual(settings):
    tracker = LmpcTracker(TrackerParams(compile=False, **settings))
    n = tracker.params.horizon
    # x0 leads the parameters, d̂ follows ρ (tracker._parameter_vector)
    dist = list(range(19 + 8 * n, 22 + 8 * n)) if settings.get("disturbance_estimation") else []
    fb = list(range(6)) + dist
    rng = np.random.default_rng(3)
    functions = [tracker._step_data.function] + ([tracker._prep_data.function] if settings.get("rti_split")
                                                  else [])
    for _ in range(3):
        u = rng.uniform(-1.0, 1.0, functions[0].nnz_in(0))
        par = rng.normal(0.0, 0.5, functions[0].nnz_in(1))
        for function in functions:
            out = [np.array(o) for o in function(u, par)]
            res, jac_u, jac_fb = (np.array(o) for o in _derivatives(function, fb)(u, par))
            assert np.array_equal(out[0], res)
            np.testing.assert_allclose(out[1], jac_u, rtol=1e-12, atol=1e-12 * np.abs(jac_u).max())
            if function.name() == "lmpc_prep_data":
                np.testing.assert_allclose(out[2], jac_fb, rtol=1e-12, atol=1e-12 * np.abs(jac_fb).max())


def test_a_linear_model_gets_its_closed_form_jacobians():
    """x⁺ = A x + B f with f_i = Σ_j c_ij u_j + d: ∂x_k/∂u_j = Σ_i A^(k−1−i) B c_ij, ∂x_k/∂x_0 = A^k,
    ∂x_k/∂d = Σ_{i<k} A^(k−1−i) B; the residuals w ⊙ (x_k − x_D,k)."""
    rng = np.random.default_rng(7)
    a_mat, b_mat = np.eye(6) + 0.1 * rng.normal(size=(6, 6)), rng.normal(size=(6, 3))
    w = rng.uniform(0.5, 2.0, 6)
    steps, n_u = 4, 5
    coeff = np.tril(rng.uniform(0.2, 1.0, (steps, n_u)))  # f_i depends on u_0..u_i, as behind a lag
    stage = stage_function(lambda x, f: ca.DM(a_mat) @ x + ca.DM(b_mat) @ f, _discrete, 0.1, w, _error)
    u, x0, d = ca.MX.sym("u", 3 * n_u), ca.MX.sym("x0", 6), ca.MX.sym("d", 3)
    refs = [ca.MX.sym(f"ref{k}", 6) for k in range(steps)]
    forces = [sum(coeff[i, j] * u[3 * j:3 * j + 3] for j in range(n_u)) + d for i in range(steps)]
    u_blocks = [Block(3, None, [np.full(3, coeff[i, j]) if coeff[i, j] else None for i in range(steps)])
                for j in range(n_u)]
    groups = [u_blocks, [Block(6, np.eye(6), [None] * steps)], [Block(3, None, [np.ones(3)] * steps)]]
    res, (jac_u, jac_x0, jac_d) = condensed_residuals(stage, x0, forces, refs, groups)
    values = [rng.normal(size=3 * n_u), rng.normal(size=6), rng.normal(size=3)]
    ref_values = [rng.normal(size=6) for _ in range(steps)]
    got = [np.array(o) for o in ca.Function("f", [u, x0, d, *refs], [res, jac_u, jac_x0, jac_d])(
        *values, *ref_values)]

    power = [np.linalg.matrix_power(a_mat, k) for k in range(steps + 1)]
    f_val = [sum(coeff[i, j] * values[0][3 * j:3 * j + 3] for j in range(n_u)) + values[2]
             for i in range(steps)]
    x, want_res = values[1], []
    for i in range(steps):
        x = a_mat @ x + b_mat @ f_val[i]
        want_res.append(w * (x - ref_values[i]))
    want_u = np.vstack([np.hstack([w[:, None] * sum(power[k - 1 - i] @ b_mat * coeff[i, j] for i in range(k))
                                   for j in range(n_u)]) for k in range(1, steps + 1)])
    want_x0 = np.vstack([w[:, None] * power[k] for k in range(1, steps + 1)])
    want_d = np.vstack([w[:, None] * sum(power[k - 1 - i] @ b_mat for i in range(k))
                        for k in range(1, steps + 1)])
    np.testing.assert_allclose(got[0].ravel(), np.concatenate(want_res), rtol=1e-12, atol=1e-12)
    for have, want in zip(got[1:], (want_u, want_x0, want_d), strict=True):
        np.testing.assert_allclose(have, want, rtol=1e-12, atol=1e-12)


def test_a_forced_block_of_another_size_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="Block.size: .* 3 entries, got 6"):
        Block(6, None, [np.ones(3)])


def test_mismatched_references_are_refused_with_their_counts():
    stage = stage_function(lambda x, f: x, _discrete, 0.1, np.ones(6), _error)
    with pytest.raises(ValueError, match="2 forces but 1 references"):
        condensed_residuals(stage, ca.MX.sym("x0", 6), [ca.MX.sym("f", 3)] * 2, [ca.MX.sym("r", 6)], [])
