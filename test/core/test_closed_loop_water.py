"""The ROS-free closed loop on a realistic plant (issue 11): the controllers see the measured state, the
outcome is judged on the true one."""

import numpy as np
import pytest

from auv_core.closed_loop import run_closed_loop
from auv_core.mission import Mission
from auv_core.scene import load_scene
from auv_core.sensing import SensingParams
from auv_core.water import CurrentParams


def _fig4_in_a_current(seed: int, delay_steps: int) -> Mission:
    sensing = SensingParams(pose_sigma=(0.02, 0.02, 0.01), twist_sigma=(0.01, 0.01, 0.005),
                            delay_steps=delay_steps, dropout_probability=0.1, seed=seed)
    # The planner's margin covers the navigation noise (docs/WATER.md: 0.07 m is the ideal plant's).
    return Mission(load_scene("fig4"), tracking_margin=0.2,
                   sim={"current": CurrentParams(velocity=(0.0, -0.15)), "sensing": sensing,
                        "thruster_time_constant": 0.1}, tracker={"thruster_time_constant": 0.1})


def test_fig4_in_a_current_with_noisy_odometry_and_dropouts_reaches_without_collision():
    mission = _fig4_in_a_current(seed=3, delay_steps=0)
    result = run_closed_loop(mission)
    assert result.outcome == "reached", result.reason
    assert result.min_clearance > 0.0
    # Judged on the true state: the last true position is within the tolerance of the target.
    assert np.hypot(*(result.positions[-1] - np.array(mission.scene.target[:2]))) <= mission.goal_tolerance


@pytest.mark.xfail(strict=True, reason="docs/WATER.md: a delayed navigation solution is not compensated "
                                       "(about one sensing seed in five collides)")
def test_a_one_step_odometry_delay_is_compensated_in_every_seed():
    # The same with the report of step n being the sample of step n − 1 (0.2 s old): about one sensing
    # seed in five collides, and which ones moves with rounding-level changes (docs/WATER.md). Strict:
    # a fix of the delay makes this pass, and then the marker must go.
    outcomes = {seed: run_closed_loop(_fig4_in_a_current(seed, delay_steps=1)) for seed in range(1, 11)}
    assert all(r.outcome == "reached" and r.min_clearance > 0.0 for r in outcomes.values()), {
        seed: (r.outcome, round(r.min_clearance, 3)) for seed, r in outcomes.items()}


def test_the_controllers_act_on_what_they_see_and_a_perfect_sensor_changes_nothing():
    ideal = run_closed_loop(Mission(load_scene("fig4")))
    perfect = run_closed_loop(Mission(load_scene("fig4"), sim={"sensing": SensingParams(seed=9)}))
    np.testing.assert_array_equal(perfect.positions, ideal.positions)
    # A 5-step (1 s) delay changes what the controllers do, so the true path differs from the ideal one.
    delayed = run_closed_loop(Mission(load_scene("fig4"), sim={"sensing": SensingParams(delay_steps=5)}))
    n = min(len(ideal.positions), len(delayed.positions))
    assert np.max(np.abs(ideal.positions[:n] - delayed.positions[:n])) > 0.01
