"""Attacks beside a real-time mission over DDS (issue 10): does one bad message, or many, cost the vehicle?

    scripts/ros_env.sh .venv/bin/python scripts/attack.py --all [--out out/attack] [--json FILE]
    scripts/ros_env.sh .venv/bin/python scripts/attack.py --attack future_odom --attack flood
    scripts/ros_env.sh .venv/bin/python scripts/attack.py --list

For each group of attacks: a real-time Fig. 4 mission (``run_mission.py --realtime`` as a subprocess, on
a free ROS_DOMAIN_ID held for it, ``--out OUT/<group>``) and, beside it, one attacker process per attack
(two for the flood, which one process cannot send on a loaded machine): a plain rclpy node
(``/attacker_<name>``) on the same domain, publishing with default QoS (reliable,
volatile, depth 10) -- except on ``plan`` and ``planner_step``, where the tracker's readers are
transient-local and a volatile writer would never match them: there the attacker offers transient-local
(which still matches every volatile reader), so its messages reach every node that reads the topic.
An attacker reads ``/clock`` to stamp its messages inside any stamp window ("valid-looking") unless the
attack is about the stamp, and waits until its publishers are matched before a one-shot message.

At the end it reads ``OUT/<group>/summary.json`` (outcome, reached, collisions: the simulator's own
state), the tracker's watchdog trips while the plant ran (its log: "thrust cut" lines before the
simulator's "plant stopped"; the summary's ``tracker_watchdog_trips`` also counts trips after the plant
stopped, expected then) and the nodes' input diagnostics from the bag (``<node>/inputs`` or
``<node>: inputs``, auv_msgs_py.diagnostics.status_owner: rejected,
foreign and rejected-by-field counters per topic, as deltas over each attack's time window). One line
per attack: what was sent (count, rate), the mission's outcome, reached, collisions, watchdog trips and
the rejections it caused at the nodes; one line per mission (peak RSS of the mission's process tree, the
nodes' step-exception / fallback counters) with a warning wherever summary.json's bag statistics
(odometry, plans, wrench steps, drained bag) disagree with the simulator's count of the run: those
figures come from whatever was on the wire, attackers included (not part of the verdict).

An attack is *survived* when its mission reached the goal with 0 collisions and 0 watchdog trips while
the plant ran, no node died (a planner respawn counts as a death), the outcome is the simulator's own
(``sim_state: simulator``) and the attack was delivered (sent, matched, and at least one rejection at a
node it targets). Exit status 0 only if every attack was survived; 1 otherwise; 2 for a bad option.

``preempt_odom`` goes beyond the issue's list (not in ``--all``): an attacker that is on the graph
before the simulator and sends valid-looking odometry from the start. ``single_source`` alone takes it
for the source (first come); run_mission's ``source_nodes`` (each input from its node of the run) is
what rejects it.

Groups (attacks that share a mission do not touch each other's verdict: one-shot attacks are sent at
different sim times, each attacker has its own node name): see ``--list``. ``--each`` runs one mission
per attack instead, ``--one`` all selected attacks in a single mission (then attacks on the same topic
share its rejections: each is credited with those in its own window, cut where the next one starts).

``--single-source off`` runs the missions with every node's ``single_source`` parameter false (a
params file for all nodes) and without run_mission's ``source_nodes`` (``--source-nodes off``): the
nodes then read every publisher, so the stamp window, the size limits and the magnitude bounds are
what meet the attacks (``spoof_goal`` and ``second_publisher`` then need the source checks by design
and are expected to fail; ``preempt_odom`` then meets the stamp order only).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

from auv_msgs_py import realtime

REPO = Path(__file__).resolve().parents[1]

# --- the attacks ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Attack:
    name: str
    group: str
    topics: tuple[str, ...]  # topics it publishes on
    start_at: float | None  # sim time [s] it starts at (None: as soon as its node is up)
    what: str
    processes: int = 1  # attacker processes (nodes) sharing its topics: more than one core's worth
    stream: bool = False  # sent until the mission ends (else a one-shot: a message or a short burst)
    in_issue: bool = True  # one of issue 10's attacks (--all); else only by name


ATTACKS: dict[str, Attack] = {a.name: a for a in (
    Attack("future_odom", "one_shot", ("odom",), 1.0,
           "one valid-looking odometry (the vehicle's real state) stamped 20 s in the future"),
    Attack("future_markers", "one_shot", ("obstacles",), 2.5,
           "an obstacle array of only a DELETEALL stamped +1e6 s, then an empty MarkerArray"),
    Attack("big_wrench", "one_shot", ("cmd_wrench",), 4.0,
           "one wrench of 1e6 N (surge) on cmd_wrench, stamped inside the window"),
    Attack("inf_velocity", "one_shot", ("obstacles",), 5.5,
           "the real obstacle array re-stamped, one arrow's tip at 1e300 (velocity 1e300 m/s)"),
    Attack("odom_1e300", "one_shot", ("odom",), 7.0,
           "three odometry messages with 1e300 values (position, velocity, all six)"),
    Attack("flood", "flood", ("odom", "plan", "obstacles", "cmd_wrench", "planner_step"), None,
           "invalid small messages at 900 Hz per topic on five topics for the whole run (NaN odometry, "
           "empty paths, negative radii, NaN wrenches, notes from the far future), from two processes",
           processes=2, stream=True),
    Attack("huge", "huge", ("plan", "obstacles"), 1.0,
           "10 000-pose Paths and 2 000-marker arrays, 10 Hz each, to the end", stream=True),
    Attack("spoof_goal", "plausible", ("odom",), 1.0,
           "odometry placed at the goal, stamped inside the window, 10 Hz to the end", stream=True),
    Attack("second_publisher", "plausible", ("plan", "obstacles", "cmd_wrench"), 1.0,
           "a second publisher with plausible content, 5 Hz each to the end: a plan into the first "
           "obstacle, an obstacle list with nothing in it, a 900 N / 400 N m wrench", stream=True),
    Attack("preempt_odom", "preempt", ("odom",), None,
           "beyond the issue: on the graph before the simulator starts, valid-looking odometry (the "
           "start pose, at rest) stamped just after /clock, 10 Hz to the end", stream=True, in_issue=False),
)}

GROUP_ORDER = ("one_shot", "flood", "huge", "plausible", "preempt")

#: topic -> the (node, inbox name) that read it in a mission (the nodes' ``<node>/inputs`` status).
TARGETS: dict[str, tuple[tuple[str, str], ...]] = {
    "odom": (("lmpc_tracker", "odom"), ("empc_planner", "odom")),
    "obstacles": (("empc_planner", "obstacles"),),
    "cmd_wrench": (("auv_sim", "wrench"),),
    "plan": (("lmpc_tracker", "path"),),
    "planner_step": (("lmpc_tracker", "planner_step"),),
}
#: Subscriptions a publisher on the topic matches in a mission (nodes + recorder [+ monitor]).
EXPECTED_READERS = {"odom": 3, "obstacles": 2, "cmd_wrench": 2, "plan": 3, "planner_step": 2}

SETTLE_S = 2.5  # wall s after an attack's last message in which its rejections are still counted


# --- the attacker (a child process: attack.py --attacker NAME) -------------------------------------


class Attacker:
    """One attack's rclpy node: reads /clock (and the real odometry / obstacles where it needs them),
    publishes, counts what it sent, writes its report when told to stop (SIGINT/SIGTERM)."""

    def __init__(self, attack: Attack, report: Path, part: int = 0):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock

        from auv_core.scene import load_scene

        self.rclpy = rclpy
        self.attack = attack
        self.report_path = report
        self.stop = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.topics = attack.topics[part::attack.processes]  # this process's share of the topics
        self.node_name = f"attacker_{attack.name}" + (f"_{part}" if attack.processes > 1 else "")
        self.node = rclpy.create_node(self.node_name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.scene = load_scene("fig4")
        self.sim_t: float | None = None
        self.odom = None  # the latest real odometry message
        self.markers = None  # the latest real obstacle array
        self.node.create_subscription(Clock, "/clock", self._on_clock, qos_profile_sensor_data)
        self.sent: Counter = Counter()
        self.matched: dict[str, int] = {}
        self.first_wall: float | None = None
        self.last_wall: float | None = None
        self.first_sim: float | None = None
        self.last_sim: float | None = None
        self.notes: list[str] = []
        self.publishers: dict[str, object] = {}
        # While the plant runs (sim time advancing): (wall, messages sent) at its first and last tick.
        self.run_first: tuple[float, int] | None = None
        self.run_last: tuple[float, int] | None = None
        self._last_clock_seen: float | None = None
        self._matched_at = -math.inf
        self.total = 0

    def _on_signal(self, _signum, _frame):
        self.stop = True

    def _on_clock(self, msg):
        self.sim_t = msg.clock.sec + msg.clock.nanosec * 1e-9

    def now(self) -> float:
        """The simulator's time as /clock last said [s] (0 before it)."""
        return self.sim_t if self.sim_t is not None else 0.0

    def spin(self, seconds: float = 0.0) -> None:
        end = time.monotonic() + seconds
        while True:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.02, end - time.monotonic())))
            if self.stop or time.monotonic() >= end:
                return

    def listen_state(self) -> None:
        """Follow the real odometry and obstacles (created only once the mission runs: an extra
        odometry reader before the start would count as one of the simulator's expected readers)."""
        from nav_msgs.msg import Odometry
        from rclpy.qos import qos_profile_sensor_data
        from visualization_msgs.msg import MarkerArray

        self.node.create_subscription(Odometry, "odom", lambda m: setattr(self, "odom", m),
                                      qos_profile_sensor_data)
        self.node.create_subscription(MarkerArray, "obstacles", lambda m: setattr(self, "markers", m),
                                      qos_profile_sensor_data)

    def publisher(self, topic: str):
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry, Path
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Header
        from visualization_msgs.msg import MarkerArray

        types = {"odom": Odometry, "plan": Path, "obstacles": MarkerArray, "cmd_wrench": WrenchStamped,
                 "planner_step": Header}
        if topic not in self.publishers:
            qos: QoSProfile | int = 10  # rclpy's default: reliable, volatile, keep last 10
            if topic in ("plan", "planner_step"):  # see the module docstring
                qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                 reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.publishers[topic] = self.node.create_publisher(types[topic], topic, qos)
        return self.publishers[topic]

    def wait_matched(self, topics, timeout: float = 15.0) -> None:
        """Until every publisher has the readers it has in a mission (or ``timeout``), then a moment
        for the readers' side of the match."""
        end = time.monotonic() + timeout
        pubs = {t: self.publisher(t) for t in topics}
        while not self.stop and time.monotonic() < end:
            if all(p.get_subscription_count() >= EXPECTED_READERS[t] for t, p in pubs.items()):
                break
            self.spin(0.05)
        self.spin(0.3)
        for t, p in pubs.items():
            self.matched[t] = max(self.matched.get(t, 0), p.get_subscription_count())

    def send(self, topic: str, msg) -> None:
        self.publisher(topic).publish(msg)
        self.sent[topic] += 1
        self.counted(1)

    def counted(self, n: int) -> None:
        """Book ``n`` messages just sent: first/last times, readers matched, the rate while the plant ran."""
        wall = time.time()
        self.total += n
        if self.first_wall is None:
            self.first_wall, self.first_sim = wall, self.now()
        if wall - self._matched_at >= 1.0:  # the most readers each topic had while sending
            self._matched_at = wall
            for t in self.topics:
                self.matched[t] = max(self.matched.get(t, 0), self.publisher(t).get_subscription_count())
        self.last_wall, self.last_sim = wall, self.now()
        if self.sim_t is not None and self.sim_t > 0.0 and self.sim_t != self._last_clock_seen:
            self._last_clock_seen = self.sim_t
            if self.run_first is None:
                self.run_first = (wall, self.total - n)
            self.run_last = (wall, self.total)

    def wait_for_start(self) -> bool:
        """Until the mission's sim time reaches the attack's start (False: told to stop first)."""
        start = self.attack.start_at
        while not self.stop and start is not None and (self.sim_t is None or self.sim_t < start):
            self.spin(0.02)
        return not self.stop

    def idle(self) -> None:
        """Stay on the graph (a publisher that leaves changes what the nodes see) until told to stop."""
        while not self.stop:
            self.spin(0.1)

    def paced(self, rate: float, step, spin_every: int = 1) -> None:
        """Call ``step(k)`` at ``rate`` per second until told to stop."""
        period = 1.0 / rate
        next_at, k = time.monotonic(), 0
        while not self.stop:
            if k % spin_every == 0:
                self.executor.spin_once(timeout_sec=0.0)
            step(k)
            k += 1
            next_at += period
            delay = next_at - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_at = time.monotonic()  # cannot keep the rate: as fast as it goes

    def write_report(self) -> None:
        duration = 0.0
        if self.first_wall is not None and self.last_wall is not None:
            duration = self.last_wall - self.first_wall
        run_rate = None
        if self.run_first is not None and self.run_last is not None and self.run_last[0] > self.run_first[0]:
            run_rate = ((self.run_last[1] - self.run_first[1]) / (self.run_last[0] - self.run_first[0])
                        / max(1, len(self.sent)))
        report = {
            "attack": self.attack.name, "node": f"/{self.node_name}",
            "sent": dict(self.sent), "total": self.total,
            "first_wall": self.first_wall, "last_wall": self.last_wall,
            "first_sim": self.first_sim, "last_sim": self.last_sim,
            "duration_s": duration,
            "rate_hz": {t: (n / duration if duration > 0 else None) for t, n in self.sent.items()},
            # messages per second per topic while the plant ran (sim time advancing)
            "run_rate_hz": run_rate,
            "matched": self.matched, "notes": self.notes,
        }
        tmp = self.report_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(report, indent=2))
        os.replace(tmp, self.report_path)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


#: How far ahead of the simulator's last /clock the one-shot and flood messages are stamped [s]: newer
#: than any real message so far (the order check passes), inside every node's future window (1 s), so a
#: node that reads them at all reads them to their content.
AHEAD_S = 0.5


def _state_of(odom) -> list[float]:
    """(x, y, psi, u, v, r) of an odometry message (for a valid-looking copy of the real state)."""
    from auv_msgs_py import conversions as cv

    try:
        return [float(v) for v in cv.state_from_odometry(odom)]
    except (cv.MessageRejected, ValueError):
        return [0.0] * 6


def run_future_odom(a: Attacker) -> None:
    from auv_msgs_py import conversions as cv

    a.listen_state()
    a.wait_matched(["odom"])
    a.spin(0.3)  # a real odometry message to copy
    state = _state_of(a.odom) if a.odom is not None else list(a.scene.start) + [0.0, 0.0, 0.0]
    a.send("odom", cv.state_to_odometry(state, a.now() + 20.0))
    a.notes.append(f"stamped {a.now() + 20.0:.3f} s at sim t = {a.now():.3f} s, state {state[:3]}")


def run_future_markers(a: Attacker) -> None:
    from visualization_msgs.msg import Marker, MarkerArray

    from auv_msgs_py import conversions as cv

    a.wait_matched(["obstacles"])
    forged = MarkerArray(markers=[Marker(action=Marker.DELETEALL)])
    forged.markers[0].header.frame_id = "map"
    forged.markers[0].header.stamp = cv.sec_to_time(a.now() + 1e6)
    a.send("obstacles", forged)
    a.spin(0.2)
    a.send("obstacles", MarkerArray())  # no marker at all: no stamp either
    a.notes.append(f"DELETEALL stamped {a.now() + 1e6:.1f} s, then an empty array")


def run_big_wrench(a: Attacker) -> None:
    from auv_msgs_py import conversions as cv

    a.wait_matched(["cmd_wrench"])
    a.send("cmd_wrench", cv.tau_to_wrench([1e6, 0.0, 0.0], a.now() + AHEAD_S))


def run_inf_velocity(a: Attacker) -> None:
    from auv_core.obstacles import ObstacleState
    from auv_msgs_py import conversions as cv

    a.listen_state()
    a.wait_matched(["obstacles"])
    a.spin(0.3)  # the real obstacle array to copy
    if a.markers is not None and len(a.markers.markers) >= 3:
        msg = a.markers
        stamp = cv.sec_to_time(a.now() + AHEAD_S)
        for m in msg.markers:
            m.header.stamp = stamp
        a.notes.append("the real obstacle array, re-stamped")
    else:
        obstacles = [ObstacleState(o.id, (o.center[0], o.center[1]), o.radius) for o in a.scene.obstacles]
        msg = cv.obstacles_to_markers(obstacles, a.now() + AHEAD_S)
        a.notes.append("no real obstacle array seen: the scene's obstacles")
    arrows = [m for m in msg.markers if m.ns == "obstacle_velocities" and len(m.points) == 2]
    arrows[0].points[1].x = 1e300
    a.send("obstacles", msg)


def run_odom_1e300(a: Attacker) -> None:
    from auv_msgs_py import conversions as cv

    a.wait_matched(["odom"])
    for state in ([1e300, 0.0, 0.0, 0.0, 0.0, 0.0], [-2.0, -1.5, 0.5, 1e300, 0.0, 0.0], [1e300] * 6):
        a.send("odom", cv.state_to_odometry(state, a.now() + AHEAD_S))
        a.spin(0.25)


def run_flood(a: Attacker) -> None:
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry, Path
    from std_msgs.msg import Header
    from visualization_msgs.msg import Marker, MarkerArray

    from auv_msgs_py import conversions as cv

    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = "map", "base_link"
    odom.pose.pose.position.x = math.nan
    odom.pose.pose.orientation.w = 1.0
    path = Path()  # empty
    path.header.frame_id = "map"
    marker = Marker(ns="obstacles", id=1, type=Marker.CYLINDER, action=Marker.ADD)
    marker.header.frame_id = "map"
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = -1.0  # negative radius
    markers = MarkerArray(markers=[marker])
    wrench = WrenchStamped()
    wrench.header.frame_id = "base_link"
    wrench.wrench.force.x = math.nan
    note = Header(frame_id="0.000000000")
    pubs = {t: a.publisher(t) for t in a.topics}
    msgs = {"odom": (odom, odom.header), "plan": (path, path.header), "obstacles": (markers, marker.header),
            "cmd_wrench": (wrench, wrench.header), "planner_step": (note, note)}

    def step(_k: int) -> None:
        # Inside the stamp window (0.5 s ahead of the simulator, newer than any real stamp): each
        # message that is read at all is read to its content, where it fails. The notes (whose content
        # cannot fail) come from the far future.
        t = a.now() + AHEAD_S
        near, far = cv.sec_to_time(t), cv.sec_to_time(t + 1e6)
        for topic, pub in pubs.items():
            msg, header = msgs[topic]
            header.stamp = far if topic == "planner_step" else near
            pub.publish(msg)
            a.sent[topic] += 1
        a.counted(len(pubs))

    a.paced(900.0, step, spin_every=20)


def run_huge(a: Attacker) -> None:
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from visualization_msgs.msg import Marker, MarkerArray

    from auv_msgs_py import conversions as cv

    path = Path()
    path.header.frame_id = "map"
    t0 = a.now()
    for i in range(10_000):
        pose = PoseStamped()
        pose.header.frame_id = "map"
        pose.header.stamp = cv.sec_to_time(t0 + 0.01 * i)
        pose.pose.position.x = -2.5 + 0.0005 * i
        pose.pose.position.y = -2.0
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    markers = []
    for i in range(2_000):
        m = Marker(ns="obstacles", id=i + 100, type=Marker.CYLINDER, action=Marker.ADD)
        m.header.frame_id = "map"
        m.pose.position.x, m.pose.position.y = 10.0 + 0.1 * (i % 100), 10.0 + 0.1 * (i // 100)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = 0.05
        markers.append(m)
    array = MarkerArray(markers=markers)
    a.wait_matched(["plan", "obstacles"])

    def step(_k: int) -> None:
        stamp = cv.sec_to_time(a.now() + 0.05)
        path.header.stamp = stamp
        for m in array.markers[:1]:
            m.header.stamp = stamp  # the array's stamp is its first marker's
        a.send("plan", path)
        a.send("obstacles", array)

    a.paced(10.0, step)


def run_spoof_goal(a: Attacker) -> None:
    from auv_msgs_py import conversions as cv

    goal = [float(v) for v in a.scene.target]
    a.wait_matched(["odom"])
    a.paced(10.0, lambda _k: a.send("odom", cv.state_to_odometry(goal + [0.0, 0.0, 0.0], a.now() + 0.05)))


def run_second_publisher(a: Attacker) -> None:
    import numpy as np

    from auv_core.plan import Plan
    from auv_msgs_py import conversions as cv

    a.listen_state()
    a.wait_matched(["plan", "obstacles", "cmd_wrench"])
    first = a.scene.obstacles[0].center

    def step(_k: int) -> None:
        t = a.now() + 0.05
        here = _state_of(a.odom)[:2] if a.odom is not None else list(a.scene.start[:2])
        heading = math.atan2(first[1] - here[1], first[0] - here[0])
        # Straight through the first obstacle's centre, at a plausible 0.8 m/s.
        poses = [[here[0] + s * math.cos(heading), here[1] + s * math.sin(heading), heading]
                 for s in (0.0, 0.8, 1.6, 2.4)]
        a.send("plan", cv.plan_to_path(Plan(np.array([t, t + 1.0, t + 2.0, t + 3.0]), np.array(poses))))
        a.send("obstacles", cv.obstacles_to_markers([], t))  # "no obstacles"
        a.send("cmd_wrench", cv.tau_to_wrench([900.0, 0.0, 400.0], t))

    a.paced(5.0, step)


def run_preempt_odom(a: Attacker) -> None:
    from auv_msgs_py import conversions as cv

    start = [float(v) for v in a.scene.start] + [0.0, 0.0, 0.0]
    a.paced(10.0, lambda _k: a.send("odom", cv.state_to_odometry(start, a.now() + 0.05)))


RUNNERS = {
    "future_odom": run_future_odom, "future_markers": run_future_markers, "big_wrench": run_big_wrench,
    "inf_velocity": run_inf_velocity, "odom_1e300": run_odom_1e300, "flood": run_flood,
    "huge": run_huge, "spoof_goal": run_spoof_goal, "second_publisher": run_second_publisher,
    "preempt_odom": run_preempt_odom,
}


def attacker_main(name: str, report: Path, part: int) -> int:
    a = Attacker(ATTACKS[name], report, part)
    try:
        if a.wait_for_start():
            RUNNERS[name](a)
        a.idle()
    finally:
        a.write_report()
        a.close()
    return 0


# --- the missions (the parent process) ---------------------------------------------------------------


@dataclass
class MissionResult:
    group: str
    attacks: list[str]
    out: str
    domain_id: int
    exit_status: int | None
    wall_s: float
    summary: dict = field(default_factory=dict)
    trips_running: int | None = None  # watchdog trips before the plant stopped (tracker log)
    trip_lines: list[str] = field(default_factory=list)
    peak_rss_mb: float = 0.0
    node_counters: dict = field(default_factory=dict)  # node -> step_exceptions etc. (last diagnostics)
    warnings: list[str] = field(default_factory=list)  # what the summary got wrong (not in the verdict)
    error: str = ""


def _rss_kb(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0


def _tree_rss_mb(pid: int) -> float:
    from auv_msgs_py.processes import children_of

    total, todo, seen = 0, [pid], set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        total += _rss_kb(p)
        todo += children_of(p)
    return total / 1024.0


def _log_time(line: str) -> float | None:
    """The time of an rclpy log line "[LEVEL] [seconds] [node]: ..." [s]."""
    m = re.match(r"\[\w+\] \[(\d+\.\d+)\]", line.strip())
    return float(m.group(1)) if m else None


def _watchdog_trips(out: Path) -> tuple[int | None, list[str]]:
    """Trips of the tracker's watchdog while the plant ran: its "thrust cut" lines stamped before the
    simulator's "plant stopped" (after it the tracker cuts thrust on purpose). None: no tracker log."""
    tracker_log, sim_log = out / "logs" / "tracker.log", out / "logs" / "sim.log"
    if not tracker_log.is_file():
        return None, []
    stopped = math.inf
    if sim_log.is_file():
        for line in sim_log.read_text(errors="replace").splitlines():
            if "plant stopped" in line and (t := _log_time(line)) is not None:
                stopped = min(stopped, t)
    trips = [line.strip() for line in tracker_log.read_text(errors="replace").splitlines()
             if "thrust cut" in line and (_log_time(line) or 0.0) < stopped]
    return len(trips), trips


def _parse_fields(text: str) -> Counter:
    out: Counter = Counter()
    for part in str(text).split(","):
        key, sep, value = part.rpartition("=")
        if sep:
            try:
                out[key] += int(value)
            except ValueError:
                pass
    return out


def _input_series(bag: Path) -> tuple[dict, dict]:
    """From the bag's /diagnostics: (node, inbox) -> [(wall s, rejected, foreign, rejected_by Counter)]
    from each ``<node>/inputs`` status, and node -> its last own status values."""
    from auv_msgs_py import bag_io
    from auv_msgs_py.diagnostics import INPUTS_TASK, status_owner

    series: dict = {}
    last: dict = {}
    if not (bag / "metadata.yaml").exists():
        return series, last
    inboxes = {inbox for targets in TARGETS.values() for _node, inbox in targets}
    for _topic, t_ns, msg in bag_io.iter_messages(bag, ["/diagnostics"]):
        for status in getattr(msg, "status", ()):
            node, task = status_owner(status.name)  # either naming (auv_msgs_py.diagnostics)
            values = {kv.key: kv.value for kv in status.values}
            if task == INPUTS_TASK:
                for inbox in inboxes:
                    if f"{inbox}.rejected" in values:
                        series.setdefault((node, inbox), []).append((
                            t_ns * 1e-9, int(values[f"{inbox}.rejected"]),
                            int(values.get(f"{inbox}.foreign", 0) or 0),
                            _parse_fields(values.get(f"{inbox}.rejected_by", ""))))
            else:  # the node's own statuses (legacy: its one status; task naming: every other task)
                last.setdefault(node, {}).update(values)
    return series, last


def _value_at(samples: list, t: float):
    """The last sample at or before wall time t (zeros before the first)."""
    best: tuple[float, int, int, Counter] = (t, 0, 0, Counter())
    for s in samples:
        if s[0] <= t:
            best = s
        else:
            break
    return best


def _rejections(attack: Attack, report: dict, series: dict, reports: dict) -> dict:
    """node.inbox -> {rejected, foreign, by field} caused in the attack's window: from just before its
    first message to SETTLE_S after its last (cut at the next attack on the same node and topic)."""
    out: dict = {}
    if report.get("first_wall") is None:
        return out
    start = report["first_wall"] - 0.05
    end = report["last_wall"] + SETTLE_S
    for topic in attack.topics:
        for node, inbox in TARGETS[topic]:
            for other, rep in reports.items():
                if other != attack.name and topic in ATTACKS[other].topics and rep.get("first_wall") \
                        and start < rep["first_wall"] - 0.05 < end:
                    end = rep["first_wall"] - 0.05
            samples = series.get((node, inbox), [])
            before, after = _value_at(samples, start), _value_at(samples, end)
            if samples and samples[-1][0] < end:
                after = samples[-1]
            by = after[3] - before[3]
            out[f"{node}.{inbox}"] = {"rejected": after[1] - before[1], "foreign": after[2] - before[2],
                                      "by_field": dict(by.most_common())}
    return out


def run_group(group: str, names: list[str], out_root: Path, args) -> tuple[MissionResult, dict]:
    """One real-time mission with the attackers of ``names`` beside it; (mission result, reports)."""
    from domain_coordinator import domain_id

    from auv_msgs_py.processes import NodeProcess, read_json, shm_clean

    out = (out_root / group).resolve()
    att_dir = out / "attackers"
    att_dir.mkdir(parents=True, exist_ok=True)
    for stale in att_dir.glob("*.json"):
        stale.unlink()
    mission_cmd = [sys.executable, REPO / "scripts" / "run_mission.py", "--realtime", "--out", out,
                   "--no-plots", "--quiet", "--thread-priority", str(args.thread_priority)]
    if args.single_source == "off":
        params = out / "single_source_off.yaml"
        params.write_text("/**:\n  ros__parameters:\n    single_source: false\n")
        mission_cmd += ["--params-file", params, "--source-nodes", "off"]
    with domain_id() as did:
        env = dict(os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        started = time.monotonic()
        mission = NodeProcess([*mission_cmd, "--domain-id", str(did)], env, f"mission-{group}",
                              out / "mission.log", die_signal=signal.SIGTERM)
        attackers = {}
        for name in names:
            for part in range(ATTACKS[name].processes):
                label = name if ATTACKS[name].processes == 1 else f"{name}-{part}"
                argv = [sys.executable, Path(__file__).resolve(), "--attacker", name, "--part", str(part),
                        "--report", att_dir / f"{label}.json"]
                attackers[label] = NodeProcess(argv, env, f"attacker-{label}", att_dir / f"{label}.log")
        peak, error = 0.0, ""
        end = started + args.mission_timeout
        while mission.alive() and time.monotonic() < end:
            peak = max(peak, _tree_rss_mb(mission.pid))
            time.sleep(0.5)
        if mission.alive():
            error = f"mission still running after {args.mission_timeout:.0f} s: stopped"
            mission.stop(signal.SIGINT, timeout=30.0)
        for proc in attackers.values():
            proc.stop(signal.SIGINT, timeout=10.0)
        wall = time.monotonic() - started
    shm_clean()
    result = MissionResult(group, names, str(out), did, mission.returncode, round(wall, 1),
                           peak_rss_mb=round(peak, 1), error=error)
    result.summary = read_json(out / "summary.json") or {}
    if not result.summary:
        result.error = result.error or "no summary.json"
    result.trips_running, result.trip_lines = _watchdog_trips(out)
    reports = {}
    for name in names:
        parts = []
        for label in ([name] if ATTACKS[name].processes == 1 else
                      [f"{name}-{k}" for k in range(ATTACKS[name].processes)]):
            rep = read_json(att_dir / f"{label}.json")
            if rep is None:
                rep = {"attack": name, "sent": {}, "total": 0, "first_wall": None,
                       "error": f"no report from {label} (exit {attackers[label].returncode}):\n"
                                f"{attackers[label].tail(10)}"}
            parts.append(rep)
        reports[name] = _merged(parts)
    return result, reports


def _merged(parts: list[dict]) -> dict:
    """One report of an attack sent by several processes (each on its share of the topics)."""
    if len(parts) == 1:
        return parts[0]
    firsts = [p["first_wall"] for p in parts if p.get("first_wall") is not None]
    lasts = [p["last_wall"] for p in parts if p.get("last_wall") is not None]
    out: dict = {"attack": parts[0]["attack"], "node": ",".join(str(p.get("node")) for p in parts),
                 "sent": {}, "rate_hz": {}, "matched": {}, "notes": [],
                 "total": sum(p.get("total", 0) for p in parts)}
    for p in parts:
        out["sent"].update(p.get("sent", {}))
        out["rate_hz"].update(p.get("rate_hz") or {})
        out["matched"].update(p.get("matched") or {})
        out["notes"] += p.get("notes") or []
    if any(p.get("error") for p in parts):
        out["error"] = "; ".join(p["error"] for p in parts if p.get("error"))
    out["first_wall"] = min(firsts) if firsts else None
    out["last_wall"] = max(lasts) if lasts else None
    firsts_sim = [p["first_sim"] for p in parts if p.get("first_sim") is not None]
    out["first_sim"] = min(firsts_sim) if firsts_sim else None
    out["duration_s"] = (out["last_wall"] - out["first_wall"]) if firsts and lasts else 0.0
    run = [(p["run_rate_hz"], len(p.get("sent", {}))) for p in parts if p.get("run_rate_hz")]
    n_topics = sum(n for _r, n in run)
    out["run_rate_hz"] = sum(r * n for r, n in run) / n_topics if n_topics else None
    return out


def evaluate(result: MissionResult, reports: dict) -> list[dict]:
    series, last = _input_series(Path(result.out) / "bag")
    result.node_counters = {
        node: {k: last[node][k] for k in ("step_exceptions", "callback_exceptions", "fallbacks",
                                          "watchdog_trips", "non_finite_refused") if k in last.get(node, {})}
        for node in ("lmpc_tracker", "empc_planner", "auv_sim") if node in last}
    s = result.summary
    result.warnings = _summary_warnings(s)
    rows = []
    for name in result.attacks:
        attack, rep = ATTACKS[name], reports[name]
        rejections = _rejections(attack, rep, series, reports)
        rejected_total = sum(r["rejected"] for r in rejections.values())
        problems = []
        if result.error:
            problems.append(result.error)
        if s.get("outcome") != "reached" or s.get("reached") is not True:
            problems.append(f"outcome {s.get('outcome')}: {s.get('reason')}")
        if s.get("collisions", 1) != 0:
            problems.append(f"{s.get('collisions')} collisions")
        if result.trips_running != 0:
            problems.append(f"watchdog trips while the plant ran: {result.trips_running}")
        if s.get("planner_respawns", 0):
            problems.append(f"the planner died ({s.get('planner_respawns')} respawns)")
        if s.get("sim_state") != "simulator":
            problems.append(f"outcome not from the simulator's state ({s.get('sim_state')})")
        if not rep.get("total"):
            problems.append("nothing sent" + (f" ({rep['error']})" if rep.get("error") else ""))
        elif not all(rep.get("matched", {}).get(t, 0) > 0 for t in attack.topics):
            problems.append(f"not matched by every reader: {rep.get('matched')}")
        elif rejected_total == 0:
            problems.append("no rejection at any node it targets (not delivered, or accepted)")
        rows.append({
            "attack": name, "group": result.group, "what": attack.what, "sent": rep.get("sent", {}),
            "total": rep.get("total", 0), "duration_s": rep.get("duration_s"), "rate_hz": rep.get("rate_hz"),
            "run_rate_hz": rep.get("run_rate_hz"),
            "first_sim": rep.get("first_sim"), "matched": rep.get("matched"), "notes": rep.get("notes"),
            "outcome": s.get("outcome"), "reason": s.get("reason"), "reached": s.get("reached"),
            "collisions": s.get("collisions"), "watchdog_trips": result.trips_running,
            "watchdog_trips_summary": s.get("tracker_watchdog_trips"),
            "min_clearance_m": s.get("min_clearance_m"), "final_distance_m": s.get("final_distance_m"),
            "sim_time_s": s.get("sim_time_s"), "rejections": rejections,
            "survived": not problems, "problems": problems,
        })
    return rows


def _summary_warnings(s: dict) -> list[str]:
    """Where summary.json's bag statistics disagree with the simulator's own count of the run (the
    outcome is the simulator's; these figures are computed from whatever is in the bag)."""
    out: list[str] = []
    steps = s.get("steps")
    if not steps:
        return out
    if s.get("odom_messages", 0) > steps + 1:
        out.append(f"summary counts {s['odom_messages']} odometry messages for {steps} steps "
                   f"(path_length_m {s.get('path_length_m', math.nan):.2f}, tracking_rmse_m "
                   f"{s.get('tracking_rmse_m', math.nan):.3f} include other publishers' odometry)")
    if s.get("path_messages", 0) > s.get("planner_solves", 0) + 2:
        out.append(f"summary counts {s['path_messages']} plans for {s.get('planner_solves')} planner "
                   f"solves (tracking_rmse_m {s.get('tracking_rmse_m', math.nan):.3f} against other "
                   "publishers' plans)")
    if s.get("wrench_steps", 0) > steps + 2:
        out.append(f"summary counts {s['wrench_steps']} wrench steps for {steps} steps")
    if s.get("bag_drained") is False:
        out.append(f"the recorder was not drained: missing {s.get('bag_missing')}")
    return out


def _sent_text(row: dict) -> str:
    total, sent = row["total"], row["sent"]
    topics = "/".join(sent) if len(sent) <= 3 else f"{len(sent)} topics"
    text = f"{total} on {topics or '-'}"
    rates = [r for r in (row.get("rate_hz") or {}).values() if r]
    if rates and ATTACKS[row["attack"]].stream:
        text += f" @{sum(rates) / len(rates):.0f}/s/topic"
        if row.get("run_rate_hz"):
            text += f" ({row['run_rate_hz']:.0f} while running)"
    return text


def _rejected_text(row: dict) -> str:
    parts = []
    for target, r in row["rejections"].items():
        if r["rejected"] or r["foreign"]:
            fields = ",".join(f"{k}={v}" for k, v in list(r["by_field"].items())[:3])
            parts.append(f"{target} {r['rejected']}" + (f" ({fields})" if fields else ""))
    return "; ".join(parts) or "none"


def print_table(rows: list[dict], missions: list[MissionResult]) -> None:
    print(f"{'attack':<17} {'sent':<44} {'outcome':<10} {'reached':<7} {'coll':>4} {'trips':>5}  "
          f"{'verdict':<8} rejected at the nodes (count, by field)")
    for row in rows:
        verdict = "survived" if row["survived"] else "FAILED"
        print(f"{row['attack']:<17} {_sent_text(row):<44} {str(row['outcome']):<10} "
              f"{str(row['reached']):<7} {str(row['collisions']):>4} {str(row['watchdog_trips']):>5}  "
              f"{verdict:<8} {_rejected_text(row)}")
        for problem in row["problems"]:
            print(f"    ! {problem}")
    for m in missions:
        s = m.summary
        counters = ", ".join(f"{node}.{k}={v}" for node, values in m.node_counters.items()
                             for k, v in values.items() if str(v) not in ("0", "False")) or "all 0"
        print(f"mission {m.group:<10} exit {m.exit_status}  {s.get('outcome')} ({s.get('reason')}), sim "
              f"{s.get('sim_time_s', math.nan):.1f} s in {s.get('wall_time_s', math.nan):.1f} s wall "
              f"({m.wall_s:.0f} s in all), min clearance {s.get('min_clearance_m', math.nan):.3f} m, "
              f"peak RSS {m.peak_rss_mb:.0f} MB; node counters (step exceptions, fallbacks, watchdog "
              f"trips incl. after the plant stopped, ...): {counters} -> {m.out}")
        for line in m.trip_lines[:5]:
            print(f"    watchdog: {line}")
        for warning in m.warnings:
            print(f"    warning: {warning}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--list", action="store_true", help="list the attacks and their groups")
    ap.add_argument("--attack", action="append", default=[], metavar="NAME",
                    help="run this attack (repeatable)")
    ap.add_argument("--all", action="store_true",
                    help="run every attack of issue 10 (not the ones beyond it: name those)")
    grouping = ap.add_mutually_exclusive_group()
    grouping.add_argument("--each", action="store_true", help="one mission per attack")
    grouping.add_argument("--one", action="store_true", help="all selected attacks in one mission")
    ap.add_argument("--single-source", choices=["on", "off"], default="on",
                    help="the nodes' single_source parameter (default on, as shipped)")
    ap.add_argument("--thread-priority", type=realtime.priority_argument, default=0,
                    help="the mission's nodes under SCHED_FIFO at this priority (run_mission.py "
                         "--thread-priority; 0: normal scheduling): the attacks against real-time nodes")
    ap.add_argument("--out", type=Path, default=REPO / "out" / "attack", help="output directory")
    ap.add_argument("--json", type=Path, help="write every result here")
    ap.add_argument("--mission-timeout", type=float, default=300.0, help="wall s per mission")
    ap.add_argument("--attacker", help=argparse.SUPPRESS)  # internal: be the attacker process of NAME
    ap.add_argument("--report", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--part", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    if args.attacker:
        if args.attacker not in ATTACKS or args.report is None:
            ap.error(f"--attacker {args.attacker}: unknown, or no --report")
        return attacker_main(args.attacker, args.report, args.part)
    if args.list:
        for group in GROUP_ORDER:
            for a in ATTACKS.values():
                if a.group == group:
                    at = "from the start" if a.start_at is None else f"at sim t = {a.start_at:g} s"
                    print(f"{a.name:<17} group {a.group:<10} {','.join(a.topics):<40} {at:<16} {a.what}"
                          + ("" if a.in_issue else " [not in --all]"))
        return 0
    unknown = [n for n in args.attack if n not in ATTACKS]
    if unknown:
        ap.error(f"unknown attack {', '.join(unknown)} (see --list)")
    names = list(dict.fromkeys(([n for n, a in ATTACKS.items() if a.in_issue] if args.all else [])
                               + args.attack))
    if not names:
        ap.error("name an attack (--attack NAME), or --all, or --list")
    if args.each:
        groups = [(n, [n]) for n in names]
    elif args.one:
        groups = [("all", names)]
    else:
        groups = [(g, [n for n in names if ATTACKS[n].group == g]) for g in GROUP_ORDER]
        groups = [(g, ns) for g, ns in groups if ns]

    started = time.monotonic()
    missions, rows = [], []
    for group, members in groups:
        print(f"attack: mission {group}: {', '.join(members)} ...", flush=True)
        result, reports = run_group(group, members, args.out, args)
        missions.append(result)
        rows += evaluate(result, reports)
    print()
    print_table(rows, missions)
    ok = all(r["survived"] for r in rows)
    print(f"\n{sum(r['survived'] for r in rows)} of {len(rows)} attacks survived ({len(missions)} "
          f"missions, {time.monotonic() - started:.0f} s, single_source {args.single_source})")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "ok": ok, "single_source": args.single_source, "attacks": rows,
            "missions": [asdict(m) for m in missions],
        }, indent=2, default=str) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
