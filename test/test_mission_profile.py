"""A mission on the realistic plant over DDS (issue 11): the profile reaches the simulator and the
tracker, odometry is noisy with its covariance filled, and the outcome is judged on the true state."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_core.plant_profile import load_profile
from auv_msgs_py import bag_io
from auv_msgs_py import conversions as cv

REPO = Path(__file__).resolve().parents[1]
MISSION = REPO / "scripts" / "run_mission.py"


@pytest.mark.ros
def test_a_realistic_mission_reaches_with_noisy_odometry_judged_on_the_truth(tmp_path):
    proc = subprocess.run([sys.executable, MISSION, "--out", tmp_path, "--quiet", "--no-plots",
                           "--scene", "fig4_current", "--profile", "realistic"],
                          capture_output=True, text=True, timeout=300, check=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert summary["outcome"] == "reached" and summary["collisions"] == 0
    profile = load_profile("realistic")
    assert summary["profile"]["name"] == "realistic"
    assert summary["current"]["source"] == "scene"  # fig4_current's own current wins over the profile's
    assert 0.1 < summary["current"]["speed_mps"]["median"] < 0.4
    assert summary["judged_on"].startswith("true state")
    truth = json.loads((tmp_path / "sim_state.json").read_text())
    assert summary["final_state"] == truth["state"]

    params = (tmp_path / "params" / "auv_sim.yaml").read_text()
    assert "thruster_time_constant: 0.1" in params and "M_x: 317.12" in params  # the mismatched plant

    # /odom is what the controllers saw: noisy, with the profile's σ in its covariance; the simulator's
    # true_state diagnostics are the truth it differs from.
    sigma = profile.sensing
    odom, true = {}, {}
    for topic, _t, msg in bag_io.iter_messages(tmp_path / "bag"):
        if topic == "/odom":
            odom[cv.time_to_sec(msg.header.stamp)] = (cv.state_from_odometry(msg), msg)
        elif topic == "/diagnostics":
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if "true_state" in values:
                    true[cv.time_to_sec(msg.header.stamp)] = np.array(
                        [float(v) for v in values["true_state"].split(",")])
    common = sorted(set(odom) & set(true))
    assert len(common) > 20
    errors = np.array([odom[t][0][:2] - true[t][:2] for t in common])
    assert 0.5 * sigma.pose_sigma[0] < errors.std() < 2.0 * sigma.pose_sigma[0]
    covariance = np.array(odom[common[0]][1].pose.covariance).reshape(6, 6)
    assert covariance[0, 0] == pytest.approx(sigma.pose_sigma[0] ** 2)
    assert covariance[5, 5] == pytest.approx(sigma.pose_sigma[2] ** 2)
    twist = np.array(odom[common[0]][1].twist.covariance).reshape(6, 6)
    assert twist[0, 0] == pytest.approx(sigma.twist_sigma[0] ** 2) and twist[2, 2] == cv.UNMEASURED_VARIANCE
