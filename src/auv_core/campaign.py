"""One campaign scene as a plain function: a picklable :class:`SceneJob` in, one result row (plain data) out.

The soak (``scripts/soak.py``) maps :func:`run_scene` over its jobs serially, on a local process pool
(``--workers N``) or on a Dask cluster (``--cluster ADDRESS``); the rows are the same in all three,
because a row depends on the job alone: the scene, the plant's noise and the controllers are seeded by
the job's seed, the tracker reused between a worker's scenes is reset by ``run_closed_loop``, and its
solve-time budget counts the solver's own CPU time (``LmpcTracker(budget_clock=time.thread_time)``),
so a worker preempted on a loaded machine falls back no more often than the serial run.
A new campaign option is a new field of :class:`SceneJob` used in :func:`run_scene`, so it reaches
every executor unchanged. The fleet soak (``soak.py --fleet N``) maps :func:`run_fleet_scene` over
:class:`FleetJob` s the same way (one row per vehicle; the trackers a worker reuses are reset by
``fleet.run_fleet``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from .closed_loop import run_closed_loop
from .config import Vehicle
from .fleet import PlanSharingParams, fleet_missions, random_fleet_scene, run_fleet
from .hard_scenes import KINDS, hard_scene, way_exists
from .mission import Mission
from .plant_profile import PlantProfile, load_profile
from .scene import random_scene
from .sonar import SonarParams
from .tracker import LmpcTracker

#: ``SceneJob.kind`` of the shipped random generator (``scene.random_scene``); the others are
#: ``hard_scenes.KINDS``.
SHIPPED = "shipped"


@dataclass(frozen=True)
class SceneJob:
    """One scene of a campaign. ``kind``: :data:`SHIPPED` or one of ``hard_scenes.KINDS``; ``seed``:
    the scene's seed (also seeds the profile's current and sensing noise); ``tracking_margin`` [m]:
    added to the vehicle radius the planner plans with; ``appearing`` [1]: probability that each
    obstacle of a shipped scene appears mid-run; ``profile``: a plant profile name or path
    (``plant_profile.load_profile``), None for the ideal plant; ``planner``: PlannerParams overrides;
    ``obstacles``: what the planner sees, "markers" (the simulator's obstacles) or "sonar" (tracks from
    the simulated sonar, seeded by the seed; docs/SENSING.md)."""

    kind: str
    seed: int
    tracking_margin: float = Mission.tracking_margin
    appearing: float = 0.0
    profile: str | None = None
    planner: dict[str, Any] = field(default_factory=dict)
    obstacles: str = "markers"

    def __post_init__(self) -> None:
        if self.kind != SHIPPED and self.kind not in KINDS:
            raise ValueError(f"SceneJob.kind = {self.kind!r}: expected {SHIPPED!r} or one of {KINDS}")
        if not 0.0 <= self.appearing <= 1.0:
            raise ValueError(f"SceneJob.appearing = {self.appearing!r}: a probability in [0, 1]")


@dataclass(frozen=True)
class FleetJob:
    """One scene of the fleet soak: ``fleet.random_fleet_scene(seed, vehicles)`` (``vehicles`` ≥ 2),
    run with plan ``sharing`` "on" or "off"; ``tracking_margin`` [m] as in :class:`SceneJob`."""

    seed: int
    vehicles: int
    sharing: str = "off"
    tracking_margin: float = Mission.tracking_margin

    def __post_init__(self) -> None:
        if self.sharing not in ("on", "off"):
            raise ValueError(f"FleetJob.sharing = {self.sharing!r}: expected 'on' or 'off'")
        if not isinstance(self.vehicles, int) or self.vehicles < 2:
            raise ValueError(f"FleetJob.vehicles = {self.vehicles!r}: expected an integer >= 2")


# Per process: the compiled tracker (built on a worker's first scene, then reused) and loaded profiles.
_TRACKERS: list[LmpcTracker] = []
#: Per process, the fleet soak's trackers (one per vehicle of the largest fleet so far, reused).
_FLEET_TRACKERS: list[LmpcTracker] = []
_PROFILES: dict[str, PlantProfile] = {}


def job_mission(job: SceneJob) -> Mission:
    """The job's mission: its scene on the profile's plant (current and sensing seeded by the seed) or
    the ideal plant."""
    r_auv = Vehicle.radius + job.tracking_margin
    scene = (random_scene(job.seed, appear_probability=job.appearing) if job.kind == SHIPPED
             else hard_scene(job.kind, job.seed, r_auv))
    kwargs: dict[str, Any] = {"tracking_margin": job.tracking_margin, "planner": dict(job.planner),
                              "obstacle_source": job.obstacles}
    if job.obstacles == "sonar":
        kwargs["sim"] = {"sonar": SonarParams(seed=job.seed)}
    if job.profile is None:
        return Mission(scene, **kwargs)
    if job.profile not in _PROFILES:
        _PROFILES[job.profile] = load_profile(job.profile)
    return _PROFILES[job.profile].mission(scene, seed_offset=job.seed, **kwargs)


def _tracker_for(mission: Mission) -> LmpcTracker:
    for tracker in _TRACKERS:
        if tracker.params == mission.tracker_params:
            return tracker
    tracker = LmpcTracker(mission.tracker_params, mission.vehicle.model, mission.gains,
                          budget_clock=time.thread_time)
    _TRACKERS.append(tracker)
    return tracker


def run_scene(job: SceneJob) -> dict[str, Any]:
    """Run one scene to its end (``closed_loop.run_closed_loop``) and return its row: seed, kind,
    outcome, reason, steps, solves, min_clearance_m, path_length_m, time_s (simulated [s]), feasible
    (``hard_scenes.way_exists`` on the final obstacle picture for the planner's radius + margin),
    fallbacks, non_finite, no_plan_steps. No wall time: the row is a function of the job."""
    mission = job_mission(job)
    pp = mission.planner_params
    feasible = way_exists(mission.scene, pp.r_auv + pp.collision_margin)
    r = run_closed_loop(mission, _tracker_for(mission))
    return {"seed": job.seed, "kind": job.kind, "outcome": r.outcome, "reason": r.reason, "steps": r.steps,
            "solves": r.planner_solves, "min_clearance_m": r.min_clearance, "path_length_m": r.path_length,
            "time_s": r.sim_time, "feasible": feasible, "fallbacks": r.tracker_fallbacks,
            "non_finite": r.non_finite_outputs, "no_plan_steps": r.no_feasible_plan_steps}


def run_fleet_scene(job: FleetJob) -> list[dict[str, Any]]:
    """Run one fleet scene (``fleet.run_fleet``) and return one row per vehicle: seed, vehicles, sharing,
    vehicle, outcome, reason, collisions, min_clearance_m, path_length_m, solves, plans, reached_at_s,
    non_finite, predictions, min_inter_vehicle_m, inter_vehicle_collisions. No wall time."""
    scene = random_fleet_scene(job.seed, job.vehicles)
    missions = fleet_missions(scene, tracking_margin=job.tracking_margin)
    m = missions[0]
    if any(t.params != m.tracker_params for t in _FLEET_TRACKERS):
        _FLEET_TRACKERS.clear()  # another tracking margin: other tracker parameters
    while len(_FLEET_TRACKERS) < len(missions):
        _FLEET_TRACKERS.append(LmpcTracker(m.tracker_params, model=m.vehicle.model, gains=m.gains,
                                           budget_clock=time.thread_time))
    r = run_fleet(scene, missions, _FLEET_TRACKERS, PlanSharingParams(enabled=job.sharing == "on"))
    return [{"seed": job.seed, "vehicles": job.vehicles, "sharing": job.sharing, "vehicle": v.name,
             "outcome": v.outcome, "reason": v.reason, "collisions": v.collisions,
             "min_clearance_m": v.min_clearance, "path_length_m": v.path_length,
             "solves": v.planner_solves, "plans": v.plans, "reached_at_s": v.reached_at,
             "non_finite": v.non_finite_outputs, "predictions": v.predictions,
             "min_inter_vehicle_m": r.min_inter_vehicle,
             "inter_vehicle_collisions": r.inter_vehicle_collisions}
            for v in r.vehicles]
