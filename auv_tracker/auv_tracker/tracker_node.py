"""lmpc_tracker node: Algorithm 2 with messages (SPEC §6–§8).

Subscribes ``plan`` (nav_msgs/Path, any producer: stamps all zero are re-timed at a nominal speed)
and ``odom`` (nav_msgs/Odometry); on every odometry message runs one LMPC step and publishes
``cmd_wrench`` (geometry_msgs/WrenchStamped, body frame, stamped with the odometry's stamp) and
``/diagnostics`` (solve time, fallbacks, V, watchdog state, rejected inputs; with
``disturbance_estimation`` the estimate ``disturbance_estimate`` = "fx,fy,mz" [N, N, N m, body FLU] and
the observer's rejected measurements).

Without a path it holds station at the first good pose. With ``wait_for_planner`` (lock-step
runs) it computes step k only after the planner's ``planner_step`` note for step k and the plan
that note names, so a run is deterministic; if the planner falls silent for
``planner_wait_timeout_s`` it stops waiting and tracks what it has (then holds station at its end).
With ``compute_ahead`` (default), once it holds a plan, it computes step k on its odometry while the
note is on its way and publishes that wrench when the note comes, unless a new plan came with it: then
the tracker's state goes back to before (``LmpcTracker.snapshot``/``restore``) and the step is
computed on the new plan. The wrench is the same bit for bit either way; on the steps without a new
plan the planner's note is then all the tracker waits for.
An odometry repeated byte for byte (a lock-step simulator publishing its step again,
``auv_msgs_py.lockstep``) is answered again with the same wrench, if this node has answered it
(``answers_repeated``).
With no fresh odometry for ``odom_timeout_s`` (or a control step running that long) it publishes
zero thrust and reports ERROR until odometry returns. The watchdog runs on the steady clock and in its
own thread: with ``use_sim_time`` a dead simulator also stops the ROS clock, and a flood of input or a
stuck step must not keep it from firing.

Inputs go through ``auv_msgs_py.inbox`` (stamp window, size limit ``max_path_poses``, one source per
topic, counters and rates in ``/diagnostics``, detail in the ``lmpc_tracker/inputs`` status); the
control step runs in the control thread. No exception leaves a step: one in the tracker's step
applies sat(τ_h) (zero thrust if τ_h is not finite), counted (``step_exceptions``, ERROR).

Stack integration (issue 12, docs/INTEGRATION.md): a managed node (configure builds the tracker and the
thrust allocator, activate starts control, deactivate sends one zero wrench and zero ``thrust_cmd``;
``autostart`` true by default); frames from ``world_frame`` / ``body_frame`` / ``frame_prefix``; each
wrench is also allocated to the thrusters (``auv_core.allocation``, ``allocation.*`` and the
``falcon.thrust_matrix``) and published on ``thrust_cmd`` (allocation time ``allocation_ms`` in the
diagnostics); ``TrackerParams``, ``allocation.*`` and the node's timeouts change live (applied whole at
the next step, ``retunes`` counts them); statuses ``<ns>/lmpc_tracker: tracking`` / ``: inputs`` at
most every ``diagnostics.period`` [s] (sim time) unless the level changes, and also while every
odometry message is rejected.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Float64MultiArray, Header

from auv_core.allocation import AllocationParams, ThrustAllocator
from auv_core.ismc import IsmcGains
from auv_core.models import FalconParams
from auv_core.reference import PlanReference, extend_plan, has_own_timing, plan_from_stamped_poses
from auv_core.tracker import LmpcTracker, TrackerParams, TrackerSnapshot, TrackerStep
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py import topics
from auv_msgs_py.conversions import InputLimits
from auv_msgs_py.diagnostics import DiagnosticsParams
from auv_msgs_py.frames import declare_frames
from auv_msgs_py.inbox import HEADER_MAX_BYTES, PER_POSE_MAX_BYTES, InboxParams, Inputs, path_pose_count
from auv_msgs_py.lifecycle import ManagedNode
from auv_msgs_py.live_params import LiveParameters
from auv_msgs_py.node_runtime import ControlLoop, LockstepPeriodGuard, NodeGroups, main_for, steady_clock
from auv_msgs_py.params import READ_ONLY_PARAMETERS, declare_dataclass, refuse_undeclared
from auv_msgs_py.wire import ThrustWire, WrenchWire

#: planner_step notes kept while waiting for their step (older ones are dropped first).
MAX_ACKS = 64
#: Steady s between two repeats of the same answer at least (a step published again: _on_odom_repeat).
REANSWER_MIN_S = 0.1
#: Read-only beyond the suite's set: what the subscriptions' QoS and the inbox limits were built from,
#: the ISMC gains (the surface and its integral), the input limits and the diagnostics settings.
NODE_READ_ONLY = READ_ONLY_PARAMETERS["lmpc_tracker"] + (
    "wait_for_planner", "max_path_poses", "ismc.*", "input_limits.*", "diagnostics.*")
#: The diagnostics task of the tracker's own status (its inputs: ``diagnostics.INPUTS_TASK``).
TASK = "tracking"


@dataclass(frozen=True)
class TrackerNodeParams:
    """Node-level settings of the tracker (the controller's own are ``TrackerParams``)."""

    wait_for_planner: bool = False  # lock-step: compute step k after the planner's note for step k
    #: With wait_for_planner: compute step k on its odometry, before the note, and use it when the note
    #: brings no new plan (the same wrench; module docstring). False: compute it after the note.
    compute_ahead: bool = True
    planner_wait_timeout_s: float = 3.0  # wall s to wait for that note before tracking what we have
    odom_timeout_s: float = 1.0  # wall s without odometry before thrust is cut (watchdog)
    nominal_speed: float = 0.3  # m/s, for paths without timing (all stamps zero)
    nominal_yaw_rate: float = 0.5  # rad/s, likewise
    #: Continue each timed plan this long [s] past its end at its last (v, ω), so the tracker does not
    #: brake before every re-plan of a receding-horizon planner; the mission sets N·T for ours
    #: (auv_core.mission.Mission.plan_extension_s). The default 0 is SPEC §6, hold the last pose at rest:
    #: with an unknown planner, or none left alive, the vehicle must not run on past the last plan.
    #: Paths without timing (re-timed at the nominal speed) are complete paths, never continued.
    plan_extension_s: float = 0.0
    max_path_poses: int = 1000  # a plan with more poses is rejected before it is read (flood bound)

    def __post_init__(self):
        for name in ("planner_wait_timeout_s", "odom_timeout_s", "nominal_speed", "nominal_yaw_rate"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and np.isfinite(value)):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (self.plan_extension_s >= 0.0 and np.isfinite(self.plan_extension_s)):
            raise ValueError(f"plan_extension_s must be a finite number >= 0, got {self.plan_extension_s!r}")
        n = self.max_path_poses
        if isinstance(n, bool) or not (isinstance(n, int) and 1 <= n <= 1_000_000):
            raise ValueError(f"max_path_poses must be an integer in [1, 1000000], got {n!r}")


@dataclass(frozen=True)
class _Ahead:
    """A lock-step step computed before its planner note: its result and the tracker's state before it."""

    result: TrackerStep
    before: TrackerSnapshot


class TrackerNode(ManagedNode):
    def __init__(self):
        super().__init__("lmpc_tracker")
        self.frames = declare_frames(self)
        self.live = LiveParameters(self)
        self.cfg = self.live.declare("node", TrackerNodeParams, read_only=NODE_READ_ONLY)
        self.limits = declare_dataclass(self, InboxParams, read_only=("*",))
        self.input_limits = declare_dataclass(self, InputLimits, prefix="input_limits.", read_only=("*",))
        self.model = declare_dataclass(self, FalconParams, prefix="falcon.", read_only=("*",))
        self.gains = declare_dataclass(self, IsmcGains, prefix="ismc.", read_only=("*",))
        self.tracker_params = self.live.declare("tracker", TrackerParams, read_only=NODE_READ_ONLY)
        self.allocation_params = self.live.declare("allocation", AllocationParams, prefix="allocation.",
                                                   read_only=NODE_READ_ONLY)
        diag_cfg = declare_dataclass(self, DiagnosticsParams, prefix="diagnostics.",
                                     overrides={"naming": "task"}, read_only=("*",))
        self.naming = diag_cfg.naming
        self.hardware = diag.hardware_id(self, diag_cfg.hardware_id)
        self.status_wire = diag.OwnStatusWire(self, TASK, self.naming, self.hardware)  # the per-step status
        self.rate = diag.DiagnosticsRate(diag_cfg.period)  # sim-time steps
        self.trip_rate = diag.DiagnosticsRate(diag_cfg.period)  # steady-clock watchdog reports
        self.tracker: LmpcTracker | None = None
        self.allocator: ThrustAllocator | None = None
        self.active = False
        self.wrench_pub = self.thrust_pub = self.diag_pub = None
        # Held around each publication of a command and around deactivation: a control step that
        # finishes while the node is deactivated never publishes after its zero wrench.
        self._publishing = threading.Lock()
        # Only lock-step (waiting for the planner's note each step) couples the periods.
        self.period_guard = LockstepPeriodGuard(
            self.get_name(), "sample_time", self.tracker_params.sample_time,
            enabled=self.cfg.wait_for_planner)
        self._reset_run_state()
        self.watchdog_trips = 0
        self.non_finite_refused = 0
        self.step_exceptions = 0
        self.last_step_error = ""
        self.retunes = 0
        self.ahead_used = self.ahead_undone = 0  # steps computed ahead: published / computed again
        self.answers_repeated = 0  # answers published again for a step the simulator repeated
        self.allocation_ms = float("nan")
        self.last_rejected = 0  # odometry rejections seen at the last report

        self.groups = NodeGroups()
        self.loop = ControlLoop(self, self.groups.control)
        self.inputs = Inputs(self, self.limits, self.loop, self.groups.inputs)
        self.odom = self.inputs.inbox(
            Odometry, topics.ODOM,
            partial(cv.state_from_odometry, world_frame=self.frames.world, body_frame=self.frames.body,
                    limits=self.input_limits),
            topics.INPUT_QOS, name="odom", on_value=self._on_odom, on_repeat=self._on_odom_repeat,
        )
        # Waiting for our own planner (lock-step), read its latched plan transient-local: a plan sent
        # before the reader matched is still delivered. Otherwise volatile, matching any producer.
        path_qos = topics.LATCHED_INPUT_QOS if self.cfg.wait_for_planner else topics.INPUT_QOS
        self.path = self.inputs.inbox(
            Path, topics.PLAN,
            lambda m: (cv.stamp_key(m.header.stamp),
                       cv.path_poses_from_msg(m, self.frames.world, limits=self.input_limits)),
            path_qos, name="path", on_value=self._on_path, ordered=False, unstamped_ok=True,
            count=("poses", "max_path_poses", path_pose_count, self.cfg.max_path_poses),
            max_bytes=HEADER_MAX_BYTES + self.cfg.max_path_poses * PER_POSE_MAX_BYTES,
        )
        self.steps_in = self.inputs.inbox(
            Header, topics.PLANNER_STEP, cv.planner_step_from_msg, topics.STEP_INPUT_QOS, name="planner_step",
            on_value=self._on_planner_step, stamp_of=lambda m: m.stamp, keep=16,
        )
        self.inputs.verify_sources()
        self.create_timer(0.05, self._watch, clock=steady_clock(), callback_group=self.groups.watchdog)
        self.create_timer(1.0, self._report_inputs, clock=steady_clock(), callback_group=self.groups.watchdog)
        refuse_undeclared(self)
        self.start()

    def _reset_run_state(self):
        self.reference_kind = "none"
        self.plan_key = ""  # header stamp key of the plan being tracked
        self.pending: tuple[float, np.ndarray] | None = None  # odometry waiting for the planner
        self.pending_since = 0.0
        self.planner_silent = False
        self.acks: dict[float, str] = {}  # step [s] -> plan key of the planner's note (<= MAX_ACKS)
        self.watchdog_tripped = False
        self.last_step_wall = 0.0
        self.held: np.ndarray | None = None  # lock-step odometry received while inactive
        # (step [s], wrench bytes, thrust bytes, steady s) of the last publication
        self.answer: tuple[float, bytes, bytes, float] | None = None
        self.ahead: _Ahead | None = None  # the pending step computed ahead (compute_ahead)

    # --- lifecycle ------------------------------------------------------------------------------

    def configure_node(self):
        """Build the tracker (its solver compiled or loaded from the cache) and the allocator."""
        self.tracker = LmpcTracker(self.tracker_params, model=self.model, gains=self.gains)
        self.allocator = ThrustAllocator(self.model, self.allocation_params)
        self.wrench_wire, self.thrust_wire = WrenchWire(self.frames.body), ThrustWire()
        self.wrench_pub = self.create_lifecycle_publisher(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
        self.thrust_pub = self.create_lifecycle_publisher(Float64MultiArray, topics.THRUST_CMD,
                                                          topics.CONTROL_QOS)
        self.diag_pub = self.create_lifecycle_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                        topics.DIAGNOSTICS_QOS)
        self.get_logger().info(
            f"LMPC tracker up (configured): solver {self.tracker.params.solver}, "
            f"N = {self.tracker.params.horizon}, "
            f"rho = {self.tracker.params.rho}, wait_for_planner = {self.cfg.wait_for_planner}, frames "
            f"{self.frames.world} -> {self.frames.body}, {self.allocator.n_thrusters} thrusters"
        )

    def activate_node(self):
        if self.tracker.step_count:
            self.tracker.reset()  # re-activated: no integral, warm start or observer state from before
        self.watchdog_tripped = False
        self.last_step_wall = time.monotonic()
        self.active = True
        # Always posted: an odometry taken in while this ran is held after the check would have been
        # made, and the control thread runs this after it.
        self.loop.post("activate", self._answer_held)

    def _answer_held(self):
        """The lock-step odometry that came while inactive (control thread)."""
        held, self.held = self.held, None
        if held is not None:
            self._on_odom(held)

    def deactivate_node(self):
        """Stop control: one zero wrench and zero thruster forces go out while still active (the
        lifecycle publishers), and are the last commands."""
        with self._publishing:
            self.active = False
            self._publish_zero(self.inputs.clock.now())
        self.pending = None
        self.ahead = None  # its state is forgotten anyway: an activation after a step resets the tracker

    def cleanup_node(self):
        for pub in (self.wrench_pub, self.thrust_pub, self.diag_pub):
            self.destroy_lifecycle_publisher(pub)
        self.wrench_pub = self.thrust_pub = self.diag_pub = None
        self.tracker = self.allocator = None
        self._reset_run_state()

    def shutdown_node(self):
        self.active = False

    # --- inputs (control thread) ----------------------------------------------------------------

    def _on_path(self, value):
        if self.tracker is None:
            return  # not configured: nothing to track with
        self._undo_ahead()  # computed on the plan this one replaces
        key, (stamps, poses) = value
        start = self.odom.stamp if self.odom.stamp is not None else 0.0
        plan = plan_from_stamped_poses(
            stamps, poses, start_time=start,
            nominal_speed=self.cfg.nominal_speed, nominal_yaw_rate=self.cfg.nominal_yaw_rate,
        )
        # A re-timed path (no timing of its own) is a complete path: held at its end, never continued.
        extension = self.cfg.plan_extension_s if has_own_timing(stamps) else 0.0
        self.tracker.set_reference(PlanReference(extend_plan(plan, extension), self.model))
        self.reference_kind = "plan"
        self.plan_key = key
        self._try_pending()

    def _on_planner_step(self, value):
        t, key = value
        self.acks[round(t, 6)] = key
        while len(self.acks) > MAX_ACKS:
            del self.acks[min(self.acks)]  # bounded: the oldest steps go first
        self.planner_silent = False
        self._try_pending()

    def _on_odom(self, x):
        if not self.active:
            # Inactive: no control, no commands. In lock-step the simulator waits for this step's
            # wrench, so the latest odometry is kept for the activation (run_mission brings the tracker
            # up last, after the simulator may have published step 0).
            self.held = x if self.cfg.wait_for_planner and self.tracker is not None else None
            return
        self._undo_ahead()  # a newer odometry replaces the pending step (before any live change)
        self._apply_live_changes()
        t = self.odom.stamp
        self.period_guard.observe(t)
        if self.watchdog_tripped:
            self.get_logger().info("odometry is back: tracking resumes")
            self.watchdog_tripped = False
        if self.reference_kind == "none":
            self.tracker.hold_station(x[:3])
            self.reference_kind = "station"
        if self.cfg.wait_for_planner and not self.planner_silent:
            self.pending = (t, x)
            self.pending_since = time.monotonic()
            self._try_pending()
            # Not before the first plan: the planner's first step brings one, so it would be undone.
            if self.pending is not None and self.cfg.compute_ahead and self.reference_kind == "plan":
                self._compute_ahead(t, x)
        else:
            self._control(t, x)

    def _on_odom_repeat(self, stamp: float | None):
        """The simulator published its step again (``auv_msgs_py.lockstep``): if this node has answered
        that step, its answer may be what was lost, and it goes out again, the same bytes (at most every
        REANSWER_MIN_S). A step still waiting for the planner is answered when the planner's note comes."""
        answer = self.answer
        if not self.active or stamp is None or answer is None or abs(answer[0] - stamp) > 1e-9:
            return
        if time.monotonic() - answer[3] < REANSWER_MIN_S:
            return
        if self._command(self.wrench_pub, answer[1]) and self._command(self.thrust_pub, answer[2]):
            self.answer = (*answer[:3], time.monotonic())
            self.answers_repeated += 1

    def _try_pending(self):
        if self.pending is None:
            return
        t, x = self.pending
        key = self.acks.get(round(t, 6))
        if key is None or (key and key != self.plan_key):
            return  # the planner has not finished this step, or its plan has not arrived yet
        self.pending = None
        self.acks = {k: v for k, v in self.acks.items() if k > t}
        self._control(t, x, self._take_ahead())

    def _compute_ahead(self, t: float, x):
        """Step t on the plan held now, before its note; kept with the state to go back to."""
        tracker = self.tracker
        assert tracker is not None  # an active node has one
        before = tracker.snapshot()
        try:
            result = tracker.step(t, x)
        except Exception:  # computed again after the note, and handled there
            tracker.restore(before)
            return
        self.ahead = _Ahead(result, before)

    def _take_ahead(self):
        """The result computed ahead for the pending step, if any. It is that step's, on the plan still
        held: a newer odometry or a new plan undid it first (``_undo_ahead``)."""
        ahead, self.ahead = self.ahead, None
        if ahead is None:
            return None
        self.ahead_used += 1
        return ahead.result

    def _undo_ahead(self):
        """Forget the step computed ahead and the state it changed (a new plan or odometry came)."""
        ahead, self.ahead = self.ahead, None
        if ahead is not None and self.tracker is not None:
            self.tracker.restore(ahead.before)
            self.ahead_undone += 1

    def _planner_timeout(self):
        """The planner's note for the pending step did not come in time: track without waiting."""
        if self.pending is None or time.monotonic() - self.pending_since <= self.cfg.planner_wait_timeout_s:
            return
        self.get_logger().warning(
            f"no planner note for t = {self.pending[0]:.3f} s within "
            f"{self.cfg.planner_wait_timeout_s} s: tracking without waiting until the planner is back",
            throttle_duration_sec=5.0,
        )
        self.planner_silent = True
        t, x = self.pending
        self.pending = None
        self._control(t, x, self._take_ahead())

    # --- watchdog (its own thread) --------------------------------------------------------------

    def _watch(self):
        if not self.active:
            return
        now = time.monotonic()
        if self.pending is not None and now - self.pending_since > self.cfg.planner_wait_timeout_s:
            self.loop.post("planner_timeout", self._planner_timeout)
        busy = self.loop.busy_since
        if busy is not None and now - busy > self.cfg.odom_timeout_s:
            self._trip(now - busy, f"control step running for {now - busy:.2f} s")
            return
        arrival = self.odom.arrival_wall
        if arrival is None or self.pending is not None:
            return  # nothing received yet, or the silence is ours (waiting for the planner)
        # Fresh = since the last step we computed: a step held back for the planner is not stale odometry.
        age = now - max(arrival, self.last_step_wall)
        if age > self.cfg.odom_timeout_s:
            self._trip(age, f"no odometry for {age:.2f} s")

    def _trip(self, age: float, why: str):
        if not self.watchdog_tripped:
            self.watchdog_trips += 1
            self.get_logger().error(f"{why}: thrust cut to zero")
        self.watchdog_tripped = True
        # Stamped from the validated clock (/clock's source under use_sim_time), never a forged one.
        with self._publishing:
            self._publish_zero(self.inputs.clock.now())
        if self.trip_rate.due(time.monotonic(), diag.ERROR):
            self._report(diag.ERROR, "odometry timeout: zero thrust",
                         self._status_values({"odom_age_s": age, "watchdog_reason": why}))

    def _report(self, level: int, message: str, values: dict, stamp=None):
        """Publish the tracker's own status (``<ns>/lmpc_tracker: tracking``, or the legacy name)."""
        if self.diag_pub is not None:
            self.diag_pub.publish(self.status_wire.serialized(level, message, values, stamp))

    def _report_inputs(self):
        if self.diag_pub is None:
            return
        self.inputs.check_graph()
        self.diag_pub.publish(diag.input_status(self, self.inputs, naming=self.naming,
                                                hardware=self.hardware))
        # Every odometry message rejected since the last report and no step for a second: say so here
        # (the status would otherwise fall silent exactly when something is wrong).
        rejected = int(self.inputs.values().get("odom_rejected", 0))
        quiet = time.monotonic() - max(self.odom.arrival_wall or 0.0, self.last_step_wall) > 1.0
        if self.active and rejected > self.last_rejected and quiet:
            self._report(diag.WARN, "every odometry message rejected: not tracking",
                         self._status_values({"odom_rejected_last_s": rejected - self.last_rejected}))
        self.last_rejected = rejected

    def _apply_live_changes(self):
        """Swap in the parameter groups changed live since the last step, each whole (control thread)."""
        for key, new in self.live.take().items():
            if key == "tracker":
                how = self.tracker.retune(new)
                self.tracker_params = new
                self.get_logger().info(f"tracker parameters changed live ({how}): rho = {new.rho}")
            elif key == "allocation":
                self.allocator = ThrustAllocator(self.model, new)
                self.allocation_params = new
            elif key == "node":
                self.cfg = new
            self.retunes += 1

    # --- control --------------------------------------------------------------------------------

    def _control(self, t: float, x, result=None):
        """Step t at state x and publish it; ``result``: the step already computed (compute_ahead)."""
        tracker = self.tracker
        if not self.active or tracker is None:
            return
        self.last_step_wall = time.monotonic()
        if result is None:
            try:
                result = tracker.step(t, x)
            except Exception as err:  # nothing escapes a step: sat(τ_h), or zero thrust
                self._step_failed(t, x, err)
                return
        self._publish(result.tau, t)
        try:
            tracker.prepare()  # the next step's QP while the plant moves (rti_split; else a no-op)
        except Exception as err:  # the next step is then a full one: nothing is lost but latency
            self.get_logger().error(f"tracker preparation raised {type(err).__name__}: {err}",
                                    throttle_duration_sec=5.0)
        level = diag.WARN if result.fallback else diag.OK
        message = f"fallback to tau_h: {result.reason}" if result.fallback else "tracking"
        if not self.rate.due(t, level):
            return
        step_values = {
            "t": t,
            "solve_ms": result.solve_time * 1e3,
            "step_ms": result.step_time * 1e3,
            "prepared": result.prepared,
            "prepare_ms": tracker.last_prepare_time * 1e3,
            "fallback": result.fallback,
            "lyapunov_V": result.lyapunov,
            "vdot": result.vdot,
            "vdot_bound": result.vdot_bound,
            "contraction_ok": result.contraction_ok,
            "tau": ",".join(f"{v:.6g}" for v in result.tau),
            "rho": tracker.params.rho,
            "allocation_ms": self.allocation_ms,
        }
        observer = tracker.observer
        if observer is not None:
            # issue 11 contract: the lumped disturbance estimate d̂ = (fx [N], fy [N], mz [N m]), body FLU
            step_values["disturbance_estimate"] = ",".join(f"{v:.6g}" for v in result.disturbance)
            step_values["observer_rejected"] = observer.rejected
            step_values["observer_resyncs"] = observer.resyncs
        self._report(level, message, self._status_values(step_values), stamp=cv.sec_to_time(t))

    def _step_failed(self, t: float, x, err: Exception):
        """The tracker's step raised: apply sat(τ_h) at (t, x), or zero thrust if it is not finite."""
        self.step_exceptions += 1
        self.last_step_error = f"{type(err).__name__}: {err}"[:300]
        tracker = self.tracker
        assert tracker is not None  # only a step (configured) fails
        tau, applied = tracker.recover(t, x)
        self.get_logger().error(
            f"tracker step at t = {t:.3f} s raised {self.last_step_error}: applying {applied} "
            f"({self.step_exceptions} so far)", throttle_duration_sec=5.0)
        self._publish(tau, t)
        if self.rate.due(t, diag.ERROR):
            self._report(diag.ERROR, f"step failed ({type(err).__name__}): {applied}",
                         self._status_values({"t": t, "fallback": True, "applied": applied,
                                              "step_error": self.last_step_error,
                                              "tau": ",".join(f"{v:.6g}" for v in tau)}),
                         stamp=cv.sec_to_time(t))

    def _publish_zero(self, t: float):
        """Zero wrench and zero thruster forces (the watchdog's and the lifecycle's threads, holding
        ``_publishing``): messages of their own, neither the control thread's wires nor its allocator."""
        allocator = self.allocator
        if self.wrench_pub is None or allocator is None:
            return
        self.wrench_pub.publish(cv.tau_to_wrench(np.zeros(3), t, self.frames.body))
        self.thrust_pub.publish(cv.thrust_to_msg(np.zeros(allocator.n_thrusters)))

    def _publish(self, tau, t: float):
        """The wrench on ``cmd_wrench`` and its allocation to the thrusters on ``thrust_cmd`` (control
        thread; nothing once deactivated)."""
        allocator = self.allocator
        if self.wrench_pub is None or allocator is None:
            return
        try:
            msg = self.wrench_wire.serialized(tau, t)  # cv.tau_to_wrench's message, as bytes (wire)
        except cv.MessageRejected as err:
            # Last line of defence: never a NaN on the wire; cut thrust instead and count it.
            self.non_finite_refused += 1
            self.get_logger().error(f"refused to publish {err}; publishing zero thrust")
            tau = np.zeros(3)
            msg = self.wrench_wire.serialized(tau, t)
        if not self._command(self.wrench_pub, msg):
            return
        start = time.perf_counter()
        forces = allocator.allocate(tau).forces
        self.allocation_ms = (time.perf_counter() - start) * 1e3
        thrust = self.thrust_wire.serialized(forces)  # cv.thrust_to_msg's, as bytes
        if self._command(self.thrust_pub, thrust):
            self.answer = (t, msg, thrust, time.monotonic())

    def _command(self, publisher, msg) -> bool:
        """Publish one command message of the control thread, unless the node has been deactivated
        meanwhile (then its zero wrench stays the last command); whether it went out."""
        with self._publishing:
            if self.active:
                publisher.publish(msg)
            return self.active

    def _status_values(self, extra: dict) -> dict:
        values = {
            "steps": self.tracker.step_count if self.tracker is not None else 0,
            "fallbacks": self.tracker.fallback_count if self.tracker is not None else 0,
            "step_exceptions": self.step_exceptions,
            "callback_exceptions": self.loop.exceptions,
            "inputs_superseded": self.loop.superseded,  # accepted inputs a newer one replaced unhandled
            "reference": self.reference_kind,
            "watchdog_trips": self.watchdog_trips,
            "non_finite_refused": self.non_finite_refused,
            "planner_silent": self.planner_silent,
            "allocation_fallbacks": self.allocator.fallbacks if self.allocator is not None else 0,
            "retunes": self.retunes,
            "ahead_used": self.ahead_used,
            "ahead_undone": self.ahead_undone,
            "answers_repeated": self.answers_repeated,
            "live_refused": self.live.refused,
            **self.inputs.values(),
        }
        values.update(extra)
        return values

    def close(self):
        self.inputs.close()


main = main_for(TrackerNode)

if __name__ == "__main__":
    main()
