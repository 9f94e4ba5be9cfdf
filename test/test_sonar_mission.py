"""The mission over DDS with obstacles from the sonar (issue 14): the simulator publishes LaserScan on
sonar, the planner tracks it, plans on the tracks and publishes what it believed on obstacles_estimated."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_msgs_py import bag_io
from auv_msgs_py import conversions as cv

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.ros
def test_fig4_with_the_sonar_reaches_on_tracked_obstacles_and_the_bag_holds_both(tmp_path):
    out = tmp_path / "mission"
    proc = subprocess.run([sys.executable, REPO / "scripts" / "run_mission.py", "--out", out, "--quiet",
                           "--scene", "fig4", "--obstacles", "sonar"],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, f"mission failed:\n{proc.stdout}\n{proc.stderr}"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached"] is True and summary["collisions"] == 0
    assert summary["obstacle_source"] == "sonar"
    bag = bag_io.read_bag(out / "bag", ["/sonar", "/obstacles_estimated", "/obstacles"])
    assert len(bag["/sonar"]) >= summary["steps"] - 1  # one scan per step (5 Hz at T = 0.2 s)
    scan = bag["/sonar"][-1][1]
    assert scan.header.frame_id == "base_link" and len(scan.ranges) == 360
    # The estimates (track ids from 1, each near a true obstacle) at the last recorded step.
    estimated = cv.obstacles_from_markers(bag["/obstacles_estimated"][-1][1])
    truth = cv.obstacles_from_markers(bag["/obstacles"][-1][1])
    assert estimated and {o.id for o in estimated} <= set(range(1, 100))
    for o in truth:
        assert min(np.hypot(*np.subtract(o.center, e.center)) for e in estimated) < 0.1
    assert (out / "sensing.png").stat().st_size > 0
