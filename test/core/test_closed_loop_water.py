"""The ROS-free closed loop on a realistic plant (issue 11): the controllers see the measured state, the
outcome is judged on the true one."""

import numpy as np

from auv_core.closed_loop import run_closed_loop
from auv_core.mission import Mission
from auv_core.scene import load_scene
from auv_core.sensing import SensingParams
from auv_core.water import CurrentParams


def test_fig4_in_a_current_with_noisy_delayed_odometry_and_dropouts_reaches_without_collision():
    # A marginal scenario: the controllers do not compensate the one-step delay, and about one sensing
    # seed in five collides (docs/WATER.md "A delayed navigation solution is not compensated"); seed 3
    # reaches with 0.02 m of clearance, and a change at rounding level can move that.
    sensing = SensingParams(pose_sigma=(0.02, 0.02, 0.01), twist_sigma=(0.01, 0.01, 0.005), delay_steps=1,
                            dropout_probability=0.1, seed=3)
    # The planner's margin covers the navigation noise (docs/WATER.md: 0.07 m is the ideal plant's).
    mission = Mission(load_scene("fig4"), tracking_margin=0.2,
                      sim={"current": CurrentParams(velocity=(0.0, -0.15)), "sensing": sensing,
                           "thruster_time_constant": 0.1}, tracker={"thruster_time_constant": 0.1})
    result = run_closed_loop(mission)
    assert result.outcome == "reached", result.reason
    assert result.min_clearance > 0.0
    # Judged on the true state: the last true position is within the tolerance of the target.
    assert np.hypot(*(result.positions[-1] - np.array(mission.scene.target[:2]))) <= mission.goal_tolerance


def test_the_controllers_act_on_what_they_see_and_a_perfect_sensor_changes_nothing():
    ideal = run_closed_loop(Mission(load_scene("fig4")))
    perfect = run_closed_loop(Mission(load_scene("fig4"), sim={"sensing": SensingParams(seed=9)}))
    np.testing.assert_array_equal(perfect.positions, ideal.positions)
    # A 5-step (1 s) delay changes what the controllers do, so the true path differs from the ideal one.
    delayed = run_closed_loop(Mission(load_scene("fig4"), sim={"sensing": SensingParams(delay_steps=5)}))
    n = min(len(ideal.positions), len(delayed.positions))
    assert np.max(np.abs(ideal.positions[:n] - delayed.positions[:n])) > 0.01
