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
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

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
from auv_msgs_py.inbox import Inbox
from auv_msgs_py.node_runtime import LockstepPeriodGuard, main_for, steady_clock
from auv_msgs_py.params import declare_dataclass


@dataclass(frozen=True)
class PlannerNodeParams:
    """Node-level settings of the planner (the method's own are ``PlannerParams``)."""

    goal: tuple = (math.nan, math.nan, math.nan)  # x, y, psi [m, m, rad]; NaN: wait for goal_pose
    fixed_point: tuple = (0.0, 0.0)  # the trigger's point A [m] (the mission passes the scene's)
    obstacle_sync: str = "latest"  # "exact": same stamp as odometry; "latest": newest, predicted
    status_period_s: float = 1.0  # wall s between "why I am idle" reports

    def __post_init__(self):
        if self.obstacle_sync not in ("exact", "latest"):
            raise ValueError(f"obstacle_sync must be 'exact' or 'latest', got {self.obstacle_sync!r}")
        if len(self.goal) != 3:
            raise ValueError(f"goal must be [x, y, psi], got {self.goal!r}")
        if len(self.fixed_point) != 2 or not all(math.isfinite(v) for v in self.fixed_point):
            raise ValueError(f"fixed_point must be two finite numbers, got {self.fixed_point!r}")
        if not self.status_period_s > 0:
            raise ValueError(f"status_period_s must be > 0, got {self.status_period_s!r}")


class PlannerNode(Node):
    def __init__(self):
        super().__init__("empc_planner")
        self.cfg = declare_dataclass(self, PlannerNodeParams)
        self.planner = EventTriggeredPlanner(
            declare_dataclass(self, PlannerParams), fixed_point=self.cfg.fixed_point
        )
        self.solves = 0
        self.solves_by_cause: Counter = Counter()
        self.paths_published = 0
        self.last_path_stamp = None
        self.last_done: float | None = None
        self.stopped_for_no_plan = False
        self.goal_refusal = ""
        self.period_guard = LockstepPeriodGuard(self.get_name(), "T", self.planner.params.T,
                                                enabled=self.cfg.obstacle_sync == "exact")

        self.path_pub = self.create_publisher(Path, topics.PLAN, topics.LATCHED_QOS)
        self.step_pub = self.create_publisher(Header, topics.PLANNER_STEP, topics.STEP_QOS)
        self.diag_pub = diag.publisher(self)
        self.odom = Inbox(
            self, Odometry, topics.ODOM, cv.state_from_odometry, topics.CONTROL_QOS,
            on_value=lambda _x: self._try_step(),
        )
        self.obstacles = Inbox(
            self, MarkerArray, topics.OBSTACLES, cv.obstacles_from_markers, topics.CONTROL_QOS,
            on_value=self._on_obstacles, stamp_of=cv.obstacles_stamp,
        )
        self.goal_in = Inbox(
            self, PoseStamped, topics.GOAL, cv.pose_from_pose_stamped, topics.CONTROL_QOS,
            on_value=self._on_goal,
        )
        # A goal parameter is checked against the obstacles once they are known (first message).
        self.pending_goal = np.asarray(self.cfg.goal, dtype=float)
        if not all(math.isfinite(v) for v in self.pending_goal):
            self.pending_goal = None
        self.create_timer(self.cfg.status_period_s, self._report_idle, clock=steady_clock())
        p = self.planner.params
        self.get_logger().info(
            f"EMPC planner up: solver {p.solver}, N_p = {p.N_p}, T = {p.T} s, "
            f"{'event' if p.event_triggered else 'time'}-triggered, A = {tuple(self.cfg.fixed_point)}"
        )

    # --- goal -----------------------------------------------------------------------------------

    def _on_goal(self, pose):
        self.pending_goal = None
        self._set_goal(pose)

    def _on_obstacles(self, _obstacles):
        if self.pending_goal is not None:
            goal, self.pending_goal = self.pending_goal, None
            self._set_goal(goal)
        self._try_step()

    def _set_goal(self, pose):
        obstacles = self.obstacles.value or []
        try:
            self.planner.set_goal(pose, obstacles)
        except GoalRejected as err:
            self.goal_refusal = str(err)
            self.get_logger().error(f"goal refused: {err}")
            return
        self.goal_refusal = ""
        self.stopped_for_no_plan = False
        self.get_logger().info(f"goal set to ({pose[0]:.3f}, {pose[1]:.3f}, {pose[2]:.3f})")

    # --- one step -------------------------------------------------------------------------------

    def _try_step(self):
        if self.odom.value is None or self.obstacles.value is None or self.planner.target is None:
            return
        t = self.odom.stamp
        if self.last_done is not None and t <= self.last_done:
            return
        obstacles = self.obstacles.value
        if self.cfg.obstacle_sync == "exact":
            if self.obstacles.stamp is None or abs(self.obstacles.stamp - t) > 1e-6:
                return  # wait for this step's obstacles
            self.period_guard.observe(t)
        elif self.obstacles.stamp is not None:
            obstacles = [ob.predicted(t - self.obstacles.stamp) for ob in obstacles]
        self.last_done = t
        self._step(t, self.odom.value, obstacles)

    def _step(self, t, x, obstacles):
        world_velocity = cv.world_velocity(x)
        result = self.planner.step(t, x[:3], obstacles, velocity=world_velocity)
        if result.solved:
            self.solves += 1
            self.solves_by_cause[result.cause] += 1
        if result.plan is not None:
            self._publish_path(cv.plan_to_path(result.plan))
            self.stopped_for_no_plan = False
        elif result.status == STATUS_NO_PLAN and not self.stopped_for_no_plan:
            # Stop: hand the tracker a one-pose path that holds the vehicle where it is.
            self.get_logger().error(f"no_feasible_plan at t = {t:.2f} s: stopping at the current pose")
            self._publish_path(cv.station_path(x[:3], t))
            self.stopped_for_no_plan = True
        self.step_pub.publish(cv.planner_step_to_msg(t, self.last_path_stamp))
        level = {STATUS_NO_PLAN: diag.ERROR, STATUS_EVASIVE: diag.WARN, STATUS_FALLBACK: diag.WARN}.get(
            result.status, diag.OK)
        self.diag_pub.publish(
            diag.diagnostic_array(
                self, level, result.status,
                {
                    "t": t,
                    "solved": result.solved,
                    "cause": result.cause or "",
                    "solves": self.solves,
                    "paths_published": self.paths_published,
                    "solves_by_cause": ",".join(f"{k}={v}" for k, v in sorted(self.solves_by_cause.items())),
                    "kappa": result.kappa,
                    "hazard": result.hazard,
                    "hazard_rate": result.hazard_rate,
                    "a_delta": result.a_delta,
                    "fixed_point_hazard": result.fixed_point_hazard,
                    "solve_ms": result.solve_time * 1e3,
                    "solver_status": result.solver_status,
                    "reached": result.reached,
                    "odom_rejected": self.odom.rejected,
                    "obstacles_rejected": self.obstacles.rejected,
                    "goal_rejected": self.goal_in.rejected,
                },
                stamp=cv.sec_to_time(t),
            )
        )

    def _publish_path(self, path: Path):
        self.path_pub.publish(path)
        self.paths_published += 1
        self.last_path_stamp = path.header.stamp

    def _report_idle(self):
        """Say why nothing is planned, so a silent planner is never a mystery."""
        reasons = []
        if self.odom.value is None:
            reasons.append(f"no valid odometry on {self.resolve_topic_name(topics.ODOM)}")
        if self.obstacles.value is None:
            reasons.append(f"no valid obstacles on {self.resolve_topic_name(topics.OBSTACLES)}")
        if self.planner.target is None and self.pending_goal is None:
            reasons.append(self.goal_refusal or f"no goal (parameter goal or {topics.GOAL})")
        if not reasons:
            return
        message = "idle: " + "; ".join(reasons)
        self.get_logger().warning(message, throttle_duration_sec=5.0)
        self.diag_pub.publish(
            diag.diagnostic_array(
                self, diag.WARN, message,
                {"solves": self.solves, "odom_rejected": self.odom.rejected,
                 "obstacles_rejected": self.obstacles.rejected, "goal_rejected": self.goal_in.rejected},
            )
        )


main = main_for(PlannerNode)

if __name__ == "__main__":
    main()
