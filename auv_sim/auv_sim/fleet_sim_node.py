"""auv_fleet_sim node: every vehicle of a fleet scene in one simulation, lock-step (docs/FLEETS.md).

One plant per vehicle (``auv_core.simulator.Simulator`` from the vehicle's own ``Mission``), one
``/clock``. Per vehicle ``<name>``: publishes ``<name>/odom``, ``<name>/obstacles`` (the scene's obstacles
and every other vehicle as an obstacle: position, radius = hull + ``vehicle_margin``, velocity; id
``VEHICLE_OBSTACLE_ID_BASE + index``) and its ``/tf`` (``map`` → ``<name>/base_link``); reads
``<name>/cmd_wrench`` (frame ``<name>/base_link``) through ``auv_msgs_py.inbox``, stamps checked against
the simulated time, the first tracker per vehicle listened to.

Lock-step: step k is published for every vehicle, then the node waits until each vehicle's wrench stamped t_k
has come, integrates all plants over [t_k, t_k + T] and checks every pair of vehicles at each plant substep
(``fleet.pair_clearance``), like obstacle contacts. While a wrench is awaited the step's messages go out
again, unchanged, every ``resend_after_s`` (``auv_msgs_py.lockstep``). A vehicle whose wrench does not come
within ``command_timeout_s`` (wall) ends the node naming it. It stops at the scene's duration, at the first
collision (``stop_on_collision``), or once every vehicle has been within ``stop_at_goal_m`` of its target.
After each published step ``outcome_file`` (if set) holds the truth as JSON: ``t``, ``stamp_ns``, ``steps``,
``finished``, ``finish_reason`` (goal, duration, collision), ``vehicles`` (per vehicle: name, state, target,
distance_to_target_m, min_clearance_m, collided, collisions — the obstacle ids and vehicle names touched —,
reached_at_s), ``min_inter_vehicle_m``, ``inter_vehicle_collisions``, ``wall_since_first_step_s``.

The sonar (``sonar.*``, the single simulator's ``SonarParams``; off by default; docs/SENSING.md): with
``sonar.enabled`` each vehicle ``<name>`` has one, publishing ``<name>/sonar`` (sensor_msgs/LaserScan in
``<name>/base_link``, stamped with the step, at its rate) that scans the scene's obstacles **and the
other vehicles' hulls** at their true positions (``fleet.hull_circles``); vehicle i's sonar is seeded
``sonar.seed + i``. Step 0 then waits for ``expected_obstacle_subscribers`` on each ``<name>/sonar``
instead of ``<name>/obstacles`` (the planners read the scans).

The classic single-vehicle scene is the job of ``auv_sim_node``; this node refuses a scene without a
``vehicles`` list (exit 2).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from visualization_msgs.msg import MarkerArray

from auv_core.backend import NUMPY
from auv_core.config import Timing, Vehicle
from auv_core.fleet import fleet_missions, hull_circles, pair_clearance, vehicle_obstacle
from auv_core.mission import Mission
from auv_core.models import body_to_world_rate
from auv_core.scene import load_scene
from auv_core.simulator import SimParams, Simulator
from auv_core.sonar import SEED_MAX
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py import topics
from auv_msgs_py.conversions import InputLimits
from auv_msgs_py.frames import Frames
from auv_msgs_py.inbox import InboxParams, Inputs
from auv_msgs_py.lockstep import StepResend
from auv_msgs_py.node_runtime import ControlLoop, FatalNodeError, NodeGroups, main_for, steady_clock
from auv_msgs_py.params import declare_dataclass, refuse_undeclared
from auv_msgs_py.processes import write_json_atomic
from auv_msgs_py.tf import tf_message, tf_publisher
from auv_msgs_py.wire import ClockWire, ObstacleWire, OdometryWire

TASK = "simulation"


@dataclass(frozen=True)
class FleetSimParams:
    """Node-level settings of the fleet simulator (each plant's own are ``SimParams``)."""

    scene: str = "swap4"  # shipped fleet scene name or path to a scene YAML file with a vehicles list
    command_timeout_s: float = 10.0  # wall s to wait for a step's wrenches before giving up
    startup_timeout_s: float = 180.0  # wall s to wait for the first wrenches (solvers build)
    #: wall s without every wrench of a step before its messages go out again, unchanged (0: never)
    resend_after_s: float = 2.0
    #: lockstep: the same for step 0, the step a reader that matched late misses, sooner: its own work
    #: is ~20 ms here, and a lost step 0 then costs this, not resend_after_s (resend_after_s 0: never)
    step0_resend_after_s: float = 0.25
    expected_subscribers: int = 2  # odom subscribers per vehicle to see before step 0 (0: at once)
    expected_obstacle_subscribers: int = 1  # obstacle subscribers per vehicle before step 0
    stop_at_goal_m: float = 0.0  # > 0: stop once every vehicle has been this close to its target [m]
    stop_on_collision: bool = True  # stop at the first collision (obstacle or vehicle)
    vehicle_margin: float = Mission.tracking_margin  # [m] added to a vehicle's hull as the others see it
    outcome_file: str = ""  # non-empty: the truth after each published step (JSON, module docstring)

    def __post_init__(self):
        for name in ("command_timeout_s", "startup_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("resend_after_s", "step0_resend_after_s"):
            if not (isinstance(getattr(self, name), (int, float)) and 0.0 <= getattr(self, name) <= 60.0):
                raise ValueError(f"{name} must be in [0, 60] s, got {getattr(self, name)!r}")
        for name in ("stop_at_goal_m", "vehicle_margin"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"{name} must be >= 0 and finite, got {getattr(self, name)!r}")
        for name in ("expected_subscribers", "expected_obstacle_subscribers"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


@dataclass
class _Vehicle:
    """One vehicle's plant and wiring."""

    index: int
    name: str
    mission: Mission
    sim: Simulator
    frames: Frames
    odom_pub: Any = None
    obstacle_pub: Any = None
    sonar_pub: Any = None  # <name>/sonar when sonar.enabled
    obstacle_wire: Any = None  # its obstacles and odometry as bytes (auv_msgs_py.wire)
    odom_wire: Any = None
    wrench: Any = None  # its Inbox
    tau: np.ndarray | None = None  # this step's wrench, once it has come
    reached_at: float | None = None
    touched: list[str] = field(default_factory=list)


class FleetSimNode(Node):
    def __init__(self):
        super().__init__("auv_fleet_sim",
                         parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, False)])
        read_only = ("*",)
        self.cfg = declare_dataclass(self, FleetSimParams, read_only=read_only)
        self.limits = declare_dataclass(self, InboxParams, read_only=read_only)
        self.input_limits = declare_dataclass(self, InputLimits, prefix="input_limits.", read_only=read_only)
        declared = declare_dataclass(self, SimParams, read_only=read_only)
        self.scene = load_scene(self.cfg.scene)
        if not self.scene.is_fleet:
            raise ValueError(f"parameter scene: {self.cfg.scene!r} has no 'vehicles' list (a single-vehicle "
                             f"scene is auv_sim_node's)")
        missions = fleet_missions(
            self.scene, vehicle=Vehicle(declared.falcon, declared.auv_radius),
            timing=Timing(period=declared.dt, plant_substeps=declared.substeps),
            sim={"thruster_saturation": declared.thruster_saturation,
                 "thruster_time_constant": declared.thruster_time_constant,
                 "current": declared.current, "sensing": declared.sensing})
        sonar = declared.sonar
        self.groups = NodeGroups()
        self.loop = ControlLoop(self, self.groups.control, on_error=self._step_error)
        self.t = 0.0  # the simulated time [s], the one clock the plants have (the wrenches' stamps)
        self.inputs = Inputs(self, self.limits, self.loop, self.groups.inputs, now=lambda: self.t)
        self.vehicles: list[_Vehicle] = []
        for i, (spec, mission) in enumerate(zip(self.scene.vehicles, missions, strict=True)):
            frames = Frames(topics.WORLD_FRAME, f"{spec.name}/{topics.BODY_FRAME}")
            # Vehicle i's sonar draws its own noise (seed + i): n sonars of one seed would err alike.
            plant = replace(mission.sim_params, sonar=replace(sonar, seed=(sonar.seed + i) % (SEED_MAX + 1)))
            v = _Vehicle(i, spec.name, mission, Simulator(mission.scene, plant), frames,
                         obstacle_wire=ObstacleWire(frames.world), odom_wire=OdometryWire(frames))
            v.odom_pub = self.create_publisher(Odometry, f"{spec.name}/{topics.ODOM}", topics.CONTROL_QOS)
            v.obstacle_pub = self.create_publisher(MarkerArray, f"{spec.name}/{topics.OBSTACLES}",
                                                   topics.CONTROL_QOS)
            if sonar.enabled:
                v.sonar_pub = self.create_publisher(LaserScan, f"{spec.name}/{topics.SONAR}",
                                                    topics.CONTROL_QOS)
            v.wrench = self.inputs.inbox(
                WrenchStamped, f"{spec.name}/{topics.WRENCH}",
                partial(cv.tau_from_wrench, body_frame=frames.body, limits=self.input_limits),
                topics.INPUT_QOS, name=f"{spec.name}.wrench", on_value=partial(self._on_wrench, i))
            self.vehicles.append(v)
        self.inputs.verify_sources()
        self.pairs = [(a, b) for a in self.vehicles for b in self.vehicles if a.index < b.index]
        self.min_inter = min((pair_clearance(a.sim.substep_positions[-1:], b.sim.substep_positions[-1:],
                                             a.sim.radius, b.sim.radius) for a, b in self.pairs),
                             default=math.inf)
        self.touching: set[tuple[int, int]] = set()
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, 10)
        self.clock_wire = ClockWire()
        self.status_wire = diag.OwnStatusWire(self, TASK, "task", diag.DEFAULT_HARDWARE_ID)
        self.tf_pub = tf_publisher(self)
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.DIAGNOSTICS_QOS)
        self.started = self.finished = False
        self.resend = StepResend(self.cfg.resend_after_s, self.cfg.step0_resend_after_s)
        self.finish_reason = ""
        self.first_step_wall: float | None = None
        self.wait_since = time.monotonic()
        self.create_timer(0.05, self._watch, clock=steady_clock(), callback_group=self.groups.watchdog)
        refuse_undeclared(self)
        self.get_logger().info(
            f"fleet scene {self.scene.name!r}: {len(self.vehicles)} vehicles "
            f"({', '.join(v.name for v in self.vehicles)}), {len(self.scene.obstacles)} obstacles, dt "
            f"{declared.dt} s x {declared.substeps} substeps, lock-step")

    # --- publishing -----------------------------------------------------------------------------

    def _publish_state(self):
        t = self.t
        step = [(self.clock_pub, self.clock_wire.serialized(t))]
        seen = []
        for v in self.vehicles:
            m = v.sim.measure_held()
            rates = body_to_world_rate(m[2], m[3:6], NUMPY)
            seen.append((m, (float(rates[0]), float(rates[1]))))
        transforms = []
        sims = [v.sim for v in self.vehicles]
        for v in self.vehicles:
            others = [vehicle_obstacle(o.index, t, seen[o.index][0][:2], seen[o.index][1],
                                       o.sim.radius + self.cfg.vehicle_margin)[0]
                      for o in self.vehicles if o is not v]
            step.append((v.obstacle_pub, v.obstacle_wire.serialized(v.sim.measured_obstacles() + others, t)))
            # Its sonar: the scene's obstacles and the other vehicles' hulls, true, in its body frame.
            scan = v.sim.scan(hull_circles(sims, v.index)) if v.sonar_pub is not None else None
            if scan is not None:
                step.append((v.sonar_pub, cv.scan_to_laserscan(scan, v.frames.body)))
            step.append((v.odom_pub, v.odom_wire.serialized(seen[v.index][0], t)))
            transforms.extend(tf_message(seen[v.index][0], t, v.frames).transforms)
        msg = tf_message(self.vehicles[0].sim.measure_held(), t, self.vehicles[0].frames)
        msg.transforms = transforms
        step.append((self.tf_pub, msg))
        self.resend.publish(step, time.monotonic())
        collided = any(v.sim.collided or v.touched for v in self.vehicles)
        values = {"sim_time_s": t, "steps": self.vehicles[0].sim.steps, "finished": self.finished,
                  "min_inter_vehicle_m": self.min_inter, "inter_vehicle_collisions": len(self.touching),
                  "step_resends": self.resend.steps}
        for v in self.vehicles:
            values[f"{v.name}.true_state"] = ",".join(repr(float(x)) for x in v.sim.x)
            values[f"{v.name}.min_clearance_m"] = v.sim.min_clearance
        self.diag_pub.publish(self.status_wire.serialized(
            diag.ERROR if collided else diag.OK, "collision" if collided else
            ("finished" if self.finished else "running"), values, stamp=cv.sec_to_time(t)))
        self.wait_since = time.monotonic()
        self._write_outcome_file()

    def _write_outcome_file(self):
        if not self.cfg.outcome_file:
            return
        stamp = cv.sec_to_time(self.t)
        record = {
            "t": self.t, "stamp_ns": stamp.sec * 1_000_000_000 + stamp.nanosec,
            "steps": int(self.vehicles[0].sim.steps), "finished": self.finished,
            "finish_reason": self.finish_reason,
            "min_inter_vehicle_m": _finite(self.min_inter), "inter_vehicle_collisions": len(self.touching),
            "wall_since_first_step_s": 0.0 if self.first_step_wall is None
            else time.monotonic() - self.first_step_wall,
            "vehicles": [{
                "name": v.name, "state": [float(x) for x in v.sim.x],
                "target": [float(x) for x in v.mission.scene.target],
                "distance_to_target_m": float(v.sim.distance_to(v.mission.scene.target)),
                "min_clearance_m": _finite(v.sim.min_clearance),
                "collided": bool(v.sim.collided or v.touched),
                "collisions": [str(i) for i in sorted(v.sim.contact_ids)] + v.touched,
                "reached_at_s": v.reached_at} for v in self.vehicles],
            "pid": os.getpid(),
        }
        try:
            write_json_atomic(self.cfg.outcome_file, record)
        except OSError as err:
            raise FatalNodeError(f"cannot write outcome_file {self.cfg.outcome_file!r}: {err}") from None

    # --- lock-step ------------------------------------------------------------------------------

    def _watch(self):
        if not self.started:
            ready = self.cfg.expected_subscribers == 0 or all(
                v.odom_pub.get_subscription_count() >= self.cfg.expected_subscribers
                and (v.sonar_pub or v.obstacle_pub).get_subscription_count()
                >= self.cfg.expected_obstacle_subscribers
                and v.wrench.subscription.get_publisher_count() >= 1  # matched by our reader
                for v in self.vehicles)
            if ready:
                self.started = True
                self.loop.post("publish", self._publish_state)
            return
        if self.finished:
            return
        self.loop.post("resend", self._resend)  # in the control thread, where the steps are published
        steps = self.vehicles[0].sim.steps
        limit = self.cfg.startup_timeout_s if steps == 0 else self.cfg.command_timeout_s
        if time.monotonic() - self.wait_since > limit:
            missing = [v.name for v in self.vehicles if v.tau is None]
            raise FatalNodeError(f"lock-step: no cmd_wrench stamped t = {self.t:.3f} s from {missing} within "
                                 f"{limit:.1f} s (are their trackers running?)")

    def _resend(self):
        if not self.finished and self.resend.due(time.monotonic()) and self.resend.sent == 1:
            missing = [v.name for v in self.vehicles if v.tau is None]
            self.get_logger().warning(
                f"lock-step: no cmd_wrench stamped t = {self.t:.3f} s from {missing} after "
                f"{self.cfg.resend_after_s:g} s: publishing the step again", throttle_duration_sec=10.0)

    def _on_wrench(self, index: int, tau):
        if not self.started or self.finished:
            return
        v = self.vehicles[index]
        if abs(v.wrench.stamp - self.t) > 1e-6:
            return  # a command for another step: not this one's
        if v.tau is not None:
            # The first command of a step counts, as in auv_sim_node (which steps on it): while the
            # others' wrenches are awaited, this tracker's watchdog may trip and send a zero wrench
            # stamped the same step, which must not replace the real one.
            return
        v.tau = np.asarray(tau, dtype=float)
        if all(o.tau is not None for o in self.vehicles):
            self._advance()

    def _advance(self):
        if self.first_step_wall is None:
            self.first_step_wall = time.monotonic()
        for v in self.vehicles:
            v.sim.step(v.tau)
            v.tau = None
            if not np.all(np.isfinite(v.sim.x)):
                raise FatalNodeError(f"plant state of {v.name} became non-finite at t = {v.sim.t:.3f} s")
        self.t = self.vehicles[0].sim.t
        for a, b in self.pairs:
            gap = pair_clearance(a.sim.substep_positions, b.sim.substep_positions, a.sim.radius, b.sim.radius)
            self.min_inter = min(self.min_inter, gap)
            if gap < 0.0 and (a.index, b.index) not in self.touching:
                self.touching.add((a.index, b.index))
                a.touched.append(b.name)
                b.touched.append(a.name)
                self.get_logger().error(f"vehicles {a.name} and {b.name} touched before t = {self.t:.2f} s")
        tol = self.cfg.stop_at_goal_m
        for v in self.vehicles:
            if v.reached_at is None and tol > 0.0 and v.sim.distance_to(v.mission.scene.target) <= tol:
                v.reached_at = self.t
        if self.cfg.stop_on_collision and any(v.sim.collided or v.touched for v in self.vehicles):
            self.finished, self.finish_reason = True, "collision"
        elif tol > 0.0 and all(v.reached_at is not None for v in self.vehicles):
            self.finished, self.finish_reason = True, "goal"
        elif self.t >= self.scene.duration - 1e-9:
            self.finished, self.finish_reason = True, "duration"
        if self.finished:
            self.get_logger().info(f"fleet finished ({self.finish_reason}) at t = {self.t:.1f} s")
        self._publish_state()

    def _step_error(self, err: BaseException):
        raise FatalNodeError(f"fleet step at t = {self.t:.3f} s failed: {type(err).__name__}: {err}")

    def close(self):
        self.inputs.close()


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


main = main_for(FleetSimNode)

if __name__ == "__main__":
    main()
