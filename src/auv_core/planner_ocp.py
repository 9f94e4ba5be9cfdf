"""The planner's optimal control problem, Problem 1 (SPEC §3), built once in CasADi SX.

Single shooting over the inputs u_0..u_{Np−1} (v [m/s], ω [rad/s]) from the measured pose
p_0 = (x, y, ψ) [m, m, rad] (ENU): the poses are the RK4 rollout of ``models.unicycle_rhs``, so every
iterate is dynamically exact and the plan handed out is the model's own prediction.

Cost, as a sum of squares so Gauss-Newton applies (the exact Hessian is indefinite, SPEC §12), for the
poses p_1..p_Np (p_0 is fixed; p_Np is included so u_{Np−1} has a purpose — a Decision):

    ‖Q^½ (p_i − p_tar)‖²  (heading error wrapped to (−π, π] with atan2(sin, cos))
    ‖R^½ u_{i−1}‖²
    P Σ_j g_j(p_i),   g_j = exp(−(d_ij − r_j)/σ_g) = (exp(−(d_ij − r_j)/(2σ_g)))²
    κ S Σ_j K_t (d_min/d_ij)^q ‖v_i − w_j‖²   (hazard.hazard_residual; v_i = u_{i−1,v}(cos ψ_i, sin ψ_i))

Constraints: |v| ≤ v_max, |ω| ≤ ω_max, and for every slot j and i = 1..Np
``‖(x_i, y_i) − o_j − w_j i T‖² ≥ (r_j + r_auv + margin)²`` (constant-velocity prediction).

A fixed number of obstacle slots (``n_obstacle_slots``) is built in; unused slots are disabled by their
``active`` parameter (0) and their constraint rows unbounded, so every scene reuses one problem.
Parameter vector: [p_0 (3), p_tar (3), κ (1), per slot (ox, oy, wx, wy, R_con, r_j, active)].

Solvers (SPEC §12): Gauss-Newton SQP whose QPs go to daqp (default; ``rti-daqp`` is one iteration)
or qrqp, or IPOPT on the same NLP. The QP-data function can be compiled to C once and cached under
``.cache/`` (git-ignored), keyed by a hash of the generated source.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from .backend import CASADI, NUMPY
from .hazard import hazard_residual
from .models import rk4_step, unicycle_rhs
from .obstacles import ObstacleState
from .planner_params import PlannerParams

SLOT_FIELDS = 7  # ox, oy, wx, wy, R_con, r_j, active
_HEAD = 7        # p0 (3), target (3), kappa (1)
_FAR = 1.0e3     # where disabled slots are parked [m]: far from any scene, so their terms are ~0
_QP_REG = 1e-6   # added to the Gauss-Newton Hessian so daqp sees a positive definite matrix


def cache_dir() -> Path:
    """Where compiled code goes: $AUV_MPC_CACHE, else <repo>/.cache/auv_core (git-ignored)."""
    env = os.environ.get("AUV_MPC_CACHE")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / ".cache" / "auv_core"


def compile_cached(fn: ca.Function) -> ca.Function:
    """``fn`` compiled to a shared library with gcc -O2, reused from the cache when the C is unchanged.

    Falls back to the SX virtual machine (the same maths, slower) when no compiler is available.
    """
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
        gen.add(fn)
        source = gen.dump()
        digest = hashlib.sha1(source.encode()).hexdigest()[:16]
        lib = directory / f"{fn.name()}_{digest}.so"
        if not lib.exists():
            c_file = directory / f"{fn.name()}_{digest}.c"
            c_file.write_text(source)
            tmp = directory / f".{lib.name}.{os.getpid()}.tmp"
            subprocess.run(["gcc", "-O2", "-fPIC", "-shared", str(c_file), "-o", str(tmp), "-lm"],
                           check=True, capture_output=True)
            os.replace(tmp, lib)  # atomic: parallel test workers never load a half-written library
        return ca.external(fn.name(), str(lib))
    except (OSError, subprocess.CalledProcessError):
        return fn


@dataclass(frozen=True)
class OcpSolution:
    """One solve: inputs (N_p, 2) [m/s, rad/s], poses (N_p+1, 3) from p_0, status and cost."""

    success: bool
    status: str
    inputs: np.ndarray
    poses: np.ndarray
    iterations: int
    cost: float
    solve_time: float  # wall time of the solver calls [s]


def rollout(p0, inputs: np.ndarray, T: float) -> np.ndarray:
    """Poses (N+1, 3) of the kinematic model (SPEC §1) under ``inputs`` (N, 2), RK4 over T [s]."""
    poses = np.empty((inputs.shape[0] + 1, 3))
    poses[0] = p0
    for i, u in enumerate(inputs):
        poses[i + 1] = rk4_step(lambda x, uu: unicycle_rhs(x, uu, NUMPY), poses[i], u, T)
    return poses


class PlannerOCP:
    """Problem 1 (SPEC §3), built once for a :class:`PlannerParams`; ``solve`` is called per event."""

    def __init__(self, params: PlannerParams):
        self.params = params
        n, m = params.N_p, params.n_obstacle_slots
        self.n_u = 2 * n
        self.n_c = n * m
        self.n_p = _HEAD + SLOT_FIELDS * m
        w = ca.SX.sym("w", self.n_u)
        p = ca.SX.sym("p", self.n_p)
        r, c, x_traj = self._expressions(w, p)
        self.residual_fn = ca.Function("planner_residual", [w, p], [r, c, x_traj])
        qp_data = ca.Function("planner_qp_data", [w, p], [r, ca.jacobian(r, w), c, ca.jacobian(c, w)])
        self.qp_data = compile_cached(qp_data) if params.jit else qp_data
        # The vehicle's path at check_substeps points per interval, for the collision check between
        # samples: the same model, evaluated by CasADi in one call (a Python RK4 loop costs ~10 ms).
        x0 = ca.SX.sym("x0", 3)
        h = params.T / params.check_substeps
        dense = [x0]
        for i in range(n):
            for _ in range(params.check_substeps):
                dense.append(rk4_step(lambda xx, uu: unicycle_rhs(xx, uu, CASADI), dense[-1],
                                      w[2 * i: 2 * i + 2], h))
        self.dense_fn = ca.Function("planner_dense_path", [x0, w], [ca.horzcat(*dense).T])
        bound = np.tile([params.v_max, params.omega_max], n)
        self.lbw, self.ubw = -bound, bound
        self._qp = None
        self._nlp = None
        if params.solver in ("sqp-daqp", "rti-daqp", "sqp-qrqp"):
            plugin = "qrqp" if params.solver == "sqp-qrqp" else "daqp"
            opts = {"error_on_fail": False}
            if plugin == "qrqp":
                opts["print_iter"] = False
                opts["print_header"] = False
            self._qp = ca.conic("planner_qp", plugin,
                                {"h": ca.Sparsity.dense(self.n_u, self.n_u),
                                 "a": ca.Sparsity.dense(self.n_c, self.n_u)}, opts)
        else:
            nlp = {"x": w, "p": p, "f": ca.dot(r, r), "g": c}
            self._nlp = ca.nlpsol("planner_ipopt", "ipopt", nlp, {
                "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.max_iter": 200,
                "ipopt.tol": 1e-8, "ipopt.warm_start_init_point": "yes", "error_on_fail": False,
            })

    # -- symbolic problem ------------------------------------------------------------------------
    def _expressions(self, w, p):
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
        residuals, constraints, poses = [], [], [x]
        for i in range(n):
            u = w[2 * i: 2 * i + 2]
            x = rk4_step(lambda xx, uu: unicycle_rhs(xx, uu, CASADI), x, u, pr.T)
            poses.append(x)
            t_i = (i + 1) * pr.T
            err = x - target
            heading_err = ca.atan2(ca.sin(err[2]), ca.cos(err[2]))
            residuals += [sq_q[0] * err[0], sq_q[1] * err[1], sq_q[2] * heading_err,
                          sq_r[0] * u[0], sq_r[1] * u[1]]
            oxi, oyi = ox + wx * t_i, oy + wy * t_i
            dx, dy = x[0] - oxi, x[1] - oyi
            dist2 = dx * dx + dy * dy
            constraints.append(dist2 - r_con * r_con)
            d = ca.sqrt(ca.fmax(dist2, hz.eps**2))
            # active and κ are 0 or 1, so sqrt(P·active) = sqrt(P)·active, whose derivative in p is finite.
            residuals.append(pr.P**0.5 * active * ca.exp(-(d - r_obs) / (2.0 * pr.sigma_g)))
            vx, vy = u[0] * ca.cos(x[2]), u[0] * ca.sin(x[2])
            hx, hy = hazard_residual(x[0], x[1], vx, vy, oxi, oyi, wx, wy, hz, CASADI)
            gain = pr.S**0.5 * kappa * active
            residuals += [gain * hx, gain * hy]
        return ca.vertcat(*residuals), ca.vertcat(*constraints), ca.horzcat(*poses).T

    # -- parameters ------------------------------------------------------------------------------
    def parameter_vector(self, p0, target, kappa: int, obstacles: list[ObstacleState]) -> tuple:
        """(p, active mask): vectorised build (SPEC §12 pitfall); the nearest slots-many obstacles."""
        pr = self.params
        m = pr.n_obstacle_slots
        table = np.zeros((m, SLOT_FIELDS))
        table[:, 0:2] = _FAR
        table[:, 4:6] = 1.0
        if obstacles:
            o = np.array([(*ob.center, *ob.velocity, ob.radius) for ob in obstacles], dtype=float)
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

    # -- solve -----------------------------------------------------------------------------------
    def solve(self, p0, target, kappa: int, obstacles: list[ObstacleState], warm: np.ndarray | None,
              max_iter: int | None = None) -> OcpSolution:
        """Solve from pose p0 [m, m, rad] toward ``target``; ``warm`` (N_p, 2) initial inputs or None."""
        pr = self.params
        param, active = self.parameter_vector(p0, target, kappa, obstacles)
        w = np.zeros(self.n_u) if warm is None else np.clip(np.asarray(warm, float).reshape(-1),
                                                            self.lbw, self.ubw)
        if max_iter is None:
            max_iter = pr.sqp_max_iter if warm is not None else pr.sqp_max_iter_cold
        if pr.solver == "rti-daqp":
            max_iter = 1
        t0 = time.perf_counter()
        if self._nlp is not None:
            success, status, w, iters = self._solve_ipopt(w, param, active)
        else:
            success, status, w, iters = self._solve_sqp(w, param, active, max_iter)
        elapsed = time.perf_counter() - t0
        inputs = w.reshape(pr.N_p, 2)
        r, c, poses = self.residual_fn(w, param)
        c = np.asarray(c).reshape(pr.N_p, -1)[:, active]
        if success and c.size and c.min() < -1e-6:
            success, status = False, "constraint_violated"
        return OcpSolution(success, status, inputs, np.asarray(poses), iters,
                           float(np.sum(np.square(np.asarray(r)))), elapsed)

    def dense_path(self, p0, inputs: np.ndarray) -> np.ndarray:
        """Poses (k·substeps + 1, 3) under the first k ≤ N_p ``inputs`` (k, 2), RK4 at T/substeps."""
        k = inputs.shape[0]
        w = np.zeros(self.n_u)
        w[: 2 * k] = np.asarray(inputs, float).reshape(-1)
        full = np.asarray(self.dense_fn(np.asarray(p0, float), w))
        return full[: k * self.params.check_substeps + 1]

    def _solve_sqp(self, w, param, active, max_iter):
        """Gauss-Newton SQP. Steps are boxed to ``trust`` (full GN steps can cycle between active
        sets); the best iterate that satisfies the nonlinear constraints is kept, so an unconverged
        solve still returns a feasible sequence when it met one."""
        row_active = np.tile(active, self.params.N_p)
        trust = np.tile([0.5 * self.params.v_max, 0.5 * self.params.omega_max], self.params.N_p)
        best, best_cost = None, np.inf
        status = "max_iter"
        for it in range(1, max_iter + 1):
            r, jr, c, jc = (np.asarray(v) for v in self.qp_data(w, param))
            r = r.reshape(-1)
            c = c.reshape(-1)
            cost = float(r @ r)
            if cost < best_cost and (not row_active.any() or c[row_active].min() >= -1e-6):
                best, best_cost = w.copy(), cost
            h = jr.T @ jr + _QP_REG * np.eye(self.n_u)
            g = jr.T @ r
            lba = np.where(row_active, -c, -np.inf)
            sol = self._qp(h=h, g=g, a=jc, lba=lba, uba=np.inf, lbx=np.maximum(self.lbw - w, -trust),
                           ubx=np.minimum(self.ubw - w, trust))
            stats = self._qp.stats()
            if not stats.get("success", False):
                status = f"qp_failed:{stats.get('return_status', '?')}"
                break
            step = np.asarray(sol["x"]).reshape(-1)
            w = np.clip(w + step, self.lbw, self.ubw)
            if np.max(np.abs(step)) < self.params.sqp_tol:
                return True, "converged", w, it
        else:
            it = max_iter
            r, c, _ = self.residual_fn(w, param)
            c = np.asarray(c).reshape(-1)
            if not row_active.any() or c[row_active].min() >= -1e-6:
                return True, status, w, it
        if best is not None:
            return True, status + ":best_feasible_iterate", best, it
        return False, status, w, it

    def _solve_ipopt(self, w, param, active):
        row_active = np.tile(active, self.params.N_p)
        lbg = np.where(row_active, 0.0, -np.inf)
        sol = self._nlp(x0=w, p=param, lbx=self.lbw, ubx=self.ubw, lbg=lbg, ubg=np.inf)
        stats = self._nlp.stats()
        ok = bool(stats.get("success", False))
        return ok, str(stats.get("return_status", "?")), np.asarray(sol["x"]).reshape(-1), \
            int(stats.get("iter_count", 0))


__all__ = ["OcpSolution", "PlannerOCP", "cache_dir", "compile_cached", "rollout"]
