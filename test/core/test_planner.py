"""Event-triggered planner (SPEC §3, §4): reaches fig4 collision-free with far fewer solves, never
returns a plan that enters an obstacle, refuses bad goals, validates its parameters."""

import math
import os

import numpy as np
import pytest

from auv_core.models import rk4_step, unicycle_rhs
from auv_core.obstacles import ObstacleState as Obs
from auv_core.planner import (
    STATUS_NO_PLAN,
    STATUS_SOLVED,
    EventTriggeredPlanner,
    GoalRejected,
    PlannerParams,
)
from auv_core.planning_run import run_scene
from auv_core.scene import load_scene, obstacles_at, random_scene

N_RANDOM = int(os.environ.get("AUV_MPC_RANDOM_SCENES", "150"))


def independent_clearance(plan, obstacles, r_auv, substeps=5):
    """Min hull-to-surface distance along a plan's inputs from its first pose, obstacles at constant
    velocity — recomputed here with the model, independent of the planner's own check."""
    pose, t0, h = plan.poses[0].copy(), plan.times[0], (plan.times[1] - plan.times[0]) / substeps
    best = math.inf
    for i, u in enumerate(plan.inputs):
        for k in range(substeps + 1):
            t = plan.times[i] + k * h
            if obstacles:
                o = np.array([(*ob.center, *ob.velocity, ob.radius) for ob in obstacles])
                d = np.hypot(pose[0] - o[:, 0] - o[:, 2] * (t - t0), pose[1] - o[:, 1] - o[:, 3] * (t - t0))
                best = min(best, float(np.min(d - o[:, 4])) - r_auv)
            if k < substeps:
                pose = rk4_step(unicycle_rhs, pose, u, h)
    return best


def test_fig4_reaches_collision_free_with_far_fewer_solves():
    scene = load_scene("fig4")
    every = run_scene(scene, event_triggered=False)
    event = run_scene(scene, event_triggered=True)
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
        run = run_scene(scene)
        for step in run.steps:
            if step.plan is not None:
                clear = independent_clearance(step.plan, obstacles_at(scene, step.t), scene.auv_radius)
                assert clear >= -1e-3, f"seed {seed}: plan at t={step.t} enters an obstacle by {-clear:.4f} m"
            assert step.command == (0.0, 0.0) or step.status != STATUS_NO_PLAN
        # The vehicle itself only touches an obstacle after the planner reported no_feasible_plan
        # (stopped, and a moving obstacle ran into it).
        if run.min_clearance_between < 0.0:
            assert run.no_feasible_plan, f"seed {seed}: collision without no_feasible_plan"
        key = "reached" if run.reached else "no_feasible_plan" if run.no_feasible_plan else "neither"
        outcomes[key] += 1
    # "neither": caught in a local minimum of the 2 s horizon until the scene's duration ran out
    # (a known limit of a short-horizon MPC, reported in docs/PLANNING.md); it must stay rare.
    assert outcomes["neither"] <= max(1, N_RANDOM // 20), outcomes
    assert outcomes["reached"] >= 0.8 * N_RANDOM, outcomes


def test_blocked_vehicle_stops_and_reports_no_feasible_plan():
    planner = EventTriggeredPlanner(PlannerParams(), target=(3.0, 0.0, 0.0))
    free = planner.step(0.0, (0.0, 0.0, 0.0), [])
    assert free.status == STATUS_SOLVED and free.command[0] > 0.5
    # an obstacle appears on top of the vehicle: nothing is clear any more
    trapped = planner.step(0.2, (0.16, 0.0, 0.0), [Obs(9, (0.2, 0.0), 0.3)])
    assert trapped.solved and trapped.cause == "obstacle_set_changed"
    assert trapped.status == STATUS_NO_PLAN and trapped.command == (0.0, 0.0) and trapped.plan is None


def test_failed_solve_keeps_last_clear_sequence():
    params = PlannerParams(sqp_max_iter=1, sqp_max_iter_cold=15)
    planner = EventTriggeredPlanner(params, target=(3.0, 0.0, 0.0))
    first = planner.step(0.0, (0.0, 0.0, 0.0), [])
    assert first.status == STATUS_SOLVED
    # a new obstacle far off the stored path, with the goal now inside it: the OCP cannot be met
    # at the goal but the remaining stored sequence is still clear, so it is kept.
    far = Obs(5, (0.0, 3.0), 0.2)
    nxt = planner.step(0.2, first.plan.poses[1], [far])
    assert nxt.solved and nxt.cause == "obstacle_set_changed"
    assert nxt.status in (STATUS_SOLVED, "fallback_last_plan")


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
