"""The mission as a process (issue 10): no orphans even on SIGKILL, the outcome from the simulator's own
state (a spoofer at the goal cannot make it report reached), explicit early outcomes and exit statuses,
a dead planner replaced, a summary that agrees with the run."""

from __future__ import annotations

import json
import math
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

from auv_msgs_py import bag_io, topics
from auv_msgs_py import conversions as cv
from auv_msgs_py.processes import NodeProcess, children_of, pids_in_domain, read_json, wait_gone

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
MISSION = REPO / "scripts" / "run_mission.py"
FIG4_TARGET = (2.5, 2.0)


def start_mission(launch, out: Path, domain: int, *args: str) -> NodeProcess:
    """run_mission.py on the test's domain, as a NodeProcess (it dies with pytest)."""
    return launch([sys.executable, MISSION, "--out", out, "--no-plots", "--quiet", "--domain-id", str(domain),
                   *args], "mission")


def summary_of(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def group_members(pgid: int) -> list[int]:
    """Live (not zombie: a dead orphan waits for init to reap it) processes of process group ``pgid``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] != "Z" and int(fields[2]) == pgid:
            found.append(int(entry.name))
    return found


def stepping(out: Path, t: float):
    """True once the simulator has published a step at or after sim time ``t``."""
    def cond() -> bool:
        state = read_json(out / "sim_state.json")
        return state is not None and state["t"] >= t
    return cond


def test_sigkill_of_the_mission_leaves_no_process(launch, graph_probe, ros_domain, tmp_path):
    out = tmp_path / "mission"
    mission = start_mission(launch, out, ros_domain, "--realtime")

    def four_children_stepping() -> bool:
        return len(children_of(mission.pid)) == 4 and stepping(out, 1.0)()

    assert graph_probe.wait_until(four_children_stepping, 120, [mission]), mission.output()
    children = children_of(mission.pid)
    names = " | ".join(cmdline(pid) for pid in children)
    for needle in ("bag_recorder.py", "auv_sim_node", "empc_planner", "lmpc_tracker"):
        assert needle in names, names
    os.kill(mission.pid, signal.SIGKILL)
    assert mission.wait(10) == -signal.SIGKILL
    # Each child leads its own process group (own session): the whole group must be gone, at once.
    assert wait_gone(children, timeout=10.0) == [], [cmdline(p) for p in children]
    assert [pid for pid in children if group_members(pid)] == []
    assert pids_in_domain(ros_domain) == [], "processes left on the mission's domain"
    # The recorder got SIGTERM, not SIGKILL: it closed the bag whole.
    bag = out / "bag"
    assert not (bag / ".staging").exists()
    with AnyReader([bag]) as reader:
        read = sum(1 for _ in reader.messages())
        assert read == reader.message_count > 0


def test_a_spoofed_odometry_at_the_goal_cannot_make_the_mission_report_reached(launch, graph_probe,
                                                                              ros_domain, tmp_path):
    out = tmp_path / "mission"
    # 4 s of sim time: the vehicle cannot cover the 6.4 m to the goal, so only a lie would say reached.
    # Real time, so the spoofer has those 4 s to lie in.
    mission = start_mission(launch, out, ros_domain, "--duration", "4", "--realtime")
    clock = graph_probe.listen(Clock, topics.CLOCK, 10)
    spoof = graph_probe.publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
    at_goal = np.array([FIG4_TARGET[0], FIG4_TARGET[1], 0.0, 0.0, 0.0, 0.0])
    # From the first steps on (a forgery before step 0 wedges the lock-step start instead: the nodes'
    # business, not this test's).
    assert graph_probe.wait_until(stepping(out, 0.2), 120, [mission]), mission.output()
    sent = 0
    while mission.returncode is None:
        # Valid-looking: at the goal, stamped with the simulator's latest clock.
        t = cv.time_to_sec(clock[-1].clock) if clock else 0.0
        spoof.publish(cv.state_to_odometry(at_goal, t))
        sent += 1
        graph_probe.wait_until(lambda: mission.returncode is not None, 0.05)
        assert sent < 20 * 300, "mission did not end"
    summary = summary_of(out)
    assert mission.returncode == 1, mission.output()
    assert summary["reached"] is False and summary["outcome"] != "reached", summary
    assert summary["sim_state"] == "simulator"
    truth = read_json(out / "sim_state.json")
    assert summary["final_distance_m"] == truth["distance_to_target_m"] > 1.0
    assert math.dist(truth["state"][:2], FIG4_TARGET) > 1.0
    # The lies were on the wire (the bag has them), and were not believed.
    lies = [m for _, _, m in bag_io.iter_messages(out / "bag", ["/odom"])
            if math.dist(cv.state_from_odometry(m)[:2], FIG4_TARGET) < 1e-6]
    assert len(lies) > 10, f"only {len(lies)} of {sent} forged messages recorded"
    spoofers = summary["foreign_publishers"].get("/odom", [])
    assert any("test_probe" in who for who in spoofers), summary["foreign_publishers"]


def test_a_refused_goal_ends_the_mission_at_once(launch, ros_domain, tmp_path):
    scene = tmp_path / "refused.yaml"
    # The goal is 0.15 m from the obstacle's edge: outside it, but inside it plus the vehicle's radius.
    scene.write_text("name: refused\nstart: [-2.5, -2.0, 0.0]\ntarget: [2.5, 2.0, 0.0]\nduration: 600.0\n"
                     "obstacles:\n  - id: 4\n    center: [2.5, 2.45]\n    radius: 0.3\n")
    out = tmp_path / "mission"
    mission = start_mission(launch, out, ros_domain, "--scene", str(scene))
    assert mission.wait(180) == 1, mission.output()
    summary = summary_of(out)
    assert summary["outcome"] == "goal_refused", summary
    assert "inside obstacle 4" in summary["reason"]
    assert summary["sim_time_s"] < 10.0, "ran on after the refusal"


def test_no_progress_ends_the_mission_as_stalled(launch, ros_domain, tmp_path):
    params = tmp_path / "slow.yaml"
    params.write_text("empc_planner:\n  ros__parameters:\n    v_max: 0.02\n")  # 0.1 m in 5 s at most
    out = tmp_path / "mission"
    mission = start_mission(launch, out, ros_domain, "--params-file", str(params), "--stall-timeout", "5",
                            "--stall-progress", "0.5")
    assert mission.wait(180) == 1, mission.output()
    summary = summary_of(out)
    assert summary["outcome"] == "stalled", summary
    assert 5.0 <= summary["sim_time_s"] < 30.0


def test_a_node_refusing_its_configuration_makes_the_mission_exit_2(launch, ros_domain, tmp_path):
    params = tmp_path / "bad.yaml"
    params.write_text("empc_planner:\n  ros__parameters:\n    v_max: -0.5\n")
    out = tmp_path / "mission"
    mission = start_mission(launch, out, ros_domain, "--params-file", str(params))
    assert mission.wait(180) == 2, mission.output()
    summary = summary_of(out)
    assert summary["outcome"] == "config_error"
    assert "planner exited with status 2" in summary["reason"]
    assert "v_max" in mission.output()


@pytest.mark.parametrize("wire", [False, True], ids=["messages", "bytes"])
def test_no_feasible_plan_streak_is_counted_in_sim_time(run_mission_module, wire):
    """The rule behind outcome no_feasible_plan: consecutive planner diagnostics, timed by their t; the
    same when the monitor reads them as bytes (it deserializes only those that can matter), with the
    progress line's counters from the latest status of each node."""
    from collections import deque

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    run_mission = run_mission_module
    monitor = run_mission.Monitor.__new__(run_mission.Monitor)
    monitor.diag, monitor.no_plan_since, monitor.no_plan_last = {}, None, None
    monitor._recent, monitor._recent_read = deque(maxlen=run_mission.Monitor.RECENT), True

    def diag(node: str, t: float, status: str, solves: int = 0) -> DiagnosticArray:
        return DiagnosticArray(status=[DiagnosticStatus(name=f"/{node}", message=status, values=[
            KeyValue(key="t", value=str(t)), KeyValue(key="solves", value=str(solves))])])

    def give(msg):
        if wire:
            monitor._on_diag_bytes(serialize_message(msg))
        else:
            monitor._on_diag(msg)

    give(diag("empc_planner", 0.8, "ok", solves=3))
    for k in range(6):
        give(diag("empc_planner", 1.0 + 0.2 * k, "no_feasible_plan", solves=4))
    assert monitor.no_plan_for() == pytest.approx(1.0)
    give(diag("auv_sim", 3.0, "no_feasible_plan"))  # another node's status: not the planner's
    give(diag("lmpc_tracker", 3.0, "tracking"))
    assert monitor.no_plan_for() == pytest.approx(1.0)
    give(diag("empc_planner", 2.4, "ok", solves=5))
    assert monitor.no_plan_for() == 0.0
    assert monitor.value("empc_planner", "solves") == "5"
    assert monitor.value("lmpc_tracker", "_message") == "tracking"
    if wire:  # malformed bytes naming the planner (anyone may publish): ignored, nothing raised
        monitor._on_diag_bytes(b"\x00\x01\x00\x00empc_planner no_feasible_plan")
        assert monitor.no_plan_for() == 0.0 and monitor.value("empc_planner", "solves") == "5"


def test_a_killed_planner_is_replaced_and_the_mission_reaches(launch, graph_probe, ros_domain, tmp_path):
    out = tmp_path / "mission"
    mission = start_mission(launch, out, ros_domain, "--realtime")
    assert graph_probe.wait_until(stepping(out, 2.0), 120, [mission]), mission.output()
    (planner,) = [pid for pid in children_of(mission.pid) if "empc_planner" in cmdline(pid)]
    os.kill(planner, signal.SIGKILL)
    assert mission.wait(180) == 0, mission.output()
    summary = summary_of(out)
    assert summary["outcome"] == "reached" and summary["planner_respawns"] == 1, summary
    assert "starting a new one (1 of at most 3)" in mission.output()
    assert (out / "logs" / "planner-1.log").exists()


def test_tracking_rmse_does_not_depend_on_the_bag_order(run_mission_module):
    """The recorder may log step k's plan before the odometry of earlier steps (its queues lag under
    load): each sample is still judged against the plan in force at its stamp."""
    from auv_core.plan import Plan

    def plan(start: float, x: float) -> Plan:
        return Plan(times=np.array([start, start + 10.0]), poses=np.array([[x, 0.0, 0.0], [x, 0.0, 0.0]]))

    odom = [(0.2 * k, (0.1 * k, 0.0)) for k in range(10)]
    first, second = (0.0, plan(0.0, 0.0)), (1.0, plan(1.0, 1.0))

    def rmse(events) -> float:
        tracking = run_mission_module._Tracking(lag=4)  # a small lag: samples flushed along the way
        for kind, value in events:
            if kind == "odom":
                tracking.odom(*value)
            else:
                tracking.plan_starts(*value)
        return tracking.rmse()

    in_order = [("plan", first)] + [("odom", o) for o in odom[:5]] + [("plan", second)] + [
        ("odom", o) for o in odom[5:]]
    late_odom = [("plan", first), ("odom", odom[0]), ("plan", second)] + [("odom", o) for o in odom[1:]]
    in_force = [0.0 if 0.2 * k < 1.0 - 1e-9 else 1.0 for k in range(10)]  # the plan's x at each sample
    expected = math.sqrt(np.mean([(0.1 * k - in_force[k]) ** 2 for k in range(10)]))
    assert rmse(in_order) == pytest.approx(expected)
    assert rmse(late_odom) == pytest.approx(expected)


def test_status_names_of_either_form_are_keyed_alike(run_mission_module):
    """run_mission reads statuses named "<ns>/<node>: <task>" (the nodes' default) and legacy ones."""
    key = run_mission_module.status_key
    assert key("empc_planner: planning") == key("/empc_planner") == "empc_planner"
    assert key("lmpc_tracker: inputs") == key("/lmpc_tracker/inputs") == "lmpc_tracker/inputs"


def test_stepping_cpu_is_per_step_between_the_first_sight_of_the_stepping_and_its_end(run_mission_module):
    """The summary's process_cpu_ms_per_step: each child's CPU time from the supervisor's first sight of
    the stepping (start-up excluded) to the end, over the steps between; nothing for a child that was
    gone at either reading, and nothing at all when no step came between them."""
    from types import SimpleNamespace

    run = SimpleNamespace(cpu_first=(10, {"sim": 1.0, "planner": 2.0, "tracker": None}),
                          cpu_s={"sim": 1.2, "planner": 2.5, "tracker": 3.0}, sim_final={"steps": 60})
    expected = {"sim": pytest.approx(4.0), "planner": pytest.approx(10.0)}  # ms per step over 50 steps
    assert run_mission_module._stepping_cpu(run) == expected
    run.sim_final = {"steps": 10}
    assert run_mission_module._stepping_cpu(run) == {}
    run.cpu_first, run.sim_final = None, {"steps": 60}
    assert run_mission_module._stepping_cpu(run) == {}
