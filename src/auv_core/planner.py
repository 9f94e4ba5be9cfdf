"""The event-triggered planner (SPEC §3, §4, Algorithm 1): OCP + κ switch + trigger + fallback.

``EventTriggeredPlanner.step(t, pose, obstacles)`` is one pass of Algorithm 1's loop: t [s] (from the
caller, never from a clock), pose (x [m], y [m], ψ [rad]) measured in the world frame ENU (REP-103),
obstacles as ``ObstacleState`` with velocities. It returns the (v [m/s], ω [rad/s]) to apply now and,
when it solved, the new ``Plan`` (times t + i·T, N_p+1 poses, N_p inputs).

Safety: every plan is checked against all obstacles predicted at constant velocity, at the samples and
between them (``check_substeps`` per interval, the vehicle's own RK4 path). A solve that fails or whose
plan does not pass is discarded and the recovery runs (``recovery``, beyond the SPEC): boxed SQP from a
few topologically distinct guesses (planner_guesses), then the clear unoptimised guess (an evasive
manoeuvre). If none is clear, the last feasible sequence is kept while its remainder, rolled out from
the measured pose, still passes the same check; otherwise the planner commands zero velocity and
reports ``no_feasible_plan``. No plan that enters an obstacle (by r_j + r_auv) is ever returned —
except, for a vehicle whose speed cannot change at once (a measured velocity and ``surge_accel_max``),
when nothing is clear: then stopping is not an option either, and the sequence going least deep into
the inflated circles is returned (``evasive_plan``, the depth in its solver status).

Beyond the SPEC's kinematic model, for a vehicle that cannot change speed at once (docs/PLANNING.md,
"Plans the vehicle can follow"): given a measured velocity, the recovery (which also makes the first
plan) chooses among sequences whose first speed is within a_max·T of the measured surge speed
(``surge_accel_max``; its guesses ramp from it); and the trigger re-solves when the measured position
is more than ``off_plan_distance`` from the stored plan's. Both are inert when the vehicle follows the
plan exactly (the planner-only run passes no velocity, and its pose is the plan's).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .geometry import gaps, obstacle_array, predicted_centres, wrap_angle
from .guidance import GlobalGuide
from .hazard import collision_hazard, hazard_rate_threshold
from .obstacles import ObstacleState
from .plan import Plan
from .planner_guesses import limit_surge_rate, recovery_guesses, steer_towards
from .planner_ocp import PlannerOCP
from .planner_params import SOLVERS, PlannerParams
from .trigger import (
    CAUSE_GUIDE_BLOCKED,
    CAUSE_GUIDE_STALLED,
    CAUSE_INITIAL,
    CAUSE_OBSTACLE_SET,
    CAUSE_RETRY,
    EventTrigger,
    KappaSwitch,
    is_estimate,
)

STATUS_SOLVED = "solved"                  # a new plan was computed and passed the check
STATUS_FOLLOWING = "following_plan"       # no event: executing the stored sequence
STATUS_FALLBACK = "fallback_last_plan"    # the solve failed; the last feasible sequence is still clear
STATUS_NO_PLAN = "no_feasible_plan"       # the solve failed and nothing clear is left: stop
STATUS_EVASIVE = "evasive_plan"           # no optimised plan was clear; an unoptimised clear manoeuvre

#: Causes on which the guide searches again (the picture changed, or the guide says so). On the other
#: causes (sequence exhausted, off plan, retry, waypoint) the stored guide path is reused: whether an
#: obstacle moved onto it is checked at every step (guide_blocked), for far less than a search.
_GUIDE_SEARCH_CAUSES = frozenset({CAUSE_INITIAL, CAUSE_OBSTACLE_SET, CAUSE_GUIDE_BLOCKED,
                                  CAUSE_GUIDE_STALLED})


def inflate_uncertain(obstacles: Sequence[ObstacleState], k: float, sweep: float) -> list[ObstacleState]:
    """Each estimated obstacle with its radius grown by k·√(σ_p² + (σ_w·τ)²) [m] (τ = ``sweep`` [s]):
    its centre's error now and the error its velocity's adds over the horizon (docs/SENSING.md). An
    obstacle known exactly (σ = 0, the ground truth) is returned as it is."""
    out = []
    for o in obstacles:
        if k > 0.0 and (o.position_sigma > 0.0 or o.velocity_sigma > 0.0):
            grow = k * math.hypot(o.position_sigma, o.velocity_sigma * sweep)
            o = dataclasses.replace(o, radius=o.radius + grow)
        out.append(o)
    return out


class GoalRejected(ValueError):
    """A goal the planner refuses (inside an obstacle, or not finite); the message says why."""


@dataclass(frozen=True)
class PlannerStep:
    """What one ``step`` decided. ``command`` = (v [m/s], ω [rad/s]) to apply from t until t + T."""

    t: float
    command: tuple[float, float]
    solved: bool                 # a solve was attempted at this step
    cause: str | None            # why (see trigger.CAUSES), None when no event fired
    plan: Plan | None            # the new plan when the solve succeeded
    status: str                  # STATUS_*
    kappa: int
    hazard: float                # A_s at the vehicle [(m/s)²]
    hazard_rate: float           # ΔA_s [(m/s)²/s]
    a_delta: float               # A_δ in force [(m/s)²/s]
    fixed_point_hazard: float    # A_s at A (measured)
    solve_time: float            # [s], 0 when no solve
    solver_status: str
    iterations: int
    reached: bool
    plan_deviation: float        # e(t) [m]: measured position to the stored plan's at t (NaN: none)
    guide: str = "off"           # guidance.GUIDE_*: off, direct (target in sight), guided, no_way
    aim: tuple[float, float, float] | None = None  # the pose the OCP pulled towards at this solve
    progress: float = math.nan   # distance left along the guide (cost-to-go) or straight [m]
    stalled: bool = False        # no progress along the guide after guide_stall_replans re-plans
    guide_search_time: float = 0.0  # wall time of a guide search at this step [s] (0: none)


@functools.lru_cache(maxsize=8)
def shared_ocp(params: PlannerParams) -> PlannerOCP:
    """One OCP per distinct parameter set, built once per process and reused by every planner."""
    return PlannerOCP(params)


class EventTriggeredPlanner:
    """Algorithm 1 as an object. Build once; call ``step`` every sample T."""

    def __init__(self, params: PlannerParams | None = None, target: Sequence[float] | None = None,
                 fixed_point: Sequence[float] = (0.0, 0.0), ocp: PlannerOCP | None = None) -> None:
        params = params or PlannerParams()
        self.params = params
        self.ocp = ocp if ocp is not None else shared_ocp(params)
        if self.ocp.params != params:
            raise ValueError("the OCP was built for different PlannerParams")
        self.trigger = EventTrigger(fixed_point, params.N_p, params.T, params.hazard,
                                    params.trigger_rel_tol, params.trigger_abs_tol,
                                    time_triggered=not params.event_triggered,
                                    off_plan_distance=params.off_plan_distance,
                                    noise_sigmas=params.trigger_noise_sigmas)
        self.kappa_switch = KappaSwitch(params.A_delta or 1.0, params.beta_ratio)
        self.guide = GlobalGuide(params)
        # Gauss-Newton QPs of the fast path (None: the solver's own count).
        self._fast_iterations = (params.event_rti_iterations if params.event_triggered
                                 and params.solver == "rti-daqp" else None)
        self.target: np.ndarray | None = None
        if target is not None:
            self.set_goal(target)
        self._plan: Plan | None = None
        self._prev_hazard: tuple[float, float] | None = None
        self._ids: frozenset[int] | None = None
        self._max_speed: dict[int, float] = {}
        self._last_command = (0.0, 0.0)
        self._retry = False

    # -- goal --------------------------------------------------------------------------------------
    def goal_problem(self, target: Sequence[float], obstacles: Sequence[ObstacleState] = ()) -> str | None:
        """Why ``target`` (x, y, ψ) cannot be a goal among ``obstacles``, or None if it can."""
        try:
            goal = np.asarray(target, dtype=float).reshape(3)
        except ValueError:
            return f"goal must be (x, y, psi), got {target!r}"
        if not np.all(np.isfinite(goal)):
            return f"goal must be finite, got {tuple(goal)}"
        hull_gaps = gaps(goal[None, :2], obstacles, self.params.r_auv)[0]
        for o, gap in zip(obstacles, hull_gaps, strict=True):
            if gap < 0.0:
                return (f"goal ({goal[0]:.3f}, {goal[1]:.3f}) is inside obstacle {o.id} (centre "
                        f"({o.center[0]:.3f}, {o.center[1]:.3f}), radius {o.radius:.3f} m + AUV radius "
                        f"{self.params.r_auv:.3f} m; {-gap:.3f} m too close)")
        return None

    def set_goal(self, target: Sequence[float], obstacles: Sequence[ObstacleState] = ()) -> None:
        """Set the target pose (x, y, ψ); raise GoalRejected (with the reason) if it is not admissible.

        A new goal invalidates the stored sequence, so the next step solves (cause ``initial``).
        """
        problem = self.goal_problem(target, obstacles)
        if problem:
            raise GoalRejected(problem)
        self.target = np.asarray(target, dtype=float).reshape(3).copy()
        self.target[2] = wrap_angle(float(self.target[2]))
        self.trigger.invalidate()
        self.guide.reset(self.target)

    def set_fixed_point(self, fixed_point: Sequence[float]) -> None:
        """Move the trigger's fixed point A [m]; the next step solves."""
        self.trigger.set_fixed_point(fixed_point)

    def reached(self, pose: Sequence[float] | np.ndarray) -> bool:
        """‖(x, y) − target‖ ≤ goal_tolerance [m] (heading is not required)."""
        return self.target is not None and math.dist(pose[:2], self.target[:2]) <= self.params.goal_tolerance

    @property
    def plan(self) -> Plan | None:
        """The stored (last feasible) plan."""
        return self._plan

    # -- one step of Algorithm 1 ------------------------------------------------------------------
    def step(self, t: float, pose: Sequence[float] | np.ndarray, obstacles: Sequence[ObstacleState],
             velocity: Sequence[float] | None = None) -> PlannerStep:
        """Decide the input for [t, t + T). ``velocity`` (ẋ, ẏ) [m/s] of the vehicle, measured: for A_s,
        and its surge component ẋ cos ψ + ẏ sin ψ bounds the first speed of the recovery's sequences
        (``surge_accel_max``).
        Default (None): the vehicle does what it was told — the velocity of the last command along the
        measured heading, and no bound (the kinematic model of SPEC §1)."""
        if self.target is None:
            raise RuntimeError("no goal set: call set_goal(target) first")
        pr = self.params
        t = float(t)
        pose = np.asarray(pose, dtype=float).reshape(3)
        obstacles = inflate_uncertain(obstacles, pr.uncertainty_sigmas, pr.sweep_time)
        arr = obstacle_array(obstacles)  # once per step, shared by everything below
        self._update_threshold(obstacles)
        v_now: float | None = None  # measured surge speed [m/s], when a velocity is measured
        if velocity is None:
            v = self._last_command[0]
            velocity = (v * math.cos(pose[2]), v * math.sin(pose[2]))
        else:
            v_now = float(velocity[0]) * math.cos(pose[2]) + float(velocity[1]) * math.sin(pose[2])
        hazard = collision_hazard(pose[:2], velocity, arr, pr.hazard)
        rate = 0.0
        if self._prev_hazard is not None and t > self._prev_hazard[0]:
            rate = (hazard - self._prev_hazard[1]) / (t - self._prev_hazard[0])
        self._prev_hazard = (t, hazard)
        kappa, switched_on = self.kappa_switch.update(rate)

        fixed_hazard = self.trigger.predictor.measure(arr)
        deviation = self._deviation(t, pose)
        cause = self.trigger.cause(t, obstacles, switched_on, measured=fixed_hazard,
                                   deviation=None if math.isnan(deviation) else deviation)
        if cause == CAUSE_OBSTACLE_SET and self._adoptable(t, pose, obstacles):
            self.trigger.adopt(t, obstacles, arr)
            cause = self.trigger.cause(t, obstacles, switched_on, measured=fixed_hazard,
                                       deviation=None if math.isnan(deviation) else deviation)
        guide_event = self.guide.observe(t, pose, arr)
        if cause is None:
            cause = guide_event
        if cause is None and self._retry:
            cause = CAUSE_RETRY
        common: dict[str, Any] = dict(t=t, kappa=kappa, hazard=hazard, hazard_rate=rate,
                                      a_delta=self.kappa_switch.a_delta, fixed_point_hazard=fixed_hazard,
                                      reached=self.reached(pose), plan_deviation=deviation)
        if cause is None:
            common.update(guide=self.guide.state, progress=self.guide.progress_measure(pose),
                          stalled=self.guide.stalled)
            command = self._stored_input(t)
            if command is not None:
                return self._emit(command, False, None, None, STATUS_FOLLOWING, 0.0, "", 0, common)
            cause = CAUSE_RETRY  # nothing stored covers t (cannot happen unless t jumped): solve

        searches = self.guide.searches
        aim = self.guide.aim(t, pose, arr, cause in _GUIDE_SEARCH_CAUSES or guide_event is not None)
        common.update(guide=self.guide.state, aim=(float(aim[0]), float(aim[1]), float(aim[2])),
                      progress=self.guide.progress_measure(pose), stalled=self.guide.stalled,
                      guide_search_time=self.guide.last_search_s if self.guide.searches > searches else 0.0)
        found = self._solve(t, pose, kappa, obstacles, arr, cause, aim, v_now)
        if found.plan is not None:
            self._plan = found.plan
            self._retry = False
            self.trigger.record_solve(t, obstacles, arr)
            inputs = _inputs(found.plan)
            command = (float(inputs[0, 0]), float(inputs[0, 1]))
            return self._emit(command, True, cause, found.plan, found.status, found.solve_time,
                              found.solver_status, found.iterations, common)
        # Nothing new is clear: keep the last feasible sequence while its remainder is still clear.
        self._retry = True
        remaining = self._remaining_inputs(t)
        if remaining is not None and self._plan_is_clear(pose, remaining, t, obstacles):
            command = (float(remaining[0, 0]), float(remaining[0, 1]))
            return self._emit(command, True, cause, None, STATUS_FALLBACK, found.solve_time,
                              found.solver_status, found.iterations, common)
        self._plan = None
        return self._emit((0.0, 0.0), True, cause, None, STATUS_NO_PLAN, found.solve_time,
                          found.solver_status, found.iterations, common)

    # -- solving -----------------------------------------------------------------------------------
    def _solve(self, t: float, pose: np.ndarray, kappa: int, obstacles: list[ObstacleState],
               arr: np.ndarray, cause: str, aim: np.ndarray, v_now: float | None = None) -> _Found:
        """A new plan that passes the collision check, or none (SPEC §3 and the recovery).

        1. The configured solver from the shifted previous plan (a real-time iteration by default).
        2. If that fails or is not clear (or there is no previous plan): boxed Gauss-Newton SQP from
           each of ``planner_guesses.recovery_guesses`` (and the warm start), the cheapest clear result.
        3. If no optimised sequence is clear: the clear raw guess closest to the target, if any — an
           evasive manoeuvre, e.g. stepping aside of an approaching obstacle (status ``evasive_plan``);
           failing that, with a bounded surge rate, the sequence going least deep into the circles.

        ``v_now`` [m/s], the measured surge speed: every candidate of 2. and 3. has its first speed
        bounded to |v_0 − v_now| ≤ a_max·T, the guesses ramping from v_now at a_max
        (``surge_accel_max``). Step 1 is not bounded: it starts from the plan the vehicle is following
        (bounding it too cost reached scenes in the soak, docs/PLANNING.md).
        """
        pr = self.params
        started = time.perf_counter()
        check = _ClearanceCheck(arr, pr.r_auv, pr.T / pr.check_substeps, self.ocp.dense_points, pose,
                                tail=pr.tail_check)
        warm = self._warm_start(t, pose, aim)
        param = self.ocp.parameter_vector(pose, aim, kappa, arr)
        dv = pr.surge_step_max
        reachable = None if v_now is None or dv is None else (v_now - dv, v_now + dv)
        bounds = self.ocp.input_bounds(reachable)
        iterations = 0
        status = "no_warm_start"
        if warm is not None and cause != CAUSE_INITIAL:
            sol = self.ocp.solve(pose, aim, kappa, obstacles, warm, is_clear=check, param=param,
                                 max_iter=self._fast_iterations)
            iterations, status = sol.iterations, sol.status
            followable = (reachable is None or not pr.fast_path_followable
                          or reachable[0] - 1e-9 <= sol.inputs[0, 0] <= reachable[1] + 1e-9)
            if not followable:
                status = "rti_first_speed_unreachable"
            if followable and sol.success and (sol.clear if sol.clear is not None else check(sol.dense)):
                return _Found(self._make_plan(t, sol.poses, sol.inputs), STATUS_SOLVED, sol.status,
                              sol.iterations, time.perf_counter() - started)
            if not pr.recovery:
                return _Found(None, STATUS_NO_PLAN, status if not sol.success else "plan_not_clear",
                              iterations, time.perf_counter() - started)
        guesses = recovery_guesses(pose, aim, obstacles, pr.N_p, pr.T, pr.v_max, pr.omega_max,
                                   pr.r_auv, pr.threat_times)
        if warm is not None:
            guesses.insert(0, ("warm", warm))
        if v_now is not None and dv is not None:
            guesses = [(name, limit_surge_rate(g, v_now, dv)) for name, g in guesses]
        best = None  # (cost, name, w, samples)
        p_vec, active = param
        max_iter = pr.sqp_max_iter_cold if cause == CAUSE_INITIAL else pr.recovery_iterations
        tried = []  # (name, inputs) of every optimised and raw sequence, for the evasive phase
        for name, guess in guesses:
            w0 = np.clip(guess.reshape(-1), *bounds)
            _, _, w, its, _ = self.ocp.solve_sqp(w0, p_vec, active, max_iter, bounds)
            iterations += its
            tried += [(name, w), (f"{name}_unoptimised", w0)]
            samples, dense = self.ocp.paths(pose, w)
            if check(dense):
                cost, _ = self.ocp.cost(w, p_vec, active)
                if best is None or cost < best[0]:
                    best = (cost, name, w, samples)
            if cause == CAUSE_INITIAL and best is not None and name == "toward_target":
                break  # a first plan: the direct guess, optimised and clear, is good enough
        if best is not None:
            _, name, w, samples = best
            return _Found(self._make_plan(t, samples, w.reshape(pr.N_p, 2)), STATUS_SOLVED,
                          f"recovered:{name}", iterations, time.perf_counter() - started)
        # Evasive phase: any tried sequence — optimised or not — clear over the horizon (without the
        # tail), and for obstacles whose inflated circle already holds the vehicle, going at most
        # escape_depth deeper than now on its way out (an obstacle closing in sideways can leave no
        # strictly receding path).
        # Ranked by how long its end pose stays free (the tail margin, capped at 0: every tail-clear one
        # is equally good), then by cost: here safety comes before the cost.
        escape = _ClearanceCheck(arr, pr.r_auv, pr.T / pr.check_substeps, self.ocp.dense_points, pose,
                                 pr.escape_depth if check.intruded else 0.0)
        evasive = None
        for name, w in tried:
            samples, dense = self.ocp.paths(pose, w)
            if escape(dense):
                cost, _ = self.ocp.cost(w, p_vec, active)
                rank = (-min(0.0, check.tail_margin(dense)), cost)
                if evasive is None or rank < evasive[0]:
                    evasive = (rank, name, w, samples)
        if evasive is not None:
            _, name, w, samples = evasive
            return _Found(self._make_plan(t, samples, w.reshape(pr.N_p, 2)), STATUS_EVASIVE,
                          f"evasive:{name}", iterations, time.perf_counter() - started)
        # Nothing is clear, even leaving. A vehicle that can stop at once (the kinematic model) stops.
        # One whose speed changes at most a_max·T per sample cannot: "stop" is itself one of the
        # ramped guesses (braking at a_max), so take the tried sequence going least deep into the
        # inflated circles (beyond the vehicle's depth in one that holds it), then by tail and cost.
        if v_now is not None and dv is not None and tried:
            deepest = None
            for name, w in tried:
                samples, dense = self.ocp.paths(pose, w)
                cost, _ = self.ocp.cost(w, p_vec, active)
                least = (check.intrusion(dense), -min(0.0, check.tail_margin(dense)), cost)
                if deepest is None or least < deepest[0]:
                    deepest = (least, name, w, samples)
            assert deepest is not None, "tried is not empty"
            (depth, _, _), name, w, samples = deepest
            return _Found(self._make_plan(t, samples, w.reshape(pr.N_p, 2)), STATUS_EVASIVE,
                          f"evasive_least_intrusion:{name}:{depth:.3f}m", iterations,
                          time.perf_counter() - started)
        return _Found(None, STATUS_NO_PLAN, f"{status}:recovery_failed", iterations,
                      time.perf_counter() - started)

    def _make_plan(self, t: float, poses: np.ndarray, inputs: np.ndarray) -> Plan:
        return Plan(t + self.params.T * np.arange(self.params.N_p + 1), poses, inputs)

    # -- helpers -----------------------------------------------------------------------------------
    def _emit(self, command: tuple[float, float], solved: bool, cause: str | None, plan: Plan | None,
              status: str, solve_time: float, solver_status: str, iterations: int,
              common: dict[str, Any]) -> PlannerStep:
        self._last_command = command
        return PlannerStep(command=command, solved=solved, cause=cause, plan=plan, status=status,
                           solve_time=solve_time, solver_status=solver_status, iterations=iterations,
                           **common)

    def _adoptable(self, t: float, pose: np.ndarray, obstacles: Sequence[ObstacleState]) -> bool:
        """A set change of estimated obstacles (now and at the last solve) that leaves the stored plan's
        remainder clear of every obstacle (inflated, predicted, between samples): no re-solve needed
        (``estimated_set_check``)."""
        if not (self.params.estimated_set_check and self.params.event_triggered
                and self.trigger.estimated_at_solve and all(is_estimate(o) for o in obstacles)):
            return False
        remaining = self._remaining_inputs(t)
        return remaining is not None and self._plan_is_clear(pose, remaining, t, obstacles)

    def _update_threshold(self, obstacles: Sequence[ObstacleState]) -> None:
        """A_δ (eq. 8) at the start and whenever the obstacle set changes (SPEC §2 Decision); each
        obstacle's ‖w_j‖_max is the largest speed seen for its id so far."""
        for o in obstacles:
            self._max_speed[o.id] = max(self._max_speed.get(o.id, 0.0), o.speed)
        ids = frozenset(o.id for o in obstacles)
        if self.params.A_delta is not None or ids == self._ids:
            if self.params.A_delta is not None:
                self.kappa_switch.set_threshold(self.params.A_delta)
            self._ids = ids
            return
        self._ids = ids
        speeds = [self._max_speed[i] for i in ids]
        # With no obstacle A_s ≡ 0 and κ can never switch; keep a positive threshold for the switch.
        a_delta = hazard_rate_threshold(speeds, self.params.v_max, self.params.T, self.params.K_t)
        self.kappa_switch.set_threshold(a_delta if a_delta > 0 else sys.float_info.max)

    def _index(self, t: float) -> int | None:
        if self._plan is None:
            return None
        i = int(math.floor((t - self._plan.times[0]) / self.params.T + 1e-6))
        return i if 0 <= i < len(self._plan) - 1 else None

    def _stored_input(self, t: float) -> tuple[float, float] | None:
        i = self._index(t)
        if i is None:
            return None
        u = _inputs(self._plan)[i]
        return (float(u[0]), float(u[1]))

    def _deviation(self, t: float, pose: np.ndarray) -> float:
        """e(t) = ‖(x, y) − (x_D, y_D)(t)‖ [m]: the measured position to the stored plan's at t
        (linear between its samples); NaN when no stored plan covers t."""
        i = self._index(t)
        if i is None:
            return math.nan
        assert self._plan is not None, "_index is not None only with a plan"
        times, poses = self._plan.times, self._plan.poses
        alpha = min(max((t - times[i]) / (times[i + 1] - times[i]), 0.0), 1.0)
        planned = (1.0 - alpha) * poses[i, :2] + alpha * poses[i + 1, :2]
        return math.hypot(pose[0] - planned[0], pose[1] - planned[1])

    def _remaining_inputs(self, t: float) -> np.ndarray | None:
        i = self._index(t)
        return None if i is None else _inputs(self._plan)[i:]

    def _warm_start(self, t: float, pose: np.ndarray, aim: np.ndarray) -> np.ndarray | None:
        """The stored inputs shifted to t (SPEC §3 warm start), padded by ``warm_pad``: "hold" repeats
        the last input; "steer" continues from the plan's predicted end pose (or the measured pose
        when the sequence is exhausted) turning towards the target at a speed that reaches it in the
        padded time — when the sequence is exhausted the whole guess is padding, and holding a turn
        for N_p steps is a poor guess for the single Gauss-Newton step of a real-time iteration."""
        if self._plan is None:
            return None
        pr = self.params
        i = self._index(t)
        stored = _inputs(self._plan)
        remaining = stored[i:] if i is not None else stored[:0]
        n_pad = pr.N_p - remaining.shape[0]
        if n_pad == 0:
            return remaining
        if pr.warm_pad == "hold":
            last = remaining[-1:] if remaining.shape[0] else stored[-1:]
            return np.vstack([remaining, np.repeat(last, n_pad, axis=0)])
        start = self._plan.poses[-1] if remaining.shape[0] else pose
        distance = math.dist(start[:2], aim[:2])
        speed = min(pr.v_max, distance / (n_pad * pr.T))
        heading = math.atan2(aim[1] - start[1], aim[0] - start[0])
        pad = steer_towards(start, heading, speed, n_pad, pr.T, pr.omega_max)
        return np.vstack([remaining, pad])

    def stored_plan_is_clear(self, t: float, pose: Sequence[float] | np.ndarray,
                             obstacles: Sequence[ObstacleState]) -> bool:
        """The keep-last-feasible check, for a caller whose ``step`` raised: the stored plan still covers
        t [s] and its remainder, rolled out from the measured ``pose``, avoids every obstacle predicted
        at constant velocity, between samples too. False when that cannot be evaluated."""
        try:
            remaining = self._remaining_inputs(t)
            return remaining is not None and self._plan_is_clear(pose, remaining, t, obstacles)
        except (ArithmeticError, ValueError, TypeError, IndexError, AttributeError):
            return False

    def _plan_is_clear(self, pose: Sequence[float] | np.ndarray, inputs: np.ndarray, t: float,
                       obstacles: Sequence[ObstacleState]) -> bool:
        """The path under ``inputs`` from ``pose`` avoids every predicted obstacle, between samples too."""
        pr = self.params
        dense = self.ocp.dense_path(pose, inputs[: pr.N_p])
        return _ClearanceCheck(obstacle_array(obstacles), pr.r_auv, pr.T / pr.check_substeps,
                               dense.shape[0], np.asarray(pose, dtype=float))(dense)


def _inputs(plan: Plan | None) -> np.ndarray:
    """The inputs of a plan this planner made (never None: its plans always carry them), for callers
    that found a plan stored (``_index`` is not None only then)."""
    assert plan is not None and plan.inputs is not None, "the planner's own plans carry their inputs"
    return plan.inputs


@dataclass(frozen=True)
class _Found:
    """What ``_solve`` found: a clear plan or None, with the solver's account."""

    plan: Plan | None
    status: str
    solver_status: str
    iterations: int
    solve_time: float


class _ClearanceCheck:
    """``check(dense_path) -> bool``: the path (poses at t + k·h, k = 0..; its first pose the measured
    one) keeps ≥ 0 clearance from every obstacle (``hazard.obstacle_array`` at t) predicted at constant
    velocity (hull r_auv to surface). The obstacles' predicted centres are computed once per step for
    all candidate paths.

    An obstacle whose inflated circle r_j + r_auv already contains the measured pose (the tracker's
    error against a plan that grazed it, or an obstacle that moved into a stopped vehicle) cannot be
    cleared at the first point by any path: for it the path must never come closer than the vehicle
    is now (less ``escape_depth`` [m], used only by the evasive phase) — leaving it, not entering it.
    Without this, the planner would stop exactly where a moving obstacle is about to run into it."""

    def __init__(self, o: np.ndarray, r_auv: float, h: float, points: int, pose: np.ndarray | None = None,
                 escape_depth: float = 0.0, tail: float = 0.0):
        self.empty = o.shape[0] == 0
        self.intruded = False
        if self.empty:
            return
        self.points = points
        self.ox, self.oy = predicted_centres(o, h * np.arange(points))
        self.reach2 = (o[:, 4] + r_auv) ** 2
        # The tail: the full path's last pose held for ``tail`` s more against the moving obstacles, so
        # a plan does not end where an obstacle is about to arrive (a gap closing behind the horizon).
        self.tail_x = self.tail_y = None
        if tail > 0.0:
            self.tail_x, self.tail_y = predicted_centres(o, h * (points - 1) + np.linspace(tail / 4, tail, 4))
        if pose is not None:
            d0 = (pose[0] - o[:, 0]) ** 2 + (pose[1] - o[:, 1]) ** 2
            inside = d0 < self.reach2
            self.intruded = bool(inside.any())
            # 1e-12 m² absorbs rounding at the first point (the path's first pose is the measured one).
            allowed = np.maximum(np.sqrt(d0) - escape_depth, 0.0) ** 2 - 1e-12
            self.reach2 = np.where(inside, allowed, self.reach2)

    def __call__(self, dense: np.ndarray) -> bool:
        if self.empty:
            return True
        k = dense.shape[0]
        dx = dense[:, 0:1] - self.ox[:k]
        dy = dense[:, 1:2] - self.oy[:k]
        if not np.all(dx * dx + dy * dy >= self.reach2):
            return False
        if self.tail_x is None or k != self.points:
            return True
        return self.tail_margin(dense) >= 0.0

    def intrusion(self, dense: np.ndarray) -> float:
        """max(0, max over the path and the obstacles of reach_j − d_kj) [m]: how far the path goes
        into an inflated circle r_j + r_auv (for one that holds the measured pose: beyond the vehicle's
        depth now, less escape_depth if this check was built with it); 0 without obstacles."""
        if self.empty:
            return 0.0
        k = dense.shape[0]
        d = np.hypot(dense[:, 0:1] - self.ox[:k], dense[:, 1:2] - self.oy[:k])
        return float(max(0.0, np.max(np.sqrt(np.maximum(self.reach2, 0.0)) - d)))

    def tail_margin(self, dense: np.ndarray) -> float:
        """min over the tail of (distance² − reach²) [m²] at the path's last pose: how far from being
        caught there it stays (+inf without obstacles or tail)."""
        if self.empty or self.tail_x is None:
            return math.inf
        dx = dense[-1, 0] - self.tail_x
        dy = dense[-1, 1] - self.tail_y
        return float(np.min(dx * dx + dy * dy - self.reach2))


__all__ = [
    "SOLVERS",
    "STATUS_EVASIVE",
    "STATUS_FALLBACK",
    "STATUS_FOLLOWING",
    "STATUS_NO_PLAN",
    "STATUS_SOLVED",
    "inflate_uncertain",
    "EventTriggeredPlanner",
    "GoalRejected",
    "PlannerParams",
    "PlannerStep",
    "shared_ocp",
]
