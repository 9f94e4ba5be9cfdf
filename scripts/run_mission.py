"""The integrated mission: simulator, planner and tracker as separate ROS 2 processes, recorded.

    make mission                                  # the Fig. 4 scene, lock-step, out/mission
    scripts/ros_env.sh .venv/bin/python scripts/run_mission.py --scene fig7 --out out/fig7 --realtime

Starts the three node executables as ``ros2 run`` would (ament index -> lib/<pkg>/<exe>) plus the
bag recorder, all on a private ROS_DOMAIN_ID; shows progress; stops everything at goal, collision,
timeout or Ctrl-C; writes ``OUT/bag`` (rosbag2), ``OUT/summary.json`` and plots. Exit status 0 only
when the goal was reached without collision (2: bad configuration, 1: anything else).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import time
from pathlib import Path

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg

from auv_core.config import Timing
from auv_core.metrics import distance_to_plan_in_force, path_length, rmse, summary_stats
from auv_core.mission import Mission
from auv_core.plan import Plan
from auv_core.scene import SceneError, load_scene
from auv_msgs_py import bag_io, topics
from auv_msgs_py import conversions as cv
from auv_msgs_py.params import DERIVED_PARAMETERS, mission_parameters, params_file_text
from auv_msgs_py.processes import NODES, GraphProbe, NodeProcess, shm_clean

REPO = Path(__file__).resolve().parents[1]
RECORDER_NODE = "bag_recorder"  # scripts/bag_recorder.py's default --node-name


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
    ap.add_argument("--period", type=float, default=Timing.period,
                    help="control period T of planner, tracker and plant [s]")
    ap.add_argument("--goal-tolerance", type=float, default=Mission.goal_tolerance,
                    help="reached within this [m] (planner, plant and summary)")
    ap.add_argument("--tracking-margin", type=float, default=Mission.tracking_margin,
                    help="the planner plans for the vehicle radius plus this [m]")
    ap.add_argument("--wall-timeout", type=float, default=600.0, help="give up after this many wall s")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    ap.add_argument("--domain-id", type=int, help="use this ROS_DOMAIN_ID (default: a free one)")
    return ap.parse_args(argv)


class Monitor(GraphProbe):
    """The mission's own view of the run: odometry, diagnostics and plan count, from DDS."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "mission_monitor")
        self.state = None
        self.t = 0.0
        self.paths = 0
        self.diag: dict[str, dict[str, str]] = {}
        self.node.create_subscription(Odometry, topics.ODOM, self._on_odom, topics.CONTROL_QOS)
        self.node.create_subscription(PathMsg, topics.PLAN, self._on_path, topics.CONTROL_QOS)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag,
                                      topics.DIAGNOSTICS_QOS)

    def _on_odom(self, msg):
        try:
            self.state = cv.state_from_odometry(msg)
            self.t = cv.time_to_sec(msg.header.stamp)
        except cv.MessageRejected:
            pass

    def _on_path(self, _msg):
        self.paths += 1

    def _on_diag(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            values["_message"] = status.message
            self.diag[status.name.lstrip("/")] = values

    def value(self, node: str, key: str, default=None):
        return self.diag.get(node, {}).get(key, default)

def build_mission(args, scene) -> Mission:
    """The run's Mission from the command line: every node's shared values are derived from it."""
    return Mission(scene, timing=Timing(period=args.period), tracking_margin=args.tracking_margin,
                   goal_tolerance=args.goal_tolerance,
                   planner={"event_triggered": False} if args.no_trigger else {})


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


def node_parameters(args, mission: Mission, scene_path: str) -> dict[str, dict]:
    """Each node's parameters for this run: the mission's derived values plus how the run is wired."""
    lockstep = not args.realtime
    params = mission_parameters(mission)
    params["empc_planner"]["obstacle_sync"] = "exact" if lockstep else "latest"
    # In real time the tracker still waits for the planner's step note, briefly: at the steps where a
    # plan runs out, the new one is then used at once instead of one step late.
    params["lmpc_tracker"].update(wait_for_planner=True, planner_wait_timeout_s=3.0 if lockstep else 0.08)
    params["auv_sim"].update(
        scene=scene_path, mode="lockstep" if lockstep else "realtime",
        stop_at_goal_m=float(mission.goal_tolerance),
        expected_subscribers=4,  # planner, tracker, recorder, this monitor
        expected_obstacle_subscribers=2)  # planner, recorder
    return params


def node_commands(args, mission: Mission, scene_path: str, bag_dir: Path,
                  params_dir: Path) -> dict[str, list]:
    """argv of every child. Each node gets the user's params file (if any), then its own generated
    one (``OUT/params/<node>.yaml``, readable: what the run really used)."""
    params_dir.mkdir(parents=True, exist_ok=True)
    commands: dict[str, list] = {
        "recorder": [sys.executable, REPO / "scripts" / "bag_recorder.py", "-o", bag_dir, "--all",
                     "--storage", args.storage],
    }
    for key, node in (("planner", "empc_planner"), ("tracker", "lmpc_tracker"), ("sim", "auv_sim")):
        generated = params_dir / f"{node}.yaml"
        generated.write_text(params_file_text(node_parameters(args, mission, scene_path)[node]))
        user = ["--params-file", str(args.params_file)] if args.params_file else []
        # The simulator is the clock; the controllers run on it.
        sim_time = [] if key == "sim" else ["-p", "use_sim_time:=true"]
        commands[key] = [NODES[key].path(), "--ros-args", *user, "--params-file", str(generated), *sim_time]
    return commands


def run(args) -> int:
    try:
        scene = load_scene(args.scene)
    except SceneError as err:
        print(f"run_mission: {err}", file=sys.stderr)
        return 2
    if args.params_file and not args.params_file.is_file():
        print(f"run_mission: --params-file {args.params_file}: no such file", file=sys.stderr)
        return 2
    try:
        mission = build_mission(args, scene)
        derived = derived_in_params_file(args.params_file) if args.params_file else []
    except (ValueError, OSError, yaml.YAMLError) as err:
        print(f"run_mission: {err}", file=sys.stderr)
        return 2
    if derived:
        print(f"run_mission: --params-file {args.params_file} sets what the mission derives: "
              f"{', '.join(derived)} (use --period, --goal-tolerance, --tracking-margin, --scene)",
              file=sys.stderr)
        return 2
    scene_path = scene.source if Path(scene.source).is_file() else args.scene
    out = args.out.resolve()
    bag_dir = out / "bag"
    log_dir = out / "logs"
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    log_dir.mkdir(parents=True, exist_ok=True)

    from domain_coordinator import domain_id

    stop_reason = {"signal": None}

    def on_signal(signum, _frame):
        stop_reason["signal"] = signal.Signals(signum).name

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    with (_fixed_domain(args.domain_id) if args.domain_id is not None else domain_id()) as did:
        env = dict(os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        shm_clean()
        commands = node_commands(args, mission, scene_path, bag_dir, out / "params")
        monitor = Monitor(did)
        children: dict[str, NodeProcess] = {}
        result = {"reason": "", "startup_s": 0.0, "wall_time_s": 0.0}
        started = time.monotonic()
        try:
            for name in ("recorder", "planner", "tracker"):
                children[name] = NodeProcess(commands[name], env, name, log_dir / f"{name}.log")
            if not _wait_for_nodes(monitor, children,
                                   {RECORDER_NODE, NODES["planner"].node_name, NODES["tracker"].node_name},
                                   timeout=120.0, stop_reason=stop_reason):
                result["reason"] = stop_reason["signal"] or "start-up failed"
                return _finish(args, scene, out, bag_dir, monitor, children, result, did, failed_start=True)
            children["sim"] = NodeProcess(commands["sim"], env, "sim", log_dir / "sim.log")
            result["reason"] = _supervise(args, scene, monitor, children, stop_reason, started, result)
        finally:
            for name in ("sim", "planner", "tracker"):
                if name in children:
                    children[name].stop()
            if "recorder" in children:
                children["recorder"].stop(timeout=30.0)
            monitor.close()
            shm_clean()
        return _finish(args, scene, out, bag_dir, monitor, children, result, did)


class _fixed_domain:
    def __init__(self, did: int):
        self.did = did

    def __enter__(self) -> int:
        return self.did

    def __exit__(self, *exc) -> None:
        return None


def _wait_for_nodes(monitor, children, names, timeout, stop_reason) -> bool:
    missing = monitor.wait_for_nodes(names, timeout, children.values(), stop=lambda: stop_reason["signal"])
    if not stop_reason["signal"]:
        if not missing:
            return True
        for child in children.values():
            if not child.alive():
                print(f"run_mission: {child.name} exited with {child.proc.returncode} during start-up:\n"
                      f"{child.tail()}", file=sys.stderr)
                return False
    print(f"run_mission: nodes not on the graph after {timeout:.0f} s: {sorted(missing)}",
          file=sys.stderr)
    return False


def _supervise(args, scene, monitor, children, stop_reason, started, result) -> str:
    target = scene.target
    first_step_wall = None
    last_print = 0.0
    while True:
        monitor.spin_for(0.05)
        now = time.monotonic()
        if stop_reason["signal"]:
            return f"stopped by {stop_reason['signal']}"
        if monitor.state is not None and first_step_wall is None:
            first_step_wall = now
            result["startup_s"] = now - started
        if first_step_wall is not None:
            result["wall_time_s"] = now - first_step_wall
        for child in children.values():
            if not child.alive():
                return f"{child.name} exited with status {child.proc.returncode}"
        if monitor.state is not None:
            dist = math.hypot(monitor.state[0] - target[0], monitor.state[1] - target[1])
            if monitor.value("auv_sim", "collided") == "True":
                return "collision"
            if dist <= args.goal_tolerance:
                return "reached"
            if monitor.t >= scene.duration - 1e-9:
                return "scene duration reached"
            if not args.quiet and now - last_print >= 1.0:
                last_print = now
                wall = result["wall_time_s"]
                speed = f"{monitor.t / wall:4.1f}x real time" if wall > 0.5 else "starting"
                print(f"  t = {monitor.t:6.1f} s  distance to goal {dist:5.2f} m  "
                      f"solves {monitor.value('empc_planner', 'solves', '0'):>3}  paths {monitor.paths:>3}  "
                      f"fallbacks {monitor.value('lmpc_tracker', 'fallbacks', '0'):>3}  "
                      f"clearance {float(monitor.value('auv_sim', 'clearance_m', 'nan')):5.2f} m  "
                      f"({speed})", flush=True)
        if now - started > args.wall_timeout:
            return f"wall timeout {args.wall_timeout:.0f} s"


def _finish(args, scene, out, bag_dir, monitor, children, result, did, failed_start=False) -> int:
    for name, child in children.items():
        if child.proc.returncode not in (0, None):
            print(f"run_mission: {name} exited with {child.proc.returncode}:\n{child.tail()}",
                  file=sys.stderr)
    summary = mission_summary(scene, bag_dir, result, args.goal_tolerance)
    summary["domain_id"] = did
    summary["mode"] = "realtime" if args.realtime else "lockstep"
    summary["trigger"] = not args.no_trigger
    (out / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    if not args.no_plots and summary.get("bag_messages", 0) > 0:
        import plot_bag

        plot_bag.plot_mission(bag_dir, out, scene=scene)
    print(f"mission {scene.name}: {result['reason']}; reached={summary['reached']} "
          f"collisions={summary['collisions']} min clearance {summary['min_clearance_m']:.3f} m, "
          f"sim {summary['sim_time_s']:.1f} s in {summary['wall_time_s']:.1f} s wall, "
          f"{summary['planner_solves']} solves / {summary['steps']} steps, "
          f"tracking RMSE {summary['tracking_rmse_m']:.4f} m -> {out}")
    if failed_start:
        return 1
    return 0 if summary["reached"] and summary["collisions"] == 0 else 1


def mission_summary(scene, bag_dir: Path, result: dict, goal_tolerance: float) -> dict:
    """summary.json, computed from what the bag holds (what a user could check themselves)."""
    empty = {"median": math.nan, "p95": math.nan, "max": math.nan}
    summary = {
        "scene": scene.name, "reason": result["reason"], "reached": False, "collisions": 0,
        "min_clearance_m": math.nan, "final_distance_m": math.nan, "sim_time_s": 0.0,
        "wall_time_s": round(result["wall_time_s"], 3), "startup_s": round(result["startup_s"], 3),
        "steps": 0, "planner_solves": 0, "path_messages": 0, "tracker_fallbacks": 0,
        "tracker_solve_ms": empty, "planner_solve_ms": empty, "tracking_rmse_m": math.nan,
        "path_length_m": math.nan, "bag": str(bag_dir), "bag_messages": 0, "goal_tolerance_m": goal_tolerance,
    }
    if not (bag_dir / "metadata.yaml").exists():
        return summary
    msgs = bag_io.read_bag(bag_dir)
    summary["bag_messages"] = sum(len(v) for v in msgs.values())
    # The bag holds everything that was on the wire, garbage included: read it back through the same
    # validation the nodes use, and count only what a node would have accepted.
    odom = _accepted(msgs.get("/odom", []),
                     lambda m: (cv.time_to_sec(m.header.stamp), cv.state_from_odometry(m)))
    plans = _accepted(msgs.get("/plan", []), _timed_plan)
    diag_by_node: dict[str, list[dict]] = {}
    for _, m in msgs.get("/diagnostics", []):
        for status in m.status:
            values = {kv.key: kv.value for kv in status.values}
            diag_by_node.setdefault(status.name.lstrip("/"), []).append(values)
    sim_d = diag_by_node.get("auv_sim", [])
    planner_d = [d for d in diag_by_node.get("empc_planner", []) if "solved" in d]
    tracker_d = [d for d in diag_by_node.get("lmpc_tracker", []) if "solve_ms" in d]
    if odom:
        times = [t for t, _ in odom]
        xs = [x for _, x in odom]
        final = xs[-1]
        summary["sim_time_s"] = times[-1]
        summary["final_distance_m"] = math.hypot(final[0] - scene.target[0], final[1] - scene.target[1])
        summary["reached"] = summary["final_distance_m"] <= goal_tolerance
        summary["path_length_m"] = path_length([x[:2] for x in xs])
        errors = distance_to_plan_in_force(times, [x[:2] for x in xs], plans)
        summary["tracking_rmse_m"] = rmse(errors)
    if sim_d:
        summary["steps"] = int(sim_d[-1]["steps"])
        summary["min_clearance_m"] = float(sim_d[-1]["min_clearance_m"])
        inside = [float(d["clearance_m"]) < 0.0 for d in sim_d]
        edges = sum(1 for i, v in enumerate(inside) if v and (i == 0 or not inside[i - 1]))
        summary["collisions"] = max(edges, 1 if sim_d[-1]["collided"] == "True" else 0)
    if planner_d:
        summary["planner_solves"] = int(planner_d[-1]["solves"])
        summary["planner_solves_by_cause"] = planner_d[-1]["solves_by_cause"]
        summary["planner_solve_ms"] = summary_stats(
            float(d["solve_ms"]) for d in planner_d if d["solved"] == "True")
    if tracker_d:
        summary["tracker_fallbacks"] = int(tracker_d[-1]["fallbacks"])
        summary["tracker_solve_ms"] = summary_stats(float(d["solve_ms"]) for d in tracker_d)
    summary["rejected_inputs"] = {
        node: {k: int(v) for k, v in entries[-1].items() if k.endswith("_rejected")}
        for node, entries in diag_by_node.items()
        if entries
    }
    summary["path_messages"] = len(plans)
    summary["wrench_messages"] = len(msgs.get("/cmd_wrench", []))
    # Steps answered: distinct wrench stamps (after the end the watchdog repeats a zero wrench).
    summary["wrench_steps"] = len({bag_io.stamp_ns(m.header.stamp) for _, m in msgs.get("/cmd_wrench", [])})
    summary["odom_messages"] = len(odom)
    if summary["wall_time_s"] > 0:
        summary["real_time_factor"] = round(summary["sim_time_s"] / summary["wall_time_s"], 2)
    summary["reached"] = bool(summary["reached"] and result["reason"] == "reached")
    return summary


def _timed_plan(msg) -> tuple[float, Plan]:
    stamps, poses = cv.path_poses_from_msg(msg)
    return float(stamps[0]), Plan(stamps, poses)


def _accepted(entries, convert) -> list:
    out = []
    for _, msg in entries:
        try:
            out.append(convert(msg))
        except (cv.MessageRejected, ValueError):
            continue
    return out


def main(argv=None) -> int:
    return run(parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
