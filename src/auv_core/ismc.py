"""Integral sliding-mode law τ_h (SPEC §7) and the affine sliding dynamics the LMPC constrains (SPEC §8).

Errors e = (x − x_D, y − y_D, wrap(ψ − ψ_D)) in the world frame ENU [m, m, rad]; surfaces
s_i = c_i e_i + ė_i + λ_i z_i with z = ∫₀ᵗ e (the integral state). Differentiating once more and
substituting the Falcon dynamics (one definition, :mod:`auv_core.models`) gives an expression affine in
the body wrench τ = (τ_u [N], τ_v [N], τ_r [N m]):

    ṡ = a(x, ref, z) + G(ψ) τ,      G(ψ) = blockdiag(R(ψ), 1)·M⁻¹   (models.input_matrix)

τ_h solves G τ_h = −k s − W sgn(s) − a (models.solve_input_matrix: τ_h = M·blockdiag(R(ψ)ᵀ, 1)·(…)), so
the closed loop obeys ṡ = −k s − W sgn(s), and with V = ½‖s‖², V̇ = −Σ (k_i s_i² + W_i |s_i|) ≤ 0.
Writing it through (a, G) instead of the paper's expanded A, B is the same algebra (SPEC §7 block) with
the model factored out: this module holds no model coefficient.

:func:`evaluate` is the one pass through the law — e and ė once, then s, a, G and τ_h — consumed alike by
the tracker's CasADi contraction row, its numeric τ_h rollout, :class:`IsmcController` and the
saturated-τ_h controller of :mod:`auv_core.tracking_loop`. Functions take ``ops`` (numpy or CasADi) like
the model. Reference terms come in the order of :data:`auv_core.reference.REFERENCE_TERMS`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from .backend import NUMPY, Ops, ops_for
from .geometry import wrap_angle
from .models import (
    DEFAULT_FALCON,
    FalconParams,
    body_to_world_rate,
    falcon_accel,
    input_matrix,
    solve_input_matrix,
)
from .validation import require_non_negative, require_vector


@dataclass(frozen=True)
class IsmcGains:
    """Gains of τ_h (SPEC §7 defaults). All positive 3-vectors, one entry per axis (x, y, ψ).

    ``c`` [1/s] surface slope, ``k`` [1/s] proportional reaching rate, ``W`` switching gain
    [m/s², m/s², rad/s²], ``lam`` [1/s²] integral weight. ``boundary_layer`` φ: 0 means the exact sign
    function; φ > 0 replaces sgn(s) by tanh(s/φ) (less chattering, s converges to a band of width ~φ).
    """

    c: tuple[float, float, float] = (6.0, 6.0, 6.0)
    k: tuple[float, float, float] = (3.0, 2.0, 2.0)
    W: tuple[float, float, float] = (0.1, 0.1, 0.1)
    lam: tuple[float, float, float] = (1.0, 3.0, 0.4)
    boundary_layer: float = 0.0

    def __post_init__(self) -> None:
        for name in ("c", "k", "W", "lam"):
            object.__setattr__(
                self, name, require_vector(f"IsmcGains.{name}", getattr(self, name), 3, positive=True)
            )
        object.__setattr__(
            self, "boundary_layer", require_non_negative("IsmcGains.boundary_layer", self.boundary_layer)
        )


class IsmcTerms(NamedTuple):
    """One evaluation of the law at a state (SPEC §7, §8): every entry a list of three (G: 3 x 3), numbers
    or CasADi expressions like the state.

    ``e`` pose error [m, m, rad] and ``edot`` its rate [m/s, m/s, rad/s], world frame ENU, heading
    wrapped; ``s`` the surfaces [m/s, m/s, rad/s]; ``a`` the τ-free part of ṡ and ``G`` = ∂ṡ/∂τ, so
    ṡ = a + G τ [m/s², m/s², rad/s²]; ``tau_h`` the unsaturated law [N, N, N m], body frame FLU.
    """

    e: list[Any]
    edot: list[Any]
    s: list[Any]
    a: list[Any]
    G: list[list[Any]]
    tau_h: list[Any]


def switching(s_i: Any, boundary_layer: float, ops: Ops) -> Any:
    """sgn(s_i), or tanh(s_i/φ) inside a boundary layer φ > 0 (SPEC §7)."""
    if boundary_layer > 0.0:
        return np.tanh(s_i / boundary_layer) if ops is NUMPY else ca.tanh(s_i / boundary_layer)
    return np.sign(s_i) if ops is NUMPY else ca.sign(s_i)


def tracking_errors(x: Any, terms: Any, ops: Ops) -> tuple[list[Any], list[Any]]:
    """(e, ė) as lists of three: world-frame pose error [m, m, rad] and its rate (SPEC §7).

    ė = R(ψ)ν − (ẋ_D, ẏ_D, r_D), i.e. ė_x = u c − v s − ẋ_D, ė_y = u s + v c − ẏ_D, ė_ψ = r − r_D
    (taking ψ̇_D = r_D). The heading error is wrapped (atan2 form under CasADi, derivative exactly 1).
    """
    rate = body_to_world_rate(x[2], [x[3], x[4], x[5]], ops)
    edot = [rate[0] - terms[3], rate[1] - terms[4], rate[2] - terms[7]]
    return pose_error(x, terms, ops), edot


def pose_error(x: Any, terms: Any, ops: Ops) -> list[Any]:
    """e = (x − x_D, y − y_D, wrap(ψ − ψ_D)) [m, m, rad], world frame ENU: the pose part of
    :func:`tracking_errors` (all the integral state needs)."""
    return [x[0] - terms[0], x[1] - terms[1], wrap_angle(x[2] - terms[2], ops)]


def evaluate(x: Any, terms: Any, integral: Any, gains: IsmcGains, params: FalconParams,
             ops: Ops | None = None, *, errors: tuple[list[Any], list[Any]] | None = None,
             disturbance: Any = None) -> IsmcTerms:
    """The law at state x (6) [world ENU pose, body FLU velocities], reference ``terms`` (9) and integral
    state z = ``integral`` (3) [m s, m s, rad s], in the order of SPEC §7 (see :class:`IsmcTerms`).

    ``errors``: (e, ė) from :func:`tracking_errors` at the same (x, terms), when the caller needed e
    already (the integral is advanced with this step's e before s is formed); otherwise computed here.
    ``disturbance``: an estimated lumped body wrench d̂ (3) [N, N, N m, FLU] acting beside τ
    (:mod:`auv_core.disturbance`), or None (the SPEC's law): the drift becomes a + G d̂ (the model's
    acceleration at τ = d̂), so τ_h compensates d̂ and the contraction row sees it (docs/TRACKING.md).
    """
    ops = ops or ops_for(x)
    e, edot = errors if errors is not None else tracking_errors(x, terms, ops)
    psi, u, v, r = x[2], x[3], x[4], x[5]
    s = [gains.c[i] * e[i] + edot[i] + gains.lam[i] * integral[i] for i in range(3)]
    # a = c ė + ë|_{τ=0} + λ e, with ë = Ṙ(ψ)ν + R(ψ)ν̇ − η̈_D and ν̇ the model's acceleration at τ = 0
    # (at τ = d̂ with a disturbance estimate: ν̇ = M⁻¹(τ + d̂ − n(ν)), so a grows by G d̂)
    # (the τ part of ë is G τ): ë_x = u̇ c − u r s − v̇ s − v r c − ẍ_D, ë_y = u̇ s + u r c + v̇ c − v r s − ÿ_D,
    # ë_ψ = ṙ − ṙ_D. Written in components, in this order, so the numbers match the paper's expansion.
    c, sn = ops.cos(psi), ops.sin(psi)
    drift_wrench = [0.0, 0.0, 0.0] if disturbance is None else [disturbance[i] for i in range(3)]
    du0, dv0, dr0 = falcon_accel([u, v, r], drift_wrench, params, ops)
    eddot = [
        du0 * c - u * r * sn - dv0 * sn - v * r * c - terms[5],
        du0 * sn + u * r * c + dv0 * c - v * r * sn - terms[6],
        dr0 - terms[8],
    ]
    a = [gains.c[i] * edot[i] + eddot[i] + gains.lam[i] * e[i] for i in range(3)]
    # τ_h: G τ_h = −k s − W sgn(s) − a, the imposed sliding dynamics minus the drift.
    imposed = [
        -gains.k[i] * s[i] - gains.W[i] * switching(s[i], gains.boundary_layer, ops) - a[i] for i in range(3)
    ]
    return IsmcTerms(e=e, edot=edot, s=s, a=a, G=input_matrix(psi, params, ops),
                     tau_h=solve_input_matrix(psi, imposed, params, ops))


class IsmcController:
    """τ_h with its integral state z = ∫e (SPEC §7), for numeric use (plant loop, tracker).

    Call :meth:`step` (or, when the law is evaluated elsewhere, :meth:`advance`) once per control step
    with the step's time t [s] and measured state; the integral is accumulated by the trapezoidal rule
    between successive calls (z = 0 at the first call).
    """

    def __init__(self, gains: IsmcGains | None = None, params: FalconParams = DEFAULT_FALCON) -> None:
        self.gains = gains or IsmcGains()
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget the integral (a new reference starts with z = 0)."""
        self.integral = np.zeros(3)
        self._last_time: float | None = None
        self._last_error: np.ndarray | None = None

    def advance(self, t: float, x: Sequence[float] | np.ndarray,
                terms: Sequence[float] | np.ndarray) -> np.ndarray:
        """Update z to time t [s] with the error at (x, terms); return the error e (3,).

        For a caller that evaluates the law elsewhere (the tracker's compiled OCP data)."""
        e = np.array(pose_error(np.asarray(x, dtype=float), terms, NUMPY), dtype=float)
        self._accumulate(t, e)
        return e

    def step(self, t: float, x: Sequence[float] | np.ndarray,
             terms: Sequence[float] | np.ndarray) -> IsmcTerms:
        """Advance z to time t [s] with the error at state x (6,), then evaluate the law there with the
        new z: e and ė computed once. ``tau_h`` is unsaturated."""
        x = np.asarray(x, dtype=float)
        errors = tracking_errors(x, terms, NUMPY)
        self._accumulate(t, np.array(errors[0], dtype=float))
        return evaluate(x, terms, self.integral, self.gains, self.params, NUMPY, errors=errors)

    def _accumulate(self, t: float, e: np.ndarray) -> None:
        """Trapezoidal z += ½ dt (e + e_last) since the previous call (none at the first call)."""
        if self._last_time is not None:
            dt = t - self._last_time
            if dt > 0.0:
                self.integral = self.integral + 0.5 * dt * (e + self._last_error)
        self._last_time, self._last_error = float(t), e


__all__ = [
    "IsmcController",
    "IsmcGains",
    "IsmcTerms",
    "evaluate",
    "pose_error",
    "switching",
    "tracking_errors",
]
