"""The planner's optimal control problem, Problem 1 (SPEC §3), built once in CasADi SX.

Single shooting over the inputs u_0..u_{Np−1} (v [m/s], ω [rad/s]) from the measured pose
p_0 = (x, y, ψ) [m, m, rad] (ENU): the poses are the RK4 rollout of ``models.unicycle_rhs``, so every
iterate is dynamically exact and the plan handed out is the model's own prediction.

Cost, as a sum of squares so Gauss-Newton applies (the exact Hessian is indefinite, SPEC §12), for the
poses p_1..p_Np (p_0 is fixed; p_Np is included so u_{Np−1} has a purpose — a Decision):

    ‖Q^½ (p_i − p_tar)‖²  (heading error wrapped to (−π, π] with atan2(sin, cos))
    ‖R^½ u_{i−1}‖²
    P Σ_j g_j(p_i),   g_j = exp(−(d_ij − r_j)/σ_g)                  as the residual sqrt(P Σ_j g_j)
    κ S Σ_j K_t (d_min/d_ij)^q ‖v_i − w_j‖²   as sqrt(κ S Σ_j …)   (hazard.hazard_residual;
                                              v_i = u_{i−1,v}(cos ψ_i, sin ψ_i))

Constraints: |v| ≤ v_max, |ω| ≤ ω_max (the first stage's v optionally narrowed per solve to the
speeds the vehicle can reach within one sample, ``input_bounds``), and for every slot j and i = 1..Np
``‖(x_i, y_i) − o_j − w_j i T‖ ≥ r_j + r_auv + margin`` (constant-velocity prediction). Written on the
distance, not its square, so its linearisation is the tangent half-plane of the circle: one QP step
lands close to the nonlinear constraint (what a real-time iteration needs).

A fixed number of obstacle slots (``n_obstacle_slots``) is built in; unused slots are disabled by their
``active`` parameter (0) and their constraint rows unbounded, so every scene reuses one problem.
Parameter vector: [p_0 (3), p_tar (3), κ (1), per slot (ox, oy, wx, wy, R_con, r_j, active)].

Solvers (SPEC §12), all on this one NLP:

- ``rti-daqp``: real-time iteration, ``rti_iterations`` Gauss-Newton QPs from the warm start, each by
  daqp (boxed to the trust region if ``rti_trust``); the full step, else a halved one, is offered to
  the caller's collision check.
- ``sqp-daqp`` / ``sqp-qrqp``: Gauss-Newton SQP to ``sqp_tol`` (at most ``sqp_max_iter``), steps boxed
  to a trust region, keeping the best iterate that meets the constraints.
- ``ipopt``: the same cost and constraints by IPOPT (exact Hessian), the comparison.

Every QP carries one slack s ≥ 0 shared by the obstacle rows (``c + J_c Δ + s ≥ 0``, penalised
linearly and quadratically by ``slack_penalty``): a linearisation that cannot be met inside the input
box still gives the step that violates it least, instead of a failed QP. Whatever the slack, no plan
is trusted without the planner's collision check.

Speed (SPEC §12 pitfalls): one compiled function returns all QP data (residual, its Jacobian,
constraints, their Jacobian); one compiled function returns the plan's poses at the samples and at
``check_substeps`` points per interval; both and the QP are called through preallocated buffers
(``casadi_runtime.BufferedCall``), so a real-time iteration is three C calls and a few numpy products.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .backend import CASADI
from .casadi_runtime import BufferedCall, compiled
from .geometry import obstacle_array, predict_centres, unicycle_rollout, wrap_angle
from .hazard import hazard_residual
from .obstacles import ObstacleState
from .planner_params import PlannerParams

SLOT_FIELDS = 7  # ox, oy, wx, wy, R_con, r_j, active
_HEAD = 7        # p0 (3), target (3), kappa (1)
_FAR = 1.0e3     # where disabled slots are parked [m]: far from any scene, so their terms are ~0
_QP_REG = 1e-6   # added to the Gauss-Newton Hessian so daqp sees a positive definite matrix
_BIG = 1.0e6     # upper bound of the slack (daqp wants finite simple bounds)
_FEAS_TOL = 1e-6  # nonlinear constraint tolerance at the samples [m]
_SQRT_FLOOR = 1e-12  # inside the square roots of the aggregated penalty residuals

#: Status strings of a solve.
STATUS_CONVERGED = "converged"
STATUS_RTI = "rti"  # a real-time iteration: not converged by design


@dataclass(frozen=True)
class OcpSolution:
    """One solve: inputs (N_p, 2) [m/s, rad/s], poses (N_p+1, 3) from p_0 at the samples, the dense path
    (N_p·substeps+1, 3) for the collision check, status, GN/QP iterations, cost (NaN when not evaluated)
    and wall time of the solve [s]. ``success``: the solver produced a candidate (not yet checked clear)."""

    success: bool
    status: str
    inputs: np.ndarray
    poses: np.ndarray
    dense: np.ndarray
    iterations: int
    cost: float
    solve_time: float
    clear: bool | None = None  # the caller's is_clear verdict on ``dense`` when the solver asked it


class _QpBuffers:
    """A daqp (or qrqp) QP with ``rows`` constraint rows and its input buffers as numpy views: H, g, A
    (column-major: row k of ``a`` is column k of A), lba, lbx, ubx. The last variable is the slack."""

    def __init__(self, conic: ca.Function, rows: int, nx: int, slack_penalty: float) -> None:
        self.call = BufferedCall(conic)
        self.rows = rows
        q = self.call.inputs  # h, g, a, lba, uba, lbx, ubx, x0, lam_x0, lam_a0, ...
        self.hess = q[0].reshape(nx, nx)
        self.grad = q[1]
        self.a = q[2].reshape(nx, rows)
        self.lba, self.lbx, self.ubx = q[3], q[5], q[6]
        self.hess[-1, -1] = 2.0 * slack_penalty
        self.grad[-1] = slack_penalty
        self.a[-1, :] = 1.0
        q[4][:] = np.inf
        self.lbx[-1], self.ubx[-1] = 0.0, _BIG


class PlannerOCP:
    """Problem 1 (SPEC §3), built once for a :class:`PlannerParams`; ``solve`` is called per event."""

    def __init__(self, params: PlannerParams) -> None:
        self.params = params
        n, m = params.N_p, params.n_obstacle_slots
        self.n_u = 2 * n
        self.n_c = n * m
        self.n_p = _HEAD + SLOT_FIELDS * m
        self.dense_points = n * params.check_substeps + 1
        w = ca.SX.sym("w", self.n_u)
        p = ca.SX.sym("p", self.n_p)
        r, c = self._expressions(w, p)
        self.n_r = r.numel()

        def build(fn: ca.Function) -> BufferedCall:
            return BufferedCall(compiled(fn) if params.jit else fn)

        self._data = build(ca.Function("planner_qp_data", [w, p], [r, ca.densify(ca.jacobian(r, w)), c,
                                                                  ca.densify(ca.jacobian(c, w))]))
        self._cost = build(ca.Function("planner_cost", [w, p], [ca.dot(r, r), c]))
        # The plan at the samples (RK4 over T, the OCP's own model) and at check_substeps points per
        # interval (RK4 over T/substeps) for the collision check between samples, in one call.
        x0 = ca.SX.sym("x0", 3)
        inputs = [w[2 * i: 2 * i + 2] for i in range(n)]
        samples = unicycle_rollout(x0, inputs, params.T, 1, CASADI)
        dense = unicycle_rollout(x0, inputs, params.T, params.check_substeps, CASADI)
        self._paths = build(ca.Function("planner_paths", [x0, w], [ca.horzcat(*samples),
                                                                   ca.horzcat(*dense)]))
        bound = np.tile([params.v_max, params.omega_max], n)
        self.lbw, self.ubw = -bound, bound
        self.lbw.flags.writeable = self.ubw.flags.writeable = False  # shared: per-solve bounds are copies
        self._diag = np.diag_indices(self.n_u)
        self._trust = np.tile([params.sqp_trust * params.v_max, params.sqp_trust * params.omega_max], n)
        self._rti_box = self._trust if params.rti_trust else None
        self._qp = None
        self._nlp = None
        if params.solver == "ipopt":
            nlp = {"x": w, "p": p, "f": ca.dot(r, r), "g": c}
            self._nlp = ca.nlpsol("planner_ipopt", "ipopt", nlp, {
                "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 200,
                "ipopt.tol": 1e-8, "ipopt.warm_start_init_point": "yes", "error_on_fail": False,
            })
        # The QP exists for every solver: the planner's recovery takes Gauss-Newton steps too. daqp's
        # time grows with the rows it is given (even unbounded ones), so only the rows of obstacles
        # within qp_row_distance of the linearised path enter it, in the smallest of a few QP sizes.
        nx = self.n_u + 1  # the inputs' step and the slack
        if params.solver == "sqp-qrqp":
            opts = {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False}
            plugin = "qrqp"
        else:
            opts = {"error_on_fail": False}
            plugin = "daqp"
        sizes = sorted({min(k, self.n_c) for k in params.qp_sizes} | {self.n_c})
        self._qps = [_QpBuffers(ca.conic(f"planner_qp_{k}", plugin, {"h": ca.Sparsity.dense(nx, nx),
                                                                      "a": ca.Sparsity.dense(k, nx)}, opts),
                                k, nx, params.slack_penalty) for k in sizes]

    # -- symbolic problem ------------------------------------------------------------------------
    def _expressions(self, w: ca.SX, p: ca.SX) -> tuple[ca.SX, ca.SX]:
        pr = self.params
        n, m = pr.N_p, pr.n_obstacle_slots
        hz = pr.hazard
        x = p[0:3]
        target = p[3:6]
        kappa = p[6]
        slots = ca.reshape(p[_HEAD:], SLOT_FIELDS, m)
        ox, oy, wx, wy = slots[0, :].T, slots[1, :].T, slots[2, :].T, slots[3, :].T
        r_con, r_obs, active = slots[4, :].T, slots[5, :].T, slots[6, :].T
        sq_q = [qv**0.5 for qv in pr.Q]
        sq_r = [rv**0.5 for rv in pr.R]
        residuals, constraints = [], []
        inputs = [w[2 * i: 2 * i + 2] for i in range(n)]
        poses = unicycle_rollout(x, inputs, pr.T, 1, CASADI)
        for i, u in enumerate(inputs):
            x = poses[i + 1]
            t_i = (i + 1) * pr.T
            err = x - target
            heading_err = wrap_angle(err[2], CASADI)
            residuals += [sq_q[0] * err[0], sq_q[1] * err[1], sq_q[2] * heading_err,
                          sq_r[0] * u[0], sq_r[1] * u[1]]
            oxi, oyi = predict_centres(ox, oy, wx, wy, t_i)
            dx, dy = x[0] - oxi, x[1] - oyi
            d = ca.sqrt(ca.fmax(dx * dx + dy * dy, hz.eps**2))
            constraints.append(d - r_con)
            # One residual per stage for each penalty, sqrt(Σ_j term_j): the same cost as one residual per
            # obstacle, with 2 rows per stage instead of 3·slots, so the compiled Jacobian is small
            # (fast to compile and to call). _SQRT_FLOOR keeps the square root differentiable at 0.
            ground = active * ca.exp(-(d - r_obs) / pr.sigma_g)
            residuals.append(ca.sqrt(pr.P * ca.sum1(ground) + _SQRT_FLOOR))
            vx, vy = u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2])
            hx, hy = hazard_residual(x[0], x[1], vx, vy, oxi, oyi, wx, wy, hz, CASADI)
            residuals.append(ca.sqrt(pr.S * kappa * ca.sum1(active * (hx * hx + hy * hy)) + _SQRT_FLOOR))
        return ca.vertcat(*residuals), ca.vertcat(*constraints)

    # -- parameters ------------------------------------------------------------------------------
    def parameter_vector(self, p0: Sequence[float] | np.ndarray, target: Sequence[float] | np.ndarray,
                         kappa: int, obstacles: list[ObstacleState] | np.ndarray,
                         ) -> tuple[np.ndarray, np.ndarray]:
        """(p, active mask): vectorised build (SPEC §12 pitfall); the nearest slots-many obstacles.
        ``obstacles`` as ObstacleStates or as a geometry.obstacle_array."""
        pr = self.params
        m = pr.n_obstacle_slots
        table = np.zeros((m, SLOT_FIELDS))
        table[:, 0:2] = _FAR
        table[:, 4:6] = 1.0
        o = obstacle_array(obstacles)
        if o.shape[0]:
            if o.shape[0] > m:
                gap = np.hypot(o[:, 0] - p0[0], o[:, 1] - p0[1]) - o[:, 4]
                o = o[np.argsort(gap)[:m]]
            k = o.shape[0]
            table[:k, 0:4] = o[:, 0:4]
            table[:k, 4] = o[:, 4] + pr.r_auv + pr.collision_margin
            table[:k, 5] = o[:, 4]
            table[:k, 6] = 1.0
        p = np.concatenate([np.asarray(p0, float), np.asarray(target, float), [float(kappa)], table.ravel()])
        return p, table[:, 6] > 0.5

    def input_bounds(self, first_speed: tuple[float, float] | None = None,
                     ) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of the flat inputs w: |v| ≤ v_max, |ω| ≤ ω_max, and, given
        ``first_speed`` = (lo, hi) [m/s], the first stage's surge speed v_0 also within [lo, hi]
        (each end clipped to ±v_max)."""
        if first_speed is None:
            return self.lbw, self.ubw
        lb, ub = self.lbw.copy(), self.ubw.copy()
        v_max = self.params.v_max
        lo = min(max(first_speed[0], -v_max), v_max)
        hi = min(max(first_speed[1], -v_max), v_max)
        lb[0], ub[0] = min(lo, hi), max(lo, hi)
        return lb, ub

    # -- evaluation ------------------------------------------------------------------------------
    def paths(self, p0: Sequence[float] | np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(poses at the samples (N_p+1, 3), dense path (N_p·substeps+1, 3)) under the flat inputs w."""
        call = self._paths
        call.inputs[0][:] = p0
        call.inputs[1][:] = w
        samples, dense = call()
        return samples.reshape(-1, 3).copy(), dense.reshape(-1, 3).copy()

    def dense_path(self, p0: Sequence[float] | np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Poses (k·substeps + 1, 3) under the first k ≤ N_p ``inputs`` (k, 2), RK4 at T/substeps."""
        k = inputs.shape[0]
        w = np.zeros(self.n_u)
        w[: 2 * k] = np.asarray(inputs, float).reshape(-1)[: self.n_u]
        return self.paths(np.asarray(p0, float), w)[1][: k * self.params.check_substeps + 1]

    def cost(self, w: np.ndarray, param: np.ndarray, active: np.ndarray) -> tuple[float, float]:
        """(J_p, smallest constraint value over the active slots [m]) at inputs w."""
        call = self._cost
        call.inputs[0][:] = w
        call.inputs[1][:] = param
        j, c = call()
        c = c.reshape(self.params.N_p, -1)[:, active]
        return float(j[0]), float(c.min()) if c.size else np.inf

    # -- solve -----------------------------------------------------------------------------------
    def solve(self, p0: Sequence[float] | np.ndarray, target: Sequence[float] | np.ndarray, kappa: int,
              obstacles: list[ObstacleState], warm: np.ndarray | None, max_iter: int | None = None,
              is_clear: Callable[[np.ndarray], bool] | None = None,
              param: tuple[np.ndarray, np.ndarray] | None = None,
              bounds: tuple[np.ndarray, np.ndarray] | None = None) -> OcpSolution:
        """Solve from pose p0 [m, m, rad] toward ``target``; ``warm`` (N_p, 2) initial inputs or None.

        ``max_iter`` overrides the solver's iteration count (Gauss-Newton QPs for rti/sqp).
        ``is_clear(dense_path) -> bool`` (the planner's collision check): the real-time iteration
        offers it the full step, then the halved one, and returns the first that passes.
        ``param``: a prebuilt ``parameter_vector`` result (the planner's recovery reuses it).
        ``bounds``: the inputs' (lower, upper) bounds of this solve (``input_bounds``), default the box."""
        pr = self.params
        p0 = np.asarray(p0, dtype=float)
        p_vec, active = param if param is not None else self.parameter_vector(p0, target, kappa, obstacles)
        lb, ub = bounds if bounds is not None else (self.lbw, self.ubw)
        w = np.clip(np.zeros(self.n_u) if warm is None else np.asarray(warm, float).reshape(-1), lb, ub)
        t0 = time.perf_counter()
        cost = float("nan")
        paths = None
        clear = None
        if self._nlp is not None:
            success, status, w, iters = self._solve_ipopt(w, p_vec, active, (lb, ub))
        elif pr.solver == "rti-daqp":
            iters = pr.rti_iterations if max_iter is None else max_iter
            success, status, w, iters, paths = self._solve_rti(p0, w, p_vec, active, iters, is_clear,
                                                               (lb, ub))
            if success and is_clear is not None:
                clear = not status.endswith("not_clear")
        else:
            if max_iter is None:
                max_iter = pr.sqp_max_iter if warm is not None else pr.sqp_max_iter_cold
            success, status, w, iters, cost = self.solve_sqp(w, p_vec, active, max_iter, (lb, ub))
        samples, dense = paths if paths is not None else self.paths(p0, w)
        return OcpSolution(success, status, w.reshape(pr.N_p, 2), samples, dense, iters, cost,
                           time.perf_counter() - t0, clear)

    def gauss_newton_step(self, w: np.ndarray, param: np.ndarray | None, row_active: np.ndarray,
                          trust: np.ndarray | None, bounds: tuple[np.ndarray, np.ndarray] | None = None,
                          ) -> tuple[np.ndarray | None, float, np.ndarray]:
        """One QP of Gauss-Newton at w: (step Δw, or None if the QP failed; cost at w; the constraint
        values c at w [m], a copy). ``param``: the parameter vector, None if unchanged since the last
        call. ``trust`` boxes |Δw| (None: only the input bounds ``bounds``, default the box).

        QP in Δ = (Δw, s): min ½ Δᵀ(2JᵀJ)Δ + (2Jᵀr)ᵀΔ + penalty (s² + s)
        s.t. c + J_c Δw + s ≥ 0 (selected rows), lbw ≤ w + Δw ≤ ubw, |Δw| ≤ trust, s ≥ 0."""
        d = self._data
        d.inputs[0][:] = w
        if param is not None:
            d.inputs[1][:] = param
        r, jac, c, jac_c = d()
        nu = self.n_u
        jt = jac.reshape(nu, self.n_r)  # column-major storage of J: this is Jᵀ
        rows = np.flatnonzero(row_active & (c < self.params.qp_row_distance))
        k = rows.size
        qp = next(q for q in self._qps if q.rows >= k)
        qp.hess[:nu, :nu] = 2.0 * (jt @ jt.T)
        qp.hess[self._diag] += _QP_REG
        qp.grad[:nu] = 2.0 * (jt @ r)
        qp.a[:nu, :k] = jac_c.reshape(nu, self.n_c)[:, rows]
        qp.a[:nu, k:] = 0.0
        qp.lba[:k] = -c[rows]
        qp.lba[k:] = -np.inf
        lb, ub = bounds if bounds is not None else (self.lbw, self.ubw)
        lo, hi = lb - w, ub - w
        if trust is not None:
            np.maximum(lo, -trust, out=lo)
            np.minimum(hi, trust, out=hi)
        qp.lbx[:nu] = lo
        qp.ubx[:nu] = hi
        x = qp.call()[0]
        # A finite answer is taken (cheaper than the solver's statistics): with the slack every QP is
        # feasible, and whatever the QP returns, the plan check has the last word.
        if not np.isfinite(x @ x):
            return None, float(r @ r), c.copy()
        return x[:nu].copy(), float(r @ r), c.copy()

    def _solve_rti(self, p0: np.ndarray, w: np.ndarray, param: np.ndarray, active: np.ndarray,
                   iterations: int, is_clear: Callable[[np.ndarray], bool] | None,
                   bounds: tuple[np.ndarray, np.ndarray] | None = None,
                   ) -> tuple[bool, str, np.ndarray, int, tuple[np.ndarray, np.ndarray] | None]:
        """Real-time iteration: ``iterations`` full Gauss-Newton steps (fewer when a step moves no input
        by ``sqp_tol``); when the caller's check rejects the result, the same last step halved (then a
        quarter) before giving up.
        Returns (success, status, w, iterations, (samples, dense) at w)."""
        lb, ub = bounds if bounds is not None else (self.lbw, self.ubw)
        row_active = np.tile(active, self.params.N_p)
        step: np.ndarray | None = None
        for it in range(iterations):
            step, _, _ = self.gauss_newton_step(w, param if it == 0 else None, row_active, self._rti_box,
                                                (lb, ub))
            if step is None:
                return False, "qp_failed", w, it + 1, None
            w = np.clip(w + step, lb, ub)
            if it + 1 < iterations and np.max(np.abs(step)) < self.params.sqp_tol:
                iterations = it + 1  # converged: the further QPs would not move it
                break
        paths = self.paths(p0, w)
        if is_clear is None or is_clear(paths[1]):
            return True, STATUS_RTI, w, iterations, paths
        assert step is not None, "iterations >= 1 (PlannerParams.rti_iterations)"
        for alpha in (0.5, 0.25):
            trial = np.clip(w - (1.0 - alpha) * step, lb, ub)
            trial_paths = self.paths(p0, trial)
            if is_clear(trial_paths[1]):
                return True, f"{STATUS_RTI}:step_{alpha}", trial, iterations, trial_paths
        return True, f"{STATUS_RTI}:not_clear", w, iterations, paths

    def solve_sqp(self, w: np.ndarray, param: np.ndarray, active: np.ndarray, max_iter: int,
                  bounds: tuple[np.ndarray, np.ndarray] | None = None,
                  ) -> tuple[bool, str, np.ndarray, int, float]:
        """Gauss-Newton SQP: (success, status, w, iterations, cost). Steps are boxed to the trust region
        (full GN steps can cycle between active sets); the best iterate that meets the nonlinear
        constraints at the samples is kept, so an unconverged solve still returns one when it met one.
        ``bounds``: the inputs' (lower, upper) bounds (``input_bounds``), default the box."""
        lb, ub = bounds if bounds is not None else (self.lbw, self.ubw)
        row_active = np.tile(active, self.params.N_p)
        best: np.ndarray | None = None
        best_cost = np.inf
        status = "max_iter"
        for it in range(1, max_iter + 1):
            step, cost, c = self.gauss_newton_step(w, param if it == 1 else None, row_active, self._trust,
                                                   (lb, ub))
            feasible = not row_active.any() or c[row_active].min() >= -_FEAS_TOL
            if feasible and cost < best_cost:
                best, best_cost = w.copy(), cost
            if step is None:
                status = "qp_failed"
                break
            w = np.clip(w + step, lb, ub)
            if np.max(np.abs(step)) < self.params.sqp_tol:
                cost, c_min = self.cost(w, param, active)
                if c_min >= -_FEAS_TOL:
                    return True, STATUS_CONVERGED, w, it, cost
                status = "converged_infeasible"
                break
        else:
            it = max_iter
            cost, c_min = self.cost(w, param, active)
            if c_min >= -_FEAS_TOL and cost <= best_cost:
                return True, status, w, it, cost
        if best is not None:
            return True, status + ":best_feasible_iterate", best, it, best_cost
        return False, status, w, it, float("nan")

    def _solve_ipopt(self, w: np.ndarray, param: np.ndarray, active: np.ndarray,
                     bounds: tuple[np.ndarray, np.ndarray]) -> tuple[bool, str, np.ndarray, int]:
        nlp = self._nlp
        assert nlp is not None, "called only when the solver is ipopt"
        row_active = np.tile(active, self.params.N_p)
        lbg = np.where(row_active, 0.0, -np.inf)
        sol = nlp(x0=w, p=param, lbx=bounds[0], ubx=bounds[1], lbg=lbg, ubg=np.inf)
        stats = nlp.stats()
        ok = bool(stats.get("success", False))
        return ok, str(stats.get("return_status", "?")), np.asarray(sol["x"]).reshape(-1), \
            int(stats.get("iter_count", 0))


__all__ = ["STATUS_CONVERGED", "STATUS_RTI", "OcpSolution", "PlannerOCP"]
