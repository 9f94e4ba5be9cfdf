#!/usr/bin/env python3
"""Control latency over DDS: odometry in → wrench out of the tracker node, p50 / p99 (issue 16).

    scripts/ros_env.sh .venv/bin/python scripts/bench_latency.py [--steps 300] [--json FILE|-]

Starts the tracker node (``lmpc_tracker``, sim time, its own free ROS_DOMAIN_ID) once per mode — the full
RTI step (``rti_split:=false``) and the split (``rti_split:=true``: feedback phase on odometry,
preparation after publishing) — and feeds it from this process as the simulator would: /clock, then
odometry stamped t_k; the latency of a step is the wall time from handing the odometry to DDS to the
arrival here of the wrench stamped t_k (both DDS hops, the node's inbox, validation, the tracker step,
conversion and this process's wake-up: it receives on the simulator's executor, GroupExecutor). The
plant between steps is the Falcon model under the wrench received; the tracker follows a straight plan
at 0.3 m/s from an offset start (so the QP is never trivial). ``--gap-ms`` of wall time pass between a
wrench and the next odometry, as the plant's period would (the lock-step simulator integrates meanwhile;
in real time it is 200 ms): the preparation phase runs there. The first ``--warmup`` steps
(compiled-code loading, DDS discovery) are not counted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from auv_core.config import Timing
from auv_core.models import FalconParams, falcon_step
from auv_core.plan import Plan

MODES = {"echo": "bare echo node (floor)", "echo-group": "bare echo, GroupExecutor",
         "full": "tracker, full RTI step", "split": "tracker, split (feedback)"}
SPEED = 0.3  # m/s along the plan
START = np.array([0.0, 0.4, 0.3, 0.0, 0.0, 0.0])  # 0.4 m and 0.3 rad off the plan's line


def straight_plan(duration: float) -> Plan:
    times = np.arange(0.0, duration + 1e-9, 0.5)
    poses = np.column_stack([SPEED * times, np.zeros_like(times), np.zeros_like(times)])
    return Plan(times, poses, np.tile([SPEED, 0.0], (times.size - 1, 1)))


def echo_node(executor: str) -> int:
    """The DDS floor: a bare rclpy node that answers each odometry with a zero wrench of its stamp,
    spun by rclpy's executor (``rclpy``, as ``rclpy.spin``) or the nodes' (``group``)."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry

    from auv_msgs_py import topics

    rclpy.init()
    node = rclpy.create_node("latency_echo")
    pub = node.create_publisher(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)

    def on_odom(msg: Odometry) -> None:
        out = WrenchStamped()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "base_link"
        pub.publish(out)

    node.create_subscription(Odometry, topics.ODOM, on_odom, topics.INPUT_QOS)
    if executor == "group":
        from auv_msgs_py.executor import GroupExecutor

        spinner: rclpy.executors.Executor = GroupExecutor()
    else:
        spinner = rclpy.executors.SingleThreadedExecutor()
    spinner.add_node(node)
    try:
        while rclpy.ok():
            spinner.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    spinner.shutdown()
    return 0


def measure(mode: str, steps: int, warmup: int, gap_s: float, domain: int,
            extra: list[str]) -> dict[str, Any]:
    """Latencies [ms] of ``steps`` counted steps against one node process: the tracker (``mode`` full or
    split) or the bare echo node (``mode`` echo)."""
    split = mode == "split"
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    from rosgraph_msgs.msg import Clock

    from auv_msgs_py import conversions as cv
    from auv_msgs_py import topics
    from auv_msgs_py.executor import GroupExecutor
    from auv_msgs_py.processes import NodeProcess, node_argv, shm_clean

    env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
    echo = {"echo": "rclpy", "echo-group": "group"}.get(mode)
    argv = ([sys.executable, __file__, "--echo-node", echo] if echo else
            node_argv("tracker", "use_sim_time:=true", f"rti_split:={str(split).lower()}", *extra))
    node_proc = NodeProcess(argv, env=env, name=mode)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    rclpy.init()
    node = rclpy.create_node("latency_feeder")
    # The simulator's executor: the wrench is noted in its subscription's thread as it arrives, while
    # this thread waits on an event (not on an executor that rebuilds its wait set per message).
    executor = GroupExecutor()
    came = threading.Event()
    try:
        clock_pub = node.create_publisher(Clock, topics.CLOCK, 10)
        odom_pub = node.create_publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
        plan_pub = node.create_publisher(PathMsg, topics.PLAN, topics.LATCHED_QOS)
        arrived: dict[float, tuple[float, np.ndarray]] = {}

        def on_wrench(msg: WrenchStamped) -> None:
            now = time.perf_counter()
            arrived.setdefault(round(cv.time_to_sec(msg.header.stamp), 6), (now, cv.tau_from_wrench(msg)))
            came.set()

        node.create_subscription(WrenchStamped, topics.WRENCH, on_wrench, topics.CONTROL_QOS)
        phases = {"True": 0, "False": 0}  # the node's step reports: feedback-only (prepared) or full steps

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                for kv in status.values:
                    if kv.key == "prepared" and kv.value in phases:
                        phases[kv.value] += 1

        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, topics.DIAGNOSTICS_QOS)
        executor.add_node(node)
        deadline = time.monotonic() + 60.0
        while odom_pub.get_subscription_count() == 0 or node.count_publishers(topics.WRENCH) == 0:
            executor.spin_once(timeout_sec=0.05)
            if not node_proc.alive() or time.monotonic() > deadline:
                raise SystemExit(f"the tracker node did not come up:\n{node_proc.tail()}")
        total = warmup + steps
        clock = Clock()
        clock.clock = cv.sec_to_time(0.0)
        clock_pub.publish(clock)
        plan_pub.publish(cv.plan_to_path(straight_plan(Timing.period * total + 10.0)))
        model, x, latencies = FalconParams(), START.copy(), []
        for k in range(total):
            t = round(k * Timing.period, 6)
            clock.clock = cv.sec_to_time(t)
            clock_pub.publish(clock)
            msg = cv.state_to_odometry(x, t)
            sent = time.perf_counter()
            odom_pub.publish(msg)
            limit = time.monotonic() + (60.0 if k < warmup else 10.0)
            while t not in arrived:
                came.wait(0.01)
                came.clear()
                executor.spin_once(timeout_sec=0.0)  # a callback's error is raised here
                if time.monotonic() > limit or not node_proc.alive():
                    raise SystemExit(f"no wrench for t = {t} s:\n{node_proc.tail()}")
            got, tau = arrived[t]
            if k >= warmup:
                latencies.append((got - sent) * 1e3)
            x = falcon_step(x, tau, Timing.period, model, Timing.plant_substeps)
            executor.spin_once(timeout_sec=gap_s)  # the plant's period (the group threads serve meanwhile)
        lat = np.array(latencies)
        return {"mode": mode, "rti_split": split, "steps": int(lat.size),
                "p50_ms": float(np.percentile(lat, 50)),
                "p90_ms": float(np.percentile(lat, 90)), "p99_ms": float(np.percentile(lat, 99)),
                "max_ms": float(lat.max()), "mean_ms": float(lat.mean()),
                "reported_prepared_steps": phases["True"], "reported_full_steps": phases["False"],
                "final_error_m": float(np.hypot(x[1], x[2]))}
    finally:
        executor.shutdown()
        node.destroy_node()  # type: ignore[no-untyped-call]
        rclpy.shutdown()
        node_proc.stop()
        shm_clean()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=300, help="counted steps per mode")
    ap.add_argument("--warmup", type=int, default=20, help="steps not counted (loading, discovery)")
    ap.add_argument("--gap-ms", type=float, default=20.0,
                    help="wall ms between a wrench and the next odometry (the plant's period)")
    ap.add_argument("--modes", nargs="*", choices=MODES, default=list(MODES),
                    help="echo: a bare node on rclpy's executor answering each odometry (the DDS floor "
                         "here); echo-group: the same on the nodes' GroupExecutor")
    ap.add_argument("--echo-node", choices=["rclpy", "group"], help=argparse.SUPPRESS)
    ap.add_argument("--param", action="append", default=[], metavar="NAME:=VALUE",
                    help="a further tracker node parameter (repeatable)")
    ap.add_argument("--json", help="write the figures here ('-': print them)")
    args = ap.parse_args(argv)
    if args.echo_node:
        return echo_node(args.echo_node)
    from domain_coordinator import domain_id

    rows = []
    print(f"odometry -> wrench over DDS, tracker node, {args.steps} steps per mode after {args.warmup} "
          f"warm-up steps, {args.gap_ms:g} ms between a wrench and the next odometry")
    print(f"{'mode':28} {'p50 [ms]':>9} {'p90 [ms]':>9} {'p99 [ms]':>9} {'max [ms]':>9}")
    for mode in args.modes:
        with domain_id() as did:
            row = measure(mode, args.steps, args.warmup, args.gap_ms * 1e-3, did, args.param)
        rows.append(row)
        name = MODES[mode]
        print(f"{name:28} {row['p50_ms']:9.3f} {row['p90_ms']:9.3f} {row['p99_ms']:9.3f} "
              f"{row['max_ms']:9.3f}", flush=True)
    result = {"steps": args.steps, "warmup": args.warmup, "gap_ms": args.gap_ms, "rows": rows}
    if args.json == "-":
        print(json.dumps(result, indent=1))
    elif args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2))
        print(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
