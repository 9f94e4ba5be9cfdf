"""Parameters of the event-triggered planner (SPEC §2–§4, §12), validated at construction.

Units: T [s]; v_max [m/s]; omega_max [rad/s]; distances [m]; A_δ, β [1/s]. Every default is the
SPEC's (Section 5.1 of the paper, or the SPEC's Decision where the paper is silent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import Timing, Vehicle
from .hazard import HazardParams
from .validation import (
    require_finite,
    require_int_at_least,
    require_non_negative,
    require_positive,
    require_vector,
)

#: Solvers of the OCP (SPEC §12). "rti-daqp": real-time iteration, rti_iterations Gauss-Newton QPs
#: (daqp) from the shifted previous plan; "sqp-daqp": Gauss-Newton SQP to sqp_tol, up to sqp_max_iter
#: iterations; "sqp-qrqp" the same with qrqp; "ipopt": the same NLP (cost and constraints) by IPOPT,
#: exact Hessian, for comparison. The default is chosen by measurement (docs/PLANNING.md).
SOLVERS = ("rti-daqp", "sqp-daqp", "sqp-qrqp", "ipopt")


#: Largest accepted value of each bounded field [its own unit].
_MAXIMA: dict[str, float] = {
    "T": 10.0, "N_p": 100, "v_max": 10.0, "omega_max": 2 * math.pi, "surge_accel_max": 100.0,
    "K_t": 1e6, "q": 10.0, "d_min": 100.0, "sigma_g": 100.0, "hazard_eps": 1.0, "r_auv": 10.0,
    "collision_margin": 10.0, "goal_tolerance": 100.0, "off_plan_distance": 100.0, "qp_row_distance": 100.0,
    "P": 1e12, "S": 1e12, "slack_penalty": 1e12, "tail_check": 60.0, "threat_horizon": 60.0,
    "guide_cell": 10.0, "guide_max_cells": 1_000_000, "guide_padding": 1000.0, "guide_span": 10.0,
    "guide_sweep": 60.0, "guide_clearance_weight": 1e3, "guide_clearance_scale": 100.0,
    "guide_lookahead": 1000.0, "guide_waypoint_radius": 100.0, "guide_off_path": 100.0,
    "guide_sight_margin": 100.0,
    "guide_stall_time": 3600.0,
    "guide_stall_progress": 100.0, "guide_stall_replans": 100, "guide_stall_penalty": 1e6,
    "guide_stall_radius": 100.0, "trigger_noise_sigmas": 100.0, "uncertainty_sigmas": 10.0,
    "uncertainty_sweep": 600.0,
    "n_obstacle_slots": 64, "rti_iterations": 100, "recovery_iterations": 100, "sqp_max_iter": 1000,
    "sqp_max_iter_cold": 1000, "check_substeps": 1000,
}


@dataclass(frozen=True)
class PlannerParams:
    """Planner configuration. Frozen and hashable: the OCP is built once per distinct value.

    ``T``, ``N_p`` and ``r_auv`` default to the configuration spine (:class:`auv_core.config.Timing`,
    :class:`~auv_core.config.Vehicle`); :class:`auv_core.mission.Mission` derives them (``r_auv`` =
    vehicle radius + tracking margin) so they are never typed twice.
    """

    T: float = Timing.period
    N_p: int = Timing.planner_horizon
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
    r_auv: float = Vehicle.radius   # radius the planner plans for [m] (vehicle + tracking margin)
    collision_margin: float = 0.02  # extra clearance at the samples [m], covers the chord between them
    beta_ratio: float = 0.5         # β = beta_ratio · A_δ
    A_delta: float | None = None    # None: computed from the obstacles (eq. 8), again on a set change
    trigger_rel_tol: float = 1e-6
    trigger_abs_tol: float = 1e-9
    trigger_noise_sigmas: float = 3.0  # k_n: the hazard test's dead-band k_n·σ_A for estimated obstacles
                                    # (their σ; 0 for the ground truth, so the paper's test is unchanged)
    uncertainty_sigmas: float = 2.0  # k_u: an estimated obstacle's radius grows by k_u·√(σ_p² + (σ_w τ)²)
                                    # (docs/SENSING.md; no change for the ground truth, σ = 0)
    uncertainty_sweep: float | None = None  # τ [s] of the velocity error's sweep (None: N_p·T)
    estimated_set_check: bool = True  # a change of the set of *estimated* obstacles (tracks born or lost)
                                    # re-solves only when the stored plan is no longer clear of them
                                    # (docs/SENSING.md); the ground truth's set changes always re-solve
    event_triggered: bool = True    # False: solve every step (time-triggered comparison)
    n_obstacle_slots: int = 12      # obstacles the OCP sees (nearest first); the plan check sees all
    solver: str = "rti-daqp"
    rti_iterations: int = 1         # Gauss-Newton QPs per warm-started rti solve
    event_rti_iterations: int | None = 2  # with the trigger on: Gauss-Newton QPs per rti solve instead,
                                    # fewer once converged (issue 13: one QP from a warm start up to 2 s
                                    # old leaves the plan, followed to its end, far from the optimum and
                                    # the path longer; None: rti_iterations, as Table 1)
    rti_trust: bool = False         # box the rti steps like the sqp steps (sqp_trust)
    warm_pad: str = "steer"         # warm start beyond the stored sequence: "steer" (to target) or "hold"
    sqp_max_iter: int = 10          # per warm-started sqp solve (stops earlier at sqp_tol)
    sqp_max_iter_cold: int = 15     # sqp: first solve / new goal
    sqp_tol: float = 1e-4           # stop when max |Δu| below this
    sqp_trust: float = 0.5          # sqp steps boxed to this fraction of (v_max, ω_max)
    slack_penalty: float = 1e3      # linear and quadratic weight of the QP's constraint slack
    qp_row_distance: float = 0.5    # obstacle rows enter a QP when within this [m] of the linearised path
    qp_sizes: tuple[int, ...] = (8, 16, 32, 64)  # row counts of the prebuilt QPs: the smallest that
                                    # holds the rows is used (daqp's time grows with the rows it is given)
    recovery: bool = True           # on a failed/unclear solve, retry from distinct initial guesses
    recovery_iterations: int = 8    # boxed Gauss-Newton iterations per recovery guess
    tail_check: float = 1.0         # a new plan's end pose must stay clear this long after it [s]
    threat_horizon: float = 2.0     # recovery: the threat is the obstacle coming closest within this [s]
    escape_depth: float = 0.015     # evasive plans may go this much deeper [m] into an obstacle circle
                                    # (r_j + r_auv) that already holds the vehicle, on the way out; kept
                                    # below collision_margin, so they never reach the obstacle itself
    surge_accel_max: float | None = 3.0  # a_max [m/s²]: with a measured velocity, the recovery's (and
                                    # the first plan's) sequences start within a_max·T of the measured
                                    # surge speed, its guesses ramping from it at a_max; when nothing is
                                    # clear, the least intruding of those, not a stop (None: the
                                    # kinematic model's instant speed changes)
    fast_path_followable: bool = False  # with a measured velocity and surge_accel_max: a fast-path (rti)
                                    # result whose first speed the vehicle cannot reach within one sample
                                    # goes to the (bounded) recovery instead of being followed. Off: it
                                    # made the vehicle too slow to dodge obstacles at 0.4-0.8 m/s (hard
                                    # soak, kind fast: 2 collisions in 20; docs/PLANNING.md)
    off_plan_distance: float | None = 0.1  # d_off [m]: re-solve (cause off_plan) when the measured
                                    # position is farther than this from the stored plan's (None: off)
    guidance: bool = True           # global guide beside the EMPC (guidance.py, issue 13); False: the
                                    # paper's method (the Table 1 reproduction)
    guide_cell: float = 0.05        # smallest grid cell of the guide's search [m]
    guide_max_cells: int = 20000    # grid cells at most: a larger box gets coarser cells (bounded cost)
    guide_padding: float = 1.5      # the grid box: vehicle and target padded by max(this, span·distance) [m]
    guide_span: float = 0.75        # ... [1]
    guide_sweep: float = 2.0        # moving obstacles block their predicted sweep over this [s]
    guide_clearance_weight: float = 2.0  # w: edge cost factor 1 + w·exp(-clearance/σ) [1]
    guide_clearance_scale: float = 0.3   # σ [m]
    guide_lookahead: float = 3.0    # the aim: the farthest visible guide point within this along it [m]
    guide_sight_margin: float = 0.05  # an intermediate aim is in sight when the segment to it keeps
                                    # R_j + this from every obstacle [m]
    guide_waypoint_radius: float = 0.4  # re-solve (guide_waypoint) within this of an intermediate aim [m]
    guide_off_path: float = 0.5     # the vehicle this far from the guide path: search again at the next
                                    # solve, from where it is [m]
    guide_stall_time: float = 6.0   # no progress along the guide for this long: re-plan it [s]
    guide_stall_progress: float = 0.1  # progress = the guide's cost-to-go shrinking by this [m]
    guide_stall_replans: int = 2    # re-plans without progress before the planner reports stalled
    guide_stall_penalty: float = 20.0  # edge cost factor added near a place the vehicle stalled [1]
    guide_stall_radius: float = 0.6  # ... within this of it [m]
    check_substeps: int = 10        # collision check between samples, per sample interval
    goal_tolerance: float = 0.1     # reached when ‖(x, y) − target‖ ≤ this [m]
    jit: bool = True                # compile the QP-data function to C, cached under .cache/

    def __post_init__(self) -> None:
        require_positive("PlannerParams.T", self.T)
        require_int_at_least("PlannerParams.N_p", self.N_p, 1)
        object.__setattr__(self, "Q", require_vector("PlannerParams.Q", self.Q, 3))
        object.__setattr__(self, "R", require_vector("PlannerParams.R", self.R, 2, positive=True))
        for i, qv in enumerate(self.Q):
            require_non_negative(f"PlannerParams.Q[{i}]", qv)
        for name in ("P", "S", "collision_margin", "escape_depth", "tail_check", "threat_horizon"):
            require_non_negative(f"PlannerParams.{name}", getattr(self, name))
        for name in ("v_max", "omega_max", "K_t", "d_min", "hazard_eps", "sigma_g", "r_auv", "sqp_tol",
                     "goal_tolerance", "sqp_trust", "slack_penalty", "qp_row_distance"):
            require_positive(f"PlannerParams.{name}", getattr(self, name))
        if require_finite("PlannerParams.q", self.q) < 1.0:
            raise ValueError(f"PlannerParams.q must be >= 1, got {self.q!r}")
        if not 0.0 < require_finite("PlannerParams.beta_ratio", self.beta_ratio) < 1.0:
            raise ValueError(f"PlannerParams.beta_ratio must be in (0, 1) (β < A_δ), got {self.beta_ratio!r}")
        for name in ("A_delta", "surge_accel_max", "off_plan_distance"):
            if getattr(self, name) is not None:
                require_positive(f"PlannerParams.{name}", getattr(self, name))
        require_non_negative("PlannerParams.trigger_rel_tol", self.trigger_rel_tol)
        require_non_negative("PlannerParams.trigger_abs_tol", self.trigger_abs_tol)
        require_non_negative("PlannerParams.trigger_noise_sigmas", self.trigger_noise_sigmas)
        require_non_negative("PlannerParams.uncertainty_sigmas", self.uncertainty_sigmas)
        if self.uncertainty_sweep is not None:
            require_non_negative("PlannerParams.uncertainty_sweep", self.uncertainty_sweep)
        require_int_at_least("PlannerParams.n_obstacle_slots", self.n_obstacle_slots, 1)
        require_int_at_least("PlannerParams.rti_iterations", self.rti_iterations, 1)
        if self.event_rti_iterations is not None:
            require_int_at_least("PlannerParams.event_rti_iterations", self.event_rti_iterations, 1, 100)
        require_int_at_least("PlannerParams.recovery_iterations", self.recovery_iterations, 1)
        for name in ("guide_cell", "guide_padding", "guide_clearance_scale", "guide_lookahead",
                     "guide_waypoint_radius", "guide_off_path", "guide_stall_time", "guide_stall_progress",
                     "guide_stall_radius"):
            require_positive(f"PlannerParams.{name}", getattr(self, name))
        for name in ("guide_span", "guide_sweep", "guide_clearance_weight", "guide_stall_penalty",
                     "guide_sight_margin"):
            require_non_negative(f"PlannerParams.{name}", getattr(self, name))
        require_int_at_least("PlannerParams.guide_max_cells", self.guide_max_cells, 100)
        require_int_at_least("PlannerParams.guide_stall_replans", self.guide_stall_replans, 0)
        for name in ("recovery", "rti_trust", "event_triggered", "jit", "guidance", "fast_path_followable",
                     "estimated_set_check"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"PlannerParams.{name} must be true or false, got {getattr(self, name)!r}")
        require_int_at_least("PlannerParams.sqp_max_iter", self.sqp_max_iter, 1)
        require_int_at_least("PlannerParams.sqp_max_iter_cold", self.sqp_max_iter_cold, 1)
        require_int_at_least("PlannerParams.check_substeps", self.check_substeps, 1)
        if self.warm_pad not in ("steer", "hold"):
            raise ValueError(f"PlannerParams.warm_pad must be 'steer' or 'hold', got {self.warm_pad!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"PlannerParams.solver must be one of {SOLVERS}, got {self.solver!r}")
        if not self.escape_depth < self.collision_margin:
            raise ValueError(
                f"PlannerParams.escape_depth ({self.escape_depth!r} m) must be < collision_margin "
                f"({self.collision_margin!r} m): an evasive plan may then go escape_depth deeper into an "
                f"inflated circle and still never reach the obstacle itself")
        sizes = self.qp_sizes
        if (isinstance(sizes, (str, bytes)) or not hasattr(sizes, "__iter__") or not list(sizes)
                or any(isinstance(k, bool) or not isinstance(k, (int, float)) or not float(k).is_integer()
                       or k < 1 for k in sizes)):
            raise ValueError(f"PlannerParams.qp_sizes must be positive whole numbers, got {sizes!r}")
        object.__setattr__(self, "qp_sizes", tuple(sorted({int(k) for k in sizes})))
        # Upper bounds: a typo (N_p: 1e6, v_max: 1e300) must be refused, not build an OCP for hours or
        # overflow the hazard. Generous: an order of magnitude or more beyond any vehicle of this class.
        for name, high in _MAXIMA.items():
            value = getattr(self, name)
            if value is not None and not value <= high:
                raise ValueError(f"PlannerParams.{name} must be <= {high:g}, got {value!r}")
        for name in ("Q", "R"):
            for i, w in enumerate(getattr(self, name)):
                if not w <= 1e12:
                    raise ValueError(f"PlannerParams.{name}[{i}] must be <= 1e+12, got {w!r}")
        if max(self.qp_sizes) > 1024:
            raise ValueError(f"PlannerParams.qp_sizes must be <= 1024 rows each, got {self.qp_sizes!r}")

    @property
    def threat_times(self) -> np.ndarray:
        """Offsets [s] at which the recovery looks for the threat: every T up to threat_horizon."""
        return self.T * np.arange(int(round(self.threat_horizon / self.T)) + 1)

    @property
    def surge_step_max(self) -> float | None:
        """a_max·T [m/s]: the largest change of surge speed over one sample (None: unbounded)."""
        return None if self.surge_accel_max is None else self.surge_accel_max * self.T

    @property
    def sweep_time(self) -> float:
        """τ [s] over which an estimated obstacle's velocity error widens its sweep (``uncertainty_sweep``,
        else the horizon N_p·T)."""
        return self.N_p * self.T if self.uncertainty_sweep is None else self.uncertainty_sweep

    @property
    def hazard(self) -> HazardParams:
        return HazardParams(self.K_t, self.q, self.d_min, self.hazard_eps)


__all__ = ["SOLVERS", "PlannerParams"]
