"""Record ROS 2 topics to a rosbag2 (mcap or sqlite3) that survives SIGKILL of the recorder.

Usage (from the repo root, through scripts/ros_env.sh):
    .venv/bin/python scripts/bag_recorder.py -o OUT/bag --topic /odom nav_msgs/msg/Odometry --topic /path
    .venv/bin/python scripts/bag_recorder.py -o OUT/bag --all [--exclude REGEX] [--storage sqlite3]

Kill-safety: the bag is a sequence of split files.  Every `--split-period` seconds (wall, steady clock) the
split being filled is closed (rosbags writes it to a staging dir, then it is moved into the bag dir) and
metadata.yaml is rewritten atomically (temp file + rename) to list only closed splits.  A SIGKILLed recorder
therefore leaves a complete, readable bag of everything except the open split: at most one split period of
data (plus the time it takes to close a split).  SIGINT/SIGTERM/SIGHUP close the open split and exit 0,
whenever they come (during the start-up too: an empty bag); should anything block the shutdown, the process
writes every thread's stack to stderr and exits 1 ``--stop-deadline`` s (default 20) after the signal.

Constant cost per split, however long the run: the metadata each split file embeds describes that split
alone (its size depends on the number of topics only), and metadata.yaml is assembled from text cached per
closed split (no re-serialisation of the earlier splits at each rotation).

``--status-file PATH``: what has been handed to the bag so far, rewritten atomically (at most every
0.05 s, and once more after the bag is closed) as JSON: ``{"pid", "messages", "splits", "closed",
"topics": {topic: {"count", "stamps": {stamp_ns: count}}}}`` with the header stamps of the last
``STAMPS_KEPT`` distinct stamps per topic (types with a leading Header or Time).  A supervisor waits on it
until the recorder holds a given message (e.g. the simulator's final odometry) before it stops it.

Subscriptions are raw (no deserialisation) and adapt to the publishers' offered QoS as rosbag2 does:
reliable only if every publisher is reliable, transient-local only if every publisher is, so best-effort
and latched publishers are all recorded.  Log time = receive time: the middleware's (system clock) by
default (the rosbag2 default), /clock time at the take with --use-sim-time.

Batches (``--batch-ms``, default 10): the recorder wakes at most that often and takes everything queued
(each topic's reader keeps ``--qos-depth`` messages meanwhile), instead of once per message: in a
lock-step mission a message a millisecond, each waking it on the cores the nodes step on.
"""

# ruff: noqa: E402  (the stop handlers go in before the imports below: _install_stop_handlers says why)
from __future__ import annotations

import faulthandler
import signal

#: Signals that stop the recorder cleanly (bag closed, exit 0).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

#: Once a stop signal came, the process ends within this many seconds [s], whatever blocks: past it every
#: thread's stack is written to stderr and the process exits 1 (faulthandler's watchdog thread, which
#: needs no GIL).  Below run_mission's (and the tests') 30 s before they SIGKILL.  The default of
#: ``--stop-deadline``, and the deadline of a signal that comes before the arguments are read.
STOP_DEADLINE_S = 20.0

#: ``--batch-ms``'s default [ms]: the recorder wakes at most this often. A lock-step step is 3-7 ms here,
#: and every step brings ~10 messages: waking for each took the nodes' cores (docs/PERFORMANCE.md, "The
#: supervisor and the recorder off the cores").
BATCH_MS = 10.0

_stop: list[int] = []  # the stop signals received, first first


def _request_stop(signum: int, _frame) -> None:
    """The stop handler: notes the signal (the main loop looks at least every 0.1 s) and arms the deadline.

    It never raises: Python's default SIGINT handler raises KeyboardInterrupt at whatever bytecode the main
    thread runs, and CPython drops an exception raised inside a weakref callback, a ``__del__`` or the
    ``__eq__`` of a dict lookup (importlib's module-lock callbacks run throughout every import)."""
    if not _stop:
        faulthandler.dump_traceback_later(STOP_DEADLINE_S, exit=True)
    _stop.append(signum)


def _install_stop_handlers() -> None:
    """Before anything else is imported: the imports and rclpy.init take 0.2-0.5 s, and a SIGINT that came
    meanwhile (run_mission stopping a run that failed at start) was lost about once in 100-150, in a
    swallowed KeyboardInterrupt, leaving a recorder that ran on until it was SIGKILLed."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _request_stop)


if __name__ == "__main__":
    _install_stop_handlers()

import argparse
import json
import os
import re
import shutil
import sqlite3
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from struct import error as struct_error

import rclpy
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from auv_msgs_py import bag_io

BAG_VERSION = 9  # the rosbag2 metadata version Jazzy writes


class AnyThreadSqlite3Writer(Sqlite3Writer):
    """rosbags' sqlite3 storage, its connection usable from any thread (one at a time: SplitBagWriter's
    lock). A split is opened in the executor's thread (at its first message) and the last one is closed
    in the main thread at shutdown; the default connection refused that ("SQLite objects created in a
    thread can only be used in that same thread"): every SIGINT that found messages in the open split
    exited 1 and lost them."""

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        super().__init__(path, compression)  # creates the file and its schema (committed)
        self.conn.close()
        self.conn = sqlite3.connect(f"file:{self.path}", uri=True, check_same_thread=False)
        self.cursor = self.conn.cursor()


STORAGE = {"mcap": (McapWriter, ".mcap"), "sqlite3": (AnyThreadSqlite3Writer, ".db3")}
NS_PER_S = 1_000_000_000
STAMPS_KEPT = 32  # distinct header stamps per topic kept in the status file


@dataclass
class TopicRecord:
    """One recorded topic: what goes into every split and into metadata.yaml."""

    name: str
    msgtype: str
    msgdef: str
    rihs01: str
    offered_qos: list[Qos]  # fixed at subscription time: readers match split connections on it
    qos_text: str = ""  # offered_qos as the YAML text the storage files keep
    count: int = 0  # messages in closed splits, i.e. in the bag as metadata.yaml describes it


@dataclass
class SplitFile:
    """A closed split, as listed in metadata.yaml `files`."""

    name: str
    start_ns: int
    end_ns: int
    count: int


@dataclass
class OpenSplit:
    """The split being filled (in memory for mcap, in a staging sqlite file for sqlite3)."""

    storage: object  # rosbags' McapWriter or Sqlite3Writer
    staged_file: Path
    connections: dict = field(default_factory=dict)  # topic -> rosbags Connection
    counts: dict = field(default_factory=dict)  # topic -> messages in this split
    start_ns: int = 2**63 - 1
    end_ns: int = 0
    count: int = 0


class SplitBagWriter:
    """A rosbag2 written as closed split files; metadata.yaml always describes exactly the closed splits.

    Thread-safe: the executor's thread writes and rotates, the main thread closes (possibly while a
    callback the executor could not stop in time still runs); nothing is written after close()."""

    def __init__(self, path: Path, storage: str):
        if path.exists():
            raise FileExistsError(f"{path} exists already, not overwriting")
        self.path = path
        self.storage = storage
        self.plugin, self.suffix = STORAGE[storage]
        self.staging = path / ".staging"  # hidden: rosbag2 readers only open the files metadata lists
        self.staging.mkdir(parents=True)
        self.topics: dict[str, TopicRecord] = {}
        self.files: list[SplitFile] = []
        self.split: OpenSplit | None = None
        self.dirty = False  # topics declared since metadata.yaml was last written
        self.closed = False
        self._lock = threading.RLock()  # one of write / rotate / close at a time
        # Running totals over the closed splits and their metadata.yaml text, cached per split: a
        # rotation costs the same at split 5 as at split 5000.
        self.start_ns, self.end_ns, self.count = 2**63 - 1, 0, 0
        self._path_text: list[str] = []
        self._file_text: list[str] = []
        self._write_metadata()  # a valid (empty) bag from the very start

    def add_topic(self, record: TopicRecord) -> None:
        """Declare a topic; it is listed in metadata.yaml (count 0) from the next rotation on."""
        record.qos_text = _dump_yaml(dump_qos_v9(record.offered_qos)).strip()
        with self._lock:
            self.topics[record.name] = record
            self.dirty = True

    def write(self, topic: str, t_ns: int, data: bytes) -> bool:
        """Append one serialised message with log time t_ns (ns) to the open split; False (dropped) once
        the bag is closed."""
        with self._lock:
            if self.closed:
                return False
            record = self.topics[topic]
            split = self.split or self._open_split()
            conn = split.connections.get(topic) or self._add_connection(split, record)
            split.storage.write(conn, t_ns, data)
            split.start_ns, split.end_ns = min(split.start_ns, t_ns), max(split.end_ns, t_ns)
            split.count += 1
            split.counts[topic] = split.counts.get(topic, 0) + 1
            return True

    def rotate(self) -> None:
        """Close the open split (if it holds messages), move it into the bag, publish new metadata."""
        with self._lock:
            if not self.closed:
                self._rotate()

    def close(self) -> None:
        """Final rotation; removes the staging dir. Later writes and rotations do nothing."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._rotate()
            finally:
                shutil.rmtree(self.staging, ignore_errors=True)

    def _rotate(self) -> None:
        split, self.split = self.split, None
        if split is not None:
            name = f"{self.path.name}_{len(self.files)}{self.suffix}"
            closed = SplitFile(name, split.start_ns, split.end_ns, split.count)
            self.files.append(closed)
            self._path_text.append(_indent(_dump_yaml([name])))
            self._file_text.append(_indent(_dump_yaml([_file_entry(closed)])))
            self.start_ns = min(self.start_ns, closed.start_ns)
            self.end_ns = max(self.end_ns, closed.end_ns)
            self.count += closed.count
            for topic, count in split.counts.items():
                self.topics[topic].count += count
            # Each storage file embeds metadata describing itself alone (constant size; rosbag2 embeds
            # the whole bag's, which grows with every split): enough to reindex the file on its own.
            split.storage.close(BAG_VERSION, _dump_yaml(self._split_info(closed, split.counts)))
            # Same file system: the rename is atomic, so the bag dir never holds a half-written split.
            os.replace(split.staged_file, self.path / name)
            shutil.rmtree(split.staged_file.parent, ignore_errors=True)
        if split is not None or self.dirty:
            self._write_metadata()

    def _open_split(self) -> OpenSplit:
        # rosbags' storage writers directly, not its Writer: Writer re-serialises QoS and metadata with
        # ruamel.yaml at every split (tens of ms of pure Python that stall the executor), and this class
        # writes metadata.yaml itself anyway.
        name = f"{self.path.name}_{len(self.files)}"
        (self.staging / name).mkdir()
        storage = self.plugin(self.staging / name, CompressionMode.NONE)  # creates <name>/<name><suffix>
        self.split = OpenSplit(storage, self.staging / name / f"{name}{self.suffix}")
        return self.split

    def _add_connection(self, split: OpenSplit, record: TopicRecord) -> Connection:
        conn = Connection(
            id=len(split.connections) + 1, topic=record.name, msgtype=record.msgtype,
            msgdef=MessageDefinition(MessageDefinitionFormat.MSG, record.msgdef), digest=record.rihs01,
            msgcount=0, ext=ConnectionExtRosbag2("cdr", record.offered_qos), owner=None,
        )
        if all(c.msgtype != record.msgtype for c in split.connections.values()):
            split.storage.add_msgtype(conn)  # one schema per type and file
        split.storage.add_connection(conn, record.qos_text)
        split.connections[record.name] = conn
        return conn

    def _write_metadata(self) -> None:
        """Rewrite metadata.yaml atomically (temp + rename): a kill never leaves it half written.

        No fsync: the goal is surviving a killed process, whose written pages the kernel keeps anyway.
        """
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(self._metadata_text())
        os.replace(tmp, self.path / "metadata.yaml")
        self.dirty = False

    def _metadata_text(self) -> str:
        """metadata.yaml: the bag-level part dumped now (its size depends on the topics only), the two
        per-file lists joined from the text cached when each split closed."""
        start = self.start_ns if self.files else 0
        head = self._info({t.name: t.count for t in self.topics.values()}, start, self.end_ns, self.count)
        text = _dump_yaml({"rosbag2_bagfile_information": head})
        paths = "".join(self._path_text)
        files = "".join(self._file_text)
        return (text + ("  relative_file_paths:\n" + paths if paths else "  relative_file_paths: []\n")
                + ("  files:\n" + files if files else "  files: []\n"))

    def _split_info(self, split: SplitFile, counts: dict[str, int]) -> dict:
        """rosbag2_bagfile_information (version 9) of one split file alone."""
        info = self._info({t: counts.get(t, 0) for t in self.topics}, split.start_ns, split.end_ns,
                          split.count)
        info["relative_file_paths"] = [split.name]
        info["files"] = [_file_entry(split)]
        return info

    def _info(self, counts: dict[str, int], start: int, end: int, count: int) -> dict:
        """rosbag2_bagfile_information (version 9) without its file lists, for ``counts`` per topic."""
        topics = [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": dump_qos_v9(t.offered_qos),
                    "type_description_hash": t.rihs01,
                },
                "message_count": counts.get(t.name, 0),
            }
            for t in self.topics.values()
        ]
        return {
            "version": BAG_VERSION,
            "storage_identifier": self.storage,
            "duration": {"nanoseconds": max(0, end - start)},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "custom_data": None,
            "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
        }


def _file_entry(f: SplitFile) -> dict:
    """One entry of metadata.yaml's ``files``."""
    return {
        "path": f.name,
        "starting_time": {"nanoseconds_since_epoch": f.start_ns},
        "duration": {"nanoseconds": f.end_ns - f.start_ns},
        "message_count": f.count,
    }


def _indent(text: str) -> str:
    """A YAML block moved under ``rosbag2_bagfile_information`` (two spaces)."""
    return "".join(f"  {line}\n" for line in text.splitlines())


def _dump_yaml(data) -> str:
    """YAML text with PyYAML's C dumper when present: this runs at every split."""
    return yaml.dump(data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False)


def _qos_time(duration) -> QosTime:
    """An rclpy Duration as rosbag2's {sec, nsec}; Infinite (INT64_MAX ns) maps as rosbag2 writes it."""
    sec, nsec = divmod(duration.nanoseconds, NS_PER_S)
    return QosTime(sec, nsec)


def offered_qos(profile: QoSProfile) -> Qos:
    """A publisher's discovered QoS in rosbags' form (discovery reports history as unknown, depth 0)."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=profile.depth,
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions,
    )


def adapted_qos(publishers: list, depth: int) -> QoSProfile:
    """A subscription QoS every current publisher can match, keeping the strongest guarantees they all give.

    Reliable only if all publishers are reliable (a reliable reader cannot match a best-effort writer);
    transient-local only if all are (so latched messages are replayed to us; a transient-local reader
    cannot match a volatile writer).  This is rosbag2's adaptation rule.
    """
    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def is_hidden(topic: str) -> bool:
    """ROS hidden topics have a name component starting with '_' (rosbag2 skips them by default)."""
    return any(part.startswith("_") for part in topic.split("/"))


class Recorder(Node):
    """Discovers the wanted topics, subscribes raw with adapted QoS, and feeds a SplitBagWriter."""

    def __init__(self, args: argparse.Namespace, bag: SplitBagWriter):
        overrides = [Parameter("use_sim_time", value=True)] if args.use_sim_time else []
        super().__init__(
            args.node_name, enable_rosout=False, start_parameter_services=False,
            parameter_overrides=overrides,
        )
        self.bag = bag
        self.args = args
        self.sim_time = args.use_sim_time
        self.wanted = dict(args.topic or [])  # topic -> type name, or None to take it from the graph
        self.exclude = re.compile(args.exclude) if args.exclude else None
        self.subs: dict = {}
        self.skipped: set[str] = set()  # topics refused once (with a warning), not retried
        self.warned_qos: set[str] = set()
        self.status = RecorderStatus(args.status_file)
        # Rotation and discovery run on the steady clock: with sim time the ROS clock can stall or race.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(args.split_period, bag.rotate, clock=steady)
        self.create_timer(args.discovery_period, self.discover, clock=steady)
        if args.status_file:
            self.create_timer(0.05, self._write_status, clock=steady)
        self.discover()

    def _write_status(self) -> None:
        if not self.bag.closed:  # the main thread writes the final one once the bag is closed
            self.status.write(self.bag)

    def _foreign_publishers(self, topic: str) -> list:
        """Publishers of a topic other than this node (its /parameter_events would otherwise count)."""
        me = (self.get_name(), self.get_namespace())
        return [
            p for p in self.get_publishers_info_by_topic(topic)
            if (p.node_name, p.node_namespace) != me
        ]

    def _candidates(self) -> dict[str, str]:
        """Topics to subscribe now: topic -> type name."""
        graph = dict(self.get_topic_names_and_types())
        found = {}
        for topic, types in graph.items():
            if self.args.all:
                if is_hidden(topic) or (self.exclude and self.exclude.search(topic)):
                    continue
                msgtype = types[0]
            elif topic in self.wanted:
                msgtype = self.wanted[topic] or types[0]
                if msgtype not in types:
                    self._skip(topic, f"publishers offer {types}, not the requested {msgtype}")
                    continue
            else:
                continue
            if len(types) > 1:
                self.get_logger().warning(f"{topic} has several types {types}; recording {msgtype}")
            found[topic] = msgtype
        return found

    def _skip(self, topic: str, why: str) -> None:
        if topic not in self.skipped:
            self.skipped.add(topic)
            self.get_logger().error(f"not recording {topic}: {why}")

    def discover(self) -> None:
        """Subscribe to wanted topics that now have publishers; warn about publishers we cannot match."""
        for topic, msgtype in self._candidates().items():
            if topic in self.skipped:
                continue
            publishers = self._foreign_publishers(topic)
            if topic in self.subs:
                self._check_late_publishers(topic, publishers)
            elif publishers:
                self._subscribe(topic, msgtype, publishers)

    def _subscribe(self, topic: str, msgtype: str, publishers: list) -> None:
        try:
            cls = bag_io.get_message_class(msgtype)
            msgdef, rihs01 = bag_io.message_definition(msgtype)
        except (ImportError, AttributeError, KeyError, ValueError) as err:
            self._skip(topic, f"type {msgtype} unavailable ({err})")
            return
        qos = adapted_qos(publishers, self.args.qos_depth)
        offered = [offered_qos(p.qos_profile) for p in publishers]
        self.bag.add_topic(TopicRecord(topic, msgtype, msgdef, rihs01, offered))
        self.status.add_topic(topic, bag_io.header_stamp_reader(msgtype))
        # A callback of two arguments gets the MessageInfo too (rclpy's type hints do not say so).
        self.subs[topic] = (qos, self.create_subscription(
            cls, topic, lambda data, info, topic=topic: self.on_message(topic, data, info),  # type: ignore[arg-type]
            qos, raw=True,
        ))
        self.get_logger().info(
            f"recording {topic} [{msgtype}] ({qos.reliability.name.lower()}, {qos.durability.name.lower()})"
        )

    def _check_late_publishers(self, topic: str, publishers: list) -> None:
        """A reliable / transient-local subscription cannot match a weaker publisher that came later."""
        qos, _ = self.subs[topic]
        now = adapted_qos(publishers, qos.depth)
        weaker = (now.reliability, now.durability) != (qos.reliability, qos.durability)
        if topic not in self.warned_qos and weaker:
            self.warned_qos.add(topic)
            self.get_logger().warning(
                f"a publisher on {topic} offers weaker QoS than the recorder subscribed with; "
                "its messages may not be recorded"
            )

    def on_message(self, topic: str, data: bytes, info: dict | None = None) -> None:
        """Write one message; its log time is when the middleware received it (``info``), not when it
        was taken (``--batch-ms`` later at most), unless the log time is sim time."""
        received = info.get("received_timestamp", 0) if info is not None and not self.sim_time else 0
        if self.bag.write(topic, received or self.get_clock().now().nanoseconds, data):
            self.status.note(topic, data)


class RecorderStatus:
    """What has been handed to the bag, per topic: a count and the last STAMPS_KEPT distinct header
    stamps; written to ``path`` (JSON, temp + rename) when it changed. No path: counts only."""

    def __init__(self, path: Path | None):
        self.path = path
        self.topics: dict[str, dict] = {}
        self.stamp_of: dict = {}
        self.messages = 0
        self.changed = path is not None

    def add_topic(self, topic: str, stamp_of) -> None:
        self.topics[topic] = {"count": 0, "stamps": {}}
        self.stamp_of[topic] = stamp_of
        self.changed = True

    def note(self, topic: str, data: bytes) -> None:
        entry = self.topics[topic]
        entry["count"] += 1
        self.messages += 1
        self.changed = True
        stamp_of = self.stamp_of[topic]
        if stamp_of is None:
            return
        try:
            key = str(stamp_of(data))
        except (IndexError, struct_error):
            return  # too short to hold a stamp: recorded all the same
        stamps = entry["stamps"]
        stamps[key] = stamps.pop(key, 0) + 1  # re-inserted: the dict is oldest first
        if len(stamps) > STAMPS_KEPT:
            del stamps[next(iter(stamps))]

    def write(self, bag: SplitBagWriter, closed: bool = False) -> None:
        if self.path is None or not (self.changed or closed):
            return
        record = {"pid": os.getpid(), "messages": self.messages, "splits": len(bag.files), "closed": closed,
                  "topics": self.topics}
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps(record))
        os.replace(tmp, self.path)
        self.changed = False


def parse_args(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-o", "--output", type=Path, help="bag directory to create (default rosbag2_<time>)")
    parser.add_argument(
        "--topic", nargs="+", action="append", metavar=("NAME", "TYPE"),
        help="record NAME (type e.g. nav_msgs/msg/Odometry; taken from the graph if omitted); repeatable",
    )
    parser.add_argument("-a", "--all", action="store_true", help="record every (non-hidden) topic, as found")
    parser.add_argument("--exclude", help="with --all: skip topics matching this regular expression")
    parser.add_argument("-s", "--storage", choices=sorted(STORAGE), default="mcap")
    parser.add_argument(
        "--split-period", type=float, default=0.5,
        help="seconds between split closes = data at risk on SIGKILL (default 0.5)",
    )
    parser.add_argument("--discovery-period", type=float, default=0.1, help="graph poll period, s")
    parser.add_argument(
        "--qos-depth", type=int, default=1000,
        help="subscription history depth: a burst this long is buffered while Python catches up",
    )
    parser.add_argument("--use-sim-time", action="store_true", help="log time = /clock time, not wall")
    parser.add_argument(
        "--batch-ms", type=float, default=BATCH_MS,
        help="wake at most every this many ms and take all that is queued (DDS holds --qos-depth per "
             f"topic meanwhile), instead of once per message; 0: once per message (default {BATCH_MS:g})",
    )
    parser.add_argument("--status-file", type=Path,
                        help="keep what has been recorded (counts, last header stamps per topic) in this "
                             "JSON file")
    parser.add_argument("--node-name", default="bag_recorder")
    parser.add_argument("--stop-deadline", type=float, default=STOP_DEADLINE_S,
                        help="s from the stop (signal or failure) to the exit at the latest: past it the "
                             f"stacks of all threads go to stderr and the exit status is 1 (default "
                             f"{STOP_DEADLINE_S:g})")
    parser.add_argument("--nice", type=int, default=0,
                        help="lower the recorder's CPU priority by this much (0..19) before it starts, so "
                             "it yields the cores to the nodes it records (DDS buffers meanwhile)")
    args = parser.parse_args(argv)
    if not args.all and not args.topic:
        parser.error("give --topic NAME [TYPE] (repeatable) or --all")
    if args.topic:
        if any(len(t) > 2 for t in args.topic):
            parser.error("--topic takes NAME and optionally TYPE")
        args.topic = [(t[0], t[1] if len(t) == 2 else None) for t in args.topic]
    if not 0 <= args.nice <= 19:
        parser.error(f"--nice must be in 0..19, got {args.nice}")
    if args.split_period <= 0 or args.discovery_period <= 0 or args.qos_depth < 1:
        parser.error("--split-period and --discovery-period must be > 0, --qos-depth >= 1")
    if not 0 <= args.batch_ms <= 1000:
        parser.error(f"--batch-ms must be in [0, 1000] ms, got {args.batch_ms}")
    if not args.stop_deadline > 0:
        parser.error(f"--stop-deadline must be > 0 s, got {args.stop_deadline}")
    if args.output is None:
        args.output = Path(time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    return args


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(argv)[1:])
    try:
        bag = SplitBagWriter(args.output.resolve(), args.storage)
    except FileExistsError as err:
        print(f"bag_recorder: {err}", file=sys.stderr)
        return 2
    from auv_msgs_py.executor import GroupExecutor
    from auv_msgs_py.node_runtime import ThreadProfiles

    if args.nice:
        # Before rclpy.init: Linux nice values are per thread, and DDS's threads inherit this one's.
        os.nice(args.nice)
    profiler = ThreadProfiles.from_env()
    _install_stop_handlers()  # already in when run as a script (the top of this file)
    # Own signal handling: rclpy's handler would shut the context down under us mid-write.
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Recorder(args, bag)
    # The nodes' executor: its thread waits on the recorder's subscriptions alone and keeps its wait
    # set between messages (rclpy's rebuilt it in Python for every message: most of the recorder's CPU).
    executor = GroupExecutor(batch_s=args.batch_ms * 1e-3)
    executor.add_node(node)
    try:
        while not _stop:
            executor.spin_once(timeout_sec=0.1)  # the signal handler runs when this returns
    finally:
        # From here (a stop, or a callback's exception) the process ends by the deadline: a shutdown that
        # blocks (a callback, an sqlite commit, DDS teardown) is reported with its stacks, not left behind.
        faulthandler.dump_traceback_later(args.stop_deadline, exit=True)
        if not executor.shutdown(timeout_sec=5.0):
            # The bag's lock makes closing safe all the same; what the callback writes later is dropped.
            print("bag_recorder: a callback still runs 5 s after the stop; closing the bag anyway",
                  file=sys.stderr, flush=True)
        try:
            bag.close()
            node.status.write(bag, closed=True)
        finally:
            executor.remove_node(node)
            node.destroy_node()
            rclpy.try_shutdown()
            if profiler is not None:
                profiler.dump(args.node_name)
    counts = " ".join(f"{t.name}={t.count}" for t in bag.topics.values())
    total = sum(t.count for t in bag.topics.values())
    print(f"bag_recorder: {total} messages in {len(bag.files)} {args.storage} files -> {bag.path} [{counts}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
