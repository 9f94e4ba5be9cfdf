"""The rosbag2 recorder over real DDS: SIGINT/SIGTERM close the bag whole, SIGKILL loses at most ~1 s.

Run with `scripts/ros_env.sh .venv/bin/python -m pytest test/test_bag_recorder.py`.  The recorder runs as a
subprocess on its own ROS_DOMAIN_ID; the publishers live in this process (own rclpy context, same domain).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from domain_coordinator import domain_id
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from visualization_msgs.msg import Marker, MarkerArray

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import bag_io  # noqa: E402

TIMEOUT_S = 30.0  # generous: discovery on a loaded 2-core machine can take seconds
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
N = 30  # messages per streamed topic


def _shm_clean() -> None:
    """Remove shared-memory segments of dead DDS processes (it leaves live ones alone)."""
    subprocess.run([str(ROOT / ".venv/bin/fastdds"), "shm", "clean"], capture_output=True, timeout=60)


@pytest.fixture
def ros():
    """(domain id, node) in a private rclpy context on a domain no parallel test uses."""
    _shm_clean()
    with domain_id() as dom:
        ctx = Context()
        rclpy.init(context=ctx, domain_id=dom)
        node = Node("bag_test_publisher", context=ctx)
        try:
            yield dom, node
        finally:
            node.destroy_node()
            rclpy.shutdown(context=ctx)
    _shm_clean()


class Recorder:
    """scripts/bag_recorder.py in a subprocess, its output in files (a full pipe would block it)."""

    def __init__(self, dom: int, bag: Path, *args: str):
        self.bag = bag
        self.out, self.err = bag.with_suffix(".stdout"), bag.with_suffix(".stderr")
        env = dict(os.environ, ROS_DOMAIN_ID=str(dom))
        cmd = [str(ROOT / "scripts/ros_env.sh"), sys.executable, str(ROOT / "scripts/bag_recorder.py"),
               "-o", str(bag), *args]
        with self.out.open("w") as out, self.err.open("w") as err:
            self.proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=err, cwd=ROOT)  # ros_env.sh execs

    def log(self) -> str:
        return f"--- recorder stdout:\n{self.out.read_text()}\n--- recorder stderr:\n{self.err.read_text()}"

    def stop(self, sig: int) -> int:
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"recorder ignored signal {sig}\n{self.log()}") from None
        print(self.log())  # shown by pytest only when the test fails
        return rc

    def kill_if_running(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture
def recorders():
    started: list[Recorder] = []
    yield started
    for rec in started:
        rec.kill_if_running()


def wait_for(cond, rec: Recorder, what: str, timeout: float = TIMEOUT_S) -> None:
    """Poll cond() until true; fail naming `what` with the recorder's output if it dies or times out."""
    deadline = time.monotonic() + timeout
    while not cond():
        if rec.proc.poll() is not None:
            raise AssertionError(f"recorder exited ({rec.proc.returncode}) waiting for {what}\n{rec.log()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}\n{rec.log()}")
        time.sleep(0.05)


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


def record_five_types(ros, tmp_path, recorders, storage: str, sig: int, extra: tuple[str, ...] = ()):
    """Latched Path/MarkerArray before the recorder starts, then N Odometry / Wrench / Diagnostics."""
    dom, node = ros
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
    rec = Recorder(dom, bag, "--storage", storage, *topic_args)
    recorders.append(rec)
    everyone = [latched_path, latched_markers] + [p for p, _ in pubs.values()]
    wait_for(lambda: all(p.get_subscription_count() >= 1 for p in everyone), rec, "recorder subscriptions")
    for i in range(N):
        for pub, make in pubs.values():
            pub.publish(make(i))
        time.sleep(0.005)
    latched_path.publish(path_msg(1))  # a re-plan after the latched one
    expected = {"/odom": N, "/wrench": N, "/diagnostics": N, "/planner/path": 2, "/obstacles": 1}
    # The live metadata.yaml (rewritten after every split) must catch up without stopping the recorder.
    wait_for(lambda: all(bag_counts(bag).get(t, 0) >= n for t, n in expected.items()), rec, "all messages")
    assert rec.stop(sig) == 0
    assert "bag_recorder:" in rec.out.read_text() and str(bag) in rec.out.read_text()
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
def test_sigint_records_every_message(ros, tmp_path, recorders, storage):
    node, bag, expected = record_five_types(ros, tmp_path, recorders, storage, signal.SIGINT)
    check_bag(node, bag, expected, storage)
    suffix = {"mcap": ".mcap", "sqlite3": ".db3"}[storage]
    files = bag_io.bag_summary(bag)["files"]
    assert sorted(p.suffix for p in bag.iterdir()) == sorted([".yaml"] + [suffix] * files)


def test_sigterm_with_all_discovers_late_topics(ros, tmp_path, recorders):
    node, bag, expected = record_five_types(
        ros, tmp_path, recorders, "mcap", signal.SIGTERM, extra=("--all", "--exclude", "^/rosout$"),
    )
    check_bag(node, bag, expected, "mcap")
    assert "/rosout" not in bag_io.bag_summary(bag)["topics"]


def test_all_picks_up_topic_created_after_start(ros, tmp_path, recorders):
    dom, node = ros
    bag = tmp_path / "bag"
    rec = Recorder(dom, bag, "--all")
    recorders.append(rec)
    wait_for(lambda: (bag / "metadata.yaml").exists(), rec, "bag creation")
    time.sleep(0.5)  # the recorder is up and polling before the topic exists
    late = node.create_publisher(Odometry, "/late/odom", 10)
    wait_for(lambda: late.get_subscription_count() >= 1, rec, "subscription to /late/odom")
    for i in range(5):
        late.publish(odom(i))
    wait_for(lambda: bag_counts(bag).get("/late/odom", 0) >= 5, rec, "/late/odom messages")
    assert rec.stop(signal.SIGINT) == 0
    assert [m.pose.pose.position.x for _, m in bag_io.read_bag(bag, ["/late/odom"])["/late/odom"]] == [
        0.0, 1.0, 2.0, 3.0, 4.0,
    ]


def test_sigkill_loses_at_most_the_last_second(ros, tmp_path, recorders):
    dom, node = ros
    pub = node.create_publisher(Odometry, "/odom", 10)
    bag = tmp_path / "bag"
    rec = Recorder(dom, bag, "--topic", "/odom", "nav_msgs/msg/Odometry")
    recorders.append(rec)
    wait_for(lambda: pub.get_subscription_count() >= 1, rec, "recorder subscription")
    sent: list[float] = []  # wall time each message i was published, s
    period, kill_after = 0.01, 2.5
    t_kill = None
    while t_kill is None or time.monotonic() < t_kill + 0.3:  # keep publishing through the kill
        pub.publish(odom(len(sent)))
        sent.append(time.monotonic())
        if t_kill is None and sent[-1] - sent[0] >= kill_after:
            rec.proc.kill()
            t_kill = time.monotonic()
        time.sleep(period)
    rec.proc.wait(TIMEOUT_S)
    print(rec.log())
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
