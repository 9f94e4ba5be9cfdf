"""Fleets: several vehicles in one water, each planning around the others (docs/FLEETS.md).

For vehicle i's planner every other vehicle j is one more moving obstacle (id
``VEHICLE_OBSTACLE_ID_BASE + j``): a circle at j's position, of radius r_j + m_j (its hull and its
tracking margin: j follows its own plan only to within that), moving at j's world velocity — the
constant-velocity prediction the planner makes for every obstacle. With plan sharing on
(:class:`PlanSharingParams`), a fresh plan j published and that agrees with where j is seen is used
instead: its positions q_k at the plan's times τ_k = t_k − t ∈ [0, H] ahead are fitted by the line
through j's observed position p_j, w = Σ τ_k (q_k − p_j) / Σ τ_k², and the circle is grown by the
fit's largest residual e = max_k ‖q_k − p_j − w τ_k‖, so the planner's own constant-velocity model
(the OCP, the hazard, the plan check) covers j's announced path over the window without a change to
the planner. A plan is not trusted blindly: stale (older than ``max_age``), over (t past its end),
disagreeing with the observed position by more than ``position_tolerance``, too short to fit, or
bending more than ``max_fit_residual`` from a line, or faster than ``max_speed``: constant velocity.

Between samples: vehicle against vehicle is checked at every plant substep (the simulators'
``substep_positions``), with :func:`auv_core.geometry.gaps`, the helper of obstacle contacts.

:func:`run_fleet` is the ROS-free fleet closed loop (the soak's ``--fleet``): one simulator, planner
and tracker per vehicle, wired like :func:`auv_core.closed_loop.run_closed_loop`, all stepped together.
A vehicle that has reached goes on planning (as the planner node does): it keeps its station at the
target and gives way to an obstacle or a vehicle coming at it, and it stays an obstacle to the others; a
contact after its arrival is still a collision. One that collided, stalled or found no plan holds station
where it is. The run ends when every vehicle has reached or failed, or at the scene's duration.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .backend import NUMPY
from .geometry import gaps
from .guidance import GUIDE_NO_WAY
from .mission import Mission
from .models import body_to_world_rate
from .obstacles import ObstacleState
from .plan import Plan
from .planner import STATUS_NO_PLAN, EventTriggeredPlanner, GoalRejected
from .planner_params import PlannerParams
from .reference import PlanReference, extend_plan
from .scene import SCENE_LIMITS, VEHICLE_OBSTACLE_ID_BASE, ObstacleSpec, Scene, VehicleSpec, vehicle_scene
from .simulator import Simulator
from .tracker import LmpcTracker
from .validation import require_non_negative, require_positive

#: How another vehicle was predicted (:func:`vehicle_obstacle`).
PRED_PLAN = "plan"                      # along its fresh, agreeing plan
PRED_CV = "constant_velocity"           # sharing off, or no plan heard
PRED_STALE = "stale_plan"               # its plan is older than max_age, or over
PRED_DISAGREES = "plan_disagrees"       # its plan is not where it is seen
PRED_BENT = "plan_bends"                # its plan is too far from a line over the window (or too short)
PRED_TOO_FAST = "plan_too_fast"         # its plan moves faster than a vehicle can (forged or broken)
PREDICTIONS = (PRED_PLAN, PRED_CV, PRED_STALE, PRED_DISAGREES, PRED_BENT, PRED_TOO_FAST)


@dataclass(frozen=True)
class PlanSharingParams:
    """Whether a planner predicts the other vehicles along their published plans.

    ``enabled`` False (default): the others are constant-velocity obstacles, as every obstacle.
    ``max_age`` [s] (> 0): a plan older than this (its first time) is stale. ``position_tolerance`` [m]
    (≥ 0): a plan whose position now is farther than this from the vehicle's observed one is ignored
    (a forged or outdated plan). ``max_fit_residual`` [m] (≥ 0): a plan farther than this from its
    straight-line fit over the window is not used (the circle would grow beyond use). ``max_speed``
    [m/s] (> 0): a plan whose fitted speed ‖w‖ exceeds it is not used (no vehicle of the fleet is that
    fast: a forged plan saying "I am leaving at 10 m/s" must not clear the way); default 1.25 × the
    planner's v_max."""

    enabled: bool = False
    max_age: float = 2.5
    position_tolerance: float = 0.3
    max_fit_residual: float = 0.3
    max_speed: float = 1.25 * PlannerParams.v_max

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"PlanSharingParams.enabled must be true or false, got {self.enabled!r}")
        require_positive("PlanSharingParams.max_age", self.max_age, maximum=3600.0)
        require_non_negative("PlanSharingParams.position_tolerance", self.position_tolerance, maximum=100.0)
        require_non_negative("PlanSharingParams.max_fit_residual", self.max_fit_residual, maximum=100.0)
        require_positive("PlanSharingParams.max_speed", self.max_speed, maximum=100.0)


def vehicle_obstacle_id(index: int) -> int:
    """The obstacle id of fleet vehicle ``index`` in the others' obstacle pictures."""
    return VEHICLE_OBSTACLE_ID_BASE + index


def is_vehicle_obstacle(obstacle_id: int) -> bool:
    """Whether an obstacle id is a fleet vehicle's (a goal on it is not refused: the vehicle passes)."""
    return VEHICLE_OBSTACLE_ID_BASE <= obstacle_id < VEHICLE_OBSTACLE_ID_BASE + SCENE_LIMITS.max_vehicles


def vehicle_obstacle(index: int, t: float, position: Sequence[float] | np.ndarray,
                     velocity: Sequence[float],
                     radius: float, plan: Plan | None = None, horizon: float = 0.0,
                     sharing: PlanSharingParams | None = None) -> tuple[ObstacleState, str]:
    """Vehicle ``index`` as an obstacle at time t [s]: seen at ``position`` (x, y) [m] with world
    ``velocity`` (vx, vy) [m/s], a circle of ``radius`` [m] (hull + its tracking margin); predicted
    along its ``plan`` over ``horizon`` [s] when ``sharing`` is enabled and the plan passes (module
    docstring), else at constant velocity. Returns the obstacle and how it was predicted (PRED_*)."""
    oid = vehicle_obstacle_id(index)
    p = (float(position[0]), float(position[1]))
    cv = ObstacleState(oid, p, radius, (float(velocity[0]), float(velocity[1])))
    if sharing is None or not sharing.enabled or plan is None:
        return cv, PRED_CV
    if t - float(plan.times[0]) > sharing.max_age or t > plan.end_time or t < float(plan.times[0]):
        return cv, PRED_STALE
    now = np.array([np.interp(t, plan.times, plan.poses[:, 0]), np.interp(t, plan.times, plan.poses[:, 1])])
    if math.hypot(now[0] - p[0], now[1] - p[1]) > sharing.position_tolerance:
        return cv, PRED_DISAGREES
    ahead = (plan.times > t) & (plan.times <= t + max(horizon, 0.0) + 1e-9)
    tau = plan.times[ahead] - t
    if tau.size < 2:
        return cv, PRED_BENT
    q = plan.poses[ahead, :2] - np.asarray(p)
    w = (tau @ q) / float(tau @ tau)
    residual = float(np.max(np.hypot(*(q - np.outer(tau, w)).T)))
    if residual > sharing.max_fit_residual:
        return cv, PRED_BENT
    if math.hypot(float(w[0]), float(w[1])) > sharing.max_speed:
        return cv, PRED_TOO_FAST
    return ObstacleState(oid, p, radius + residual, (float(w[0]), float(w[1]))), PRED_PLAN


def hull_circles(sims: Sequence[Simulator], index: int) -> list[ObstacleState]:
    """What vehicle ``index``'s sonar sees of the others: each other vehicle j as a circle at its **true**
    position (x, y) [m] (ENU), of its hull radius r_j [m] (no tracking margin: the sonar sees the hull,
    not a safety distance), moving at its true world velocity [m/s], id :func:`vehicle_obstacle_id`
    (j) (for bookkeeping only: a sonar return carries no id). For :meth:`Simulator.scan`'s ``others``."""
    out = []
    for j, sim in enumerate(sims):
        if j == index:
            continue
        rates = body_to_world_rate(sim.x[2], sim.x[3:6], NUMPY)
        out.append(ObstacleState(vehicle_obstacle_id(j), (float(sim.x[0]), float(sim.x[1])), sim.radius,
                                 (float(rates[0]), float(rates[1]))))
    return out


def pair_clearance(path_a: np.ndarray, path_b: np.ndarray, r_a: float, r_b: float) -> float:
    """The least hull-to-hull distance [m] of two vehicles over simultaneous samples ``path_a``,
    ``path_b`` (K, 2) [m] (e.g. the simulators' ``substep_positions``): negative = contact."""
    b = np.column_stack([path_b, np.zeros_like(path_b), np.full(len(path_b), r_b)])
    return float(np.min(np.diagonal(gaps(path_a, b, r_a))))


def fleet_missions(scene: Scene, **mission_kwargs: Any) -> list[Mission]:
    """One :class:`Mission` per vehicle, each derived from its own :func:`vehicle_scene` with the same
    settings (``mission_kwargs``: Mission's fields)."""
    return [Mission(vehicle_scene(scene, i), **mission_kwargs) for i in range(len(scene.fleet))]


def obstacle_radius(mission: Mission) -> float:
    """How large a vehicle is for the others [m]: its hull + its tracking margin."""
    return mission.vehicle.radius + mission.tracking_margin


@dataclass
class VehicleResult:
    """One vehicle of a fleet run. ``outcome``: reached, collision (obstacle or vehicle), stalled,
    no_feasible_plan, timeout, goal_refused; ``collisions`` the obstacles and vehicles touched (ids /
    names); ``predictions`` how its planner predicted the others (PRED_* → count of vehicle-steps)."""

    name: str
    outcome: str = "timeout"
    reason: str = ""
    reached_at: float | None = None
    min_clearance: float = math.inf       # to obstacles [m]
    final_distance: float = math.nan      # [m]
    planner_solves: int = 0
    plans: int = 0
    no_feasible_plan_steps: int = 0
    non_finite_outputs: int = 0
    collisions: list[str] = field(default_factory=list)
    predictions: dict[str, int] = field(default_factory=dict)
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)

    @property
    def path_length(self) -> float:
        """Length [m] of the sampled path."""
        p = self.positions
        return float(np.sum(np.hypot(*np.diff(p, axis=0).T))) if len(p) > 1 else 0.0


@dataclass
class FleetResult:
    """A fleet run: per vehicle, and the fleet's ``min_inter_vehicle`` [m] (hull to hull, between
    samples) and ``inter_vehicle_collisions`` (pairs that touched)."""

    scene: str
    vehicles: list[VehicleResult]
    min_inter_vehicle: float
    inter_vehicle_collisions: int
    steps: int
    sim_time: float
    wall_time: float

    @property
    def all_reached(self) -> bool:
        return all(v.outcome == "reached" for v in self.vehicles) and self.inter_vehicle_collisions == 0


class _Member:
    """One vehicle's planner, tracker and plant inside :func:`run_fleet`."""

    def __init__(self, index: int, spec: VehicleSpec, mission: Mission, tracker: LmpcTracker) -> None:
        self.index, self.mission, self.tracker = index, mission, tracker
        self.planner = EventTriggeredPlanner(mission.planner_params, fixed_point=mission.fixed_point)
        self.sim = Simulator(mission.scene, mission.sim_params)
        self.result = VehicleResult(spec.name or mission.scene.name)
        self.target = mission.scene.target
        self.done = False  # failed (collided, stalled, no plan): planning stopped
        self.arrived = False  # reached: its outcome is fixed, it goes on planning
        self.plan: Plan | None = None       # the plan it published last (what the others hear)
        self.no_plan_since: float | None = None
        self.no_way_since: float | None = None
        self.best_left, self.best_left_t = math.inf, 0.0
        self.positions = [self.sim.x[:2].copy()]

    def observed(self) -> tuple[np.ndarray, tuple[float, float]]:
        """What the others see of it: its measured position and world velocity."""
        m = self.sim.measure_held()
        rates = body_to_world_rate(m[2], m[3:6], NUMPY)
        return m[:2], (float(rates[0]), float(rates[1]))

    def finish(self, outcome: str, reason: str, hold: Sequence[float] | np.ndarray | None = None) -> None:
        self.done = True
        self.plan = None  # it plans no more: the others see it at constant velocity
        self.result.outcome, self.result.reason = outcome, reason
        self.tracker.hold_station(self.sim.measure_held()[:3] if hold is None else hold)


def run_fleet(scene: Scene, missions: Sequence[Mission] | None = None,
              trackers: Sequence[LmpcTracker] = (), sharing: PlanSharingParams | None = None,
              stop_on_no_plan_s: float = 5.0, stall_timeout_s: float = 30.0,
              stall_progress_m: float = 0.05) -> FleetResult:
    """Run every vehicle of ``scene`` (its missions: :func:`fleet_missions` unless given) together until
    each has reached, collided, stalled or found no plan (the rules of ``run_closed_loop``, per vehicle),
    or the scene's duration. ``trackers``: built for the missions' tracker params, reused (reset here)
    in order; more are built as needed. ``sharing``: plan sharing (None: off)."""
    started = time.perf_counter()
    missions = list(missions) if missions is not None else fleet_missions(scene)
    if len(missions) != len(scene.fleet):
        raise ValueError(f"{len(missions)} missions for {len(scene.fleet)} vehicles")
    members: list[_Member] = []
    for i, (spec, mission) in enumerate(zip(scene.fleet, missions, strict=True)):
        tracker = trackers[i] if i < len(trackers) else LmpcTracker(
            mission.tracker_params, model=mission.vehicle.model, gains=mission.gains)
        if tracker.params != mission.tracker_params:
            raise ValueError("a tracker was built for other TrackerParams than its mission's")
        tracker.reset()
        members.append(_Member(i, spec, mission, tracker))
    pairs = [(a, b) for a in members for b in members if a.index < b.index]
    min_inter = min((pair_clearance(a.sim.substep_positions[-1:], b.sim.substep_positions[-1:],
                                    a.sim.radius, b.sim.radius) for a, b in pairs), default=math.inf)
    touching: set[tuple[int, int]] = set()
    for m in members:
        try:
            m.planner.set_goal(m.target, m.sim.measured_obstacles())
        except GoalRejected as err:
            m.finish("goal_refused", str(err))
            continue
        m.tracker.hold_station(m.sim.measure_held()[:3])
    horizon = max(m.mission.planner_params.N_p * m.mission.planner_params.T for m in members)
    t = 0.0
    while t < scene.duration - 1e-9 and not all(m.done or m.arrived for m in members):
        # What every planner knows at this step: the others as measured now and the plans they published
        # up to the last step (planning in turn must not let a later vehicle read this step's plans).
        seen = [m.observed() for m in members]
        heard = [m.plan for m in members]
        for m in members:
            if not m.done:
                _plan_step(m, members, seen, heard, horizon, sharing, stop_on_no_plan_s, stall_timeout_s,
                           stall_progress_m)
        for m in members:
            measured = m.sim.measure_held()
            tau = m.tracker.step(m.sim.t, measured).tau
            if not np.all(np.isfinite(tau)):
                m.result.non_finite_outputs += 1
                tau = np.zeros(3)
            m.sim.step(tau)
            m.positions.append(m.sim.x[:2].copy())
        t = members[0].sim.t
        for a, b in pairs:
            gap = pair_clearance(a.sim.substep_positions, b.sim.substep_positions, a.sim.radius, b.sim.radius)
            min_inter = min(min_inter, gap)
            if gap < 0.0 and (a.index, b.index) not in touching:
                touching.add((a.index, b.index))
                for me, other in ((a, b), (b, a)):
                    me.result.collisions.append(other.result.name)
                    if me.result.outcome != "collision":
                        me.finish("collision", f"touched vehicle {other.result.name!r} before t = {t:.1f} s")
                        me.arrived = False
        for m in members:
            if m.sim.collided and m.result.outcome != "collision":
                m.result.collisions.extend(str(i) for i in sorted(m.sim.contact_ids))
                m.finish("collision", f"clearance {m.sim.min_clearance:.3f} m at t = {t:.1f} s"
                         + (" (after its arrival)" if m.arrived else ""))
                m.arrived = False
            elif not m.done and not m.arrived and m.sim.distance_to(m.target) <= m.mission.goal_tolerance:
                m.result.reached_at, m.arrived = t, True
                m.result.outcome = "reached"
                m.result.reason = f"within {m.mission.goal_tolerance} m at t = {t:.1f} s"
    for m in members:
        if not m.done and not m.arrived:
            m.result.reason = f"scene duration {scene.duration} s reached"
        m.result.min_clearance = m.sim.min_clearance
        m.result.final_distance = m.sim.distance_to(m.target)
        m.result.positions = np.array(m.positions)
    return FleetResult(scene.name, [m.result for m in members], min_inter, len(touching),
                       members[0].sim.steps, t, time.perf_counter() - started)


def _plan_step(m: _Member, members: Sequence[_Member], seen: Sequence[tuple[np.ndarray, tuple[float, float]]],
               heard: Sequence[Plan | None], horizon: float, sharing: PlanSharingParams | None,
               stop_on_no_plan_s: float, stall_timeout_s: float, stall_progress_m: float) -> None:
    """One planner step of member ``m`` among the others (the body of ``run_closed_loop``'s loop)."""
    sim, r = m.sim, m.result
    others = []
    for o in members:
        if o is m:
            continue
        obstacle, how = vehicle_obstacle(o.index, sim.t, seen[o.index][0], seen[o.index][1],
                                         obstacle_radius(o.mission), heard[o.index], horizon, sharing)
        others.append(obstacle)
        r.predictions[how] = r.predictions.get(how, 0) + 1
    measured = sim.measure_held()
    rates = body_to_world_rate(measured[2], measured[3:6], NUMPY)
    step = m.planner.step(sim.t, measured[:3], sim.measured_obstacles() + others,
                          velocity=(float(rates[0]), float(rates[1])))
    r.planner_solves += int(step.solved)
    if m.arrived:  # on station: it follows its plans, nothing ends it but a collision
        if step.plan is not None:
            m.plan = step.plan
            r.plans += 1
            m.tracker.set_reference(PlanReference(extend_plan(step.plan, m.mission.plan_extension_s),
                                                  m.tracker.model))
        elif step.status == STATUS_NO_PLAN:
            m.plan = None
            m.tracker.hold_station(measured[:3])
        return
    left = sim.distance_to(m.target)
    if left < m.best_left - stall_progress_m:
        m.best_left, m.best_left_t = left, sim.t
    if step.stalled or sim.t - m.best_left_t >= stall_timeout_s:
        m.finish("stalled", f"no progress at t = {sim.t:.1f} s")
        return
    m.no_way_since = (m.no_way_since if m.no_way_since is not None else sim.t) \
        if step.guide == GUIDE_NO_WAY else None
    if m.no_way_since is not None and sim.t - m.no_way_since >= stop_on_no_plan_s:
        m.finish("no_feasible_plan", f"the guide finds no way for {stop_on_no_plan_s} s (t = {sim.t:.1f} s)")
        return
    if step.plan is not None:
        m.plan = step.plan
        r.plans += 1
        m.tracker.set_reference(PlanReference(extend_plan(step.plan, m.mission.plan_extension_s),
                                              m.tracker.model))
        m.no_plan_since = None
    elif step.status == STATUS_NO_PLAN:
        r.no_feasible_plan_steps += 1
        m.plan = None
        if m.no_plan_since is None:
            m.no_plan_since = sim.t
            m.tracker.hold_station(measured[:3])
        elif sim.t - m.no_plan_since >= stop_on_no_plan_s:
            m.finish("no_feasible_plan", f"no feasible plan for {stop_on_no_plan_s} s")


# ---------------------------------------------------------------------------------------------------
# Seeded random fleet scenes (the soak's --fleet)


def random_fleet_scene(seed: int, n_vehicles: int, *, n_obstacles: tuple[int, int] = (1, 5),
                       radius: tuple[float, float] = (0.15, 0.35), speed: tuple[float, float] = (0.0, 0.1),
                       ring: float = 3.0, duration: float = 60.0) -> Scene:
    """A reproducible fleet scene: ``n_vehicles`` starts on a circle of radius ``ring`` [m] at random
    angles (at least 1 m apart), each vehicle's target the opposite point turned by up to ±30° (so
    every path crosses the middle), heading towards it; obstacles between, static or moving at
    ``speed`` [m/s], kept 0.6 m from every start and target."""
    rng = np.random.default_rng(seed)
    angles: list[float] = []
    while len(angles) < n_vehicles:
        a = float(rng.uniform(-math.pi, math.pi))
        if all(2.0 * ring * abs(math.sin(0.5 * (a - b))) >= 1.0 for b in angles):
            angles.append(a)
    vehicles: list[VehicleSpec] = []
    for k, a in enumerate(angles):
        start = (ring * math.cos(a), ring * math.sin(a))
        target = (-start[0], -start[1])  # the opposite point: apart from the others' as the starts are
        for _ in range(50):  # turned by up to ±30°, unless that lands within 1 m of an earlier target
            b = a + math.pi + float(rng.uniform(-math.pi / 6, math.pi / 6))
            turned = (ring * math.cos(b), ring * math.sin(b))
            if all(math.dist(turned, v.target[:2]) >= 1.0 for v in vehicles):
                target = turned
                break
        heading = math.atan2(target[1] - start[1], target[0] - start[0])
        vehicles.append(VehicleSpec(f"v{k}", (*start, heading), (*target, heading)))
    points = [v.start[:2] for v in vehicles] + [v.target[:2] for v in vehicles]
    obstacles: list[ObstacleSpec] = []
    count = int(rng.integers(n_obstacles[0], n_obstacles[1] + 1))
    attempts = 0
    while len(obstacles) < count and attempts < 200:
        attempts += 1
        r = float(rng.uniform(*radius))
        c = (float(rng.uniform(-0.6 * ring, 0.6 * ring)), float(rng.uniform(-0.6 * ring, 0.6 * ring)))
        if any(math.dist(c, p) < r + 0.6 for p in points) or \
                any(math.dist(c, o.center) < r + o.radius + 0.3 for o in obstacles):
            continue
        velocity = (0.0, 0.0)
        if rng.random() < 0.5:
            s, d = float(rng.uniform(*speed)), float(rng.uniform(-math.pi, math.pi))
            velocity = (s * math.cos(d), s * math.sin(d))
        obstacles.append(ObstacleSpec(len(obstacles) + 1, c, r, velocity))
    return Scene(f"fleet-{n_vehicles}-{seed}", vehicles[0].start, vehicles[0].target, tuple(obstacles),
                 duration, vehicles=tuple(vehicles), source=f"random_fleet_scene(seed={seed})")


__all__ = [
    "PREDICTIONS",
    "FleetResult",
    "PlanSharingParams",
    "VehicleResult",
    "fleet_missions",
    "hull_circles",
    "is_vehicle_obstacle",
    "obstacle_radius",
    "pair_clearance",
    "random_fleet_scene",
    "run_fleet",
    "vehicle_obstacle",
    "vehicle_obstacle_id",
]
