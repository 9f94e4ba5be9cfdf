"""Validated subscriptions: what every node does with what arrives (DEVELOPERS.md, issues 6 and 10).

An ``Inbox`` takes each message *serialized*, with the gid of the publisher that sent it, and checks it
cheapest first, so one bad message (or a flood of them) costs a bounded amount of work and never the
vehicle:

0. **expected source** (``source_nodes``, e.g. ``odom=/auv_sim``): a message from a publisher of any
   other node is dropped unread, whoever was on the graph first. The publisher's node is looked up on the
   graph by its gid (a gid the graph does not list yet is looked up again at most every
   ``UNKNOWN_REFRESH_S``, its messages dropped until then). It does not stop a node that takes the
   expected name: only SROS2 permissions do;
1. **source** (``single_source``): the first publisher whose message passes every check becomes the
   topic's source; messages from any other publisher are dropped unread while the source is on the
   graph. The source is released when it leaves the graph (after a SIGKILL only when the DDS lease
   expires, 20 s for Fast DDS), or at once when a publisher of a node with the source's name sends
   after the source has been silent for ``source_timeout_s`` (a restarted node). A second publisher
   is reported (``Inputs.status``: an ERROR naming its node) whether or not its messages are dropped.
   ``/clock`` (the stamps' reference under ``use_sim_time``) is always read from its first source;
2. **size**: the serialized size, and for a Path or a MarkerArray the element count read from the CDR
   header (``max_path_poses``, ``max_obstacle_markers``), before anything is deserialized;
3. **stamp**: inside the window [now − ``max_stamp_age_s``, now + ``max_stamp_future_s``] of the node's
   clock (the validated ``/clock`` under ``use_sim_time``, the simulator's own time in the simulator;
   with the system clock only the future bound: producers without a shared clock often stamp in
   another time base) and newer than the last accepted one. A stamp outside the window never becomes
   the reference, and the reference is forgotten once the clock has gone back below it, so a forged
   stamp can hold back real messages for at most ``max_stamp_future_s`` (none with ``single_source``);
4. **content**: the ``conversions`` function (non-finite numbers, frames, quaternions, ...).

A **repeat**, the very bytes of the last accepted message from the same publisher (a lock-step
simulator publishing its step again when no command came: ``lockstep.StepResend``), is neither checked
again nor delivered nor rejected: it is counted (``<name>.repeats``) and ``on_repeat(stamp)`` runs in
the control thread, so a node can answer it again (the tracker's wrench of that step). It carries
nothing new, so whoever sends it changes no state.

A sensor topic (``topics.SENSOR_TOPICS``: odometry) is read by two readers, reliable and best effort,
so it is accepted from a driver that publishes SensorDataQoS (best effort) as from a reliable one (a
reliable reader never matches a best-effort writer). A reliable writer matches both readers: its
messages are taken from the reliable reader and dropped unread from the best-effort one, by publisher
gid and the QoS the graph lists for it (``Inbox.reliable_copies``), so each message is checked once.

A rejected message is dropped with one rate-limited warning per field naming the topic, field and
value, and counted (per field, per topic, as a rate). An accepted one is handed to the node's control
thread (``node_runtime.ControlLoop``), where ``value`` / ``stamp`` change and ``on_value`` runs; the
input thread never touches the node's state. rclpy 7.1 (Jazzy) gives a Python callback no publisher
gid (``MessageInfo`` has none: rclpy#1465), so the take is ``rcl_take_serialized_message`` through
ctypes, which fills ``rmw_message_info_t.publisher_gid``; without it (no librcl found) the Inbox falls
back to rclpy's own take and ``single_source`` can only report, not filter.
"""

from __future__ import annotations

import ctypes
import math
import re
import struct
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass

from rclpy.callback_groups import CallbackGroup
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.waitable import NumberOfEntities, Waitable

from .conversions import MessageRejected, time_to_sec

WARN_PERIOD_S = 5.0  # at most one warning per topic and field in this many seconds
RATE_WINDOW_S = 5  # rejection rates are averaged over this many seconds (steady clock)
MAX_PER_WAKE = 256  # messages one input wake-up takes at most before letting other inputs run
GRAPH_REFRESH_S = 0.5  # a foreign message re-reads the graph at most this often (is the source gone?)
UNKNOWN_REFRESH_S = 0.05  # ... or this often while its publisher is not on the graph yet

#: Serialized size limits [bytes] of fixed-layout messages (frame ids of up to a few hundred
#: characters fit; a real Odometry is ~700 bytes, a WrenchStamped ~90).
FIXED_MAX_BYTES = 8192
#: Per element of a Path (PoseStamped, ~72 bytes) or MarkerArray (Marker, ~300 bytes, an arrow's two
#: points included): the byte limit of those messages is their count limit times this, plus a header.
PER_POSE_MAX_BYTES = 512
PER_MARKER_MAX_BYTES = 2048
HEADER_MAX_BYTES = 4096


@dataclass(frozen=True)
class InboxParams:
    """What every Inbox of a node checks besides the content (node parameters, declared by each node
    without a prefix): the stamp window and the one source per topic. The content's own magnitude
    bounds are ``conversions.InputLimits``."""

    max_stamp_age_s: float = 5.0  # reject stamps older than the node's clock by more [s] (sim time)
    #: reject stamps ahead of the node's clock by more [s]: lock-step odometry t_k may be read before
    #: /clock t_k, and a real-time simulator may run several periods ahead of a loaded node
    max_stamp_future_s: float = 1.0
    single_source: bool = True  # odom, plan, obstacles, cmd_wrench, planner_step: first source only
    #: A publisher of a node with the source's name replaces a source silent this long [s] (a restarted
    #: node): longer than any silence of a live source here (odometry 0.2 s, plans <= N_p T = 2 s),
    #: shorter than a restart takes; without it a SIGKILLed source is only released by the DDS lease.
    source_timeout_s: float = 3.0
    #: inputs whose publisher must be a named node: comma-separated ``input=/node`` pairs, ``input`` as
    #: the input status names it (odom, path, planner_step, obstacles, sonar, goal, wrench, thrust_cmd,
    #: clock, peer_plan.<vehicle>), ``/node`` the publisher's full node name (e.g.
    #: ``odom=/auv_sim,clock=/auv_sim``). A message of any other node is rejected (field ``publisher``),
    #: whoever was first; an entry naming none of the node's inputs stops it at start-up. Empty: any
    #: node (with single_source the first valid one). A node that takes the name is not stopped: SROS2 is.
    source_nodes: str = ""

    def __post_init__(self):
        for name in ("max_stamp_age_s", "max_stamp_future_s", "source_timeout_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0 [s], got {value!r}")
        parse_source_nodes(self.source_nodes)

    def expected_sources(self) -> dict[str, str]:
        """{input name: full name of the node that must publish it} (``source_nodes``)."""
        return parse_source_nodes(self.source_nodes)


_INPUT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.]*")
_NODE_NAME = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")


def parse_source_nodes(text: str) -> dict[str, str]:
    """{input name: publisher's full node name} of a ``source_nodes`` value (:class:`InboxParams`);
    ValueError naming the entry that is not ``input=/node``."""
    if not isinstance(text, str):
        raise ValueError(f"source_nodes must be a string of input=/node pairs, got {text!r}")
    out: dict[str, str] = {}
    for entry in (e.strip() for e in text.split(",")):
        if not entry:
            continue
        name, sep, node = (part.strip() for part in entry.partition("="))
        if not sep or not _INPUT_NAME.fullmatch(name) or not _NODE_NAME.fullmatch(node):
            raise ValueError(f"source_nodes: entry {entry!r} is not input=/node (e.g. odom=/auv_sim)")
        if name in out:
            raise ValueError(f"source_nodes: input {name!r} named twice ({out[name]}, {node})")
        out[name] = node
    return out


def format_source_nodes(sources: dict[str, str]) -> str:
    """The ``source_nodes`` value of {input name: full node name} (:func:`parse_source_nodes`'s inverse)."""
    return ",".join(f"{name}={node}" for name, node in sources.items())


# --- CDR: counts before deserialisation --------------------------------------------------------


def _u32(data: bytes, offset: int) -> int | None:
    """The uint32 at ``offset`` of the CDR payload (after the 4-byte encapsulation header)."""
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1, 6, 7, 10, 11):
        return None  # not plain CDR / XCDR2 (little or big endian): let deserialisation decide
    start = 4 + offset
    if start + 4 > len(data):
        return None
    return struct.unpack_from("<I" if data[1] & 1 else ">I", data, start)[0]


def path_pose_count(data: bytes) -> int | None:
    """len(poses) of a serialized nav_msgs/Path, read from its CDR bytes (None: unreadable)."""
    # header.stamp (sec, nanosec) at 0, header.frame_id (uint32 length incl. NUL, chars) at 8,
    # then poses' sequence length, aligned to 4.
    length = _u32(data, 8)
    if length is None:
        return None
    return _u32(data, (12 + length + 3) & ~3)


def marker_count(data: bytes) -> int | None:
    """len(markers) of a serialized visualization_msgs/MarkerArray (its first field)."""
    return _u32(data, 0)


def _reader_for(msg_type) -> Callable[[bytes], object]:
    """bytes -> message: :mod:`cdr_read`'s reader where there is one for the type (the usual
    deserialization where it cannot read the bytes), else rclpy's deserialization."""
    from nav_msgs.msg import Odometry, Path
    from visualization_msgs.msg import MarkerArray

    from .cdr_read import Unreadable, marker_array, odometry, path

    reader = {MarkerArray: marker_array, Odometry: odometry, Path: path}.get(msg_type)
    if reader is None:
        return lambda data: deserialize_message(data, msg_type)

    def read(data: bytes) -> object:
        try:
            return reader(data)
        except Unreadable:
            return deserialize_message(data, msg_type)

    return read


# --- take with the publisher's gid --------------------------------------------------------------


class _Allocator(ctypes.Structure):
    _fields_ = [("allocate", ctypes.c_void_p), ("deallocate", ctypes.c_void_p),
                ("reallocate", ctypes.c_void_p), ("zero_allocate", ctypes.c_void_p),
                ("state", ctypes.c_void_p)]


class _Uint8Array(ctypes.Structure):  # rcutils_uint8_array_t == rcl_serialized_message_t
    _fields_ = [("buffer", ctypes.POINTER(ctypes.c_uint8)), ("buffer_length", ctypes.c_size_t),
                ("buffer_capacity", ctypes.c_size_t), ("allocator", _Allocator)]


class _Gid(ctypes.Structure):  # rmw_gid_t (RMW_GID_STORAGE_SIZE = 16 since Jazzy)
    _fields_ = [("implementation_identifier", ctypes.c_char_p), ("data", ctypes.c_uint8 * 16)]


class _MessageInfo(ctypes.Structure):  # rmw_message_info_t
    _fields_ = [("source_timestamp", ctypes.c_int64), ("received_timestamp", ctypes.c_int64),
                ("publication_sequence_number", ctypes.c_uint64),
                ("reception_sequence_number", ctypes.c_uint64),
                ("publisher_gid", _Gid), ("from_intra_process", ctypes.c_bool)]


RCL_RET_OK, RCL_RET_SUBSCRIPTION_TAKE_FAILED = 0, 401
_LIBS_LOCK = threading.Lock()
_LIBS: tuple | None = None
_LIBS_ERROR = ""


def _loaded_library(name: str) -> ctypes.CDLL:
    """The already loaded copy of ``name`` (the one rclpy uses), else whatever the loader finds."""
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                parts = line.rstrip("\n").split(maxsplit=5)
                if len(parts) == 6 and parts[5].endswith("/" + name):
                    return ctypes.CDLL(parts[5])
    except OSError:
        pass
    return ctypes.CDLL(name)


def _rcl_libs() -> tuple | None:
    """(librcl, librcutils, default allocator) with the signatures set, or None (then why: _LIBS_ERROR)."""
    global _LIBS, _LIBS_ERROR
    with _LIBS_LOCK:
        if _LIBS is None and not _LIBS_ERROR:
            try:
                rcl = _loaded_library("librcl.so")
                rcutils = _loaded_library("librcutils.so")
                rcl.rcl_take_serialized_message.argtypes = [
                    ctypes.c_void_p, ctypes.POINTER(_Uint8Array), ctypes.POINTER(_MessageInfo),
                    ctypes.c_void_p]
                rcl.rcl_take_serialized_message.restype = ctypes.c_int
                rcutils.rcutils_get_default_allocator.restype = _Allocator
                rcutils.rcutils_uint8_array_init.argtypes = [
                    ctypes.POINTER(_Uint8Array), ctypes.c_size_t, ctypes.POINTER(_Allocator)]
                rcutils.rcutils_uint8_array_init.restype = ctypes.c_int
                rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_Uint8Array)]
                rcutils.rcutils_uint8_array_fini.restype = ctypes.c_int
                rcutils.rcutils_reset_error.argtypes = []
                rcutils.rcutils_reset_error.restype = None
                _LIBS = (rcl, rcutils, rcutils.rcutils_get_default_allocator())
            except (OSError, AttributeError) as err:
                _LIBS_ERROR = f"{type(err).__name__}: {err}"
        return _LIBS


class _SerializedTake:
    """Takes serialized messages from an rclpy Subscription with their publisher gid."""

    INITIAL_CAPACITY = 4096

    def __init__(self, subscription, max_bytes: int):
        self._sub = subscription
        self._max_bytes = max_bytes
        self._libs = _rcl_libs()
        self._buffer = _Uint8Array()
        self._info = _MessageInfo()
        if self._libs is not None:
            self._init_buffer()

    @property
    def with_gid(self) -> bool:
        return self._libs is not None

    def _init_buffer(self) -> None:
        assert self._libs is not None
        _rcl, rcutils, allocator = self._libs
        if rcutils.rcutils_uint8_array_init(ctypes.byref(self._buffer), self.INITIAL_CAPACITY,
                                            ctypes.byref(allocator)) != RCL_RET_OK:
            rcutils.rcutils_reset_error()
            raise MemoryError("cannot allocate a serialized message buffer")

    def take(self) -> tuple[bytes | None, int, bytes | None] | None:
        """(data or None when larger than max_bytes, size [bytes], publisher gid or None), or None
        when nothing is waiting."""
        if self._libs is None:
            with self._sub.handle:
                taken = self._sub.handle.take_message(self._sub.msg_type, True)
            if taken is None:
                return None
            data = taken[0]
            return (data if len(data) <= self._max_bytes else None), len(data), None
        rcl, rcutils, _allocator = self._libs
        with self._sub.handle:
            ret = rcl.rcl_take_serialized_message(self._sub.handle.pointer, ctypes.byref(self._buffer),
                                                  ctypes.byref(self._info), None)
        if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if ret != RCL_RET_OK:
            rcutils.rcutils_reset_error()
            raise RuntimeError(f"rcl_take_serialized_message failed ({ret})")
        size = int(self._buffer.buffer_length)
        gid = bytes(self._info.publisher_gid.data)
        data = ctypes.string_at(self._buffer.buffer, size) if size <= self._max_bytes else None
        if self._buffer.buffer_capacity > 4 * max(self._max_bytes, self.INITIAL_CAPACITY):
            self.close()  # a huge message grew the buffer: give the memory back
            self._init_buffer()
        return data, size, gid

    def close(self) -> None:
        if self._libs is not None and self._buffer.buffer_capacity:
            self._libs[1].rcutils_uint8_array_fini(ctypes.byref(self._buffer))


class _NeverGroup(CallbackGroup):
    """The group of the rclpy Subscription behind an Inbox: the executor never waits on it or takes
    from it (the Inbox's waitable does both, to get the publisher gid)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class _InboxWaitable(Waitable):
    """Puts one of an Inbox's subscriptions in the executor's wait set and drains it when ready."""

    def __init__(self, drain: Callable[[], None], subscription, group):
        super().__init__(group)
        self._drain = drain
        self._sub = subscription
        self._index: int | None = None
        self._ready = False

    def __enter__(self):
        self._sub.handle.__enter__()
        return self

    def __exit__(self, *exc):
        return self._sub.handle.__exit__(*exc)

    def get_num_entities(self):
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set):
        self._index = wait_set.add_subscription(self._sub.handle)

    def is_ready(self, wait_set):
        if self._index is not None and wait_set.is_ready("subscription", self._index):
            self._ready = True
        return self._ready  # sticky until taken: a wake-up lost to a busy group is retried

    def take_data(self):
        self._ready = False
        return True

    async def execute(self, taken_data):
        self._drain()


# --- the node's clock for stamps ----------------------------------------------------------------


class InputClock:
    """"Now" for the stamp window: ``now()`` [s] and whether stamps are checked for age too.

    - a custom ``now`` (the simulator: its own time): both bounds;
    - ``use_sim_time``: the last ``/clock`` of the clock's source (a single-source Inbox, so a forged
      ``/clock`` cannot move the window), 0 before the first one (as rclpy): both bounds;
    - else the node's (system) clock: the future bound only.
    """

    def __init__(self, node, now: Callable[[], float] | None = None):
        self._node = node
        self._now = now
        self.sim_time = now is None and bool(node.get_parameter("use_sim_time").value)
        self.check_age = now is not None or self.sim_time
        self.latest_clock = 0.0  # validated /clock [s] (use_sim_time)

    def now(self) -> float:
        if self._now is not None:
            return float(self._now())
        if self.sim_time:
            return self.latest_clock
        return self._node.get_clock().now().nanoseconds * 1e-9

    @property
    def description(self) -> str:
        if self._now is not None:
            return "the simulated time"
        return "/clock" if self.sim_time else "the system clock"


def _ros_time_from_inbox(node) -> Callable[[object], None] | None:
    """Under ``use_sim_time`` rclpy's TimeSource subscribes to /clock itself (best effort, from any
    publisher) and sets the node's ROS time (``node.get_clock()``: the stamp of a report made without
    one, ``Inbox.received_at``) from whatever arrives there: a forged /clock moved it, and every /clock
    woke one more thread of every node, in the lock-step step's busiest moment. Here that subscription
    is dropped (``TimeSource.detach_node``) and the node's clock is set (``TimeSource.clock_callback``,
    rclpy's own setter) from what the clock Inbox accepts: its first source only, as for every stamp.
    Returns that setter, or None where the node has no rclpy TimeSource (then nothing changes)."""
    from rclpy.time_source import TimeSource

    source = getattr(node, "_time_source", None)  # rclpy's Node keeps it there (no public accessor)
    if not isinstance(source, TimeSource):
        return None
    source.detach_node()  # drops its /clock subscription; the node's clock stays on ROS time
    return source.clock_callback


# --- the inboxes of one node --------------------------------------------------------------------


#: (sequence field, parameter naming its limit, CDR reader of its length, limit)
CountLimit = tuple[str, str, Callable[[bytes], "int | None"], int]


def _header_stamp(msg):
    return msg.header.stamp


class Inputs:
    """Every Inbox of one node: the limits, the clock, the graph view and the reports.

    ``inbox(...)`` makes an Inbox; ``values()`` are the per-topic keys of the node's own diagnostic
    status (``<name>_rejected``, ``<name>_rejected_per_s``); ``status()`` the detailed input status
    (level ERROR while a watched topic has a second publisher); ``check_graph()`` (call about once a
    second, from a timer) re-reads the publishers of the watched topics.
    """

    def __init__(self, node, limits: InboxParams, loop, group, now: Callable[[], float] | None = None):
        self.node = node
        self.limits = limits
        self.loop = loop
        self.group = group
        self.clock = InputClock(node, now)
        self.inboxes: list[Inbox] = []
        self._graph_lock = threading.Lock()
        self._expected = limits.expected_sources()
        self.clock_in: Inbox | None = None
        if self.clock.sim_time:
            from rosgraph_msgs.msg import Clock

            from . import topics

            # /clock is the reference of every other stamp: always from its first source only, whatever
            # single_source says of the control topics (a forged clock would make every real stamp
            # look too old or too new).
            self.clock_in = self.inbox(Clock, topics.CLOCK, lambda m: m, topics.CLOCK_INPUT_QOS,
                                       name="clock", stamp_of=None, on_value=self._on_clock,
                                       deliver=False, single_source=True)
        # The node's own ROS time follows the same validated /clock (see _ros_time_from_inbox).
        self._set_ros_time = _ros_time_from_inbox(node) if self.clock.sim_time else None

    def _on_clock(self, msg) -> None:
        self.clock.latest_clock = time_to_sec(msg.clock)
        if self._set_ros_time is not None:
            self._set_ros_time(msg)

    def inbox(self, msg_type, topic: str, convert: Callable, qos, *, name: str,
              on_value: Callable | None = None, stamp_of: Callable | None = _header_stamp,
              single_source: bool | None = None, ordered: bool = True, unstamped_ok: bool = False,
              require_stamp: bool = False, count: CountLimit | None = None,
              max_bytes: int = FIXED_MAX_BYTES, keep: int = 1, deliver: bool = True,
              on_repeat: Callable[[float | None], None] | None = None) -> Inbox:
        """An Inbox on ``topic``, its values named ``name`` in the diagnostics.

        ``convert``: message -> value (raises MessageRejected); ``on_value(value)`` runs in the control
        thread (``deliver=False``: at once, in the input thread); ``stamp_of``: message -> its stamp
        (None: not stamped); ``single_source``: None = the node's ``single_source`` parameter, False =
        any publisher (the topic is not watched either); ``ordered``: each stamp newer than the last;
        ``unstamped_ok``: a zero stamp skips the window and the order; ``require_stamp``: a message
        without one is rejected; ``count``: (field, parameter, CDR reader, limit) of a sequence checked
        before deserialisation; ``max_bytes``: serialized size limit; ``keep``: accepted values of this
        topic that may wait for the control thread (1: only the newest); ``on_repeat(stamp)``: runs in
        the control thread for a repeat of the last accepted message (see the module doc)."""
        from . import topics

        expected = self._expected.get(name)
        box = Inbox(self, msg_type, topic, convert, qos, name=name, on_value=on_value, stamp_of=stamp_of,
                    single_source=self.limits.single_source if single_source is None else single_source,
                    watched=single_source is not False or expected is not None, ordered=ordered,
                    unstamped_ok=unstamped_ok, require_stamp=require_stamp, count=count,
                    max_bytes=max_bytes, keep=keep, deliver=deliver,
                    best_effort_too=topic in topics.SENSOR_TOPICS, on_repeat=on_repeat,
                    expected_node=expected)
        self.inboxes.append(box)
        return box

    def verify_sources(self) -> None:
        """Refuse a ``source_nodes`` entry that names none of this node's inputs (ValueError naming the
        parameter): a misspelt one would leave its input open to every node. Call once every Inbox of
        the node is made."""
        names = {box.name for box in self.inboxes}
        unknown = sorted(set(self._expected) - names)
        if unknown:
            raise ValueError(f"parameter source_nodes: no input named {', '.join(unknown)} on this node "
                             f"(its inputs: {', '.join(sorted(names))})")

    # -- graph -----------------------------------------------------------------------------------

    def publishers(self, topic: str) -> list[tuple[bytes, str]]:
        """(gid, node's full name) of every publisher on the resolved ``topic``."""
        with self._graph_lock:
            infos = self.node.get_publishers_info_by_topic(topic)
        out = []
        for info in infos:
            # An endpoint discovered before its node's name ("_NODE_NAME_UNKNOWN_"): named "" for now.
            unknown = info.node_name.startswith("_NODE_") or info.node_namespace.startswith("_NODE_")
            ns = info.node_namespace.rstrip("/")
            out.append((bytes(info.endpoint_gid), "" if unknown else f"{ns}/{info.node_name}"))
        return out

    def best_effort_publishers(self, topic: str) -> dict[bytes, bool]:
        """gid -> whether that publisher on the resolved ``topic`` offers best effort only."""
        with self._graph_lock:
            infos = self.node.get_publishers_info_by_topic(topic)
        return {bytes(info.endpoint_gid): info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                for info in infos}

    def check_graph(self) -> None:
        for box in self.inboxes:
            if box.watched:
                box.refresh_publishers()

    # -- reports ---------------------------------------------------------------------------------

    def values(self) -> dict:
        """Per topic: ``<name>_rejected`` (count) and ``<name>_rejected_per_s`` (recent rate)."""
        out: dict = {}
        for box in self.inboxes:
            if box.name == "clock":
                continue
            out[f"{box.name}_rejected"] = box.rejected
            out[f"{box.name}_rejected_per_s"] = box.rejection_rate()
        return out

    def conflicts(self) -> list[str]:
        """One line per watched topic with more than one publisher, naming them."""
        return [line for box in self.inboxes if (line := box.conflict())]

    def status(self) -> tuple[int, str, dict]:
        """(level, message, values) of the node's input status: ERROR while a watched topic has a
        second publisher (the message names them), WARN while messages are being rejected."""
        from . import diagnostics as diag

        values: dict = {"clock": self.clock.description, "stamp_window_s":
                        f"-{self.limits.max_stamp_age_s if self.clock.check_age else math.inf:g}"
                        f"/+{self.limits.max_stamp_future_s:g}",
                        "single_source": self.limits.single_source,
                        "source_nodes": self.limits.source_nodes,
                        "publisher_gid": _rcl_libs() is not None}
        rejecting = []
        for box in self.inboxes:
            values.update(box.report())
            if box.rejection_rate() > 0.0:
                rejecting.append(f"{box.resolved} {box.rejection_rate():.3g}/s")
        conflicts = self.conflicts()
        if conflicts:
            return diag.ERROR, "; ".join(conflicts), values
        if rejecting:
            return diag.WARN, "rejecting input: " + ", ".join(rejecting), values
        return diag.OK, "inputs ok", values

    def close(self) -> None:
        for box in self.inboxes:
            box.close()


class Inbox:
    """A subscription that only ever hands out validated values (see the module docstring).

    Node-side (control thread, after delivery): ``value``, ``stamp`` (header stamp [s] of the last
    delivered message), ``received_at`` (node clock [s]), ``received_wall`` (steady clock [s]).
    Input-side (any thread): ``arrival_wall`` (steady time of the last accepted message), ``accepted``,
    ``rejected``, ``rejections`` (field -> count), ``foreign`` (messages of a non-source publisher),
    ``source_name``.
    """

    def __init__(self, inputs: Inputs, msg_type, topic: str, convert: Callable, qos, *, name: str,
                 on_value: Callable | None, stamp_of: Callable | None, single_source: bool, watched: bool,
                 ordered: bool, unstamped_ok: bool, require_stamp: bool,
                 count: CountLimit | None, max_bytes: int,
                 keep: int, deliver: bool, best_effort_too: bool = False,
                 on_repeat: Callable[[float | None], None] | None = None, expected_node: str | None = None):
        self._inputs = inputs
        self._node = inputs.node
        self.msg_type = msg_type
        self.topic = topic
        self.resolved = self._node.resolve_topic_name(topic)
        self.name = name
        self._convert = convert
        self._on_value = on_value
        self._on_repeat = on_repeat
        self._stamp_of = stamp_of
        self.single_source = single_source
        #: the full name of the node this input must come from (``source_nodes``), None: any
        self.expected_node = expected_node
        self._expected_gids: set[bytes] = set()  # publishers seen on the graph as that node's
        self.watched = watched
        self._ordered = ordered
        self._unstamped_ok = unstamped_ok
        self._require_stamp = require_stamp
        self._count = count  # (field, parameter name, CDR reader, limit)
        self._keep = keep
        self._deliver_in_control = deliver and inputs.loop is not None
        self._lock = threading.Lock()
        # node side
        self.value = None
        self.stamp: float | None = None
        self.received_at: float | None = None
        self.received_wall: float | None = None
        # input side
        self.arrival_wall: float | None = None
        self.accepted = 0
        self.received = 0
        self.repeats = 0  # the last accepted message again, from its publisher (module doc)
        self._last: tuple[bytes, bytes | None] | None = None  # (bytes, gid) of the last accepted one
        self.rejections: Counter = Counter()
        self._rejected_total = 0
        self._buckets: deque = deque(maxlen=int(RATE_WINDOW_S) + 2)  # [second, rejections]
        self._reference: float | None = None  # stamp of the last accepted message [s]
        self._warned_at: dict[str, float] = {}
        self._source: bytes | None = None
        self._source_listed = False  # the graph has listed the source (so its absence means it left)
        self.source_name = ""
        self.foreign = 0
        self._publishers: list[tuple[bytes, str]] = []
        self._graph_read_at = -math.inf
        self._reported_conflict = ""
        self.subscription = self._node.create_subscription(msg_type, topic, self._never_called, qos,
                                                           callback_group=_NeverGroup())
        self._take = _SerializedTake(self.subscription, max_bytes)
        if expected_node is not None and not self._take.with_gid:
            raise ValueError(f"parameter source_nodes: {name}={expected_node} cannot be enforced on "
                             f"{self.resolved}: no publisher gid ({_LIBS_ERROR})")
        self._read = _reader_for(msg_type)
        self._waitable = _InboxWaitable(self.drain, self.subscription, inputs.group)
        self._node.add_waitable(self._waitable)
        #: messages of reliable publishers that also reached the best-effort reader (dropped unread)
        self.reliable_copies = 0
        self._best_effort: dict[bytes, bool] = {}  # gid -> offers best effort only (graph, cached)
        self._best_effort_read_at = -math.inf
        self._be_take: _SerializedTake | None = None
        if best_effort_too:
            if not self._take.with_gid:
                # Without gids a reliable writer's messages would arrive twice: read it reliably only.
                self._node.get_logger().warning(
                    f"{self.resolved}: no publisher gid ({_LIBS_ERROR}); best-effort publishers are not read")
            else:
                base = qos if isinstance(qos, QoSProfile) else QoSProfile(depth=int(qos))
                be_qos = QoSProfile(history=base.history, depth=base.depth, durability=base.durability,
                                    reliability=ReliabilityPolicy.BEST_EFFORT)
                self.be_subscription = self._node.create_subscription(
                    msg_type, topic, self._never_called, be_qos, callback_group=_NeverGroup())
                self._be_take = _SerializedTake(self.be_subscription, max_bytes)
                self._node.add_waitable(_InboxWaitable(self._drain_best_effort, self.be_subscription,
                                                       inputs.group))

    @staticmethod
    def _never_called(_msg):  # the executor never takes from the subscription (its group never runs)
        raise AssertionError("Inbox subscriptions are taken by their waitable")

    # -- counters --------------------------------------------------------------------------------

    @property
    def rejected(self) -> int:
        return self._rejected_total

    def rejection_rate(self) -> float:
        """Rejections per second over the last RATE_WINDOW_S [1/s] (steady clock, 1 s buckets)."""
        now = int(time.monotonic())
        with self._lock:
            recent = sum(n for second, n in self._buckets if second > now - RATE_WINDOW_S)
        return recent / RATE_WINDOW_S

    def report(self) -> dict:
        """This topic's lines of the input status (``<name>.accepted``, ``.rejected``, ...)."""
        with self._lock:
            fields = ",".join(f"{k}={v}" for k, v in self.rejections.most_common(4))
            publishers = list(self._publishers)
        names = [f"{n or '<unnamed>'}{'*' if gid == self._source else ''}" for gid, n in publishers]
        out = {f"{self.name}.accepted": self.accepted, f"{self.name}.repeats": self.repeats,
               f"{self.name}.rejected": self.rejected,
               f"{self.name}.rejected_per_s": self.rejection_rate(), f"{self.name}.rejected_by": fields}
        if self.watched:
            out[f"{self.name}.publishers"] = ",".join(names)  # * marks the source
            out[f"{self.name}.source"] = self.source_name
            out[f"{self.name}.foreign"] = self.foreign
        if self.expected_node is not None:
            out[f"{self.name}.expected_source"] = self.expected_node
        if self._be_take is not None:
            out[f"{self.name}.reliable_copies"] = self.reliable_copies  # dropped unread, see module doc
        return out

    def conflict(self) -> str:
        """"second publisher on /odom: ...", or a publisher of another node than the expected one
        (source_nodes), while this watched topic has one; else ""."""
        with self._lock:
            publishers = list(self._publishers)
        if not self.watched:
            return ""
        if self.expected_node is not None:
            others = [n or "<unnamed>" for _, n in publishers if n != self.expected_node]
            if others:
                return (f"publisher on {self.resolved} other than its expected source {self.expected_node}: "
                        f"{', '.join(others)} (ignored: source_nodes)")
        if len(publishers) < 2:
            return ""
        names = f"{len(publishers)} publishers on {self.resolved}: " + ", ".join(
            n or "<unnamed>" for _, n in publishers)
        if not self.single_source:
            return f"{names} (all read: single_source is off)"
        if self._source is None:
            return f"{names} (no source yet)"
        others = [n or "<unnamed>" for gid, n in publishers if gid != self._source]
        return (f"second publisher on {self.resolved}: {', '.join(others)} (ignored: single_source; "
                f"source {self.source_name or '?'})")

    # -- graph -----------------------------------------------------------------------------------

    def refresh_publishers(self) -> None:
        """Re-read this topic's publishers; release a source that has left the graph; log a new
        second publisher at ERROR once."""
        publishers = self._inputs.publishers(self.resolved)
        with self._lock:
            self._publishers = publishers
            self._graph_read_at = time.monotonic()
        source = self._source
        if source is not None:
            if any(gid == source for gid, _ in publishers):
                self._source_listed = True
                if self.source_name.startswith("<"):  # its node's name is known now
                    self.source_name = self._publisher_name(source) or self.source_name
            elif self._source_listed:  # listed before, gone now (not: not listed yet)
                self._node.get_logger().warning(f"source of {self.resolved} ({self.source_name}) has left "
                                                "the graph: the next valid message chooses a new one")
                self._source, self.source_name, self._source_listed = None, "", False
        conflict = self.conflict()
        if "<unnamed>" in conflict:
            return  # logged once its node's name is known (moments later)
        if conflict and conflict != self._reported_conflict:
            self._node.get_logger().error(conflict)
        self._reported_conflict = conflict

    def _publisher_name(self, gid: bytes) -> str:
        with self._lock:
            for g, name in self._publishers:
                if g == gid:
                    return name
        return ""

    def _check_expected(self, gid: bytes) -> None:
        """Raise MessageRejected for a message of a publisher the graph does not list as one of the
        expected node's (``source_nodes``)."""
        if gid in self._expected_gids:
            return
        name = self._publisher_name(gid)
        if not name and time.monotonic() - self._graph_read_at >= UNKNOWN_REFRESH_S:
            self.refresh_publishers()  # who is this?
            name = self._publisher_name(gid)
        if name == self.expected_node:
            self._expected_gids.add(gid)
            return
        self.foreign += 1
        raise MessageRejected("publisher", name or f"<publisher {gid.hex()}, not on the graph yet>",
                              f"not {self.expected_node}, the expected source of this input (source_nodes)")

    def _check_source(self, gid: bytes) -> None:
        """Raise MessageRejected for a message of a publisher that is not this topic's source (unless
        the source has left the graph, or is silent and this is a restart of its node)."""
        if self._source is None or gid == self._source:
            return
        now = time.monotonic()
        name = self._publisher_name(gid)
        if now - self._graph_read_at >= (GRAPH_REFRESH_S if name else UNKNOWN_REFRESH_S):
            self.refresh_publishers()  # is the source gone, and who is this?
            if self._source is None:
                return
            name = self._publisher_name(gid)
        silent = now - self.arrival_wall if self.arrival_wall is not None else math.inf
        if name and name == self.source_name and silent >= self._inputs.limits.source_timeout_s:
            self._node.get_logger().warning(
                f"source of {self.resolved} ({self.source_name}) silent for {silent:.1f} s and a new "
                f"publisher of a node of that name: taking it as the source (a restarted node)")
            self._source, self.source_name, self._source_listed = None, "", False
            return
        self.foreign += 1
        raise MessageRejected("publisher", name or f"<publisher {gid.hex()}>",
                              f"not the source of this topic ({self.source_name}); single_source is on")

    # -- one message -----------------------------------------------------------------------------

    def drain(self) -> None:
        """Take and handle what is waiting (at most MAX_PER_WAKE messages; the rest on the next wake)."""
        self._drain(self._take, self.handle)

    def _drain_best_effort(self) -> None:
        assert self._be_take is not None
        self._drain(self._be_take, self._handle_best_effort)

    def _drain(self, take: _SerializedTake,
               handle: Callable[[bytes | None, int, bytes | None], None]) -> None:
        for _ in range(MAX_PER_WAKE):
            try:
                taken = take.take()
            except (RuntimeError, MemoryError) as err:
                self._reject(MessageRejected("<take>", type(err).__name__, str(err)))
                return
            if taken is None:
                return
            handle(*taken)

    def _handle_best_effort(self, data: bytes | None, size: int, gid: bytes | None) -> None:
        """The best-effort reader: hand on what best-effort publishers sent; drop, unread, the copies
        of what reliable ones sent (those are taken from the reliable reader)."""
        if gid is not None and self._offers_best_effort_only(gid):
            self.handle(data, size, gid)
        else:
            self.reliable_copies += 1

    def _offers_best_effort_only(self, gid: bytes) -> bool:
        known = self._best_effort.get(gid)
        if known is None and time.monotonic() - self._best_effort_read_at >= UNKNOWN_REFRESH_S:
            self._best_effort = self._inputs.best_effort_publishers(self.resolved)
            self._best_effort_read_at = time.monotonic()
            known = self._best_effort.get(gid)
        # Not listed yet (its discovery is moments behind its first message): not read until it is.
        return bool(known)

    def handle(self, data: bytes | None, size: int, gid: bytes | None) -> None:
        """Check one serialized message (``data`` None: larger than the byte limit) from ``gid``."""
        self.received += 1
        try:
            if gid is not None:
                if self.expected_node is not None:
                    self._check_expected(gid)
                if self.single_source:
                    self._check_source(gid)
            if data is None:
                raise MessageRejected("<message>", f"{size} bytes", "larger than this topic's size limit")
            if self._last is not None and self._last == (data, gid):
                self._repeat()
                return
            if self._count is not None:
                field, parameter, reader, limit = self._count
                n = reader(data)
                if n is not None and n > limit:
                    raise MessageRejected(field, f"{n} elements",
                                          f"more than {limit} (parameter {parameter})")
            msg = self._read(data)
            if self._count is not None and len(getattr(msg, self._count[0])) > self._count[3]:
                field, parameter, _reader, limit = self._count
                raise MessageRejected(field, f"{len(getattr(msg, field))} elements",
                                      f"more than {limit} (parameter {parameter})")
            stamp = self._check_stamp(msg)
            value = self._convert(msg)
        except MessageRejected as err:
            self._reject(err)
            return
        except Exception as err:  # a malformed message must never take the node down: count it
            self._reject(MessageRejected("<message>", type(err).__name__, str(err)))
            return
        self._last = (data, gid)
        self._accept(value, stamp, gid)

    def _repeat(self) -> None:
        self.repeats += 1
        if self._on_repeat is None:
            return
        if self._inputs.loop is not None:
            self._inputs.loop.post((self, "repeat"), self._on_repeat, self._reference)
        else:
            self._on_repeat(self._reference)

    def _check_stamp(self, msg) -> float | None:
        raw = self._stamp_of(msg) if self._stamp_of is not None else None
        if raw is None:
            if self._require_stamp:
                raise MessageRejected("header.stamp", None, "no stamp (an obstacle array must start with "
                                      "a stamped marker, e.g. DELETEALL)")
            return None
        stamp = time_to_sec(raw)
        if stamp == 0.0 and self._unstamped_ok:
            return None  # unstamped (e.g. a goal from a tool): no window, no order
        clock, limits = self._inputs.clock, self._inputs.limits
        now = clock.now()
        if self._reference is not None and self._reference > now + limits.max_stamp_future_s:
            self._reference = None  # the clock went back below it (a restarted simulation)
        ahead = stamp - now
        if ahead > limits.max_stamp_future_s:
            raise MessageRejected("header.stamp", stamp,
                                  f"{ahead:.6g} s in the future of {clock.description} "
                                  f"({now:.6f}; max_stamp_future_s {limits.max_stamp_future_s:g})")
        if clock.check_age and -ahead > limits.max_stamp_age_s:
            raise MessageRejected("header.stamp", stamp, f"{-ahead:.6g} s older than {clock.description} "
                                  f"({now:.6f}; max_stamp_age_s {limits.max_stamp_age_s:g})")
        if self._ordered and self._reference is not None and stamp <= self._reference:
            word = "duplicated" if stamp == self._reference else "going backwards"
            raise MessageRejected("header.stamp", stamp, f"stamp {word} (last good {self._reference:.9f})")
        return stamp

    def _accept(self, value, stamp: float | None, gid: bytes | None) -> None:
        new_source = gid if self.single_source and gid is not None and self._source is None else None
        if new_source is not None:
            self._source, self._source_listed = new_source, False
            self.source_name = self._publisher_name(new_source) or f"<publisher {new_source.hex()}>"
        if stamp is not None:
            self._reference = stamp
        arrival = time.monotonic()
        self.arrival_wall = arrival
        self.accepted += 1
        # A new source is named (a graph read) and announced once the control loop pauses, after its
        # message is handed on: the first message of a topic is a step's input, and rclpy's logger
        # costs 0.4 ms a line, 1.3 ms on a first call from a module (it reads the caller's source to find
        # its line), which on step 0 of a lock-step mission came before the planner's odometry.
        if self._deliver_in_control:
            self._inputs.loop.post(self, self._deliver, value, stamp, arrival, keep=self._keep, inline=True)
        else:
            self._deliver(value, stamp, arrival)
        if new_source is not None:
            if self._inputs.loop is not None:
                self._inputs.loop.post_idle((self, "source"), self._announce_source, new_source)
            else:
                self._announce_source(new_source)

    def _announce_source(self, gid: bytes) -> None:
        """Name the source ``gid`` from the graph if it is still a placeholder, and log it."""
        if self._source != gid:
            return  # released or replaced since
        if self.source_name.startswith("<"):
            self.refresh_publishers()  # names it once the graph lists its node
        if self.watched:
            self._node.get_logger().info(f"source of {self.resolved}: {self.source_name}")

    def _deliver(self, value, stamp: float | None, arrival: float) -> None:
        self.value = value
        if stamp is not None:
            self.stamp = stamp
        self.received_at = self._node.get_clock().now().nanoseconds * 1e-9
        self.received_wall = arrival
        if self._on_value is not None:
            self._on_value(value)

    def _reject(self, err: MessageRejected) -> None:
        second = int(time.monotonic())
        with self._lock:
            self.rejections[err.field] += 1
            self._rejected_total += 1
            count = self.rejections[err.field]
            if self._buckets and self._buckets[-1][0] == second:
                self._buckets[-1][1] += 1
            else:
                self._buckets.append([second, 1])
        # Rate-limited per field (rclpy's own throttle is per call site, so one bad field would
        # hide every other): the first of each field at once, then at most one per WARN_PERIOD_S.
        now = time.monotonic()
        if now - self._warned_at.get(err.field, -math.inf) >= WARN_PERIOD_S:
            self._warned_at[err.field] = now
            self._node.get_logger().warning(
                f"rejected message on {self.resolved}: {err} ({count} so far for this field)"
            )

    def reset_stamp(self) -> None:
        """Forget the last stamp (e.g. when sim time restarts) so the next message is accepted."""
        self._reference = None
        self._last = None

    def close(self) -> None:
        self._take.close()
        if self._be_take is not None:
            self._be_take.close()
