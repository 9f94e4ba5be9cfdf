"""Constrained thruster allocation: per-thruster forces f [N] for a body wrench τ (surge [N], sway [N],
yaw [N m], FLU), as small QPs solved by daqp through CasADi (docs/INTEGRATION.md, "Thruster output").

For a 3 × n thrust matrix B (τ = B f, n ≥ 3, :attr:`auv_core.models.FalconParams.thrust_matrix`) and
per-thruster bounds −r_j ≤ f_j ≤ l_j (forward l_j, reverse r_j; r = l unless set), in that order:

1. **exact** — min ½ Σ_j (f_j / l_j)²  s.t.  B f = τ,  −r_j ≤ f_j ≤ l_j. When τ is deliverable this is the
   answer: the wrench met exactly with the least normalised effort (one QP per step).
2. when it is not (daqp reports the QP infeasible), the deliverable wrench closest to τ:

   - ``priority="weighted"`` (default): min ½ Σ_i w_i (s_i / c_i)² + ½ μ Σ_j (f_j / l_j)²  s.t.
     B f + s = τ, with c_i = Σ_j |B_ij| max(l_j, r_j) the axis capacity (so the weights are dimensionless) and
     ``error_weights`` w = (1, 1, 100) by default: yaw error weighs 100 times surge or sway error, so the
     heading is held first and surge/sway give way.
   - ``priority="direction"``: max α ∈ [0, 1]  s.t.  B f = α τ (as min ½ (1 − α)² + ½ μ Σ (f_j / l_j)²):
     the demand scaled down until deliverable, its direction kept exactly.

   then step 1 again for the wrench that QP delivers, so among the forces giving that wrench the least
   effort is used (μ = 1e-6 only makes the error QP strictly convex, as daqp needs). A demand beyond
   :data:`MAX_DEMAND` (10) axis capacities is first scaled down to it along its direction.

The QPs are posed in normalised units (f_j / l_j, τ_i / c_i), so their conditioning does not depend on
the vehicle's size.

pinv + clip (:func:`auv_core.models.allocate_thrust`) instead clips each thruster on its own, which
changes the ratios between the axes: a wrench that is deliverable may not be delivered, and a
saturated one comes out pointing elsewhere (test/core/test_allocation.py shows both).

A non-finite τ is refused (``ValueError`` naming the field); a QP answer that is not finite or not
within the bounds is never returned — the step falls back to pinv + clip and says so in ``status``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from .casadi_runtime import BufferedCall
from .models import DEFAULT_FALCON, FALCON_THRUST_MAX_N, FalconParams
from .validation import require_positive, require_vector

#: Allocation priorities when the wrench cannot be met (module docstring).
PRIORITIES = ("weighted", "direction")
#: Sane maximum of an error weight (dimensionless).
MAX_ERROR_WEIGHT = 1e6
#: Effort regularisation of the error QPs (dimensionless): small against the weights' scale, large enough
#: for daqp's Cholesky factor.
_EFFORT_REGULARISATION = 1e-6
#: A QP answer may exceed a bound by this fraction of it (daqp's primal tolerance) and is then clipped
#: onto the bound; beyond it the answer is refused.
_BOUND_TOLERANCE = 1e-6
_ERROR_QP_BOUND_TOLERANCE = 1e-2
#: A saturated demand is scaled down along its direction to at most this many axis capacities c_i
#: before the error QP (its tolerances are relative; no thruster set gets nearer to it anyway).
MAX_DEMAND = 10.0

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class AllocationParams:
    """Thruster allocation settings.

    - ``priority``: what gives way when the wrench cannot be met, ``"weighted"`` (weighted wrench
      error, ``error_weights``) or ``"direction"`` (the demand scaled down, direction kept).
    - ``error_weights`` (surge, sway, yaw): dimensionless weights on the wrench error normalised by
      each axis's capacity, each in (0, 1e6]; default (1, 1, 100), heading first.
    - ``thrust_limits`` [N]: f_j ≤ l_j (forward). None (default): the vehicle's
      ``FalconParams.thrust_max`` for every thruster; one number: the same for every thruster; n
      numbers: one per thruster (each in (0, 1e6] N).
    - ``reverse_thrust_limits`` [N]: f_j ≥ −r_j (most propellers push less astern). None (default):
      r = l (symmetric); one number or n numbers as above.
    """

    priority: str = "weighted"
    error_weights: tuple[float, float, float] = (1.0, 1.0, 100.0)
    thrust_limits: tuple[float, ...] | None = None
    reverse_thrust_limits: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.priority not in PRIORITIES:
            raise ValueError(f"AllocationParams.priority must be one of {', '.join(PRIORITIES)}, "
                             f"got {self.priority!r}")
        object.__setattr__(self, "error_weights", require_vector(
            "AllocationParams.error_weights", self.error_weights, 3, positive=True, maximum=MAX_ERROR_WEIGHT))
        for name in ("thrust_limits", "reverse_thrust_limits"):
            raw = getattr(self, name)
            if raw is None:
                continue
            items = [raw] if isinstance(raw, (int, float)) and not isinstance(raw, bool) else raw
            if isinstance(items, (str, bytes)) or not hasattr(items, "__len__") or len(items) == 0:
                raise ValueError(f"AllocationParams.{name} must be one number or one per thruster [N], "
                                 f"got {raw!r}")
            object.__setattr__(self, name, tuple(
                require_positive(f"AllocationParams.{name}[{j}]", v, maximum=FALCON_THRUST_MAX_N)
                for j, v in enumerate(items)))

    def limits(self, falcon: FalconParams) -> FloatArray:
        """Per-thruster forward bounds l [N] for the vehicle ``falcon`` (its n thrusters)."""
        return self._per_thruster("thrust_limits", self.thrust_limits, falcon, None)

    def reverse_limits(self, falcon: FalconParams) -> FloatArray:
        """Per-thruster reverse bounds r [N] (f_j ≥ −r_j); the forward ones unless set."""
        return self._per_thruster("reverse_thrust_limits", self.reverse_thrust_limits, falcon,
                                  self.limits(falcon))

    @staticmethod
    def _per_thruster(name: str, values: tuple[float, ...] | None, falcon: FalconParams,
                      unset: FloatArray | None) -> FloatArray:
        n = np.asarray(falcon.thrust_matrix).shape[1]
        if values is None:
            return unset if unset is not None else np.full(n, float(falcon.thrust_max))
        if len(values) == 1:
            return np.full(n, values[0])
        if len(values) != n:
            raise ValueError(f"AllocationParams.{name} has {len(values)} values, the thrust matrix {n} "
                             f"thrusters (give one value or one per thruster)")
        return np.array(values, dtype=float)


@dataclass(frozen=True)
class Allocation:
    """One allocation: ``forces`` f [N] (one per thruster, within the bounds), ``wrench`` = B f
    [N, N, N m] delivered, ``status`` ``"exact"`` (B f = τ), ``"saturated"`` (τ not deliverable: the
    priority's closest wrench) or ``"fallback"`` (a QP failed: pinv + clip)."""

    forces: FloatArray
    wrench: FloatArray
    status: str

    @property
    def saturated(self) -> bool:
        return self.status != "exact"


class _Qp:
    """A dense daqp QP (``nx`` variables, ``rows`` constraint rows) with its buffers as numpy views."""

    def __init__(self, name: str, nx: int, rows: int) -> None:
        conic = ca.conic(name, "daqp", {"h": ca.Sparsity.dense(nx, nx), "a": ca.Sparsity.dense(rows, nx)},
                         {"error_on_fail": False})
        self.call = BufferedCall(conic)
        q = self.call.inputs  # h, g, a, lba, uba, lbx, ubx, x0, lam_x0, lam_a0
        self.hess = q[0].reshape(nx, nx)
        self.grad = q[1]
        self.a_t = q[2].reshape(nx, rows)  # column-major A: row k of a_t is column k of A
        self.lba, self.uba, self.lbx, self.ubx = q[3], q[4], q[5], q[6]

    def solve(self) -> FloatArray | None:
        """The minimiser, or None when daqp did not solve (infeasible, iteration limit)."""
        x = self.call()[0]
        if not bool(self.call.stats().get("success", False)) or not np.all(np.isfinite(x)):
            return None
        return x.copy()


class ThrustAllocator:
    """Allocation for one vehicle (``falcon``: its thrust matrix and default bound) and
    :class:`AllocationParams`; the QPs are built once, :meth:`allocate` is called per step."""

    def __init__(self, falcon: FalconParams = DEFAULT_FALCON, params: AllocationParams | None = None) -> None:
        self.params = params or AllocationParams()
        self.matrix = np.array(falcon.thrust_matrix, dtype=float)
        self.limits = self.params.limits(falcon)  # forward bounds l [N]
        self.reverse_limits = self.params.reverse_limits(falcon)  # reverse bounds r [N]: f ≥ −r
        n = self.matrix.shape[1]
        self.n_thrusters = n
        #: per axis, at most what the thrusters give on that axis alone: Σ_j |B_ij| max(l_j, r_j)
        #: [N, N, N m] (the normalisation of the wrench error)
        self.capacity = np.abs(self.matrix) @ np.maximum(self.limits, self.reverse_limits)
        #: the normalised lower bounds −r_j / l_j of f̂ = f / l (the upper ones are 1)
        self._lower = -self.reverse_limits / self.limits
        self._pinv = np.linalg.pinv(self.matrix)
        # The QPs run in normalised units, so daqp sees entries of order one whatever the vehicle:
        # f = l ∘ f̂ with −r_j/l_j ≤ f̂_j ≤ 1, s = c ∘ ŝ, and row i of the wrench equation divided by c_i:
        # B̂ f̂ (+ ŝ) = τ / c with B̂ = diag(1/c) B diag(l) (each row's |entries| sum to 1).
        normalised = self.matrix * self.limits[None, :] / self.capacity[:, None]

        self._exact = _Qp("allocation_exact", n, 3)
        self._exact.hess[:] = np.eye(n)
        self._exact.a_t[:] = normalised.T
        self._exact.lbx[:], self._exact.ubx[:] = self._lower, 1.0

        effort = np.full(n, _EFFORT_REGULARISATION)
        if self.params.priority == "weighted":
            # variables (f̂, ŝ): B̂ f̂ + ŝ = τ / c
            self._error = _Qp("allocation_weighted", n + 3, 3)
            self._error.hess[:] = np.diag(np.concatenate([effort, self.params.error_weights]))
            self._error.a_t[:n] = normalised.T
            self._error.a_t[n:] = np.eye(3)
            self._error.lbx[:n], self._error.ubx[:n] = self._lower, 1.0
            self._error.lbx[n:], self._error.ubx[n:] = -(MAX_DEMAND + 1.0), MAX_DEMAND + 1.0
        else:
            # variables (f̂, α): B̂ f̂ − α τ / c = 0, 0 ≤ α ≤ 1; the τ column is written per call
            self._error = _Qp("allocation_direction", n + 1, 3)
            self._error.hess[:] = np.diag(np.concatenate([effort, [1.0]]))
            self._error.grad[n] = -1.0  # ½ (1 − α)² up to a constant
            self._error.a_t[:n] = normalised.T
            self._error.lba[:], self._error.uba[:] = 0.0, 0.0
            self._error.lbx[:n], self._error.ubx[:n] = self._lower, 1.0
            self._error.lbx[n], self._error.ubx[n] = 0.0, 1.0
        self.fallbacks = 0  # steps a QP failed on (pinv + clip used instead)

    def allocate(self, tau: Any) -> Allocation:
        """Forces for the wrench ``tau`` (τ_u [N], τ_v [N], τ_r [N m]); non-finite refused."""
        demand = np.array(require_vector("tau", tau, 3), dtype=float) / self.capacity
        forces = self._met(demand)
        status = "exact"
        if forces is None:
            status = "saturated"
            # A demand beyond MAX_DEMAND capacities is scaled down to it along its direction first: the
            # QP's tolerances are relative, and no thruster set gets nearer to it anyway.
            peak = float(np.max(np.abs(demand)))  # > 0 unless the exact QP failed on no demand at all
            forces = self._closest(demand * (MAX_DEMAND / peak) if peak > MAX_DEMAND else demand)
            if forces is not None:
                # Least effort for the wrench the priority settled on (its own forces if that QP trips
                # on the bounds' tolerance).
                least = self._met(self._exact.a_t.T @ forces)
                forces = forces if least is None else least
        if forces is None:
            self.fallbacks += 1
            status = "fallback"
            newtons = self.pinv_clip(demand * self.capacity)
        else:
            newtons = forces * self.limits
        return Allocation(newtons, self.matrix @ newtons, status)

    def pinv_clip(self, tau: Any) -> FloatArray:
        """The baseline: f = B⁺ τ with each f_j clipped to ±l_j (what :func:`auv_core.models.allocate_thrust`
        does for a scalar bound), for comparison; τ unchecked."""
        clipped: FloatArray = np.clip(self._pinv @ np.asarray(tau, dtype=float), -self.reverse_limits,
                                      self.limits)
        return clipped

    def _met(self, demand: FloatArray) -> FloatArray | None:
        """Normalised forces f̂ meeting the normalised demand τ / c exactly, or None."""
        qp = self._exact
        qp.lba[:] = demand
        qp.uba[:] = demand
        x = qp.solve()
        return None if x is None else self._bounded(x)

    def _closest(self, demand: FloatArray) -> FloatArray | None:
        qp, n = self._error, self.n_thrusters
        if self.params.priority == "weighted":
            qp.lba[:] = demand
            qp.uba[:] = demand
        else:
            qp.a_t[n] = -demand
        x = qp.solve()
        # Its tiny effort weight leaves this QP ill-conditioned in f̂, and daqp may end a little outside a
        # bound; clipped, the forces still give a wrench near the closest one, and the effort QP then
        # meets that wrench exactly.
        return None if x is None else self._bounded(x[:n], _ERROR_QP_BOUND_TOLERANCE)

    def _bounded(self, normalised: FloatArray, tolerance: float = _BOUND_TOLERANCE) -> FloatArray | None:
        """Normalised forces clipped onto [−r/l, 1] when within ``tolerance`` (relative) of it, else None."""
        if np.any(normalised > 1.0 + tolerance) or np.any(normalised < self._lower * (1.0 + tolerance)):
            return None
        clipped: FloatArray = np.clip(normalised, self._lower, 1.0)
        return clipped


def thrust_matrix(positions: Any, headings: Any) -> tuple[tuple[float, ...], ...]:
    """The 3 × n thrust matrix of n horizontal thrusters at ``positions`` (x_j, y_j) [m] from the centre
    of gravity (FLU body frame) pushing along ``headings`` α_j [rad] (counter-clockwise from +x):
    column j = (cos α_j, sin α_j, x_j sin α_j − y_j cos α_j), i.e. force (surge, sway) and the yaw
    moment r × F [N m per N]. As :attr:`FalconParams.thrust_matrix` takes it (rows surge, sway, yaw)."""
    p = np.asarray(positions, dtype=float)
    a = np.asarray(headings, dtype=float).reshape(-1)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] != a.size or not (
            np.all(np.isfinite(p)) and np.all(np.isfinite(a))):
        raise ValueError(f"thrust_matrix: positions must be n finite (x, y) pairs [m] and headings n "
                         f"finite angles [rad], got shapes {p.shape} and {a.shape}")
    c, s = np.cos(a), np.sin(a)
    rows = (c, s, p[:, 0] * s - p[:, 1] * c)
    return tuple(tuple(float(v) for v in row) for row in rows)


def wrench_angle(requested: Any, delivered: Any, scale: Any) -> float:
    """The angle [rad] between a requested and a delivered wrench, each axis divided by ``scale``
    (e.g. the axis capacities, so N and N m compare); 0 when either is zero."""
    a = np.asarray(requested, dtype=float) / np.asarray(scale, dtype=float)
    b = np.asarray(delivered, dtype=float) / np.asarray(scale, dtype=float)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return 0.0
    return float(np.arccos(np.clip(float(a @ b) / (na * nb), -1.0, 1.0)))


__all__ = ["PRIORITIES", "Allocation", "AllocationParams", "ThrustAllocator", "thrust_matrix", "wrench_angle"]
