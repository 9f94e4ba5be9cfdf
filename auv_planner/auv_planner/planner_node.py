"""empc_planner node: Algorithm 1 with messages (SPEC §1–§4).

Subscribes ``odom`` (nav_msgs/Odometry), ``obstacles`` (visualization_msgs/MarkerArray, see
auv_msgs_py.conversions for the convention) and ``goal_pose`` (geometry_msgs/PoseStamped; or the
``goal`` parameter). Each odometry step it runs the event-triggered planner and publishes ``plan``
(nav_msgs/Path) **only when it re-solves**; every step it publishes ``/diagnostics`` (cause, κ,
hazard, solve time, counts) and a ``planner_step`` note (lock-step synchronisation).

Obstacles: with ``obstacle_sync: exact`` (the simulator) step k uses the obstacle message stamped
like step k's odometry; with ``latest`` (any other source) it uses the newest one, predicted
forward at constant velocity to the odometry's time. A goal inside an obstacle is refused with a
message; without odometry the planner publishes nothing and says why.

Obstacles from a sonar (issue 14, docs/SENSING.md): with ``obstacle_source: sonar`` the planner reads
``sonar`` (sensor_msgs/LaserScan, body frame; validated: frame, angles, beam count, ranges per REP-117)
instead of ``obstacles``, tracks the obstacles (``auv_core.obstacle_tracking``, parameters
``tracking.*``) with the odometry at the scan's stamp (lock-step: the same step; else the nearest
odometry it kept), plans on the tracks and publishes them on ``obstacles_estimated`` (the MarkerArray
convention of ``obstacles``) every step. In lock-step (``obstacle_sync: exact``) step k waits for the
scan stamped like it when one is due (every ``sonar_steps`` steps, from step 0). With
``plan_sharing.enabled`` it is refused at start-up (exit 2): a track has no vehicle identity to match a
peer's plan to (docs/FLEETS.md).

Inputs go through ``auv_msgs_py.inbox`` (stamp window, size limit ``max_obstacle_markers``, one source
per control topic, counters and rates in ``/diagnostics``, detail in the ``empc_planner/inputs``
status); the step runs in the control thread. No exception leaves a step: the last plan is kept while
it is still clear, else the planner stops (the one-pose hold path); ERROR, counted
(``step_exceptions``), and the step's ``planner_step`` note is published either way.

Stack integration (issue 12, docs/INTEGRATION.md): a managed node (configure builds the planner,
activate starts planning, deactivate stops it: no plans, no notes; ``autostart`` true by default);
odometry, obstacles, goals and plans in the configured ``world_frame``; ``PlannerParams`` change live
(v_max, ω_max, margins, tolerances, guidance tuning; not ``READ_ONLY_PARAMETERS["empc_planner"]``):
the planner is rebuilt with them at the next step (≈ 0.4 s, goal kept, the next step re-plans);
statuses ``<ns>/empc_planner: planning`` / ``: inputs`` at most every ``diagnostics.period`` [s] (sim
time) unless the level changes.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass
from functools import partial

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from auv_core.fleet import is_vehicle_obstacle
from auv_core.guidance import GUIDE_NO_WAY, wait_search_ready, warm_search, warm_up_search
from auv_core.obstacle_tracking import ObstacleTracker, ObstacleTrackingParams
from auv_core.planner import (
    STATUS_EVASIVE,
    STATUS_FALLBACK,
    STATUS_NO_PLAN,
    EventTriggeredPlanner,
    GoalRejected,
)
from auv_core.planner_params import PlannerParams
from auv_msgs_py import conversions as cv
from auv_msgs_py import diagnostics as diag
from auv_msgs_py import topics
from auv_msgs_py.conversions import InputLimits
from auv_msgs_py.diagnostics import DiagnosticsParams
from auv_msgs_py.fleet_peers import PeerPlans
from auv_msgs_py.frames import declare_frames
from auv_msgs_py.inbox import HEADER_MAX_BYTES, PER_MARKER_MAX_BYTES, InboxParams, Inputs, marker_count
from auv_msgs_py.lifecycle import ManagedNode
from auv_msgs_py.live_params import LiveParameters
from auv_msgs_py.node_runtime import (
    ControlLoop,
    FatalNodeError,
    LockstepPeriodGuard,
    NodeGroups,
    main_for,
    run_in_group,
    steady_clock,
)
from auv_msgs_py.params import READ_ONLY_PARAMETERS, declare_dataclass, refuse_undeclared
from auv_msgs_py.wire import ObstacleWire, PathWire, planner_step_serialized

#: The diagnostics task of the planner's own status.
TASK = "planning"


@dataclass(frozen=True)
class PlannerNodeParams:
    """Node-level settings of the planner (the method's own are ``PlannerParams``)."""

    goal: tuple = (math.nan, math.nan, math.nan)  # x, y, psi [m, m, rad]; NaN: wait for goal_pose
    fixed_point: tuple = (0.0, 0.0)  # the trigger's point A [m] (the mission passes the scene's)
    obstacle_sync: str = "latest"  # "exact": same stamp as odometry; "latest": newest, predicted
    status_period_s: float = 1.0  # wall s between "why I am idle" reports
    #: an obstacle array with more markers is rejected before it is read (flood bound): 2 per
    #: obstacle + DELETEALL, so 255 obstacles
    max_obstacle_markers: int = 512
    obstacle_source: str = "markers"  # "markers": the obstacles topic; "sonar": tracks from sonar scans
    sonar_steps: int = 1  # lock-step with the sonar: a scan every this many control steps, from step 0
    #: σ per axis of the obstacles topic's estimates (its source's noise: markers carry no covariance)
    #: [m], [m/s]: each obstacle read is inflated and its hazard test gets the dead-band, as a tracked one
    obstacle_position_sigma: float = 0.0
    obstacle_velocity_sigma: float = 0.0

    def __post_init__(self):
        if self.obstacle_source not in ("markers", "sonar"):
            raise ValueError(f"obstacle_source must be 'markers' or 'sonar', got {self.obstacle_source!r}")
        s = self.sonar_steps
        if isinstance(s, bool) or not (isinstance(s, int) and 1 <= s <= 1000):
            raise ValueError(f"sonar_steps must be an integer in [1, 1000], got {s!r}")
        for name, most in (("obstacle_position_sigma", 10.0), ("obstacle_velocity_sigma", 10.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= most:
                raise ValueError(f"{name} must be a number in [0, {most:g}], got {value!r}")
        if self.obstacle_sync not in ("exact", "latest"):
            raise ValueError(f"obstacle_sync must be 'exact' or 'latest', got {self.obstacle_sync!r}")
        if len(self.goal) != 3:
            raise ValueError(f"goal must be [x, y, psi], got {self.goal!r}")
        if len(self.fixed_point) != 2 or not all(math.isfinite(v) for v in self.fixed_point):
            raise ValueError(f"fixed_point must be two finite numbers, got {self.fixed_point!r}")
        if not self.status_period_s > 0:
            raise ValueError(f"status_period_s must be > 0, got {self.status_period_s!r}")
        n = self.max_obstacle_markers
        if isinstance(n, bool) or not (isinstance(n, int) and 1 <= n <= 1_000_000):
            raise ValueError(f"max_obstacle_markers must be an integer in [1, 1000000], got {n!r}")


class PlannerNode(ManagedNode):
    def __init__(self):
        super().__init__("empc_planner")
        self.frames = declare_frames(self)
        # Node settings, inbox and input limits: read-only (the subscriptions and timers are built on them).
        self.cfg = declare_dataclass(self, PlannerNodeParams, read_only=("*",))
        self.limits = declare_dataclass(self, InboxParams, read_only=("*",))
        self.input_limits = declare_dataclass(self, InputLimits, prefix="input_limits.", read_only=("*",))
        self.live = LiveParameters(self)
        self.planner_params = self.live.declare("planner", PlannerParams,
                                                read_only=READ_ONLY_PARAMETERS["empc_planner"])
        if self.planner_params.guidance:
            warm_search(self.planner_params)  # the search loads from now on, beside the rest of the bring-up
        diag_cfg = declare_dataclass(self, DiagnosticsParams, prefix="diagnostics.",
                                     overrides={"naming": "task"}, read_only=("*",))
        self.naming = diag_cfg.naming
        self.hardware = diag.hardware_id(self, diag_cfg.hardware_id)
        self.status_wire = diag.OwnStatusWire(self, TASK, self.naming, self.hardware)  # the per-step status
        self.rate = diag.DiagnosticsRate(diag_cfg.period)
        self.planner: EventTriggeredPlanner | None = None
        self.active = False
        self.path_pub = self.step_pub = self.diag_pub = None
        self.retunes = 0
        self.solves = 0
        self.solves_by_cause: Counter = Counter()
        self.paths_published = 0
        self.last_path_stamp = None
        self.last_done: float | None = None
        self.stopped_for_no_plan = False
        self.goal_refusal = ""
        self.step_exceptions = 0
        self.last_step_error = ""
        self.period_guard = LockstepPeriodGuard(self.get_name(), "T", self.planner_params.T,
                                                enabled=self.cfg.obstacle_sync == "exact")

        self.groups = NodeGroups()
        self.loop = ControlLoop(self, self.groups.control)
        self.inputs = Inputs(self, self.limits, self.loop, self.groups.inputs)
        world = self.frames.world
        self.odom = self.inputs.inbox(
            Odometry, topics.ODOM,
            partial(cv.state_from_odometry, world_frame=world, body_frame=self.frames.body,
                    limits=self.input_limits),
            topics.INPUT_QOS, name="odom", on_value=lambda _x: self._try_step(),
        )
        self.sonar = self.cfg.obstacle_source == "sonar"
        self.tracking = declare_dataclass(self, ObstacleTrackingParams, prefix="tracking.", read_only=("*",))
        self.tracks = ObstacleTracker(self.tracking)
        self.scan_used: float | None = None
        self.odom_history: deque = deque(maxlen=64)  # (t, x): the pose at a scan's stamp
        self.estimates_pub = None
        self.scan_in = None
        if self.sonar:
            self.scan_in = self.inputs.inbox(
                LaserScan, topics.SONAR, partial(cv.scan_from_laserscan, body_frame=self.frames.body),
                topics.INPUT_QOS, name="sonar", on_value=lambda _s: self._try_step(), require_stamp=True,
                max_bytes=HEADER_MAX_BYTES + 8 * cv.MAX_SCAN_BEAMS + 256,
            )
        self.obstacles = None if self.sonar else self.inputs.inbox(
            MarkerArray, topics.OBSTACLES,
            partial(cv.obstacles_from_markers, world_frame=world, limits=self.input_limits,
                    position_sigma=float(self.cfg.obstacle_position_sigma),
                    velocity_sigma=float(self.cfg.obstacle_velocity_sigma)),
            topics.INPUT_QOS, name="obstacles",
            on_value=self._on_obstacles, stamp_of=cv.obstacles_stamp, require_stamp=True,
            count=("markers", "max_obstacle_markers", marker_count, self.cfg.max_obstacle_markers),
            max_bytes=HEADER_MAX_BYTES + self.cfg.max_obstacle_markers * PER_MARKER_MAX_BYTES,
        )
        # Goals come from any tool (RViz, Nav2, a script), several of them: no single source; an
        # unstamped goal (stamp 0) is fine.
        self.goal_in = self.inputs.inbox(
            PoseStamped, topics.GOAL,
            partial(cv.pose_from_pose_stamped, world_frame=world, limits=self.input_limits),
            topics.INPUT_QOS, name="goal",
            on_value=self._on_goal, single_source=False, unstamped_ok=True,
        )
        # Plan sharing in a fleet (docs/FLEETS.md): the other vehicles' plans; off by default.
        self.peers = PeerPlans(self, self.inputs, world, self.input_limits)
        self.inputs.verify_sources()
        if self.sonar and self.peers.sharing.enabled:
            # A sonar track is anonymous: no plan could be matched to it, sharing would silently do nothing.
            raise ValueError("plan_sharing.enabled: true needs obstacle_source: markers (a sonar's tracks "
                             "carry no vehicle identity to match another vehicle's plan to; docs/FLEETS.md)")
        # A goal parameter is checked against the obstacles once they are known (first message).
        self.pending_goal = np.asarray(self.cfg.goal, dtype=float)
        if not all(math.isfinite(v) for v in self.pending_goal):
            self.pending_goal = None
        self.create_timer(self.cfg.status_period_s, self._report_idle, clock=steady_clock(),
                          callback_group=self.groups.watchdog)
        self.create_timer(1.0, self._report_inputs, clock=steady_clock(), callback_group=self.groups.watchdog)
        refuse_undeclared(self)
        self.start()

    # --- lifecycle ------------------------------------------------------------------------------

    def configure_node(self):
        """Build the planner (its OCP) and the (lifecycle) publishers."""
        self.planner = EventTriggeredPlanner(self.planner_params, fixed_point=self.cfg.fixed_point)
        # The first solve searches: the search's import (begun at construction) must end before the first
        # step, not in it; the simulator may step before this node is activated, so it is waited for here
        # (docs/PERFORMANCE.md, start-up).
        wait_search_ready()
        if self.planner_params.guidance:
            # That warm-up searched in a thread of its own; a step's own first search would still grow
            # its thread's malloc arena: 7.3-10.7 ms on fig4's step 0, 4.6-5.9 ms after one search here
            # (docs/PERFORMANCE.md "Step 0"). Steps run in the input thread (an input's delivery, inline)
            # and in the control thread (one queued behind another call): both search once here.
            try:
                self.loop.run_and_wait(warm_up_search, self.planner_params)
                run_in_group(self, self.groups.inputs, warm_up_search, self.planner_params)
            except Exception as err:  # noqa: BLE001 - a warm-up: the first search then pays, or fails itself
                self.get_logger().warning(f"the guide search's warm-up failed ({type(err).__name__}: {err}); "
                                          "the first search pays its cost")
        self.path_pub = self.create_lifecycle_publisher(Path, topics.PLAN, topics.LATCHED_QOS)
        self.path_wire = PathWire(self.frames.world)
        for poses in (self.planner.params.N_p + 1, 1):  # its plans and the hold path, off the first step
            self.path_wire.prepare(poses)
        self.step_pub = self.create_lifecycle_publisher(Header, topics.PLANNER_STEP, topics.STEP_QOS)
        self.diag_pub = self.create_lifecycle_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                        topics.DIAGNOSTICS_QOS)
        if self.sonar:
            self.tracks.reset()
            self.scan_used = None
            self.estimates_pub = self.create_lifecycle_publisher(MarkerArray, topics.OBSTACLES_ESTIMATED,
                                                                 topics.CONTROL_QOS)
            self.estimates_wire = ObstacleWire(self.frames.world)
        p = self.planner.params
        self.get_logger().info(
            f"EMPC planner up (configured): solver {p.solver}, N_p = {p.N_p}, T = {p.T} s, "
            f"{'event' if p.event_triggered else 'time'}-triggered, A = {tuple(self.cfg.fixed_point)}, "
            f"world frame {self.frames.world}"
        )

    def activate_node(self):
        self.active = True
        self.loop.post("activate", self._try_step)  # odometry that came while inactive

    def deactivate_node(self):
        self.active = False  # no plans, no step notes

    def cleanup_node(self):
        for pub in (self.path_pub, self.step_pub, self.diag_pub, self.estimates_pub):
            if pub is not None:
                self.destroy_lifecycle_publisher(pub)
        self.path_pub = self.step_pub = self.diag_pub = self.estimates_pub = None
        self.planner = None
        self.last_done = None

    def shutdown_node(self):
        self.active = False

    def _apply_live_changes(self):
        """A live PlannerParams change: a new planner with it, the goal kept (control thread)."""
        new = self.live.take().get("planner")
        if new is None or self.planner is None:
            return
        target = self.planner.target
        self.planner = EventTriggeredPlanner(new, fixed_point=self.cfg.fixed_point)
        self.planner_params = new
        self.retunes += 1
        if target is not None:
            self._set_goal(target)
        self.get_logger().info(f"planner parameters changed live: v_max = {new.v_max} m/s, "
                               f"omega_max = {new.omega_max} rad/s")

    # --- goal (control thread) ------------------------------------------------------------------

    def _on_goal(self, pose):
        if self.planner is None:
            self.pending_goal = pose  # set once configured
            return
        self.pending_goal = None
        self._set_goal(pose)
        # Plan on the odometry and obstacles already here: a goal taken after the last of them (the
        # inputs are handled in their waitables' order within one wake-up) must not wait for the next.
        self._try_step()

    def _on_obstacles(self, _obstacles):
        if self.planner is None:
            return
        if self.pending_goal is not None:
            goal, self.pending_goal = self.pending_goal, None
            self._set_goal(goal)
        self._try_step()

    def _known_obstacles(self):
        """The obstacles as known now (None: not yet): the last message, or the tracks once a scan came."""
        if self.sonar:
            return self.tracks.estimates() if self.tracks.scans else None
        return self.obstacles.value

    def _set_goal(self, pose):
        # Another vehicle of a fleet on the goal is passing, not a wall: it does not refuse the goal.
        obstacles = [o for o in self._known_obstacles() or [] if not is_vehicle_obstacle(o.id)]
        try:
            self.planner.set_goal(pose, obstacles)
        except Exception as err:  # GoalRejected, or whatever the obstacles make the check raise
            self.goal_refusal = str(err) if isinstance(err, GoalRejected) else f"{type(err).__name__}: {err}"
            self.get_logger().error(f"goal refused: {self.goal_refusal}")
            return
        self.goal_refusal = ""
        self.stopped_for_no_plan = False
        self.get_logger().info(f"goal set to ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:.3f})")

    # --- one step (control thread) --------------------------------------------------------------

    def _try_step(self):
        if not self.active or self.planner is None:
            return
        if self.odom.value is not None:
            if not self.odom_history or self.odom_history[-1][0] != self.odom.stamp:
                self.odom_history.append((self.odom.stamp, self.odom.value))
        if self.sonar:
            self._take_scan()
        if self.pending_goal is not None and self._known_obstacles() is not None:
            goal, self.pending_goal = self.pending_goal, None
            self._set_goal(goal)
        self._apply_live_changes()
        if self.odom.value is None or self._known_obstacles() is None or self.planner.target is None:
            return
        t = self.odom.stamp
        if self.last_done is not None and t <= self.last_done:
            return
        if self.sonar:
            if self.cfg.obstacle_sync == "exact":
                k = int(round(t / self.planner.params.T))
                fresh = self.scan_used is not None and abs(self.scan_used - t) <= 1e-6
                if k % self.cfg.sonar_steps == 0 and not fresh:
                    return  # wait for this step's scan
                self.period_guard.observe(t)
            self.last_done = t
            estimates = self.tracks.estimates(t)
            self.estimates_pub.publish(self.estimates_wire.serialized(estimates, t))  # obstacles_to_markers
            self._step(t, self.odom.value, estimates)
            return
        obstacles_at = None  # the obstacles' stamp, when they must be predicted to t ("latest")
        if self.cfg.obstacle_sync == "exact":
            if self.obstacles.stamp is None or abs(self.obstacles.stamp - t) > 1e-6:
                return  # wait for this step's obstacles
            self.period_guard.observe(t)
        elif self.obstacles.stamp is not None:
            obstacles_at = self.obstacles.stamp
        self.last_done = t
        self._step(t, self.odom.value, self.obstacles.value, obstacles_at)

    def _take_scan(self):
        """Feed a new scan to the tracker, with the odometry at its stamp (lock-step: exactly that
        stamp; else the nearest one kept, within one period); until then the scan waits."""
        scan = self.scan_in.value
        if scan is None or (self.scan_used is not None and scan.t <= self.scan_used) or not self.odom_history:
            return
        t_odom, x = min(self.odom_history, key=lambda item: abs(item[0] - scan.t))
        tolerance = 1e-6 if self.cfg.obstacle_sync == "exact" else self.planner_params.T + 1e-9
        if abs(t_odom - scan.t) > tolerance:
            return
        self.tracks.update(scan, np.asarray(x[:3], dtype=float))
        self.scan_used = scan.t

    def _step(self, t, x, obstacles, obstacles_at=None):
        """One planner step at t; whatever happens, the step's note and diagnostics are published."""
        try:
            if obstacles_at is not None:
                obstacles = [ob.predicted(t - obstacles_at) for ob in obstacles]
            level, message, values = self._plan(t, x, obstacles)
        except FatalNodeError:
            raise
        except Exception as err:  # nothing escapes a step: keep the last plan while clear, or stop
            level, message, values = self._step_failed(t, x, obstacles, err)
        self.step_pub.publish(planner_step_serialized(t, self.last_path_stamp))  # cv.planner_step_to_msg's
        if self.rate.due(t, level):
            values.update(self._counters())
            values["v_max"] = self.planner.params.v_max
            self._report(level, message, values, stamp=cv.sec_to_time(t))

    def _report(self, level: int, message: str, values: dict, stamp=None):
        """Publish the planner's own status (``<ns>/empc_planner: planning``, or the legacy name)."""
        if self.diag_pub is not None:
            self.diag_pub.publish(self.status_wire.serialized(level, message, values, stamp))

    def _plan(self, t, x, obstacles) -> tuple[int, str, dict]:
        world_velocity = cv.world_velocity(x)
        planner = self.planner
        assert planner is not None  # a step runs only while configured and active
        obstacles = self.peers.refine(t, list(obstacles), planner.params.N_p * planner.params.T)
        result = planner.step(t, x[:3], obstacles, velocity=world_velocity)
        if result.solved:
            self.solves += 1
            self.solves_by_cause[result.cause] += 1
        if result.plan is not None:
            self._publish_path(result.plan)
            self.stopped_for_no_plan = False
        elif result.status == STATUS_NO_PLAN and not self.stopped_for_no_plan:
            self._stop(t, x, f"no_feasible_plan at t = {t:.2f} s")
        level = {STATUS_NO_PLAN: diag.ERROR, STATUS_EVASIVE: diag.WARN, STATUS_FALLBACK: diag.WARN}.get(
            result.status, diag.OK)
        if (result.stalled or result.guide == GUIDE_NO_WAY) and level == diag.OK:
            level = diag.WARN  # the global guide finds no way, or no progress along it after its re-plans
        return level, result.status, {
            "t": t,
            "solved": result.solved,
            "cause": result.cause or "",
            "kappa": result.kappa,
            "hazard": result.hazard,
            "hazard_rate": result.hazard_rate,
            "a_delta": result.a_delta,
            "fixed_point_hazard": result.fixed_point_hazard,
            "solve_ms": result.solve_time * 1e3,
            "solver_status": result.solver_status,
            "reached": result.reached,
            "guide": result.guide,
            "progress_m": result.progress,
            "stalled": result.stalled,
            "guide_search_ms": result.guide_search_time * 1e3,
            **self.peers.values(),
        }

    def _stop(self, t, x, why: str):
        """Hand the tracker a one-pose path that holds the vehicle where it is."""
        self.get_logger().error(f"{why}: stopping at the current pose")
        self._publish_path(cv.station_plan(x[:3], t))
        self.stopped_for_no_plan = True

    def _step_failed(self, t, x, obstacles, err: Exception) -> tuple[int, str, dict]:
        self.step_exceptions += 1
        self.last_step_error = f"{type(err).__name__}: {err}"[:300]
        self.get_logger().error(f"planner step at t = {t:.3f} s raised {self.last_step_error} "
                                f"({self.step_exceptions} so far)", throttle_duration_sec=5.0)
        planner = self.planner
        assert planner is not None  # a step runs only while configured and active
        if planner.stored_plan_is_clear(t, x[:3], obstacles):
            action = "keeping the last plan (still clear)"
        else:
            action = "stopped (hold path)"
            if not self.stopped_for_no_plan:
                self._stop(t, x, f"step failed at t = {t:.2f} s")
                try:
                    planner.trigger.invalidate()  # the next step that works plans afresh
                except Exception as inner:
                    self.get_logger().error(f"could not reset the trigger: {inner}")
        return diag.ERROR, f"step failed ({type(err).__name__}): {action}", {
            "t": t, "solved": False, "step_error": self.last_step_error, "action": action,
        }

    def _counters(self) -> dict:
        return {
            "solves": self.solves,
            "paths_published": self.paths_published,
            "solves_by_cause": ",".join(f"{k}={v}" for k, v in sorted(self.solves_by_cause.items())),
            "step_exceptions": self.step_exceptions,
            "retunes": self.retunes,
            "live_refused": self.live.refused,
            "callback_exceptions": self.loop.exceptions,
            "inputs_superseded": self.loop.superseded,  # accepted inputs a newer one replaced unhandled
            **({"obstacle_source": "sonar", "scans_tracked": self.tracks.scans,
                "tracks_confirmed": len(self.tracks.estimates())} if self.sonar else {}),
            **self.inputs.values(),
        }

    def _publish_path(self, plan):
        """Publish the plan's Path (``conversions.plan_to_path``'s message, as bytes: wire.PathWire)."""
        self.path_pub.publish(self.path_wire.serialized(plan))
        self.paths_published += 1
        self.last_path_stamp = cv.path_stamp(plan)

    # --- reports (watchdog thread) --------------------------------------------------------------

    def _report_idle(self):
        """Say why nothing is planned, so a silent planner is never a mystery."""
        if not self.active or self.planner is None:
            return
        reasons = []
        if self.odom.value is None:
            reasons.append(f"no valid odometry on {self.resolve_topic_name(topics.ODOM)}")
        if self.sonar and self.scan_in.value is None:
            reasons.append(f"no valid sonar scan on {self.resolve_topic_name(topics.SONAR)}")
        elif not self.sonar and self.obstacles.value is None:
            reasons.append(f"no valid obstacles on {self.resolve_topic_name(topics.OBSTACLES)}")
        if self.planner.target is None and self.pending_goal is None:
            reasons.append(self.goal_refusal or f"no goal (parameter goal or {topics.GOAL})")
        if not reasons:
            return
        message = "idle: " + "; ".join(reasons)
        self.get_logger().warning(message, throttle_duration_sec=5.0)
        self._report(diag.WARN, message, {"solves": self.solves, **self.inputs.values()})

    def _report_inputs(self):
        if self.diag_pub is None:
            return
        self.inputs.check_graph()
        self.diag_pub.publish(diag.input_status(self, self.inputs, naming=self.naming,
                                                hardware=self.hardware))

    def close(self):
        self.inputs.close()


main = main_for(PlannerNode)

if __name__ == "__main__":
    main()
