"""The bare two-process lock-step: the DDS floor a lock-step mission is measured against.

    scripts/ros_env.sh .venv/bin/python scripts/bare_lockstep.py [--steps 300] [--json]

Two processes on a private ROS_DOMAIN_ID, with the suite's topics and QoS (``auv_msgs_py.topics``) and
no computation: a *clock* publishes ``/clock`` and ``odom`` (nav_msgs/Odometry) for step k, exactly as
the simulator's writers do, and waits for the ``cmd_wrench`` stamped t_k; a *controller* (on sim time,
as the real controllers) answers every odometry with a WrenchStamped carrying its stamp. Each step is
one round trip through DDS and rclpy's executor in both processes — what a lock-step mission cannot
beat. Prints sim s per wall s over ``--steps`` steps of ``--dt`` (wall time from step 0's publication
to the last ack), or with ``--json`` one JSON object (keys ``steps``, ``sim_s``, ``wall_s``, ``rtf``,
``step_ms``). ``scripts/bench_mission.py`` runs it interleaved with the missions it compares.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from auv_msgs_py import realtime

#: Wall s to wait for the two processes to discover each other before giving up.
MATCH_TIMEOUT_S = 60.0


def _executor(node, executor: str):
    """The executor spinning ``node``: rclpy's SingleThreadedExecutor, what ``rclpy.spin`` uses (the
    baseline), or the nodes' GroupExecutor."""
    from rclpy.executors import SingleThreadedExecutor

    from auv_msgs_py.executor import GroupExecutor

    chosen = SingleThreadedExecutor() if executor == "rclpy" else GroupExecutor()
    chosen.add_node(node)
    return chosen


def _clock_role(steps: int, dt: float, executor: str) -> int:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    from auv_msgs_py import conversions as cv
    from auv_msgs_py import topics

    rclpy.init()
    node = rclpy.create_node("bare_clock")
    clock_pub = node.create_publisher(Clock, topics.CLOCK, 10)  # as the simulator's
    odom_pub = node.create_publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
    state: dict[str, Any] = {"k": 0, "t0": None, "t_end": None}
    odom = Odometry()
    odom.header.frame_id = topics.WORLD_FRAME
    odom.child_frame_id = topics.BODY_FRAME

    def publish(k: int) -> None:
        stamp = cv.sec_to_time(k * dt)
        clock_pub.publish(Clock(clock=stamp))
        odom.header.stamp = stamp
        odom_pub.publish(odom)

    def on_wrench(msg: WrenchStamped) -> None:
        k = state["k"]
        if abs(cv.time_to_sec(msg.header.stamp) - k * dt) > 1e-9:
            return  # not this step's ack
        state["k"] = k + 1
        if state["k"] >= steps:
            state["t_end"] = time.monotonic()
            return
        publish(state["k"])

    wrench_sub = node.create_subscription(WrenchStamped, topics.WRENCH, on_wrench, topics.INPUT_QOS)
    spinner = _executor(node, executor)
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while odom_pub.get_subscription_count() < 1 or wrench_sub.get_publisher_count() < 1:
        spinner.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            print("bare_lockstep: the controller did not match", file=sys.stderr)
            return 1
    state["t0"] = time.monotonic()
    publish(0)
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while state["t_end"] is None and time.monotonic() < deadline:
        spinner.spin_once(timeout_sec=0.5)
    if state["t_end"] is None:
        print(f"bare_lockstep: stalled at step {state['k']}", file=sys.stderr)
        return 1
    wall = state["t_end"] - state["t0"]
    sim = steps * dt
    print(json.dumps({"steps": steps, "sim_s": sim, "wall_s": wall, "rtf": sim / wall,
                      "step_ms": 1000.0 * wall / steps}), flush=True)
    spinner.shutdown()
    node.destroy_node()
    rclpy.shutdown()
    return 0


def _controller_role(executor: str) -> int:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter

    from auv_msgs_py import topics

    rclpy.init()
    node = rclpy.create_node("bare_controller",
                             parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    pub = node.create_publisher(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    wrench = WrenchStamped()
    wrench.header.frame_id = topics.BODY_FRAME

    def on_odom(msg: Odometry) -> None:
        wrench.header.stamp = msg.header.stamp
        pub.publish(wrench)

    node.create_subscription(Odometry, topics.ODOM, on_odom, topics.INPUT_QOS)
    spinner = _executor(node, executor)
    try:
        while rclpy.ok():
            spinner.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def run_pair(steps: int, dt: float, env: dict[str, str] | None = None, timeout: float = 120.0,
             executor: str = "rclpy", thread_priority: int = 0) -> dict:
    """One bare lock-step measurement (two fresh processes on a free ROS_DOMAIN_ID); its JSON result.
    ``thread_priority``: both processes under SCHED_FIFO at it (0: normal scheduling), as the nodes'
    parameter of that name. Raises RuntimeError when the clock process fails."""
    from domain_coordinator import domain_id

    me = Path(__file__).resolve()
    with domain_id() as did:
        child_env = dict(env or os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        role = [sys.executable, str(me), "--executor", executor, "--thread-priority", str(thread_priority),
                "--role"]
        controller = subprocess.Popen(role + ["controller"], env=child_env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            clock = subprocess.run(role + ["clock", "--steps", str(steps), "--dt", str(dt)], env=child_env,
                                   capture_output=True, text=True, timeout=timeout, check=False)
        finally:
            controller.terminate()
            try:
                controller.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                controller.kill()
                controller.wait()
    if clock.returncode != 0:
        raise RuntimeError(f"bare lock-step failed ({clock.returncode}): {clock.stderr[-1000:]}")
    return json.loads(clock.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--role", choices=["pair", "clock", "controller"], default="pair")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--dt", type=float, default=0.2, help="sim s per step (the mission's period)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--executor", choices=["rclpy", "group"], default="rclpy",
                    help="rclpy: rclpy's own executor, the baseline bench_mission.py compares against; "
                         "group: the nodes' GroupExecutor (auv_msgs_py.executor)")
    ap.add_argument("--thread-priority", type=realtime.priority_argument, default=0,
                    help="SCHED_FIFO priority of both processes (auv_msgs_py.realtime; 0: normal)")
    args = ap.parse_args(argv)
    if args.steps < 1 or not args.dt > 0:
        ap.error(f"--steps must be >= 1 and --dt > 0, got {args.steps}, {args.dt}")
    if args.role != "pair":
        # Before rclpy.init: the middleware's threads inherit it.
        refused = realtime.apply_thread_priority(args.thread_priority)
        if refused is not None:
            print(f"bare_lockstep: {refused}", file=sys.stderr)
    if args.role == "clock":
        return _clock_role(args.steps, args.dt, args.executor)
    if args.role == "controller":
        return _controller_role(args.executor)
    result = run_pair(args.steps, args.dt, executor=args.executor, thread_priority=args.thread_priority)
    if args.json:
        print(json.dumps(result))
    else:
        print(f"bare lock-step: {result['steps']} steps, {result['sim_s']:.1f} sim s in "
              f"{result['wall_s']:.3f} wall s = {result['rtf']:.1f}x real time "
              f"({result['step_ms']:.2f} ms per step)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
