"""Issue 12, "Done when", over DDS: the three nodes of the suite (sim, planner, tracker) in the namespace
/falcon with frames that follow it and ``odom`` as the world frame, brought up and taken down through
every lifecycle transition; the controllers read **best-effort** odometry (the simulator's, re-published
here with SensorDataQoS, as a DVL / localisation driver publishes); ρ (tracker) and v_max (planner)
changed live with the effect seen, invalid and read-only changes refused with their reasons; /tf read;
thrust_cmd read and B f checked against the wrench of the same step within the thrusters' bounds."""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.qos import qos_profile_sensor_data
from ros_client import client_nodes, set_parameters
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage
from topic_log import Seen

from auv_core.allocation import ThrustAllocator
from auv_core.models import DEFAULT_FALCON
from auv_msgs_py import conversions as cv
from auv_msgs_py import topics
from auv_msgs_py.diagnostics import status_owner
from auv_msgs_py.lifecycle import ACTIVE, FINALIZED, INACTIVE, UNCONFIGURED, LifecycleClient
from auv_msgs_py.processes import node_argv

pytestmark = pytest.mark.ros

NS = "/falcon"
WORLD, BODY = "falcon/odom", "falcon/base_link"
TIMEOUT_S = 60.0
FRAMES = ("frames_follow_namespace:=true", "world_frame:=odom", "autostart:=false",
          "diagnostics.period:=0.0")
B = np.asarray(DEFAULT_FALCON.thrust_matrix, dtype=float)
#: B f = τ to this fraction of the axis capacity Σ_j |B_ij| f_max (the QP's tolerance is ~1e-6 of it)
TOLERANCE = 1e-4


@pytest.fixture
def stack(ros_domain):
    """A test node on the test's domain: readers of what the stack publishes, and the odometry relay
    (the simulator's reliable ``sim_odom`` re-published best-effort on ``odom``)."""
    seen = {name: Seen() for name in ("tf", "thrust", "wrench", "plan", "diag", "odom")}

    def readers(nodes):
        (node,) = nodes
        node.create_subscription(TFMessage, "/tf", seen["tf"], topics.TF_QOS)
        node.create_subscription(Float64MultiArray, f"{NS}/thrust_cmd", seen["thrust"], topics.INPUT_QOS)
        node.create_subscription(WrenchStamped, f"{NS}/cmd_wrench", seen["wrench"], topics.INPUT_QOS)
        node.create_subscription(PathMsg, f"{NS}/plan", seen["plan"], topics.INPUT_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", seen["diag"], topics.INPUT_QOS)
        relay = node.create_publisher(Odometry, f"{NS}/odom", qos_profile_sensor_data)
        node.odom_pub = relay  # the one odometry publisher of the test (a second would be an ERROR)

        def forward(msg):
            relay.publish(msg)
            seen["odom"](msg)

        node.create_subscription(Odometry, f"{NS}/sim_odom", forward, topics.INPUT_QOS)

    with client_nodes(ros_domain, "done_when_test", setup=readers) as (node,):
        yield node, seen


def _set(node, target: str, name: str, value):
    (result,) = set_parameters(node, target, (name, value), timeout=TIMEOUT_S)
    return result


def _status(array, node: str, task: str):
    for status in array.status:
        if status_owner(status.name) == (f"falcon/{node}", task):
            return status
    return None


def _value(array, node: str, task: str, key: str):
    status = _status(array, node, task)
    values = {kv.key: kv.value for kv in status.values} if status is not None else {}
    return values.get(key)


def _max_speed(path: PathMsg) -> float:
    """The largest speed [m/s] between consecutive poses of a timed plan."""
    t = np.array([cv.time_to_sec(p.header.stamp) for p in path.poses])
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in path.poses])
    dt = np.diff(t)
    keep = dt > 1e-9
    return float(np.max(np.hypot(*np.diff(xy, axis=0)[keep].T) / dt[keep])) if keep.any() else 0.0


def test_three_nodes_in_a_namespace_best_effort_odometry_live_changes_tf_thrust_and_lifecycle(launch, stack):
    node, seen = stack
    goal = "goal:=[2.5, 2.0, 0.0]"
    procs = {
        "auv_sim": launch(node_argv("sim", *FRAMES, "mode:=realtime", "expected_subscribers:=1",
                                    "expected_obstacle_subscribers:=1")
                          + ["-r", f"__ns:={NS}", "-r", "odom:=sim_odom"], "sim"),
        "empc_planner": launch(node_argv("planner", *FRAMES, goal) + ["-r", f"__ns:={NS}"], "planner"),
        "lmpc_tracker": launch(node_argv("tracker", *FRAMES) + ["-r", f"__ns:={NS}"], "tracker"),
    }
    clients = {name: LifecycleClient(node, f"{NS}/{name}", timeout=TIMEOUT_S) for name in procs}
    # configure then activate, in run_mission's order
    for name in ("auv_sim", "empc_planner", "lmpc_tracker"):
        assert clients[name].state() == UNCONFIGURED
        assert clients[name].configure() == INACTIVE, procs[name].output()
    for name in ("auv_sim", "empc_planner", "lmpc_tracker"):
        assert clients[name].activate() == ACTIVE, procs[name].output()

    # /tf: falcon/odom -> falcon/base_link, at the pose the odometry gives
    tf = seen["tf"].wait_for(lambda m: any(t.child_frame_id == BODY for t in m.transforms))
    assert tf is not None, "no /tf from the simulator"
    transform = next(t for t in tf.transforms if t.child_frame_id == BODY)
    assert transform.header.frame_id == WORLD
    odom = seen["odom"].wait_for(lambda m: m.header.stamp == transform.header.stamp, since=0)
    assert odom is not None and odom.header.frame_id == WORLD and odom.child_frame_id == BODY
    assert transform.transform.translation.x == pytest.approx(odom.pose.pose.position.x)

    # the controllers run on the best-effort odometry: the tracker pushes, the planner plans
    wrench = seen["wrench"].wait_for(lambda m: np.any(cv.tau_from_wrench(m, BODY) != 0.0))
    assert wrench is not None, procs["lmpc_tracker"].output()
    first_plan = seen["plan"].wait_for(lambda m: m.header.frame_id == WORLD, since=0)
    assert first_plan is not None, procs["empc_planner"].output()

    # thrust_cmd: the allocation of the wrench of the same step (published together) — B f = tau when
    # the thrusters can deliver it, the allocator's closest wrench when they cannot — every |f_j|
    # within 500 N
    mark_w, mark_f = seen["wrench"].mark(), seen["thrust"].mark()
    assert seen["thrust"].wait_for(lambda m: True) is not None
    assert seen["wrench"].wait_for(lambda m: True, since=mark_w) is not None
    seen["thrust"].wait_for(lambda m: len(seen["thrust"].since(mark_f)) >= 15)
    allocator = ThrustAllocator()
    capacity = np.abs(B).sum(axis=1) * DEFAULT_FALCON.thrust_max
    thrusts = [cv.thrust_from_msg(msg, B.shape[1]) for msg in seen["thrust"].since(mark_f)[:15]]
    for forces in thrusts:
        assert np.all(np.abs(forces) <= DEFAULT_FALCON.thrust_max * (1 + 1e-9))

    def allocates(forces, tau) -> bool:
        if np.all(np.abs(B @ forces - tau) <= TOLERANCE * capacity):
            return True
        closest = allocator.allocate(tau)
        return closest.status == "saturated" and np.all(
            np.abs(B @ forces - closest.wrench) <= TOLERANCE * capacity)

    def paired() -> int:
        taus = [cv.tau_from_wrench(m, BODY) for m in seen["wrench"].since(mark_w)]
        return sum(any(allocates(forces, tau) for tau in taus) for forces in thrusts)

    # A step's wrench may still be on its way when its thrust_cmd is in: wait for it (the first
    # thrust_cmd may belong to a wrench before the mark).
    seen["wrench"].wait_for(lambda _: paired() >= len(thrusts) - 1, since=mark_w)
    assert paired() >= len(thrusts) - 1, f"{paired()} of {len(thrusts)} thrust_cmd allocate a wrench"

    # live rho on the tracker: accepted, in effect at the next step; invalid and read-only refused
    result = _set(node, f"{NS}/lmpc_tracker", "rho", 0.5)
    assert result.successful, result.reason
    status = seen["diag"].wait_for(lambda a: _value(a, "lmpc_tracker", "tracking", "rho") == "0.5")
    assert status is not None, "the new rho never reached a tracker step"
    assert _status(status, "lmpc_tracker", "tracking").hardware_id == "falcon"
    result = _set(node, f"{NS}/lmpc_tracker", "rho", 5.0)
    assert not result.successful and "rho" in result.reason and "5.0" in result.reason  # its range
    result = _set(node, f"{NS}/lmpc_tracker", "tau_max", [1000.0, -1.0, 500.0])  # the dataclass says no
    assert not result.successful and "TrackerParams.tau_max[1] must be > 0" in result.reason
    result = _set(node, f"{NS}/lmpc_tracker", "horizon", 20)
    assert not result.successful and "read-only" in result.reason
    later = seen["diag"].wait_for(lambda a: _value(a, "lmpc_tracker", "tracking", "rho") is not None)
    assert _value(later, "lmpc_tracker", "tracking", "rho") == "0.5", "a refused change changed rho"

    # live v_max on the planner: the plans after it are no faster than 0.3 m/s
    fast = max(_max_speed(p) for p in seen["plan"].since(0))
    assert fast > 0.35, f"the plans before the change never exceeded 0.35 m/s ({fast:.3f})"
    result = _set(node, f"{NS}/empc_planner", "v_max", 0.3)
    assert result.successful, result.reason
    mark_p = seen["plan"].mark()
    status = seen["diag"].wait_for(lambda a: _value(a, "empc_planner", "planning", "v_max") == "0.3")
    assert status is not None, "the new v_max never reached a planner step"
    # In effect from the step that reports it (t_change) on: a plan of an earlier step, still in flight
    # when the parameter service answered, may arrive after the mark.
    t_change = float(_value(status, "empc_planner", "planning", "t"))
    slow = seen["plan"].wait_for(lambda m: cv.time_to_sec(m.header.stamp) >= t_change - 1e-9, since=mark_p)
    assert slow is not None, "no plan after the v_max change"
    for plan in seen["plan"].since(mark_p):
        if cv.time_to_sec(plan.header.stamp) >= t_change - 1e-9:
            assert _max_speed(plan) <= 0.3 * (1 + 1e-6) + 1e-9, _max_speed(plan)
    result = _set(node, f"{NS}/empc_planner", "v_max", -1.0)
    assert not result.successful and "v_max" in result.reason and "-1.0" in result.reason
    result = _set(node, f"{NS}/empc_planner", "N_p", 5)
    assert not result.successful and "read-only" in result.reason

    # deactivate the tracker: one zero wrench and zero thrust; activate again: it pushes again
    mark_w, mark_f = seen["wrench"].mark(), seen["thrust"].mark()
    assert clients["lmpc_tracker"].deactivate() == INACTIVE
    assert seen["wrench"].wait_for(lambda m: not np.any(cv.tau_from_wrench(m, BODY)), since=mark_w)
    assert seen["thrust"].wait_for(lambda m: not np.any(cv.thrust_from_msg(m, B.shape[1])), since=mark_f)
    assert clients["lmpc_tracker"].activate() == ACTIVE
    mark_w = seen["wrench"].mark()
    assert seen["wrench"].wait_for(lambda m: np.any(cv.tau_from_wrench(m, BODY) != 0.0), since=mark_w)

    # take everything down: deactivate, cleanup, configure again (the tracker), shutdown
    for name in ("lmpc_tracker", "empc_planner", "auv_sim"):
        assert clients[name].deactivate() == INACTIVE
    mark_p = seen["plan"].mark()
    for name in ("lmpc_tracker", "empc_planner", "auv_sim"):
        assert clients[name].cleanup() == UNCONFIGURED
    assert clients["lmpc_tracker"].configure() == INACTIVE
    for name in ("lmpc_tracker", "empc_planner", "auv_sim"):
        assert clients[name].shutdown() == FINALIZED
        assert procs[name].alive(), procs[name].output()
        clients[name].close()
    assert seen["plan"].since(mark_p) == [], "a plan after the planner was deactivated"


def test_tracker_reports_while_every_odometry_message_is_rejected(launch, stack):
    """Odometry in a frame the tracker is not configured for: no step runs, and its status says so
    (before issue 12 the tracker published no status at all then)."""
    node, seen = stack
    tracker = launch(node_argv("tracker") + ["-r", f"__ns:={NS}"], "tracker")
    pub = node.odom_pub
    clock = {"t": 0.0}

    def feed():  # a localisation driver publishing in "odom" while the tracker expects "map"
        clock["t"] += 0.05
        pub.publish(cv.state_to_odometry([0.0] * 6, clock["t"], "odom", "base_link"))

    node.create_timer(0.05, feed)
    status = seen["diag"].wait_for(
        lambda a: (s := _status(a, "lmpc_tracker", "tracking")) is not None and "rejected" in s.message)
    assert status is not None, tracker.output()
    status = _status(status, "lmpc_tracker", "tracking")
    assert status.level == DiagnosticStatus.WARN
    assert status.message == "every odometry message rejected: not tracking"
    inputs = seen["diag"].wait_for(lambda a: (s := _status(a, "lmpc_tracker", "inputs")) is not None
                                   and s.message.startswith("rejecting input"))
    assert inputs is not None and f"{NS}/odom" in _status(inputs, "lmpc_tracker", "inputs").message
    assert seen["wrench"].since(0) == [], "a wrench from rejected odometry"
