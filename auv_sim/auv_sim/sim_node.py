"""auv_sim node: the Falcon plant and the scene's moving obstacles, over ROS.

Publishes ``/clock``, ``odom`` (nav_msgs/Odometry), ``obstacles`` (visualization_msgs/MarkerArray)
and ``/diagnostics``; applies the latest ``cmd_wrench`` (geometry_msgs/WrenchStamped, body frame).

Modes
- ``lockstep``: publishes step k, then waits for the wrench stamped with step k's time before it
  integrates the step. Deterministic and as fast as the controllers allow. While the wrench is
  awaited, the step's messages go out again, unchanged, every ``resend_after_s`` (a reader that
  matched too late to get them; ``auv_msgs_py.lockstep``). A command that does not come within
  ``command_timeout_s`` (wall clock) ends the node with a clear error, never a hang.
- ``realtime``: steps on a wall-clock timer (``real_time_factor``) with the latest wrench; a wrench
  older than ``stale_command_s`` of sim time is replaced by zero thrust (the vehicle coasts, and
  the diagnostics say so at WARN level).

Real water (issue 11, docs/WATER.md): ``current.*`` (a scene's own ``current`` field wins over these),
``thruster_time_constant``, ``thruster_saturation``, ``sensing.*`` and the plant's model ``falcon.*``
(the mission sets it to the mismatched plant when a profile asks) are validated parameters. ``odom``
carries what the controllers see — the state through the sensing model, a dropout holding the last
report, with the covariance filled from the σ — while the outcome file and the diagnostics carry the
true state, by which a mission's reach and clearance are judged.

The wrench input goes through ``auv_msgs_py.inbox``: its stamp is checked against the simulated time
(``max_stamp_age_s``, ``max_stamp_future_s``), only the first tracker is listened to
(``single_source``), rejections are counted in ``/diagnostics`` (detail: ``auv_sim/inputs``). An
unexpected exception in a step ends the node (status 3) naming it: a plant must not go on from a state
it could not compute.

Stack integration (issue 12, docs/INTEGRATION.md): a managed node (configure loads the scene and builds
the plant, activate starts stepping, deactivate stops it; ``autostart`` true by default); odometry,
obstacles and ``/tf`` (``world_frame`` → ``body_frame``, each step) in the configured frames; with
``command_input: thrusters`` the plant takes the per-thruster forces of ``thrust_cmd`` (τ = B f through
the plant's thrust matrix) instead of ``cmd_wrench`` — in lock-step a step then needs both this step's
wrench (its stamp says which step, ``thrust_cmd`` has none) and a ``thrust_cmd`` received since the
last step. Statuses ``<ns>/auv_sim: simulation`` / ``: inputs``, at most every ``diagnostics.period``
[s] of sim time unless the level changes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from auv_core.config import Timing, Vehicle
from auv_core.mission import Mission
from auv_core.models import thrust_to_wrench
from auv_core.scene import load_scene
from auv_core.simulator import SimParams, Simulator
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py import topics
from auv_msgs_py.conversions import InputLimits
from auv_msgs_py.diagnostics import DiagnosticsParams
from auv_msgs_py.frames import declare_frames
from auv_msgs_py.inbox import InboxParams, Inputs
from auv_msgs_py.lifecycle import ManagedNode
from auv_msgs_py.lockstep import StepResend
from auv_msgs_py.node_runtime import ControlLoop, FatalNodeError, NodeGroups, main_for, steady_clock
from auv_msgs_py.params import READ_ONLY_PARAMETERS, declare_dataclass, refuse_undeclared
from auv_msgs_py.processes import StatusFile
from auv_msgs_py.tf import tf_publisher
from auv_msgs_py.wire import ClockWire, ObstacleWire, OdometryWire, TransformWire

#: The diagnostics task of the simulator's own status.
TASK = "simulation"
#: The simulator's parameters are all read-only: a plant does not change under a running mission.
READ_ONLY = READ_ONLY_PARAMETERS["auv_sim"] + ("*",)
#: Wall s between two log lines naming what step 0 still waits for (and before the first).
START_REPORT_S = 5.0


@dataclass(frozen=True)
class SimNodeParams:
    """Node-level settings of the simulator (the plant's own are ``SimParams``)."""

    scene: str = "fig4"  # shipped scene name or path to a scene YAML file
    mode: str = "lockstep"  # "lockstep" or "realtime"
    real_time_factor: float = 1.0  # realtime mode: sim seconds per wall second
    command_timeout_s: float = 10.0  # lockstep: wall s to wait for a step's wrench before giving up
    stale_command_s: float = 0.6  # realtime: sim s after which the last wrench is dropped (coast)
    startup_timeout_s: float = 120.0  # lockstep: wall s to wait for the first wrench (solver builds)
    #: lockstep: wall s without this step's wrench before its messages are published again, unchanged,
    #: and again each resend_after_s after that (0: never; auv_msgs_py.lockstep)
    resend_after_s: float = 2.0
    #: lockstep: the same for step 0, the step a reader that matched late misses, sooner: its own work
    #: is ~20 ms here, and a lost step 0 then costs this, not resend_after_s (resend_after_s 0: never)
    step0_resend_after_s: float = 0.25
    expected_subscribers: int = 2  # odom subscribers to see before step 0 (0: start at once)
    expected_obstacle_subscribers: int = 1  # obstacle subscribers (the planner) to see before step 0
    stop_at_duration: bool = True  # stop stepping at the scene's duration
    stop_at_goal_m: float = 0.0  # > 0: stop stepping once this close to the scene's target [m]
    outcome_file: str = ""  # non-empty: the sim's truth as it steps (JSON, _write_outcome_file)
    #: Wall s between two rewrites of outcome_file at most (0: after every step); step 0, a collision,
    #: the last step and the node's shutdown are always written (processes.StatusFile).
    outcome_interval_s: float = 0.02
    command_input: str = "wrench"  # "wrench" (cmd_wrench) or "thrusters" (thrust_cmd forces, tau = B f)

    def __post_init__(self):
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime', got {self.mode!r}")
        if self.command_input not in ("wrench", "thrusters"):
            raise ValueError(f"command_input must be 'wrench' or 'thrusters', got {self.command_input!r}")
        for name in ("real_time_factor", "command_timeout_s", "stale_command_s", "startup_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if not (isinstance(self.outcome_interval_s, (int, float)) and 0.0 <= self.outcome_interval_s <= 60.0):
            raise ValueError(f"outcome_interval_s must be in [0, 60] s, got {self.outcome_interval_s!r}")
        for name in ("resend_after_s", "step0_resend_after_s"):
            if not (isinstance(getattr(self, name), (int, float)) and 0.0 <= getattr(self, name) <= 60.0):
                raise ValueError(f"{name} must be in [0, 60] s, got {getattr(self, name)!r}")
        if not (self.stop_at_goal_m >= 0.0):
            raise ValueError(f"stop_at_goal_m must be >= 0, got {self.stop_at_goal_m!r}")
        for name in ("expected_subscribers", "expected_obstacle_subscribers"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


class SimNode(ManagedNode):
    def __init__(self):
        super().__init__(
            "auv_sim", parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, False)]
        )
        self.frames = declare_frames(self)
        self.cfg = declare_dataclass(self, SimNodeParams, read_only=READ_ONLY)
        self.limits = declare_dataclass(self, InboxParams, read_only=READ_ONLY)
        self.input_limits = declare_dataclass(self, InputLimits, prefix="input_limits.", read_only=READ_ONLY)
        self.declared = declare_dataclass(self, SimParams, read_only=READ_ONLY)
        diag_cfg = declare_dataclass(self, DiagnosticsParams, prefix="diagnostics.",
                                     overrides={"naming": "task"}, read_only=READ_ONLY)
        self.naming = diag_cfg.naming
        self.hardware = diag.hardware_id(self, diag_cfg.hardware_id)
        self.status_wire = diag.OwnStatusWire(self, TASK, self.naming, self.hardware)  # the per-step status
        self.rate = diag.DiagnosticsRate(diag_cfg.period)
        self.sim = None
        self.outcome: StatusFile | None = None  # outcome_file's writer, once configured
        self.resend = StepResend(self.cfg.resend_after_s, self.cfg.step0_resend_after_s)
        self.active = False
        self.clock_pub = self.odom_pub = self.obstacle_pub = self.diag_pub = self.tf_pub = None
        self.sonar_pub = None
        self.groups = NodeGroups()
        self.loop = ControlLoop(self, self.groups.control, on_error=self._step_error)
        # The wrench's stamp is checked against the simulated time, the one clock the plant has.
        self.inputs = Inputs(self, self.limits, self.loop, self.groups.inputs,
                             now=lambda: self.sim.t if self.sim is not None else 0.0)
        self.wrench = self.inputs.inbox(
            WrenchStamped, topics.WRENCH,
            partial(cv.tau_from_wrench, body_frame=self.frames.body, limits=self.input_limits),
            topics.INPUT_QOS, name="wrench", on_value=self._on_wrench,
        )
        self.thrust = None
        if self.cfg.command_input == "thrusters":
            n = np.asarray(self.declared.falcon.thrust_matrix).shape[1]
            self.thrust = self.inputs.inbox(
                Float64MultiArray, topics.THRUST_CMD,
                partial(cv.thrust_from_msg, n_thrusters=n, limits=self.input_limits),
                topics.INPUT_QOS, name="thrust_cmd", on_value=self._on_thrust, stamp_of=None,
            )
        self.inputs.verify_sources()
        self.fresh_thrust = False  # a thrust_cmd received since the last step (lock-step, thrusters)
        self.started = False
        self.finished = False
        self.wait_since = time.monotonic()
        self.commands_missed = 0
        self.coasting = False
        # Stepping is the control group's (a flood of wrenches is checked in the input thread meanwhile).
        if self.cfg.mode == "lockstep":
            self.create_timer(0.05, self._fatal_on_error(self._lockstep_watch), clock=steady_clock(),
                              callback_group=self.groups.control)
        else:
            period = self.declared.dt / self.cfg.real_time_factor
            self.create_timer(period, self._fatal_on_error(self._realtime_tick), clock=steady_clock(),
                              callback_group=self.groups.control)
        self.create_timer(1.0, self._report_inputs, clock=steady_clock(), callback_group=self.groups.watchdog)
        refuse_undeclared(self)
        self.start()

    # --- lifecycle ------------------------------------------------------------------------------

    def configure_node(self):
        """Load the scene and build the plant; create the (lifecycle) publishers."""
        declared = self.declared
        self.scene = load_scene(self.cfg.scene)
        # Through the Mission, so a scene's auv_radius overrides the vehicle's exactly as everywhere else.
        # The node's falcon.* is the plant's model (the controllers have their own parameters).
        mission = Mission(self.scene, vehicle=Vehicle(declared.falcon, declared.auv_radius),
                          timing=Timing(period=declared.dt, plant_substeps=declared.substeps),
                          sim={"thruster_saturation": declared.thruster_saturation,
                               "thruster_time_constant": declared.thruster_time_constant,
                               "current": declared.current, "sensing": declared.sensing,
                               "sonar": declared.sonar})
        self.plant_params = mission.sim_params
        self.current_source = "scene" if self.scene.current is not None else "parameters"
        self.sim = Simulator(self.scene, self.plant_params)
        sensing = self.plant_params.sensing
        self.odom_covariance = cv.odometry_covariance(sensing.pose_sigma, sensing.twist_sigma)
        # The per-step messages as bytes patched in place (auv_msgs_py.wire): the same messages, ~5x cheaper.
        self.clock_wire = ClockWire()
        self.obstacle_wire = ObstacleWire(self.frames.world)
        self.odom_wire = OdometryWire(self.frames, self.odom_covariance)
        self.tf_wire = TransformWire(self.frames)
        self.started = self.finished = False
        # its counters are this run's, and this run's step 0 goes out again after step0_resend_after_s
        self.resend = StepResend(self.cfg.resend_after_s, self.cfg.step0_resend_after_s)
        self.__dict__.pop("_outcome_track", None)
        self.outcome = (StatusFile(self.cfg.outcome_file, self.cfg.outcome_interval_s)
                        if self.cfg.outcome_file else None)

        self.clock_pub = self.create_lifecycle_publisher(Clock, topics.CLOCK, 10)
        self.odom_pub = self.create_lifecycle_publisher(Odometry, topics.ODOM, topics.CONTROL_QOS)
        self.obstacle_pub = self.create_lifecycle_publisher(MarkerArray, topics.OBSTACLES, topics.CONTROL_QOS)
        # The sonar (sonar.enabled, docs/SENSING.md): LaserScan in the body frame at its rate.
        self.sonar_pub = (self.create_lifecycle_publisher(LaserScan, topics.SONAR, topics.CONTROL_QOS)
                          if self.plant_params.sonar.enabled else None)
        self.tf_pub = tf_publisher(self)
        self.diag_pub = self.create_lifecycle_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                        topics.DIAGNOSTICS_QOS)
        water = self.plant_params.current
        self.get_logger().info(
            f"scene {self.scene.name!r} ({len(self.scene.obstacles)} obstacles), mode {self.cfg.mode}, "
            f"dt {self.plant_params.dt} s x {self.plant_params.substeps} substeps, current "
            f"{list(water.velocity)} m/s (sigma {water.sigma}, from the {self.current_source}), thruster lag "
            f"{self.plant_params.thruster_time_constant} s, sensing "
            f"{'ideal' if sensing.is_ideal else 'noisy'}, input {self.cfg.command_input}, frames "
            f"{self.frames.world} -> {self.frames.body}"
        )

    def activate_node(self):
        self.wait_since = time.monotonic()
        self.active = True

    def deactivate_node(self):
        self.active = False  # stepping stops; the vehicle stays where it is

    def cleanup_node(self):
        for pub in (self.clock_pub, self.odom_pub, self.obstacle_pub, self.diag_pub, self.sonar_pub):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self.sonar_pub = None
        self.destroy_publisher(self.tf_pub)
        self.clock_pub = self.odom_pub = self.obstacle_pub = self.diag_pub = self.tf_pub = None
        self.sim = None

    def shutdown_node(self):
        self.active = False

    # --- publishing -----------------------------------------------------------------------------

    def _publish_state(self):
        t = self.sim.t
        # What the controllers see (noise, delay; a dropout holds the last report), not the truth.
        step = [(self.clock_pub, self.clock_wire.serialized(t)),
                (self.obstacle_pub, self.obstacle_wire.serialized(self.sim.measured_obstacles(), t))]
        scan = self.sim.scan() if self.sonar_pub is not None else None
        if scan is not None:
            step.append((self.sonar_pub, cv.scan_to_laserscan(scan, self.frames.body)))
        seen = self.sim.measure_held()
        step += [(self.odom_pub, self.odom_wire.serialized(seen, t)),
                 (self.tf_pub, self.tf_wire.serialized(seen, t))]
        self.resend.publish(step, time.monotonic())
        current = self.sim.current_velocity
        level, message = diag.OK, "finished" if self.finished else "running"
        if self.coasting:
            level, message = diag.WARN, "no fresh wrench: thrusters off, coasting"
        if self.sim.collided:
            level, message = diag.ERROR, "collision"
        # The last step is always reported (run_mission's summary reads it).
        if self.rate.due(t, level) or self.finished:
            self.diag_pub.publish(self.status_wire.serialized(
                level, message,
                {
                    "sim_time_s": t,
                    "steps": self.sim.steps,
                    "clearance_m": self.sim.clearance(),
                    "min_clearance_m": self.sim.min_clearance,
                    "collided": self.sim.collided,
                    "commands_missed": self.commands_missed,
                    "current": f"{current[0]:.6g},{current[1]:.6g}",
                    "true_state": ",".join(repr(float(v)) for v in self.sim.x),  # exact, for scoring
                    "odom_dropouts": self.sim.sensor.dropouts,
                    "step_resends": self.resend.steps,
                    **self.inputs.values(),
                    "mode": self.cfg.mode,
                    "command_input": self.cfg.command_input,
                    "finished": self.finished,
                },
                stamp=cv.sec_to_time(t)))
        self.wait_since = time.monotonic()
        self._write_outcome_file()

    def _advance(self, tau):
        if self.finished:
            return
        self.sim.step(tau)
        if not np.all(np.isfinite(self.sim.x)):
            # Cannot happen for a finite wrench; if it ever does, stop rather than publish NaN.
            raise FatalNodeError(f"plant state became non-finite at t = {self.sim.t:.3f} s: {self.sim.x}")
        if self.cfg.stop_at_duration and self.sim.t >= self.scene.duration - 1e-9:
            self.finished = True
            self.get_logger().info(f"scene duration {self.scene.duration} s reached; plant stopped")
        tol = self.cfg.stop_at_goal_m
        if tol > 0.0 and self.sim.distance_to(self.scene.target) <= tol:
            # The sim, not the mission script, decides the last step: runs end at the same step.
            self.finished = True
            self.get_logger().info(f"within {tol} m of the target at t = {self.sim.t:.1f} s; plant stopped")
        self._publish_state()

    def _write_outcome_file(self):
        """The simulator's own truth for whoever started it (parameter ``outcome_file``; "" = none).

        After each published step the file is rewritten atomically (temp + rename) with the state just
        published and the outcome so far, at most every ``outcome_interval_s`` of wall time (the newest
        step kept for the next write, or for the lock-step watch's within 50 ms) and always at step 0,
        at the step of a collision, at the last step and at shutdown; as JSON: ``t`` [s] and
        ``stamp_ns`` (the published stamp), ``steps``, ``state`` [x, y, psi, u, v, r], ``target``,
        ``distance_to_target_m``, ``clearance_m``, ``min_clearance_m``, ``collided`` (also between
        samples), ``collisions`` (entries into collision at published steps, >= 1 when collided),
        ``current_velocity`` [m/s ENU] and ``current_source`` ("scene" or "parameters"),
        ``odom_dropouts``, ``step_resends`` (steps so far published again: ``resend_after_s``),
        ``finished`` and ``finish_reason`` ("goal", "duration" or ""), ``mode``,
        ``pid``, ``step0_monotonic_s`` and ``monotonic_s`` (CLOCK_MONOTONIC [s] at
        step 0 and at this step's publication). A mission reads its result here, never from what is on
        the wire; the file survives a killed simulator with one of its last published steps (the last
        one when that was a collision or the end).
        """
        if self.outcome is None:
            return
        import os

        track = self.__dict__.setdefault("_outcome_track", {"inside": False, "entries": 0,
                                                            "step0": time.monotonic()})
        clearance = float(self.sim.clearance())
        if clearance < 0.0 and not track["inside"]:
            track["entries"] += 1
        track["inside"] = clearance < 0.0
        distance = float(self.sim.distance_to(self.scene.target))
        reason = ""
        if self.finished:
            tol = self.cfg.stop_at_goal_m
            reason = "goal" if tol > 0.0 and distance <= tol else "duration"
        stamp = cv.sec_to_time(self.sim.t)
        record = {
            "t": float(self.sim.t), "stamp_ns": stamp.sec * 1_000_000_000 + stamp.nanosec,
            "steps": int(self.sim.steps), "state": [float(v) for v in self.sim.x],
            "target": [float(v) for v in self.scene.target], "distance_to_target_m": distance,
            "clearance_m": clearance, "min_clearance_m": float(self.sim.min_clearance),
            "collided": bool(self.sim.collided),
            "current_velocity": [float(v) for v in self.sim.current_velocity],
            "current_source": self.current_source, "odom_dropouts": int(self.sim.sensor.dropouts),
            "step_resends": self.resend.steps,
            "collisions": max(track["entries"], 1 if self.sim.collided else 0),
            "finished": bool(self.finished), "finish_reason": reason, "mode": self.cfg.mode,
            "pid": os.getpid(), "step0_monotonic_s": track["step0"], "monotonic_s": time.monotonic(),
        }
        first = self.outcome.writes == 0
        self._outcome_write(self.outcome.offer, record,
                            force=first or self.finished or record["collisions"] != track.get("written", 0))
        track["written"] = record["collisions"]

    def _outcome_write(self, write, *args, **kwargs):
        try:
            write(*args, **kwargs)
        except OSError as err:
            raise FatalNodeError(f"cannot write outcome_file {self.cfg.outcome_file!r}: {err}") from None

    # --- lock-step ------------------------------------------------------------------------------

    def _ready(self) -> bool:
        """Start (publish step 0) once the expected odometry subscribers and a wrench publisher are
        matched: before that, messages would go nowhere and the first seconds would be unobserved.
        While it waits, every START_REPORT_S it logs what for."""
        if not self.active:
            return False
        if self.started:
            return True
        missing = self._start_missing()
        if missing:
            if time.monotonic() - self.wait_since >= START_REPORT_S:
                self.get_logger().warning(f"step 0 waits for {', '.join(missing)}",
                                          throttle_duration_sec=START_REPORT_S)
            return False
        self.started = True
        self._publish_state()
        return True

    def _start_missing(self) -> list[str]:
        """What step 0 still waits for, as phrases (empty: nothing)."""
        if self.cfg.expected_subscribers == 0:
            return []
        # Matched counts (DDS matching), not the graph: a reader the graph already lists may not be
        # matched yet, and would miss step 0; with the sonar, the planner reads the scans.
        obstacles = self.sonar_pub or self.obstacle_pub
        counts = [(self.odom_pub.get_subscription_count(), self.cfg.expected_subscribers,
                   f"{self.odom_pub.topic_name} readers"),
                  (obstacles.get_subscription_count(), self.cfg.expected_obstacle_subscribers,
                   f"{obstacles.topic_name} readers"),
                  (self.wrench.subscription.get_publisher_count(), 1, f"{self.wrench.resolved} publishers")]
        return [f"{what} ({n} of {need} matched)" for n, need, what in counts if n < need]

    def _lockstep_watch(self):
        if self.outcome is not None:
            self._outcome_write(self.outcome.flush_due)  # the last step, while the next one is awaited
        if not self._ready():
            return
        if self.finished:
            return
        limit = self.cfg.startup_timeout_s if self.sim.steps == 0 else self.cfg.command_timeout_s
        now = time.monotonic()
        waited = now - self.wait_since
        if self.resend.due(now) and self.resend.sent == 1:
            self.get_logger().warning(
                f"lock-step: no {self.resolve_topic_name(topics.WRENCH)} stamped t = {self.sim.t:.3f} s "
                f"after {waited:.1f} s: publishing the step again (every {self.cfg.resend_after_s:g} s)",
                throttle_duration_sec=10.0)
        if waited > limit:
            raise FatalNodeError(
                f"lock-step: no {self.resolve_topic_name(topics.WRENCH)} stamped "
                f"t = {self.sim.t:.3f} s within {limit:.1f} s (is the tracker running?)"
            )

    def _on_wrench(self, tau):
        if self.cfg.mode != "lockstep" or not self.active:
            return
        if not self.started or self.finished:
            return
        if abs(self.wrench.stamp - self.sim.t) > 1e-6:
            return  # a command for another step (late or early): not this step's
        if self.thrust is None:
            self._advance(tau)
        elif self.fresh_thrust:
            self._advance(self._thrust_wrench())
        # else: this step's thrust_cmd has not come yet; _on_thrust steps

    def _on_thrust(self, forces):
        self.fresh_thrust = True
        if self.cfg.mode != "lockstep" or not self.active or not self.started or self.finished:
            return
        stamp = self.wrench.stamp
        if stamp is not None and abs(stamp - self.sim.t) <= 1e-6:
            self._advance(self._thrust_wrench())  # this step's wrench came first

    def _thrust_wrench(self):
        """The wrench the latest thrust_cmd forces give, τ = B f [N, N, N m] (the plant's matrix)."""
        self.fresh_thrust = False
        return thrust_to_wrench(self.thrust.value, self.plant_params.falcon)

    def _step_error(self, err: BaseException):
        """An exception in a step (a callback of the control group): the plant cannot go on."""
        at = f"at t = {self.sim.t:.3f} s " if self.sim is not None else ""
        raise FatalNodeError(f"simulator step {at}failed: {type(err).__name__}: {err}")

    def _fatal_on_error(self, step):
        def guarded():
            try:
                step()
            except FatalNodeError:
                raise
            except Exception as err:
                self._step_error(err)

        guarded.__name__ = step.__name__
        return guarded

    def _report_inputs(self):
        if self.diag_pub is None:
            return
        self.inputs.check_graph()
        self.diag_pub.publish(diag.input_status(self, self.inputs, naming=self.naming,
                                                hardware=self.hardware))

    def close(self):
        if self.outcome is not None:
            try:
                self.outcome.flush()  # the last published step, whatever the interval
            except OSError as err:
                self.get_logger().error(f"cannot write outcome_file {self.cfg.outcome_file!r}: {err}")
        self.inputs.close()

    # --- real time ------------------------------------------------------------------------------

    def _realtime_tick(self):
        if not self._ready():
            return
        tau = self.wrench.value
        fresh = self.wrench.stamp is not None and self.sim.t - self.wrench.stamp <= self.cfg.stale_command_s
        if self.thrust is not None and tau is not None:
            # thrust_cmd has no stamp: it is as fresh as the wrench published with it
            fresh = fresh and self.thrust.value is not None
            tau = thrust_to_wrench(self.thrust.value, self.plant_params.falcon) if fresh else tau
        self.coasting = tau is None or not fresh
        if self.coasting:
            self.commands_missed += 1
            tau = np.zeros(3)  # no fresh command: thrusters off, the vehicle coasts
        self._advance(tau)


main = main_for(SimNode)

if __name__ == "__main__":
    main()
