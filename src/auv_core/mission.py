"""The mission: one scene, one vehicle, one timing — and every component's parameters derived from them.

A :class:`Mission` is the single object the mission script, the ROS-free loops, the reproductions and
the soak build; the planner's, tracker's and simulator's parameters are *derived* from it, never
copied (the acados pattern: the plant integrator is made from the controller's own settings):

=====================  =========================================================================
derived                from
=====================  =========================================================================
planner ``T``, ``N_p``  ``timing.period``, ``timing.planner_horizon``
planner ``r_auv``       ``vehicle.radius + tracking_margin + navigation_margin``: the tracker follows a
                        plan to within a few cm, and the plant must still keep clear; the navigation
                        margin k·√(σ_p² + σ_o²) covers the error of the relative position the planner
                        sees (k = ``uncertainty_sigmas``, σ_p the larger of the plant's odometry σ_x,
                        σ_y, σ_o its obstacle position σ — left out when the planner inflates each
                        obstacle by its own σ, docs/SENSING.md; 0 for the ideal sensor)
tracker ``thruster_``   the plant's ``thruster_time_constant`` unless the tracker override sets it (a
``time_constant``       lag known only roughly)
planner / sim goal      ``goal_tolerance`` (the planner's "reached", the plant's last step, the
                        mission's outcome)
tracker ``horizon``,    ``timing.tracker_horizon``, ``timing.period``
``sample_time``
plan extension [s]      ``plan_extension`` if set, else N·T (the tracker's own horizon: a receding-horizon
                        plan is continued over it instead of braking before every re-plan)
sim ``dt``, substeps,   ``timing.period``, ``timing.plant_substeps``, ``plant_model`` (None: the
model, radius           controllers' ``vehicle.model``), ``vehicle.radius``
sim ``current``         the scene's ``current`` field when it has one (it wins over a ``sim`` override
                        or a profile's current: the scene describes its water), else the override
trigger point A         the scene's ``fixed_point`` (or its centre)
sim ``sonar.enabled``   ``obstacle_source == "sonar"`` (the planner then tracks the obstacles from the
                        scans, ``obstacle_tracking``; docs/SENSING.md)
=====================  =========================================================================

The scene may override the vehicle radius in one documented way: its optional ``auv_radius`` field
replaces ``vehicle.radius`` (:meth:`Mission.__post_init__`). Method settings beyond these (weights, solver,
the trigger mode, …) are passed as ``planner`` / ``tracker`` / ``sim`` overrides; an override of a derived
field is refused, naming the field and where to set it instead.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

from .config import Timing, Vehicle
from .ismc import IsmcGains
from .models import FalconParams
from .obstacle_tracking import ObstacleTrackingParams
from .planner_params import PlannerParams
from .scene import Scene
from .simulator import SimParams
from .sonar import SonarParams
from .tracker import TrackerParams
from .validation import require_non_negative, require_positive

#: Fields of the component parameters that a Mission derives: overriding them is refused.
_DERIVED = {
    "planner": {"T": "timing.period", "N_p": "timing.planner_horizon",
                "r_auv": "vehicle.radius + tracking_margin + navigation_margin",
                "goal_tolerance": "goal_tolerance"},
    "tracker": {"horizon": "timing.tracker_horizon", "sample_time": "timing.period"},
    "sim": {"dt": "timing.period", "substeps": "timing.plant_substeps",
            "falcon": "Mission.plant_model (or vehicle.model)", "auv_radius": "vehicle.radius"},
}


@dataclass(frozen=True)
class Mission:
    """One run's configuration. ``tracking_margin`` [m] is added to the vehicle radius the planner plans
    for (chosen by the 500-scene soak: 0.05 m left 2 collisions, 0.07 m 1 for 2 more timeouts);
    ``goal_tolerance`` [m] planar distance at which the target counts as reached; ``plan_extension``
    [s] or None for N·T (see the module table). ``plant_model`` the plant's vehicle model when it
    differs from the controllers' ``vehicle.model`` (model mismatch, e.g.
    :func:`auv_core.models.scaled_falcon`); None: the same model (the SPEC's ideal plant).
    ``uncertainty_sigmas`` k [1] of the navigation margin (module table): the 500-scene soak under the
    realistic profile (5 cm odometry and obstacle noise) collided 13 times with the tracking margin alone;
    k = 2 (≈ 0.14 m there) covers 95 % of one axis' relative-position error per sample; the obstacle
    part σ_o is left out when the planner inflates each obstacle by its own σ
    (``PlannerParams.uncertainty_sigmas`` > 0: the sensed obstacles carry it). ``obstacle_source``
    "markers" (the simulator's obstacles, exact or through ``sensing``) or "sonar" (the simulator's
    sonar, tracked by :mod:`auv_core.obstacle_tracking` with ``obstacle_tracking``)."""

    scene: Scene
    vehicle: Vehicle = field(default_factory=Vehicle)
    timing: Timing = field(default_factory=Timing)
    tracking_margin: float = 0.07
    goal_tolerance: float = PlannerParams.goal_tolerance
    plan_extension: float | None = None
    gains: IsmcGains = field(default_factory=IsmcGains)
    planner: Mapping[str, Any] = field(default_factory=dict)
    tracker: Mapping[str, Any] = field(default_factory=dict)
    sim: Mapping[str, Any] = field(default_factory=dict)
    plant_model: FalconParams | None = None
    uncertainty_sigmas: float = 2.0
    obstacle_source: str = "markers"
    obstacle_tracking: ObstacleTrackingParams = field(default_factory=ObstacleTrackingParams)
    #: The derived component parameters (built at construction, so a bad combination is refused there).
    planner_params: PlannerParams = field(init=False, repr=False, compare=False)
    tracker_params: TrackerParams = field(init=False, repr=False, compare=False)
    sim_params: SimParams = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.scene.auv_radius is not None:
            set_(self, "vehicle", replace(self.vehicle, radius=self.scene.auv_radius))
        set_(self, "tracking_margin", require_non_negative("Mission.tracking_margin", self.tracking_margin))
        set_(self, "goal_tolerance", require_positive("Mission.goal_tolerance", self.goal_tolerance))
        if self.plan_extension is not None:
            set_(self, "plan_extension", require_non_negative("Mission.plan_extension", self.plan_extension))
        for part, cls in (("planner", PlannerParams), ("tracker", TrackerParams), ("sim", SimParams)):
            overrides = dict(getattr(self, part))
            names = {f.name for f in dataclasses.fields(cls)}
            for key in overrides:
                if key in _DERIVED[part]:
                    raise ValueError(f"Mission.{part}[{key!r}] is derived from {_DERIVED[part][key]}: "
                                     f"set it there, not as an override")
                if key not in names:
                    raise ValueError(f"Mission.{part}: {cls.__name__} has no field {key!r}")
            set_(self, part, MappingProxyType(overrides))
        set_(self, "uncertainty_sigmas",
             require_non_negative("Mission.uncertainty_sigmas", self.uncertainty_sigmas, maximum=10.0))
        if self.plant_model is not None and not isinstance(self.plant_model, FalconParams):
            raise ValueError(f"Mission.plant_model must be FalconParams or None, got "
                             f"{type(self.plant_model).__name__}")
        if self.obstacle_source not in ("markers", "sonar"):
            raise ValueError(f"Mission.obstacle_source must be 'markers' or 'sonar', got "
                             f"{self.obstacle_source!r}")
        if not isinstance(self.obstacle_tracking, ObstacleTrackingParams):
            raise ValueError(f"Mission.obstacle_tracking must be ObstacleTrackingParams, got "
                             f"{type(self.obstacle_tracking).__name__}")
        sim = dict(self.sim)
        if self.obstacle_source == "sonar":
            sim["sonar"] = replace(sim.get("sonar", SonarParams()), enabled=True)
        if self.scene.current is not None:
            sim["current"] = self.scene.current
        set_(self, "sim_params", SimParams(
            dt=self.timing.period, substeps=self.timing.plant_substeps, falcon=self.plant_falcon,
            auv_radius=self.vehicle.radius, **sim))
        set_(self, "planner_params", PlannerParams(
            T=self.timing.period, N_p=self.timing.planner_horizon,
            r_auv=self.vehicle.radius + self.tracking_margin + self.navigation_margin,
            goal_tolerance=self.goal_tolerance, **self.planner))
        tracker = {"thruster_time_constant": self.sim_params.thruster_time_constant, **self.tracker}
        set_(self, "tracker_params", TrackerParams(
            horizon=self.timing.tracker_horizon, sample_time=self.timing.period, **tracker))

    @property
    def navigation_margin(self) -> float:
        """k·√(σ_p² + σ_o²) [m]: what the planner adds to its hull for the error of the vehicle–obstacle
        position it sees (see the module table); 0 with the ideal sensor."""
        sensing = self.sim_params.sensing
        sigma_p = max(sensing.pose_sigma[0], sensing.pose_sigma[1])
        per_obstacle = float(self.planner.get("uncertainty_sigmas", PlannerParams.uncertainty_sigmas)) > 0.0
        sigma_o = 0.0 if per_obstacle else sensing.obstacle_position_sigma
        return self.uncertainty_sigmas * math.hypot(sigma_p, sigma_o)

    @property
    def plant_falcon(self) -> FalconParams:
        """The plant's vehicle model: ``plant_model`` if set, else the controllers' ``vehicle.model``."""
        return self.vehicle.model if self.plant_model is None else self.plant_model

    @property
    def plan_extension_s(self) -> float:
        """How far [s] each plan is continued past its end for the tracker."""
        return self.timing.tracker_horizon_s if self.plan_extension is None else self.plan_extension

    @property
    def fixed_point(self) -> tuple[float, float]:
        """The trigger's point A [m] (SPEC §4)."""
        return self.scene.fixed_point_or_centre

    def with_planner(self, **overrides: Any) -> Mission:
        """The same mission with more planner overrides (e.g. ``event_triggered=False``)."""
        return replace(self, planner={**self.planner, **overrides})


__all__ = ["Mission"]
