"""Issue 10, "done when": every attack of the issue, over DDS beside a real-time Fig. 4 mission, and the
mission still reaches with 0 collisions and no watchdog trip (scripts/attack.py, its attackers plain
rclpy nodes on the mission's domain).

One run of ``attack.py --all``: four missions (one-shot forgeries sent at different sim times; the
flood; the huge messages; the plausible second publishers and the spoofed goal), each attack judged on
its own: its mission's verdict and the rejections it caused at the nodes it targets (deltas of the
nodes' ``<node>/inputs`` counters over its own time window, read from the bag)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
ATTACK = REPO / "scripts" / "attack.py"

#: attack -> the node inboxes that must have rejected it ("node.inbox"), and whether every message
#: sent must be counted there (one-shots: reliable, matched before sending; streams may lose some to
#: the writer's keep-last history under load, so at least one).
EXPECTED = {
    "future_odom": (("lmpc_tracker.odom", "empc_planner.odom"), True),
    "future_markers": (("empc_planner.obstacles",), True),
    "big_wrench": (("auv_sim.wrench",), True),
    "inf_velocity": (("empc_planner.obstacles",), True),
    "odom_1e300": (("lmpc_tracker.odom", "empc_planner.odom"), True),
    "flood": (("lmpc_tracker.odom", "empc_planner.odom", "lmpc_tracker.path", "empc_planner.obstacles",
               "auv_sim.wrench", "lmpc_tracker.planner_step"), False),
    "huge": (("lmpc_tracker.path", "empc_planner.obstacles"), False),
    "spoof_goal": (("lmpc_tracker.odom", "empc_planner.odom"), False),
    "second_publisher": (("lmpc_tracker.path", "empc_planner.obstacles", "auv_sim.wrench"), False),
}


@pytest.fixture(scope="module")
def attack_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("attack")
    started = time.monotonic()
    argv = [sys.executable, ATTACK, "--all", "--out", out / "missions", "--json", out / "attack.json"]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=1500, check=False)
    results = json.loads((out / "attack.json").read_text()) if (out / "attack.json").exists() else {}
    return proc, results, time.monotonic() - started


def test_the_attack_list_names_every_attack_of_the_issue():
    listed = subprocess.run([sys.executable, ATTACK, "--list"], capture_output=True, text=True, timeout=60,
                            check=True).stdout
    lines = [line for line in listed.splitlines() if line.strip()]
    assert {line.split()[0] for line in lines if "[not in --all]" not in line} == set(EXPECTED)
    assert {line.split()[0] for line in lines if "[not in --all]" in line} == {"preempt_odom"}


def test_every_attack_beside_a_realtime_mission_is_survived(attack_run, capsys):
    proc, results, elapsed = attack_run
    with capsys.disabled():
        print(f"\n[attack.py --all, {elapsed:.0f} s]\n{proc.stdout}")
    assert results, f"attack.py wrote no results (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    rows = {row["attack"]: row for row in results["attacks"]}
    assert set(rows) == set(EXPECTED)
    failed = {name: row["problems"] for name, row in rows.items() if not row["survived"]}
    assert not failed, f"attacks not survived: {json.dumps(failed, indent=2)}\n{proc.stdout}"
    for name, row in rows.items():
        assert row["outcome"] == "reached" and row["reached"] is True, (name, row)
        assert row["collisions"] == 0 and row["watchdog_trips"] == 0, (name, row)
        assert row["total"] > 0, (name, row)
    for mission in results["missions"]:
        s = mission["summary"]
        assert s["sim_state"] == "simulator" and s["planner_respawns"] == 0, (mission["group"], s)
        assert mission["exit_status"] == 0, (mission["group"], mission)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_attack_reached_its_targets_and_was_rejected_there(attack_run, name):
    _proc, results, _elapsed = attack_run
    rows = {row["attack"]: row for row in results.get("attacks", [])}
    assert name in rows, "attack.py did not run it"
    row = rows[name]
    targets, every_message = EXPECTED[name]
    for target in targets:
        rejected = row["rejections"].get(target, {}).get("rejected", 0)
        assert rejected >= (row["total"] if every_message else 1), \
            f"{name}: {target} rejected {rejected} of {row['total']} sent: {row['rejections']}"
    if name == "spoof_goal":
        # The vehicle really is at the goal (the simulator's word), and got there in its own time: not
        # when the first spoofed odometry said so.
        assert row["final_distance_m"] <= 0.1 and row["sim_time_s"] > 5.0, row
    if name == "flood":
        assert row["total"] > 10_000, row  # a flood, not a trickle (rate: attack.py's table)


def test_an_attacker_on_the_graph_before_the_simulator_cannot_become_the_odometry_source(tmp_path, capsys):
    """An attacker on the graph before the simulator starts, sending valid-looking odometry stamped just
    after /clock from the start. single_source alone takes the first valid publisher, so it became the
    source of /odom for planner and tracker (the vehicle blind, the mission stalled or node_failed);
    run_mission's source_nodes (odom=/auv_sim, ...) rejects it whoever comes first."""
    argv = [sys.executable, ATTACK, "--attack", "preempt_odom", "--out", tmp_path / "missions",
            "--json", tmp_path / "attack.json"]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=600, check=False)
    with capsys.disabled():
        print(f"\n[attack.py --attack preempt_odom]\n{proc.stdout}")
    (row,) = json.loads((tmp_path / "attack.json").read_text())["attacks"]
    assert row["survived"], row["problems"]
    assert proc.returncode == 0
