"""The node input boundary over real DDS (issue 10): forged stamps, floods, second publishers and
exceptions in steps. The attacker is a small default-QoS rclpy publisher of the test, as a plain script
on the same machine would be."""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from auv_core.obstacles import ObstacleState
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py import topics
from auv_msgs_py.processes import node_argv


def argv(role: str, *params: str) -> list:
    """The node's argv asking for a status every step (diagnostics.period 0, as run_mission does):
    these tests read the status of each step they feed."""
    return node_argv(role, "diagnostics.period:=0.0", *params)


pytestmark = pytest.mark.ros

PEERS = Path(__file__).parent / "peers"
REPO = Path(__file__).resolve().parents[1]
GOAL = "goal:=[2.5, 2.0, 0.0]"


def statuses(diags: list, name: str) -> list:
    # Either naming (diagnostics.status_owner): "<node>" for its own status, "<node>/inputs" for its inputs.
    return [s for array in diags for s in array.status if _key(s.name) == name]


def _key(status_name: str) -> str:
    node, task = diag.status_owner(status_name)
    return f"{node}/{task}" if task == diag.INPUTS_TASK else node


def values(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def stamped(msgs: list, t: float) -> list:
    return [m for m in msgs if abs(cv.time_to_sec(m.header.stamp) - t) < 1e-6]


def last_value(diags: list, name: str, key: str, default=None):
    found = [values(s)[key] for s in statuses(diags, name) if key in values(s)]
    return found[-1] if found else default


@pytest.fixture
def attacker(graph_probe):
    """A second node on the probe's graph ("/attacker"): publishers made with it are a second source."""
    node = rclpy.create_node("attacker", context=graph_probe.context)
    graph_probe.executor.add_node(node)
    yield node
    graph_probe.executor.remove_node(node)
    node.destroy_node()


def log_time(line: str) -> float:
    """The time of an rclpy log line "[LEVEL] [seconds] [node]: ..." [s]."""
    return float(line.split("] [", 1)[1].split("]", 1)[0])


def matched(*endpoints) -> bool:
    return all(e.subscription.get_publisher_count() > 0 if hasattr(e, "subscription")
               else e.get_subscription_count() > 0 for e in endpoints)


class SimTimeFeed:
    """The test as the simulator for one node under use_sim_time: /clock, then odometry (and obstacles)."""

    def __init__(self, probe, *, obstacles: list | None = None):
        self.probe = probe
        self.clock = probe.publisher(Clock, topics.CLOCK, 10)
        self.odom = probe.publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
        self.markers = probe.publisher(MarkerArray, topics.OBSTACLES, topics.CONTROL_QOS)
        self.obstacles = obstacles
        self.make_markers = cv.obstacles_to_markers  # (obstacles, t) -> the MarkerArray of step t
        self.x = np.zeros(6)

    def endpoints(self):
        return (self.clock, self.odom) + ((self.markers,) if self.obstacles is not None else ())

    def step(self, t: float) -> float:
        """Publish step t; the wall time it was sent."""
        self.clock.publish(Clock(clock=cv.sec_to_time(t)))
        if self.obstacles is not None:
            self.markers.publish(self.make_markers(self.obstacles, t))
        sent = time.monotonic()
        self.odom.publish(cv.state_to_odometry(self.x, t))
        return sent


def wrench_for(wrenches: list):
    """answered(t): the tracker's wrench stamped t is here."""
    return lambda t: bool(stamped(wrenches, t))


def note_for(notes: list):
    """answered(t): the planner's planner_step note for step t is here."""
    return lambda t: any(abs(cv.time_to_sec(n.stamp) - t) < 1e-6 for n in notes)


class Answers(dict):
    """stamp [s] -> steady time the answer stamped so arrived (a subscription of the probe)."""

    def __init__(self, probe, msg_type, topic, qos, stamp_of=lambda m: m.header.stamp):
        super().__init__()
        self.messages: list = []

        def arrived(msg):
            self.setdefault(round(cv.time_to_sec(stamp_of(msg)), 6), time.monotonic())
            self.messages.append(msg)

        self.subscription = probe.node.create_subscription(msg_type, topic, arrived, qos)

    def __call__(self, t: float) -> bool:
        return round(t, 6) in self


def answer_steps(probe, feed, proc, times, answered, timeout=15.0) -> list[float]:
    """Each t of ``times`` in turn: publish step t, wait until ``answered(t)``; the latencies [s]
    (from the answer's arrival time when ``answered`` is an Answers, else as seen by the wait)."""
    latencies = []
    for t in times:
        sent = feed.step(t)
        assert probe.wait_until(lambda t=t: answered(t), timeout, [proc]), \
            f"no answer to step t = {t}\n{proc.tail(30)}"
        arrival = answered.get(round(t, 6)) if isinstance(answered, Answers) else None
        latencies.append((arrival if arrival is not None else time.monotonic()) - sent)
    return latencies


# --- stamps ---------------------------------------------------------------------------------------


def test_forged_future_odometry_is_rejected_and_real_odometry_still_answered(launch, graph_probe):
    """The issue's attack: one valid-looking odometry stamped 20 s ahead, here from the *same* publisher
    as the real data (so only the stamp window can stop it)."""
    wrenches = graph_probe.listen(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    feed = SimTimeFeed(graph_probe)
    tracker = launch(argv("tracker", "use_sim_time:=true"), "tracker")
    assert graph_probe.wait_until(lambda: matched(*feed.endpoints(), wrenches), 90, [tracker])
    times = [round(1.0 + 0.2 * k, 6) for k in range(25)]
    answer_steps(graph_probe, feed, tracker, times[:5], wrench_for(wrenches))
    forged = cv.state_to_odometry(np.array([3.0, 0.0, 0.0, 0.0, 0.0, 0.0]), times[4] + 20.0)
    feed.odom.publish(forged)
    # Every real step after the forgery is still answered, at once (17 were lost before issue 10).
    answer_steps(graph_probe, feed, tracker, times[5:], wrench_for(wrenches))
    assert not stamped(wrenches, times[4] + 20.0), "the forged odometry was answered"
    out = tracker.output()
    assert "header.stamp" in out and "in the future of /clock" in out
    assert "going backwards" not in out


def test_forged_obstacle_stamps_never_hide_real_obstacles(launch, graph_probe):
    """An obstacle array with only a DELETEALL stamped +1e6 s (the issue: every real obstacle after it
    was rejected), and an array without any marker (no stamp at all): both rejected, every real step
    still planned."""
    notes = graph_probe.listen(Header, topics.PLANNER_STEP, topics.STEP_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    feed = SimTimeFeed(graph_probe, obstacles=[ObstacleState(1, (1.2, 1.0), 0.3)])
    planner = launch(argv("planner", "use_sim_time:=true", GOAL), "planner")
    assert graph_probe.wait_until(lambda: matched(*feed.endpoints(), notes), 90, [planner])
    times = [round(0.2 * k, 6) for k in range(20)]
    answer_steps(graph_probe, feed, planner, times[:3], note_for(notes))
    forged = MarkerArray(markers=[Marker(action=Marker.DELETEALL)])
    forged.markers[0].header.frame_id = "map"
    forged.markers[0].header.stamp = cv.sec_to_time(times[2] + 1e6)
    feed.markers.publish(forged)
    feed.markers.publish(MarkerArray())
    answer_steps(graph_probe, feed, planner, times[3:], note_for(notes))

    def counted():
        return int(last_value(diags, "empc_planner", "obstacles_rejected", 0)) == 2

    assert graph_probe.wait_until(counted, 10, [planner]), planner.tail(30)
    out = planner.output()
    assert "in the future of /clock" in out  # (the unstamped one is the same field: counted, not logged)
    assert "going backwards" not in out


def test_forged_wrench_stamp_never_stalls_the_lockstep_simulator(launch, graph_probe):
    """A wrench stamped 20 s ahead of the simulated time (the issue: the sim then rejected 45 real
    wrenches as going backwards): rejected, and the next real wrench advances the plant."""
    odom = graph_probe.listen(Odometry, topics.ODOM, topics.CONTROL_QOS)
    wrench_pub = graph_probe.publisher(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    sim = launch(argv("sim", "mode:=lockstep", "expected_subscribers:=1", "expected_obstacle_subscribers:=0",
                      "command_timeout_s:=20.0"), "sim")
    assert graph_probe.wait_until(lambda: bool(odom) and matched(wrench_pub), 90, [sim]), sim.tail()
    for k in range(8):
        t = round(0.2 * k, 6)
        assert graph_probe.wait_until(lambda t=t: stamped(odom, t), 15, [sim]), sim.tail()
        if k == 2:
            wrench_pub.publish(cv.tau_to_wrench(np.zeros(3), t + 20.0))
        wrench_pub.publish(cv.tau_to_wrench(np.zeros(3), t))
    assert "in the future of the simulated time" in sim.output()
    assert "going backwards" not in sim.output()


# --- one source per control topic -----------------------------------------------------------------


def test_second_odometry_publisher_is_named_and_ignored(launch, graph_probe, attacker):
    wrenches = graph_probe.listen(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    feed = SimTimeFeed(graph_probe)
    forged_pub = attacker.create_publisher(Odometry, topics.ODOM, 10)
    tracker = launch(argv("tracker", "use_sim_time:=true"), "tracker")
    assert graph_probe.wait_until(lambda: matched(*feed.endpoints(), forged_pub, wrenches), 90, [tracker])
    times = [round(1.0 + 0.2 * k, 6) for k in range(12)]
    answer_steps(graph_probe, feed, tracker, times[:3], wrench_for(wrenches))  # the probe is the source
    far = np.array([4.0, -3.0, 1.0, 0.5, 0.0, 0.0])
    for t in times[3:]:
        forged_pub.publish(cv.state_to_odometry(far, t + 0.1))  # newer than each real one, in the window
        answer_steps(graph_probe, feed, tracker, [t], wrench_for(wrenches))
        assert not stamped(wrenches, t + 0.1), f"answered the forged odometry at {t + 0.1}"
    # Holding station at the real first pose all along: the forged pose never moved the reference.
    last = cv.tau_from_wrench(stamped(wrenches, times[-1])[-1])
    assert np.all(np.abs(last) < 1e-6), last

    def reported():
        # The status is published once a second: wait for one that has counted every forged message.
        return any(s.level == diag.ERROR and "/attacker" in s.message and topics.ODOM in s.message
                   and int(values(s)["odom.foreign"]) >= len(times) - 3
                   for s in statuses(diags, "lmpc_tracker/inputs"))

    assert graph_probe.wait_until(reported, 10, [tracker]), "no ERROR naming the second publisher"
    status = [s for s in statuses(diags, "lmpc_tracker/inputs") if s.level == diag.ERROR][-1]
    v = values(status)
    assert v["odom.source"] == "/test_probe" and int(v["odom.foreign"]) >= len(times) - 3
    assert "/attacker" in v["odom.publishers"] and "/test_probe*" in v["odom.publishers"]
    assert "not the source" in tracker.output()


def test_second_odometry_publisher_cannot_move_the_planner(launch, graph_probe, attacker):
    paths = graph_probe.listen(PathMsg, topics.PLAN, topics.LATCHED_QOS)
    notes = graph_probe.listen(Header, topics.PLANNER_STEP, topics.STEP_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    feed = SimTimeFeed(graph_probe, obstacles=[ObstacleState(1, (1.2, 1.0), 0.3)])
    forged_pub = attacker.create_publisher(Odometry, topics.ODOM, 10)
    planner = launch(argv("planner", "use_sim_time:=true", GOAL), "planner")
    assert graph_probe.wait_until(lambda: matched(*feed.endpoints(), forged_pub, notes), 90, [planner])
    times = [round(0.2 * k, 6) for k in range(15)]
    answer_steps(graph_probe, feed, planner, times[:2], note_for(notes))
    for t in times[2:]:
        # A pose that would make any plan start elsewhere; stamped just after each real step.
        forged_pub.publish(cv.state_to_odometry(np.array([2.0, -1.5, 3.0, 0.0, 0.0, 0.0]), t + 0.1))
        answer_steps(graph_probe, feed, planner, [t], note_for(notes))
        assert not note_for(notes)(round(t + 0.1, 6)), "the planner stepped on the forged odometry"
    assert paths, planner.tail(30)
    for path in paths:
        _stamps_, poses = cv.path_poses_from_msg(path)
        assert math.dist(poses[0][:2], (0.0, 0.0)) < 1e-6, "a plan started from the forged pose"

    def reported():
        return any(s.level == diag.ERROR and "/attacker" in s.message
                   for s in statuses(diags, "empc_planner/inputs"))

    assert graph_probe.wait_until(reported, 10, [planner]), "no ERROR naming the second publisher"


# --- floods ---------------------------------------------------------------------------------------


ODOM_TIMEOUT_S = 2.0  # the flood test's tracker watchdog [s]


def flood(launch, label: str, *args: str):
    return launch([sys.executable, PEERS / "flood.py", "--name", label, *args], label)


@pytest.mark.parametrize("single_source", [True, False], ids=["single_source", "validate_all"])
def test_flood_of_invalid_messages_neither_trips_the_watchdog_nor_delays_control(
        single_source, launch, graph_probe, capsys):
    """Real-time-like feed at 5 Hz (the test is the source) beside a flood of invalid messages on every
    topic the tracker reads, /clock included (400 messages/s per topic from one process, 10 000-pose
    Paths among them): every step is answered, no watchdog trip, and the answer's latency stays
    bounded."""
    answers = Answers(graph_probe, WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    feed = SimTimeFeed(graph_probe)
    # The watchdog at 2 s, not 1: this test's own feed pauses up to ~0.9 s on a loaded 2-core machine
    # (measured, `gaps` below), which is not the tracker's doing. A starved control step still shows:
    # as a step not answered within 15 s, and in the latency bounds at the end.
    tracker = launch(argv("tracker", "use_sim_time:=true", f"single_source:={str(single_source).lower()}",
                          f"odom_timeout_s:={ODOM_TIMEOUT_S}"), "tracker")
    assert graph_probe.wait_until(lambda: matched(*feed.endpoints(), answers), 90, [tracker])
    times = (round(1.0 + 0.2 * k, 6) for k in range(100_000))

    gaps = [0.0]  # the feed's own longest pause between two odometry messages [s] (this process's jitter)
    long_pauses = [0]  # the feed's own pauses long enough to trip the watchdog by themselves
    last_sent = [time.monotonic()]

    def run(steps: int | None = None, until=None) -> list[float]:
        """Feed steps at 5 Hz, as the real-time simulator does: ``steps`` of them, or until ``until()``."""
        latencies: list[float] = []
        while (len(latencies) < steps) if steps is not None else not until():
            latencies += answer_steps(graph_probe, feed, tracker, [next(times)], answers)
            now = time.monotonic()
            pause = now - latencies[-1] - last_sent[0]
            long_pauses[0] += int(pause > ODOM_TIMEOUT_S - 0.3)
            gaps[0], last_sent[0] = max(gaps[0], pause), now - latencies[-1]
            graph_probe.spin_for(max(0.0, 0.2 - latencies[-1]))
        return latencies

    quiet = run(15)
    # The test does not listen to the flooded topics (it would starve itself, not the tracker).
    attack = flood(launch, "flooder", "--rate", "400", "--topics", "odom,plan,planner_step,clock")
    run(until=lambda: "odom" in attack.output() or attack.returncode is not None)  # keep feeding meanwhile
    flooded = run(60)

    def rejected() -> int:
        return int(last_value(diags, "lmpc_tracker", "odom_rejected", 0))

    assert graph_probe.wait_until(lambda: rejected() > 1000, 20, [tracker]), rejected()
    attack.stop()
    trips = int(last_value(diags, "lmpc_tracker", "watchdog_trips", -1))
    # Only a pause of the feed itself may trip the watchdog (then rightly: no odometry for that long);
    # a trip with a regular feed is the flood starving the tracker — the bug this test is about.
    assert trips <= long_pauses[0], \
        f"the watchdog tripped {trips} times, the feed paused long enough {long_pauses[0]} times " \
        f"(its longest gap {gaps[0]:.2f} s)"
    p95 = sorted(flooded)[int(0.95 * len(flooded))]
    with capsys.disabled():
        print(f"\n[flood, single_source={single_source}] answer latency quiet median "
              f"{statistics.median(quiet) * 1e3:.1f} ms / max {max(quiet) * 1e3:.1f} ms; flooded median "
              f"{statistics.median(flooded) * 1e3:.1f} ms / p95 {p95 * 1e3:.1f} ms / max "
              f"{max(flooded) * 1e3:.1f} ms; rejected {rejected()} odometry, "
              f"{last_value(diags, 'lmpc_tracker', 'path_rejected')} paths, "
              f"{last_value(diags, 'lmpc_tracker', 'planner_step_rejected')} notes; "
              f"feed's longest gap {gaps[0] * 1e3:.0f} ms; "
              f"flood sent {attack.output().strip().splitlines()[-1]}")
    # Loose bounds (2 shared cores, other tests running): a step answered well within a period.
    assert statistics.median(flooded) < 0.1 and p95 < 0.2, (quiet, flooded)
    assert tracker.returncode is None


# --- no exception escapes a step ------------------------------------------------------------------


def test_odometry_of_1e300_never_costs_the_tracker_a_wrench(launch, graph_probe):
    """The issue: odometry with 1e300 values made the tracker raise a CasADi error, no wrench that
    step. Now: rejected at conversion (a magnitude bound) or the step's exception handled (sat(τ_h));
    either way the tracker lives and every real step after it is answered."""
    wrenches = graph_probe.listen(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    feed = SimTimeFeed(graph_probe)
    tracker = launch(argv("tracker", "use_sim_time:=true"), "tracker")
    assert graph_probe.wait_until(lambda: matched(*feed.endpoints(), wrenches), 90, [tracker])
    times = [round(1.0 + 0.2 * k, 6) for k in range(12)]
    answer_steps(graph_probe, feed, tracker, times[:3], wrench_for(wrenches))
    feed.x = np.array([1e300, 0.0, 0.0, 0.0, 0.0, 0.0])
    sent = feed.step(times[3])

    def outcome() -> str:
        if int(last_value(diags, "lmpc_tracker/inputs", "odom.rejected", 0)) >= 1:
            return "rejected"  # conversions' magnitude bound
        if int(last_value(diags, "lmpc_tracker", "step_exceptions", 0)) >= 1:
            return "fell back"  # the step raised; its exception was handled
        return ""

    assert graph_probe.wait_until(outcome, 15, [tracker]), tracker.tail(30)
    assert sent and tracker.returncode is None
    if outcome() == "fell back":  # a finite wrench for that step, and an ERROR
        tau = cv.tau_from_wrench(stamped(wrenches, times[3])[-1])
        assert np.all(np.isfinite(tau))
        assert any(s.level == diag.ERROR and "step failed" in s.message
                   for s in statuses(diags, "lmpc_tracker"))
    feed.x = np.zeros(6)
    answer_steps(graph_probe, feed, tracker, times[4:], wrench_for(wrenches))
    assert "Traceback" not in tracker.output()


def test_an_obstacle_arrow_of_1e300_m_per_s_never_makes_the_planner_exit(launch, graph_probe):
    """The issue: one marker with an arrow velocity of 1e300 raised in hazard.py and the planner exited.
    Now the step is answered (its note published, an ERROR, the vehicle stopped or the last plan kept)
    and the planner plans again once the obstacles are sane."""
    notes = graph_probe.listen(Header, topics.PLANNER_STEP, topics.STEP_QOS)
    diags = graph_probe.listen(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
    feed = SimTimeFeed(graph_probe, obstacles=[ObstacleState(1, (1.2, 1.0), 0.3)])
    planner = launch(argv("planner", "use_sim_time:=true", GOAL), "planner")
    assert graph_probe.wait_until(lambda: matched(*feed.endpoints(), notes), 90, [planner])
    times = [round(0.2 * k, 6) for k in range(14)]
    answer_steps(graph_probe, feed, planner, times[:3], note_for(notes))

    def absurd(obstacles, t):  # the arrow's tip 1e300 m away: velocity 1e300 m/s
        msg = cv.obstacles_to_markers(obstacles, t)
        msg.markers[2].points[1].x = 1e300
        return msg

    feed.make_markers = absurd
    answer_steps(graph_probe, feed, planner, times[3:6], note_for(notes))
    feed.make_markers = cv.obstacles_to_markers
    answer_steps(graph_probe, feed, planner, times[6:], note_for(notes))
    assert planner.returncode is None and "Traceback" not in planner.output()
    planner_status = [values(s) for s in statuses(diags, "empc_planner") if "solved" in values(s)]
    exceptions = int(planner_status[-1]["step_exceptions"])
    rejected = int(planner_status[-1]["obstacles_rejected"])
    assert exceptions >= 1 or rejected >= 3, planner_status[-1]
    if exceptions:
        assert any(s.level == diag.ERROR and "step failed" in s.message
                   for s in statuses(diags, "empc_planner"))



# --- all of it beside a real-time mission ---------------------------------------------------------


def test_a_realtime_mission_beside_a_flood_and_a_forger_still_reaches(launch, graph_probe, ros_domain,
                                                                      tmp_path, capsys):
    """The issue's setting: a real-time fig4 mission, and beside it (once it runs: a publisher there
    before the real source would be the "first matched" one) one process flooding every topic with
    invalid messages (≈600/s per topic, big Paths and MarkerArrays among them) that also reads /clock
    and forges valid-looking odometry at the goal, an empty obstacle list from the far future, a 1e6 N
    wrench, a plan into an obstacle and a /clock 30 s ahead, each stamped inside any window. The
    mission reaches with no collision and the tracker's watchdog never trips."""
    out = tmp_path / "mission"
    odom = graph_probe.listen(Odometry, topics.ODOM, topics.CONTROL_QOS)
    mission = launch([sys.executable, REPO / "scripts" / "run_mission.py", "--out", out, "--no-plots",
                      "--quiet", "--domain-id", str(ros_domain), "--realtime"], "mission")
    running = graph_probe.wait_until(lambda: odom and cv.time_to_sec(odom[-1].header.stamp) >= 0.4, 120,
                                     [mission])
    assert running, mission.output()
    attack = flood(launch, "flooder", "--rate", "600", "--forge")
    assert mission.wait(300) == 0, mission.output() + attack.tail()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached"] is True and summary["collisions"] == 0, summary
    tracker_log = (out / "logs" / "tracker.log").read_text()
    sim_log = (out / "logs" / "sim.log").read_text()
    (stopped,) = [log_time(line) for line in sim_log.splitlines() if "plant stopped" in line]
    trips = [line for line in tracker_log.splitlines() if "thrust cut" in line and log_time(line) < stopped]
    assert not trips, f"the tracker's watchdog tripped during the run: {trips}"  # (after it: expected)
    # run_mission names each input's node (source_nodes): the flooder is reported as not that node
    assert "publisher on /odom other than its expected source /auv_sim: /flooder" in tracker_log
    assert "publisher on /cmd_wrench other than its expected source /lmpc_tracker: /flooder" in sim_log
    with capsys.disabled():
        print(f"\n[mission beside a flood] {summary['reason']}, sim {summary['sim_time_s']:.1f} s in "
              f"{summary['wall_time_s']:.1f} s wall, min clearance {summary['min_clearance_m']:.3f} m, "
              f"rejected {summary.get('rejected_inputs')}; "
              f"flood sent {attack.output().strip().splitlines()[-1]}")
