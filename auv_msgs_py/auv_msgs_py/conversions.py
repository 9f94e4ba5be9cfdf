"""Conversions between auv_core types and standard ROS 2 messages, with input validation.

Every ``*_from_msg`` function either returns a valid core value or raises ``MessageRejected``
naming the field and the value, so a node can drop the message, warn once and keep its last good
state. Only standard message types are used, which keeps the suite pluggable into any stack.

Conventions
- World frame ``map`` (ENU), body frame ``base_link`` (FLU), REP-103, by default: every function takes the
  frames as arguments (a node passes its configured ones, auv_msgs_py.frames.declare_frames) and refuses
  a message in another frame with a reason naming both.
- Odometry: pose in ``header.frame_id`` (world), twist in ``child_frame_id`` (body), REP-105:
  ``twist.linear.x = u`` (surge), ``twist.linear.y = v`` (sway), ``twist.angular.z = r``.
- Path: ``poses[i].header.stamp`` is the planned time of pose i (sim time when ``use_sim_time``).
- Obstacles: a MarkerArray starting with DELETEALL, then per obstacle a CYLINDER in namespace
  ``obstacles`` (id = obstacle id, diameter = scale.x) and an ARROW in ``obstacle_velocities``
  with the same id and ``points = [center, center + velocity * 1 s]``. A cylinder without an
  arrow is a static obstacle.
- Wrench: ``force.x = τ_u``, ``force.y = τ_v``, ``torque.z = τ_r`` in ``base_link``.
- Thruster commands (``thrust_cmd``): std_msgs/Float64MultiArray, one dimension labelled
  :data:`THRUST_LABEL` of size n (stride n, data_offset 0), ``data[j]`` = force of thruster j [N] in
  the column order of the thrust matrix (τ = B f).

Bounds: besides finiteness, every incoming magnitude is checked against an :class:`InputLimits`
(positions inside the work area, speeds, yaw rates, wrenches, obstacle radii and speeds); the default
limits are generous but finite, and a node may declare its own as ROS parameters
(``declare_dataclass(node, InputLimits, prefix="input_limits.")``) and pass them as ``limits=``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, Quaternion, TransformStamped, WrenchStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from auv_core.backend import NUMPY
from auv_core.models import body_to_world_rate
from auv_core.obstacles import ObstacleState
from auv_core.plan import Plan
from auv_core.sonar import MAX_BEAMS, MAX_RANGE_M, Scan

from .topics import BODY_FRAME, OBSTACLE_NS, VELOCITY_NS, WORLD_FRAME

OBSTACLE_HEIGHT_M = 0.5  # only for display: obstacles are circles in the plane


class MessageRejected(ValueError):
    """A message that cannot be used; ``field`` and ``value`` say why."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {value!r}: {reason}")


@dataclass(frozen=True)
class InputLimits:
    """Magnitude limits on every incoming message, SI units (each refusal a ``MessageRejected`` naming
    the field, the value and the limit's parameter name).

    - ``work_area`` (x_min, y_min, x_max, y_max) [m], world frame ENU: every position (odometry, path
      poses, goal, obstacle centres) must lie inside it. Default ±1000 m, the scenes' own bound
      (``auv_core.scene.SCENE_LIMITS.coordinate``).
    - ``max_speed`` [m/s]: |u| and |v| of odometry (Falcon's top surge speed under its strongest
      thrust is ~2.6 m/s).
    - ``max_yaw_rate`` [rad/s]: |r| of odometry.
    - ``max_force`` [N]: |τ_u|, |τ_v| of a wrench; ``max_torque`` [N m]: |τ_r| (Falcon's thrusters give
      at most 1651 N, 1125 N, 630 N m; the simulator bounds what it applies to those itself).
    - ``max_obstacle_radius`` [m], ``max_obstacle_speed`` [m/s]: an obstacle marker's radius and the
      speed its velocity arrow carries (the scenes' bounds).

    As ROS parameters: ``input_limits.work_area`` (double array) and ``input_limits.<name>``.
    """

    work_area: tuple[float, float, float, float] = (-1000.0, -1000.0, 1000.0, 1000.0)
    max_speed: float = 10.0
    max_yaw_rate: float = 10.0
    max_force: float = 1e4
    max_torque: float = 1e4
    max_obstacle_radius: float = 100.0
    max_obstacle_speed: float = 10.0

    def __post_init__(self):
        area = tuple(self.work_area)
        if len(area) != 4 or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in area
        ):
            raise ValueError(f"InputLimits.work_area must be four finite numbers "
                             f"[x_min, y_min, x_max, y_max] (m), got {self.work_area!r}")
        if not (area[0] < area[2] and area[1] < area[3]):
            raise ValueError(f"InputLimits.work_area must have x_min < x_max and y_min < y_max, "
                             f"got {self.work_area!r}")
        object.__setattr__(self, "work_area", tuple(float(v) for v in area))
        for name in ("max_speed", "max_yaw_rate", "max_force", "max_torque", "max_obstacle_radius",
                     "max_obstacle_speed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f"InputLimits.{name} must be a finite number > 0, got {value!r}")


#: The limits every ``*_from_msg`` applies unless given others.
DEFAULT_INPUT_LIMITS = InputLimits()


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


def _at_most(field: str, value: float, bound: float, unit: str, parameter: str) -> float:
    _finite(field, value)
    if abs(value) > bound:
        raise MessageRejected(field, value, f"beyond ±{bound:g} {unit} (input_limits.{parameter})")
    return value


def _inside(x: float, y: float, limits: InputLimits) -> bool:
    """(x, y) finite and inside the work area: what :func:`_position` accepts (NaN compares false),
    without building its field names; :func:`_position` then says why not."""
    x_min, y_min, x_max, y_max = limits.work_area
    return x_min <= x <= x_max and y_min <= y <= y_max


def _frame_ok(frame_id: str, expected: str | None) -> bool:
    """What :func:`_frame` accepts, in the common case (the exact configured frame, or any non-empty
    frame when none is configured); anything else goes through :func:`_frame`."""
    return bool(frame_id) and (expected is None or frame_id == expected)


def _position(prefix: str, x: float, y: float, limits: InputLimits) -> tuple[float, float]:
    """(x, y) [m] of ``prefix``.x / ``prefix``.y: finite and inside the work area."""
    _finite(f"{prefix}.x", x)
    _finite(f"{prefix}.y", y)
    x_min, y_min, x_max, y_max = limits.work_area
    for axis, value, low, high in (("x", x, x_min, x_max), ("y", y, y_min, y_max)):
        if not low <= value <= high:
            raise MessageRejected(f"{prefix}.{axis}", value,
                                  f"outside the work area {axis} in [{low:g}, {high:g}] m "
                                  f"(input_limits.work_area)")
    return x, y


def _frame(field: str, frame_id: str, expected: str | None, role: str = "world_frame"):
    """``frame_id`` of ``field`` must be non-empty and, unless ``expected`` is None, the configured
    frame ``expected`` (``role``: world_frame or body_frame, auv_msgs_py.frames); a leading "/" is
    tolerated (ROS 1 style)."""
    if not frame_id:
        raise MessageRejected(field, frame_id, "empty frame_id")
    if expected is not None and frame_id.lstrip("/") != expected:
        raise MessageRejected(field, frame_id, f"expected frame {expected!r} (the configured {role}), "
                                               f"got frame {frame_id!r}")


def _outgoing_finite(field: str, values) -> list[float]:
    """The last line of defence: a node must never put a non-finite number on the wire."""
    values = [float(v) for v in values]
    if not all(math.isfinite(v) for v in values):
        raise MessageRejected(field, values, f"refusing to publish a non-finite {field}")
    return values


def yaw_from_quaternion(q: Quaternion, field: str = "orientation") -> float:
    """Heading psi [rad] of a quaternion (normalised first; zero or non-finite norm rejected)."""
    comps = [q.x, q.y, q.z, q.w]
    if not all(map(math.isfinite, comps)):  # the field names are built only for a refusal
        comps = [_finite(f"{field}.{n}", getattr(q, n)) for n in ("x", "y", "z", "w")]
    norm = math.sqrt(sum(c * c for c in comps))
    if norm < 1e-9:
        raise MessageRejected(field, tuple(comps), "quaternion of zero norm")
    if not math.isfinite(norm):
        raise MessageRejected(field, tuple(comps), "quaternion norm overflows")
    x, y, z, w = (c / norm for c in comps)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(psi: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * psi), w=math.cos(0.5 * psi))


# --- state <-> Odometry -------------------------------------------------------------------------


#: Variance reported for the dimensions a planar navigation solution does not estimate (z, roll, pitch
#: and their rates) when the odometry is noisy: "unknown" as robot_localization reads a large variance
#: (REP-145 leaves it open). Units m², rad², (m/s)², (rad/s)².
UNMEASURED_VARIANCE = 1e6


def odometry_covariance(pose_sigma, twist_sigma) -> tuple[list[float], list[float]]:
    """The row-major 6 x 6 pose and twist covariances of nav_msgs/Odometry for a navigation solution
    with standard deviations ``pose_sigma`` (x [m], y [m], ψ [rad]) and ``twist_sigma`` (u, v [m/s],
    r [rad/s]) (white, uncorrelated): σ² on (x, y, yaw) and (vx, vy, wz); the rest of the diagonal
    :data:`UNMEASURED_VARIANCE`. All zeros when every σ is zero (the ideal plant: the state is exact)."""
    pose_sigma, twist_sigma = [float(v) for v in pose_sigma], [float(v) for v in twist_sigma]
    if not any(pose_sigma) and not any(twist_sigma):
        return [0.0] * 36, [0.0] * 36

    def matrix(sigma_a, sigma_b, sigma_c):
        diagonal = [sigma_a**2, sigma_b**2, UNMEASURED_VARIANCE, UNMEASURED_VARIANCE, UNMEASURED_VARIANCE,
                    sigma_c**2]
        return [diagonal[i // 6] if i % 7 == 0 else 0.0 for i in range(36)]

    return matrix(*pose_sigma), matrix(*twist_sigma)


def state_to_odometry(x, t: float, world_frame=WORLD_FRAME, body_frame=BODY_FRAME,
                      covariance: tuple[list[float], list[float]] | None = None) -> Odometry:
    """Core state (x, y, psi, u, v, r) at time t [s] -> nav_msgs/Odometry (non-finite refused);
    ``covariance`` (pose, twist: 36 each, :func:`odometry_covariance`) or None for zeros."""
    _outgoing_finite("state", x)
    msg = Odometry()
    if covariance is not None:
        msg.pose.covariance = [float(v) for v in covariance[0]]
        msg.twist.covariance = [float(v) for v in covariance[1]]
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


def state_to_transform(x, t: float, world_frame=WORLD_FRAME, body_frame=BODY_FRAME) -> TransformStamped:
    """Core state (x, y, psi, ...) at time t [s] -> geometry_msgs/TransformStamped ``world_frame`` ->
    ``body_frame`` (the vehicle's pose in the world: translation (x, y, 0), rotation yaw psi), as a
    localisation or a simulator bridge puts on /tf (non-finite refused)."""
    _outgoing_finite("state", x[:3])
    msg = TransformStamped()
    msg.header.stamp = sec_to_time(t)
    msg.header.frame_id = world_frame
    msg.child_frame_id = body_frame
    msg.transform.translation.x = float(x[0])
    msg.transform.translation.y = float(x[1])
    msg.transform.rotation = quaternion_from_yaw(float(x[2]))
    return msg


def state_from_odometry(msg: Odometry, world_frame: str | None = WORLD_FRAME, *,
                        limits: InputLimits = DEFAULT_INPUT_LIMITS,
                        body_frame: str | None = None) -> np.ndarray:
    """nav_msgs/Odometry -> core state (x, y, psi, u, v, r); rejects non-finite, framed wrongly (header in
    another frame than ``world_frame``; child_frame_id empty, or not ``body_frame`` when given), outside
    the work area, or faster than ``limits``."""
    _frame("header.frame_id", msg.header.frame_id, world_frame)
    _frame("child_frame_id", msg.child_frame_id, body_frame, "body_frame")
    pose = msg.pose.pose
    p = pose.position
    tw = msg.twist.twist
    x, y = p.x, p.y
    if not _inside(x, y, limits):
        _position("pose.pose.position", x, y, limits)
    psi = yaw_from_quaternion(pose.orientation, "pose.pose.orientation")
    linear = tw.linear
    u, v, r = linear.x, linear.y, tw.angular.z
    speed, rate = limits.max_speed, limits.max_yaw_rate
    if not (abs(u) <= speed and abs(v) <= speed and abs(r) <= rate):  # NaN compares false
        _at_most("twist.twist.linear.x", u, speed, "m/s", "max_speed")
        _at_most("twist.twist.linear.y", v, speed, "m/s", "max_speed")
        _at_most("twist.twist.angular.z", r, rate, "rad/s", "max_yaw_rate")
    return np.array([x, y, psi, u, v, r])


def world_velocity(x) -> tuple[float, float]:
    """(ẋ, ẏ) [m/s] in the world frame of a state with body velocities (u, v) (FLU -> ENU)."""
    rates = body_to_world_rate(x[2], x[3:6], NUMPY)
    return float(rates[0]), float(rates[1])


# --- Plan <-> Path ------------------------------------------------------------------------------


def _outgoing_plan(plan: Plan) -> tuple[list[float], list[float]]:
    """A plan's times [s] and its poses' (x [m], y [m], ψ [rad]) rows flattened, as the floats put on
    the wire. A Plan refuses non-finite values when built; one changed in place after that is refused
    here, as every outgoing state is (:func:`_outgoing_finite`)."""
    times = _outgoing_finite("plan", plan.times.tolist())
    return times, _outgoing_finite("plan", plan.poses.ravel().tolist())


def path_stamp(plan: Plan) -> Time:
    """The header stamp of the plan's Path: its first pose's time."""
    return sec_to_time(float(plan.times[0]))


def plan_to_path(plan: Plan, world_frame=WORLD_FRAME) -> Path:
    """Core Plan -> nav_msgs/Path; each pose stamped with its planned time, header with the first
    (a non-finite value refused). ``wire.PathWire`` gives this message's bytes."""
    times, flat = _outgoing_plan(plan)
    msg = Path()
    msg.header.frame_id = world_frame
    msg.header.stamp = path_stamp(plan)
    for k, t in enumerate(times):
        x, y, psi = flat[3 * k:3 * k + 3]
        pose = PoseStamped()
        pose.header.frame_id = world_frame
        pose.header.stamp = sec_to_time(t)
        pose.pose.position.x = x
        pose.pose.position.y = y
        pose.pose.orientation = quaternion_from_yaw(psi)
        msg.poses.append(pose)
    return msg


def station_plan(pose, t: float) -> Plan:
    """A one-pose plan: "hold this pose (x [m], y [m], ψ [rad]) from t [s] on" (the planner's stop)."""
    return Plan([t], np.asarray(pose, dtype=float).reshape(1, 3))


def path_poses_from_msg(msg: Path, world_frame: str | None = WORLD_FRAME, *,
                        limits: InputLimits = DEFAULT_INPUT_LIMITS):
    """nav_msgs/Path -> (stamps (K,) [s], poses (K, 3)); rejects empty, non-finite, outside the work
    area, unordered stamps.

    All-zero stamps are accepted (a path from a planner that does not time it): the tracker then
    time-parameterises it at a nominal speed.
    """
    _frame("header.frame_id", msg.header.frame_id, world_frame)
    if len(msg.poses) == 0:
        raise MessageRejected("poses", [], "empty path")
    stamps = np.empty(len(msg.poses))
    poses = np.empty((len(msg.poses), 3))
    # Every check as below, in this order; a pose's field names are built only when a check refuses.
    for i, ps in enumerate(msg.poses):
        header = ps.header
        frame_id = header.frame_id
        if frame_id and not _frame_ok(frame_id, world_frame):
            _frame(f"poses[{i}].header.frame_id", frame_id, world_frame)
        stamps[i] = time_to_sec(header.stamp)
        pose = ps.pose
        position = pose.position
        x, y = position.x, position.y
        if not _inside(x, y, limits):
            _position(f"poses[{i}].pose.position", x, y, limits)
        poses[i, 0], poses[i, 1] = x, y
        try:
            poses[i, 2] = yaw_from_quaternion(pose.orientation)
        except MessageRejected:
            yaw_from_quaternion(pose.orientation, f"poses[{i}].pose.orientation")  # refuses, naming the pose
            raise
    if np.any(stamps != 0.0):
        steps = np.diff(stamps)
        if np.any(steps <= 0.0):
            i = int(np.argmax(steps <= 0.0)) + 1
            raise MessageRejected(
                f"poses[{i}].header.stamp", float(stamps[i]), "stamps not strictly increasing"
            )
    return stamps, poses


def plan_from_path_msg(msg: Path, world_frame: str | None = WORLD_FRAME, *,
                       limits: InputLimits = DEFAULT_INPUT_LIMITS) -> Plan:
    """nav_msgs/Path message with strictly increasing stamps -> core Plan (inputs derived downstream).

    Refuses a path with all stamps zero; the tracker instead re-times one from its stamps and poses
    (:func:`auv_core.reference.plan_from_stamped_poses`)."""
    stamps, poses = path_poses_from_msg(msg, world_frame, limits=limits)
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


def obstacles_from_markers(msg: MarkerArray, world_frame: str | None = WORLD_FRAME, *,
                           limits: InputLimits = DEFAULT_INPUT_LIMITS, position_sigma: float = 0.0,
                           velocity_sigma: float = 0.0):
    """MarkerArray in the convention above -> list[ObstacleState], sorted by id.

    Markers of other namespaces are ignored, so an array that also carries other visuals works.
    Centres must lie in the work area, radii and speeds within ``limits``. A marker has no covariance:
    each obstacle carries ``position_sigma`` [m] and ``velocity_sigma`` [m/s], the σ the receiver
    knows its source's estimates to have (0: exact, the ground truth).
    """
    centers, radii, velocities = {}, {}, {}
    # Every check as below, in this order; a field's name is built only when its check refuses.
    for i, m in enumerate(msg.markers):
        if m.action in (Marker.DELETEALL, Marker.DELETE):
            continue
        ns = m.ns
        if ns == OBSTACLE_NS:
            frame_id = m.header.frame_id
            if not _frame_ok(frame_id, world_frame):
                _frame(f"markers[{i}].header.frame_id", frame_id, world_frame)
            if m.type != Marker.CYLINDER:
                raise MessageRejected(f"markers[{i}].type", m.type, "obstacle marker must be CYLINDER")
            position = m.pose.position
            cx, cy = position.x, position.y
            if not _inside(cx, cy, limits):
                _position(f"markers[{i}].pose.position", cx, cy, limits)
            diameter = m.scale.x
            if not math.isfinite(diameter):
                _finite(f"markers[{i}].scale.x", diameter)
            if diameter <= 0.0:
                raise MessageRejected(f"markers[{i}].scale.x", diameter, "obstacle radius must be > 0")
            if 0.5 * diameter > limits.max_obstacle_radius:
                raise MessageRejected(f"markers[{i}].scale.x", diameter,
                                      f"obstacle radius beyond {limits.max_obstacle_radius:g} m "
                                      f"(input_limits.max_obstacle_radius)")
            if m.id in centers:
                raise MessageRejected(f"markers[{i}].id", m.id, "duplicate obstacle id")
            centers[m.id] = (cx, cy)
            radii[m.id] = 0.5 * diameter
        elif ns == VELOCITY_NS:
            points = m.points
            if len(points) != 2:
                raise MessageRejected(f"markers[{i}].points", len(points), "velocity arrow needs 2 points")
            a, b = points
            vals = [a.x, a.y, b.x, b.y]
            if not all(map(math.isfinite, vals)):
                vals = [
                    _finite(f"markers[{i}].points[{k}].{c}", getattr(p, c))
                    for k, p in enumerate((a, b))
                    for c in ("x", "y")
                ]
            velocity = (vals[2] - vals[0], vals[3] - vals[1])
            speed = math.hypot(*velocity)  # inf when the difference overflows: refused below
            if not speed <= limits.max_obstacle_speed:
                raise MessageRejected(f"markers[{i}].points", speed,
                                      f"obstacle speed beyond {limits.max_obstacle_speed:g} m/s "
                                      f"(input_limits.max_obstacle_speed)")
            velocities[m.id] = velocity
    return [
        ObstacleState(int(oid), centers[oid], radii[oid], velocities.get(oid, (0.0, 0.0)), position_sigma,
                      velocity_sigma)
        for oid in sorted(centers)
    ]



# --- sonar scans <-> sensor_msgs/LaserScan ------------------------------------------------------

#: Most beams accepted in one scan (auv_core.sonar.MAX_BEAMS) and the farthest range [m].
MAX_SCAN_BEAMS, MAX_SCAN_RANGE_M = MAX_BEAMS, MAX_RANGE_M


def scan_to_laserscan(scan: Scan, body_frame=BODY_FRAME) -> LaserScan:
    """A sonar scan -> sensor_msgs/LaserScan in the body frame, stamped ``scan.t`` (REP-117 values:
    ±inf and NaN as they are; everything else finite)."""
    n = len(scan.ranges)
    angle_min, increment, range_min, range_max = _outgoing_finite(
        "scan", (scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max))
    return LaserScan(
        header=Header(stamp=sec_to_time(scan.t), frame_id=body_frame),
        angle_min=angle_min, angle_max=angle_min + increment * (n - 1), angle_increment=increment,
        time_increment=0.0, scan_time=0.0, range_min=range_min, range_max=range_max,
        ranges=[float(r) for r in scan.ranges])


def scan_from_laserscan(msg: LaserScan, body_frame: str | None = BODY_FRAME) -> Scan:
    """sensor_msgs/LaserScan -> a sonar Scan, validated: the configured body frame, finite angles with
    angle_increment > 0 and angle_max = angle_min + (n − 1)·angle_increment, a span ≤ 2π, 2..4096
    beams, 0 ≤ range_min < range_max ≤ 1000 m. Ranges per REP-117: +inf no return, −inf too close,
    NaN invalid, a finite value outside [range_min, range_max] invalid (all kept, and ignored by the
    tracker)."""
    _frame("scan.header.frame_id", msg.header.frame_id, body_frame, role="body_frame")
    angle_min = _finite("scan.angle_min", float(msg.angle_min))
    angle_max = _finite("scan.angle_max", float(msg.angle_max))
    inc = _finite("scan.angle_increment", float(msg.angle_increment))
    if not inc > 0.0:
        raise MessageRejected("scan.angle_increment", inc, "must be > 0 (beams counter-clockwise)")
    n = len(msg.ranges)
    if not 2 <= n <= MAX_SCAN_BEAMS:
        raise MessageRejected("scan.ranges", f"{n} beams", f"expected 2..{MAX_SCAN_BEAMS} beams")
    if abs(angle_min + inc * (n - 1) - angle_max) > 0.5 * inc + 1e-6:
        raise MessageRejected("scan.angle_max", angle_max,
                              f"{n} beams from angle_min {angle_min:g} by {inc:g} rad end at "
                              f"{angle_min + inc * (n - 1):g} rad")
    if inc * n > 2.0 * math.pi + 1e-6 or abs(angle_min) > 2.0 * math.pi:
        raise MessageRejected("scan.angle_increment", inc, f"{n} beams span more than 2π")
    range_min = _finite("scan.range_min", float(msg.range_min))
    range_max = _finite("scan.range_max", float(msg.range_max))
    if not 0.0 <= range_min < range_max <= MAX_SCAN_RANGE_M:
        raise MessageRejected("scan.range_max", range_max,
                              f"need 0 <= range_min ({range_min:g}) < range_max <= {MAX_SCAN_RANGE_M:g} m")
    return Scan(time_to_sec(msg.header.stamp), angle_min, inc, range_min, range_max,
                np.asarray(msg.ranges, dtype=float))


# --- wrench <-> τ -------------------------------------------------------------------------------


def tau_to_wrench(tau, t: float, body_frame=BODY_FRAME) -> WrenchStamped:
    """Body-frame generalised force (τ_u [N], τ_v [N], τ_r [N m]) -> WrenchStamped."""
    values = _outgoing_finite("tau", tau)
    msg = WrenchStamped()
    msg.header.stamp = sec_to_time(t)
    msg.header.frame_id = body_frame
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = values
    return msg


def tau_from_wrench(msg: WrenchStamped, body_frame: str | None = BODY_FRAME, *,
                    limits: InputLimits = DEFAULT_INPUT_LIMITS) -> np.ndarray:
    """WrenchStamped -> (τ_u, τ_v, τ_r); the out-of-plane components are ignored (3-DOF model); a
    component beyond ``limits`` is refused."""
    _frame("header.frame_id", msg.header.frame_id, body_frame, "body_frame")
    w = msg.wrench
    return np.array(
        [
            _at_most("wrench.force.x", w.force.x, limits.max_force, "N", "max_force"),
            _at_most("wrench.force.y", w.force.y, limits.max_force, "N", "max_force"),
            _at_most("wrench.torque.z", w.torque.z, limits.max_torque, "N m", "max_torque"),
        ]
    )


# --- thruster forces <-> thrust_cmd --------------------------------------------------------------

#: The label of a thrust_cmd's one layout dimension: entries are thruster forces in newtons.
THRUST_LABEL = "thruster_force_N"


def thrust_to_msg(forces) -> Float64MultiArray:
    """Per-thruster forces f [N] (thrust-matrix column order) -> Float64MultiArray with the labelled
    layout (non-finite refused)."""
    values = _outgoing_finite("thrust", forces)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=THRUST_LABEL, size=len(values), stride=len(values))]
    msg.layout.data_offset = 0
    msg.data = values
    return msg


def thrust_from_msg(msg: Float64MultiArray, n_thrusters: int, *,
                    limits: InputLimits = DEFAULT_INPUT_LIMITS) -> np.ndarray:
    """Float64MultiArray in the thrust_cmd layout -> forces f [N] of the ``n_thrusters`` thrusters;
    rejects another layout (label, size, stride, offset), another number of entries, a non-finite force or
    one beyond ``limits.max_force`` (a thruster force, same unit and parameter as a wrench's)."""
    dims = list(msg.layout.dim)
    if len(dims) != 1:
        raise MessageRejected("layout.dim", len(dims), f"thrust_cmd has one dimension ({THRUST_LABEL!r})")
    dim = dims[0]
    if dim.label != THRUST_LABEL:
        raise MessageRejected("layout.dim[0].label", dim.label, f"expected {THRUST_LABEL!r} (newtons)")
    if dim.size != n_thrusters or dim.stride != n_thrusters:
        raise MessageRejected("layout.dim[0].size", (dim.size, dim.stride),
                              f"expected size = stride = {n_thrusters} thrusters")
    if msg.layout.data_offset != 0:
        raise MessageRejected("layout.data_offset", msg.layout.data_offset, "expected 0")
    if len(msg.data) != n_thrusters:
        raise MessageRejected("data", len(msg.data), f"expected {n_thrusters} entries, one per thruster")
    return np.array([_at_most(f"data[{j}]", float(v), limits.max_force, "N", "max_force")
                     for j, v in enumerate(msg.data)])


def pose_from_pose_stamped(msg: PoseStamped, world_frame: str | None = WORLD_FRAME, *,
                           limits: InputLimits = DEFAULT_INPUT_LIMITS) -> np.ndarray:
    """geometry_msgs/PoseStamped -> (x, y, psi) in the world frame (a goal, inside the work area)."""
    _frame("header.frame_id", msg.header.frame_id, world_frame)
    p = msg.pose.position
    x, y = _position("pose.position", p.x, p.y, limits)
    return np.array([x, y, yaw_from_quaternion(msg.pose.orientation, "pose.orientation")])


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
