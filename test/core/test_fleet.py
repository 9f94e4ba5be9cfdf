"""Fleets (docs/FLEETS.md): the vehicles list, the others as obstacles, plan-based prediction and its
fallbacks, contacts between samples, and the ROS-free fleet loop."""

import math
from dataclasses import replace

import numpy as np
import pytest

from auv_core.fleet import (
    PRED_BENT,
    PRED_CV,
    PRED_DISAGREES,
    PRED_PLAN,
    PRED_STALE,
    PRED_TOO_FAST,
    PlanSharingParams,
    fleet_missions,
    hull_circles,
    pair_clearance,
    random_fleet_scene,
    run_fleet,
    vehicle_obstacle,
    vehicle_obstacle_id,
)
from auv_core.plan import Plan
from auv_core.scene import (
    VEHICLE_OBSTACLE_ID_BASE,
    SceneError,
    load_scene,
    parse_scene,
    scene_to_dict,
    vehicle_scene,
)
from auv_core.simulator import Simulator
from auv_core.sonar import SonarParams

FLEET = {
    "name": "f",
    "vehicles": [
        {"name": "alpha", "start": [-3.0, 0.0, 0.0], "target": [3.0, 0.0, 0.0]},
        {"name": "bravo", "start": [3.0, 0.0, 3.14], "target": [-3.0, 0.0, 3.14], "radius": 0.2},
    ],
    "obstacles": [{"id": 1, "center": [0.0, 2.0], "radius": 0.3}],
}


def test_fleet_form_gives_each_vehicle_its_own_scene_and_single_form_is_a_fleet_of_one():
    scene = parse_scene(FLEET)
    assert [v.name for v in scene.fleet] == ["alpha", "bravo"] and scene.is_fleet
    bravo = vehicle_scene(scene, 1)
    assert bravo.start == (3.0, 0.0, 3.14) and bravo.auv_radius == 0.2 and not bravo.is_fleet
    assert bravo.obstacles == scene.obstacles and bravo.name == "f:bravo"
    assert [m.vehicle.radius for m in fleet_missions(scene)] == [0.1, 0.2]
    assert parse_scene(scene_to_dict(scene)).vehicles == scene.vehicles
    single = load_scene("fig4")
    assert len(single.fleet) == 1 and single.fleet[0].name == "" and vehicle_scene(single, 0) is single


@pytest.mark.parametrize("change, message", [
    ({"start": [0.0, 0.0, 0.0]}, "field 'start' is given beside 'vehicles'"),
    ({"vehicles": []}, "field 'vehicles' must be a non-empty list"),
    ({"vehicles": [{"name": "Alpha", "start": [0, 0, 0], "target": [1, 0, 0]}]},
     "field 'vehicles[0].name' must match"),
    ({"vehicles": [{"name": "a", "start": [0, 0, 0], "target": [1, 0, 0]},
                   {"name": "a", "start": [0, 3, 0], "target": [1, 3, 0]}]}, "repeats the name 'a'"),
    ({"vehicles": [{"name": "a", "start": [0, 0, 0], "target": [1, 0, 0]},
                   {"name": "b", "start": [0.15, 0, 0], "target": [1, 3, 0]}]},
     "field 'vehicles[1].start' [0.15, 0.0, 0.0] overlaps the start of 'a'"),
    ({"vehicles": [{"name": "a", "start": [0, 0, 0], "target": [1, 0, 0], "radius": -1}]},
     "field 'vehicles[0].radius' must be > 0, got -1"),
    ({"obstacles": [{"id": VEHICLE_OBSTACLE_ID_BASE, "center": [0, 2], "radius": 0.3}]},
     "the ids a fleet's vehicles get as obstacles"),
])
def test_bad_vehicles_are_refused_naming_field_and_value(change, message):
    with pytest.raises(SceneError, match=None) as err:
        parse_scene({**FLEET, **change}, source="x.yaml")
    assert message in str(err.value) and str(err.value).startswith("x.yaml: ")


def _straight_plan(t0, p0, velocity, steps=10, T=0.2):
    times = t0 + T * np.arange(steps + 1)
    poses = np.column_stack([p0[0] + velocity[0] * (times - t0), p0[1] + velocity[1] * (times - t0),
                             np.full(steps + 1, math.atan2(velocity[1], velocity[0]))])
    return Plan(times, poses)


def test_a_fresh_agreeing_plan_predicts_where_the_vehicle_goes_and_a_bad_one_falls_back():
    on = PlanSharingParams(enabled=True)
    # Seen at rest (constant velocity: stays) but its plan says it leaves north at 0.5 m/s.
    plan = _straight_plan(10.0, (1.0, 2.0), (0.0, 0.5))
    ob, how = vehicle_obstacle(3, 10.4, (1.0, 2.2), (0.0, 0.0), 0.17, plan, 2.0, on)
    assert how == PRED_PLAN and ob.id == vehicle_obstacle_id(3)
    assert ob.velocity == pytest.approx((0.0, 0.5)) and ob.radius == pytest.approx(0.17)
    cases = [
        ((10.4, (1.0, 2.2), plan, PlanSharingParams()), PRED_CV),             # sharing off
        ((10.4, (1.0, 2.2), None, on), PRED_CV),                              # no plan heard
        ((12.6, (1.0, 3.3), plan, on), PRED_STALE),                           # older than max_age / over
        ((10.4, (1.0, 3.2), plan, on), PRED_DISAGREES),                       # 1 m from where it is seen
        ((11.9, (1.0, 2.95), plan, on), PRED_BENT),                           # too little of it left
    ]
    for (t, seen, p, sharing), expected in cases:
        ob, how = vehicle_obstacle(3, t, seen, (0.0, 0.0), 0.17, p, 2.0, sharing)
        assert how == expected and ob.velocity == (0.0, 0.0) and ob.center == seen, (expected, how)
    # A plan turning hard is no line: its circle would grow beyond use, so constant velocity.
    times = 10.0 + 0.2 * np.arange(11)
    turning = Plan(times, np.column_stack([np.cos(times - 10.0), np.sin(times - 10.0), times]))
    assert vehicle_obstacle(0, 10.0, (1.0, 0.0), (0.0, 0.0), 0.17, turning, 2.0, on)[1] == PRED_BENT
    # A forged plan that starts where the vehicle is and says it leaves at 10 m/s clears nothing.
    leaving = _straight_plan(10.0, (1.0, 2.0), (10.0, 0.0))
    ob, how = vehicle_obstacle(3, 10.0, (1.0, 2.0), (0.0, 0.0), 0.17, leaving, 2.0, on)
    assert how == PRED_TOO_FAST and ob.velocity == (0.0, 0.0)


def test_vehicle_contact_between_samples_is_detected():
    # Two vehicles crossing one point mid-step: the samples at the ends are 1.4 m apart.
    s = np.linspace(0.0, 1.0, 11)[:, None]
    a = np.hstack([-0.5 + s, 0.0 * s])
    b = np.hstack([0.0 * s, -0.5 + s])
    assert pair_clearance(a[[0, -1]], b[[0, -1]], 0.1, 0.1) > 0.4
    assert pair_clearance(a, b, 0.1, 0.1) == pytest.approx(-0.2)


def test_a_vehicles_sonar_sees_the_other_vehicles_hull_at_its_true_position():
    scene = parse_scene(FLEET)
    exact = SonarParams(enabled=True, range_sigma=0.0, dropout_probability=0.0, false_return_probability=0.0)
    sims = [Simulator(m.scene, replace(m.sim_params, sonar=exact)) for m in fleet_missions(scene)]
    sims[1].x[:2] = (1.0, 0.5)  # bravo (hull 0.2 m) has moved: the sonar sees it where it truly is
    others = hull_circles(sims, 0)
    assert [(o.id, o.center, o.radius) for o in others] == [(vehicle_obstacle_id(1), (1.0, 0.5), 0.2)]
    seen, blind = sims[0].scan(others), Simulator(sims[0].scene, sims[0].params).scan()
    bearing = math.atan2(0.5, 4.0)  # alpha at (-3, 0) heading east
    beam = int(np.argmin(np.abs(seen.angles - bearing)))
    assert seen.ranges[beam] == pytest.approx(math.hypot(4.0, 0.5) - 0.2, abs=0.01)
    assert math.isinf(blind.ranges[beam])  # without the others the beam sees open water
    # Only bravo's beams changed, and none sees alpha itself (it is not in its own picture).
    changed = np.flatnonzero(seen.ranges != blind.ranges)
    assert changed.size > 0 and np.all(np.abs(seen.angles[changed] - bearing) < 0.06)


def test_head_on_pair_gives_way_and_both_reach():
    r = run_fleet(load_scene("headon2"))
    assert [v.outcome for v in r.vehicles] == ["reached", "reached"], [v.reason for v in r.vehicles]
    assert r.inter_vehicle_collisions == 0 and r.min_inter_vehicle > 0.0
    # They were 5 cm off one line: both left it by more than their hulls to pass.
    assert max(abs(p[1]) for v in r.vehicles for p in v.positions) > 0.2


def test_random_fleet_scenes_are_valid_scenes():
    for seed, n in ((0, 2), (1, 6)):
        scene = random_fleet_scene(seed, n)
        assert len(scene.vehicles) == n
        assert parse_scene(scene_to_dict(scene)).vehicles == scene.vehicles  # passes the validation
