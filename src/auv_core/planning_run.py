"""Planner-only run of a scene (Section 5.1 of the paper): the vehicle follows the planner's command
kinematically (SPEC §1), obstacles move by ``scene.obstacles_at``. Used by the reproduction script and
the planner's tests. Pure: simulated time only.

Clearance is ‖p − o_j(t)‖ − r_j − r_auv [m] (vehicle hull to obstacle surface): at the samples, and
between them along the vehicle's RK4 path against the obstacles' true motion (``check_substeps`` points
per interval). Negative means a collision.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .geometry import clearance, unicycle_rollout, wrap_angle
from .mission import Mission
from .planner import STATUS_NO_PLAN, EventTriggeredPlanner, PlannerStep
from .scene import Scene, obstacles_at


@dataclass
class PlanningRun:
    """Record of one run: per-step times, poses (K+1, 3), commands (K, 2), the planner's steps."""

    scene: str
    event_triggered: bool
    times: np.ndarray
    poses: np.ndarray
    commands: np.ndarray
    steps: list[PlannerStep] = field(repr=False)
    reached: bool
    no_feasible_plan: bool
    min_clearance_sampled: float
    min_clearance_between: float
    path_length: float
    time_to_target: float | None

    @property
    def solves(self) -> int:
        return sum(1 for s in self.steps if s.solved)

    def solves_by_cause(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for s in self.steps:
            if s.solved:
                assert s.cause is not None, "a solve always has a cause"
                out[s.cause] = out.get(s.cause, 0) + 1
        return out

    def solve_times(self) -> np.ndarray:
        return np.array([s.solve_time for s in self.steps if s.solved])

    def summary(self) -> dict[str, Any]:
        st = self.solve_times()
        return {
            "scene": self.scene, "trigger": self.event_triggered, "steps": len(self.steps),
            "solves": self.solves, "solves_by_cause": self.solves_by_cause(), "reached": self.reached,
            "no_feasible_plan": self.no_feasible_plan,
            "min_clearance_sampled_m": self.min_clearance_sampled,
            "min_clearance_between_m": self.min_clearance_between,
            "path_length_m": self.path_length, "time_to_target_s": self.time_to_target,
            "solve_ms_median": float(np.median(st) * 1e3) if st.size else None,
            "solve_ms_p95": float(np.percentile(st, 95) * 1e3) if st.size else None,
        }


def planning_mission(scene: Scene, **planner_overrides: Any) -> Mission:
    """The mission of a planner-only run: the vehicle follows the plan exactly (kinematically), so it
    plans for the vehicle's own radius (no tracking margin). Section 5.1 is the paper's method: the
    global guide off and one Gauss-Newton QP per event-triggered solve (as Table 1 was measured), unless
    ``guidance`` / ``event_rti_iterations`` are passed."""
    planner_overrides.setdefault("guidance", False)
    planner_overrides.setdefault("event_rti_iterations", None)
    return Mission(scene, tracking_margin=0.0, planner=planner_overrides)


def run_scene(mission: Mission, *, duration: float | None = None, stop_at_goal: bool = True,
              stop_on_no_plan: bool = False) -> PlanningRun:
    """Run the planner of ``mission`` on its scene from the start for ``duration`` [s] (default the
    scene's). Clearance is measured for the vehicle's radius (``mission.vehicle.radius``)."""
    scene = mission.scene
    params = mission.planner_params
    r_auv = mission.vehicle.radius
    planner = EventTriggeredPlanner(params, fixed_point=mission.fixed_point)
    planner.set_goal(scene.target, obstacles_at(scene, 0.0))
    T = params.T
    horizon = scene.duration if duration is None else duration
    n_steps = int(round(horizon / T))
    pose = np.asarray(scene.start, dtype=float)
    poses, commands, times, steps = [pose.copy()], [], [], []
    min_sampled = clearance(pose[:2], obstacles_at(scene, 0.0), r_auv)
    min_between = min_sampled
    reached, no_plan, t_reach = False, False, None
    sub = params.check_substeps
    for k in range(n_steps):
        t = k * T
        obstacles = obstacles_at(scene, t)
        if planner.reached(pose):
            reached, t_reach = True, t
            if stop_at_goal:
                break
        result = planner.step(t, pose, obstacles)
        steps.append(result)
        times.append(t)
        u = np.array(result.command)
        commands.append(u)
        if result.status == STATUS_NO_PLAN:
            no_plan = True
            if stop_on_no_plan:
                break
        # Between samples: the vehicle's own path against the obstacles' true motion.
        sub_p = planner.ocp.dense_path(pose, u[None, :])
        sub_t = t + (T / sub) * np.arange(sub_p.shape[0])
        for ts, ps in zip(sub_t[1:], sub_p[1:], strict=True):
            min_between = min(min_between, clearance(ps[:2], obstacles_at(scene, float(ts)), r_auv))
        pose = unicycle_rollout(pose, u[None, :], T)[-1]
        pose[2] = wrap_angle(pose[2])
        poses.append(pose.copy())
        min_sampled = min(min_sampled, clearance(pose[:2], obstacles_at(scene, t + T), r_auv))
    else:
        if planner.reached(pose):
            reached, t_reach = True, n_steps * T
    p = np.array(poses)
    length = float(np.sum(np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))))
    return PlanningRun(scene.name, params.event_triggered, np.array(times), p,
                       np.array(commands).reshape(-1, 2), steps, reached, no_plan, min_sampled,
                       min(min_between, min_sampled), length, t_reach)


__all__ = ["PlanningRun", "planning_mission", "run_scene"]
