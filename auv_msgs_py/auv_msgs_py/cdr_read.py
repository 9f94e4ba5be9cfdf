"""Reading a serialized visualization_msgs/MarkerArray, nav_msgs/Odometry or nav_msgs/Path straight
from its CDR bytes.

rclpy's ``deserialize_message`` builds every nested message through its generated Python class (each
``__init__`` imports its field types and checks every value in Python setters): for the five-marker
obstacle array the planner takes every step that was ≈ 0.15–0.27 ms, the largest cost left in its
step (docs/PERFORMANCE.md); an odometry ≈ 70 µs, read by the planner and the tracker every step; fig4's
11-pose plan ≈ 0.18 ms, taken by the tracker on every solve step, on that step's critical path.
:func:`marker_array`, :func:`odometry` and :func:`path` read the same bytes into light objects with
the message's attribute names (``types.SimpleNamespace``s: ``markers[i].header.frame_id``,
``.pose.position.x``, ``.points[k].y``, ``poses[i].header.stamp.sec``, ``poses[i].pose.orientation.w``,
…), so ``conversions.obstacles_from_markers``, ``conversions.state_from_odometry`` and
``conversions.path_poses_from_msg`` / ``plan_from_path_msg`` run on them unchanged: every check, its
order and its message stay where they are.

It reads plain little-endian CDR (encapsulation 0x0001: what Fast DDS writes for ROS 2), with the
alignment rules of XCDR1 (each primitive aligned to its size from the start of the payload). Anything
else — another encapsulation, a length running past the end, a string without its NUL, with a NUL
inside (rclpy's string ends there) or not UTF-8, bytes left over — raises :class:`Unreadable`, and the
Inbox then deserializes the message the usual way, which gives the authoritative value or error. So
this reader only has to be right where it succeeds, and that is tested against rclpy on random and
corrupted messages (test/msgs/test_cdr_read.py).
"""

from __future__ import annotations

import struct
from types import SimpleNamespace as Obj

import numpy as np

_CDR_LE = b"\x00\x01"  # encapsulation kind of plain little-endian CDR (then two option bytes)

_I32x3 = struct.Struct("<iii")
_I32_U32 = struct.Struct("<iI")
_U32 = struct.Struct("<I")
_F64x3 = struct.Struct("<3d")
_F64x4 = struct.Struct("<4d")
_F32x4 = struct.Struct("<4f")
_F32x2 = struct.Struct("<2f")
# An odometry's numbers after its child_frame_id, from their 8-aligned start: pose (position,
# orientation), its covariance (36), twist (linear, angular), its covariance (36); no padding inside.
_ODOMETRY_BLOCK = struct.Struct("<85d")
_F64x7 = struct.Struct("<7d")  # a Pose: position (x, y, z), orientation (x, y, z, w)
# The fewest bytes a PoseStamped takes: stamp 8, frame_id's length 4 (an empty string, no NUL), pose 56.
_POSE_STAMPED_MIN = 68
# A marker's fixed block after id/type/action, from its 8-aligned start: pose (position, orientation),
# scale, color, lifetime, frame_locked; no padding inside it.
_MARKER_BLOCK = struct.Struct("<10d4fiI?")


class Unreadable(ValueError):
    """The bytes are not what this reader reads; the caller deserializes them the usual way."""


class _Reader:
    __slots__ = ("data", "pos", "end")

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[:2] != _CDR_LE:
            raise Unreadable("not plain little-endian CDR")
        self.data = data
        self.pos = 4
        self.end = len(data)

    def align(self, n: int) -> None:
        # Alignment counts from the payload's start (after the 4-byte encapsulation header).
        self.pos += (-(self.pos - 4)) % n

    def take(self, fmt: struct.Struct, align: int) -> tuple:
        self.align(align)
        pos = self.pos
        if pos + fmt.size > self.end:
            raise Unreadable("truncated")
        self.pos = pos + fmt.size
        return fmt.unpack_from(self.data, pos)

    def u32(self) -> int:
        value: int = self.take(_U32, 4)[0]
        return value

    def count(self, element_size: int) -> int:
        n = self.u32()
        if n * element_size > self.end - self.pos:
            raise Unreadable("sequence runs past the end")
        return n

    def string(self) -> str:
        n = self.count(1)
        if n == 0:
            raise Unreadable("string without its NUL")
        pos = self.pos
        raw = self.data[pos:pos + n]
        if raw[-1] != 0:
            raise Unreadable("string without its NUL")
        if raw.find(0, 0, n - 1) >= 0:  # rclpy's string ends at its first NUL
            raise Unreadable("NUL inside a string")
        self.pos = pos + n
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError as err:
            raise Unreadable(str(err)) from None

    def octets(self) -> bytes:
        n = self.count(1)
        pos = self.pos
        self.pos = pos + n
        return self.data[pos:pos + n]

    def boolean(self) -> bool:
        if self.pos >= self.end:
            raise Unreadable("truncated")
        value = self.data[self.pos]
        if value > 1:
            raise Unreadable("boolean not 0 or 1")
        self.pos += 1
        return bool(value)

    def header(self) -> Obj:
        sec, nanosec = self.take(_I32_U32, 4)
        return Obj(stamp=Obj(sec=sec, nanosec=nanosec), frame_id=self.string())

    def point(self) -> Obj:
        x, y, z = self.take(_F64x3, 8)
        return Obj(x=x, y=y, z=z)

    def color(self) -> Obj:
        r, g, b, a = self.take(_F32x4, 4)
        return Obj(r=r, g=g, b=b, a=a)

    def marker(self) -> Obj:
        header = self.header()
        ns = self.string()
        marker_id, marker_type, action = self.take(_I32x3, 4)
        (px, py, pz, qx, qy, qz, qw, sx, sy, sz, r, g, b, a, sec, nanosec,
         locked) = self.take(_MARKER_BLOCK, 8)
        if self.data[self.pos - 1] > 1:  # frame_locked: '?' would take any byte for True
            raise Unreadable("boolean not 0 or 1")
        points = [self.point() for _ in range(self.count(24))]
        colors = [self.color() for _ in range(self.count(16))]
        texture_resource = self.string()
        texture = Obj(header=self.header(), format=self.string(), data=self.octets())
        uv = [Obj(u=u, v=v) for u, v in (self.take(_F32x2, 4) for _ in range(self.count(8)))]
        text = self.string()
        mesh_resource = self.string()
        mesh_file = Obj(filename=self.string(), data=self.octets())
        return Obj(header=header, ns=ns, id=marker_id, type=marker_type, action=action,
                   pose=Obj(position=Obj(x=px, y=py, z=pz), orientation=Obj(x=qx, y=qy, z=qz, w=qw)),
                   scale=Obj(x=sx, y=sy, z=sz), color=Obj(r=r, g=g, b=b, a=a),
                   lifetime=Obj(sec=sec, nanosec=nanosec), frame_locked=locked, points=points,
                   colors=colors, texture_resource=texture_resource, texture=texture, uv_coordinates=uv,
                   text=text, mesh_resource=mesh_resource, mesh_file=mesh_file,
                   mesh_use_embedded_materials=self.boolean())

    def pose_stamped(self) -> Obj:
        header = self.header()
        px, py, pz, qx, qy, qz, qw = self.take(_F64x7, 8)
        return Obj(header=header, pose=Obj(position=Obj(x=px, y=py, z=pz),
                                           orientation=Obj(x=qx, y=qy, z=qz, w=qw)))


def _end(reader: _Reader) -> None:
    # At most the padding to a multiple of 4 may follow (rclpy leaves it uninitialised); anything more
    # is not what was written.
    if reader.end - reader.pos > 3:
        raise Unreadable("bytes after the message")


def marker_array(data: bytes) -> Obj:
    """A serialized visualization_msgs/MarkerArray as light objects (module docstring); raises
    :class:`Unreadable` where the usual deserialization has to decide."""
    reader = _Reader(data)
    n = reader.count(4)
    markers = [reader.marker() for _ in range(n)]
    _end(reader)
    return Obj(markers=markers)


def odometry(data: bytes) -> Obj:
    """A serialized nav_msgs/Odometry as light objects (``header``, ``child_frame_id``,
    ``pose.pose.position/orientation``, ``pose.covariance``, ``twist.twist.linear/angular``,
    ``twist.covariance``: the message's names); raises :class:`Unreadable` where the usual
    deserialization has to decide. rclpy builds ≈ 10 nested objects and two 36-element arrays for one
    odometry (≈ 70 µs here); every node reads one per step."""
    reader = _Reader(data)
    header = reader.header()
    child_frame_id = reader.string()
    v = reader.take(_ODOMETRY_BLOCK, 8)
    _end(reader)
    pose = Obj(position=Obj(x=v[0], y=v[1], z=v[2]), orientation=Obj(x=v[3], y=v[4], z=v[5], w=v[6]))
    twist = Obj(linear=Obj(x=v[43], y=v[44], z=v[45]), angular=Obj(x=v[46], y=v[47], z=v[48]))
    # The covariances as rclpy gives them (float64 arrays); no conversion reads them.
    return Obj(header=header, child_frame_id=child_frame_id,
               pose=Obj(pose=pose, covariance=np.array(v[7:43])),
               twist=Obj(twist=twist, covariance=np.array(v[49:85])))


def path(data: bytes) -> Obj:
    """A serialized nav_msgs/Path as light objects (``header.frame_id``, ``header.stamp.sec``,
    ``poses[i].header``, ``poses[i].pose.position.x``, ``.pose.orientation.w``, …); raises
    :class:`Unreadable` where the usual deserialization has to decide."""
    reader = _Reader(data)
    header = reader.header()
    poses = [reader.pose_stamped() for _ in range(reader.count(_POSE_STAMPED_MIN))]
    _end(reader)
    return Obj(header=header, poses=poses)
