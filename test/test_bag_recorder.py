"""The rosbag2 recorder over real DDS: SIGINT/SIGTERM close the bag whole, SIGKILL loses at most ~1 s.

Run with `scripts/ros_env.sh .venv/bin/python -m pytest test/test_bag_recorder.py`.  The recorder runs as a
process on the test's own ROS_DOMAIN_ID (conftest's `launch`); the publishers live in this process, on the
test's GraphProbe node (own rclpy context, same domain).
"""

from __future__ import annotations

import re
import signal
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from visualization_msgs.msg import Marker, MarkerArray

from auv_msgs_py import bag_io
from auv_msgs_py.processes import GraphProbe, NodeProcess, read_json, shm_clean

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 30.0  # generous: discovery on a loaded 2-core machine can take seconds
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
N = 30  # messages per streamed topic


@pytest.fixture
def ros(graph_probe, launch, tmp_path):
    """(probe, start): the test's GraphProbe (its node publishes) and a function starting the recorder.

    The recorder's shared memory is cleaned up after the test (one of them is SIGKILLed)."""

    def start(*args: str) -> NodeProcess:
        return launch([sys.executable, ROOT / "scripts" / "bag_recorder.py", "-o", tmp_path / "bag", *args],
                      "recorder")

    yield graph_probe, start
    shm_clean()


def wait_for(probe: GraphProbe, cond, rec: NodeProcess, what: str, timeout: float = TIMEOUT_S) -> None:
    """Spin until cond() is true; fail naming `what` with the recorder's output if it dies or times out."""
    if not probe.wait_until(cond, timeout, [rec]):
        state = f"recorder exited ({rec.returncode})" if rec.returncode is not None else "timed out"
        raise AssertionError(f"{state} waiting for {what}\n{rec.output()}")


def stop(rec: NodeProcess, sig: int) -> int:
    """``sig`` to the recorder and its exit status (-9: it ignored the signal and was killed)."""
    rc = rec.stop(sig, timeout=TIMEOUT_S)
    print(rec.output())  # shown by pytest only when the test fails
    return rc


def bag_counts(bag: Path) -> dict[str, int]:
    """Per-topic counts in the bag's current metadata.yaml ({} before it exists)."""
    try:
        return {t: v["count"] for t, v in bag_io.bag_summary(bag)["topics"].items()}
    except (FileNotFoundError, KeyError, TypeError):
        return {}


def odom(i: int) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = "world"
    msg.pose.pose.position.x = float(i)
    return msg


def wrench(i: int) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = "base_link"
    msg.wrench.force.x = float(i)
    return msg


def diagnostics(i: int) -> DiagnosticArray:
    return DiagnosticArray(status=[DiagnosticStatus(name=f"s{i}", message="ok")])


def path_msg(i: int) -> PathMsg:
    poses = [PoseStamped() for _ in range(3)]
    for k, pose in enumerate(poses):
        pose.pose.position.y = float(10 * i + k)
    return PathMsg(poses=poses)


def markers() -> MarkerArray:
    return MarkerArray(markers=[Marker(id=7, type=Marker.CYLINDER), Marker(id=8, type=Marker.CYLINDER)])


def check_anyreader(bag: Path, expected: dict[str, int]) -> None:
    """rosbags' AnyReader must deserialise every message from the msgdefs stored in the bag alone."""
    with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        seen: dict[str, int] = {}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == {t: n for t, n in expected.items() if n}


def record_five_types(ros, tmp_path, storage: str, sig: int, extra: tuple[str, ...] = ()):
    """Latched Path/MarkerArray before the recorder starts, then N Odometry / Wrench / Diagnostics."""
    probe, start = ros
    node = probe.node
    latched_path = node.create_publisher(PathMsg, "/planner/path", LATCHED)
    latched_markers = node.create_publisher(MarkerArray, "/obstacles", LATCHED)
    latched_path.publish(path_msg(0))
    latched_markers.publish(markers())
    pubs = {
        "/odom": (node.create_publisher(Odometry, "/odom", 10), odom),
        "/wrench": (node.create_publisher(WrenchStamped, "/wrench", BEST_EFFORT), wrench),
        "/diagnostics": (node.create_publisher(DiagnosticArray, "/diagnostics", 10), diagnostics),
    }
    bag = tmp_path / "bag"
    topic_args = extra or (
        "--topic", "/odom", "nav_msgs/msg/Odometry", "--topic", "/wrench", "geometry_msgs/msg/WrenchStamped",
        "--topic", "/diagnostics", "--topic", "/planner/path", "nav_msgs/msg/Path", "--topic", "/obstacles",
    )
    rec = start("--storage", storage, *topic_args)
    everyone = [latched_path, latched_markers] + [p for p, _ in pubs.values()]
    wait_for(probe, lambda: all(p.get_subscription_count() >= 1 for p in everyone), rec,
             "recorder subscriptions")
    for i in range(N):
        for pub, make in pubs.values():
            pub.publish(make(i))
        time.sleep(0.005)  # pacing: a 200 Hz stream, not a burst (nothing waits on this)
    latched_path.publish(path_msg(1))  # a re-plan after the latched one
    expected = {"/odom": N, "/wrench": N, "/diagnostics": N, "/planner/path": 2, "/obstacles": 1}
    # The live metadata.yaml (rewritten after every split) must catch up without stopping the recorder.
    wait_for(probe, lambda: all(bag_counts(bag).get(t, 0) >= n for t, n in expected.items()), rec,
             "all messages")
    assert stop(rec, sig) == 0
    total = bag_io.bag_summary(bag)["message_count"]
    assert re.search(rf"^bag_recorder: {total} messages in \d+ {storage} files -> {re.escape(str(bag))} ",
                     rec.output(), re.MULTILINE), rec.output()
    return node, bag, expected


def check_bag(node: Node, bag: Path, expected: dict[str, int], storage: str) -> None:
    summary = bag_io.bag_summary(bag)
    assert summary["storage"] == storage
    assert {t: v["count"] for t, v in summary["topics"].items() if t in expected} == expected
    assert summary["message_count"] == sum(v["count"] for v in summary["topics"].values())
    assert not (bag / ".staging").exists()
    msgs = bag_io.read_bag(bag)
    assert {t: len(m) for t, m in msgs.items()} == {t: v["count"] for t, v in summary["topics"].items()}
    assert [m.pose.pose.position.x for _, m in msgs["/odom"]] == [float(i) for i in range(N)]
    assert [m.wrench.force.x for _, m in msgs["/wrench"]] == [float(i) for i in range(N)]
    assert [m.status[0].name for _, m in msgs["/diagnostics"]] == [f"s{i}" for i in range(N)]
    assert [m.poses[2].pose.position.y for _, m in msgs["/planner/path"]] == [2.0, 12.0]
    assert [mk.id for mk in msgs["/obstacles"][0][1].markers] == [7, 8]
    assert msgs["/odom"][0][1].header.frame_id == "world"
    stamps = [t for m in msgs.values() for t, _ in m]
    assert abs(min(stamps) / 1e9 - time.time()) < 600.0  # log time is wall receive time
    # Type names and hashes as DDS reports them for the live publishers: what ros2 bag play checks.
    meta = {t: v["type"] for t, v in summary["topics"].items()}
    for topic in expected:
        (info,) = node.get_publishers_info_by_topic(topic)
        assert (meta[topic], summary["topics"][topic]["hash"]) == (info.topic_type, str(info.topic_type_hash))
    check_anyreader(bag, {t: v["count"] for t, v in summary["topics"].items()})


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_sigint_records_every_message(ros, tmp_path, storage):
    node, bag, expected = record_five_types(ros, tmp_path, storage, signal.SIGINT)
    check_bag(node, bag, expected, storage)
    suffix = {"mcap": ".mcap", "sqlite3": ".db3"}[storage]
    files = bag_io.bag_summary(bag)["files"]
    assert sorted(p.suffix for p in bag.iterdir()) == sorted([".yaml"] + [suffix] * files)


def test_sigterm_with_all_discovers_late_topics(ros, tmp_path):
    node, bag, expected = record_five_types(
        ros, tmp_path, "mcap", signal.SIGTERM, extra=("--all", "--exclude", "^/rosout$"),
    )
    check_bag(node, bag, expected, "mcap")
    assert "/rosout" not in bag_io.bag_summary(bag)["topics"]


def test_all_picks_up_topic_created_after_start(ros, tmp_path):
    probe, start = ros
    node = probe.node
    bag = tmp_path / "bag"
    rec = start("--all")
    wait_for(probe, lambda: (bag / "metadata.yaml").exists(), rec, "bag creation")
    # The recorder is up and polling the graph before the topic exists: it has found and subscribed to
    # a topic that was there already (our node's /parameter_events).
    wait_for(probe, lambda: "recording /parameter_events" in rec.output(), rec,
             "discovery of an existing topic")
    assert "/late/odom" not in rec.output()
    late = node.create_publisher(Odometry, "/late/odom", 10)
    wait_for(probe, lambda: late.get_subscription_count() >= 1, rec, "subscription to /late/odom")
    for i in range(5):
        late.publish(odom(i))
    wait_for(probe, lambda: bag_counts(bag).get("/late/odom", 0) >= 5, rec, "/late/odom messages")
    assert stop(rec, signal.SIGINT) == 0
    assert [m.pose.pose.position.x for _, m in bag_io.read_bag(bag, ["/late/odom"])["/late/odom"]] == [
        0.0, 1.0, 2.0, 3.0, 4.0,
    ]


def test_sigkill_loses_at_most_the_last_second(ros, tmp_path):
    probe, start = ros
    pub = probe.node.create_publisher(Odometry, "/odom", 10)
    bag = tmp_path / "bag"
    rec = start("--topic", "/odom", "nav_msgs/msg/Odometry")
    wait_for(probe, lambda: pub.get_subscription_count() >= 1, rec, "recorder subscription")
    sent: list[float] = []  # wall time each message i was published, s
    period, kill_after = 0.01, 2.5
    t_kill = None
    while t_kill is None or time.monotonic() < t_kill + 0.3:  # keep publishing through the kill
        pub.publish(odom(len(sent)))
        sent.append(time.monotonic())
        if t_kill is None and sent[-1] - sent[0] >= kill_after:
            rec.kill()  # SIGKILL, and reaped
            t_kill = time.monotonic()
        time.sleep(period)  # pacing: a 100 Hz stream, the time base of the loss window measured below
    print(rec.output())
    msgs = bag_io.read_bag(bag)["/odom"]
    got = [int(m.pose.pose.position.x) for _, m in msgs]
    assert got == list(range(len(got))), "the kept messages are a gap-free prefix"
    assert bag_io.bag_summary(bag)["topics"]["/odom"]["count"] == len(got)
    lost_window = t_kill - sent[len(got)]  # messages published in this window before the kill are lost
    print(f"SIGKILL: kept {len(got)} of {sum(t <= t_kill for t in sent)} sent before the kill; "
          f"lost the last {lost_window:.2f} s")
    assert len(got) > 0
    assert lost_window <= 1.5, f"lost {lost_window:.2f} s of data (split period 0.5 s)"
    check_anyreader(bag, {"/odom": len(got)})


def stamped_odom(i: int) -> Odometry:
    msg = odom(i)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(10_000_000 * (i + 1), 1_000_000_000)
    msg.header.stamp.sec = int(msg.header.stamp.sec)
    return msg


def publish_paced(probe: GraphProbe, pub, n: int, period: float) -> None:
    for i in range(n):
        pub.publish(stamped_odom(i))
        time.sleep(period)  # pacing: spreads the stream over many splits (nothing waits on this)


@pytest.mark.parametrize("batch_ms", ["10", "0"], ids=["batched", "per_message"])
def test_a_burst_is_recorded_whole_in_order_at_its_receive_times(ros, tmp_path, batch_ms):
    """The recorder wakes at most every --batch-ms and takes all that is queued (the default: a lock-step
    mission's messages no longer wake it one by one): a burst of 400 odometry messages, far faster than
    that, is recorded whole and in order, each logged at or after the moment it was published (its
    middleware receive time, not the later take)."""
    probe, start = ros
    pub = probe.node.create_publisher(Odometry, "/odom", QoSProfile(depth=1000))
    bag = tmp_path / "bag"
    rec = start("--topic", "/odom", "nav_msgs/msg/Odometry", "--batch-ms", batch_ms)
    wait_for(probe, lambda: pub.get_subscription_count() >= 1, rec, "recorder subscription")
    sent_ns = []
    for i in range(400):
        sent_ns.append(time.time_ns())
        pub.publish(odom(i))
    wait_for(probe, lambda: bag_counts(bag).get("/odom", 0) >= 400, rec, "the burst")
    assert stop(rec, signal.SIGINT) == 0
    logged = bag_io.read_bag(bag)["/odom"]
    assert [m.pose.pose.position.x for _, m in logged] == [float(i) for i in range(400)]
    log_ns = [t for t, _ in logged]
    assert log_ns == sorted(log_ns)
    assert all(t >= s for t, s in zip(log_ns, sent_ns, strict=True))


def test_the_log_time_is_the_receive_time_unless_it_is_sim_time(recorder_module):
    """on_message logs what the middleware says it received it at (exact however late the batch is
    taken); under --use-sim-time, and without that information, the node's clock at the take."""
    written = []

    class Bag:
        def write(self, topic, t_ns, data):
            written.append((topic, t_ns))
            return False  # nothing to note in the status

    class Clock:  # the node's clock at the take
        def now(self):
            return SimpleNamespace(nanoseconds=999)

    for sim_time, info, expect_received in ((False, {"received_timestamp": 123}, True),
                                            (False, None, False), (True, {"received_timestamp": 123}, False)):
        rec = recorder_module.Recorder.__new__(recorder_module.Recorder)
        rec.bag, rec.sim_time, rec.get_clock = Bag(), sim_time, Clock
        rec.on_message("/odom", b"", info)
        assert written[-1] == ("/odom", 123 if expect_received else 999), (sim_time, info)


def test_split_metadata_stays_constant_and_the_status_file_tells_what_is_held(ros, tmp_path):
    """Issue 10: each split embeds metadata of itself alone (constant size, however many splits came
    before); metadata.yaml lists every split; the status file names the last stamps held."""
    import yaml

    probe, start = ros
    pub = probe.node.create_publisher(Odometry, "/odom", 10)
    bag, status = tmp_path / "bag", tmp_path / "status.json"
    rec = start("--topic", "/odom", "nav_msgs/msg/Odometry", "--split-period", "0.05",
                "--status-file", str(status))
    wait_for(probe, lambda: pub.get_subscription_count() >= 1, rec, "recorder subscription")
    n = 150
    publish_paced(probe, pub, n, 0.01)
    last_ns = str(bag_io.stamp_ns(stamped_odom(n - 1).header.stamp))

    def holds_the_last() -> bool:
        held = read_json(status)
        return held is not None and last_ns in held["topics"].get("/odom", {}).get("stamps", {})

    wait_for(probe, holds_the_last, rec, "the last stamp in the status file")
    assert stop(rec, signal.SIGINT) == 0
    held = read_json(status)
    assert held["closed"] is True and held["topics"]["/odom"]["count"] == n == held["messages"]
    assert len(held["topics"]["/odom"]["stamps"]) == 32  # the last 32 distinct stamps, newest last
    assert list(held["topics"]["/odom"]["stamps"])[-1] == last_ns
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    names = [f["path"] for f in meta["files"]]
    assert names == meta["relative_file_paths"] and len(names) >= 10, names
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"] == n
    embedded = bag_io.split_metadata(bag)
    for (name, text), entry in zip(embedded, meta["files"], strict=True):
        own = yaml.safe_load(text)
        assert own["relative_file_paths"] == [name] and [f["path"] for f in own["files"]] == [name]
        assert own["message_count"] == entry["message_count"]
    sizes = [len(text) for _, text in embedded]
    # Only digits differ (counts, durations): the 100th split embeds as much as the 1st.
    assert max(sizes) - min(sizes) <= 32, sizes
    check_anyreader(bag, {"/odom": n})


def test_sigkilled_recorder_leaves_splits_the_mcap_library_reads(ros, tmp_path):
    mcap_reader = pytest.importorskip("mcap.reader")
    probe, start = ros
    pub = probe.node.create_publisher(Odometry, "/odom", 10)
    bag = tmp_path / "bag"
    rec = start("--topic", "/odom", "nav_msgs/msg/Odometry", "--split-period", "0.1")
    wait_for(probe, lambda: pub.get_subscription_count() >= 1, rec, "recorder subscription")
    publish_paced(probe, pub, 100, 0.01)
    wait_for(probe, lambda: bag_counts(bag).get("/odom", 0) >= 50, rec, "closed splits")
    rec.kill()
    summary = bag_io.bag_summary(bag)
    total = 0
    for name in bag_io.bag_summary_files(bag):
        with open(bag / name, "rb") as f:
            reader = mcap_reader.make_reader(f)
            total += sum(1 for _ in reader.iter_messages())
            assert [m.name for m in reader.iter_metadata()] == ["rosbag2"]
    assert total == summary["message_count"] == summary["topics"]["/odom"]["count"] > 0
    check_anyreader(bag, {"/odom": total})


# --- Issue 19: a SIGINT must stop the recorder whenever it comes --------------------------------------

def test_sqlite3_split_opened_in_the_executor_thread_closes_in_the_main_thread(recorder_module, tmp_path):
    """The executor's thread opens a split at its first message; at a SIGINT the main thread closes the
    open split. sqlite3's default connection refused that: the recorder exited 1 and lost the split."""
    import threading

    from rclpy.serialization import serialize_message

    msgdef, rihs01 = bag_io.message_definition("nav_msgs/msg/Odometry")
    bag = recorder_module.SplitBagWriter(tmp_path / "bag", "sqlite3")
    bag.add_topic(recorder_module.TopicRecord("/odom", "nav_msgs/msg/Odometry", msgdef, rihs01, []))
    data = [serialize_message(odom(i)) for i in range(5)]
    writer = threading.Thread(target=lambda: [bag.write("/odom", 1000 + i, d) for i, d in enumerate(data)])
    writer.start()
    writer.join()
    bag.close()
    assert bag.write("/odom", 2000, data[0]) is False  # a callback that outlived the stop: dropped
    bag.rotate()  # a rotation timer that fired late: nothing
    assert not (tmp_path / "bag" / ".staging").exists()
    assert [m.pose.pose.position.x for _, m in bag_io.read_bag(tmp_path / "bag")["/odom"]] == [
        0.0, 1.0, 2.0, 3.0, 4.0,
    ]


# Loaded by the recorder's interpreter (sitecustomize): at its `import rclpy`, a SIGINT arrives while
# the main thread runs a weakref callback, as it does throughout every import (importlib's module-lock
# callbacks). CPython drops an exception raised there: with Python's default handler the recorder's
# KeyboardInterrupt vanished and it ran on unstopped (found by delivering SIGINT at sampled points of
# the start-up: one in ~150 landed in importlib's callback).
SIGINT_IN_A_WEAKREF_CALLBACK = '''
import os, signal, sys, weakref

class SigintAtImport:
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy":
            sys.meta_path.remove(self)
            class Dying:
                pass
            dying = Dying()
            def callback(_ref):
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(1000):  # the handler runs at a bytecode boundary in here
                    pass
            ref = weakref.ref(dying, callback)
            del dying
        return None

sys.meta_path.insert(0, SigintAtImport())
'''


def test_sigint_during_start_up_stops_it_with_a_readable_bag(launch, ros_env, tmp_path):
    bag = tmp_path / "bag"
    rec = launch([sys.executable, ROOT / "scripts" / "bag_recorder.py", "-o", bag, "--storage", "sqlite3",
                  "--topic", "/odom", "nav_msgs/msg/Odometry"], "recorder",
                 env=injected(ros_env, tmp_path, SIGINT_IN_A_WEAKREF_CALLBACK))
    rc = rec.wait(TIMEOUT_S)
    print(rec.output())
    assert rc == 0, "the recorder did not stop on the SIGINT it got while starting"
    assert "bag_recorder: 0 messages in 0 sqlite3 files" in rec.output()
    assert bag_io.bag_summary(bag)["message_count"] == 0 and not (bag / ".staging").exists()
    shm_clean()


# Loaded by the recorder's interpreter (sitecustomize): rclpy.try_shutdown, its last DDS teardown step,
# never returns (as a hung participant deletion or a stuck callback would block the exit).
HANG_IN_TEARDOWN = '''
import importlib.util, sys, threading

class HangInTeardown:
    def find_spec(self, name, path=None, target=None):
        if name != "rclpy":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec("rclpy")
        exec_module = spec.loader.exec_module
        def exec_and_patch(module):
            exec_module(module)
            module.try_shutdown = lambda *args, **kwargs: threading.Event().wait()
        spec.loader.exec_module = exec_and_patch
        return spec

sys.meta_path.insert(0, HangInTeardown())
'''


def injected(ros_env: dict, tmp_path: Path, code: str) -> dict:
    """ros_env with ``code`` as the sitecustomize module of the processes started with it."""
    import os

    inject = tmp_path / "inject"
    inject.mkdir()
    (inject / "sitecustomize.py").write_text(code)
    return dict(ros_env, PYTHONPATH=os.pathsep.join(filter(None, [str(inject), ros_env.get("PYTHONPATH")])))


def test_a_shutdown_that_blocks_ends_at_the_deadline_with_the_bag_closed_and_the_stacks(launch, ros_env,
                                                                                        tmp_path):
    bag, status = tmp_path / "bag", tmp_path / "status.json"
    rec = launch([sys.executable, ROOT / "scripts" / "bag_recorder.py", "-o", bag, "--topic", "/odom",
                  "--status-file", status, "--stop-deadline", "3"], "recorder",
                 env=injected(ros_env, tmp_path, HANG_IN_TEARDOWN))
    deadline = time.monotonic() + TIMEOUT_S
    while read_json(status) is None and rec.alive() and time.monotonic() < deadline:
        time.sleep(0.05)  # polling a file another process writes: the executor runs once it is there
    assert read_json(status) is not None, rec.output()
    # 3 s: the bag is closed well before (~0.3 s), even on a loaded machine, then the teardown hangs.
    rc = stop(rec, signal.SIGINT)
    assert rc == 1, "the recorder was not ended by its stop deadline"
    assert "Timeout (0:00:03)!" in rec.output() and "in main" in rec.output()  # every thread's stack
    assert read_json(status)["closed"] is True and not (bag / ".staging").exists()
    assert bag_io.bag_summary(bag)["message_count"] == 0
    shm_clean()
