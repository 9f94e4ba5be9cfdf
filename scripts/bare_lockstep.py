"""The bare two-process lock-step: the DDS floor a lock-step mission is measured against.

    scripts/ros_env.sh .venv/bin/python scripts/bare_lockstep.py [--steps 300] [--json] [--chain]

Two processes on a private ROS_DOMAIN_ID, with the suite's topics and QoS (``auv_msgs_py.topics``) and
no computation: a *clock* publishes ``/clock`` and ``odom`` (nav_msgs/Odometry) for step k, exactly as
the simulator's writers do, and waits for the ``cmd_wrench`` stamped t_k; a *controller* (on sim time,
as the real controllers) answers every odometry with a WrenchStamped carrying its stamp. Each step is
one round trip through DDS and rclpy's executor in both processes — what a lock-step mission cannot
beat. ``--chain``: the mission's own topology, three processes: a *planner* answers every odometry with
the step note (``planner_step``, a std_msgs/Header of its stamp) and the *controller*, like the tracker,
takes both the odometry and the note of step k before it answers, so a step is three hops (clock →
planner → controller → clock) with none of the nodes' computation: the floor of that chain. Prints sim
s per wall s over ``--steps`` steps of ``--dt`` (wall time from step 0's publication to the last ack), or
with ``--json`` one JSON object (keys ``steps``, ``sim_s``, ``wall_s``, ``rtf``,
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


def _clock_role(steps: int, dt: float, executor: str, readers: int = 1) -> int:
    """Publish step k's /clock and odometry once the wrench of step k - 1 came, from when ``readers``
    odometry readers (the chain's planner and controller: 2) and a wrench writer have matched. The
    chain's note is latched (``topics.STEP_QOS``), so a note reader matched late still gets it."""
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
    while odom_pub.get_subscription_count() < readers or wrench_sub.get_publisher_count() < 1:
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


def _answer_until_stopped(node, executor: str) -> int:
    """Spin an answering role's node until the process is stopped (SIGINT / SIGTERM)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    spinner = _executor(node, executor)
    try:
        while rclpy.ok():
            spinner.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def _controller_role(executor: str, chain: bool = False) -> int:
    """Answer each odometry with a wrench of its stamp; ``chain``: only once the planner's note of the
    same stamp has come too (in either order), as the tracker waits for it in lock-step."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from std_msgs.msg import Header

    from auv_msgs_py import topics

    rclpy.init()
    node = rclpy.create_node("bare_controller",
                             parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    pub = node.create_publisher(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
    wrench = WrenchStamped()
    wrench.header.frame_id = topics.BODY_FRAME
    seen: dict[str, tuple[int, int] | None] = {"odom": None, "note": None}

    def answer(stamp) -> None:
        wrench.header.stamp = stamp
        pub.publish(wrench)

    def arrived(kind: str, stamp) -> None:
        seen[kind] = (stamp.sec, stamp.nanosec)
        if seen["odom"] == seen["note"]:
            answer(stamp)

    def on_odom(msg: Odometry) -> None:
        if chain:
            arrived("odom", msg.header.stamp)
        else:
            answer(msg.header.stamp)

    def on_note(msg: Header) -> None:
        arrived("note", msg.stamp)

    node.create_subscription(Odometry, topics.ODOM, on_odom, topics.INPUT_QOS)
    if chain:
        node.create_subscription(Header, topics.PLANNER_STEP, on_note, topics.STEP_QOS)
    return _answer_until_stopped(node, executor)


def _planner_role(executor: str) -> int:
    """Answer each odometry with the step note of its stamp (``--chain``'s middle process)."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.parameter import Parameter
    from std_msgs.msg import Header

    from auv_msgs_py import topics

    rclpy.init()
    node = rclpy.create_node("bare_planner",
                             parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
    pub = node.create_publisher(Header, topics.PLANNER_STEP, topics.STEP_QOS)
    note = Header()

    def on_odom(msg: Odometry) -> None:
        note.stamp = msg.header.stamp
        pub.publish(note)

    node.create_subscription(Odometry, topics.ODOM, on_odom, topics.INPUT_QOS)
    return _answer_until_stopped(node, executor)


def run_pair(steps: int, dt: float, env: dict[str, str] | None = None, timeout: float = 120.0,
             executor: str = "rclpy", thread_priority: int = 0, chain: bool = False) -> dict:
    """One bare lock-step measurement (two fresh processes on a free ROS_DOMAIN_ID, three with
    ``chain``); its JSON result. ``thread_priority``: every process under SCHED_FIFO at it (0: normal
    scheduling), as the nodes' parameter of that name. Raises RuntimeError when the clock process
    fails."""
    from domain_coordinator import domain_id

    me = Path(__file__).resolve()
    with domain_id() as did:
        child_env = dict(env or os.environ, ROS_DOMAIN_ID=str(did), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        role = [sys.executable, str(me), "--executor", executor, "--thread-priority", str(thread_priority),
                *(["--chain"] if chain else []), "--role"]
        helpers = [subprocess.Popen(role + [name], env=child_env, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE, text=True)
                   for name in (["controller", "planner"] if chain else ["controller"])]
        try:
            clock = subprocess.run(role + ["clock", "--steps", str(steps), "--dt", str(dt)], env=child_env,
                                   capture_output=True, text=True, timeout=timeout, check=False)
        finally:
            for helper in helpers:
                helper.terminate()
            for helper in helpers:
                try:
                    helper.wait(timeout=10.0)
                except subprocess.TimeoutExpired:
                    helper.kill()
                    helper.wait()
    if clock.returncode != 0:
        raise RuntimeError(f"bare lock-step failed ({clock.returncode}): {clock.stderr[-1000:]}")
    return json.loads(clock.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--role", choices=["pair", "clock", "controller", "planner"], default="pair")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--dt", type=float, default=0.2, help="sim s per step (the mission's period)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--executor", choices=["rclpy", "group"], default="rclpy",
                    help="rclpy: rclpy's own executor, the baseline bench_mission.py compares against; "
                         "group: the nodes' GroupExecutor (auv_msgs_py.executor)")
    ap.add_argument("--thread-priority", type=realtime.priority_argument, default=0,
                    help="SCHED_FIFO priority of every process (auv_msgs_py.realtime; 0: normal)")
    ap.add_argument("--chain", action="store_true",
                    help="three processes, the mission's topology: clock -> planner -> controller -> clock")
    args = ap.parse_args(argv)
    if args.steps < 1 or not args.dt > 0:
        ap.error(f"--steps must be >= 1 and --dt > 0, got {args.steps}, {args.dt}")
    if args.role != "pair":
        # Before rclpy.init: the middleware's threads inherit it.
        refused = realtime.apply_thread_priority(args.thread_priority)
        if refused is not None:
            print(f"bare_lockstep: {refused}", file=sys.stderr)
    if args.role == "clock":
        return _clock_role(args.steps, args.dt, args.executor, readers=2 if args.chain else 1)
    if args.role == "controller":
        return _controller_role(args.executor, chain=args.chain)
    if args.role == "planner":
        return _planner_role(args.executor)
    result = run_pair(args.steps, args.dt, executor=args.executor, thread_priority=args.thread_priority,
                      chain=args.chain)
    if args.json:
        print(json.dumps(result))
    else:
        name = "bare lock-step chain" if args.chain else "bare lock-step"
        print(f"{name}: {result['steps']} steps, {result['sim_s']:.1f} sim s in {result['wall_s']:.3f} wall "
              f"s = {result['rtf']:.1f}x real time "
              f"({result['step_ms']:.2f} ms per step)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
