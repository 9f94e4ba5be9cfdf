"""diagnostic_msgs helpers: every node reports its state on /diagnostics, the ROS convention.

Status names come in two forms, both parsed by :func:`status_owner`:

- legacy (what the nodes publish today): ``/<ns>/<node>`` for the node's own status and
  ``/<ns>/<node>/inputs`` for its inputs;
- ``node: task`` (diagnostic_updater's style, :func:`status_name`): ``<ns>/<node>: <task>``, the node's
  fully qualified name without the leading "/" (unique across vehicles) and the task, e.g.
  ``falcon/lmpc_tracker: tracking``, ``falcon/lmpc_tracker: inputs``.

``hardware_id`` names the vehicle (:func:`hardware_id`: the ``hardware_id`` parameter, else the
namespace, else ``auv-mpc`` as today), and :class:`DiagnosticsRate` bounds how often a node publishes
(``DiagnosticsParams.period``): at most once per period, at once when the level changes.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from auv_core.validation import require_non_negative

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)


def _text(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


#: The hardware_id of every status today, and of a node with no namespace and no hardware_id parameter.
DEFAULT_HARDWARE_ID = "auv-mpc"
#: The legacy name's suffix of a node's input status.
INPUTS_TASK = "inputs"


def status_name(node, task: str) -> str:
    """``<ns>/<node>: <task>`` for the rclpy ``node`` (its fully qualified name without the leading
    "/"), diagnostic_updater's ``node: task`` style."""
    if not task or ": " in task:
        raise ValueError(f"diagnostics task must be non-empty without ': ', got {task!r}")
    return f"{node.get_fully_qualified_name().lstrip('/')}: {task}"


def status_owner(name: str) -> tuple[str, str]:
    """(node, task) of a status name in either form: ``falcon/lmpc_tracker: inputs`` and the legacy
    ``/falcon/lmpc_tracker/inputs`` both give ("falcon/lmpc_tracker", "inputs"); the legacy node status
    ``/falcon/lmpc_tracker`` gives ("falcon/lmpc_tracker", ""). The node is its fully qualified name
    without the leading "/"."""
    node, sep, task = name.partition(": ")
    if sep:
        return node.strip().lstrip("/"), task.strip()
    bare = name.lstrip("/")
    if bare.endswith(f"/{INPUTS_TASK}"):
        return bare[: -len(INPUTS_TASK) - 1], INPUTS_TASK
    return bare, ""


def status_namespace(name: str) -> str:
    """The namespace of the node a status name belongs to (``/falcon``; "" for the root)."""
    node = status_owner(name)[0]
    head = node.rpartition("/")[0]
    return f"/{head}" if head else ""


def hardware_id(node, configured: str = "") -> str:
    """The vehicle a node's statuses are about: ``configured`` (the ``hardware_id`` parameter) if set,
    else the node's namespace without the leading "/" (``falcon``), else :data:`DEFAULT_HARDWARE_ID`."""
    if configured:
        return configured
    return node.get_namespace().strip("/") or DEFAULT_HARDWARE_ID


#: Longest diagnostics period [s].
MAX_DIAGNOSTICS_PERIOD_S = 3600.0


@dataclass(frozen=True)
class DiagnosticsParams:
    """Diagnostics settings (ROS parameters ``diagnostics.*``).

    - ``hardware_id``: the vehicle named in every status ("" = the namespace, else ``auv-mpc``).
    - ``period`` [s]: a node publishes its statuses at most once per period (≤ 3600 s), and at once
      when a status's level changes; 0 = every step.
    - ``naming``: ``"legacy"`` (``/<ns>/<node>``, ``/<ns>/<node>/inputs``, today's) or ``"task"``
      (``<ns>/<node>: <task>``).
    """

    hardware_id: str = ""
    period: float = 1.0
    naming: str = "legacy"

    def __post_init__(self) -> None:
        if not isinstance(self.hardware_id, str) or len(self.hardware_id) > 256:
            raise ValueError(f"DiagnosticsParams.hardware_id must be a string of at most 256 characters, "
                             f"got {self.hardware_id!r}")
        object.__setattr__(self, "period", require_non_negative(
            "DiagnosticsParams.period", self.period, maximum=MAX_DIAGNOSTICS_PERIOD_S))
        if self.naming not in ("legacy", "task"):
            raise ValueError(f"DiagnosticsParams.naming must be legacy or task, got {self.naming!r}")


class DiagnosticsRate:
    """At most one publication per ``period`` [s] of the caller's clock, and one at once whenever the
    level changes (a fault is reported when it happens, not up to a period later); period 0: always."""

    def __init__(self, period: float) -> None:
        self.period = require_non_negative("DiagnosticsRate.period", period, maximum=MAX_DIAGNOSTICS_PERIOD_S)
        self._last = -math.inf
        self._level: int | None = None

    def due(self, now: float, level: int) -> bool:
        """Whether to publish at time ``now`` [s] a status of ``level``; if so it counts as published."""
        if self.period > 0.0 and level == self._level and now - self._last < self.period:
            return False
        self._last, self._level = now, level
        return True


def diagnostic_array(node, level: int, message: str, values: dict, stamp=None,
                     part: str = "", task: str = "", hardware: str = DEFAULT_HARDWARE_ID) -> DiagnosticArray:
    """One DiagnosticArray with one status carrying ``values`` as key/values, named in the legacy form
    after ``node`` (``<node>/<part>`` for a part of it, e.g. its inputs), or, with ``task``, in the
    ``node: task`` form (:func:`status_name`); ``hardware`` its hardware_id (:func:`hardware_id`)."""
    name = node.get_fully_qualified_name()
    status = DiagnosticStatus(
        level=level,
        name=status_name(node, task) if task else (f"{name}/{part}" if part else name),
        message=message,
        hardware_id=hardware,
        values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()],
    )
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp if stamp is not None else node.get_clock().now().to_msg()
    return array


def own_status_name(node, task: str, naming: str) -> str:
    """The name of a node's own status: ``<ns>/<node>: <task>`` with ``naming="task"``, else the legacy
    ``<ns>/<node>``."""
    return status_name(node, task) if naming == "task" else node.get_fully_qualified_name()


def own_status(node, level: int, message: str, values: dict, task: str, naming: str,
               hardware: str = DEFAULT_HARDWARE_ID, stamp=None) -> DiagnosticArray:
    """A node's own status (named by :func:`own_status_name`)."""
    return diagnostic_array(node, level, message, values, stamp=stamp, task=task if naming == "task" else "",
                            hardware=hardware)


_U32 = struct.Struct("<I").pack
_STAMP = struct.Struct("<iI").pack
_PAD = (b"", b"\0", b"\0\0", b"\0\0\0")


def _cdr_string(text: str) -> bytes:
    """A CDR string without its alignment: uint32 length (with the NUL), UTF-8 bytes, NUL. Cut at an
    embedded NUL, as rclpy's conversion (a C string) does."""
    data = text.encode("utf-8")
    if b"\0" in data:
        data = data.split(b"\0", 1)[0]
    return _U32(len(data) + 1) + data + b"\0"


def _aligned(piece: bytes) -> bytes:
    """``piece`` (starting 4-aligned) padded to a multiple of 4 bytes: the next string's alignment."""
    return piece + _PAD[-len(piece) & 3]


#: Value types whose encoding is kept between steps (compared by value and type; anything else, e.g. a
#: numpy scalar, is encoded afresh every time).
_KEPT_TYPES = frozenset((str, int, float, bool))


class OwnStatusWire:
    """A node's own status as the bytes of the one-status DiagnosticArray :func:`own_status` builds
    (CDR little-endian; publishers take bytes as they are), for the per-step status. Every string of a
    status starts 4-aligned, so each key/value pair is one padded piece: encoded once per key and
    kept while its value stays the same (counters, modes, flags); a step encodes only the values that
    changed (~4x cheaper than building and serializing the message). A subscriber gets the same
    message field for field (``test/msgs/test_diagnostics_wire.py``); the alignment padding is zeros."""

    def __init__(self, node, task: str, naming: str, hardware: str = DEFAULT_HARDWARE_ID) -> None:
        self._node = node
        # the array header's frame_id ("") and the status count (1): fixed, payload bytes 8..20
        self._head = _cdr_string("") + _PAD[3] + _U32(1)
        # the name starts at payload byte 24 (after the level octet and its padding): aligned
        self._name = _aligned(_cdr_string(own_status_name(node, task, naming)))
        self._hardware = _aligned(_cdr_string(hardware))
        self._messages: dict[str, bytes] = {}
        self._pairs: dict[str, tuple[object, bytes, int]] = {}

    def _pair(self, key: str, value) -> tuple[object, bytes, int]:
        """(value, the pair's padded piece, its padding)."""
        piece = _aligned(_cdr_string(key)) + _cdr_string(_text(value))
        pad = -len(piece) & 3
        pair = (value, piece + _PAD[pad], pad)
        if value.__class__ in _KEPT_TYPES:
            self._pairs[key] = pair
        return pair

    def serialized(self, level: int, message: str, values: dict, stamp=None) -> bytes:
        """The status at ``stamp`` (builtin_interfaces/Time; None: the node's clock now)."""
        if stamp is None:
            stamp = self._node.get_clock().now().to_msg()
        octet = level if isinstance(level, bytes) else bytes((level,))  # DiagnosticStatus levels are bytes
        if len(octet) != 1:
            raise ValueError(f"diagnostics level must be one byte, got {level!r}")
        text = self._messages.get(message)
        if text is None:
            text = _aligned(_cdr_string(message))
            if len(self._messages) < 64:  # messages are a few fixed texts; an odd one is not kept
                self._messages[message] = text
        parts = [b"\0\1\0\0", _STAMP(stamp.sec, stamp.nanosec), self._head, octet, _PAD[3], self._name,
                 text, self._hardware, _U32(len(values))]
        pairs = self._pairs
        pad = 0
        for key, value in values.items():
            pair = pairs.get(key)
            # kept while equal and of the same type (True == 1 == 1.0 would print differently)
            if pair is None or pair[0] != value or pair[0].__class__ is not value.__class__:
                pair = self._pair(key, value)
            parts.append(pair[1])
            pad = pair[2]
        data = b"".join(parts)
        # the last string is not followed by padding (nothing follows it)
        return data[: len(data) - pad] if pad else data


def input_status(node, inputs, naming: str = "legacy",
                 hardware: str = DEFAULT_HARDWARE_ID) -> DiagnosticArray:
    """The node's input status (``<node>/inputs``, or ``<node>: inputs`` with ``naming="task"``; see
    ``auv_msgs_py.inbox.Inputs.status``): per topic accepted, rejected (count, rate, by field), its
    publishers and source; ERROR while a control topic has a second publisher, naming it."""
    level, message, values = inputs.status()
    if naming == "task":
        return diagnostic_array(node, level, message, values, task=INPUTS_TASK, hardware=hardware)
    return diagnostic_array(node, level, message, values, part=INPUTS_TASK, hardware=hardware)


def publisher(node):
    """The node's /diagnostics publisher (the topic and QoS diagnostic_updater uses)."""
    from . import topics

    return node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
