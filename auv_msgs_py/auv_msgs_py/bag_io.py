"""Reading rosbag2 bags of `scripts/bag_recorder.py` (or `ros2 bag record`), and the type metadata both need.

``from auv_msgs_py import bag_io``.  Works for mcap and sqlite3 storage and for bags split into several
files.  Timestamps are the bag's log time (receive time) in integer nanoseconds.  ``iter_messages`` streams
a bag one message at a time (bounded memory, whatever the bag's length); ``read_bag`` loads it whole.
"""

from __future__ import annotations

import importlib
import os
import sqlite3
import struct
from collections.abc import Callable, Iterator
from functools import lru_cache
from pathlib import Path

import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

__all__ = [
    "bag_summary",
    "get_message_class",
    "header_stamp_reader",
    "iter_messages",
    "message_definition",
    "read_bag",
    "bag_summary_files",
    "split_metadata",
    "split_metadata_sizes",
    "stamp_ns",
]

NS_PER_S = 1_000_000_000


def get_message_class(type_name: str) -> type:
    """The rclpy message class for a ROS 2 type name such as ``nav_msgs/msg/Odometry``.

    rosidl_runtime_py (which has `get_message`) is not in the wheels, so this imports ``pkg.msg`` directly.
    Raises ValueError for a malformed name and ImportError/AttributeError for an unknown package or type.
    """
    parts = type_name.split("/")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"not a ROS 2 type name (expected pkg/msg/Name): {type_name!r}")
    pkg, kind, name = parts
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


@lru_cache(maxsize=1)
def _typestore():
    """The Jazzy typestore of rosbags, extended on demand with .msg files from the ament share dirs."""
    return get_typestore(Stores.ROS2_JAZZY)


def _find_msg_file(type_name: str) -> Path | None:
    """The installed ``share/<pkg>/msg/<Name>.msg`` of a type, searched along AMENT_PREFIX_PATH."""
    pkg, kind, name = type_name.split("/")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix, "share", pkg, kind, f"{name}.msg")
        if prefix and candidate.is_file():
            return candidate
    return None


def _nested_names(fields) -> set[str]:
    """Type names referenced by a rosbags field list (including inside arrays and sequences)."""
    names = set()
    for _, desc in fields:
        if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            desc = desc[1][0]
        if desc[0] == Nodetype.NAME:
            names.add(desc[1])
    return names


def _ensure_registered(type_name: str) -> None:
    """Register a type missing from the Jazzy typestore (and its missing nested types) from its .msg file."""
    store = _typestore()
    pending, found = [type_name], {}
    while pending:
        name = pending.pop()
        if name in store.fielddefs or name in found:
            continue
        path = _find_msg_file(name)
        if path is None:
            raise KeyError(f"no message definition for {name!r} (not in rosbags' Jazzy store nor on disk)")
        types = get_types_from_msg(path.read_text(), name)
        found.update(types)
        pending.extend(_nested_names(types[name][1]))
    if found:
        store.register(found)


def message_definition(type_name: str) -> tuple[str, str]:
    """(msgdef text in ros2msg format, RIHS01 type hash) of a type, as rosbag2 stores them per topic."""
    _ensure_registered(type_name)
    store = _typestore()
    msgdef, _ = store.generate_msgdef(type_name, ros_version=2)
    return msgdef, store.hash_rihs01(type_name)


def header_stamp_reader(type_name: str) -> Callable[[bytes], int] | None:
    """For a type whose first field is (or starts with) a builtin_interfaces/Time, as in every type with
    a std_msgs/Header first and in rosgraph_msgs/Clock: a function giving that stamp in integer ns from
    the serialised (CDR) message, without deserialising it. None for other types (e.g. MarkerArray)."""
    _ensure_registered(type_name)
    store = _typestore()
    name = type_name
    for _ in range(16):
        if name == "builtin_interfaces/msg/Time":
            break
        fields = store.fielddefs[name][1]
        if not fields or fields[0][1][0] != Nodetype.NAME:
            return None
        name = fields[0][1][1]
    else:
        return None

    def stamp(data: bytes) -> int:
        # 4-byte encapsulation header (byte 1 odd: little endian), then int32 sec, uint32 nanosec.
        sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
        return sec * NS_PER_S + nanosec

    return stamp


def iter_messages(path: str | os.PathLike,
                  topics: list[str] | None = None) -> Iterator[tuple[str, int, object]]:
    """Stream a bag: (topic, t_ns, msg) one at a time, deserialised with rclpy, storage file by storage
    file (the recorder's splits are consecutive in time, so this is log-time order), each file in its
    own order. Memory stays bounded by one message, however long the bag."""
    from rclpy.serialization import deserialize_message

    with Reader(Path(path)) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:
            return
        classes = {c.id: get_message_class(c.msgtype) for c in conns}
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, t_ns, deserialize_message(bytes(raw), classes[conn.id])


def split_metadata(path: str | os.PathLike) -> list[tuple[str, str]]:
    """(file, text) of the bag metadata each storage file embeds (mcap: the ``serialized_metadata`` of
    its ``rosbag2`` metadata record, sqlite3: the ``metadata`` table), in the order metadata.yaml lists
    the files; "" for a file without any."""
    out = []
    for name in bag_summary_files(path):
        file = Path(path, name)
        if file.suffix == ".mcap":
            out.append((name, _mcap_metadata(file)))
        else:
            with sqlite3.connect(f"file:{file}?mode=ro", uri=True) as db:
                rows = db.execute("SELECT metadata FROM metadata").fetchall()
            out.append((name, "".join(str(row[0]) for row in rows)))
    return out


def split_metadata_sizes(path: str | os.PathLike) -> list[tuple[str, int]]:
    """(file, bytes) of the metadata each storage file embeds (see ``split_metadata``)."""
    return [(name, len(text.encode())) for name, text in split_metadata(path)]


def _mcap_metadata(file: Path) -> str:
    """The ``rosbag2`` metadata record's ``serialized_metadata`` of an mcap file, found through its
    footer and its summary section's metadata index ("" if it has none)."""

    def string(buf: bytes, at: int) -> tuple[str, int]:
        (n,) = struct.unpack_from("<I", buf, at)
        return buf[at + 4:at + 4 + n].decode(), at + 4 + n

    with open(file, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        f.seek(size - 8 - 29)  # footer record (opcode, u64 length, 20 bytes), then the closing magic
        opcode, _length, summary_start = struct.unpack("<BQQ", f.read(17))
        if opcode != 0x02 or summary_start == 0:
            return ""
        f.seek(summary_start)
        while f.tell() < size - 8 - 29:
            opcode, length = struct.unpack("<BQ", f.read(9))
            content = f.read(length)
            if opcode != 0x0D:  # metadata index: u64 offset, u64 length, string name
                continue
            offset, _size = struct.unpack_from("<QQ", content, 0)
            if string(content, 16)[0] != "rosbag2":
                continue
            f.seek(offset)
            opcode, length = struct.unpack("<BQ", f.read(9))
            record = f.read(length)  # string name, then map<string, string> (u32 byte length first)
            _name, at = string(record, 0)
            (map_len,) = struct.unpack_from("<I", record, at)
            at, stop = at + 4, at + 4 + map_len
            while at < stop:
                key, at = string(record, at)
                value, at = string(record, at)
                if key == "serialized_metadata":
                    return value
            return ""
    return ""


def bag_summary_files(path: str | os.PathLike) -> list[str]:
    """The storage files metadata.yaml lists, in order."""
    meta = yaml.safe_load(Path(path, "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return [str(f) for f in meta["relative_file_paths"]]


def read_bag(path: str | os.PathLike, topics: list[str] | None = None) -> dict[str, list[tuple[int, object]]]:
    """Every message of a bag, deserialised with rclpy, grouped by topic in log-time order.

    Args:
        path: the bag directory (with metadata.yaml).
        topics: restrict to these topics; None reads all.
    Returns:
        {topic: [(t_ns, msg), ...]} with t_ns the log (receive) time in ns; topics recorded without
        messages map to an empty list.
    """
    # Imported here so that bag_summary works without sourcing ROS.
    from rclpy.serialization import deserialize_message

    out: dict[str, list[tuple[int, object]]] = {}
    with Reader(Path(path)) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        classes = {c.id: get_message_class(c.msgtype) for c in conns}
        for conn in conns:
            out.setdefault(conn.topic, [])
        if not conns:
            return out
        for conn, t_ns, raw in reader.messages(connections=conns):
            out[conn.topic].append((t_ns, deserialize_message(bytes(raw), classes[conn.id])))
    for msgs in out.values():
        # Splits are written in time order, but a topic spread over several connections is merged here.
        msgs.sort(key=lambda item: item[0])
    return out


def bag_summary(path: str | os.PathLike) -> dict:
    """What a bag holds, from its metadata (no message is read).

    Returns:
        {"path", "storage" ("mcap" or "sqlite3"), "files" (storage file count), "message_count",
         "start_ns" (None when empty), "duration_s", "topics": {topic: {"type", "hash" (RIHS01), "count"}}}
    """
    meta = yaml.safe_load(Path(path, "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {
        t["topic_metadata"]["name"]: {
            "type": t["topic_metadata"]["type"],
            "hash": t["topic_metadata"].get("type_description_hash", ""),
            "count": t["message_count"],
        }
        for t in meta["topics_with_message_count"]
    }
    count = meta["message_count"]
    return {
        "path": str(path),
        "storage": meta["storage_identifier"],
        "files": len(meta["relative_file_paths"]),
        "message_count": count,
        "start_ns": meta["starting_time"]["nanoseconds_since_epoch"] if count else None,
        "duration_s": meta["duration"]["nanoseconds"] / 1e9,
        "topics": topics,
    }


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time (e.g. ``msg.header.stamp``) in integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
