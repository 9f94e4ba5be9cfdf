"""Integral sliding-mode law τ_h (SPEC §7) and the affine sliding dynamics the LMPC constrains (SPEC §8).

Errors e = (x − x_D, y − y_D, wrap(ψ − ψ_D)) in the world frame ENU [m, m, rad]; surfaces
s_i = c_i e_i + ė_i + λ_i z_i with z = ∫₀ᵗ e (the integral state). Differentiating once more and
substituting the Falcon dynamics (one definition, :mod:`auv_core.models`) gives an expression affine in
the body wrench τ = (τ_u [N], τ_v [N], τ_r [N m]):

    ṡ = a(x, ref, z) + G(ψ) τ,      G = [[c/M_x, −s/M_y, 0], [s/M_x, c/M_y, 0], [0, 0, 1/M_ψ]]

τ_h solves G τ_h = −k s − W sgn(s) − a, so the closed loop obeys ṡ = −k s − W sgn(s), and with
V = ½‖s‖², V̇ = −Σ (k_i s_i² + W_i |s_i|) ≤ 0. Writing it through (a, G) instead of the paper's
expanded A, B is the same algebra (SPEC §7 block) with the model factored out.

Functions take ``ops`` (numpy or CasADi) like the model, so the tracker's OCP and the numeric law are
one formula. Reference terms come in the order of :data:`auv_core.reference.REFERENCE_TERMS`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .backend import NUMPY, Ops, ops_for
from .geometry import wrap_angle
from .models import FalconParams, falcon_accel
from .reference import DEFAULT_FALCON
from .validation import require_non_negative, require_vector


@dataclass(frozen=True)
class IsmcGains:
    """Gains of τ_h (SPEC §7 defaults). All positive 3-vectors, one entry per axis (x, y, ψ).

    ``c`` [1/s] surface slope, ``k`` [1/s] proportional reaching rate, ``W`` switching gain
    [m/s², m/s², rad/s²], ``lam`` [1/s²] integral weight. ``boundary_layer`` φ: 0 means the exact sign
    function; φ > 0 replaces sgn(s) by tanh(s/φ) (less chattering, s converges to a band of width ~φ).
    """

    c: tuple = (6.0, 6.0, 6.0)
    k: tuple = (3.0, 2.0, 2.0)
    W: tuple = (0.1, 0.1, 0.1)
    lam: tuple = (1.0, 3.0, 0.4)
    boundary_layer: float = 0.0

    def __post_init__(self):
        for name in ("c", "k", "W", "lam"):
            object.__setattr__(
                self, name, require_vector(f"IsmcGains.{name}", getattr(self, name), 3, positive=True)
            )
        object.__setattr__(
            self, "boundary_layer", require_non_negative("IsmcGains.boundary_layer", self.boundary_layer)
        )


def _wrap(angle, ops: Ops):
    """Heading difference wrapped to (−π, π]; atan2 form for CasADi (its derivative is exactly 1)."""
    if ops is NUMPY:
        return wrap_angle(angle)
    return ca.atan2(ca.sin(angle), ca.cos(angle))


def switching(s_i, boundary_layer: float, ops: Ops):
    """sgn(s_i), or tanh(s_i/φ) inside a boundary layer φ > 0 (SPEC §7)."""
    if boundary_layer > 0.0:
        return np.tanh(s_i / boundary_layer) if ops is NUMPY else ca.tanh(s_i / boundary_layer)
    return np.sign(s_i) if ops is NUMPY else ca.sign(s_i)


def tracking_errors(x, terms, ops: Ops):
    """(e, ė) as lists of three: world-frame pose error and its rate (SPEC §7).

    ė_x = u c − v s − ẋ_D, ė_y = u s + v c − ẏ_D, ė_ψ = r − r_D (taking ψ̇_D = r_D).
    """
    psi, u, v, r = x[2], x[3], x[4], x[5]
    c, s = ops.cos(psi), ops.sin(psi)
    e = [x[0] - terms[0], x[1] - terms[1], _wrap(psi - terms[2], ops)]
    edot = [u * c - v * s - terms[3], u * s + v * c - terms[4], r - terms[7]]
    return e, edot


def sliding_surface(x, terms, integral, gains: IsmcGains, ops: Ops | None = None):
    """s = c e + ė + λ ∫e as a list of three [m/s, m/s, rad/s] (SPEC §7)."""
    ops = ops or ops_for(x)
    e, edot = tracking_errors(x, terms, ops)
    return [gains.c[i] * e[i] + edot[i] + gains.lam[i] * integral[i] for i in range(3)]


def input_matrix(psi, params: FalconParams, ops: Ops):
    """G(ψ) (3 x 3 nested lists): ∂ṡ/∂τ (SPEC §8)."""
    c, s = ops.cos(psi), ops.sin(psi)
    return [
        [c / params.M_x, -s / params.M_y, 0.0 * psi],
        [s / params.M_x, c / params.M_y, 0.0 * psi],
        [0.0 * psi, 0.0 * psi, 1.0 / params.M_psi + 0.0 * psi],
    ]


def sliding_drift(x, terms, integral, gains: IsmcGains, params: FalconParams, ops: Ops | None = None):
    """a, the τ-free part of ṡ (list of three), so ṡ = a + G(ψ) τ (SPEC §8, §11).

    ṡ = c ė + ë + λ e; ë_x = u̇ c − u r s − v̇ s − v r c − ẍ_D and ë_y = u̇ s + u r c + v̇ c − v r s − ÿ_D,
    ë_ψ = ṙ − ṙ_D, with (u̇, v̇, ṙ) the model's acceleration at τ = 0 (the τ part is G τ).
    """
    ops = ops or ops_for(x)
    psi, u, v, r = x[2], x[3], x[4], x[5]
    c, s = ops.cos(psi), ops.sin(psi)
    e, edot = tracking_errors(x, terms, ops)
    du0, dv0, dr0 = falcon_accel([u, v, r], [0.0, 0.0, 0.0], params, ops)
    eddot = [
        du0 * c - u * r * s - dv0 * s - v * r * c - terms[5],
        du0 * s + u * r * c + dv0 * c - v * r * s - terms[6],
        dr0 - terms[8],
    ]
    return [gains.c[i] * edot[i] + eddot[i] + gains.lam[i] * e[i] for i in range(3)]


def ismc_wrench(x, terms, integral, gains: IsmcGains, params: FalconParams, ops: Ops | None = None):
    """τ_h (list of three) [N, N, N m]: G τ_h = −k s − W sgn(s) − a (SPEC §7).

    G⁻¹ = diag(M) · blockdiag(R(ψ)ᵀ, 1), so τ_uh = M_x (c A + s B), τ_vh = M_y (−s A + c B) with
    A, B the x, y rows of the right-hand side — the SPEC §7 expressions.
    """
    ops = ops or ops_for(x)
    s_val = sliding_surface(x, terms, integral, gains, ops)
    a = sliding_drift(x, terms, integral, gains, params, ops)
    rhs = [
        -gains.k[i] * s_val[i] - gains.W[i] * switching(s_val[i], gains.boundary_layer, ops) - a[i]
        for i in range(3)
    ]
    c, s = ops.cos(x[2]), ops.sin(x[2])
    return [
        params.M_x * (c * rhs[0] + s * rhs[1]),
        params.M_y * (-s * rhs[0] + c * rhs[1]),
        params.M_psi * rhs[2],
    ]


def lyapunov(s_val) -> float:
    """V = ½ ‖s‖² (SPEC §7)."""
    return 0.5 * sum(si * si for si in s_val)


class IsmcController:
    """τ_h with its integral state z = ∫e (SPEC §7), for numeric use (plant loop, tracker fallback).

    Call :meth:`advance` once per control step with the step's time t [s] and measured state; the
    integral is accumulated by the trapezoidal rule between successive calls (z = 0 at the first call).
    """

    def __init__(self, gains: IsmcGains | None = None, params: FalconParams = DEFAULT_FALCON):
        self.gains = gains or IsmcGains()
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget the integral (a new reference starts with z = 0)."""
        self.integral = np.zeros(3)
        self._last_time: float | None = None
        self._last_error: np.ndarray | None = None

    def advance(self, t: float, x, terms) -> np.ndarray:
        """Update z to time t [s] with the error at (x, terms); return the error e (3,)."""
        e = np.array(tracking_errors(np.asarray(x, dtype=float), terms, NUMPY)[0], dtype=float)
        if self._last_time is not None:
            dt = t - self._last_time
            if dt > 0.0:
                self.integral = self.integral + 0.5 * dt * (e + self._last_error)
        self._last_time, self._last_error = float(t), e
        return e

    def wrench(self, x, terms) -> np.ndarray:
        """τ_h (3,) at state x with the current integral (no saturation)."""
        return np.array(ismc_wrench(np.asarray(x, dtype=float), terms, self.integral, self.gains, self.params,
                                    NUMPY), dtype=float)

    def surface(self, x, terms) -> np.ndarray:
        """s (3,) at state x with the current integral."""
        return np.array(sliding_surface(np.asarray(x, dtype=float), terms, self.integral, self.gains, NUMPY),
                        dtype=float)


__all__ = [
    "IsmcController",
    "IsmcGains",
    "input_matrix",
    "ismc_wrench",
    "lyapunov",
    "sliding_drift",
    "sliding_surface",
    "switching",
    "tracking_errors",
]
