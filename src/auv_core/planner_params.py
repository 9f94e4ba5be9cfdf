"""Parameters of the event-triggered planner (SPEC §2–§4, §12), validated at construction.

Units: T [s]; v_max [m/s]; omega_max [rad/s]; distances [m]; A_δ, β [1/s]. Every default is the
SPEC's (Section 5.1 of the paper, or the SPEC's Decision where the paper is silent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .hazard import HazardParams
from .validation import (
    require_finite,
    require_int_at_least,
    require_non_negative,
    require_positive,
    require_vector,
)

#: Solvers of the OCP (SPEC §12). "sqp-daqp": Gauss-Newton SQP, each QP by daqp, up to sqp_max_iter
#: iterations ("rti-daqp" = exactly one: real-time iteration); "sqp-qrqp" the same with qrqp;
#: "ipopt": the same NLP (cost and constraints) by IPOPT, exact Hessian, for comparison.
SOLVERS = ("sqp-daqp", "rti-daqp", "sqp-qrqp", "ipopt")


@dataclass(frozen=True)
class PlannerParams:
    """Planner configuration. Frozen and hashable: the OCP is built once per distinct value."""

    T: float = 0.2
    N_p: int = 10
    Q: tuple[float, float, float] = (1.0, 5.0, 0.1)
    R: tuple[float, float] = (0.01, 0.01)
    P: float = 1.0
    S: float = 7.0
    v_max: float = 0.8
    omega_max: float = math.pi / 4
    K_t: float = 3.0
    q: float = 2.0
    d_min: float = 0.5
    hazard_eps: float = 1e-3
    sigma_g: float = 0.15           # ground-penalty length scale [m] (SPEC §3 Decision)
    r_auv: float = 0.1              # vehicle radius [m]
    collision_margin: float = 0.02  # extra clearance at the samples [m], covers the chord between them
    beta_ratio: float = 0.5         # β = beta_ratio · A_δ
    A_delta: float | None = None    # None: computed from the obstacles (eq. 8), again on a set change
    trigger_rel_tol: float = 1e-6
    trigger_abs_tol: float = 1e-9
    event_triggered: bool = True    # False: solve every step (time-triggered comparison)
    n_obstacle_slots: int = 12      # obstacles the OCP sees (nearest first); the plan check sees all
    solver: str = "sqp-daqp"
    sqp_max_iter: int = 10          # per warm-started solve (stops earlier at sqp_tol)
    sqp_max_iter_cold: int = 15     # first solve / after a failure
    sqp_tol: float = 1e-4           # stop when max |Δu| below this
    check_substeps: int = 10        # collision check between samples, per sample interval
    goal_tolerance: float = 0.1     # reached when ‖(x, y) − target‖ ≤ this [m]
    jit: bool = True                # compile the QP-data function to C, cached under .cache/

    def __post_init__(self):
        require_positive("PlannerParams.T", self.T)
        require_int_at_least("PlannerParams.N_p", self.N_p, 1)
        object.__setattr__(self, "Q", require_vector("PlannerParams.Q", self.Q, 3))
        object.__setattr__(self, "R", require_vector("PlannerParams.R", self.R, 2, positive=True))
        for i, qv in enumerate(self.Q):
            require_non_negative(f"PlannerParams.Q[{i}]", qv)
        for name in ("P", "S", "collision_margin"):
            require_non_negative(f"PlannerParams.{name}", getattr(self, name))
        for name in ("v_max", "omega_max", "K_t", "d_min", "hazard_eps", "sigma_g", "r_auv", "sqp_tol",
                     "goal_tolerance"):
            require_positive(f"PlannerParams.{name}", getattr(self, name))
        if require_finite("PlannerParams.q", self.q) < 1.0:
            raise ValueError(f"PlannerParams.q must be >= 1, got {self.q!r}")
        if not 0.0 < require_finite("PlannerParams.beta_ratio", self.beta_ratio) < 1.0:
            raise ValueError(f"PlannerParams.beta_ratio must be in (0, 1) (β < A_δ), got {self.beta_ratio!r}")
        if self.A_delta is not None:
            require_positive("PlannerParams.A_delta", self.A_delta)
        require_non_negative("PlannerParams.trigger_rel_tol", self.trigger_rel_tol)
        require_non_negative("PlannerParams.trigger_abs_tol", self.trigger_abs_tol)
        require_int_at_least("PlannerParams.n_obstacle_slots", self.n_obstacle_slots, 1)
        require_int_at_least("PlannerParams.sqp_max_iter", self.sqp_max_iter, 1)
        require_int_at_least("PlannerParams.sqp_max_iter_cold", self.sqp_max_iter_cold, 1)
        require_int_at_least("PlannerParams.check_substeps", self.check_substeps, 1)
        if self.solver not in SOLVERS:
            raise ValueError(f"PlannerParams.solver must be one of {SOLVERS}, got {self.solver!r}")

    @property
    def hazard(self) -> HazardParams:
        return HazardParams(self.K_t, self.q, self.d_min, self.hazard_eps)


__all__ = ["SOLVERS", "PlannerParams"]
