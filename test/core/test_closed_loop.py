"""Planner + tracker + plant without ROS: the soak's properties on a small seeded subset (issue 6).

The full soak (500 scenes) is `make soak`; this runs a fixed, unselected block of seeds.
"""

import math

import numpy as np
import pytest

from auv_core.closed_loop import run_closed_loop
from auv_core.mission import Mission
from auv_core.scene import load_scene, random_scene
from auv_core.tracker import LmpcTracker

EXPLICIT_OUTCOMES = {"reached", "no_feasible_plan", "stalled", "timeout", "goal_refused",
                     "appeared_on_vehicle"}


@pytest.fixture(scope="module")
def tracker():
    return LmpcTracker()


@pytest.mark.parametrize("name", ["fig4", "fig6", "fig7"])
def test_shipped_scenes_reach_the_goal_in_closed_loop(name, tracker):
    scene = load_scene(name)
    r = run_closed_loop(Mission(scene), tracker)
    assert r.outcome == "reached", r.reason
    assert r.min_clearance > 0.0 and r.non_finite_outputs == 0
    assert r.planner_solves * 4 < r.steps


def test_seeded_random_scenes_never_collide_nor_output_nan(tracker):
    outcomes = []
    for seed in range(1000, 1012):
        scene = random_scene(seed)
        r = run_closed_loop(Mission(scene), tracker)
        outcomes.append(r.outcome)
        assert r.outcome != "collision", f"seed {seed}: {r.reason}"
        assert r.outcome in EXPLICIT_OUTCOMES and r.reason
        assert r.non_finite_outputs == 0
        assert np.all(np.isfinite(r.positions))
        assert r.min_clearance > 0.0 or math.isinf(r.min_clearance)
    assert outcomes.count("reached") >= len(outcomes) // 2, outcomes
