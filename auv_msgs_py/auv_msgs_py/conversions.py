"""Conversions between auv_core types and standard ROS 2 messages, with input validation.

Every ``*_from_msg`` function either returns a valid core value or raises ``MessageRejected``
naming the field and the value, so a node can drop the message, warn once and keep its last good
state. Only standard message types are used, which keeps the suite pluggable into any stack.

Conventions
- World frame ``map`` (ENU), body frame ``base_link`` (FLU), REP-103.
- Odometry: pose in ``header.frame_id`` (world), twist in ``child_frame_id`` (body), REP-105:
  ``twist.linear.x = u`` (surge), ``twist.linear.y = v`` (sway), ``twist.angular.z = r``.
- Path: ``poses[i].header.stamp`` is the planned time of pose i (sim time when ``use_sim_time``).
- Obstacles: a MarkerArray starting with DELETEALL, then per obstacle a CYLINDER in namespace
  ``obstacles`` (id = obstacle id, diameter = scale.x) and an ARROW in ``obstacle_velocities``
  with the same id and ``points = [center, center + velocity * 1 s]``. A cylinder without an
  arrow is a static obstacle.
- Wrench: ``force.x = τ_u``, ``force.y = τ_v``, ``torque.z = τ_r`` in ``base_link``.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Quaternion, WrenchStamped
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from auv_core.backend import NUMPY
from auv_core.models import body_to_world_rate
from auv_core.obstacles import ObstacleState
from auv_core.plan import Plan

from .topics import BODY_FRAME, OBSTACLE_NS, VELOCITY_NS, WORLD_FRAME

OBSTACLE_HEIGHT_M = 0.5  # only for display: obstacles are circles in the plane


class MessageRejected(ValueError):
    """A message that cannot be used; ``field`` and ``value`` say why."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {value!r}: {reason}")


# --- time ---------------------------------------------------------------------------------------


def time_to_sec(stamp: Time) -> float:
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_time(t: float) -> Time:
    """Seconds (>= 0) -> builtin_interfaces/Time, rounded to the nanosecond."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# --- checks -------------------------------------------------------------------------------------


def _finite(field: str, value: float) -> float:
    if not math.isfinite(value):
        raise MessageRejected(field, value, "not a finite number")
    return value


def _frame(field: str, frame_id: str, expected: str | None):
    if not frame_id:
        raise MessageRejected(field, frame_id, "empty frame_id")
    if expected is not None and frame_id.lstrip("/") != expected:
        raise MessageRejected(field, frame_id, f"expected frame {expected!r}")


def _outgoing_finite(field: str, values) -> list[float]:
    """The last line of defence: a node must never put a non-finite number on the wire."""
    values = [float(v) for v in values]
    if not all(math.isfinite(v) for v in values):
        raise MessageRejected(field, values, f"refusing to publish a non-finite {field}")
    return values


def yaw_from_quaternion(q: Quaternion, field: str = "orientation") -> float:
    """Heading psi [rad] of a quaternion (normalised first; zero or non-finite norm rejected)."""
    comps = [_finite(f"{field}.{n}", getattr(q, n)) for n in ("x", "y", "z", "w")]
    norm = math.sqrt(sum(c * c for c in comps))
    if norm < 1e-9:
        raise MessageRejected(field, tuple(comps), "quaternion of zero norm")
    x, y, z, w = (c / norm for c in comps)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(psi: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * psi), w=math.cos(0.5 * psi))


# --- state <-> Odometry -------------------------------------------------------------------------


def state_to_odometry(x, t: float, world_frame=WORLD_FRAME, body_frame=BODY_FRAME) -> Odometry:
    """Core state (x, y, psi, u, v, r) at time t [s] -> nav_msgs/Odometry (non-finite refused)."""
    _outgoing_finite("state", x)
    msg = Odometry()
    msg.header.stamp = sec_to_time(t)
    msg.header.frame_id = world_frame
    msg.child_frame_id = body_frame
    msg.pose.pose.position.x = float(x[0])
    msg.pose.pose.position.y = float(x[1])
    msg.pose.pose.orientation = quaternion_from_yaw(float(x[2]))
    msg.twist.twist.linear.x = float(x[3])
    msg.twist.twist.linear.y = float(x[4])
    msg.twist.twist.angular.z = float(x[5])
    return msg


def state_from_odometry(msg: Odometry, world_frame: str | None = WORLD_FRAME) -> np.ndarray:
    """nav_msgs/Odometry -> core state (x, y, psi, u, v, r); rejects non-finite or framed wrongly."""
    _frame("header.frame_id", msg.header.frame_id, world_frame)
    _frame("child_frame_id", msg.child_frame_id, None)
    p = msg.pose.pose.position
    tw = msg.twist.twist
    return np.array(
        [
            _finite("pose.pose.position.x", p.x),
            _finite("pose.pose.position.y", p.y),
            yaw_from_quaternion(msg.pose.pose.orientation, "pose.pose.orientation"),
            _finite("twist.twist.linear.x", tw.linear.x),
            _finite("twist.twist.linear.y", tw.linear.y),
            _finite("twist.twist.angular.z", tw.angular.z),
        ]
    )


def world_velocity(x) -> tuple[float, float]:
    """(ẋ, ẏ) [m/s] in the world frame of a state with body velocities (u, v) (FLU -> ENU)."""
    rates = body_to_world_rate(x[2], x[3:6], NUMPY)
    return float(rates[0]), float(rates[1])


# --- Plan <-> Path ------------------------------------------------------------------------------


def plan_to_path(plan: Plan, world_frame=WORLD_FRAME) -> Path:
    """Core Plan -> nav_msgs/Path; each pose stamped with its planned time, header with the first."""
    msg = Path()
    msg.header.frame_id = world_frame
    msg.header.stamp = sec_to_time(float(plan.times[0]))
    for t, (x, y, psi) in zip(plan.times, plan.poses, strict=True):
        pose = PoseStamped()
        pose.header.frame_id = world_frame
        pose.header.stamp = sec_to_time(float(t))
        pose.pose.position.x = float(x)
        pose.pose.position.y = float(y)
        pose.pose.orientation = quaternion_from_yaw(float(psi))
        msg.poses.append(pose)
    return msg


def station_path(pose, t: float, world_frame=WORLD_FRAME) -> Path:
    """A one-pose path: "hold this pose from t on" (the planner's stop)."""
    return plan_to_path(Plan([t], np.asarray(pose, dtype=float).reshape(1, 3)), world_frame)


def path_poses_from_msg(msg: Path, world_frame: str | None = WORLD_FRAME):
    """nav_msgs/Path -> (stamps (K,) [s], poses (K, 3)); rejects empty, non-finite, unordered stamps.

    All-zero stamps are accepted (a path from a planner that does not time it): the tracker then
    time-parameterises it at a nominal speed.
    """
    _frame("header.frame_id", msg.header.frame_id, world_frame)
    if len(msg.poses) == 0:
        raise MessageRejected("poses", [], "empty path")
    stamps = np.empty(len(msg.poses))
    poses = np.empty((len(msg.poses), 3))
    for i, ps in enumerate(msg.poses):
        if ps.header.frame_id:
            _frame(f"poses[{i}].header.frame_id", ps.header.frame_id, world_frame)
        stamps[i] = time_to_sec(ps.header.stamp)
        poses[i, 0] = _finite(f"poses[{i}].pose.position.x", ps.pose.position.x)
        poses[i, 1] = _finite(f"poses[{i}].pose.position.y", ps.pose.position.y)
        poses[i, 2] = yaw_from_quaternion(ps.pose.orientation, f"poses[{i}].pose.orientation")
    if np.any(stamps != 0.0):
        steps = np.diff(stamps)
        if np.any(steps <= 0.0):
            i = int(np.argmax(steps <= 0.0)) + 1
            raise MessageRejected(
                f"poses[{i}].header.stamp", float(stamps[i]), "stamps not strictly increasing"
            )
    return stamps, poses


def plan_from_path_msg(msg: Path, world_frame: str | None = WORLD_FRAME) -> Plan:
    """nav_msgs/Path message with strictly increasing stamps -> core Plan (inputs derived downstream).

    Refuses a path with all stamps zero; the tracker instead re-times one from its stamps and poses
    (:func:`auv_core.reference.plan_from_stamped_poses`)."""
    stamps, poses = path_poses_from_msg(msg, world_frame)
    if np.all(stamps == 0.0) and len(stamps) > 1:
        raise MessageRejected("poses[*].header.stamp", 0.0, "all stamps zero: path carries no timing")
    return Plan(stamps, poses)


# --- obstacles <-> MarkerArray ------------------------------------------------------------------


def obstacles_to_markers(obstacles, t: float, world_frame=WORLD_FRAME) -> MarkerArray:
    """Obstacle snapshots at time t [s] -> MarkerArray (DELETEALL, cylinders, velocity arrows)."""
    stamp = sec_to_time(t)
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = world_frame
    clear.header.stamp = stamp
    markers = [clear]
    for ob in obstacles:
        cyl = Marker(ns=OBSTACLE_NS, id=int(ob.id), type=Marker.CYLINDER, action=Marker.ADD)
        cyl.header.frame_id = world_frame
        cyl.header.stamp = stamp
        cyl.pose.position.x, cyl.pose.position.y = float(ob.center[0]), float(ob.center[1])
        cyl.pose.orientation.w = 1.0
        cyl.scale.x = cyl.scale.y = 2.0 * float(ob.radius)
        cyl.scale.z = OBSTACLE_HEIGHT_M
        cyl.color.r, cyl.color.g, cyl.color.b, cyl.color.a = 0.1, 0.7, 0.2, 0.8
        markers.append(cyl)
        arrow = Marker(ns=VELOCITY_NS, id=int(ob.id), type=Marker.ARROW, action=Marker.ADD)
        arrow.header = cyl.header
        arrow.pose.orientation.w = 1.0
        cx, cy = ob.center
        vx, vy = ob.velocity
        arrow.points = [Point(x=float(cx), y=float(cy)), Point(x=float(cx + vx), y=float(cy + vy))]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.02, 0.04, 0.04
        arrow.color.r, arrow.color.a = 0.9, 0.9
        markers.append(arrow)
    return MarkerArray(markers=markers)


def obstacles_stamp(msg: MarkerArray) -> Time | None:
    """The stamp of an obstacle array: its first marker's (None for an empty array)."""
    return msg.markers[0].header.stamp if msg.markers else None


def obstacles_from_markers(msg: MarkerArray, world_frame: str | None = WORLD_FRAME):
    """MarkerArray in the convention above -> list[ObstacleState], sorted by id.

    Markers of other namespaces are ignored, so an array that also carries other visuals works.
    """
    centers, radii, velocities = {}, {}, {}
    for i, m in enumerate(msg.markers):
        if m.action in (Marker.DELETEALL, Marker.DELETE):
            continue
        if m.ns == OBSTACLE_NS:
            _frame(f"markers[{i}].header.frame_id", m.header.frame_id, world_frame)
            if m.type != Marker.CYLINDER:
                raise MessageRejected(f"markers[{i}].type", m.type, "obstacle marker must be CYLINDER")
            cx = _finite(f"markers[{i}].pose.position.x", m.pose.position.x)
            cy = _finite(f"markers[{i}].pose.position.y", m.pose.position.y)
            diameter = _finite(f"markers[{i}].scale.x", m.scale.x)
            if diameter <= 0.0:
                raise MessageRejected(f"markers[{i}].scale.x", diameter, "obstacle radius must be > 0")
            if m.id in centers:
                raise MessageRejected(f"markers[{i}].id", m.id, "duplicate obstacle id")
            centers[m.id] = (cx, cy)
            radii[m.id] = 0.5 * diameter
        elif m.ns == VELOCITY_NS:
            if len(m.points) != 2:
                raise MessageRejected(f"markers[{i}].points", len(m.points), "velocity arrow needs 2 points")
            a, b = m.points
            vals = [
                _finite(f"markers[{i}].points[{k}].{c}", getattr(p, c))
                for k, p in enumerate((a, b))
                for c in ("x", "y")
            ]
            velocities[m.id] = (vals[2] - vals[0], vals[3] - vals[1])
    return [
        ObstacleState(int(oid), centers[oid], radii[oid], velocities.get(oid, (0.0, 0.0)))
        for oid in sorted(centers)
    ]


# --- wrench <-> τ -------------------------------------------------------------------------------


def tau_to_wrench(tau, t: float, body_frame=BODY_FRAME) -> WrenchStamped:
    """Body-frame generalised force (τ_u [N], τ_v [N], τ_r [N m]) -> WrenchStamped."""
    values = _outgoing_finite("tau", tau)
    msg = WrenchStamped()
    msg.header.stamp = sec_to_time(t)
    msg.header.frame_id = body_frame
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = values
    return msg


def tau_from_wrench(msg: WrenchStamped, body_frame: str | None = BODY_FRAME) -> np.ndarray:
    """WrenchStamped -> (τ_u, τ_v, τ_r); the out-of-plane components are ignored (3-DOF model)."""
    _frame("header.frame_id", msg.header.frame_id, body_frame)
    w = msg.wrench
    return np.array(
        [
            _finite("wrench.force.x", w.force.x),
            _finite("wrench.force.y", w.force.y),
            _finite("wrench.torque.z", w.torque.z),
        ]
    )


def pose_from_pose_stamped(msg: PoseStamped, world_frame: str | None = WORLD_FRAME) -> np.ndarray:
    """geometry_msgs/PoseStamped -> (x, y, psi) in the world frame (a goal)."""
    _frame("header.frame_id", msg.header.frame_id, world_frame)
    p = msg.pose.position
    return np.array(
        [
            _finite("pose.position.x", p.x),
            _finite("pose.position.y", p.y),
            yaw_from_quaternion(msg.pose.orientation, "pose.orientation"),
        ]
    )


# --- planner step acknowledgement (lock-step) ---------------------------------------------------


def planner_step_to_msg(t: float, plan_stamp: Time | None) -> Header:
    """The planner's "step at t done" note: stamp = t, frame_id = the current plan's header stamp.

    The tracker in lock-step waits for this note and for the plan it names, so it always tracks
    the plan the planner meant for this step, whatever order DDS delivers the two in.
    """
    msg = Header(stamp=sec_to_time(t))
    msg.frame_id = "" if plan_stamp is None else f"{plan_stamp.sec}.{plan_stamp.nanosec:09d}"
    return msg


def planner_step_from_msg(msg: Header) -> tuple[float, str]:
    """-> (t [s], plan stamp key or "" when the planner has no plan yet)."""
    return time_to_sec(msg.stamp), msg.frame_id


def stamp_key(stamp: Time) -> str:
    """The key ``planner_step_to_msg`` uses for a plan's header stamp."""
    return f"{stamp.sec}.{stamp.nanosec:09d}"
