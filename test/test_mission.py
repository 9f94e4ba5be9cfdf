"""The integrated mission over real DDS: three node processes, a recorder, one bag (issue 5)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_msgs_py import bag_io
from auv_msgs_py import conversions as cv
from auv_msgs_py.diagnostics import status_owner

REPO = Path(__file__).resolve().parents[1]
MISSION = REPO / "scripts" / "run_mission.py"


def run_mission(out: Path, *args, timeout=300) -> tuple[subprocess.CompletedProcess, dict]:
    proc = subprocess.run(
        [sys.executable, MISSION, "--out", out, "--quiet", *args],
        capture_output=True, text=True, timeout=timeout, check=False,
    )
    summary_path = out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    return proc, summary


@pytest.fixture(scope="module")
def fig4_runs(tmp_path_factory):
    """Two lock-step runs of the Fig. 4 mission (the second only for the determinism check, with the
    nodes under SCHED_FIFO and the tracker computing each step after the planner's note, not ahead:
    neither may change a message)."""
    runs = []
    no_ahead = tmp_path_factory.mktemp("fig4_params") / "no_ahead.yaml"
    no_ahead.write_text("lmpc_tracker:\n  ros__parameters:\n    compute_ahead: false\n")
    for i in range(2):
        out = tmp_path_factory.mktemp(f"fig4_run{i}")
        extra = ["--no-plots", "--thread-priority", "5", "--params-file", str(no_ahead)] if i else []
        proc, summary = run_mission(out, "--scene", "fig4", *extra)
        runs.append((out, proc, summary))
    return runs


@pytest.mark.ros
def test_fig4_mission_reaches_goal_without_collision(fig4_runs):
    out, proc, summary = fig4_runs[0]
    assert proc.returncode == 0, f"mission failed:\n{proc.stdout}\n{proc.stderr}"
    assert summary["reached"] is True
    assert summary["collisions"] == 0
    assert summary["min_clearance_m"] > 0.0
    assert summary["final_distance_m"] <= summary["goal_tolerance_m"]
    for key in ("tracker_solve_ms", "planner_solve_ms"):
        assert set(summary[key]) == {"median", "p95", "max"}
    assert np.isfinite(summary["tracking_rmse_m"])
    cpu = summary["process_cpu_ms_per_step"]  # empty only if the supervisor first saw the last step
    assert set(cpu) in ({"sim", "planner", "tracker", "recorder"}, set())
    assert all(v >= 0 for v in cpu.values())
    assert (out / "path.png").stat().st_size > 0 and (out / "inputs.png").stat().st_size > 0


@pytest.mark.ros
def test_paths_only_on_solves_and_a_wrench_every_step(fig4_runs):
    out, _proc, summary = fig4_runs[0]
    assert summary["path_messages"] == summary["planner_solves"]
    assert summary["path_messages"] * 4 < summary["steps"], "the trigger must solve far less than each step"
    # One wrench per step the sim integrated, plus possibly the one answering the final odometry
    # (after the end the tracker's watchdog may repeat a zero wrench: counted by stamp).
    assert summary["steps"] <= summary["wrench_steps"] <= summary["steps"] + 1


@pytest.mark.ros
def test_bag_reads_back_with_rosbags_and_rclpy(fig4_runs):
    out, _proc, summary = fig4_runs[0]
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "bag"]) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        count = sum(1 for _ in reader.messages())
    assert topics["/odom"] == "nav_msgs/msg/Odometry"
    assert topics["/plan"] == "nav_msgs/msg/Path"
    assert topics["/cmd_wrench"] == "geometry_msgs/msg/WrenchStamped"
    assert count == summary["bag_messages"]
    msgs = bag_io.read_bag(out / "bag", topics=["/plan"])
    stamps, poses = cv.path_poses_from_msg(msgs["/plan"][0][1])
    assert len(stamps) == 11 and np.all(np.diff(stamps) > 0)


@pytest.mark.ros
def test_two_lockstep_runs_publish_identical_messages(fig4_runs):
    (out_a, _, sa), (out_b, proc_b, sb) = fig4_runs
    assert (sa["thread_priority"], sb["thread_priority"]) == (0, 5)
    assert proc_b.returncode == 0, f"the SCHED_FIFO run failed:\n{proc_b.stderr}"
    assert sa["steps"] == sb["steps"] and sa["path_messages"] == sb["path_messages"]
    a = bag_io.read_bag(out_a / "bag", topics=["/odom", "/cmd_wrench", "/plan"])
    b = bag_io.read_bag(out_b / "bag", topics=["/odom", "/cmd_wrench", "/plan"])
    for topic in ("/odom", "/cmd_wrench", "/plan"):
        ma, mb = first_per_stamp(a[topic]), first_per_stamp(b[topic])
        n = min(len(ma), len(mb))
        assert n > 0 and abs(len(ma) - len(mb)) <= 1, topic
        assert ma[:n] == mb[:n], f"{topic} differs between two lock-step runs"
    # Run a's tracker published steps it computed ahead, and computed again only ones a new plan came with
    # (a solve after the first: before the first plan nothing is computed ahead); how many of each is a
    # matter of timing (a step whose note is in before its odometry is handled is computed after it, and
    # one whose plan is, too). Run b computed none ahead.
    used, undone = last_tracker_ahead(out_a)
    assert used >= 1 and undone <= sa["path_messages"] - 1, (used, undone)
    assert last_tracker_ahead(out_b) == (0, 0)


def last_tracker_ahead(out: Path) -> tuple[int, int]:
    """(ahead_used, ahead_undone) of the tracker's last status in the run's bag."""
    last = None
    for topic, _t, msg in bag_io.iter_messages(out / "bag"):
        if topic == "/diagnostics":
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                if "ahead_used" in values:
                    last = (int(values["ahead_used"]), int(values["ahead_undone"]))
    assert last is not None, "no tracker status in the bag"
    return last


def first_per_stamp(entries) -> list:
    """Messages in order, one per header stamp (the end-of-run watchdog repeats the last wrench)."""
    seen, out = set(), []
    for _, msg in entries:
        key = bag_io.stamp_ns(msg.header.stamp)
        if key not in seen:
            seen.add(key)
            out.append(msg)
    return out


@pytest.mark.ros
def test_bad_scene_stops_mission_before_anything_starts(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nstart: [0, 0, 0]\ntarget: [1, 1, 0]\nobstacles:\n  - id: 1\n"
                   "    center: [0.5, 0.5]\n    radius: -0.2\n")
    proc, _ = run_mission(tmp_path / "out", "--scene", str(bad))
    assert proc.returncode == 2
    assert "radius" in proc.stderr and "-0.2" in proc.stderr
    assert not (tmp_path / "out" / "bag").exists()


@pytest.mark.ros
def test_summary_agrees_with_the_simulator_and_the_bag(fig4_runs):
    """Ordered stop (issue 10): the bag holds the simulator's final step and the answers to it, and the
    summary's outcome is the simulator's own final state."""
    from auv_msgs_py.processes import read_json

    for out, _proc, summary in fig4_runs:
        truth = read_json(out / "sim_state.json")
        assert truth is not None and truth["finished"] and truth["finish_reason"] == "goal"
        assert summary["bag_drained"] is True and summary["outcome"] == "reached"
        assert summary["sim_state"] == "simulator"
        assert summary["final_distance_m"] == truth["distance_to_target_m"]
        assert summary["steps"] == truth["steps"] and summary["odom_messages"] == truth["steps"] + 1
        assert summary["wrench_steps"] == truth["steps"] + 1
        odom = bag_io.read_bag(out / "bag", topics=["/odom", "/diagnostics"])
        last = odom["/odom"][-1][1]
        assert bag_io.stamp_ns(last.header.stamp) == truth["stamp_ns"]
        assert np.allclose(cv.state_from_odometry(last), truth["state"])
        final_diags = [m for _, m in odom["/diagnostics"]
                       if bag_io.stamp_ns(m.header.stamp) == truth["stamp_ns"]]
        assert {status_owner(s.name)[0] for m in final_diags for s in m.status} >= {
            "auv_sim", "empc_planner", "lmpc_tracker"}, "the final step's diagnostics of all three nodes"


def _synthetic_bag(path: Path, steps: int) -> None:
    """A mission-like bag: odometry every step, a plan every 10 steps (sqlite3, one file)."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from auv_core.plan import Plan

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        odom = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        plan = writer.add_connection("/plan", "nav_msgs/msg/Path", typestore=store)
        for k in range(steps):
            t = 0.2 * k
            x = np.array([0.01 * k, 0.0, 0.0, 0.05, 0.0, 0.0])
            if k % 10 == 0:
                stamps = [t + 0.2 * i for i in range(11)]
                poses = [[0.01 * (k + i), 0.0, 0.0] for i in range(11)]
                writer.write(plan, 1_000_000 * k, serialize_message(cv.plan_to_path(Plan(stamps, poses))))
            writer.write(odom, 1_000_000 * k + 1, serialize_message(cv.state_to_odometry(x, t)))


def test_summary_streams_the_bag_in_bounded_memory(tmp_path, run_mission_module):
    """Issue 10: the end-of-run statistics read the bag one message at a time: 3x the bag, about the
    same peak memory (reading it whole would take ~3x)."""
    import tracemalloc

    run_mission = run_mission_module
    peaks = {}
    # From ~1500 steps on the peak is the reader's own (2.6-3.0 MB, chunks full); under tracemalloc the
    # read takes ~2.5 ms per step, so 15000 steps took ~60 s on a slow day.
    for steps in (1500, 4500):
        bag = tmp_path / f"bag{steps}"
        _synthetic_bag(bag, steps)
        tracemalloc.start()
        stats = run_mission._bag_statistics(bag, None)
        peaks[steps] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert stats["odom_messages"] == steps and stats["path_messages"] == steps // 10
        assert stats["tracking_rmse_m"] < 1e-9  # the vehicle is exactly on the plan in force
        assert stats["path_length_m"] == pytest.approx(0.01 * (steps - 1))
    # Held whole, 4500 odometry messages as Python objects are ~8 MB: well past this bound.
    assert peaks[4500] < 1.5 * peaks[1500] + 1_000_000, peaks


@pytest.mark.ros
def test_fig4_on_thruster_commands_matches_the_wrench_run(fig4_runs, tmp_path):
    """The simulator on thrust_cmd (command_input: thrusters, tau = B f of the tracker's constrained
    allocation) flies the wrench run's trajectory: the allocation meets every Fig. 4 wrench exactly."""
    params = tmp_path / "thrusters.yaml"
    params.write_text("auv_sim:\n  ros__parameters:\n    command_input: thrusters\n")
    proc, summary = run_mission(tmp_path / "mission", "--scene", "fig4", "--no-plots",
                                "--params-file", params)
    assert proc.returncode == 0 and summary["reached"], proc.stdout + proc.stderr
    reference = fig4_runs[0][2]
    assert summary["steps"] == reference["steps"]
    np.testing.assert_allclose(summary["final_state"], reference["final_state"], atol=1e-9)
    assert summary["tracker_allocation_ms"]["median"] > 0.0
