"""Event-triggered planner (SPEC §3, §4): reaches fig4 collision-free with far fewer solves, never
returns a plan that enters an obstacle, refuses bad goals, validates its parameters."""

import math
import os

import numpy as np
import pytest

from auv_core.config import Vehicle
from auv_core.models import rk4_step, unicycle_rhs
from auv_core.obstacles import ObstacleState as Obs
from auv_core.plan import Plan
from auv_core.planner import (
    STATUS_FALLBACK,
    STATUS_NO_PLAN,
    STATUS_SOLVED,
    EventTriggeredPlanner,
    GoalRejected,
    PlannerParams,
)
from auv_core.planning_run import planning_mission, run_scene
from auv_core.scene import load_scene, obstacles_at, random_scene

N_RANDOM = int(os.environ.get("AUV_MPC_RANDOM_SCENES", "300"))


def independent_gaps(plan, obstacles, r_auv, substeps=5):
    """Hull-to-surface distances (points, obstacles) along a plan's inputs from its first pose, obstacles
    at constant velocity — recomputed here with the model, independent of the planner's own check."""
    pose, t0, h = plan.poses[0].copy(), plan.times[0], (plan.times[1] - plan.times[0]) / substeps
    o = np.array([(*ob.center, *ob.velocity, ob.radius) for ob in obstacles]).reshape(-1, 5)
    rows = []
    for i, u in enumerate(plan.inputs):
        for k in range(substeps + 1):
            t = plan.times[i] + k * h
            d = np.hypot(pose[0] - o[:, 0] - o[:, 2] * (t - t0), pose[1] - o[:, 1] - o[:, 3] * (t - t0))
            rows.append(d - o[:, 4] - r_auv)
            if k < substeps:
                pose = rk4_step(unicycle_rhs, pose, u, h)
    return np.array(rows)


def plan_intrusion(plan, obstacles, r_auv):
    """How far [m] a plan goes into an obstacle (hull r_auv) beyond where it starts: 0 if it never
    enters one. An obstacle that already holds the first pose (it moved onto the vehicle) may only be
    left: the plan must not come closer to it than it starts."""
    if not obstacles:
        return 0.0
    gaps = independent_gaps(plan, obstacles, r_auv)
    allowed = np.minimum(gaps[0], 0.0)
    return float(max(0.0, np.max(allowed - gaps)))


def obstacle_arrived_on_vehicle(run, scene):
    """Whether an obstacle appeared (was absent one sample before) already overlapping the vehicle."""
    for k, t in enumerate(run.times[1:], start=1):
        before = {o.id for o in obstacles_at(scene, run.times[k - 1])}
        for o in obstacles_at(scene, t):
            if o.id not in before and math.dist(run.poses[k][:2], o.center) < o.radius + Vehicle.radius:
                return True
    return False


def contact_follows_a_velocity_change(run, scene):
    """Whether each sample where the vehicle touches an obstacle comes right after that obstacle changed
    its velocity (started moving or turned) within one sample: the plan was clear of the prediction,
    the obstacle broke it before the next solve could react."""
    touched = False
    for k, t in enumerate(run.times[1:], start=1):
        for o in obstacles_at(scene, t):
            if math.dist(run.poses[k][:2], o.center) - o.radius - Vehicle.radius >= 0.0:
                continue
            touched = True
            prev = {p.id: p for p in obstacles_at(scene, run.times[k - 1])}
            if o.id not in prev or prev[o.id].velocity == o.velocity:
                return False
    return touched


def test_fig4_reaches_collision_free_with_far_fewer_solves():
    scene = load_scene("fig4")
    every = run_scene(planning_mission(scene, event_triggered=False))
    event = run_scene(planning_mission(scene, event_triggered=True))
    for run in (every, event):
        assert run.reached and not run.no_feasible_plan
        assert run.min_clearance_between > 0.0
    assert event.solves * 6 <= every.solves
    causes = event.solves_by_cause()
    assert causes.get("hazard_departed", 0) >= 1  # the obstacles starting to move were noticed
    assert set(causes) <= {"initial", "hazard_departed", "sequence_exhausted", "obstacle_set_changed"}
    plans = [s.plan for s in event.steps if s.plan is not None]
    n_p = PlannerParams().N_p
    assert plans and all(len(p) == n_p + 1 and p.inputs.shape == (n_p, 2) for p in plans)


def test_random_scenes_never_plan_into_an_obstacle():
    outcomes = {"reached": 0, "no_feasible_plan": 0, "neither": 0}
    for seed in range(N_RANDOM):
        scene = random_scene(seed)
        run = run_scene(planning_mission(scene))
        for step in run.steps:
            if step.plan is not None:
                depth = plan_intrusion(step.plan, obstacles_at(scene, step.t), Vehicle.radius)
                assert depth <= 1e-3, f"seed {seed}: plan at t={step.t} enters an obstacle by {depth:.4f} m"
            assert step.command == (0.0, 0.0) or step.status != STATUS_NO_PLAN
        # The vehicle itself only touches an obstacle after the planner reported no_feasible_plan
        # (stopped, and a moving obstacle ran into it) or when an obstacle appeared on top of it.
        if run.min_clearance_between < 0.0:
            assert (run.no_feasible_plan or obstacle_arrived_on_vehicle(run, scene)
                    or contact_follows_a_velocity_change(run, scene)), \
                f"seed {seed}: collision without no_feasible_plan"
        key = "reached" if run.reached else "no_feasible_plan" if run.no_feasible_plan else "neither"
        outcomes[key] += 1
    # "neither": caught in a local minimum of the 2 s horizon until the scene's duration ran out
    # (a known limit of a short-horizon MPC, reported in docs/PLANNING.md); it must stay rare.
    assert outcomes["neither"] <= max(1, N_RANDOM // 50), outcomes
    assert outcomes["reached"] >= 0.95 * N_RANDOM, outcomes


def test_unavoidable_obstacle_stops_and_reports_no_feasible_plan():
    planner = EventTriggeredPlanner(PlannerParams(), target=(3.0, 0.0, 0.0))
    free = planner.step(0.0, (0.0, 0.0, 0.0), [])
    assert free.status == STATUS_SOLVED and free.command[0] > 0.5
    # a large obstacle closing head-on at 2 m/s: no path of the vehicle (0.8 m/s) escapes it in 2 s
    wall = Obs(9, (1.5, 0.0), 1.0, velocity=(-2.0, 0.0))
    trapped = planner.step(0.2, free.plan.poses[1], [wall])
    assert trapped.solved and trapped.cause == "obstacle_set_changed"
    assert trapped.status == STATUS_NO_PLAN and trapped.command == (0.0, 0.0) and trapped.plan is None


def test_obstacle_on_top_of_the_vehicle_is_only_left():
    planner = EventTriggeredPlanner(PlannerParams(), target=(3.0, 0.0, 0.0))
    planner.step(0.0, (0.0, 0.0, 0.0), [])
    # an obstacle appears on top of the vehicle: a returned plan may only lead away from it
    on_top = [Obs(9, (0.2, 0.05), 0.3)]
    step = planner.step(0.2, (0.16, 0.0, 0.0), on_top)
    assert step.solved
    if step.plan is not None:
        gaps = independent_gaps(step.plan, on_top, planner.params.r_auv)[:, 0]
        assert np.all(gaps >= gaps[0] - 1e-6) and gaps[-1] > gaps[0] + 0.05
    else:
        assert step.status == STATUS_NO_PLAN and step.command == (0.0, 0.0)


def test_stopped_vehicle_evades_an_approaching_obstacle():
    # Stopped in a pocket (a wall east and north), an obstacle coming from the west at 0.2 m/s, the
    # warm start pointing into the wall: the first Gauss-Newton step fails there (the planner before
    # the recovery reported no_feasible_plan and stood still); the recovery finds a way out that is
    # clear of the whole prediction.
    params = PlannerParams()
    planner = EventTriggeredPlanner(params, target=(3.0, 0.0, 0.0))
    planner.step(0.0, (0.0, 0.0, 0.0), [])
    obstacles = [Obs(1, (0.5, 0.0), 0.2), Obs(2, (0.45, 0.4), 0.2), Obs(4, (0.45, -0.4), 0.2),
                 Obs(5, (0.0, 0.55), 0.2), Obs(3, (-0.7, 0.0), 0.3, velocity=(0.2, 0.0))]
    step = planner.step(0.2, (0.0, 0.0, 0.0), obstacles, velocity=(0.0, 0.0))
    assert step.plan is not None and step.status in (STATUS_SOLVED, "evasive_plan"), step
    gaps = independent_gaps(step.plan, obstacles, params.r_auv)
    assert float(gaps.min()) >= -1e-6  # standing still, the mover would reach the vehicle by 0.1 m


def test_failed_solve_keeps_last_clear_sequence():
    # A real failure: the real-time iteration boxed to a vanishing trust region cannot move its warm
    # start (the stored sequence padded by one step towards the target) off an obstacle that appears
    # just beyond the stored plan's end, and without the recovery nothing else is tried. The stored
    # remainder itself stays 5 cm clear of it, so the planner keeps following it.
    params = PlannerParams(recovery=False, rti_trust=True, sqp_trust=1e-9)
    planner = EventTriggeredPlanner(params, target=(3.0, 0.0, 0.0))
    first = planner.step(0.0, (0.0, 0.0, 0.0), [])
    assert first.status == STATUS_SOLVED
    end = first.plan.poses[-1]
    beyond = Obs(5, (end[0] + 0.35, end[1]), 0.2)  # 0.05 m from the stored plan's end (hull 0.1 m)
    nxt = planner.step(0.2, first.plan.poses[1], [beyond])
    assert nxt.solved and nxt.cause == "obstacle_set_changed"
    assert nxt.status == STATUS_FALLBACK and nxt.plan is None
    assert nxt.solver_status.endswith("not_clear")  # the solver's own verdict, not a shortcut
    assert nxt.command == tuple(first.plan.inputs[1])  # the stored sequence goes on
    assert planner.plan is first.plan
    remaining = independent_gaps(Plan(first.plan.times[1:], first.plan.poses[1:], first.plan.inputs[1:]),
                                 [beyond], params.r_auv)
    assert remaining.min() > 0.0


def test_goal_inside_obstacle_is_refused_with_reason():
    planner = EventTriggeredPlanner(PlannerParams())
    with pytest.raises(GoalRejected, match="inside obstacle 3"):
        planner.set_goal((1.0, 1.0, 0.0), [Obs(3, (1.1, 1.0), 0.3)])
    assert planner.goal_problem((1.0, 1.0, 0.0), [Obs(3, (2.0, 1.0), 0.3)]) is None
    with pytest.raises(GoalRejected, match="finite"):
        planner.set_goal((math.nan, 0.0, 0.0))
    with pytest.raises(RuntimeError, match="no goal"):
        planner.step(0.0, (0.0, 0.0, 0.0), [])


@pytest.mark.parametrize("field, value", [("T", -0.2), ("N_p", 0), ("solver", "osqp"), ("beta_ratio", 1.5),
                                          ("Q", (1.0, 2.0)), ("v_max", 0.0)])
def test_params_validation_names_field_and_value(field, value):
    with pytest.raises(ValueError) as err:
        PlannerParams(**{field: value})
    assert f"PlannerParams.{field}" in str(err.value) and str(value)[:3] in str(err.value)
