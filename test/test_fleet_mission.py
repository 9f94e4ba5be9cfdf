"""A fleet over DDS (docs/FLEETS.md): run_mission.py --scene headon2 starts one fleet simulator and a
planner and tracker per vehicle in its namespace; with plan sharing each planner predicts the other
along its published plan; both vehicles pass each other and reach, the summary lists them, and plot_bag
draws the fleet bag (and refuses, exit 2, a bag with no vehicle in it)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]


def test_headon_pair_over_dds_reaches_and_plot_draws_both(launch, ros_domain, tmp_path):
    out = tmp_path / "headon2"
    mission = launch([sys.executable, REPO / "scripts" / "run_mission.py", "--scene", "headon2", "--out", out,
                      "--no-plots", "--quiet", "--domain-id", str(ros_domain), "--wall-timeout", "240",
                      "--plan-sharing", "on"],
                     "mission")
    status = mission.wait(300)
    summary = json.loads((out / "summary.json").read_text())
    assert status == 0, (summary, mission.output())
    names = [v["name"] for v in summary["vehicles"]]
    assert names == ["alpha", "bravo"]
    for v in summary["vehicles"]:
        assert v["reached"] and v["collisions"] == 0 and v["final_distance_m"] <= summary["goal_tolerance_m"]
        assert v["planner_solves"] > 0 and v["path_messages"] > 0, v
        # Each planner heard the other's plans and predicted it along them.
        assert "plan=" in v.get("peer_predictions", ""), v
    assert summary["inter_vehicle_collisions"] == 0 and summary["min_inter_vehicle_m"] > 0.0
    assert summary["node_processes"] == 5 and summary["sim_seconds_per_wall_second"] > 0

    plot = launch([sys.executable, REPO / "scripts" / "plot_bag.py", out / "bag",
                   "--out", tmp_path / "plots"], "plot")
    assert plot.wait(120) == 0, plot.output()
    assert (tmp_path / "plots" / "fleet.png").stat().st_size > 10_000

    # A bag with messages but no vehicle's odometry: a loud refusal, never an empty plot with exit 0.
    empty = tmp_path / "no_vehicle_bag"
    _bag_without_odometry(empty)
    refused = launch([sys.executable, REPO / "scripts" / "plot_bag.py", empty, "--out", tmp_path / "none"],
                     "plot-empty")
    assert refused.wait(60) == 2
    assert "no odometry of any vehicle" in refused.output() and "/clock" in refused.output()
    assert not (tmp_path / "none").exists()


def _bag_without_odometry(path: Path) -> None:
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from rosgraph_msgs.msg import Clock

    from auv_msgs_py import conversions as cv

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        clock = writer.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=store)
        for k in range(5):
            writer.write(clock, 1_000_000 * k, serialize_message(Clock(clock=cv.sec_to_time(0.2 * k))))
