"""Vehicle models: planar kinematics (SPEC §1) and the 3-DOF Falcon dynamics (SPEC §5).

This is the only definition of the models in the project. The planner, the tracker, the simulator
and the tests all call these functions; each takes ``ops`` (``backend.NUMPY`` or
``backend.CASADI``) so one formula yields both the numeric plant and the symbolic OCP model.

The Falcon dynamics M ν̇ + n(ν) = τ are written once, as the inertia M (:attr:`FalconParams.inertia`) and
the τ-free forces n(ν) = C(ν)ν + D(ν)ν (:func:`hydrodynamic_forces`). Everything else is derived from
those two: the forward dynamics :func:`falcon_accel` ν̇ = M⁻¹(τ − n(ν)), the inverse dynamics
:func:`falcon_wrench` τ = M ν̇ + n(ν) (the reference feed-forward, SPEC §6), and the world-frame input
matrix :func:`input_matrix` G(ψ) = blockdiag(R(ψ), 1)·M⁻¹ = ∂η̈/∂τ with its inverse
:func:`solve_input_matrix` (the sliding-mode law, SPEC §7, §8). No other module types a coefficient.

Frames (REP-103): world ENU, heading ``psi`` counter-clockwise from +x (east); body FLU, so
surge ``u`` forward, sway ``v`` to port (left), yaw rate ``r`` counter-clockwise.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from .backend import NUMPY, Ops, ops_for
from .validation import require_at_most, require_finite, require_in_range, require_positive

#: Falcon's four horizontal thrusters: tau = B f (SPEC §5), rows surge [N], sway [N], yaw [N m].
FALCON_THRUST_MATRIX = (
    (0.7974, 0.8643, 0.8127, 0.8270),
    (0.6032, 0.5029, -0.5824, -0.5610),
    (0.2945, -0.3302, -0.2847, 0.3505),
)

#: Sane ranges of FalconParams (refused beyond them): inertia M_x, M_y [kg], M_psi [kg m²]; damping
#: coefficients (X_u, Y_v [kg/s], N_r [kg m²/s], D_u, D_v [kg/m], D_r [kg m²]) at most; thrust_max [N]
#: per thruster at most; |B_ij| at most; thrusters (columns of B) at most.
FALCON_INERTIA_RANGE = (1e-3, 1e6)
FALCON_DAMPING_MAX = 1e6
FALCON_THRUST_MAX_N = 1e6
FALCON_THRUST_MATRIX_MAX = 100.0
FALCON_MAX_THRUSTERS = 64


@dataclass(frozen=True)
class FalconParams:
    """Falcon AUV hydrodynamic parameters (SPEC §5), SI units.

    Inertia terms include added mass: ``M_x = m - X_u̇`` [kg], ``M_y = m - Y_v̇`` [kg],
    ``M_psi = I_z - N_ṙ`` [kg m²]. Linear drag ``X_u, Y_v`` [kg/s], ``N_r`` [kg m²/s];
    quadratic drag ``D_u, D_v`` [kg/m], ``D_r`` [kg m²].
    """

    M_x: float = 283.6
    M_y: float = 593.2
    M_psi: float = 29.0
    X_u: float = 26.9
    Y_v: float = 35.8
    N_r: float = 3.5
    D_u: float = 241.3
    D_v: float = 503.8
    D_r: float = 76.9
    thrust_matrix: tuple[tuple[float, ...], ...] = field(default=FALCON_THRUST_MATRIX)
    thrust_max: float = 500.0  # N, per thruster

    def __post_init__(self) -> None:
        # Sane ranges, so a typo (1e300, 1e-300) is refused here instead of poisoning the plant.
        for name in ("M_x", "M_y", "M_psi"):
            require_in_range(f"FalconParams.{name}", getattr(self, name), *FALCON_INERTIA_RANGE)
        require_positive("FalconParams.thrust_max", self.thrust_max, maximum=FALCON_THRUST_MAX_N)
        for name in ("X_u", "Y_v", "N_r", "D_u", "D_v", "D_r"):
            value = getattr(self, name)
            require_finite(f"FalconParams.{name}", value)
            if value < 0:
                raise ValueError(f"FalconParams.{name} must be >= 0 (damping), got {value!r}")
            require_at_most(f"FalconParams.{name}", float(value), FALCON_DAMPING_MAX)
        try:
            b = np.asarray(self.thrust_matrix, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ValueError("FalconParams.thrust_matrix must be a 3 x n matrix of numbers") from None
        shape_ok = b.ndim == 2 and b.shape[0] == 3 and 3 <= b.shape[1] <= FALCON_MAX_THRUSTERS
        if not shape_ok or not np.all(np.isfinite(b)):
            raise ValueError(
                f"FalconParams.thrust_matrix must be a finite 3 x n matrix, 3 <= n <= "
                f"{FALCON_MAX_THRUSTERS}, got shape {b.shape}"
            )
        if np.max(np.abs(b)) > FALCON_THRUST_MATRIX_MAX:
            raise ValueError(
                f"FalconParams.thrust_matrix entries must be within ±{FALCON_THRUST_MATRIX_MAX:g} (force "
                f"fractions; lever arms [m] in the yaw row), got {np.max(np.abs(b)):g}")
        if np.linalg.matrix_rank(b) < 3:
            raise ValueError("FalconParams.thrust_matrix must have rank 3 (all three axes actuated)")

    @property
    def inertia(self) -> np.ndarray:
        """diag(M) as a vector (M_x [kg], M_y [kg], M_psi [kg m²]), added mass included."""
        return np.array(self._inertia)

    @property
    def _inertia(self) -> tuple[float, float, float]:
        # Python floats, not a numpy array: a numpy scalar times a CasADi SX does not give an SX.
        return (self.M_x, self.M_y, self.M_psi)

    @functools.cached_property
    def thrust_array(self) -> np.ndarray:
        """B as a read-only (3, n) float array (built once: the plant allocates every step)."""
        b = np.asarray(self.thrust_matrix, dtype=float)
        b.setflags(write=False)
        return b

    @functools.cached_property
    def thrust_pinv(self) -> np.ndarray:
        """B⁺ (n, 3), read-only: the same SVD every call would compute, computed once."""
        pinv: np.ndarray = np.linalg.pinv(self.thrust_array)
        pinv.setflags(write=False)
        return pinv


#: The Falcon of SPEC §5: the one default model object of every component.
DEFAULT_FALCON = FalconParams()


def unicycle_rhs(p: Any, u: Any, ops: Ops | None = None) -> Any:
    """Planner kinematics (SPEC §1): ṗ for p = (x, y, psi) [m, m, rad], u = (v, omega) [m/s, rad/s]."""
    ops = ops or ops_for(p)
    psi = p[2]
    v, omega = u[0], u[1]
    return ops.stack([v * ops.cos(psi), v * ops.sin(psi), omega + 0 * psi])


def body_to_world_rate(psi: Any, nu: Any, ops: Ops) -> list[Any]:
    """η̇ = R(psi) ν: body velocities (u, v, r) [FLU] -> world rates (ẋ, ẏ, ψ̇) [ENU]."""
    c, s = ops.cos(psi), ops.sin(psi)
    u, v, r = nu[0], nu[1], nu[2]
    return [u * c - v * s, u * s + v * c, r + 0 * psi]


def world_to_body_rate(psi: Any, w: Any, ops: Ops) -> list[Any]:
    """R(psi)ᵀ w: a world-frame [ENU] rate (or acceleration) triple expressed in the body frame [FLU]."""
    c, s = ops.cos(psi), ops.sin(psi)
    return [c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2]]


def _force_terms(nu: Any, params: FalconParams, ops: Ops) -> tuple[tuple[Any, Any, Any], ...]:
    """Per axis (surge [N], sway [N], yaw [N m]): the three τ-free terms of SPEC §5 that make up n(ν),
    (Coriolis-centripetal C(ν)ν incl. added mass, linear damping, quadratic damping).

    Kept as separate terms, summed left to right by both directions of the dynamics, so the inverse
    dynamics of a reference rounds exactly like the closed-form SPEC §6 expressions."""
    p = params
    u, v, r = nu[0], nu[1], nu[2]
    return (
        (-p.M_y * v * r, p.X_u * u, p.D_u * u * ops.abs(u)),
        (p.M_x * u * r, p.Y_v * v, p.D_v * v * ops.abs(v)),
        ((p.M_y - p.M_x) * u * v, p.N_r * r, p.D_r * r * ops.abs(r)),
    )


def hydrodynamic_forces(nu: Any, params: FalconParams, ops: Ops) -> list[Any]:
    """n(ν) = C(ν)ν + D(ν)ν (SPEC §5), list of three [N, N, N m] for ν = (u, v, r) [FLU, m/s, rad/s].

    C(ν) = [[0, 0, −M_y v], [0, 0, M_x u], [M_y v, −M_x u, 0]], D(ν) = diag(X_u + D_u|u|, Y_v + D_v|v|,
    N_r + D_r|r|): the forces the water exerts, with the sign they take on the left of M ν̇ + n(ν) = τ.
    """
    return [coriolis + linear + quadratic for coriolis, linear, quadratic in _force_terms(nu, params, ops)]


def falcon_accel(nu: Any, tau: Any, params: FalconParams, ops: Ops) -> list[Any]:
    """Forward dynamics ν̇ = M⁻¹ (τ − n(ν)) [m/s², m/s², rad/s²] for ν = (u, v, r), τ = (τ_u, τ_v, τ_r)
    [N, N, N m], body frame FLU, as a list of three."""
    n = hydrodynamic_forces(nu, params, ops)
    return [(tau[i] - n[i]) / m_i for i, m_i in enumerate(params._inertia)]


def falcon_wrench(nu: Any, nudot: Any, params: FalconParams, ops: Ops) -> list[Any]:
    """Inverse dynamics τ = M ν̇ + n(ν) [N, N, N m]: the body wrench that gives acceleration ``nudot``
    (u̇, v̇, ṙ) [m/s², m/s², rad/s²] at velocity ``nu`` (u, v, r), body frame FLU, as a list of three.

    The inverse of :func:`falcon_accel`; at ν_D = (u_D, 0, r_D), ν̇_D = (u̇_D, 0, ṙ_D) it is the reference
    feed-forward τ_D of SPEC §6.
    """
    return [
        m_i * nudot[i] + coriolis + linear + quadratic
        for i, (m_i, (coriolis, linear, quadratic)) in enumerate(
            zip(params._inertia, _force_terms(nu, params, ops), strict=True)
        )
    ]


def input_matrix(psi: Any, params: FalconParams, ops: Ops) -> list[list[Any]]:
    """G(ψ) = blockdiag(R(ψ), 1)·M⁻¹ (3 x 3 nested lists): ∂η̈/∂τ, the world-frame acceleration
    (ẍ, ẏ, ψ̈) [m/s², m/s², rad/s²] per unit body wrench [N, N, N m] (SPEC §8). The τ-free rest of η̈
    is Ṙ(ψ)ν + R(ψ)·falcon_accel(ν, 0)."""
    c, s = ops.cos(psi), ops.sin(psi)
    m_x, m_y, m_psi = params._inertia
    zero = 0.0 * psi  # shaped like psi (numpy batches) and a true zero for CasADi
    return [
        [c / m_x, -s / m_y, zero],
        [s / m_x, c / m_y, zero],
        [zero, zero, 1.0 / m_psi + zero],
    ]


def solve_input_matrix(psi: Any, w: Any, params: FalconParams, ops: Ops) -> list[Any]:
    """τ = G(ψ)⁻¹ w = M·blockdiag(R(ψ)ᵀ, 1)·w [N, N, N m]: the body wrench that adds the world-frame
    acceleration ``w`` (3) [m/s², m/s², rad/s²] (inverse of :func:`input_matrix`), as a list of three."""
    body = world_to_body_rate(psi, w, ops)
    return [m_i * body[i] for i, m_i in enumerate(params._inertia)]


def falcon_accel_in_current(psi: Any, nu: Any, tau: Any, current: Any, params: FalconParams,
                            ops: Ops) -> list[Any]:
    """ν̇ [m/s², m/s², rad/s²] of ν = (u, v, r) (over ground, body FLU) in a current ``current``
    (v_c,x, v_c,y) [m/s] world ENU, constant over the step, at heading ``psi`` [rad].

    Fossen (2011, §10.3): with ν_r = ν − ν_c, ν_c = R(ψ)ᵀ[v_c; 0] the velocity relative to the water,
    M ν̇_r + C(ν_r)ν_r + D(ν_r)ν_r = τ (the rigid-body Coriolis written in the angular rate, so the
    rigid-body terms read the same in ν_r as in ν). A world-constant current turns in the body frame,
    ν̇_c = (r ν_c,v, −r ν_c,u, 0), so ν̇ = M⁻¹(τ − n(ν_r)) + ν̇_c. With v_c = 0 this is :func:`falcon_accel`.
    """
    nu_c = world_to_body_rate(psi, [current[0], current[1], 0.0 * psi], ops)
    r = nu[2]
    accel_r = falcon_accel([nu[0] - nu_c[0], nu[1] - nu_c[1], r], tau, params, ops)
    return [accel_r[0] + r * nu_c[1], accel_r[1] - r * nu_c[0], accel_r[2]]


def falcon_rhs(x: Any, tau: Any, params: FalconParams = DEFAULT_FALCON, ops: Ops | None = None,
               current: Any = None) -> Any:
    """Falcon dynamics (SPEC §5): ẋ for x = (x, y, psi, u, v, r), τ body-frame [N, N, N m].

    ``current`` (v_c,x, v_c,y) [m/s, ENU] or None for still water (the SPEC's model, exactly): the
    hydrodynamic forces then act on the velocity relative to the water (:func:`falcon_accel_in_current`),
    the kinematics stay η̇ = R(ψ)ν over ground."""
    ops = ops or ops_for(x)
    nu = [x[3], x[4], x[5]]
    if current is None:
        accel = falcon_accel(nu, tau, params, ops)
    else:
        accel = falcon_accel_in_current(x[2], nu, tau, current, params, ops)
    return ops.stack(body_to_world_rate(x[2], nu, ops) + accel)


#: The rigid-body part of Falcon's inertia (SPEC §5): m, m [kg], I_z [kg m²]; the rest of
#: :attr:`FalconParams.inertia` is added mass (167.6, 477.2 kg, 15.9 kg m²).
FALCON_RIGID_BODY_INERTIA = (116.0, 116.0, 13.1)
#: Sane range of a model-mismatch scale factor.
SCALE_RANGE = (0.1, 10.0)


def scaled_falcon(params: FalconParams = DEFAULT_FALCON, *, added_mass: float = 1.0, damping: float = 1.0,
                  rigid_body: tuple[float, float, float] = FALCON_RIGID_BODY_INERTIA) -> FalconParams:
    """A plant model that differs from ``params`` (model mismatch): the added-mass part of each inertia
    scaled by ``added_mass`` (M_i = m_i + added_mass·(M_i − m_i), the rigid-body part ``rigid_body``
    (m, m [kg], I_z [kg m²]) kept, as the SPEC gives it separately), all six drag coefficients
    (X_u, Y_v, N_r, D_u, D_v, D_r) by ``damping``. Thrusters unchanged. Factors in [0.1, 10]."""
    a = require_in_range("scaled_falcon added_mass", added_mass, *SCALE_RANGE)
    d = require_in_range("scaled_falcon damping", damping, *SCALE_RANGE)
    inertia = {}
    for name, rigid in zip(("M_x", "M_y", "M_psi"), rigid_body, strict=True):
        total = getattr(params, name)
        if not 0.0 < rigid <= total:
            raise ValueError(f"scaled_falcon: rigid-body part of {name} must be in (0, {total!r}], got "
                             f"{rigid!r}")
        inertia[name] = rigid + a * (total - rigid)
    drag = {name: d * getattr(params, name) for name in ("X_u", "Y_v", "N_r", "D_u", "D_v", "D_r")}
    return replace(params, **inertia, **drag)


def rk4_step(f: Callable[[Any, Any], Any], x: Any, u: Any, dt: float) -> Any:
    """One classical Runge-Kutta step of ẋ = f(x, u) with u held over dt [s]."""
    k1 = f(x, u)
    k2 = f(x + 0.5 * dt * k1, u)
    k3 = f(x + 0.5 * dt * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_integrate(f: Callable[[Any, Any], Any], x: Any, u: Any, dt: float, substeps: int = 1) -> Any:
    """Integrate over dt [s] in ``substeps`` equal RK4 steps (the plant runs finer than control)."""
    h = dt / substeps
    for _ in range(substeps):
        x = rk4_step(f, x, u, h)
    return x


def falcon_step(x: Sequence[float] | np.ndarray, tau: Sequence[float] | np.ndarray, dt: float,
                params: FalconParams = DEFAULT_FALCON, substeps: int = 1) -> np.ndarray:
    """Numeric plant step: state after dt [s] under constant τ, RK4 with ``substeps`` steps."""
    x_next: np.ndarray = rk4_integrate(
        lambda xx, tt: falcon_rhs(xx, tt, params, NUMPY),
        np.asarray(x, dtype=float),
        np.asarray(tau, dtype=float),
        dt,
        substeps,
    )
    return x_next


def allocate_thrust(tau: Sequence[float] | np.ndarray, params: FalconParams = DEFAULT_FALCON) -> np.ndarray:
    """Thruster forces f = B⁺ τ [N], each clipped to ±thrust_max (SPEC §5, §11)."""
    f: npt.NDArray[np.float64] = params.thrust_pinv @ np.asarray(tau, dtype=float)
    return np.clip(f, -params.thrust_max, params.thrust_max)


def thrust_to_wrench(f: Sequence[float] | np.ndarray, params: FalconParams = DEFAULT_FALCON) -> np.ndarray:
    """Body wrench τ = B f [N, N, N m] delivered by thruster forces f [N]."""
    tau: np.ndarray = params.thrust_array @ np.asarray(f, dtype=float)
    return tau


def saturate_through_thrusters(tau: Sequence[float] | np.ndarray,
                               params: FalconParams = DEFAULT_FALCON) -> np.ndarray:
    """The wrench the four thrusters can really deliver when asked for τ."""
    return thrust_to_wrench(allocate_thrust(tau, params), params)


def kinetic_energy(x: Sequence[float] | np.ndarray, params: FalconParams = DEFAULT_FALCON) -> float:
    """½ νᵀ M ν [J]: without thrust, damping must make this non-increasing (C is skew)."""
    nu = np.asarray(x, dtype=float)[3:6]
    return 0.5 * float(nu @ (params.inertia * nu))


__all__ = [
    "DEFAULT_FALCON",
    "FALCON_RIGID_BODY_INERTIA",
    "FALCON_THRUST_MATRIX",
    "FalconParams",
    "allocate_thrust",
    "body_to_world_rate",
    "falcon_accel",
    "falcon_accel_in_current",
    "falcon_rhs",
    "falcon_step",
    "falcon_wrench",
    "hydrodynamic_forces",
    "input_matrix",
    "kinetic_energy",
    "rk4_integrate",
    "rk4_step",
    "saturate_through_thrusters",
    "scaled_falcon",
    "solve_input_matrix",
    "thrust_to_wrench",
    "unicycle_rhs",
    "world_to_body_rate",
]
