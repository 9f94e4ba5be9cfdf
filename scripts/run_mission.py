"""The integrated mission: simulator, planner and tracker as separate ROS 2 processes, recorded.

    make mission                                  # the Fig. 4 scene, lock-step, out/mission
    scripts/ros_env.sh .venv/bin/python scripts/run_mission.py --scene fig7 --out out/fig7 --realtime

Starts the three node executables as ``ros2 run`` would (ament index -> lib/<pkg>/<exe>) plus the
bag recorder, all on a private ROS_DOMAIN_ID; shows progress; stops everything at goal, collision,
an early outcome, timeout or Ctrl-C; writes ``OUT/bag`` (rosbag2), ``OUT/summary.json`` and plots.

Trust: the mission's outcome (reached, collisions, clearance, final distance, steps, sim time) is the
simulator's own state, which it writes to ``OUT/sim_state.json`` as it steps (parameter
``outcome_file``: at most every ``outcome_interval_s`` of wall time, and always at step 0, a collision
and the last step), never what is on the wire: a forged odometry message cannot make a mission
report reached. Publishers on the suite's topics from nodes that are not the mission's are listed in
the summary (``foreign_publishers``).

Processes: every child dies with the mission, even when the mission is SIGKILLed (parent-death
signal: SIGKILL for the nodes, SIGTERM for the recorder, which then closes the bag). The stop is
ordered: the simulator first (once the recorder holds its final odometry, when it finished: a stopped
writer takes its unread samples with it), then the recorder is drained (it holds the simulator's final
odometry and diagnostics, and the planner's and tracker's answers to them; ``--drain-timeout``), then
planner and tracker, then the recorder closes the bag; summary.json is computed from the bag streaming.

Real water: ``--profile NAME|PATH`` (auv_core/profiles, e.g. ``realistic``; docs/WATER.md) runs the
mission on that plant: the simulator gets the current, the mismatched plant model (its ``falcon.*``),
thruster lag and sensing noise; the tracker the profile's settings. The controllers then see measured
odometry; reached, collisions, clearance, the tracking RMSE and the path length stay judged on the
simulator's TRUE state (its outcome file and its ``true_state`` diagnostics; ``judged_on`` in the
summary). summary.json gains ``profile``, ``current`` (settings, source, the speed seen over the run) and,
when the tracker publishes its ``disturbance_estimate`` diagnostics key, its statistics.

Outcomes (``outcome`` in summary.json) and exit status:
    reached            0  within --goal-tolerance, no collision
    collision          1  (the summary then has collisions >= 1)
    duration           1  the scene's duration ran out first
    goal_refused       1  the planner refused the goal (e.g. inside an obstacle), at once
    no_feasible_plan   1  the planner reported no_feasible_plan for --no-plan-timeout s of sim time
    stalled            1  the distance to the goal did not shrink by --stall-progress m in --stall-timeout s
    node_failed        1  a node exited (a dead planner is first restarted, --planner-respawns times)
    startup_failed, wall_timeout, stopped (a signal)     1
    config_error       2  a bad scene, params file or option, or a node exiting 2 (bad configuration)
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import random
import shutil
import signal
import sys
import time
from array import array
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

from auv_core.config import Timing
from auv_core.metrics import distance_to_plan_in_force, summary_stats
from auv_core.mission import Mission
from auv_core.plan import Plan
from auv_core.plant_profile import current_summary, load_profile, shipped_profiles
from auv_core.scene import SceneError, load_scene, scene_to_dict
from auv_msgs_py import bag_io, realtime, topics
from auv_msgs_py import conversions as cv
from auv_msgs_py.diagnostics import INPUTS_TASK, status_owner
from auv_msgs_py.inbox import format_source_nodes
from auv_msgs_py.lifecycle import AUTOSTART, LifecycleClient, LifecycleError
from auv_msgs_py.params import DERIVED_PARAMETERS, mission_parameters, params_file_text
from auv_msgs_py.processes import (
    NODES,
    GraphProbe,
    NodeProcess,
    controller_sources,
    cpu_seconds,
    read_json,
    shm_clean,
    strict_json,
)

REPO = Path(__file__).resolve().parents[1]
RECORDER_NODE = "bag_recorder"  # scripts/bag_recorder.py's default --node-name
MONITOR_NODE = "mission_monitor"
OUR_NODES = {spec.node_name for spec in NODES.values()} | {RECORDER_NODE, MONITOR_NODE}
#: Topics whose publishers are checked against OUR_NODES (absolute names: the mission runs un-namespaced).
WATCHED_TOPICS = ("/odom", "/plan", "/obstacles", "/cmd_wrench", "/planner_step", "/goal_pose",
                  "/diagnostics", "/clock")

EXIT_OK, EXIT_FAILED, EXIT_CONFIG = 0, 1, 2
#: The recorder's default nice value (docs/PERFORMANCE.md: it took a third of a lock-step mission's CPU).
RECORDER_NICE = 10
REACHED, COLLISION, DURATION = "reached", "collision", "duration"
GOAL_REFUSED, NO_FEASIBLE_PLAN, STALLED = "goal_refused", "no_feasible_plan", "stalled"
NODE_FAILED, STARTUP_FAILED, WALL_TIMEOUT, STOPPED, CONFIG_ERROR = (
    "node_failed", "startup_failed", "wall_timeout", "stopped", "config_error")


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="fig4", help="shipped scene name or scene YAML path (default fig4)")
    ap.add_argument("--out", type=Path, default=REPO / "out" / "mission", help="output directory")
    ap.add_argument("--realtime", action="store_true", help="wall-clock plant instead of lock-step")
    ap.add_argument("--no-trigger", action="store_true", help="planner solves every step (time-triggered)")
    ap.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap", help="bag storage")
    ap.add_argument("--params-file", type=Path,
                    help="ROS parameter YAML passed to every node (method settings, falcon.*, ismc.*; not "
                         "what the mission derives: period, horizons, radius, goal, tolerances)")
    ap.add_argument("--source-nodes", choices=["on", "off"], default="on",
                    help="on (default): each node reads each input only from the node of this run that "
                         "publishes it (the nodes' source_nodes parameter), so a node on the graph first "
                         "is not taken for the simulator; off: the nodes' own source_nodes (--params-file)")
    ap.add_argument("--period", type=float, default=Timing.period,
                    help="control period T of planner, tracker and plant [s]")
    ap.add_argument("--goal-tolerance", type=float, default=Mission.goal_tolerance,
                    help="reached within this [m] (planner, plant and summary)")
    ap.add_argument("--tracking-margin", type=float, default=Mission.tracking_margin,
                    help="the planner plans for the vehicle radius plus this [m]")
    ap.add_argument("--duration", type=float,
                    help="run this many s of sim time instead of the scene's duration (the scene is "
                         "re-validated with it: moving obstacles must stay in the work area)")
    ap.add_argument("--no-stop-at-goal", action="store_true",
                    help="keep stepping after the goal is reached, to the end of the duration (long runs)")
    ap.add_argument("--stall-timeout", type=float, default=30.0,
                    help="outcome stalled when the distance to the goal has not shrunk by --stall-progress "
                         "for this many s of sim time (0: never)")
    ap.add_argument("--stall-progress", type=float, default=0.05, help="progress that counts [m]")
    ap.add_argument("--no-plan-timeout", type=float, default=10.0,
                    help="outcome no_feasible_plan when the planner reports it for this many s of sim "
                         "time in a row (0: never)")
    ap.add_argument("--planner-respawns", type=int, default=3,
                    help="restart a planner that died this many times per mission (0: a dead planner "
                         "ends the mission)")
    ap.add_argument("--drain-timeout", type=float, default=10.0,
                    help="wall s to wait at the end for the recorder to hold the final step")
    ap.add_argument("--wall-timeout", type=float, default=600.0, help="give up after this many wall s")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    ap.add_argument("--recorder-nice", type=int, default=RECORDER_NICE,
                    help="the recorder's nice value (0..19): it yields the cores to the nodes on the "
                         "lock-step critical path and catches up from its DDS history (depth 1000 per topic)")
    ap.add_argument("--thread-priority", type=realtime.priority_argument, default=0,
                    help="the simulator's, planner's and tracker's thread_priority (1..99: every thread of "
                         "each under SCHED_FIFO from activation, auv_msgs_py.realtime; 0: normal "
                         "scheduling). Needs root, CAP_SYS_NICE or an rtprio limit")
    ap.add_argument("--domain-id", type=int, help="use this ROS_DOMAIN_ID (default: a free one)")
    ap.add_argument("--obstacles", choices=("markers", "sonar"), default="markers",
                    help="what the planner sees: the simulator's obstacles, or the tracks it estimates "
                         "from the simulated sonar (LaserScan on /sonar; its beliefs on "
                         "/obstacles_estimated; docs/SENSING.md)")
    ap.add_argument("--profile", metavar="NAME|PATH",
                    help="plant profile (shipped: " + ", ".join(shipped_profiles()) + "; or a YAML path): "
                         "current, model mismatch, thruster lag, sensor noise (docs/WATER.md); none: the "
                         "SPEC's ideal plant")
    ap.add_argument("--plan-sharing", choices=("on", "off"), default="off",
                    help="fleet scenes: each planner predicts the other vehicles along their published "
                         "plans (docs/FLEETS.md); off: at constant velocity")
    return ap.parse_args(argv)


def check_options(args) -> str:
    """The first bad option value, named ("" when all are fine)."""
    checks = [
        ("--period", args.period, args.period > 0),
        ("--goal-tolerance", args.goal_tolerance, args.goal_tolerance > 0),
        ("--stall-timeout", args.stall_timeout, args.stall_timeout >= 0),
        ("--stall-progress", args.stall_progress, args.stall_progress > 0),
        ("--no-plan-timeout", args.no_plan_timeout, args.no_plan_timeout >= 0),
        ("--planner-respawns", args.planner_respawns, args.planner_respawns >= 0),
        ("--drain-timeout", args.drain_timeout, args.drain_timeout > 0),
        ("--wall-timeout", args.wall_timeout, args.wall_timeout > 0),
        ("--duration", args.duration, args.duration is None or args.duration > 0),
        ("--recorder-nice", args.recorder_nice, 0 <= args.recorder_nice <= 19),
    ]
    for name, value, ok in checks:
        if value is not None and not (math.isfinite(value) and ok):
            return f"{name} {value}: out of range"
    return ""


class Monitor(GraphProbe):
    """What the mission reads from DDS: the planner's diagnostics (no_feasible_plan streaks, counters
    for the progress line), the plan count and publishers that are not the mission's. Never the
    vehicle's state: that comes from the simulator's own file.

    It must not cost the nodes the cores they step on: every node publishes /diagnostics at every
    lock-step step, and it used to wake for each one and deserialize it in Python. Polling them as bytes made
    a mission 17 % faster on this 2-core machine at normal scheduling (docs/PERFORMANCE.md, "The
    supervisor and the recorder off the cores"). So both topics are read as bytes; while supervising,
    :meth:`poll` takes what arrived every 50 ms instead of waking per message (the readers keep
    :data:`MONITOR_DEPTH` messages); a diagnostics message is deserialized only when it can carry a
    planner's no_feasible_plan or end a streak of them (the exact rule is :meth:`_on_diag`'s), and the
    last few for the progress line.
    """

    #: Reader history [messages] for /diagnostics and /plan: more than arrive between two polls.
    MONITOR_DEPTH = 1000
    #: The last raw /diagnostics messages kept for the progress line's counters (a few per node).
    RECENT = 12

    def __init__(self, domain_id: int):
        super().__init__(domain_id, MONITOR_NODE)
        self.paths = 0
        self.diag: dict[str, dict[str, str]] = {}
        self.no_plan_since: float | None = None  # sim t of the first no_feasible_plan of the streak
        self.no_plan_last: float | None = None
        self.foreign: dict[str, set[str]] = {}
        self._last_scan = 0.0
        self._recent: deque[bytes] = deque(maxlen=self.RECENT)
        self._recent_read = True  # self.diag holds what _recent says
        depth = self.MONITOR_DEPTH
        self._polled = [
            (self.node.create_subscription(PathMsg, topics.PLAN, self._on_path, _with_depth(
                topics.CONTROL_QOS, depth), raw=True), self._on_path),
            (self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag_bytes,
                                           _with_depth(topics.DIAGNOSTICS_QOS, depth), raw=True),
             self._on_diag_bytes),
        ]

    def poll(self, seconds: float) -> None:
        """Wait ``seconds``, then take everything that arrived on the two topics (no executor: one
        wake-up per poll, not one per message)."""
        time.sleep(seconds)
        for sub, handle in self._polled:
            with sub.handle:
                for _ in range(self.MONITOR_DEPTH):  # a flood cannot keep the supervisor here
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None:
                        break
                    handle(taken[0])

    def _on_path(self, _data):
        self.paths += 1

    def _on_diag_bytes(self, data: bytes) -> None:
        self._recent.append(data)
        self._recent_read = False
        # A message without the planner's name holds no planner status, and one without the words
        # no_feasible_plan can only end a streak: only those two cases need it read.
        if _PLANNER_NAME in data and (self.no_plan_since is not None or _NO_PLAN_WORDS in data):
            msg = _diagnostics(data)
            if msg is not None:
                self._on_diag(msg, streak_only=True)

    def _on_diag(self, msg, streak_only: bool = False):
        for status in msg.status:
            name, values = _status_values(status)
            if not streak_only:
                self.diag[name] = values
            if name == NODES["planner"].node_name and "t" in values:
                try:
                    t = float(values["t"])
                except ValueError:
                    continue
                if status.message == NO_FEASIBLE_PLAN:
                    self.no_plan_since = t if self.no_plan_since is None else self.no_plan_since
                    self.no_plan_last = t
                else:
                    self.no_plan_since = self.no_plan_last = None

    def value(self, node: str, key: str, default=None):
        """``key`` of ``node``'s latest status among the last diagnostics received (progress line)."""
        if not self._recent_read:
            self._recent_read = True
            for data in self._recent:
                msg = _diagnostics(data)
                for status in msg.status if msg is not None else ():
                    name, values = _status_values(status)
                    self.diag[name] = values
        return self.diag.get(node, {}).get(key, default)

    def no_plan_for(self) -> float:
        """Sim s the planner has reported no_feasible_plan at every step (0: not now)."""
        if self.no_plan_since is None or self.no_plan_last is None:
            return 0.0
        return self.no_plan_last - self.no_plan_since

    def scan_publishers(self, every: float = 1.0) -> None:
        """Note publishers on the suite's topics from nodes that are not the mission's (at most once
        every ``every`` wall s). A node can claim any name, so this finds mistakes and careless
        attackers only; SROS2 is what keeps others off the graph."""
        now = time.monotonic()
        if now - self._last_scan < every:
            return
        self._last_scan = now
        for topic in WATCHED_TOPICS:
            for info in self.node.get_publishers_info_by_topic(topic):
                # An endpoint discovered before its participant's node names reads _NODE_NAME_UNKNOWN_:
                # named at a later scan.
                if info.node_name not in OUR_NODES and not info.node_name.startswith("_NODE_NAME_UNKNOWN"):
                    who = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                    if who not in self.foreign.setdefault(topic, set()):
                        self.foreign[topic].add(who)
                        print(f"run_mission: WARNING: {who} publishes {topic} beside the mission "
                              "(not trusted: the outcome is the simulator's own)", file=sys.stderr)


_PLANNER_NAME = NODES["planner"].node_name.encode()
_NO_PLAN_WORDS = NO_FEASIBLE_PLAN.encode()


def _diagnostics(data: bytes) -> DiagnosticArray | None:
    """``data`` deserialized; None for bytes that are no DiagnosticArray (anyone may publish on
    /diagnostics: a malformed message must not end the supervision)."""
    try:
        return deserialize_message(data, DiagnosticArray)
    except Exception:
        return None


def _status_values(status) -> tuple[str, dict[str, str]]:
    """(the status's node key, its values with ``_message`` = the status message)."""
    values = {kv.key: kv.value for kv in status.values}
    values["_message"] = status.message
    return status_key(status.name), values


def _with_depth(qos: QoSProfile, depth: int) -> QoSProfile:
    """``qos`` keeping ``depth`` messages."""
    return QoSProfile(history=qos.history, depth=depth, reliability=qos.reliability,
                      durability=qos.durability)


class LogWatch:
    """New lines of a child's log file, read incrementally (the child's own words, not the wire)."""

    def __init__(self, path: Path):
        self.path = path
        self.offset = 0
        self.partial = ""

    def lines(self) -> list[str]:
        try:
            with open(self.path, "rb") as f:
                f.seek(self.offset)
                data = f.read()
        except OSError:
            return []
        self.offset += len(data)
        text = self.partial + data.decode(errors="replace")
        lines = text.split("\n")
        self.partial = lines.pop()
        return lines


def build_mission(args, scene) -> Mission:
    """The run's Mission from the command line: every node's shared values are derived from it (on the
    ``--profile`` plant when given; raises ProfileError, a ValueError, for a bad one)."""
    kwargs = dict(timing=Timing(period=args.period), tracking_margin=args.tracking_margin,
                  goal_tolerance=args.goal_tolerance,
                  planner={"event_triggered": False} if args.no_trigger else {},
                  obstacle_source=getattr(args, "obstacles", "markers"))
    if args.profile:
        return load_profile(args.profile).mission(scene, **kwargs)
    return Mission(scene, **kwargs)


def water_summary(args, mission: Mission, water: dict) -> dict:
    """summary.json's ``profile``, ``current`` and ``judged_on``: what the plant was and how the outcome
    was judged; ``water`` the bag's current speeds and disturbance estimates (:func:`_bag_statistics`)."""
    profile = load_profile(args.profile) if args.profile else None
    current = mission.sim_params.current
    source = ("scene" if mission.scene.current is not None else
              "profile" if profile is not None and profile.current is not None else "none (still water)")
    out = {
        "profile": profile.summary() if profile else None,
        "current": {"source": source, **current_summary(current),
                    "speed_mps": water.get("current_speed_mps")},
        "obstacle_source": mission.obstacle_source,
        "judged_on": "true state (the simulator's outcome file and true_state diagnostics); the "
                     "controllers saw " + ("the measured state (profile sensing)"
                                           if not mission.sim_params.sensing.is_ideal else "the true state"),
    }
    if water.get("disturbance_estimate"):
        out["disturbance_estimate"] = water["disturbance_estimate"]
    return out


def derived_in_params_file(path: Path) -> list[str]:
    """Parameters the user's params file sets that the mission derives (it would silently override
    them): ``node: name`` for each."""
    data = yaml.safe_load(path.read_text()) or {}
    found = []
    for key, section in (data.items() if isinstance(data, dict) else ()):
        params = (section or {}).get("ros__parameters", {}) if isinstance(section, dict) else {}
        node = str(key).strip("/")
        for name in params:
            for owner, derived in DERIVED_PARAMETERS.items():
                if name in derived and node in (owner, "**"):
                    found.append(f"{owner}: {name}")
    return found


#: The roles whose nodes are managed (lifecycle): started with autostart false and brought up together
#: once all are on the graph; a refusal is reported for the first in this order. Their order does not
#: matter: configuring creates each node's own entities only, the simulator's step 0 waits for the
#: controllers' subscriptions and wrench publisher to be matched, and a controller activated after
#: step 0 answers the odometry it took in while inactive.
MANAGED = ("sim", "planner", "tracker")
#: Wall s a node may take to configure (the tracker compiles its solver on a cold cache).
CONFIGURE_TIMEOUT_S = 120.0


def status_key(name: str) -> str:
    """A /diagnostics status name in either form (``diagnostics.status_owner``) as this script keys it:
    the node's name for its own status, ``<node>/inputs`` for its input status."""
    node, task = status_owner(name)
    return f"{node}/{INPUTS_TASK}" if task == INPUTS_TASK else node


def node_parameters(args, mission: Mission, scene_path: str, sim_state: Path) -> dict[str, dict]:
    """Each node's parameters for this run: the mission's derived values plus how the run is wired."""
    lockstep = not args.realtime
    params = mission_parameters(mission)
    params["empc_planner"]["obstacle_sync"] = "exact" if lockstep else "latest"
    # In real time the tracker still waits for the planner's step note, briefly: at the steps where a
    # plan runs out, the new one is then used at once instead of one step late.
    params["lmpc_tracker"].update(wait_for_planner=True, planner_wait_timeout_s=3.0 if lockstep else 0.08)
    params["auv_sim"].update(
        scene=scene_path, mode="lockstep" if lockstep else "realtime",
        stop_at_goal_m=0.0 if args.no_stop_at_goal else float(mission.goal_tolerance),
        outcome_file=str(sim_state),
        expected_subscribers=3,  # planner, tracker, recorder
        expected_obstacle_subscribers=2)  # planner, recorder
    for role in MANAGED:
        # Brought up by this script in order; every step's status (the summary reads per-step times).
        params[NODES[role].node_name].update({AUTOSTART: False, "diagnostics.period": 0.0,
                                              realtime.PARAMETER: args.thread_priority})
    if args.source_nodes == "on":
        for name, sources in source_nodes(params).items():
            params[name]["source_nodes"] = sources
    return params


def source_nodes(params: dict[str, dict]) -> dict[str, str]:
    """Each node's ``source_nodes`` for this run (the one publisher node of each input it reads from a
    node of the run: an attacker on the graph first is not taken for the simulator), from the generated
    ``params`` (which obstacle input the planner has, which command input the simulator)."""
    sim, planner, tracker = (f"/{NODES[role].node_name}" for role in ("sim", "planner", "tracker"))
    sonar = params[NODES["planner"].node_name].get("obstacle_source") == "sonar"
    thrusters = params[NODES["sim"].node_name].get("command_input") == "thrusters"
    expected = controller_sources(sim, planner, sonar=sonar)
    expected["sim"] = {"wrench": tracker, "thrust_cmd" if thrusters else "wrench": tracker}
    return {NODES[role].node_name: format_source_nodes(inputs) for role, inputs in expected.items()}


#: Topics the recorder must have subscribed to before the simulator is activated (its first step's
#: messages on each of them are in the bag).
RECORDED_FROM_START = (topics.ODOM, topics.PLAN, topics.PLANNER_STEP, topics.WRENCH, topics.OBSTACLES)


def _not_recorded(status_path: Path) -> list[str]:
    """The topics of :data:`RECORDED_FROM_START` the recorder's status file does not list yet."""
    topics_seen = set((read_json(status_path) or {}).get("topics", {}))
    return sorted({f"/{name}" for name in RECORDED_FROM_START} - topics_seen)


def lifecycle_clients(r: Run, monitor, timeout: float = CONFIGURE_TIMEOUT_S) -> list[LifecycleClient]:
    """A LifecycleClient per node of :data:`MANAGED`, made before the nodes start: each reads its
    node's transition events and asks only once that reader has matched (or 2 s passed), and made
    early the match is done by the time the bring-up asks (made just before, it cost 0.3 s of
    start-up in two of three runs)."""
    def alive(role: str):
        return lambda: r.children[role].alive()  # its process, started after the client is made

    # alive: a node that exits while configuring (a refused parameter) ends the wait at once.
    return [LifecycleClient(monitor.node, f"/{NODES[role].node_name}", spin=True, executor=monitor.executor,
                            timeout=timeout, alive=alive(role))
            for role in MANAGED]


def bring_up(r: Run, monitor, clients: list[LifecycleClient]) -> bool:
    """Configure the managed nodes of :data:`MANAGED` (``clients``, in that order) at once (all
    asked, then every answer waited for: their builds overlap instead of adding up), wait until the
    recorder has subscribed to every topic of :data:`RECORDED_FROM_START` (their publishers exist once
    configured), then activate them at once; False (outcome set) if one refuses or does not answer
    (the first in MANAGED order). The clients are closed."""
    timeout = clients[0].timeout
    try:
        for phase in ("configure", "activate"):
            answers = [client.begin(phase) for client in clients]
            for role, answer in zip(MANAGED, answers, strict=True):
                try:
                    answer()
                except LifecycleError as err:
                    child = r.children[role]
                    if not child.alive():
                        r.outcome, r.reason = _exit_outcome(child)
                    else:
                        r.outcome = CONFIG_ERROR if "refused" in str(err) else STARTUP_FAILED
                        r.reason = f"lifecycle: {err}"
                    print(f"run_mission: {r.reason}", file=sys.stderr)
                    return False
            r.phase(f"{phase}d")
            if phase == "configure":
                if not monitor.wait_until(lambda: not _not_recorded(r.recorder_status_path), timeout):
                    print(f"run_mission: the recorder has not subscribed to "
                          f"{_not_recorded(r.recorder_status_path)} within {timeout:.0f} s; starting anyway "
                          f"(their first messages are not in the bag)", file=sys.stderr, flush=True)
                r.phase("recording")
    finally:
        for role, client in zip(MANAGED, clients, strict=True):
            if client.lost_answers:
                print(f"run_mission: {client.lost_answers} lifecycle answer(s) of the {role} lost; judged by "
                      f"its state", file=sys.stderr, flush=True)
            if client.asked_again:
                print(f"run_mission: {client.asked_again} lifecycle request(s) to the {role} asked again (it "
                      f"was still in the transition's start state)", file=sys.stderr, flush=True)
            client.close()
    return True


def node_commands(args, mission: Mission, scene_path: str, bag_dir: Path, params_dir: Path,
                  sim_state: Path, recorder_status: Path) -> dict[str, list]:
    """argv of every child. Each node gets the user's params file (if any), then its own generated
    one (``OUT/params/<node>.yaml``, readable: what the run really used)."""
    params_dir.mkdir(parents=True, exist_ok=True)
    commands: dict[str, list] = {
        "recorder": [sys.executable, REPO / "scripts" / "bag_recorder.py", "-o", bag_dir, "--all",
                     "--storage", args.storage, "--status-file", recorder_status,
                     "--nice", str(args.recorder_nice)],
    }
    params = node_parameters(args, mission, scene_path, sim_state)
    for key, node in (("planner", "empc_planner"), ("tracker", "lmpc_tracker"), ("sim", "auv_sim")):
        generated = params_dir / f"{node}.yaml"
        generated.write_text(params_file_text(params[node]))
        user = ["--params-file", str(args.params_file)] if args.params_file else []
        # The simulator is the clock; the controllers run on it.
        sim_time = [] if key == "sim" else ["-p", "use_sim_time:=true"]
        commands[key] = [NODES[key].path(), "--ros-args", *user, "--params-file", str(generated), *sim_time]
    return commands


def load_run_scene(args, out: Path):
    """The scene of this run and the path the simulator reads it from; with --duration a copy with
    that duration (OUT/scene.yaml), validated like any scene file. Raises SceneError."""
    scene = load_scene(args.scene)
    if args.duration is None:
        return scene, (scene.source if Path(scene.source).is_file() else args.scene)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scene.yaml"
    path.write_text(yaml.safe_dump(scene_to_dict(replace(scene, duration=float(args.duration))),
                                   sort_keys=False))
    return load_scene(path), str(path)


@dataclass
class Run:
    """Everything one run knows while it runs, and at its end."""

    args: argparse.Namespace
    scene: object
    out: Path
    commands: dict[str, list]
    env: dict[str, str]
    sim_state_path: Path
    recorder_status_path: Path
    children: dict[str, NodeProcess] = field(default_factory=dict)
    outcome: str = ""
    reason: str = ""
    startup_s: float = 0.0
    wall_time_s: float = 0.0
    planner_respawns: int = 0
    drain: dict = field(default_factory=dict)
    sim_final: dict | None = None
    # Each child's CPU time [s] when the stepping was first seen (with the simulator's step count then)
    # and when it ended: their difference is the stepping's alone, start-up excluded.
    cpu_first: tuple[int, dict[str, float | None]] | None = None
    cpu_s: dict[str, float | None] = field(default_factory=dict)
    mission: Mission | None = None
    started_monotonic: float = 0.0
    #: Start-up phases: wall s from the mission's start to the end of each (summary ``startup_phases_s``).
    phases: dict[str, float] = field(default_factory=dict)

    def phase(self, name: str) -> None:
        self.phases[name] = round(time.monotonic() - self.started_monotonic, 3)

    def start(self, name: str, log_name: str | None = None, extra: tuple[str, ...] = ()) -> NodeProcess:
        # The recorder gets SIGTERM if we die (it closes the bag); the nodes SIGKILL.
        die = signal.SIGTERM if name == "recorder" else signal.SIGKILL
        log = self.out / "logs" / f"{log_name or name}.log"
        self.children[name] = NodeProcess([*self.commands[name], *extra], self.env, name, log,
                                          die_signal=die)
        return self.children[name]


def run(args) -> int:
    bad = check_options(args)
    if bad:
        print(f"run_mission: {bad}", file=sys.stderr)
        return EXIT_CONFIG
    out = args.out.resolve()
    try:
        scene, scene_path = load_run_scene(args, out)
    except SceneError as err:
        print(f"run_mission: {err}", file=sys.stderr)
        return EXIT_CONFIG
    if scene.is_fleet and args.obstacles == "sonar" and args.plan_sharing == "on":
        print(f"run_mission: --plan-sharing on needs --obstacles markers: a sonar's tracks carry no vehicle "
              f"identity, so no track can be matched to another vehicle's plan (scene {scene.name!r}; "
              f"docs/FLEETS.md)", file=sys.stderr)
        return EXIT_CONFIG
    if scene.is_fleet:  # several vehicles: one fleet simulator, a planner and a tracker per vehicle
        import fleet_mission

        return fleet_mission.run(args, scene, scene_path, build_mission)
    if args.params_file and not args.params_file.is_file():
        print(f"run_mission: --params-file {args.params_file}: no such file", file=sys.stderr)
        return EXIT_CONFIG
    try:
        mission = build_mission(args, scene)
        derived = derived_in_params_file(args.params_file) if args.params_file else []
    except (ValueError, OSError, yaml.YAMLError) as err:
        print(f"run_mission: {err}", file=sys.stderr)
        return EXIT_CONFIG
    if derived:
        print(f"run_mission: --params-file {args.params_file} sets what the mission derives: "
              f"{', '.join(derived)} (use --period, --goal-tolerance, --tracking-margin, --scene)",
              file=sys.stderr)
        return EXIT_CONFIG
    bag_dir = out / "bag"
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    sim_state = out / "sim_state.json"
    recorder_status = out / "recorder_status.json"
    for stale in (sim_state, recorder_status, out / "summary.json"):
        stale.unlink(missing_ok=True)

    from domain_coordinator import domain_id

    stop_reason = {"signal": None}

    def on_signal(signum, _frame):
        stop_reason["signal"] = signal.Signals(signum).name

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)

    with (contextlib.nullcontext(args.domain_id) if args.domain_id is not None else domain_id()) as did:
        env = dict(os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        shm_clean()
        commands = node_commands(args, mission, scene_path, bag_dir, out / "params", sim_state,
                                 recorder_status)
        monitor = Monitor(did)
        r = Run(args, scene, out, commands, env, sim_state, recorder_status, mission=mission)
        clients = lifecycle_clients(r, monitor)
        started = r.started_monotonic = time.monotonic()
        try:
            for name in ("recorder", "planner", "tracker", "sim"):
                r.start(name)
            r.phase("processes_started")
            if _wait_for_nodes(r, monitor, {RECORDER_NODE, *(NODES[k].node_name for k in
                                                             ("planner", "tracker", "sim"))},
                               120.0, stop_reason) and bring_up(r, monitor, clients):
                _supervise(r, monitor, stop_reason, started)
        finally:
            try:
                _stop_in_order(r, monitor)
            finally:
                for child in r.children.values():  # whatever is still there (an exception above)
                    child.stop(timeout=5.0)
                monitor.close()
                shm_clean()
        return _finish(r, monitor, bag_dir, did)


def _exit_outcome(child: NodeProcess) -> tuple[str, str]:
    """(outcome, reason) for a child that exited on its own."""
    code = child.proc.returncode
    outcome = CONFIG_ERROR if code == 2 else NODE_FAILED
    return outcome, f"{child.name} exited with status {code}"


def _wait_for_nodes(r: Run, monitor, names, timeout, stop_reason) -> bool:
    missing = monitor.wait_for_nodes(names, timeout, r.children.values(), stop=lambda: stop_reason["signal"])
    r.phase("nodes_on_graph")
    if stop_reason["signal"]:
        r.outcome, r.reason = STOPPED, f"stopped by {stop_reason['signal']}"
        return False
    if not missing:
        return True
    for child in r.children.values():
        if not child.alive():
            r.outcome, r.reason = _exit_outcome(child)
            r.reason += " during start-up"
            if r.outcome != CONFIG_ERROR:
                r.outcome = STARTUP_FAILED
            return False
    print(f"run_mission: nodes not on the graph after {timeout:.0f} s: {sorted(missing)}", file=sys.stderr)
    r.outcome, r.reason = STARTUP_FAILED, f"nodes not on the graph after {timeout:.0f} s: {sorted(missing)}"
    return False


class _Progress:
    """The stall rule: the best distance to the goal so far and the sim time it last improved."""

    def __init__(self, progress_m: float):
        self.progress_m = progress_m
        self.best = math.inf
        self.since = 0.0

    def update(self, t: float, distance: float) -> float:
        """Sim s without progress."""
        if distance <= self.best - self.progress_m or self.best == math.inf:
            self.best, self.since = distance, t
        return t - self.since


def _supervise(r: Run, monitor: Monitor, stop_reason, started: float) -> None:
    args, tol = r.args, r.args.goal_tolerance
    planner_log = LogWatch(r.children["planner"].log_path)
    progress = _Progress(args.stall_progress)
    first_step_wall = None
    last_print = 0.0
    while True:
        monitor.poll(0.05)
        monitor.scan_publishers()
        now = time.monotonic()
        if stop_reason["signal"]:
            r.outcome, r.reason = STOPPED, f"stopped by {stop_reason['signal']}"
            return
        state = read_json(r.sim_state_path)
        if state is not None and first_step_wall is None:
            first_step_wall = now
            r.startup_s = now - started
            r.cpu_first = (int(state["steps"]), {name: cpu_seconds(c.pid) for name, c in r.children.items()})
        if first_step_wall is not None:
            r.wall_time_s = now - first_step_wall
        if state is not None:
            dist = float(state["distance_to_target_m"])
            if state["collided"]:
                r.outcome, r.reason = COLLISION, "collision"
                return
            if state["finished"]:
                if dist <= tol:
                    r.outcome, r.reason = REACHED, "reached"
                else:
                    r.outcome, r.reason = DURATION, "scene duration reached"
                return
            still = progress.update(float(state["t"]), dist)
            if args.stall_timeout > 0 and dist > tol and still >= args.stall_timeout:
                r.outcome = STALLED
                r.reason = (f"no progress for {still:.1f} s of sim time (distance to goal {dist:.2f} m, "
                            f"best {progress.best:.2f} m)")
                return
        for line in planner_log.lines():
            if "goal refused:" in line:
                r.outcome, r.reason = GOAL_REFUSED, line[line.index("goal refused:"):].strip()
                return
        if args.no_plan_timeout > 0 and monitor.no_plan_for() >= args.no_plan_timeout:
            r.outcome, r.reason = NO_FEASIBLE_PLAN, (f"no_feasible_plan for {monitor.no_plan_for():.1f} s of "
                                                     f"sim time (since t = {monitor.no_plan_since:.1f} s)")
            return
        for name, child in list(r.children.items()):
            if child.alive():
                continue
            code = child.proc.returncode
            if name == "planner" and code != 2 and r.planner_respawns < args.planner_respawns:
                r.planner_respawns += 1
                print(f"run_mission: planner exited with status {code}; starting a new one "
                      f"({r.planner_respawns} of at most {args.planner_respawns})", file=sys.stderr,
                      flush=True)
                # Nobody drives a respawned planner's lifecycle: it brings itself up.
                planner_log = LogWatch(r.start("planner", f"planner-{r.planner_respawns}",
                                               extra=("-p", f"{AUTOSTART}:=true")).log_path)
                continue
            r.outcome, r.reason = _exit_outcome(child)
            return
        if state is not None and not args.quiet and now - last_print >= 1.0:
            last_print = now
            wall = r.wall_time_s
            speed = f"{state['t'] / wall:4.1f}x real time" if wall > 0.5 else "starting"
            print(f"  t = {state['t']:6.1f} s  distance to goal {dist:5.2f} m  "
                  f"solves {monitor.value('empc_planner', 'solves', '0'):>3}  paths {monitor.paths:>3}  "
                  f"fallbacks {monitor.value('lmpc_tracker', 'fallbacks', '0'):>3}  "
                  f"clearance {float(state['clearance_m']):5.2f} m  ({speed})", flush=True)
        if now - started > args.wall_timeout:
            r.outcome, r.reason = WALL_TIMEOUT, f"wall timeout {args.wall_timeout:.0f} s"
            return


def _drain_targets(r: Run, final: dict) -> list[tuple[str, int, int]]:
    """(topic, stamp_ns, messages) the recorder must hold before it is stopped: the simulator's final
    odometry and diagnostics, and the answers of a live planner and tracker to them (in lock-step they
    answer every step; in real time the last odometry as well)."""
    stamp = int(final["stamp_ns"])
    planner = r.children.get("planner")
    tracker = r.children.get("tracker")
    planner_up = planner is not None and planner.alive() and r.outcome != GOAL_REFUSED
    tracker_up = tracker is not None and tracker.alive()
    targets = [("/odom", stamp, 1), ("/diagnostics", stamp, 1 + planner_up + tracker_up)]
    if planner_up:
        targets.append(("/planner_step", stamp, 1))
    if tracker_up:
        targets.append(("/cmd_wrench", stamp, 1))
    return targets


def _missing(status: dict | None, targets) -> list[str]:
    held = (status or {}).get("topics", {})
    return [f"{topic}@{stamp / 1e9:.3f}s" for topic, stamp, n in targets
            if held.get(topic, {}).get("stamps", {}).get(str(stamp), 0) < n]


def _wait_recorded(r: Run, monitor: Monitor, recorder, targets) -> list[str]:
    """Wait up to ``--drain-timeout`` for the recorder to hold ``targets`` (:func:`_drain_targets`'
    form); what it still misses (nothing without a live recorder to wait for)."""
    missing = _missing(None, targets)
    end = time.monotonic() + r.args.drain_timeout
    while recorder is not None and recorder.alive() and time.monotonic() < end:
        missing = _missing(read_json(r.recorder_status_path), targets)
        if not missing:
            break
        monitor.spin_for(0.02)
    return missing


def _stop_in_order(r: Run, monitor: Monitor) -> None:
    """Simulator first (nothing new after its final step; when it finished, once the recorder holds
    that step's odometry), then wait until the recorder holds the final step and its answers, then
    planner and tracker, then the recorder (it closes the bag)."""
    r.cpu_s = {name: cpu_seconds(child.pid) for name, child in r.children.items()}
    sim = r.children.get("sim")
    recorder = r.children.get("recorder")
    finished = read_json(r.sim_state_path)
    if sim is not None and finished is not None and finished.get("finished"):
        # Its last step's messages may not be taken yet by a recorder that takes them in batches, and
        # stopping it first lost that whole step from a bag (/clock, /obstacles, /odom, /tf; once in CI,
        # its answers recorded): most likely unread samples go with their writer.
        _wait_recorded(r, monitor, recorder, [("/odom", int(finished["stamp_ns"]), 1)])
    if sim is not None:
        sim.stop()
    r.sim_final = read_json(r.sim_state_path)
    if r.sim_final is not None and recorder is not None and recorder.alive():
        missing = _wait_recorded(r, monitor, recorder, _drain_targets(r, r.sim_final))
        r.drain = {"drained": not missing, "missing": missing}
        if missing:
            print(f"run_mission: the recorder did not get {missing} within {r.args.drain_timeout:.0f} s",
                  file=sys.stderr)
    for name in ("planner", "tracker"):
        if name in r.children:
            r.children[name].stop()
    if recorder is not None:
        recorder.stop(timeout=30.0)


def _stepping_cpu(r: Run) -> dict[str, float]:
    """Each child's CPU time (user + system, all threads: /proc, so unprofiled) per simulator step [ms]
    between the supervisor's first sight of the stepping and its end; empty when it saw no step between."""
    if r.cpu_first is None or r.sim_final is None:
        return {}
    first_steps, first = r.cpu_first
    steps = int(r.sim_final.get("steps", 0)) - first_steps
    if steps <= 0:
        return {}
    return {name: round(1000.0 * (end - before) / steps, 3) for name, end in r.cpu_s.items()
            if end is not None and (before := first.get(name)) is not None}


def _finish(r: Run, monitor: Monitor, bag_dir: Path, did: int) -> int:
    args = r.args
    for name, child in r.children.items():
        if child.proc.returncode not in (0, None):
            print(f"run_mission: {name} exited with {child.proc.returncode}:\n{child.tail()}",
                  file=sys.stderr)
    summary = mission_summary(r.scene, bag_dir, r, args.goal_tolerance)
    if r.mission is not None:
        summary.update(water_summary(args, r.mission, summary.pop("water", {})))
    summary["domain_id"] = did
    summary["mode"] = "realtime" if args.realtime else "lockstep"
    summary["trigger"] = not args.no_trigger
    summary["thread_priority"] = args.thread_priority
    summary["process_cpu_ms_per_step"] = _stepping_cpu(r)
    summary["foreign_publishers"] = {t: sorted(w) for t, w in sorted(monitor.foreign.items())}
    (r.out / "summary.json").write_text(strict_json(summary))
    if not args.no_plots and summary.get("bag_messages", 0) > 0:
        import plot_bag

        try:
            plot_bag.plot_mission(bag_dir, r.out, scene=r.scene)
        except plot_bag.BagUnreadable as err:
            print(f"run_mission: no plot: {err}", file=sys.stderr)
        import replay

        try:
            print(f"replay: {replay.write_replay(bag_dir, r.out / 'replay.html', goal=r.scene.target)}")
        except replay.ReplayError as err:
            print(f"run_mission: no replay: {err}", file=sys.stderr)
    print(f"mission {r.scene.name}: {r.reason}; outcome={summary['outcome']} reached={summary['reached']} "
          f"collisions={summary['collisions']} min clearance {summary['min_clearance_m']:.3f} m, "
          f"sim {summary['sim_time_s']:.1f} s in {summary['wall_time_s']:.1f} s wall, "
          f"{summary['planner_solves']} solves / {summary['steps']} steps, "
          f"tracking RMSE {summary['tracking_rmse_m']:.4f} m -> {r.out}")
    return exit_status(summary)


def exit_status(summary: dict) -> int:
    if summary["outcome"] == CONFIG_ERROR:
        return EXIT_CONFIG
    return EXIT_OK if summary["outcome"] == REACHED and summary["reached"] and summary["collisions"] == 0 \
        else EXIT_FAILED


class Samples:
    """Values for {median, p95, max}: all of them up to ``cap`` (exact), then a uniform reservoir of
    ``cap`` (bounded memory on any run length; the max stays exact)."""

    def __init__(self, cap: int = 100_000):
        self.cap = cap
        self.values = array("d")
        self.seen = 0
        self.max = -math.inf
        self._rng = random.Random(0)

    def add(self, value: float) -> None:
        if not math.isfinite(value):
            return
        self.seen += 1
        self.max = max(self.max, value)
        if len(self.values) < self.cap:
            self.values.append(value)
        else:
            k = self._rng.randrange(self.seen)
            if k < self.cap:
                self.values[k] = value

    def stats(self) -> dict[str, float]:
        stats = summary_stats(self.values)
        if self.seen:
            stats["max"] = self.max
        return stats


class _Tracking:
    """Distance to the plan in force, streamed: each odometry sample is judged against the last plan
    that took effect at or before its stamp, whatever order the bag holds them in (the recorder may
    log a plan before odometry of earlier steps when its queues lag). Samples wait in a buffer of at
    most ``lag``; the last ``lag`` plans are kept."""

    def __init__(self, lag: int = 500):
        self.lag = lag
        self.plans: deque[tuple[float, Plan]] = deque(maxlen=lag)
        self.times: list[float] = []
        self.xy: list[tuple[float, float]] = []
        self.sq_sum = 0.0
        self.n = 0

    def odom(self, t: float, xy) -> None:
        self.times.append(t)
        self.xy.append((float(xy[0]), float(xy[1])))
        if len(self.times) > self.lag:
            self._flush(len(self.times) - self.lag)

    def plan_starts(self, start: float, plan: Plan) -> None:
        self.plans.append((start, plan))

    def _flush(self, k: int) -> None:
        if k <= 0:
            return
        times, xy = self.times[:k], self.xy[:k]
        del self.times[:k], self.xy[:k]
        if not self.plans:
            return
        errors = distance_to_plan_in_force(times, xy, sorted(self.plans, key=lambda p: p[0]))
        errors = errors[np.isfinite(errors)]
        self.sq_sum += float(np.sum(errors**2))
        self.n += int(errors.size)

    def rmse(self) -> float:
        self._flush(len(self.times))
        return math.sqrt(self.sq_sum / self.n) if self.n else math.nan


def mission_summary(scene, bag_dir: Path, r: Run, goal_tolerance: float) -> dict:
    """summary.json: the outcome from the simulator's own final state (``r.sim_final``), the rest
    computed from what the bag holds (what a user could check themselves), one message at a time."""
    empty = {"median": math.nan, "p95": math.nan, "max": math.nan}
    final = r.sim_final
    summary: dict = {
        "scene": scene.name, "outcome": r.outcome or STOPPED, "reason": r.reason, "reached": False,
        "collisions": 0, "min_clearance_m": math.nan, "final_distance_m": math.nan, "sim_time_s": 0.0,
        "wall_time_s": round(r.wall_time_s, 3), "startup_s": round(r.startup_s, 3),
        "steps": 0, "planner_solves": 0, "path_messages": 0, "tracker_fallbacks": 0,
        "tracker_solve_ms": empty, "planner_solve_ms": empty, "tracker_allocation_ms": empty,
        "tracking_rmse_m": math.nan,
        "path_length_m": math.nan, "bag": str(bag_dir), "bag_messages": 0, "goal_tolerance_m": goal_tolerance,
        "planner_respawns": r.planner_respawns, "sim_state": "missing", "bag_drained": r.drain.get("drained"),
    }
    if r.drain.get("missing"):
        summary["bag_missing"] = r.drain["missing"]
    if final is not None:
        # The simulator's word, not the wire's.
        summary.update(
            sim_state="simulator", sim_time_s=float(final["t"]), steps=int(final["steps"]),
            final_state=[float(v) for v in final["state"]],
            final_distance_m=float(final["distance_to_target_m"]),
            min_clearance_m=float(final["min_clearance_m"]),
            collisions=max(int(final["collisions"]), 1 if final["collided"] else 0),
            step_resends=int(final.get("step_resends", 0)),  # steps published again (a late reader)
        )
        summary["reached"] = (summary["final_distance_m"] <= goal_tolerance and summary["collisions"] == 0
                              and summary["outcome"] == REACHED)
    if summary["collisions"] > 0 and summary["outcome"] not in (CONFIG_ERROR,):
        summary["outcome"], summary["reason"] = COLLISION, "collision"
    if (bag_dir / "metadata.yaml").exists():
        summary.update(_bag_statistics(bag_dir, final))
    if final is not None and "step0_monotonic_s" in final:
        # Exact, from the simulator's own publish times (one host clock), not the 50 ms supervision poll.
        summary["wall_time_s"] = round(float(final["monotonic_s"]) - float(final["step0_monotonic_s"]), 4)
        summary["startup_s"] = round(float(final["step0_monotonic_s"]) - r.started_monotonic, 3)
        summary["startup_phases_s"] = {**r.phases, "step0": summary["startup_s"]}
    if summary["wall_time_s"] > 0:
        summary["real_time_factor"] = round(summary["sim_time_s"] / summary["wall_time_s"], 2)
    return summary


def _bag_statistics(bag_dir: Path, final: dict | None) -> dict:
    """One streaming pass over the bag (bounded memory). The bag holds everything that was on the wire,
    garbage included: messages go through the nodes' validation, odometry must move forward in time and
    not pass the simulator's final stamp, as a node would require."""
    t_end = float(final["t"]) + 1e-9 if final is not None else math.inf
    count = 0
    odom_n, last_t, prev_xy, length = 0, -math.inf, None, 0.0
    tracking = _Tracking()
    # The simulator's true state (diagnostics key true_state): what tracking and path are judged on;
    # /odom is what the controllers saw (noisy under a profile), kept as tracking_rmse_measured_m.
    truth = _Truth()
    current_speed, estimates = Samples(), []  # type: Samples, list[list[float]]
    paths = 0
    wrench_n, wrench_steps, wrench_max = 0, 0, -1
    last_diag: dict[str, dict] = {}
    planner_ms, tracker_ms, allocation_ms = Samples(), Samples(), Samples()
    for topic, _t_ns, msg in bag_io.iter_messages(bag_dir):
        count += 1
        if topic == "/odom":
            try:
                t, x = cv.time_to_sec(msg.header.stamp), cv.state_from_odometry(msg)
            except (cv.MessageRejected, ValueError):
                continue
            if t <= last_t or t > t_end:
                continue
            last_t = t
            odom_n += 1
            if prev_xy is not None:
                length += math.hypot(x[0] - prev_xy[0], x[1] - prev_xy[1])
            prev_xy = (x[0], x[1])
            tracking.odom(t, x[:2])
        elif topic == "/plan":
            try:
                start, plan = _timed_plan(msg)
            except (cv.MessageRejected, ValueError):
                continue
            paths += 1
            tracking.plan_starts(start, plan)
            truth.tracking.plan_starts(start, plan)
        elif topic == "/cmd_wrench":
            wrench_n += 1
            # Steps answered: distinct wrench stamps (after the end the watchdog repeats a zero wrench).
            stamp = bag_io.stamp_ns(msg.header.stamp)
            if stamp > wrench_max:
                wrench_max, wrench_steps = stamp, wrench_steps + 1
        elif topic == "/diagnostics":
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                node = status_key(status.name)
                last_diag.setdefault(node, {}).update(values)
                if node == NODES["sim"].node_name and "true_state" in values:
                    _true_state(truth, current_speed, msg, values, t_end)
                elif node == NODES["tracker"].node_name and "disturbance_estimate" in values:
                    _estimate(estimates, values["disturbance_estimate"])
                try:
                    if node == NODES["planner"].node_name and values.get("solved") == "True":
                        planner_ms.add(float(values["solve_ms"]))
                    elif node == NODES["tracker"].node_name and "solve_ms" in values:
                        tracker_ms.add(float(values["solve_ms"]))
                        if math.isfinite(float(values.get("allocation_ms", "nan"))):
                            allocation_ms.add(float(values["allocation_ms"]))  # thrust_cmd's QPs
                except ValueError:
                    continue
    stats: dict = {
        "bag_messages": count, "odom_messages": odom_n, "path_messages": paths,
        "wrench_messages": wrench_n, "wrench_steps": wrench_steps,
        "path_length_m": length if odom_n else math.nan, "tracking_rmse_m": tracking.rmse(),
        "planner_solve_ms": planner_ms.stats(), "tracker_solve_ms": tracker_ms.stats(),
        "tracker_allocation_ms": allocation_ms.stats(),
    }
    if truth.n:
        stats.update(tracking_rmse_measured_m=stats["tracking_rmse_m"],
                     path_length_measured_m=stats["path_length_m"],
                     tracking_rmse_m=truth.tracking.rmse(), path_length_m=truth.length)
    stats["water"] = {"current_speed_mps": current_speed.stats() if current_speed.seen else None,
                      "disturbance_estimate": _estimate_stats(estimates)}
    planner = last_diag.get(NODES["planner"].node_name, {})
    tracker = last_diag.get(NODES["tracker"].node_name, {})
    if "solves" in planner:
        stats["planner_solves"] = int(planner["solves"])
    if "solves_by_cause" in planner:
        stats["planner_solves_by_cause"] = planner["solves_by_cause"]
    if "fallbacks" in tracker:
        stats["tracker_fallbacks"] = int(tracker["fallbacks"])
    if "watchdog_trips" in tracker:
        stats["tracker_watchdog_trips"] = int(tracker["watchdog_trips"])
    stats["rejected_inputs"] = {
        node: {k: int(v) for k, v in values.items() if k.endswith("_rejected")}
        for node, values in last_diag.items() if any(k.endswith("_rejected") for k in values)
    }
    return stats


@dataclass
class _Truth:
    """The simulator's true states from its diagnostics, streamed: count, last stamp [s], last position,
    path length [m], distance to the plan in force."""

    n: int = 0
    last_t: float = -math.inf
    prev: tuple[float, float] | None = None
    length: float = 0.0
    tracking: _Tracking = field(default_factory=_Tracking)


def _true_state(truth: _Truth, current_speed: Samples, msg, values: dict, t_end: float) -> None:
    """One sim diagnostics sample: its true state into the truth's tracking and path length, its
    current into the speed statistics (malformed values skipped, as a node would)."""
    try:
        t = cv.time_to_sec(msg.header.stamp)
        x = [float(v) for v in values["true_state"].split(",")]
        if "current" in values:
            current_speed.add(math.hypot(*[float(v) for v in values["current"].split(",")]))
    except (ValueError, TypeError):
        return
    if len(x) != 6 or not all(math.isfinite(v) for v in x) or t <= truth.last_t or t > t_end:
        return
    truth.last_t = t
    truth.n += 1
    if truth.prev is not None:
        truth.length += math.hypot(x[0] - truth.prev[0], x[1] - truth.prev[1])
    truth.prev = (x[0], x[1])
    truth.tracking.odom(t, x[:2])


#: At most this many disturbance estimates kept for the statistics (a long run is subsampled evenly).
MAX_ESTIMATES = 100_000


def _estimate(estimates: list, text: str) -> None:
    """The tracker's ``disturbance_estimate`` = "fx,fy,mz" (body FLU, N, N, N m), malformed skipped."""
    try:
        d = [float(v) for v in text.split(",")]
    except ValueError:
        return
    if len(d) == 3 and all(math.isfinite(v) for v in d) and len(estimates) < MAX_ESTIMATES:
        estimates.append(d)


def _estimate_stats(estimates: list) -> dict | None:
    """Statistics of the tracker's disturbance estimates per axis (fx [N], fy [N], mz [N m], body FLU);
    the last quarter's mean is the settled estimate."""
    if not estimates:
        return None
    d = np.asarray(estimates, dtype=float)
    tail = d[-max(1, len(d) // 4):]

    def axes(v) -> list[float]:
        return [round(float(a), 6) for a in v]

    return {"samples": len(d), "frame": "base_link (FLU)", "units": ["N", "N", "N m"],
            "mean": axes(d.mean(axis=0)), "std": axes(d.std(axis=0)), "max_abs": axes(np.abs(d).max(axis=0)),
            "last_quarter_mean": axes(tail.mean(axis=0)), "final": axes(d[-1])}


def _timed_plan(msg) -> tuple[float, Plan]:
    stamps, poses = cv.path_poses_from_msg(msg)
    return float(stamps[0]), Plan(stamps, poses)


def main(argv=None) -> int:
    return run(parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
