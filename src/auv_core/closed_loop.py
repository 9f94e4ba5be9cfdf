"""Planner + tracker + plant without ROS: the integrated method of Section 4 (Fig. 3) in one loop.

The same objects the nodes hold, wired the way the nodes wire them: every step the planner sees
the measured pose and the measured obstacles (``Simulator.measure_held`` /
``Simulator.measured_obstacles``: the true ones unless ``SimParams.sensing`` adds noise, delay or
dropouts; a dropout holds the last report, as the sim node does, so the controllers still step on
time), the tracker the measured state, a new plan replaces the tracker's reference, a
``no_feasible_plan`` makes the tracker hold station where the vehicle is, and the plant integrates
the tracker's wrench. With ``mission.obstacle_source == "sonar"`` the planner sees, instead, the
obstacles an :class:`~auv_core.obstacle_tracking.ObstacleTracker` estimates from the simulator's sonar
scans (each transformed with the measured pose, as the planner node does; docs/SENSING.md). Used by
the soak and by tests that need many runs fast.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .backend import NUMPY
from .geometry import clearance
from .guidance import GUIDE_NO_WAY
from .mission import Mission
from .models import body_to_world_rate
from .obstacle_tracking import ObstacleTracker
from .obstacles import ObstacleState
from .planner import STATUS_NO_PLAN, EventTriggeredPlanner, GoalRejected
from .reference import PlanReference, extend_plan
from .scene import Scene
from .simulator import Simulator
from .tracker import LmpcTracker

#: One step of the sonar's picture: t [s], the true pose, the true obstacles, the planner's estimates.
Sensed = tuple[float, np.ndarray, list[ObstacleState], list[ObstacleState]]


@dataclass
class ClosedLoopResult:
    """What one run did. ``outcome`` is one of reached, collision, no_feasible_plan, stalled, timeout,
    goal_refused, appeared_on_vehicle (an obstacle came into existence overlapping the vehicle: no
    planner can avoid that, and Assumption 1 of the paper excludes it); ``reason`` says more.
    ``path_length`` [m]: of the vehicle's sampled positions."""

    scene: str
    outcome: str
    reason: str
    steps: int
    sim_time: float
    min_clearance: float
    final_distance: float
    planner_solves: int
    no_feasible_plan_steps: int
    tracker_fallbacks: int
    non_finite_outputs: int
    wall_time: float
    positions: np.ndarray = field(repr=False)
    #: with the sonar: per step (t, the true pose (x, y, ψ), the true obstacles, the estimates the planner
    #: saw), for the tracking quality (scripts/tracking_quality.py)
    sensed: list[Sensed] = field(default_factory=list, repr=False)

    @property
    def path_length(self) -> float:
        return float(np.sum(np.hypot(*np.diff(self.positions, axis=0).T))) if len(self.positions) > 1 else 0.0


def run_closed_loop(mission: Mission, tracker: LmpcTracker | None = None,
                     stop_on_no_plan_s: float = 5.0, stall_timeout_s: float = 30.0,
                     stall_progress_m: float = 0.05) -> ClosedLoopResult:
    """Run ``mission`` until the goal is reached (within its ``goal_tolerance`` [m]), a collision, the
    scene's duration, ``stop_on_no_plan_s`` of uninterrupted ``no_feasible_plan`` (or of the guide
    finding no way to the goal: outcome ``no_feasible_plan``), or a stall (outcome ``stalled``): the
    planner reports it (no progress along its guide after its re-plans), or the distance to the goal has
    not shrunk below its least so far by ``stall_progress_m`` in ``stall_timeout_s`` (the mission's rule,
    scripts/run_mission.py) — never a silent timeout when the vehicle is stuck.

    Planner, tracker and plant take their parameters from the mission, as the nodes do; each plan is
    continued ``mission.plan_extension_s`` past its end (``reference.extend_plan``). A fresh planner
    is made per run (its OCP is built once per parameter set and shared); pass a ``tracker`` built for
    ``mission.tracker_params`` to reuse its compiled solver across runs: its state and counters are
    reset here.
    """
    started = time.perf_counter()
    scene = mission.scene
    planner = EventTriggeredPlanner(mission.planner_params, fixed_point=mission.fixed_point)
    if tracker is None:
        tracker = LmpcTracker(mission.tracker_params, model=mission.vehicle.model, gains=mission.gains)
    elif tracker.params != mission.tracker_params:
        raise ValueError("the tracker was built for other TrackerParams than the mission's")
    tracker.reset()
    sim = Simulator(scene, mission.sim_params)
    goal_tolerance = mission.goal_tolerance
    plan_extension_s = mission.plan_extension_s
    outcome, reason = "timeout", f"scene duration {scene.duration} s reached"
    solves = no_plan_steps = non_finite = 0
    no_plan_since = no_way_since = None
    best_left, best_left_t = float("inf"), 0.0
    positions = [sim.x[:2].copy()]
    tracks = ObstacleTracker(mission.obstacle_tracking) if mission.obstacle_source == "sonar" else None
    sensed: list[Sensed] = []

    def perceived(measured: np.ndarray) -> list[ObstacleState]:
        """What the planner sees now: the simulator's obstacles, or the tracks updated by this step's
        scan (if one is due) with the measured pose."""
        if tracks is None:
            return sim.measured_obstacles()
        scan = sim.scan()
        estimates = tracks.update(scan, measured[:3]) if scan is not None else tracks.estimates(sim.t)
        sensed.append((sim.t, sim.x[:3].copy(), sim.obstacles(), estimates))
        return estimates

    try:
        planner.set_goal(scene.target, [] if tracks is not None else sim.measured_obstacles())
    except GoalRejected as err:
        return _result(scene, "goal_refused", str(err), sim, 0, 0, tracker, 0, started, positions)
    tracker.hold_station(sim.measure_held()[:3])
    seen: set[int] = set()
    while sim.t < scene.duration - 1e-9:
        obstacles = sim.obstacles()
        new = [o for o in obstacles if o.id not in seen]
        seen.update(o.id for o in new)
        on_vehicle = [o.id for o in new if clearance(sim.x[:2], [o], sim.radius) < 0.0]
        if on_vehicle and sim.t > 0.0:
            outcome = "appeared_on_vehicle"
            reason = f"obstacle {on_vehicle[0]} appeared on the vehicle at t = {sim.t:.1f} s"
            break
        # The controllers see the measured state; outcomes (reached, collision) are judged on the true one.
        measured = sim.measure_held()
        rates = body_to_world_rate(measured[2], measured[3:6], NUMPY)
        step = planner.step(sim.t, measured[:3], perceived(measured),
                            velocity=(float(rates[0]), float(rates[1])))
        solves += int(step.solved)
        # The loop's own rule measures straight to the goal, as the mission does: the guide's cost-to-go
        # changes meaning when the guide flips between a way and none (a gap judged passable from one
        # cell and not from the next), which would restart any clock on it.
        left = sim.distance_to(scene.target)
        if left < best_left - stall_progress_m:
            best_left, best_left_t = left, sim.t
        if step.stalled or sim.t - best_left_t >= stall_timeout_s:
            outcome = "stalled"
            reason = (f"the planner reports no progress along its guide at t = {sim.t:.1f} s" if step.stalled
                      else f"no progress of {stall_progress_m} m in {stall_timeout_s} s at t = {sim.t:.1f} s")
            break
        no_way_since = (no_way_since if no_way_since is not None else sim.t) if step.guide == GUIDE_NO_WAY \
            else None
        if no_way_since is not None and sim.t - no_way_since >= stop_on_no_plan_s:
            outcome = "no_feasible_plan"
            reason = f"the guide finds no way to the goal for {stop_on_no_plan_s} s (t = {sim.t:.1f} s)"
            break
        if step.plan is not None:
            tracker.set_reference(PlanReference(extend_plan(step.plan, plan_extension_s), tracker.model))
            no_plan_since = None
        elif step.status == STATUS_NO_PLAN:
            no_plan_steps += 1
            if no_plan_since is None:
                no_plan_since = sim.t
                tracker.hold_station(measured[:3])
            elif sim.t - no_plan_since >= stop_on_no_plan_s:
                outcome, reason = "no_feasible_plan", f"no feasible plan for {stop_on_no_plan_s} s"
                break
        result = tracker.step(sim.t, measured)
        tracker.prepare()  # the next step's QP (TrackerParams.rti_split; else a no-op)
        tau = result.tau
        if not np.all(np.isfinite(tau)):
            non_finite += 1
            tau = np.zeros(3)
        sim.step(tau)
        positions.append(sim.x[:2].copy())
        if sim.collided:
            # An obstacle that came into existence inside the vehicle between two samples was
            # never seen by the planner: that is not a collision of the method.
            # (sim.contact_ids: every obstacle touched at any substep, also one that appeared on the
            # vehicle between two samples and was left again by the next sample.)
            unseen = sorted(sim.contact_ids - seen)
            if unseen and sim.contact_ids.isdisjoint(seen):
                outcome = "appeared_on_vehicle"
                reason = f"obstacle {unseen[0]} appeared on the vehicle before t = {sim.t:.1f} s"
            else:
                outcome, reason = "collision", f"clearance {sim.min_clearance:.3f} m at t = {sim.t:.1f} s"
            break
        if sim.distance_to(scene.target) <= goal_tolerance:
            outcome, reason = "reached", f"within {goal_tolerance} m at t = {sim.t:.1f} s"
            break
    run = _result(scene, outcome, reason, sim, solves, no_plan_steps, tracker, non_finite, started,
                  positions)
    run.sensed = sensed
    return run


def _result(scene: Scene, outcome: str, reason: str, sim: Simulator, solves: int, no_plan_steps: int,
            tracker: LmpcTracker, non_finite: int, started: float,
            positions: list[np.ndarray]) -> ClosedLoopResult:
    return ClosedLoopResult(
        scene=scene.name,
        outcome=outcome,
        reason=reason,
        steps=sim.steps,
        sim_time=sim.t,
        min_clearance=sim.min_clearance,
        final_distance=sim.distance_to(scene.target),
        planner_solves=solves,
        no_feasible_plan_steps=no_plan_steps,
        tracker_fallbacks=tracker.fallback_count,
        non_finite_outputs=non_finite,
        wall_time=time.perf_counter() - started,
        positions=np.array(positions),
    )


__all__ = ["ClosedLoopResult", "run_closed_loop"]

