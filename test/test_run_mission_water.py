"""run_mission's real-water summary rules (issue 11), without processes: the profile and current in the
summary, the statistics of the tracker's disturbance_estimate diagnostics key."""

from __future__ import annotations

import argparse

import pytest

from auv_core.scene import load_scene


def test_disturbance_estimates_are_parsed_and_summarised_per_axis(run_mission_module):
    rm = run_mission_module
    estimates: list = []
    for text in ("10,-5,1", "12,-5,1", "garbage", "1,2", "nan,0,0", "14,-5,3", "16,-5,3"):
        rm._estimate(estimates, text)
    assert estimates == [[10, -5, 1], [12, -5, 1], [14, -5, 3], [16, -5, 3]]
    stats = rm._estimate_stats(estimates)
    assert stats["samples"] == 4 and stats["mean"] == [13.0, -5.0, 2.0]
    assert stats["max_abs"] == [16.0, 5.0, 3.0] and stats["final"] == [16.0, -5.0, 3.0]
    assert stats["last_quarter_mean"] == [16.0, -5.0, 3.0] and stats["frame"] == "base_link (FLU)"
    assert rm._estimate_stats([]) is None


def test_the_summary_names_the_profile_the_current_and_what_the_outcome_is_judged_on(run_mission_module):
    rm = run_mission_module
    args = argparse.Namespace(period=0.2, tracking_margin=0.07, goal_tolerance=0.1, no_trigger=False,
                              profile="realistic")
    mission = rm.build_mission(args, load_scene("fig4"))
    out = rm.water_summary(args, mission, {"current_speed_mps": {"median": 0.2},
                                           "disturbance_estimate": {"samples": 3}})
    assert out["profile"]["name"] == "realistic" and out["current"]["source"] == "profile"
    assert out["current"]["velocity"] == pytest.approx([-0.1414, 0.1414])
    assert out["judged_on"].startswith("true state") and "measured" in out["judged_on"]
    assert out["disturbance_estimate"] == {"samples": 3}
    scene_current = rm.water_summary(args, rm.build_mission(args, load_scene("fig4_current")), {})
    assert scene_current["current"]["source"] == "scene" and "disturbance_estimate" not in scene_current
    ideal = argparse.Namespace(**{**vars(args), "profile": None})
    plain = rm.water_summary(ideal, rm.build_mission(ideal, load_scene("fig4")), {})
    assert plain["profile"] is None and plain["current"]["source"].startswith("none")
    assert plain["judged_on"].endswith("the true state")
