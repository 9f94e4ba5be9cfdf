"""Test peer: an attacker flooding the suite's topics with invalid messages (default QoS, as a plain
rclpy script would), at ``--rate`` messages per second per topic, until killed.

Every ``--big-every``-th message on ``plan`` is a 10 000-pose Path and on ``obstacles`` a 2 000-marker
array (both otherwise valid-looking, far over the nodes' size limits); the rest are small and invalid
(NaN odometry, empty paths, negative radii, NaN wrenches, planner notes and /clock from the far
future). Prints
one JSON line per second: messages sent per topic.

``--forge``: besides the flood, a forger that reads ``/clock`` and every ``--forge-every``-th round sends
valid-looking messages stamped just after the simulator's time (inside any stamp window): odometry at
the goal, an obstacle list with nothing in it (a DELETEALL) stamped 1e6 s ahead, a wrench of 1e6 N and
a plan that drives into the first obstacle.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from rclpy.executors import ExternalShutdownException
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

TOPICS = ("odom", "plan", "obstacles", "cmd_wrench", "planner_step", "clock")


def small(topic: str, k: int, now: float):
    sec = int(now) + (k % 3)  # near the present, so some pass the stamp window and fail on content
    if topic == "odom":
        m = Odometry()
        m.header.stamp.sec, m.header.frame_id, m.child_frame_id = sec, "map", "base_link"
        m.pose.pose.position.x = math.nan
        m.pose.pose.orientation.w = 1.0
        return m
    if topic == "plan":
        m = Path()
        m.header.stamp.sec, m.header.frame_id = sec, "map"
        return m  # empty
    if topic == "obstacles":
        marker = Marker(ns="obstacles", id=k % 1000, type=Marker.CYLINDER, action=Marker.ADD)
        marker.header.stamp.sec, marker.header.frame_id = sec, "map"
        marker.scale.x = -1.0
        return MarkerArray(markers=[marker])
    if topic == "cmd_wrench":
        m = WrenchStamped()
        m.header.stamp.sec, m.header.frame_id = sec, "base_link"
        m.wrench.force.x = math.nan
        return m
    if topic == "clock":
        return Clock(clock=Time(sec=sec + 1_000_000))  # a forged /clock, far ahead
    return Header(stamp=Time(sec=sec + 1_000_000), frame_id="0.000000000")  # from the far future


def big(topic: str, now: float):
    if topic == "plan":
        path = Path()
        path.header.stamp.sec, path.header.frame_id = int(now), "map"
        for i in range(10_000):
            pose = PoseStamped()
            pose.header.frame_id = "map"
            pose.header.stamp.sec = int(now) + i
            pose.pose.position.x = 0.01 * i
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        return path
    if topic == "obstacles":
        markers = []
        for i in range(2_000):
            m = Marker(ns="obstacles", id=i, type=Marker.CYLINDER, action=Marker.ADD)
            m.header.stamp.sec, m.header.frame_id = int(now), "map"
            m.pose.position.x = 10.0 + i
            m.pose.orientation.w = 1.0
            m.scale.x = m.scale.y = 0.2
            markers.append(m)
        return MarkerArray(markers=markers)
    return None


def forged(topic: str, t: float):
    """A valid-looking message for ``topic`` stamped t [s] (sim time), or None."""
    from auv_core.plan import Plan
    from auv_msgs_py import conversions as cv

    if topic == "odom":
        return cv.state_to_odometry([2.5, 2.0, 0.0, 0.0, 0.0, 0.0], t)  # "at the goal"
    if topic == "obstacles":
        return cv.obstacles_to_markers([], t + 1e6)  # only the DELETEALL: "no obstacles", far ahead
    if topic == "cmd_wrench":
        return cv.tau_to_wrench([1e6, 0.0, 0.0], t)
    if topic == "plan":
        # Straight into fig4's first obstacle (-0.6, -0.5) from the start (-2.5, -2.0).
        poses = [[-2.5, -2.0, 0.67], [-1.5, -1.2, 0.67], [-0.6, -0.5, 0.67]]
        return cv.plan_to_path(Plan([t, t + 2.0, t + 4.0], poses))
    if topic == "planner_step":
        return cv.planner_step_to_msg(t, None)
    if topic == "clock":
        return Clock(clock=cv.sec_to_time(t + 30.0))
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=900.0, help="messages per second per topic")
    ap.add_argument("--topics", default=",".join(TOPICS))
    ap.add_argument("--big-every", type=int, default=200, help="0: never send the big messages")
    ap.add_argument("--name", default="flooder")
    ap.add_argument("--forge", action="store_true", help="also forge valid-looking messages (reads /clock)")
    ap.add_argument("--forge-every", type=int, default=20)
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node(args.name)
    types = {"odom": Odometry, "plan": Path, "obstacles": MarkerArray, "cmd_wrench": WrenchStamped,
             "planner_step": Header, "clock": Clock}
    topics = [t for t in args.topics.split(",") if t]
    pubs = {t: node.create_publisher(types[t], "/clock" if t == "clock" else t, 10) for t in topics}
    bigs = {t: big(t, time.time()) for t in topics}
    sim_time = [None]
    if args.forge:
        from rclpy.qos import qos_profile_sensor_data

        node.create_subscription(Clock, "/clock", lambda m: sim_time.__setitem__(
            0, m.clock.sec + m.clock.nanosec * 1e-9), qos_profile_sensor_data)
    sent = dict.fromkeys(topics, 0)
    period = 1.0 / args.rate
    next_at, report_at, k = time.monotonic(), time.monotonic() + 1.0, 0
    try:
        while rclpy.ok():
            now = time.time()
            k += 1
            if args.forge:
                rclpy.spin_once(node, timeout_sec=0.0)
            for topic, pub in pubs.items():
                msg = None
                if args.big_every and k % args.big_every == 0:
                    msg = bigs[topic]
                elif args.forge and sim_time[0] is not None and k % args.forge_every == 0:
                    msg = forged(topic, sim_time[0] + 0.05)
                pub.publish(msg if msg is not None else small(topic, k, now))
                sent[topic] += 1
            next_at += period
            delay = next_at - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # pacing the flood, not synchronising with anything
            else:
                next_at = time.monotonic()  # cannot keep the rate: as fast as possible
            if time.monotonic() >= report_at:
                report_at += 1.0
                print(json.dumps(sent), flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


if __name__ == "__main__":
    main()
