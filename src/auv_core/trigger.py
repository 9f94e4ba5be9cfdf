"""The κ safety switch with hysteresis (SPEC §3, eq. 3) and the event trigger of Algorithm 1 (SPEC §4).

Pure and clock-free: every call takes the time t [s] and the obstacles measured at t (ENU).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .hazard import FixedPointPredictor, HazardParams, hazard_sigma
from .obstacles import ObstacleState
from .validation import require_positive

#: Causes of a solve, as recorded with each solve.
CAUSE_INITIAL = "initial"                    # no stored sequence yet (first step, or a new goal)
CAUSE_HAZARD = "hazard_departed"             # §4.1: measured hazard at A departs from Â
CAUSE_OBSTACLE_SET = "obstacle_set_changed"  # §4.2: an obstacle added or removed
CAUSE_KAPPA = "kappa_switched_on"            # §4.3
CAUSE_EXHAUSTED = "sequence_exhausted"       # §4.4: t = t_k + N_p T
CAUSE_OFF_PLAN = "off_plan"                  # beyond the SPEC: the vehicle is off its stored plan
CAUSE_TIME = "time_triggered"                # comparison mode: solve every step
CAUSE_RETRY = "retry_after_failure"          # the previous solve failed: try again next step
# The global guide's events (guidance.py, beyond the SPEC; only with PlannerParams.guidance):
CAUSE_GUIDE_BLOCKED = "guide_blocked"        # an obstacle now lies on the guide path ahead
CAUSE_GUIDE_WAYPOINT = "guide_waypoint"      # the vehicle is near its intermediate aim: aim further
CAUSE_GUIDE_STALLED = "guide_stalled"        # no progress along the guide: re-plan it
CAUSES = (CAUSE_INITIAL, CAUSE_HAZARD, CAUSE_OBSTACLE_SET, CAUSE_KAPPA, CAUSE_EXHAUSTED, CAUSE_TIME,
          CAUSE_RETRY, CAUSE_OFF_PLAN, CAUSE_GUIDE_BLOCKED, CAUSE_GUIDE_WAYPOINT, CAUSE_GUIDE_STALLED)


def is_estimate(o: ObstacleState) -> bool:
    """The obstacle is an estimate (it carries a σ), not the ground truth."""
    return o.position_sigma > 0.0 or o.velocity_sigma > 0.0


class KappaSwitch:
    """κ of eq. 3 with hysteresis (SPEC §3): on when ΔA_s ≥ A_δ; stays on while ΔA_s ≥ β; else off."""

    def __init__(self, a_delta: float, beta_ratio: float = 0.5) -> None:
        if not 0.0 < beta_ratio < 1.0:
            raise ValueError(f"beta_ratio must be in (0, 1) so that β < A_δ, got {beta_ratio!r}")
        self.beta_ratio = float(beta_ratio)
        self.a_delta = require_positive("a_delta", a_delta)
        self.kappa = 0

    @property
    def beta(self) -> float:
        """β = beta_ratio · A_δ [1/s]."""
        return self.beta_ratio * self.a_delta

    def set_threshold(self, a_delta: float) -> None:
        """A new A_δ (the obstacle set changed); κ's state is kept."""
        self.a_delta = require_positive("a_delta", a_delta)

    def update(self, rate: float) -> tuple[int, bool]:
        """Feed ΔA_s [1/s]; return (κ, whether κ switched on at this call)."""
        was = self.kappa
        if was:
            self.kappa = 1 if rate >= self.beta else 0
        else:
            self.kappa = 1 if rate >= self.a_delta else 0
        return self.kappa, (self.kappa == 1 and was == 0)

    def reset(self) -> None:
        self.kappa = 0


class EventTrigger:
    """Algorithm 1's re-solve decision (SPEC §4): ``t_{k+1} = min(t̃_{k+1}, t_k + N_p T)``.

    ``cause(t, obstacles, kappa_switched_on)`` returns the first cause that fires, or ``None`` to keep
    executing the stored sequence. ``record_solve(t, obstacles)`` stores the new t_k, the obstacle ids
    and the fixed-point prediction. ``time_triggered=True`` fires at every step (comparison mode).
    Tolerance for "the hazard departs": ``|A_s − Â| > rel_tol·max(|A_s|, |Â|) + abs_tol + k_n·σ_A``, the
    last term a dead-band for estimated obstacles (``noise_sigmas`` k_n, σ_A from
    :func:`hazard.hazard_sigma` over the obstacles' σ; 0 for obstacles known exactly, the paper's test).

    Beyond the SPEC, ``off_plan_distance`` d_off [m] (None: off): the caller passes the planar distance
    e(t) = ‖(x, y)(t) − (x_D, y_D)(t)‖ between the measured pose and the stored plan's pose at t, and the
    trigger fires ``off_plan`` when e(t) > d_off — the stored sequence was planned from a pose the
    vehicle is no longer near (it could not follow it). A vehicle that follows its plan exactly (the
    planner-only run) has e ≡ 0: the cause never fires there.
    """

    def __init__(
        self,
        fixed_point: Sequence[float],
        n_p: int,
        T: float,
        hazard_params: HazardParams | None = None,
        rel_tol: float = 1e-6,
        abs_tol: float = 1e-9,
        time_triggered: bool = False,
        off_plan_distance: float | None = None,
        noise_sigmas: float = 0.0,
    ) -> None:
        self.predictor = FixedPointPredictor(fixed_point, hazard_params or HazardParams())
        self.n_p = int(n_p)
        self.T = require_positive("T", T)
        self.rel_tol = float(rel_tol)
        self.abs_tol = float(abs_tol)
        self.time_triggered = bool(time_triggered)
        self.off_plan_distance = (None if off_plan_distance is None
                                  else require_positive("off_plan_distance", off_plan_distance))
        self.noise_sigmas = float(noise_sigmas)
        self.t_k: float | None = None
        self._ids: frozenset[int] = frozenset()
        self._estimated = False
        self.last_measured = 0.0
        self.last_predicted = 0.0

    def set_fixed_point(self, fixed_point: Sequence[float]) -> None:
        self.predictor = FixedPointPredictor(fixed_point, self.predictor.params)
        self.t_k = None

    def invalidate(self) -> None:
        """Forget the stored sequence (next call returns CAUSE_INITIAL), e.g. on a new goal."""
        self.t_k = None

    def obstacle_set_changed(self, obstacles: Sequence[ObstacleState]) -> bool:
        """Whether the ids differ from those at the last solve (a velocity change is not seen here)."""
        return frozenset(o.id for o in obstacles) != self._ids

    def hazard_departed(self, t: float, obstacles: Sequence[ObstacleState],
                        measured: float | None = None) -> bool:
        """|A_s(A, t) − Â(t)| beyond tolerance: some obstacle did not move as predicted. ``measured``:
        A_s(A, t) if the caller has it already."""
        if measured is None:
            measured = self.predictor.measure(obstacles)
        predicted = self.predictor.predicted(t)
        self.last_measured, self.last_predicted = measured, predicted
        band = 0.0
        if self.noise_sigmas > 0.0 and self.t_k is not None:
            band = self.noise_sigmas * hazard_sigma(self.predictor.point, obstacles, self.predictor.params,
                                                    elapsed=t - self.t_k)
        return abs(measured - predicted) > (self.rel_tol * max(abs(measured), abs(predicted)) + self.abs_tol
                                            + band)

    def sequence_exhausted(self, t: float) -> bool:
        # Half a sample of slack: times arrive as floats (t_k + i*T accumulates rounding).
        return self.t_k is None or t >= self.t_k + (self.n_p - 0.5) * self.T

    def off_plan(self, deviation: float | None) -> bool:
        """e(t) > d_off: the vehicle is ``deviation`` [m] from its stored plan's pose at t (None: unknown)."""
        return (self.off_plan_distance is not None and deviation is not None
                and deviation > self.off_plan_distance)

    def cause(self, t: float, obstacles: Sequence[ObstacleState], kappa_switched_on: bool,
              measured: float | None = None, deviation: float | None = None) -> str | None:
        """The first cause that fires at t, in the order initial, set, κ, hazard, off plan, exhausted;
        else None. ``measured``: A_s(A, t) if the caller has it already; ``deviation``: e(t) [m], the
        distance from the measured pose to the stored plan's pose at t (None: not checked)."""
        if self.t_k is None:
            return CAUSE_INITIAL
        if self.time_triggered:
            return CAUSE_TIME
        if self.obstacle_set_changed(obstacles):
            return CAUSE_OBSTACLE_SET
        if kappa_switched_on:
            return CAUSE_KAPPA
        if self.hazard_departed(t, obstacles, measured):
            return CAUSE_HAZARD
        if self.off_plan(deviation):
            return CAUSE_OFF_PLAN
        if self.sequence_exhausted(t):
            return CAUSE_EXHAUSTED
        return None

    def adopt(self, t: float, obstacles: Sequence[ObstacleState], array: np.ndarray | None = None) -> None:
        """Take a new obstacle set without a solve (the stored sequence is kept, t_k with it): its ids
        and, for the hazard's prediction, its snapshot at t. Used for estimated obstacles whose set
        changed while the stored plan stays clear of them (docs/SENSING.md)."""
        self._ids = frozenset(o.id for o in obstacles)
        self._estimated = all(is_estimate(o) for o in obstacles)
        self.predictor.reset(t, obstacles if array is None else array)

    @property
    def estimated_at_solve(self) -> bool:
        """Every obstacle of the stored set was an estimate (σ > 0; vacuously true for none)."""
        return self._estimated

    def record_solve(self, t: float, obstacles: Sequence[ObstacleState],
                     array: np.ndarray | None = None) -> None:
        """A new sequence was stored at t_k = t, planned against ``obstacles`` (``array``: their
        hazard.obstacle_array, if the caller has it)."""
        self.t_k = float(t)
        self._ids = frozenset(o.id for o in obstacles)
        self._estimated = all(is_estimate(o) for o in obstacles)
        self.predictor.reset(t, obstacles if array is None else array)


__all__ = [
    "CAUSES",
    "CAUSE_EXHAUSTED",
    "CAUSE_GUIDE_BLOCKED",
    "CAUSE_GUIDE_STALLED",
    "CAUSE_GUIDE_WAYPOINT",
    "CAUSE_HAZARD",
    "CAUSE_INITIAL",
    "CAUSE_KAPPA",
    "CAUSE_OBSTACLE_SET",
    "CAUSE_OFF_PLAN",
    "CAUSE_RETRY",
    "CAUSE_TIME",
    "EventTrigger",
    "KappaSwitch",
    "is_estimate",
]
