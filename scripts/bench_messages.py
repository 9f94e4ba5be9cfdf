"""Per-step message cost, usual way against bytes (auv_msgs_py.wire, diagnostics.OwnStatusWire).

    scripts/ros_env.sh .venv/bin/python scripts/bench_messages.py [--repeat 3000] [--json]

For each message a lock-step step publishes, the CPU time [µs] of building it with the conversion
function and serializing it (what ``publisher.publish(msg)`` costs in Python and rclpy's C conversion)
against producing the same message's bytes (what ``publish(bytes)`` is handed), on fig4-like values
(two obstacles, a planner status of 30 values of which a third change per step, a plan of N_p + 1 = 11
poses). Also the parse side of the conversion functions a node runs on what it takes, and the reading
of what an Inbox takes (rclpy's deserialization against ``auv_msgs_py.cdr_read``). Timed with
``time.process_time`` (CPU, so the other jobs of a shared machine count less), the best of 3 rounds of
``--repeat`` calls.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from functools import partial

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from auv_core.config import Timing
from auv_core.obstacles import ObstacleState
from auv_core.plan import Plan
from auv_msgs_py import cdr_read, wire
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py.tf import tf_message


class _Node:
    """What the diagnostics need of a node."""

    def get_fully_qualified_name(self) -> str:
        return "/empc_planner"

    def get_namespace(self) -> str:
        return "/"


def _cpu_us(fn: Callable[[], object], repeat: int) -> float:
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        for _ in range(repeat):
            fn()
        best = min(best, (time.process_time() - start) / repeat)
    return best * 1e6


def measure(repeat: int) -> dict[str, dict[str, float]]:
    obstacles = [ObstacleState(1, (1.0, 2.0), 0.5, (0.1, 0.2)),
                 ObstacleState(2, (3.0, 4.0), 0.6, (0.0, -0.2))]
    x = np.array([1.0, 2.0, 0.3, 0.4, 0.05, 0.1])
    tau, forces = np.array([120.0, -30.0, 15.0]), np.array([50.0, -20.0, 30.0, 10.0])
    t = 12.4
    stamp = cv.sec_to_time(t)
    markers, odom, tf_wire, clock = (wire.ObstacleWire(), wire.OdometryWire(), wire.TransformWire(),
                                     wire.ClockWire())
    wrench, thrust, path_wire = wire.WrenchWire(), wire.ThrustWire(), wire.PathWire()
    # fig4's plans: N_p + 1 poses T apart, turning (psi of both signs)
    n = Timing.planner_horizon + 1
    plan = Plan(t + Timing.period * np.arange(n),
                np.column_stack([np.linspace(0.0, 6.0, n), np.sin(np.arange(n)), np.linspace(-0.8, 0.6, n)]))
    node = _Node()
    status = diag.OwnStatusWire(node, "planning", "task")
    step = [0]
    # 64 steps' values, made before timing: 10 counters and 10 texts that stay, 10 floats that change
    steps: list[dict[str, object]] = [
        {**{f"counter_{i}": 7 for i in range(10)}, **{f"mode_{i}": "markers" for i in range(10)},
         **{f"value_{i}": 0.001 * k + i for i in range(10)}} for k in range(64)]

    def values() -> dict[str, object]:
        step[0] += 1
        return steps[step[0] % 64]

    rows = {
        "obstacles (MarkerArray, 2 obstacles)": (
            lambda: serialize_message(cv.obstacles_to_markers(obstacles, t)),
            lambda: markers.serialized(obstacles, t)),
        "odom (Odometry)": (lambda: serialize_message(cv.state_to_odometry(x, t)),
                            lambda: odom.serialized(x, t)),
        "tf (TFMessage)": (lambda: serialize_message(tf_message(x, t)), lambda: tf_wire.serialized(x, t)),
        "clock (Clock)": (lambda: serialize_message(Clock(clock=cv.sec_to_time(t))),
                          lambda: clock.serialized(t)),
        "cmd_wrench (WrenchStamped)": (lambda: serialize_message(cv.tau_to_wrench(tau, t)),
                                       lambda: wrench.serialized(tau, t)),
        "thrust_cmd (Float64MultiArray)": (lambda: serialize_message(cv.thrust_to_msg(forces)),
                                           lambda: thrust.serialized(forces)),
        f"plan (Path, {n} poses)": (lambda: serialize_message(cv.plan_to_path(plan)),
                                  lambda: path_wire.serialized(plan)),
        "planner_step (Header)": (lambda: serialize_message(cv.planner_step_to_msg(t, Time(sec=12))),
                                  lambda: wire.planner_step_serialized(t, Time(sec=12))),
        "own status (DiagnosticArray, 30 values)": (
            lambda: serialize_message(diag.own_status(node, diag.OK, "ok", values(), "planning", "task",
                                                      stamp=stamp)),
            lambda: status.serialized(diag.OK, "ok", values(), stamp)),
    }
    out = {name: {"usual_us": _cpu_us(usual, repeat), "bytes_us": _cpu_us(fast, repeat)}
           for name, (usual, fast) in rows.items()}
    path = cv.plan_to_path(Plan(np.arange(25) * 0.2, np.column_stack([np.arange(25) * 0.1,
                                                                      np.zeros(25), np.zeros(25)])))
    marker_msg, odom_msg = cv.obstacles_to_markers(obstacles, t), cv.state_to_odometry(x, t)
    for name, fn in (("parse obstacles_from_markers", lambda: cv.obstacles_from_markers(marker_msg)),
                     ("parse state_from_odometry", lambda: cv.state_from_odometry(odom_msg)),
                     ("parse path_poses_from_msg (25 poses)", lambda: cv.path_poses_from_msg(path))):
        out[name] = {"us": _cpu_us(fn, max(1, repeat // 5))}
    # What an Inbox takes: rclpy's deserialization ("usual") against auv_msgs_py.cdr_read ("bytes").
    readers: tuple[tuple[str, object, Callable[[bytes], object]], ...] = (
        ("read odom (Odometry)", odom_msg, cdr_read.odometry),
        ("read obstacles (MarkerArray, 2 obstacles)", marker_msg, cdr_read.marker_array),
        (f"read plan (Path, {n} poses)", cv.plan_to_path(plan), cdr_read.path))
    for name, msg, read in readers:
        data = serialize_message(msg)
        out[name] = {"usual_us": _cpu_us(partial(deserialize_message, data, type(msg)), repeat),
                     "bytes_us": _cpu_us(partial(read, data), repeat)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3000, help="calls per round (best of 3 rounds)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    result = measure(args.repeat)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print("CPU per message [µs] (best of 3 rounds):")
    for name, row in result.items():
        if "usual_us" in row:
            print(f"  {name:<42} usual {row['usual_us']:8.1f}   bytes {row['bytes_us']:7.1f}   "
                  f"x{row['usual_us'] / row['bytes_us']:.1f}")
        else:
            print(f"  {name:<42} {row['us']:8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
