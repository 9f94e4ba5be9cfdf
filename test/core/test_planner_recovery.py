"""Plans the vehicle can follow (docs/PLANNING.md): the recovery of a vehicle with inertia.

Seed 200230 (appearing obstacles p = 0.15) collided in the closed loop: obstacle 2, static since t = 0,
starts moving at t = 3.418 s towards the vehicle passing 0.075 m from it at 0.82 m/s. The planner's
kinematic model reversed at once (−0.72 m/s: the only sequence clear of the inflated circles
r_j + r_auv), the vehicle (≈ 284 kg of surge inertia) could not: 0.23 m off that plan at t = 3.8 and
in contact at 4.0, while a forward escape turning away keeps the hull ≥ 0.06 m clear.
"""

import math

import numpy as np
import pytest

from auv_core.backend import NUMPY
from auv_core.closed_loop import run_closed_loop
from auv_core.config import Vehicle
from auv_core.mission import Mission
from auv_core.models import body_to_world_rate, rk4_step, unicycle_rhs
from auv_core.obstacles import ObstacleState as Obs
from auv_core.plan import Plan
from auv_core.planner import STATUS_FOLLOWING, EventTriggeredPlanner, PlannerParams, shared_ocp
from auv_core.planner_guesses import limit_surge_rate
from auv_core.scene import obstacles_at, random_scene
from auv_core.trigger import CAUSE_OFF_PLAN

SEED = 200230
# The plant's states (x, y, ψ, u, v, r) of the closed loop before the fix, at the solve that chose the
# reversal (t = 3.6 s, cause hazard_departed) and at the one before it (t = 3.4 s).
X_34 = (-0.541, 0.012, -0.209, 0.787, 0.132, -0.993)
X_36 = (-0.386, -0.027, -0.229, 0.817, -0.151, 0.76)


def world_velocity(x):
    rates = body_to_world_rate(x[2], np.asarray(x[3:6]), NUMPY)
    return float(rates[0]), float(rates[1])


def path_gaps(plan, obstacles, r_auv, substeps=10):
    """Hull-to-surface distances (points, obstacles) along the plan's inputs from its first pose, the
    obstacles at constant velocity: recomputed here with the model, independent of the planner."""
    pose, h = plan.poses[0].copy(), (plan.times[1] - plan.times[0]) / substeps
    o = np.array([(*ob.center, *ob.velocity, ob.radius) for ob in obstacles]).reshape(-1, 5)
    rows, t = [], 0.0
    for u in plan.inputs:
        for _ in range(substeps):
            pose = rk4_step(unicycle_rhs, pose, u, h)
            t += h
            d = np.hypot(pose[0] - o[:, 0] - o[:, 2] * t, pose[1] - o[:, 1] - o[:, 3] * t)
            rows.append(d - o[:, 4] - r_auv)
    return np.array(rows)


def seed_200230_planner():
    scene = random_scene(SEED, appear_probability=0.15)
    mission = Mission(scene)
    planner = EventTriggeredPlanner(mission.planner_params, target=scene.target,
                                    fixed_point=mission.fixed_point)
    return scene, planner


@pytest.mark.parametrize("guidance", [False, True])
def test_seed_200230_closed_loop_is_collision_free(guidance):
    scene = random_scene(SEED, appear_probability=0.15)
    result = run_closed_loop(Mission(scene, planner={"guidance": guidance}))
    if not guidance:  # the paper's planner, where the collision was: reached, clear
        assert result.outcome == "reached", result.reason
        assert result.min_clearance > 0.0
    else:  # with the guide the path differs, and an obstacle appears on it (5.8 s): never a collision
        assert result.outcome in ("reached", "appeared_on_vehicle"), result.reason


@pytest.mark.parametrize("measured", [True, False])
def test_the_seed_200230_situation_gets_a_plan_the_vehicle_can_follow(measured):
    # The very situation the old planner met: given the measured velocity, the first planned speed is
    # one the vehicle can reach in one sample, and the plan passes the obstacle forwards, going at most
    # escape_depth into its inflated circle and staying clear of the hull by more than the old
    # run's whole margin. Without a measured velocity (the planner-only run: the vehicle does what it
    # is told) the planner is the kinematic one of SPEC §1, unchanged: it reverses at once.
    scene, planner = seed_200230_planner()
    params = planner.params
    for t, x in ((3.4, X_34), (3.6, X_36)):
        velocity = world_velocity(x) if measured else None
        step = planner.step(t, x[:3], obstacles_at(scene, t), velocity=velocity)
    assert step.cause == "hazard_departed" and step.plan is not None
    v_now = X_36[3]  # the world velocity along the heading: the surge speed u
    obstacles = obstacles_at(scene, 3.6)
    if not measured:
        assert step.command[0] < -0.5  # the kinematic model's instant reversal, as before
        return
    assert abs(step.command[0] - v_now) <= params.surge_accel_max * params.T + 1e-9
    assert step.command[0] > 0.0  # forward, past the obstacle
    planned = path_gaps(step.plan, obstacles, params.r_auv)
    assert planned.min() >= -params.escape_depth - 1e-6
    hull = path_gaps(step.plan, obstacles, Vehicle.radius)
    assert hull.min() > 0.05


def test_first_planned_speed_is_reachable_from_the_measured_one():
    # An open sea, the vehicle at rest: the kinematic planner starts at v_max at once; given the
    # measured velocity, v_0 ≤ a_max·T and the rest of the plan is free to reach v_max.
    params = PlannerParams()
    dv = params.surge_accel_max * params.T
    kinematic = EventTriggeredPlanner(params, target=(3.0, 0.0, 0.0)).step(0.0, (0.0, 0.0, 0.0), [])
    assert kinematic.command[0] == pytest.approx(params.v_max)
    at_rest = EventTriggeredPlanner(params, target=(3.0, 0.0, 0.0)).step(0.0, (0.0, 0.0, 0.0), [],
                                                                        velocity=(0.0, 0.0))
    assert 0.0 < at_rest.command[0] <= dv + 1e-9
    assert at_rest.plan.inputs[:, 0].max() > dv + 0.1
    # reversing is bounded the same way: going 0.6 m/s forward, the first speed is ≥ 0.6 − a_max·T
    planner = EventTriggeredPlanner(params, target=(-3.0, 0.0, 0.0))
    backwards = planner.step(0.0, (0.0, 0.0, 0.0), [], velocity=(0.6, 0.0))
    assert backwards.command[0] >= 0.6 - dv - 1e-9
    unbounded = EventTriggeredPlanner(PlannerParams(surge_accel_max=None), target=(3.0, 0.0, 0.0))
    free = unbounded.step(0.0, (0.0, 0.0, 0.0), [], velocity=(0.0, 0.0))
    assert free.command[0] == pytest.approx(params.v_max)


def test_off_plan_vehicle_triggers_a_solve_and_one_on_plan_does_not():
    params = PlannerParams()
    planner = EventTriggeredPlanner(params, target=(3.0, 0.0, 0.0))
    first = planner.step(0.0, (0.0, 0.0, 0.0), [])
    # exactly on the plan (the planner-only run): no event, e(t) = 0
    on = planner.step(params.T, first.plan.poses[1], [])
    assert on.status == STATUS_FOLLOWING and on.plan_deviation == pytest.approx(0.0, abs=1e-12)
    # a little off (tracking error): still no event
    pose = first.plan.poses[2] + (0.0, 0.05, 0.0)
    near = planner.step(2 * params.T, pose, [])
    assert near.status == STATUS_FOLLOWING and near.plan_deviation == pytest.approx(0.05)
    # farther than off_plan_distance: re-solve from where the vehicle is
    pose = first.plan.poses[3] + (-0.15, 0.0, 0.0)
    off = planner.step(3 * params.T, pose, [])
    assert off.solved and off.cause == CAUSE_OFF_PLAN and off.plan is not None
    assert off.plan_deviation == pytest.approx(0.15)
    assert np.allclose(off.plan.poses[0], pose)
    quiet = EventTriggeredPlanner(PlannerParams(off_plan_distance=None), target=(3.0, 0.0, 0.0))
    start = quiet.step(0.0, (0.0, 0.0, 0.0), [])
    assert quiet.step(params.T, start.plan.poses[1] + (0.0, 0.5, 0.0), []).status == STATUS_FOLLOWING


@pytest.mark.parametrize("psi, dy", [(-0.229, 0.0), (-0.229, 0.02), (0.0, 0.0), (0.0, 0.02)])
def test_nothing_clear_for_a_vehicle_that_cannot_stop_at_once_is_not_a_stop(psi, dy):
    # Going 0.8 m/s, an obstacle closing in from ahead-left, (just) inside or outside the inflated
    # circle r_j + r_auv: no sequence the vehicle can follow (its speed changing at most a_max·T per
    # sample) stays out of the circle. The kinematic planner reversed at once (clear on paper, not
    # followable); stopping is not followable either. The plan returned is the least intruding
    # followable one, flagged evasive: never deeper than braking at a_max (the ramped stop).
    params = PlannerParams(r_auv=0.17)
    dv = params.surge_accel_max * params.T
    velocity = (0.8 * math.cos(psi), 0.8 * math.sin(psi))
    planner = EventTriggeredPlanner(params, target=(4.0, 0.0, 0.0))
    planner.step(0.0, (-0.16, 0.0, psi), [], velocity=velocity)
    obstacle = Obs(2, (0.196, 0.4155 - dy), 0.2846, velocity=(-0.111, -0.067))
    step = planner.step(params.T, (0.0, 0.0, psi), [obstacle], velocity=velocity)
    assert step.status == "evasive_plan" and step.plan is not None, step
    assert step.solver_status.startswith("evasive_least_intrusion")
    assert step.command[0] >= 0.8 - dv - 1e-9
    start = min(0.0, math.dist((0.0, 0.0), obstacle.center) - obstacle.radius - params.r_auv)
    depth = start - path_gaps(step.plan, [obstacle], params.r_auv).min()  # how much deeper it goes
    brake = limit_surge_rate(np.zeros((params.N_p, 2)), 0.8, dv)
    braking = Plan(step.plan.times, step.plan.poses, brake)
    brake_depth = start - path_gaps(braking, [obstacle], params.r_auv).min()
    assert depth <= brake_depth + 1e-6


def test_the_ocp_bounds_the_first_speed_when_asked():
    params = PlannerParams()
    ocp = shared_ocp(params)
    lb, ub = ocp.input_bounds((0.1, 0.5))
    assert (lb[0], ub[0]) == (0.1, 0.5)
    assert np.array_equal(lb[1:], ocp.lbw[1:]) and np.array_equal(ub[1:], ocp.ubw[1:])
    assert ocp.input_bounds((-2.0, 2.0))[0][0] == -params.v_max  # never wider than the box
    assert ocp.input_bounds() == (ocp.lbw, ocp.ubw)
    for iterations in (1, 10):
        sol = ocp.solve((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), 0, [], None, max_iter=iterations, bounds=(lb, ub))
        assert 0.1 - 1e-9 <= sol.inputs[0, 0] <= 0.5 + 1e-9 and sol.inputs[1:, 0].max() > 0.5
    p_vec, active = ocp.parameter_vector((0.0, 0.0, 0.0), (3.0, 0.0, 0.0), 0, [])
    _, _, w, _, _ = ocp.solve_sqp(np.zeros(ocp.n_u), p_vec, active, 10, (lb, ub))
    assert 0.1 - 1e-9 <= w[0] <= 0.5 + 1e-9


def test_guesses_ramp_from_the_measured_speed():
    guess = np.array([[-0.8, 0.1], [-0.8, 0.2], [0.8, 0.3], [0.8, 0.4]])
    ramped = limit_surge_rate(guess, 0.8, 0.4)
    assert np.allclose(ramped[:, 0], [0.4, 0.0, 0.4, 0.8]) and np.allclose(ramped[:, 1], guess[:, 1])
    assert np.allclose(guess[:, 0], [-0.8, -0.8, 0.8, 0.8])  # the input is not modified


@pytest.mark.parametrize("field, value", [("surge_accel_max", 0.0), ("off_plan_distance", -0.1)])
def test_new_params_are_validated(field, value):
    with pytest.raises(ValueError, match=f"PlannerParams.{field}"):
        PlannerParams(**{field: value})
