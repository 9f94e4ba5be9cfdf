"""Per-step messages published as bytes: serialized once by rclpy, numbers patched in place after that.

A lock-step simulator publishes the same messages every step with only their numbers changed (stamps,
positions, velocities), and the planner a Path of the same length on every solve. Building them as
rclpy message objects costs ~50 µs per visualization_msgs/Marker (every nested default built in
Python), and serialising them as much again (a Python property call per field); a Path's PoseStamped
≈ 15 µs both together. Here a message is built and serialized by rclpy **once per layout** (the frames, the
obstacle ids, the covariance: whatever decides the byte offsets), with a distinct sentinel in every
number that changes; the sentinels' byte offsets are found in the CDR, and each later step copies the
bytes and packs its numbers at those offsets. rclpy publishes ``bytes`` as they are (``publish_raw``),
so the wire, a bag and every subscriber see exactly the message the conversion function would build:

- a template is accepted only if every sentinel occurs exactly as often as the fields it marks, each at
  an offset aligned for its type (CDR aligns to the type's size from the payload start), and if
  filling it with the first real values deserializes to a message equal, field for field, to what the
  message built the usual way (``conversions``) deserializes to; otherwise that layout is published
  the usual way (``fallbacks`` counts them), never as wrong bytes. Byte for byte, the messages are
  the same but for CDR's alignment padding, which rclpy's own serialization leaves uninitialised
  (the same message serialized twice differs there; every reader skips it);
- the values are the conversion functions' own: the same ``float()``/``sec_to_time`` of the same
  inputs, and the same refusal of a non-finite outgoing state (``conversions._outgoing_finite``).

Layouts are cached per key (at most :data:`MAX_LAYOUTS`, oldest dropped), so an obstacle appearing or a
dropout of the measured obstacles costs one usual build, not a wrong message.
"""

from __future__ import annotations

import math
import struct
from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence
from types import SimpleNamespace

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message

from auv_core.plan import Plan

from . import conversions as cv
from .frames import DEFAULT_FRAMES, Frames
from .topics import BODY_FRAME, WORLD_FRAME

#: Layouts kept per builder (each a few hundred bytes).
MAX_LAYOUTS = 8
#: CDR's encapsulation header (4 bytes) precedes the payload; alignment counts from the payload.
_ENCAPSULATION = 4
#: Sentinels tried in turn when one happens to occur elsewhere in a template's bytes.
_SEED_DOUBLES = (-7.718281828459045e-301, 3.3306690738754696e-299, -1.2345678901234567e-297)
_SEED_UINTS = (0x5EA1F00D, 0x3B9AC9F0, 0x2C0FFEE5)  # < 1e9: valid as a nanosecond field too


class Template:
    """A serialized message whose numeric fields ``slots`` (name → struct code 'd' float64, 'I'
    uint32, 'i' int32) sit at known offsets: :meth:`fill` gives the bytes with new values."""

    def __init__(self, data: bytes, offsets: dict[str, list[int]], codes: dict[str, str], order: str):
        self._data = data
        self._packers = [(struct.Struct(order + codes[name]).pack_into, tuple(offsets[name]), name)
                         for name in codes]

    def fill(self, values: dict[str, float | int]) -> bytes:
        buf = bytearray(self._data)
        for pack_into, offsets, name in self._packers:
            value = values[name]
            for offset in offsets:
                pack_into(buf, offset, value)
        return bytes(buf)


def _sentinels(codes: dict[str, str], attempt: int) -> dict[str, float | int]:
    """A distinct sentinel per slot (distinct among slots of the same struct code)."""
    out: dict[str, float | int] = {}
    for k, (name, code) in enumerate(codes.items()):
        if code == "d":
            out[name] = _SEED_DOUBLES[attempt % len(_SEED_DOUBLES)] * (1.0 + 0.125 * k)
        else:
            out[name] = (_SEED_UINTS[attempt % len(_SEED_UINTS)] + 7919 * k) % 1_000_000_000
    return out


def make_template(build: Callable[[dict[str, float | int]], object], codes: dict[str, str],
                  counts: dict[str, int]) -> Template | None:
    """The template of the message ``build(values)`` (values by slot name), whose slot ``name`` occurs
    ``counts[name]`` times in the message; None when no set of sentinels can be located unambiguously."""
    for attempt in range(len(_SEED_DOUBLES)):
        marks = _sentinels(codes, attempt)
        data = serialize_message(build(marks))
        if len(data) < _ENCAPSULATION or data[0] != 0 or data[1] not in (0, 1):
            return None  # not plain CDR (big-endian 0x0000, little-endian 0x0001)
        order = "<" if data[1] == 1 else ">"
        offsets: dict[str, list[int]] = {}
        for name, code in codes.items():
            pattern = struct.pack(order + code, marks[name])
            size = len(pattern)
            found, at = [], data.find(pattern)
            while at >= 0:
                found.append(at)
                at = data.find(pattern, at + 1)
            if len(found) != counts[name] or any((o - _ENCAPSULATION) % size for o in found):
                break
            offsets[name] = found
        else:
            return Template(data, offsets, codes, order)
    return None


class _Builder:
    """Layouts by key, each a Template checked against the usual serialization at its first use."""

    def __init__(self) -> None:
        self._layouts: OrderedDict[Hashable, Template | None] = OrderedDict()
        #: layouts published the usual way (no unambiguous template, or its bytes differed)
        self.fallbacks = 0

    def _serialized(self, key: Hashable, values: dict[str, float | int], codes: dict[str, str],
                    counts: dict[str, int], build: Callable[[dict[str, float | int]], object],
                    usual: Callable[[], object]) -> bytes:
        """The bytes of the message ``usual()`` (the conversion function's), from the layout ``key``'s
        template filled with ``values``; ``build(values)`` builds the message from its slots."""
        if key in self._layouts:
            self._layouts.move_to_end(key)
            template = self._layouts[key]
            return template.fill(values) if template is not None else serialize_message(usual())
        template = make_template(build, codes, counts)
        msg = usual()
        data = serialize_message(msg)
        if template is not None and (deserialize_message(template.fill(values), type(msg))
                                     != deserialize_message(data, type(msg))):
            template = None
        if template is None:
            self.fallbacks += 1
        self._layouts[key] = template
        while len(self._layouts) > MAX_LAYOUTS:
            self._layouts.popitem(last=False)
        return data


def _stamp_values(t: float) -> tuple[int, int]:
    stamp = cv.sec_to_time(t)
    return stamp.sec, stamp.nanosec


class ObstacleWire(_Builder):
    """visualization_msgs/MarkerArray of obstacle snapshots as bytes, identical to
    ``serialize_message(conversions.obstacles_to_markers(obstacles, t, world_frame))``."""

    def __init__(self, world_frame: str = WORLD_FRAME) -> None:
        super().__init__()
        self.world_frame = world_frame

    def serialized(self, obstacles: Sequence, t: float) -> bytes:
        obstacles = list(obstacles)
        ids = tuple(int(ob.id) for ob in obstacles)
        sec, nanosec = _stamp_values(t)
        values: dict[str, float | int] = {"sec": sec, "nanosec": nanosec}
        codes, counts = {"sec": "I", "nanosec": "I"}, {"sec": 1 + 2 * len(ids), "nanosec": 1 + 2 * len(ids)}
        for k, ob in enumerate(obstacles):
            cx, cy = ob.center
            vx, vy = ob.velocity
            # The same expressions as conversions.obstacles_to_markers, so the same doubles.
            for name, value in (("cx", float(ob.center[0])), ("cy", float(ob.center[1])),
                                ("d", 2.0 * float(ob.radius)), ("ax", float(cx)), ("ay", float(cy)),
                                ("bx", float(cx + vx)), ("by", float(cy + vy))):
                values[f"{name}{k}"] = value
                codes[f"{name}{k}"] = "d"
                counts[f"{name}{k}"] = 2 if name == "d" else 1  # the diameter is scale.x and scale.y

        def build(v):
            stand_ins = [SimpleNamespace(id=oid, center=(v[f"cx{k}"], v[f"cy{k}"]), radius=0.5 * v[f"d{k}"],
                                         velocity=(0.0, 0.0)) for k, oid in enumerate(ids)]
            msg = cv.obstacles_to_markers(stand_ins, 0.0, self.world_frame)
            for marker in msg.markers:
                marker.header.stamp = Time(sec=v["sec"], nanosec=v["nanosec"])
            for k in range(len(ids)):
                a, b = msg.markers[2 + 2 * k].points
                a.x, a.y, b.x, b.y = v[f"ax{k}"], v[f"ay{k}"], v[f"bx{k}"], v[f"by{k}"]
            return msg

        return self._serialized(ids, values, codes, counts, build,
                                lambda: cv.obstacles_to_markers(obstacles, t, self.world_frame))


_ODOM_CODES = {"sec": "I", "nanosec": "I", "x": "d", "y": "d", "qz": "d", "qw": "d", "u": "d", "v": "d",
               "r": "d"}
_ODOM_COUNTS = dict.fromkeys(_ODOM_CODES, 1)


class OdometryWire(_Builder):
    """nav_msgs/Odometry of a state as bytes, identical to ``serialize_message(conversions.
    state_to_odometry(x, t, world_frame, body_frame, covariance))`` (a non-finite state refused the
    same way)."""

    def __init__(self, frames: Frames = DEFAULT_FRAMES,
                 covariance: tuple[list[float], list[float]] | None = None) -> None:
        super().__init__()
        self.frames, self.covariance = frames, covariance

    def serialized(self, x, t: float) -> bytes:
        values6 = cv._outgoing_finite("state", x)
        sec, nanosec = _stamp_values(t)
        q = cv.quaternion_from_yaw(values6[2])
        values = {"sec": sec, "nanosec": nanosec, "x": values6[0], "y": values6[1], "qz": q.z, "qw": q.w,
                  "u": values6[3], "v": values6[4], "r": values6[5]}

        def build(v):
            msg = cv.state_to_odometry([v["x"], v["y"], 0.0, v["u"], v["v"], v["r"]], 0.0,
                                       self.frames.world, self.frames.body, covariance=self.covariance)
            msg.header.stamp.sec, msg.header.stamp.nanosec = v["sec"], v["nanosec"]
            msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = v["qz"], v["qw"]
            return msg

        return self._serialized(0, values, _ODOM_CODES, _ODOM_COUNTS, build, lambda: cv.state_to_odometry(
            x, t, self.frames.world, self.frames.body, covariance=self.covariance))


_TF_CODES = {"sec": "I", "nanosec": "I", "x": "d", "y": "d", "qz": "d", "qw": "d"}
_TF_COUNTS = dict.fromkeys(_TF_CODES, 1)


class TransformWire(_Builder):
    """tf2_msgs/TFMessage of the vehicle's one transform as bytes, identical to
    ``serialize_message(tf.tf_message(x, t, frames))``."""

    def __init__(self, frames: Frames = DEFAULT_FRAMES) -> None:
        super().__init__()
        self.frames = frames

    def serialized(self, x, t: float) -> bytes:
        from .tf import tf_message

        pose = cv._outgoing_finite("state", x[:3])
        sec, nanosec = _stamp_values(t)
        q = cv.quaternion_from_yaw(pose[2])
        values = {"sec": sec, "nanosec": nanosec, "x": pose[0], "y": pose[1], "qz": q.z, "qw": q.w}

        def build(v):
            msg = tf_message([v["x"], v["y"], 0.0], 0.0, self.frames)
            transform = msg.transforms[0]
            transform.header.stamp.sec, transform.header.stamp.nanosec = v["sec"], v["nanosec"]
            transform.transform.rotation.z, transform.transform.rotation.w = v["qz"], v["qw"]
            return msg

        return self._serialized(0, values, _TF_CODES, _TF_COUNTS, build,
                                lambda: tf_message(x, t, self.frames))


_CLOCK_CODES = {"sec": "I", "nanosec": "I"}
_CLOCK_COUNTS = dict.fromkeys(_CLOCK_CODES, 1)


class ClockWire(_Builder):
    """rosgraph_msgs/Clock at t [s] as bytes, identical to ``serialize_message(Clock(clock=
    conversions.sec_to_time(t)))``."""

    def serialized(self, t: float) -> bytes:
        from rosgraph_msgs.msg import Clock

        if not math.isfinite(t):
            raise cv.MessageRejected("clock", t, "refusing to publish a non-finite clock")
        sec, nanosec = _stamp_values(t)

        def build(v):
            return Clock(clock=Time(sec=v["sec"], nanosec=v["nanosec"]))

        return self._serialized(0, {"sec": sec, "nanosec": nanosec}, _CLOCK_CODES, _CLOCK_COUNTS, build,
                                lambda: Clock(clock=cv.sec_to_time(t)))


_WRENCH_CODES = {"sec": "I", "nanosec": "I", "fx": "d", "fy": "d", "tz": "d"}
_WRENCH_COUNTS = dict.fromkeys(_WRENCH_CODES, 1)


class WrenchWire(_Builder):
    """geometry_msgs/WrenchStamped of τ as bytes, identical to ``serialize_message(conversions.
    tau_to_wrench(tau, t, body_frame))`` (a non-finite τ refused the same way)."""

    def __init__(self, body_frame: str = BODY_FRAME) -> None:
        super().__init__()
        self.body_frame = body_frame

    def serialized(self, tau, t: float) -> bytes:
        fx, fy, tz = cv._outgoing_finite("tau", tau)
        sec, nanosec = _stamp_values(t)
        values = {"sec": sec, "nanosec": nanosec, "fx": fx, "fy": fy, "tz": tz}

        def build(v):
            msg = cv.tau_to_wrench([v["fx"], v["fy"], v["tz"]], 0.0, self.body_frame)
            msg.header.stamp = Time(sec=v["sec"], nanosec=v["nanosec"])
            return msg

        return self._serialized(0, values, _WRENCH_CODES, _WRENCH_COUNTS, build,
                                lambda: cv.tau_to_wrench(tau, t, self.body_frame))


class ThrustWire(_Builder):
    """std_msgs/Float64MultiArray of thruster forces [N] in the thrust_cmd layout as bytes, identical to
    ``serialize_message(conversions.thrust_to_msg(forces))`` (a non-finite force refused the same
    way); one layout per number of thrusters."""

    def serialized(self, forces) -> bytes:
        values_list = cv._outgoing_finite("thrust", forces)
        n = len(values_list)
        codes = {f"f{j}": "d" for j in range(n)}
        values: dict[str, float | int] = {f"f{j}": v for j, v in enumerate(values_list)}

        def build(v):
            return cv.thrust_to_msg([v[f"f{j}"] for j in range(n)])

        return self._serialized(n, values, codes, dict.fromkeys(codes, 1), build,
                                lambda: cv.thrust_to_msg(forces))


_POSE_SLOTS = (("sec", "i"), ("nanosec", "I"), ("x", "d"), ("y", "d"), ("qz", "d"), ("qw", "d"))


class PathWire(_Builder):
    """nav_msgs/Path of a plan as bytes, identical to ``serialize_message(conversions.plan_to_path(
    plan, world_frame))`` (a non-finite plan refused the same way, ``conversions._outgoing_plan``); one
    layout per number of poses (the frame is this builder's). The station path is the Path of
    ``conversions.station_plan``."""

    def __init__(self, world_frame: str = WORLD_FRAME) -> None:
        super().__init__()
        self.world_frame = world_frame
        self._slots: dict[int, tuple[tuple[str, ...], dict[str, str], dict[str, int]]] = {}

    def _layout(self, n: int) -> tuple[tuple[str, ...], dict[str, str], dict[str, int]]:
        """Slot names in value order (per pose: sec, nanosec, x, y, qz, qw), codes and counts."""
        if n not in self._slots:
            names = tuple(f"{name}{k}" for k in range(n) for name, _code in _POSE_SLOTS)
            codes = {f"{name}{k}": code for k in range(n) for name, code in _POSE_SLOTS}
            counts = dict.fromkeys(codes, 1)
            counts["sec0"] = counts["nanosec0"] = 2  # the header's stamp is the first pose's
            self._slots[n] = names, codes, counts
            while len(self._slots) > MAX_LAYOUTS:
                del self._slots[next(iter(self._slots))]
        return self._slots[n]

    def prepare(self, n: int) -> None:
        """Build and check the layout of ``n`` poses now (the planner: at configure, for its N_p + 1
        and the one-pose hold path), not in the first solve's step (≈ 2 ms for 11 poses): a made-up
        plan with a different value in every slot (stamps 1.1 s apart: each its own second)."""
        k = np.arange(n, dtype=float)
        self.serialized(Plan(1.25 + 1.1 * k, np.column_stack([0.5 + k, -0.25 - k, -1.0 + 0.1 * k])))

    def serialized(self, plan) -> bytes:
        times, flat = cv._outgoing_plan(plan)
        n = len(times)
        names, codes, counts = self._layout(n)
        numbers: list[float | int] = []
        for k, t in enumerate(times):
            # The same expressions as conversions.plan_to_path, so the same integers and doubles.
            q = cv.quaternion_from_yaw(flat[3 * k + 2])
            numbers.extend((*_stamp_values(t), flat[3 * k], flat[3 * k + 1], q.z, q.w))
        values = dict(zip(names, numbers, strict=True))

        def build(v):
            msg = cv.plan_to_path(Plan(np.arange(n, dtype=float), np.zeros((n, 3))), self.world_frame)
            msg.header.stamp = Time(sec=v["sec0"], nanosec=v["nanosec0"])
            for k, pose in enumerate(msg.poses):
                pose.header.stamp = Time(sec=v[f"sec{k}"], nanosec=v[f"nanosec{k}"])
                pose.pose.position.x, pose.pose.position.y = v[f"x{k}"], v[f"y{k}"]
                pose.pose.orientation.z, pose.pose.orientation.w = v[f"qz{k}"], v[f"qw{k}"]
            return msg

        return self._serialized(n, values, codes, counts, build,
                                lambda: cv.plan_to_path(plan, self.world_frame))


def planner_step_serialized(t: float, plan_stamp: Time | None) -> bytes:
    """The planner's step note (std_msgs/Header, :func:`conversions.planner_step_to_msg`) as CDR bytes
    (little-endian; alignment padding none: a Header is 4-byte fields then one string)."""
    stamp = cv.sec_to_time(t)
    key = b"" if plan_stamp is None else cv.stamp_key(plan_stamp).encode("ascii")
    return b"".join((b"\0\1\0\0", _HEADER.pack(stamp.sec, stamp.nanosec, len(key) + 1), key, b"\0"))


_HEADER = struct.Struct("<iII")
