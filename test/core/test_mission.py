"""The configuration spine: one Vehicle and one Timing, every component's parameters derived from them."""

import pytest

from auv_core.config import Timing, Vehicle, check_period
from auv_core.mission import Mission
from auv_core.models import FalconParams
from auv_core.planner_params import PlannerParams
from auv_core.scene import load_scene, parse_scene
from auv_core.simulator import SimParams
from auv_core.tracker import TrackerParams

BARE = {"name": "bare", "start": [0, 0, 0], "target": [3, 0, 0], "obstacles": []}


def test_one_period_reaches_planner_tracker_and_plant():
    m = Mission(load_scene("fig4"), timing=Timing(period=0.1, planner_horizon=12, tracker_horizon=8,
                                                   plant_substeps=4))
    assert m.planner_params.T == m.tracker_params.sample_time == m.sim_params.dt == 0.1
    assert (m.planner_params.N_p, m.tracker_params.horizon, m.sim_params.substeps) == (12, 8, 4)
    assert m.plan_extension_s == pytest.approx(0.8)  # the tracker's own horizon N·T unless set
    assert Mission(m.scene, plan_extension=0.0).plan_extension_s == 0.0


def test_defaults_are_declared_once_in_the_spine():
    assert PlannerParams().T == TrackerParams().sample_time == SimParams().dt == Timing().period
    assert PlannerParams().N_p == Timing().planner_horizon
    assert TrackerParams().horizon == Timing().tracker_horizon
    assert SimParams().substeps == Timing().plant_substeps
    assert SimParams().auv_radius == PlannerParams().r_auv == Vehicle().radius


def test_planner_plans_for_radius_plus_margin_and_the_plant_measures_the_hull():
    m = Mission(parse_scene(BARE), vehicle=Vehicle(radius=0.3), tracking_margin=0.05, goal_tolerance=0.2)
    assert m.planner_params.r_auv == pytest.approx(0.35)
    assert m.sim_params.auv_radius == 0.3
    assert m.planner_params.goal_tolerance == 0.2


def test_a_scene_radius_overrides_the_vehicle_radius_and_nothing_else():
    scene = parse_scene({**BARE, "auv_radius": 0.25})
    heavy = FalconParams(M_x=300.0)
    m = Mission(scene, vehicle=Vehicle(model=heavy, radius=0.1))
    assert m.vehicle.radius == 0.25 and m.vehicle.model is heavy
    assert m.sim_params.auv_radius == 0.25 and m.sim_params.falcon is heavy
    assert m.planner_params.r_auv == pytest.approx(0.25 + m.tracking_margin)
    # the shipped scenes leave the radius to the vehicle
    assert load_scene("fig4").auv_radius is None


@pytest.mark.parametrize("part, key, source", [("planner", "T", "timing.period"),
                                              ("planner", "r_auv", "vehicle.radius"),
                                              ("tracker", "sample_time", "timing.period"),
                                              ("sim", "dt", "timing.period")])
def test_overriding_a_derived_value_is_refused_naming_its_source(part, key, source):
    with pytest.raises(ValueError, match=f"Mission.{part}\\['{key}'\\] is derived from {source}"):
        Mission(parse_scene(BARE), **{part: {key: 1.0}})


def test_method_settings_pass_through_and_unknown_ones_are_refused():
    m = Mission(parse_scene(BARE), planner={"event_triggered": False}, tracker={"rho": 0.5})
    assert m.planner_params.event_triggered is False and m.tracker_params.rho == 0.5
    assert m.with_planner(solver="sqp-daqp").planner_params.solver == "sqp-daqp"
    with pytest.raises(ValueError, match="PlannerParams has no field 'v_maxx'"):
        Mission(parse_scene(BARE), planner={"v_maxx": 1.0})


def test_escape_depth_must_stay_below_the_collision_margin():
    with pytest.raises(ValueError, match=r"escape_depth \(0.03 m\) must be < collision_margin \(0.02 m\)"):
        PlannerParams(escape_depth=0.03)


def test_a_period_mismatch_names_both_values():
    check_period("planner", 0.2, "odometry", 0.2 + 1e-12)
    with pytest.raises(ValueError, match=r"planner has 0.1 s but odometry has 0.2 s"):
        check_period("planner", 0.1, "odometry", 0.2)


def test_spine_values_are_validated():
    with pytest.raises(ValueError, match="Timing.period must be > 0"):
        Timing(period=0.0)
    with pytest.raises(ValueError, match="Vehicle.radius must be > 0"):
        Vehicle(radius=-1.0)
    with pytest.raises(ValueError, match="Mission.tracking_margin must be >= 0"):
        Mission(parse_scene(BARE), tracking_margin=-0.1)
    with pytest.raises(ValueError, match="qp_sizes"):
        PlannerParams(qp_sizes=(0, 8))


def test_the_plant_model_is_separate_from_the_controllers_model():
    from auv_core.models import scaled_falcon

    plant = scaled_falcon(added_mass=1.2, damping=0.8)
    m = Mission(parse_scene(BARE), plant_model=plant)
    assert m.sim_params.falcon == plant and m.plant_falcon == plant
    assert m.vehicle.model == FalconParams()  # what the tracker is built with
    assert Mission(parse_scene(BARE)).sim_params.falcon == FalconParams()
    with pytest.raises(ValueError, match="plant_model"):
        Mission(parse_scene(BARE), plant_model="heavier")


def test_a_scenes_current_wins_over_a_sim_override():
    from auv_core.water import CurrentParams

    override = CurrentParams(velocity=(0.0, 0.3))
    with_current = parse_scene({**BARE, "current": {"velocity": [0.2, 0.0]}})
    assert Mission(with_current, sim={"current": override}).sim_params.current.velocity == (0.2, 0.0)
    assert Mission(parse_scene(BARE), sim={"current": override}).sim_params.current == override
    assert Mission(parse_scene(BARE)).sim_params.current.is_still_water


def test_the_planner_adds_the_navigation_uncertainty_to_its_hull():
    """Under 5 cm odometry and obstacle noise the planner keeps 2σ of the relative position's error
    more clearance (the realistic soak collided 13 times in 500 scenes with the tracking margin alone);
    the ideal sensor changes nothing."""
    import math

    from auv_core.sensing import SensingParams

    ideal = Mission(parse_scene(BARE))
    assert ideal.navigation_margin == 0.0
    assert ideal.planner_params.r_auv == Vehicle.radius + ideal.tracking_margin
    noisy = Mission(parse_scene(BARE), sim={"sensing": SensingParams(pose_sigma=(0.05, 0.03, 0.02),
                                                                     obstacle_position_sigma=0.05)})
    # The obstacles carry their own σ and the planner inflates each by it (docs/SENSING.md): the hull
    # keeps the odometry part; with the planner's inflation off, the hull takes both.
    assert noisy.navigation_margin == pytest.approx(2.0 * 0.05)
    assert noisy.planner_params.r_auv == pytest.approx(Vehicle.radius + 0.07 + 2.0 * 0.05)
    whole = Mission(noisy.scene, sim=noisy.sim, planner={"uncertainty_sigmas": 0.0})
    assert whole.planner_params.r_auv == pytest.approx(Vehicle.radius + 0.07 + 2.0 * math.hypot(0.05, 0.05))
    assert Mission(noisy.scene, sim=noisy.sim, uncertainty_sigmas=0.0).planner_params.r_auv == \
        ideal.planner_params.r_auv
    with pytest.raises(ValueError, match="Mission.uncertainty_sigmas"):
        Mission(parse_scene(BARE), uncertainty_sigmas=-1.0)
    with pytest.raises(ValueError, match="r_auv.*navigation_margin"):
        Mission(parse_scene(BARE), planner={"r_auv": 0.5})


def test_the_tracker_predicts_with_the_plants_thruster_lag_unless_told_otherwise():
    lagged = Mission(parse_scene(BARE), sim={"thruster_time_constant": 0.1})
    assert lagged.tracker_params.thruster_time_constant == 0.1
    rough = Mission(parse_scene(BARE), sim={"thruster_time_constant": 0.1},
                    tracker={"thruster_time_constant": 0.05})
    assert rough.tracker_params.thruster_time_constant == 0.05
    assert Mission(parse_scene(BARE)).tracker_params.thruster_time_constant == 0.0


def test_the_realistic_profile_gives_planner_margin_and_tracker_lag_from_the_plant():
    from auv_core.plant_profile import load_profile

    m = load_profile("realistic").mission(parse_scene(BARE))
    assert m.tracker_params.thruster_time_constant == m.sim_params.thruster_time_constant == 0.1
    assert m.navigation_margin == pytest.approx(2 * 0.05)  # the odometry part: the obstacles carry σ_o
    assert m.tracker_params.disturbance_estimation
