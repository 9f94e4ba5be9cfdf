"""Faults over real DDS (issue 6): dead nodes, bad input, bad parameters, signals to the mission."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from visualization_msgs.msg import MarkerArray

from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py import topics
from auv_msgs_py.processes import NODES, node_argv, pids_in_domain


def argv(role: str, *params: str) -> list:
    """The node's argv asking for a status every step (diagnostics.period 0, as run_mission does):
    these tests read the status of each step they feed."""
    return node_argv(role, "diagnostics.period:=0.0", *params)


pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
FIG4_GOAL = "goal:=[2.5, 2.0, 0.0]"
#: What each node logs once its parameters are validated and it is built (the last line of its __init__).
UP_LINE = {"sim": "mode lockstep", "planner": "EMPC planner up", "tracker": "LMPC tracker up"}


def statuses(diags: list, node: str) -> list:
    # Either naming (diagnostics.status_owner): "<node>" for its own status, "<node>/inputs" for its inputs.
    return [s for array in diags for s in array.status if _key(s.name) == node]


def _key(status_name: str) -> str:
    node, task = diag.status_owner(status_name)
    return f"{node}/{task}" if task == diag.INPUTS_TASK else node


def values(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def odom_t(msgs) -> float:
    return cv.time_to_sec(msgs[-1].header.stamp) if msgs else -1.0


def timeout_errors(diags: list) -> list:
    return [s for s in statuses(diags, "lmpc_tracker")
            if s.level == diag.ERROR and "odometry timeout" in s.message]


def stamped(msgs: list, t: float) -> list:
    """The messages whose header stamp is ``t`` [s] (a node's answer to the input stamped ``t``)."""
    return [m for m in msgs if abs(cv.time_to_sec(m.header.stamp) - t) < 1e-6]


def stamped_status(diags: list, t: float) -> list:
    """The tracker's diagnostics of its control step at ``t`` [s]."""
    return [s for s in statuses(diags, "lmpc_tracker")
            if "t" in values(s) and abs(float(values(s)["t"]) - t) < 1e-6]


def matched(*endpoints) -> bool:
    """Every one of our publishers and subscriptions (GraphProbe.listen lists) matched a peer."""
    return all(e.subscription.get_publisher_count() > 0 if hasattr(e, "subscription")
               else e.get_subscription_count() > 0 for e in endpoints)


def start_lockstep_mission(launch, *, tracker_params=(), sim_params=()):
    planner = launch(argv("planner", "use_sim_time:=true", FIG4_GOAL, "obstacle_sync:=exact"), "planner")
    tracker = launch(argv("tracker", "use_sim_time:=true", "wait_for_planner:=true",
                          "planner_wait_timeout_s:=1.0", *tracker_params), "tracker")
    sim = launch(argv("sim", "mode:=lockstep", "expected_subscribers:=3", *sim_params), "sim")
    return planner, tracker, sim


def test_planner_killed_tracker_holds_then_new_planner_finishes(launch, graph_probe):
    odom = graph_probe.listen(Odometry, topics.ODOM, topics.CONTROL_QOS)
    paths = graph_probe.listen(PathMsg, topics.PLAN, topics.LATCHED_QOS)
    planner = launch(argv("planner", "use_sim_time:=true", FIG4_GOAL), "planner")
    tracker = launch(argv("tracker", "use_sim_time:=true"), "tracker")
    # Real time at 1x: the tracker must keep up with the plant even on a loaded 2-core machine.
    sim = launch(argv("sim", "mode:=realtime", "real_time_factor:=1.0"), "sim")
    start = (-2.5, -2.0)

    def under_way():  # (a cold tracker compiles its solver first while the real-time plant waits)
        return paths and odom_t(odom) >= 2.0 and math.dist(cv.state_from_odometry(odom[-1])[:2], start) > 0.2

    assert graph_probe.wait_until(under_way, 120, [tracker, sim]), "no start"
    planner.kill()
    killed_at = odom_t(odom)
    # The tracker finishes the path it has (2 s of plan at most), then holds station at its end.
    assert graph_probe.wait_until(lambda: odom_t(odom) >= killed_at + 6.0, 60, [tracker, sim])
    last_plan_end = cv.path_poses_from_msg(paths[-1])[1][-1]
    x = cv.state_from_odometry(odom[-1])
    assert math.dist(x[:2], last_plan_end[:2]) < 0.15, (x, last_plan_end)
    # Holding station: over the last 2 s the vehicle stays put (it may dither in sway/yaw: the
    # exact-sgn τ_h inside the contraction chatters, see docs/TRACKING.md).
    now = odom_t(odom)
    recent = [cv.state_from_odometry(m)[:2] for m in odom if cv.time_to_sec(m.header.stamp) >= now - 2]
    assert max(math.dist(p, x[:2]) for p in recent) < 0.1, "not holding station"
    assert math.dist(x[:2], (2.5, 2.0)) > 0.3, "goal reached without a planner: the test proves nothing"
    launch(argv("planner", "use_sim_time:=true", FIG4_GOAL), "planner2")

    def reached():
        return bool(odom) and math.dist(cv.state_from_odometry(odom[-1])[:2], (2.5, 2.0)) < 0.1

    assert graph_probe.wait_until(reached, 60, [tracker, sim]), "the restarted planner did not finish"


def test_tracker_killed_in_lockstep_sim_times_out_clearly(launch, graph_probe):
    odom = graph_probe.listen(Odometry, topics.ODOM, topics.CONTROL_QOS)
    _planner, tracker, sim = start_lockstep_mission(launch, sim_params=["command_timeout_s:=2.0"])
    assert graph_probe.wait_until(lambda: odom_t(odom) >= 1.0, 90, [sim]), "mission did not start"
    tracker.kill()
    sim.wait(timeout=30)
    assert sim.returncode == 3, f"sim did not give up (status {sim.returncode})"
    assert "no /cmd_wrench stamped" in sim.output() and "tracker" in sim.output()


def test_tracker_killed_in_realtime_vehicle_coasts_and_sim_reports(launch, graph_probe):
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    launch(argv("planner", "use_sim_time:=true", FIG4_GOAL), "planner")
    tracker = launch(argv("tracker", "use_sim_time:=true"), "tracker")
    sim = launch(argv("sim", "mode:=realtime", "real_time_factor:=2.0"), "sim")

    def tracking():
        return any(values(s).get("solve_ms") for s in statuses(diags, "lmpc_tracker"))

    assert graph_probe.wait_until(tracking, 90, [sim, tracker]), "tracker never ran"
    tracker.kill()

    def coasting():
        return any("coasting" in s.message and s.level == diag.WARN for s in statuses(diags, "auv_sim"))

    assert graph_probe.wait_until(coasting, 20, [sim]), "sim never reported coasting"


def test_tracker_watchdog_cuts_thrust_until_odometry_returns(launch, graph_probe):
    wrenches = graph_probe.listen(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    odom_pub = graph_probe.publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
    tracker = launch(argv("tracker", "odom_timeout_s:=0.5"), "tracker")
    assert graph_probe.wait_until(lambda: matched(odom_pub, wrenches, diags), 90, [tracker])
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])

    def feed(t0, n) -> float:
        """n odometry messages 50 ms apart (a 20 Hz feed); the wall time just before the last one."""
        for k in range(n):
            sent = time.monotonic()
            odom_pub.publish(cv.state_to_odometry(x, t0 + 0.2 * k))
            graph_probe.spin_for(0.05)
        return sent

    last_sent = feed(1.0, 5)
    # Holding station at the first pose while nothing is planned: wrenches, no error.
    assert graph_probe.wait_until(lambda: len(wrenches) >= 3, 10, [tracker])

    def thrust_cut():  # odometry silent for longer than the watchdog allows
        return timeout_errors(diags) and np.all(cv.tau_from_wrench(wrenches[-1]) == 0.0)

    assert graph_probe.wait_until(thrust_cut, 10, [tracker]), "no ERROR diagnostic and zero thrust"
    assert time.monotonic() - last_sent >= 0.5, "the watchdog cut thrust before odom_timeout_s"
    x[0] = 0.5  # back with a pose away from the station: the tracker must push again
    feed(3.0, 5)
    last = 3.0 + 0.2 * 4
    # The answer to the last odometry (stamped with it) pushes, and its diagnostic is no error.
    assert graph_probe.wait_until(lambda: stamped(wrenches, last) and stamped_status(diags, last), 10,
                                  [tracker]), tracker.output()
    assert np.any(cv.tau_from_wrench(stamped(wrenches, last)[-1]) != 0.0)
    assert stamped_status(diags, last)[-1].level != diag.ERROR


def test_bad_input_is_rejected_counted_and_named(launch, graph_probe):
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    odom_pub = graph_probe.publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
    path_pub = graph_probe.publisher(PathMsg, topics.PLAN, topics.CONTROL_QOS)
    tracker = launch(argv("tracker"), "tracker")
    assert graph_probe.wait_until(lambda: matched(odom_pub, path_pub), 90, [tracker])
    good = cv.state_to_odometry(np.zeros(6), 2.0)
    odom_pub.publish(good)
    bad = cv.state_to_odometry(np.zeros(6), 2.2)
    bad.twist.twist.linear.x = float("nan")
    odom_pub.publish(bad)
    odom_pub.publish(cv.state_to_odometry(np.zeros(6), 1.0))  # stamp going backwards
    path_pub.publish(PathMsg(header=good.header))  # empty path
    odom_pub.publish(cv.state_to_odometry(np.zeros(6), 2.4))

    def counted():
        last = [values(s) for s in statuses(diags, "lmpc_tracker") if "odom_rejected" in values(s)]
        return last and int(last[-1]["odom_rejected"]) >= 2 and int(last[-1]["path_rejected"]) >= 1

    assert graph_probe.wait_until(counted, 15, [tracker]), "rejections not counted in /diagnostics"
    # The count is published before the process's log lines are necessarily read from its pipe.
    graph_probe.wait_until(lambda: "empty path" in tracker.output(), 15, [tracker])
    out = tracker.output()
    assert "twist.twist.linear.x" in out and "nan" in out
    assert "going backwards" in out and "empty path" in out
    assert tracker.returncode is None


def test_planner_without_odometry_publishes_nothing_and_says_why(launch, graph_probe):
    paths = graph_probe.listen(PathMsg, topics.PLAN, topics.LATCHED_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    planner = launch(argv("planner", FIG4_GOAL, "status_period_s:=0.3"), "planner")

    def idle_reported():
        return any("no valid odometry" in s.message for s in statuses(diags, "empc_planner"))

    assert graph_probe.wait_until(idle_reported, 90, [planner])
    assert paths == []


def test_goal_inside_obstacle_is_refused(launch, graph_probe):
    from auv_core.obstacles import ObstacleState

    pub = graph_probe.publisher(MarkerArray, topics.OBSTACLES, topics.CONTROL_QOS)
    planner = launch(argv("planner", "goal:=[1.0, 1.0, 0.0]"), "planner")
    assert graph_probe.wait_until(lambda: pub.get_subscription_count() > 0, 90, [planner])
    pub.publish(cv.obstacles_to_markers([ObstacleState(4, (1.1, 1.0), 0.3)], 0.0))
    assert graph_probe.wait_until(lambda: "goal refused" in planner.output(), 15, [planner])
    assert "inside obstacle 4" in planner.output()


def run_refused(cmd: list, env: dict, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run a node that must refuse its configuration and exit. One that hangs instead (seen once, on a
    fresh clone's CI: the planner printed its refusal and was still alive 60 s later) is made to dump
    every thread's Python stack (faulthandler, SIGABRT) before the test fails, so the hang says where."""
    proc = subprocess.Popen([str(a) for a in cmd], env={**env, "PYTHONFAULTHANDLER": "1"},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
        try:
            out, err = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        pytest.fail(f"still running {timeout:g} s after its refusal; its threads:\n{out}{err}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.mark.parametrize(
    ("role", "param", "needle"),
    [("sim", "substeps:=0", "substeps"), ("sim", "mode:=fast", "mode"),
     ("planner", "v_max:=-0.5", "v_max"), ("tracker", "horizon:=0", "horizon"),
     ("tracker", "rho:=1.5", "rho")],
)
def test_bad_parameter_stops_node_naming_it(role, param, needle, ros_env):
    proc = run_refused(argv(role, param), ros_env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert needle in proc.stderr and param.split(":=")[1] in proc.stderr


def start_mission(out: Path, domain: int, *args: str) -> subprocess.Popen:
    """The README's mission script on the test's own domain, output in a pipe."""
    return subprocess.Popen(
        [sys.executable, REPO / "scripts" / "run_mission.py", "--out", out, "--no-plots",
         "--domain-id", str(domain), *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_to_mission_stops_every_child_and_closes_the_bag(sig, tmp_path, ros_domain):
    out = tmp_path / "mission"
    proc = start_mission(out, ros_domain, "--realtime")
    deadline = time.monotonic() + 120
    seen = []
    try:
        for line in proc.stdout:  # its progress lines: "  t =    1.0 s  distance to goal ..."
            seen.append(line)
            progress = re.match(r"\s+t =\s+(\d+\.\d+) s ", line)
            if progress and float(progress.group(1)) >= 1.0:
                break
            assert time.monotonic() < deadline, "mission never started:\n" + "".join(seen)
        else:
            raise AssertionError(f"mission ended before 1 s of sim time: {proc.wait()}\n{''.join(seen)}")
    except AssertionError:
        proc.send_signal(signal.SIGINT)  # its children with it, and what it says on the way out
        rest, _ = proc.communicate(timeout=60)
        logs = "".join(f"\n--- {log.name}\n{log.read_text(errors='replace')}"
                       for log in sorted((out / "logs").glob("*.log")))
        print(rest + logs)
        raise
    proc.send_signal(sig)
    rest, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, rest
    # The mission waits for each child before it exits: none may be left the moment it is gone.
    assert pids_in_domain(ros_domain) == [], "orphan processes left behind"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == f"stopped by {signal.Signals(sig).name}"
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "bag"]) as reader:
        read = sum(1 for _ in reader.messages())
        declared = reader.message_count
    assert read == declared == summary["bag_messages"] > 0


def test_garbage_beside_a_mission_is_rejected_and_mission_succeeds(tmp_path, ros_domain, graph_probe):
    from auv_core.obstacles import ObstacleState

    out = tmp_path / "mission"
    # Real time: a lock-step fig4 can end within a second or two, before every node has matched the
    # test's publishers on a loaded machine (CI once saw the tracker receive no odometry at all).
    proc = start_mission(out, ros_domain, "--quiet", "--realtime")
    odom_pub = graph_probe.publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
    # Transient-local, so it reaches the lock-step tracker's latched plan reader as well.
    path_pub = graph_probe.publisher(PathMsg, topics.PLAN, topics.LATCHED_QOS)
    marker_pub = graph_probe.publisher(MarkerArray, topics.OBSTACLES, topics.CONTROL_QOS)
    nan_odom = cv.state_to_odometry(np.zeros(6), 0.0)
    nan_odom.pose.pose.position.x = float("nan")
    bad_markers = cv.obstacles_to_markers([ObstacleState(9, (0.0, 0.0), 0.2)], 0.0)
    bad_markers.markers[1].scale.x = -1.0
    zero_quat = cv.state_to_odometry(np.zeros(6), 0.0)
    zero_quat.pose.pose.orientation.w = 0.0
    deadline = time.monotonic() + 300
    k = 0
    while proc.poll() is None and time.monotonic() < deadline:
        k += 1
        stamp = cv.sec_to_time(1000.0 + k)  # far ahead of the mission's clock
        nan_odom.header.stamp = zero_quat.header.stamp = stamp
        odom_pub.publish(nan_odom if k % 2 else zero_quat)
        path_pub.publish(PathMsg(header=nan_odom.header))
        for m in bad_markers.markers:
            m.header.stamp = stamp
        marker_pub.publish(bad_markers)
        graph_probe.spin_for(0.05)
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, output
    summary = json.loads((out / "summary.json").read_text())
    rejected = summary["rejected_inputs"]
    assert rejected["lmpc_tracker"]["odom_rejected"] > 0
    assert rejected["lmpc_tracker"]["path_rejected"] > 0
    assert rejected["empc_planner"]["odom_rejected"] > 0
    assert rejected["empc_planner"]["obstacles_rejected"] > 0


@pytest.mark.parametrize(("role", "package", "config"), [
    ("sim", "auv_sim", "auv_sim.yaml"), ("planner", "auv_planner", "empc_planner.yaml"),
    ("tracker", "auv_tracker", "lmpc_tracker.yaml"),
])
def test_shipped_params_file_loads_and_a_bad_one_is_refused(role, package, config, ros_env, tmp_path,
                                                           launch, graph_probe):
    from ament_index_python.packages import get_package_share_directory

    shipped = Path(get_package_share_directory(package)) / "config" / config
    proc = launch(argv(role) + ["--params-file", shipped], role)
    node = NODES[role].node_name

    def up():
        return node in graph_probe.node_names() and UP_LINE[role] in proc.output()

    # Built (every parameter validated) and on the graph, still running: then Ctrl-C ends it cleanly.
    assert graph_probe.wait_until(up, 90, [proc]), f"node did not come up with the shipped {config}"
    assert proc.returncode is None, f"node exited with the shipped {config}"
    assert "[fatal]" not in proc.output()
    assert proc.stop(signal.SIGINT) == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"{node}:\n  ros__parameters:\n    dt: -0.2\n    T: -0.2\n    sample_time: -0.2\n")
    proc = run_refused(argv(role) + ["--params-file", bad], ros_env)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "-0.2" in proc.stderr


def test_tracker_follows_a_path_without_timing_from_another_planner(launch, graph_probe):
    """A nav_msgs/Path with all stamps zero (as many planners send) is re-timed, not refused."""
    wrenches = graph_probe.listen(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    odom_pub = graph_probe.publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
    path_pub = graph_probe.publisher(PathMsg, topics.PLAN, 10)  # default QoS, as Nav2 publishes
    tracker = launch(argv("tracker"), "tracker")
    assert graph_probe.wait_until(lambda: matched(path_pub, odom_pub, wrenches, diags), 90, [tracker])

    def step(t: float) -> dict:
        """Odometry at ``t``; the tracker's diagnostic of that step, once its wrench is here too."""
        odom_pub.publish(cv.state_to_odometry(np.zeros(6), t))
        answered = graph_probe.wait_until(lambda: stamped_status(diags, t) and stamped(wrenches, t), 15,
                                          [tracker])
        assert answered, f"no answer to odometry at t = {t}\n{tracker.output()}"
        return values(stamped_status(diags, t)[-1])

    assert step(1.0)["reference"] != "plan"  # holding station at the first odometry: nothing planned
    from auv_core.plan import Plan

    path = cv.plan_to_path(Plan([1.0, 2.0, 3.0], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    for pose in path.poses:
        pose.header.stamp = cv.sec_to_time(0.0)
    path.header.stamp = cv.sec_to_time(0.0)
    path_pub.publish(path)
    # Odometry and the path come from different writers, unordered: step until the path is in force.
    t, reference, deadline = 1.0, "", time.monotonic() + 15
    while reference != "plan" and time.monotonic() < deadline:
        t = round(t + 0.2, 6)
        reference = step(t)["reference"]
    assert reference == "plan", f"the path was not taken up\n{tracker.output()}"
    assert cv.tau_from_wrench(stamped(wrenches, t)[-1])[0] > 0.0, "not pushing forward along the path"
    assert "empty path" not in tracker.output() and "rejected message on /plan" not in tracker.output()


def test_planner_takes_its_goal_from_the_goal_topic(launch, graph_probe):
    from geometry_msgs.msg import PoseStamped

    from auv_core.obstacles import ObstacleState

    paths = graph_probe.listen(PathMsg, topics.PLAN, topics.LATCHED_QOS)
    odom_pub = graph_probe.publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
    marker_pub = graph_probe.publisher(MarkerArray, topics.OBSTACLES, topics.CONTROL_QOS)
    goal_pub = graph_probe.publisher(PoseStamped, topics.GOAL, 10)
    planner = launch(argv("planner"), "planner")
    assert graph_probe.wait_until(lambda: matched(goal_pub, marker_pub, odom_pub), 90, [planner])
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x, goal.pose.position.y = 3.0, 1.0
    goal.pose.orientation = cv.quaternion_from_yaw(0.0)
    goal_pub.publish(goal)
    for k in range(5):
        t = 0.2 * k
        marker_pub.publish(cv.obstacles_to_markers([ObstacleState(1, (1.5, -1.0), 0.3)], t))
        odom_pub.publish(cv.state_to_odometry(np.zeros(6), t))
        graph_probe.spin_for(0.1)
    assert graph_probe.wait_until(lambda: len(paths) > 0, 15, [planner]), planner.output()
    stamps, poses = cv.path_poses_from_msg(paths[0])
    assert len(poses) == 11 and poses[-1][0] > poses[0][0], "plan does not head for the goal"


def test_a_planner_started_with_another_period_is_refused_naming_both(launch, graph_probe):
    # Started by hand with T = 0.1 s beside a lock-step simulator stepping 0.2 s: one planner step per
    # simulator step would count the stored sequence at half the real rate. It must refuse, not drift.
    planner = launch(argv("planner", "use_sim_time:=true", FIG4_GOAL, "obstacle_sync:=exact", "T:=0.1"),
                     "planner")
    # The tracker waits for the planner's notes long enough that the lock-step run cannot leave a
    # planner behind that is still building its solver (a cold cache compiles for tens of seconds):
    # the scene's duration then ran out before the planner saw two steps to measure the period.
    tracker = launch(argv("tracker", "use_sim_time:=true", "wait_for_planner:=true",
                          "planner_wait_timeout_s:=60.0"), "tracker")
    sim = launch(argv("sim", "mode:=lockstep", "expected_subscribers:=2"), "sim")
    assert graph_probe.wait_until(lambda: planner.returncode is not None, timeout=90.0), planner.output()
    assert planner.returncode == 3
    assert ("control period mismatch: empc_planner (parameter T) has 0.1 s but the simulator "
            "(odometry step) has 0.2") in planner.output()
    for proc in (tracker, sim):
        proc.stop()
