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
With no fresh odometry for ``odom_timeout_s`` (or a control step running that long) it publishes
zero thrust and reports ERROR until odometry returns. The watchdog runs on the steady clock and in its
own thread: with ``use_sim_time`` a dead simulator also stops the ROS clock, and a flood of input or a
stuck step must not keep it from firing.

Inputs go through ``auv_msgs_py.inbox`` (stamp window, size limit ``max_path_poses``, one source per
topic, counters and rates in ``/diagnostics``, detail in the ``lmpc_tracker/inputs`` status); the
control step runs in the control thread. No exception leaves a step: one in the tracker's step
applies sat(τ_h) (zero thrust if τ_h is not finite), counted (``step_exceptions``, ERROR).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Header

from auv_core.ismc import IsmcGains
from auv_core.models import FalconParams
from auv_core.reference import PlanReference, extend_plan, has_own_timing, plan_from_stamped_poses
from auv_core.tracker import LmpcTracker, TrackerParams
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py import topics
from auv_msgs_py.conversions import InputLimits
from auv_msgs_py.inbox import HEADER_MAX_BYTES, PER_POSE_MAX_BYTES, InboxParams, Inputs, path_pose_count
from auv_msgs_py.node_runtime import ControlLoop, LockstepPeriodGuard, NodeGroups, main_for, steady_clock
from auv_msgs_py.params import declare_dataclass, refuse_undeclared

#: planner_step notes kept while waiting for their step (older ones are dropped first).
MAX_ACKS = 64


@dataclass(frozen=True)
class TrackerNodeParams:
    """Node-level settings of the tracker (the controller's own are ``TrackerParams``)."""

    wait_for_planner: bool = False  # lock-step: compute step k after the planner's note for step k
    planner_wait_timeout_s: float = 3.0  # wall s to wait for that note before tracking what we have
    odom_timeout_s: float = 1.0  # wall s without odometry before thrust is cut (watchdog)
    nominal_speed: float = 0.3  # m/s, for paths without timing (all stamps zero)
    nominal_yaw_rate: float = 0.5  # rad/s, likewise
    # Continue each timed plan this long [s] past its end at its last (v, ω), so the tracker does not
    # brake before every re-plan of a receding-horizon planner; the mission sets N·T for ours
    # (auv_core.mission.Mission.plan_extension_s). The default 0 is SPEC §6, hold the last pose at rest:
    # with an unknown planner, or none left alive, the vehicle must not run on past the last plan.
    # Paths without timing (re-timed at the nominal speed) are complete paths, never continued.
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


class TrackerNode(Node):
    def __init__(self):
        super().__init__("lmpc_tracker")
        self.cfg = declare_dataclass(self, TrackerNodeParams)
        self.limits = declare_dataclass(self, InboxParams)
        self.input_limits = declare_dataclass(self, InputLimits, prefix="input_limits.")
        self.model = declare_dataclass(self, FalconParams, prefix="falcon.")
        self.gains = declare_dataclass(self, IsmcGains, prefix="ismc.")
        self.tracker = LmpcTracker(declare_dataclass(self, TrackerParams), model=self.model, gains=self.gains)
        # Only lock-step (waiting for the planner's note each step) couples the periods.
        self.period_guard = LockstepPeriodGuard(
            self.get_name(), "sample_time", self.tracker.params.sample_time,
            enabled=self.cfg.wait_for_planner)
        self.reference_kind = "none"
        self.plan_key = ""  # header stamp key of the plan being tracked
        self.pending: tuple[float, np.ndarray] | None = None  # odometry waiting for the planner
        self.pending_since = 0.0
        self.planner_silent = False
        self.acks: dict[float, str] = {}  # step [s] -> plan key of the planner's note (<= MAX_ACKS)
        self.watchdog_tripped = False
        self.watchdog_trips = 0
        self.last_step_wall = 0.0
        self.non_finite_refused = 0
        self.step_exceptions = 0
        self.last_step_error = ""

        self.groups = NodeGroups()
        self.loop = ControlLoop(self, self.groups.control)
        self.wrench_pub = self.create_publisher(WrenchStamped, topics.WRENCH, topics.CONTROL_QOS)
        self.diag_pub = diag.publisher(self)
        self.inputs = Inputs(self, self.limits, self.loop, self.groups.inputs)
        self.odom = self.inputs.inbox(
            Odometry, topics.ODOM, partial(cv.state_from_odometry, limits=self.input_limits),
            topics.INPUT_QOS, name="odom", on_value=self._on_odom,
        )
        # Waiting for our own planner (lock-step), read its latched plan transient-local: a plan sent
        # before the reader matched is still delivered. Otherwise volatile, matching any producer.
        path_qos = topics.LATCHED_INPUT_QOS if self.cfg.wait_for_planner else topics.INPUT_QOS
        self.path = self.inputs.inbox(
            Path, topics.PLAN,
            lambda m: (cv.stamp_key(m.header.stamp), cv.path_poses_from_msg(m, limits=self.input_limits)),
            path_qos, name="path", on_value=self._on_path, ordered=False, unstamped_ok=True,
            count=("poses", "max_path_poses", path_pose_count, self.cfg.max_path_poses),
            max_bytes=HEADER_MAX_BYTES + self.cfg.max_path_poses * PER_POSE_MAX_BYTES,
        )
        self.steps_in = self.inputs.inbox(
            Header, topics.PLANNER_STEP, cv.planner_step_from_msg, topics.STEP_INPUT_QOS, name="planner_step",
            on_value=self._on_planner_step, stamp_of=lambda m: m.stamp, keep=16,
        )
        self.create_timer(0.05, self._watch, clock=steady_clock(), callback_group=self.groups.watchdog)
        self.create_timer(1.0, self._report_inputs, clock=steady_clock(), callback_group=self.groups.watchdog)
        refuse_undeclared(self)
        self.get_logger().info(
            f"LMPC tracker up: solver {self.tracker.params.solver}, N = {self.tracker.params.horizon}, "
            f"rho = {self.tracker.params.rho}, wait_for_planner = {self.cfg.wait_for_planner}"
        )

    # --- inputs (control thread) ----------------------------------------------------------------

    def _on_path(self, value):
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
        else:
            self._control(t, x)

    def _try_pending(self):
        if self.pending is None:
            return
        t, x = self.pending
        key = self.acks.get(round(t, 6))
        if key is None or (key and key != self.plan_key):
            return  # the planner has not finished this step, or its plan has not arrived yet
        self.pending = None
        self.acks = {k: v for k, v in self.acks.items() if k > t}
        self._control(t, x)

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
        self._control(t, x)

    # --- watchdog (its own thread) --------------------------------------------------------------

    def _watch(self):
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
        self._publish(np.zeros(3), self.inputs.clock.now())
        self.diag_pub.publish(
            diag.diagnostic_array(
                self, diag.ERROR, "odometry timeout: zero thrust",
                self._status_values({"odom_age_s": age, "watchdog_reason": why}),
            )
        )

    def _report_inputs(self):
        self.inputs.check_graph()
        self.diag_pub.publish(diag.input_status(self, self.inputs))

    # --- control --------------------------------------------------------------------------------

    def _control(self, t: float, x):
        self.last_step_wall = time.monotonic()
        try:
            result = self.tracker.step(t, x)
        except Exception as err:  # nothing escapes a step: sat(τ_h), or zero thrust
            self._step_failed(t, x, err)
            return
        self._publish(result.tau, t)
        level = diag.WARN if result.fallback else diag.OK
        message = f"fallback to tau_h: {result.reason}" if result.fallback else "tracking"
        step_values = {
            "t": t,
            "solve_ms": result.solve_time * 1e3,
            "step_ms": result.step_time * 1e3,
            "fallback": result.fallback,
            "lyapunov_V": result.lyapunov,
            "vdot": result.vdot,
            "vdot_bound": result.vdot_bound,
            "contraction_ok": result.contraction_ok,
            "tau": ",".join(f"{v:.6g}" for v in result.tau),
        }
        observer = self.tracker.observer
        if observer is not None:
            # issue 11 contract: the lumped disturbance estimate d̂ = (fx [N], fy [N], mz [N m]), body FLU
            step_values["disturbance_estimate"] = ",".join(f"{v:.6g}" for v in result.disturbance)
            step_values["observer_rejected"] = observer.rejected
            step_values["observer_resyncs"] = observer.resyncs
        self.diag_pub.publish(
            diag.diagnostic_array(
                self, level, message,
                self._status_values(step_values),
                stamp=cv.sec_to_time(t),
            )
        )

    def _step_failed(self, t: float, x, err: Exception):
        """The tracker's step raised: apply sat(τ_h) at (t, x), or zero thrust if it is not finite."""
        self.step_exceptions += 1
        self.last_step_error = f"{type(err).__name__}: {err}"[:300]
        tau, applied = self.tracker.recover(t, x)
        self.get_logger().error(
            f"tracker step at t = {t:.3f} s raised {self.last_step_error}: applying {applied} "
            f"({self.step_exceptions} so far)", throttle_duration_sec=5.0)
        self._publish(tau, t)
        self.diag_pub.publish(
            diag.diagnostic_array(
                self, diag.ERROR, f"step failed ({type(err).__name__}): {applied}",
                self._status_values({"t": t, "fallback": True, "applied": applied,
                                     "step_error": self.last_step_error,
                                     "tau": ",".join(f"{v:.6g}" for v in tau)}),
                stamp=cv.sec_to_time(t),
            )
        )

    def _publish(self, tau, t: float):
        try:
            self.wrench_pub.publish(cv.tau_to_wrench(tau, t))
        except cv.MessageRejected as err:
            # Last line of defence: never a NaN on the wire; cut thrust instead and count it.
            self.non_finite_refused += 1
            self.get_logger().error(f"refused to publish {err}; publishing zero thrust")
            self.wrench_pub.publish(cv.tau_to_wrench(np.zeros(3), t))

    def _status_values(self, extra: dict) -> dict:
        values = {
            "steps": self.tracker.step_count,
            "fallbacks": self.tracker.fallback_count,
            "step_exceptions": self.step_exceptions,
            "callback_exceptions": self.loop.exceptions,
            "inputs_superseded": self.loop.superseded,  # accepted inputs a newer one replaced unhandled
            "reference": self.reference_kind,
            "watchdog_trips": self.watchdog_trips,
            "non_finite_refused": self.non_finite_refused,
            "planner_silent": self.planner_silent,
            **self.inputs.values(),
        }
        values.update(extra)
        return values

    def close(self):
        self.inputs.close()


main = main_for(TrackerNode)

if __name__ == "__main__":
    main()
