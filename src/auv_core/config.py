"""The configuration spine, leaves: what the vehicle is and how time is cut (SPEC §3, §5, §8).

Every value that more than one component uses is declared here once; the planner's, the tracker's and
the simulator's parameters take their defaults from these classes, and :mod:`auv_core.mission`
derives all of them from one :class:`Vehicle` and one :class:`Timing` (the acados pattern: the plant
integrator is made from the controller's own settings, never typed twice).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .models import FalconParams
from .validation import require_int_at_least, require_positive


@dataclass(frozen=True)
class Vehicle:
    """The vehicle: its hydrodynamic model and thrusters (``model``, SPEC §5) and its hull as a circle
    of ``radius`` [m] in the horizontal plane (SPEC §3 ``r_auv``). A scene may override the radius
    (its optional ``auv_radius`` field, applied by :class:`auv_core.mission.Mission`)."""

    model: FalconParams = field(default_factory=FalconParams)
    radius: float = 0.1

    def __post_init__(self) -> None:
        if not isinstance(self.model, FalconParams):
            raise ValueError(f"Vehicle.model must be FalconParams, got {type(self.model).__name__}")
        object.__setattr__(self, "radius", require_positive("Vehicle.radius", self.radius, maximum=10.0))


@dataclass(frozen=True)
class Timing:
    """How time is cut. ``period`` T [s] is the control period of planner, tracker and plant alike (the
    lock-step protocol steps all three once per period); ``planner_horizon`` N_p and
    ``tracker_horizon`` N are in periods; the plant integrates each period in ``plant_substeps`` RK4
    steps (finer than the controllers' single-step prediction). Section 5 defaults."""

    period: float = 0.2
    planner_horizon: int = 10
    tracker_horizon: int = 10
    plant_substeps: int = 10

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        # Upper bounds keep a typo (N = 1e6) from building an OCP for hours: the same as the components'.
        set_(self, "period", require_positive("Timing.period", self.period, maximum=10.0))
        set_(self, "planner_horizon",
             require_int_at_least("Timing.planner_horizon", self.planner_horizon, 1, maximum=100))
        set_(self, "tracker_horizon",
             require_int_at_least("Timing.tracker_horizon", self.tracker_horizon, 2, maximum=50))
        set_(self, "plant_substeps",
             require_int_at_least("Timing.plant_substeps", self.plant_substeps, 1, maximum=1000))

    @property
    def tracker_horizon_s(self) -> float:
        """N·T [s]: how far the tracker looks ahead."""
        return self.tracker_horizon * self.period


def check_period(component: str, period: float, other: str, other_period: float, tol: float = 1e-9) -> None:
    """Refuse two components configured with different control periods, naming both values.

    Lock-step couples them one step per period: a planner at T = 0.1 s fed odometry every 0.2 s would
    count its stored sequence at the wrong rate, silently.
    """
    if abs(float(period) - float(other_period)) > tol:
        raise ValueError(
            f"control period mismatch: {component} has {period!r} s but {other} has {other_period!r} s "
            f"(set one period for every node: Timing.period)"
        )


__all__ = ["Timing", "Vehicle", "check_period"]
