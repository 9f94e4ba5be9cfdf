"""auv_msgs_py.inbox without DDS traffic: serialized messages handed to an Inbox as its waitable would
(stamp window, order, size limits read from the CDR bytes, one source per topic, counters)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.serialization import serialize_message
from ros_client import client_nodes
from visualization_msgs.msg import Marker, MarkerArray

from auv_core.obstacles import ObstacleState
from auv_msgs_py import conversions as cv
from auv_msgs_py import inbox as ib
from auv_msgs_py.inbox import InboxParams, Inputs

SOURCE, OTHER = bytes(range(16)), bytes(range(16, 32))


@pytest.fixture
def node():
    from domain_coordinator import domain_id

    with domain_id() as did, client_nodes(did, "inbox_test", spin=False) as (n,):
        yield n


class Clock:
    t = 10.0

    def __call__(self):
        return self.t


def make(node, limits: InboxParams | None = None, **kwargs):
    clock = Clock()
    inputs = Inputs(node, limits or InboxParams(), None, MutuallyExclusiveCallbackGroup(), now=clock)
    got = []
    box = inputs.inbox(Odometry, "odom", cv.state_from_odometry, 10, name="odom", on_value=got.append,
                       **kwargs)
    # The graph as the test says it is: (gid, node name) of each publisher.
    graph = [(SOURCE, "/auv_sim"), (OTHER, "/attacker")]
    inputs.publishers = lambda topic: list(graph)
    return inputs, box, clock, got, graph


def odom(t: float, x=0.0) -> bytes:
    return serialize_message(cv.state_to_odometry(np.array([x, 0, 0, 0, 0, 0], dtype=float), t))


def give(box, data: bytes, gid=SOURCE):
    box.handle(data, len(data), gid)


def test_limits_are_validated():
    for bad in ({"max_stamp_age_s": 0.0}, {"max_stamp_future_s": -1.0}, {"max_stamp_future_s": math.inf},
                {"source_timeout_s": math.nan}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            InboxParams(**bad)


def test_a_forged_future_stamp_is_rejected_and_never_becomes_the_reference(node):
    _inputs, box, clock, got, _ = make(node)
    give(box, odom(10.0))
    give(box, odom(30.0))  # +20 s: outside the window
    assert box.rejections["header.stamp"] == 1 and len(got) == 1
    for k in range(1, 6):  # the real ones after it are all accepted
        clock.t = 10.0 + 0.2 * k
        give(box, odom(clock.t))
    assert len(got) == 6 and box.stamp == pytest.approx(11.0)
    give(box, odom(10.9))  # going backwards
    assert box.rejections["header.stamp"] == 2 and len(got) == 6


def test_window_edges_old_stamps_and_a_clock_that_went_back(node):
    _inputs, box, clock, got, _ = make(node, InboxParams(max_stamp_age_s=2.0, max_stamp_future_s=0.5))
    give(box, odom(10.5))  # exactly at the future edge: accepted
    give(box, odom(7.9))  # 2.1 s old
    assert len(got) == 1 and box.rejections["header.stamp"] == 1
    clock.t = 0.0  # the simulation restarted: the old reference (10.5) is now far ahead of the clock
    give(box, odom(0.2))
    assert len(got) == 2 and box.stamp == pytest.approx(0.2)


def test_the_system_clock_checks_the_future_only(node):
    inputs = Inputs(node, InboxParams(), None, MutuallyExclusiveCallbackGroup())
    assert not inputs.clock.sim_time and not inputs.clock.check_age
    box = inputs.inbox(Odometry, "odom2", cv.state_from_odometry, 10, name="odom")
    give(box, odom(1.0), None)  # stamped in another time base (a test rig): accepted
    assert box.accepted == 1
    give(box, odom(inputs.clock.now() + 20.0), None)
    assert box.accepted == 1 and box.rejections["header.stamp"] == 1


def test_a_repeat_of_the_last_message_is_counted_and_handed_to_on_repeat_not_rejected(node):
    repeats = []
    _inputs, box, clock, got, _ = make(node, on_repeat=repeats.append)
    first = odom(10.0)
    give(box, first)
    give(box, first)  # the simulator's step published again (auv_msgs_py.lockstep): the same bytes
    assert (box.accepted, box.repeats, box.rejected, len(got)) == (1, 1, 0, 1)
    assert repeats == [pytest.approx(10.0)]
    assert box.report()["odom.repeats"] == 1
    give(box, first, OTHER)  # the same bytes from another publisher: its, so not the source's repeat
    assert box.repeats == 1 and box.rejections["publisher"] == 1
    give(box, odom(10.0, x=1.0))  # the same stamp, other content: a duplicated stamp, rejected
    assert box.repeats == 1 and box.rejections["header.stamp"] == 1 and repeats == [pytest.approx(10.0)]
    clock.t = 10.2
    give(box, odom(10.2))  # the next one is new again
    assert (box.accepted, len(got)) == (2, 2)


def test_only_the_first_valid_publisher_is_the_source(node):
    _inputs, box, clock, got, _ = make(node)
    bad = cv.state_to_odometry(np.zeros(6), 10.0)
    bad.pose.pose.position.x = math.nan
    give(box, serialize_message(bad), OTHER)  # invalid: does not make the attacker the source
    give(box, odom(10.0), SOURCE)
    give(box, odom(10.1, x=5.0), OTHER)
    assert [x[0] for x in got] == [0.0] and box.source_name == "/auv_sim"
    assert box.rejections["publisher"] == 1 and box.foreign == 1
    assert "second publisher on /odom: /attacker" in box.conflict()


def test_a_source_is_released_when_it_leaves_the_graph_or_its_node_restarts(node):
    inputs, box, clock, got, graph = make(node)
    give(box, odom(10.0), SOURCE)
    box.refresh_publishers()  # the graph lists the source
    graph[:] = [(OTHER, "/attacker")]  # the source is gone
    box._graph_read_at = -math.inf
    give(box, odom(10.1, x=1.0), OTHER)
    assert len(got) == 2 and box.source_name == "/attacker"
    # A node of the source's name after the source was silent for source_timeout_s: a restart.
    restarted = bytes(range(32, 48))
    graph[:] = [(OTHER, "/attacker"), (restarted, "/attacker")]
    box._graph_read_at = -math.inf
    give(box, odom(10.2, x=2.0), restarted)  # the source spoke just now: not silent, not taken
    assert len(got) == 2
    box.arrival_wall -= inputs.limits.source_timeout_s
    give(box, odom(10.3, x=3.0), restarted)
    assert len(got) == 3 and got[-1][0] == 3.0


def test_an_expected_source_is_the_only_one_read_whoever_comes_first(node):
    _inputs, box, clock, got, graph = make(node, InboxParams(source_nodes="odom=/auv_sim, clock=/auv_sim"))
    give(box, odom(10.0, x=5.0), OTHER)  # valid, and first: still not /auv_sim
    assert got == [] and box.rejections["publisher"] == 1 and box.foreign == 1 and box.source_name == ""
    give(box, odom(10.0), SOURCE)
    assert [x[0] for x in got] == [0.0] and box.source_name == "/auv_sim"
    late = bytes(range(48, 64))  # a publisher the graph does not list yet: dropped until it does
    give(box, odom(10.1, x=1.0), late)
    assert len(got) == 1 and box.rejections["publisher"] == 2
    graph.append((late, "/auv_sim"))  # e.g. the simulator's second writer, named a moment later
    box._graph_read_at = -math.inf
    box.arrival_wall -= InboxParams().source_timeout_s  # the first writer silent: a restart
    give(box, odom(10.2, x=2.0), late)
    assert len(got) == 2 and got[-1][0] == 2.0
    box.refresh_publishers()
    assert "other than its expected source /auv_sim: /attacker" in box.conflict()
    assert box.report()["odom.expected_source"] == "/auv_sim"


def test_source_nodes_are_validated_and_must_name_an_input_of_the_node(node):
    assert InboxParams(source_nodes=" odom=/auv_sim ,path=/ns/empc_planner,").expected_sources() == {
        "odom": "/auv_sim", "path": "/ns/empc_planner"}
    for bad, said in (("odom", "'odom' is not input=/node"), ("odom=auv_sim", "is not input=/node"),
                      ("odom=/auv sim", "is not input=/node"), ("odom=/a,odom=/b", "'odom' named twice")):
        with pytest.raises(ValueError, match=said):
            InboxParams(source_nodes=bad)
    misspelt = InboxParams(source_nodes="odom=/auv_sim,odometry=/auv_sim")
    inputs = make(node, misspelt)[0]
    with pytest.raises(ValueError, match=r"no input named odometry on this node \(its inputs: odom\)"):
        inputs.verify_sources()


def test_single_source_off_reads_every_publisher_and_still_reports(node):
    _inputs, box, _clock, got, _ = make(node, InboxParams(single_source=False))
    give(box, odom(10.0), SOURCE)
    give(box, odom(10.1, x=5.0), OTHER)
    assert len(got) == 2
    box.refresh_publishers()
    assert "2 publishers on /odom" in box.conflict() and "single_source is off" in box.conflict()


def _path(n: int, frame: str = "map") -> Path:
    path = Path()
    path.header.frame_id = frame
    for i in range(n):
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.header.stamp = cv.sec_to_time(10.0 + 0.2 * i)
        pose.pose.orientation.w = 1.0
        path.poses.append(pose)
    path.header.stamp = cv.sec_to_time(10.0)
    return path


@pytest.mark.parametrize("frame", ["map", "m", "a_much_longer_frame_id/with/parts"])
def test_counts_are_read_from_the_cdr_bytes(frame):
    for n in (0, 1, 11, 1001):
        assert ib.path_pose_count(serialize_message(_path(n, frame))) == n
    markers = cv.obstacles_to_markers([ObstacleState(i, (i, 0.0), 0.2) for i in range(7)], 1.0)
    assert ib.marker_count(serialize_message(markers)) == 15
    assert ib.path_pose_count(b"\x00") is None and ib.marker_count(b"junk") is None


def test_size_limits_come_before_deserialisation(node, monkeypatch):
    inputs = Inputs(node, InboxParams(), None, MutuallyExclusiveCallbackGroup(), now=lambda: 10.0)
    box = inputs.inbox(Path, "plan", cv.path_poses_from_msg, 10, name="path", ordered=False,
                       count=("poses", "max_path_poses", ib.path_pose_count, 100), max_bytes=64_000)
    read = []
    real = box._read  # the bytes' reader (auv_msgs_py.cdr_read for a Path, else rclpy's)
    monkeypatch.setattr(box, "_read", lambda data: read.append(len(data)) or real(data))
    give(box, serialize_message(_path(101)), None)
    assert box.rejections["poses"] == 1 and read == []
    box.handle(None, 10_000_000, None)  # the take found it larger than max_bytes: never copied
    assert box.rejections["<message>"] == 1 and read == []
    give(box, serialize_message(_path(100)), None)
    assert box.accepted == 1 and len(read) == 1


def test_an_obstacle_array_without_a_stamp_is_rejected(node):
    inputs = Inputs(node, InboxParams(), None, MutuallyExclusiveCallbackGroup(), now=lambda: 10.0)
    box = inputs.inbox(MarkerArray, "obstacles", cv.obstacles_from_markers, 10, name="obstacles",
                       stamp_of=cv.obstacles_stamp, require_stamp=True)
    give(box, serialize_message(MarkerArray()), None)
    forged = MarkerArray(markers=[Marker(action=Marker.DELETEALL)])
    forged.markers[0].header.frame_id = "map"
    forged.markers[0].header.stamp = cv.sec_to_time(10.0 + 1e6)
    give(box, serialize_message(forged), None)
    give(box, serialize_message(cv.obstacles_to_markers([ObstacleState(1, (1.0, 1.0), 0.3)], 10.0)), None)
    assert box.rejections["header.stamp"] == 2 and box.accepted == 1 and len(box.value) == 1


def test_rejections_are_counted_with_a_rate_and_a_report(node):
    _inputs, box, _clock, _got, _ = make(node)
    for _ in range(50):
        give(box, b"\x00\x01\x00\x00garbage")
    assert box.rejected == 50 and box.rejection_rate() == pytest.approx(50 / ib.RATE_WINDOW_S)
    report = box.report()
    assert report["odom.rejected"] == 50 and "<message>=50" in report["odom.rejected_by"]


def test_the_real_take_carries_the_publisher_gid():
    assert ib._rcl_libs() is not None, ib._LIBS_ERROR


@pytest.mark.parametrize("reliability", ["best_effort", "reliable"])
def test_odometry_is_read_from_best_effort_and_reliable_publishers_each_message_once(node, reliability):
    """A DVL / localisation driver publishes SensorDataQoS (best effort), the simulator reliable: both
    reach the Inbox, and a reliable publisher's messages (which reach both readers) are checked once."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data

    from auv_msgs_py import topics

    clock = Clock()
    inputs = Inputs(node, InboxParams(), None, MutuallyExclusiveCallbackGroup(), now=clock)
    got = []
    box = inputs.inbox(Odometry, topics.ODOM, cv.state_from_odometry, topics.INPUT_QOS, name="odom",
                       on_value=got.append)
    driver = rclpy.create_node("driver", context=node.context)
    qos = qos_profile_sensor_data if reliability == "best_effort" else topics.CONTROL_QOS
    pub = driver.create_publisher(Odometry, topics.ODOM, qos)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)

    def spin_until(done, timeout=20.0):
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        return done()

    # A best-effort writer matches only the best-effort reader; a reliable one matches both.
    readers = 1 if reliability == "best_effort" else 2
    assert spin_until(lambda: pub.get_subscription_count() == readers), pub.get_subscription_count()
    n = 20
    for k in range(n):
        clock.t = 10.0 + 0.1 * k
        pub.publish(cv.state_to_odometry(np.array([0.1 * k, 0, 0, 0, 0, 0], dtype=float), clock.t))
        assert spin_until(lambda k=k: len(got) == k + 1), f"message {k} not delivered ({box.report()})"
    if reliability == "reliable":  # its copies on the best-effort reader: dropped unread, none counted
        spin_until(lambda: box.reliable_copies >= n, timeout=5.0)
        assert box.reliable_copies > 0, box.report()
    assert box.accepted == n and box.rejected == 0, box.report()
    assert [x[0] for x in got] == pytest.approx([0.1 * k for k in range(n)])
    executor.shutdown()
    driver.destroy_node()


def test_under_sim_time_the_node_clock_follows_only_the_clock_source():
    """rclpy's TimeSource would set the node's ROS time from any /clock publisher; the Inputs take that
    over: the node reads /clock once (its clock Inbox), and a second publisher's /clock moves neither the
    stamp window nor ``node.get_clock()``."""
    from domain_coordinator import domain_id
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock as ClockMsg

    with domain_id() as did:
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=did, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("sim_time_inbox_test", context=context, parameter_overrides=[
            Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        try:
            inputs = Inputs(node, InboxParams(), None, MutuallyExclusiveCallbackGroup())
            inputs.publishers = lambda topic: [(SOURCE, "/auv_sim"), (OTHER, "/attacker")]
            assert inputs.clock.sim_time and inputs.clock_in is not None
            readers = [s for s in node.subscriptions if s.topic_name == "/clock"]
            assert readers == [inputs.clock_in.subscription]  # rclpy's own /clock reader is gone
            give(inputs.clock_in, serialize_message(ClockMsg(clock=cv.sec_to_time(5.25))), SOURCE)
            assert node.get_clock().now().nanoseconds == 5_250_000_000
            give(inputs.clock_in, serialize_message(ClockMsg(clock=cv.sec_to_time(1000.0))), OTHER)
            assert node.get_clock().now().nanoseconds == 5_250_000_000
            assert inputs.clock.now() == 5.25 and inputs.clock_in.foreign == 1
        finally:
            node.destroy_node()
            rclpy.try_shutdown(context=context)
