"""A fleet mission over ROS: ``run_mission.py --scene FLEET.yaml`` comes here (docs/FLEETS.md).

One ``auv_fleet_sim_node`` (every plant, one /clock), one planner and one tracker per vehicle in its
namespace (``-r __ns:=/<name>``, frames ``<name>/base_link`` under one shared ``map``), one bag recorder
(``--all``), all on the mission's private ROS_DOMAIN_ID, lock-step. The nodes bring themselves up
(autostart); the simulator publishes step 0 only once every vehicle's odometry has its planner, tracker
and recorder matched. Ends when the simulator finishes (every vehicle within the goal tolerance, the
first collision, or the scene's duration), a node exits, the wall timeout or a signal.

``OUT/summary.json``: ``vehicles`` (per vehicle: name, reached, collisions, min_clearance_m,
final_distance_m, planner_solves, path_messages, tracking_rmse_m, reached_at_s), ``min_inter_vehicle_m``,
``inter_vehicle_collisions``, ``outcome``, ``sim_time_s``, ``wall_time_s`` and
``sim_seconds_per_wall_second`` (lock-step speed, printed), ``node_processes``, ``plan_sharing``
(``--plan-sharing on``: every planner predicts the others along their plans), ``obstacle_source``
(``--obstacles sonar``: every vehicle has a sonar seeing obstacles and the other vehicles, and its planner
plans among the tracks of its own scans; refused with plan sharing: a track has no vehicle identity). The
outcome and
collisions are the simulator's own truth (its outcome file), the solves, plans and tracking from the
bag. Exit 0 only if every vehicle reached without any collision.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from auv_core.fleet import obstacle_radius
from auv_core.scene import Scene, vehicle_scene
from auv_msgs_py import bag_io
from auv_msgs_py import conversions as cv
from auv_msgs_py.inbox import format_source_nodes
from auv_msgs_py.lifecycle import AUTOSTART
from auv_msgs_py.params import mission_parameters, params_file_text
from auv_msgs_py.processes import NODES, NodeProcess, controller_sources, read_json, shm_clean, strict_json

REPO = Path(__file__).resolve().parents[1]
EXIT_OK, EXIT_FAILED, EXIT_CONFIG = 0, 1, 2
#: Fleet simulator parameters taken from vehicle 0's mission (the plant's; the same for every vehicle).
SIM_KEYS = ("dt", "substeps")


def run(args, scene: Scene, scene_path: str, build_mission) -> int:
    """Run ``scene`` (a fleet scene) as the mission ``args`` describe; ``build_mission(args, scene)`` is
    run_mission's (a Mission per vehicle scene). Returns the exit status."""
    if args.realtime:
        print("run_mission: a fleet runs lock-step only (--realtime is not supported for a fleet)",
              file=sys.stderr)
        return EXIT_CONFIG
    out = args.out.resolve()
    bag_dir, logs, params_dir = out / "bag", out / "logs", out / "params"
    try:
        missions = [build_mission(args, vehicle_scene(scene, i)) for i in range(len(scene.vehicles))]
    except ValueError as err:
        print(f"run_mission: {err}", file=sys.stderr)
        return EXIT_CONFIG
    import shutil

    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    for d in (logs, params_dir):
        d.mkdir(parents=True, exist_ok=True)
    sim_state, recorder_status = out / "sim_state.json", out / "recorder_status.json"
    for stale in (sim_state, recorder_status, out / "summary.json"):
        stale.unlink(missing_ok=True)
    commands = _commands(args, scene, scene_path, missions, bag_dir, params_dir, sim_state, recorder_status)
    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signal.Signals(signum).name

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    from domain_coordinator import domain_id

    children: dict[str, NodeProcess] = {}
    outcome, reason = "stopped", ""
    started = time.monotonic()
    with domain_id() if args.domain_id is None else contextlib.nullcontext(args.domain_id) as did:
        env = dict(os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        shm_clean()
        try:
            for name, argv in commands.items():
                die = signal.SIGTERM if name == "recorder" else signal.SIGKILL
                children[name] = NodeProcess(argv, env, name, logs / f"{name.replace('/', '_')}.log",
                                             die_signal=die)
            outcome, reason = _supervise(args, children, sim_state, stop, started)
        finally:
            _stop_in_order(children, sim_state, recorder_status, scene)
            shm_clean()
    final = read_json(sim_state)
    summary = fleet_summary(scene, missions, final, bag_dir, outcome, reason, len(children) - 1)
    summary["domain_id"] = did
    summary["plan_sharing"] = args.plan_sharing == "on"
    summary["obstacle_source"] = missions[0].obstacle_source  # sonar: each planner tracks its own scans
    (out / "summary.json").write_text(strict_json(summary))
    for name, child in children.items():
        if child.proc.returncode not in (0, None, -signal.SIGINT, -signal.SIGKILL, -signal.SIGTERM):
            print(f"run_mission: {name} exited with {child.proc.returncode}:\n{child.tail()}",
                  file=sys.stderr)
    if not args.no_plots and summary.get("bag_messages", 0) > 0:
        import plot_bag

        try:
            print(f"plot: {plot_bag.plot_fleet(bag_dir, out / 'fleet.png', scene)}")
        except plot_bag.BagUnreadable as err:
            print(f"run_mission: no plot: {err}", file=sys.stderr)
    for v in summary["vehicles"]:
        print(f"  {v['name']:>10}: reached={v['reached']} collisions={v['collisions']} min clearance "
              f"{v['min_clearance_m']} m, final distance {v['final_distance_m']:.3f} m, "
              f"{v['planner_solves']} solves, {v['path_messages']} plans, tracking RMSE "
              f"{v['tracking_rmse_m']:.4f} m")
    print(f"fleet mission {scene.name}: {summary['outcome']} ({summary['reason']}); min inter-vehicle "
          f"{summary['min_inter_vehicle_m']} m, {summary['inter_vehicle_collisions']} inter-vehicle "
          f"collisions; "
          f"sim {summary['sim_time_s']:.1f} s in {summary['wall_time_s']:.1f} s wall = "
          f"{summary['sim_seconds_per_wall_second']} sim s per wall s with {summary['node_processes']} node "
          f"processes -> {out}")
    return EXIT_OK if summary["all_reached"] else EXIT_FAILED


def _source_nodes(scene: Scene, name: str, params: dict[str, dict], sharing: bool) -> dict[str, str]:
    """The ``source_nodes`` of vehicle ``name``'s planner and tracker (run_mission.source_nodes, for a
    fleet): its odometry, obstacles and the clock from the fleet simulator, its plan from its own
    planner, the others' plans from theirs."""
    planner = NODES["planner"].node_name
    expected = controller_sources(f"/{NODES['fleet_sim'].node_name}", f"/{name}/{planner}",
                                  sonar=params[planner].get("obstacle_source") == "sonar")
    if sharing:
        expected["planner"].update({f"peer_plan.{v.name}": f"/{v.name}/{planner}"
                                    for v in scene.vehicles if v.name != name})
    return {NODES[role].node_name: format_source_nodes(inputs) for role, inputs in expected.items()}


def _commands(args, scene: Scene, scene_path: str, missions, bag_dir: Path, params_dir: Path,
              sim_state: Path, recorder_status: Path) -> dict[str, list]:
    """argv of every child: recorder, the fleet simulator, ``<name>/planner`` and ``<name>/tracker``."""
    commands: dict[str, list] = {
        "recorder": [sys.executable, REPO / "scripts" / "bag_recorder.py", "-o", bag_dir, "--all",
                     "--storage", args.storage, "--status-file", recorder_status],
    }
    user = ["--params-file", str(args.params_file)] if args.params_file else []
    for spec, mission in zip(scene.vehicles, missions, strict=True):
        params = mission_parameters(mission)
        frames = {"frames_follow_namespace": True, "world_frame_shared": True}
        params["empc_planner"].update(obstacle_sync="exact", **frames, **{AUTOSTART: True})
        params["empc_planner"].update({"plan_sharing.enabled": args.plan_sharing == "on",
                                       "fleet.vehicles": ",".join(v.name for v in scene.vehicles)})
        params["lmpc_tracker"].update(wait_for_planner=True, planner_wait_timeout_s=3.0, **frames,
                                      **{AUTOSTART: True})
        if args.source_nodes == "on":
            for node, sources in _source_nodes(scene, spec.name, params, args.plan_sharing == "on").items():
                params[node]["source_nodes"] = sources
        for role, node in (("planner", "empc_planner"), ("tracker", "lmpc_tracker")):
            path = params_dir / f"{spec.name}.{node}.yaml"
            path.write_text(params_file_text(params[node]))
            commands[f"{spec.name}/{role}"] = [
                NODES[role].path(), "--ros-args", "-r", f"__ns:=/{spec.name}", *user, "--params-file",
                str(path), "-p", "use_sim_time:=true"]
    sim = {k: v for k, v in mission_parameters(missions[0])["auv_sim"].items()
           if k in SIM_KEYS or k.startswith("sonar.")}  # --obstacles sonar: every vehicle's sonar
    sim.update(scene=scene_path, outcome_file=str(sim_state),
               stop_at_goal_m=float(missions[0].goal_tolerance),
               expected_subscribers=3, expected_obstacle_subscribers=2,  # planner, tracker, recorder
               vehicle_margin=obstacle_radius(missions[0]) - missions[0].vehicle.radius)
    if args.source_nodes == "on":
        tracker = NODES["tracker"].node_name
        sim["source_nodes"] = format_source_nodes({f"{v.name}.wrench": f"/{v.name}/{tracker}"
                                                   for v in scene.vehicles})
    path = params_dir / "auv_fleet_sim.yaml"
    path.write_text(params_file_text(sim))
    commands["sim"] = [NODES["fleet_sim"].path(), "--ros-args", "--params-file", str(path)]
    return commands


def _supervise(args, children: dict[str, NodeProcess], sim_state: Path, stop: dict,
               started: float) -> tuple[str, str]:
    last_print = 0.0
    while True:
        time.sleep(0.1)
        now = time.monotonic()
        if stop["signal"]:
            return "stopped", f"stopped by {stop['signal']}"
        state = read_json(sim_state)
        if state is not None and state.get("finished"):
            reason = state.get("finish_reason", "")
            outcome = {"goal": "reached"}.get(reason, reason)  # collision, duration as they are
            return outcome, f"the simulator finished: {reason}"
        for name, child in children.items():
            if not child.alive():
                return "node_failed", f"{name} exited with status {child.proc.returncode}"
        if now - started > args.wall_timeout:
            return "wall_timeout", f"wall timeout {args.wall_timeout:.0f} s"
        if state is not None and not args.quiet and now - last_print >= 2.0:
            last_print = now
            left = ", ".join(f"{v['name']} {v['distance_to_target_m']:.2f} m" for v in state["vehicles"])
            print(f"  t = {state['t']:6.1f} s  to go: {left}  min inter-vehicle "
                  f"{state['min_inter_vehicle_m']:.3f} m", flush=True)


def _stop_in_order(children: dict[str, NodeProcess], sim_state: Path, recorder_status: Path,
                   scene: Scene) -> None:
    """The simulator first, then (once the recorder holds every vehicle's final odometry, at most 10 s)
    planners and trackers, then the recorder (it closes the bag)."""
    sim = children.get("sim")
    if sim is not None:
        sim.stop()
    final = read_json(sim_state)
    recorder = children.get("recorder")
    if final is not None and recorder is not None:
        stamp = str(int(final["stamp_ns"]))
        end = time.monotonic() + 10.0
        while time.monotonic() < end and recorder.alive():
            held = (read_json(recorder_status) or {}).get("topics", {})
            if all(held.get(f"/{v.name}/odom", {}).get("stamps", {}).get(stamp, 0) >= 1
                   for v in scene.vehicles):
                break
            time.sleep(0.05)
    for name, child in children.items():
        if name not in ("sim", "recorder"):
            child.stop()
    if recorder is not None:
        recorder.stop(timeout=30.0)


def fleet_summary(scene: Scene, missions, final: dict | None, bag_dir: Path, outcome: str, reason: str,
                  node_processes: int) -> dict:
    """summary.json of a fleet mission (module docstring)."""
    import run_mission  # its plan-in-force tracking and status naming, one definition

    tol = float(missions[0].goal_tolerance)
    per: dict[str, dict] = {v.name: {
        "name": v.name, "reached": False, "collisions": 0, "collided_with": [], "min_clearance_m": None,
        "final_distance_m": math.nan, "planner_solves": 0, "path_messages": 0, "tracking_rmse_m": math.nan,
        "reached_at_s": None} for v in scene.vehicles}
    summary: dict = {"scene": scene.name, "outcome": outcome, "reason": reason,
                     "vehicles": list(per.values()),
                     "min_inter_vehicle_m": None, "inter_vehicle_collisions": 0, "sim_time_s": 0.0,
                     "wall_time_s": 0.0, "steps": 0, "goal_tolerance_m": tol, "mode": "lockstep",
                     "node_processes": node_processes, "sim_state": "missing", "bag": str(bag_dir),
                     "bag_messages": 0}
    if final is not None:
        summary.update(sim_state="simulator", sim_time_s=float(final["t"]), steps=int(final["steps"]),
                       wall_time_s=round(float(final["wall_since_first_step_s"]), 3),
                       min_inter_vehicle_m=final["min_inter_vehicle_m"],
                       inter_vehicle_collisions=int(final["inter_vehicle_collisions"]))
        for rec in final["vehicles"]:
            v = per[rec["name"]]
            v.update(final_distance_m=float(rec["distance_to_target_m"]),
                     min_clearance_m=rec["min_clearance_m"],
                     collisions=len(rec["collisions"]) or int(bool(rec["collided"])),
                     collided_with=rec["collisions"], reached_at_s=rec["reached_at_s"])
            v["reached"] = rec["reached_at_s"] is not None and v["collisions"] == 0
    wall = summary["wall_time_s"]
    summary["sim_seconds_per_wall_second"] = round(summary["sim_time_s"] / wall, 3) if wall > 0 else None
    if (bag_dir / "metadata.yaml").exists():
        summary["bag_messages"] = _bag_pass(bag_dir, per, final, run_mission)
    summary["all_reached"] = (all(v["reached"] for v in per.values())
                              and summary["inter_vehicle_collisions"] == 0)
    if not summary["all_reached"] and outcome == "reached":
        summary["outcome"] = "collision" if any(v["collisions"] for v in per.values()) else "not_all_reached"
    return summary


def _bag_pass(bag_dir: Path, per: dict[str, dict], final: dict | None, run_mission) -> int:
    """Per vehicle from the bag: plans (/<name>/plan), the planner's last ``solves``, the tracking RMSE
    of /<name>/odom against the plan in force. Returns the number of messages."""
    t_end = float(final["t"]) + 1e-9 if final is not None else math.inf
    tracking = {name: run_mission._Tracking() for name in per}
    last_t = dict.fromkeys(per, -math.inf)
    count = 0
    msg: Any
    for topic, _t, msg in bag_io.iter_messages(bag_dir):
        count += 1
        name, _, leaf = topic.lstrip("/").partition("/")
        if name in per and leaf == "plan":
            try:
                start, plan = run_mission._timed_plan(msg)
            except (cv.MessageRejected, ValueError):
                continue
            per[name]["path_messages"] += 1
            tracking[name].plan_starts(start, plan)
        elif name in per and leaf == "odom":
            try:
                t, x = cv.time_to_sec(msg.header.stamp), cv.state_from_odometry(msg)
            except (cv.MessageRejected, ValueError):
                continue
            if t <= last_t[name] or t > t_end:
                continue
            last_t[name] = t
            tracking[name].odom(t, x[:2])
        elif topic == "/diagnostics":
            for status in msg.status:
                node = run_mission.status_key(status.name)
                owner, _, base = node.partition("/")
                if owner in per and base == NODES["planner"].node_name:
                    values = {kv.key: kv.value for kv in status.values}
                    if "peer_predictions" in values:  # how it predicted the others (plan sharing)
                        per[owner]["peer_predictions"] = values["peer_predictions"]
                    if "solves" in values:
                        try:
                            per[owner]["planner_solves"] = int(values["solves"])
                        except ValueError:
                            continue
    for name, tr in tracking.items():
        per[name]["tracking_rmse_m"] = tr.rmse()
    return count


__all__ = ["fleet_summary", "run"]
