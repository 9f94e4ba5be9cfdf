"""Lyapunov-based MPC tracker (SPEC §8, §11, §12): the LMPC of Problem 2 with a τ_h fallback.

Problem (per control step, measured state x₀ [world ENU pose, body FLU velocities], time t [s]):

    min Σ_{i=0}^{N−1} ‖x_i − x_D,i‖²_Q + ‖τ_i − τ_D,i‖²_R
    s.t. x_{i+1} = RK4(x_i, τ_i) (Falcon model, :mod:`auv_core.models`),  |τ_i| ≤ τ_max,
         sᵀ G(ψ₀) τ₀ ≤ max(ρ·V̇_h, V̇_h) − sᵀa        (contraction, SPEC §11; V̇_h = sᵀ(a + G·sat τ_h))

The OCP is condensed (single shooting, decision = the N wrenches scaled by τ_max, so the variables are
O(1) although Q = 1e4 and R = 1e-8). x₀ is fixed, so the contraction is one linear row in τ₀.

Solvers (``TrackerParams.solver``):
- ``"rti-daqp"`` (default, chosen by measurement, see docs/TRACKING.md): real-time iteration —
  ``sqp_iterations`` full-step Gauss-Newton QPs per step (default 1 = pure RTI: closed-loop RMSE within
  5 % of the converged solution; 2 brings it within 1 % for ~0.1 ms more), dense QP by DAQP;
- ``"rti-qrqp"``: the same QP with CasADi's qrqp;
- ``"ipopt"``: the full NLP (exact Hessian) with IPOPT, to tolerance ``ipopt_tol``.

Every solver output is checked — solver status, finiteness, the box, the contraction (to
``contraction_tol``), the time budget — and on any failure the step applies sat(τ_h) and says why.
Solver objects are built once in the constructor; a step only builds a parameter vector (vectorised
numpy) and calls them. The problem is SX; the step data (residuals and Jacobian) is an MX graph over one
SX stage (:mod:`auv_core.condensing`), compiled to C once and cached under .cache/.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import casadi as ca
import numpy as np

from .backend import CASADI, NUMPY
from .casadi_runtime import BufferedCall, compiled
from .condensing import Block, condensed_residuals, stage_function
from .config import Timing
from .disturbance import DisturbanceObserver, ObserverParams
from .ismc import IsmcController, IsmcGains, evaluate, pose_error
from .models import DEFAULT_FALCON, FalconParams, falcon_rhs, falcon_step, rk4_step
from .reference import Reference, ReferenceSample, feedforward_terms, station_reference
from .validation import (
    require_int_at_least,
    require_non_negative,
    require_positive,
    require_vector,
)

SOLVERS = ("rti-daqp", "rti-qrqp", "ipopt")

#: Sane maxima of TrackerParams (refused beyond them, so ``horizon: 1e6`` cannot hang the solver build):
#: horizon N [steps] (uncompiled builds: N = 50 in 1.2 s, 100 in 4.8 s; the C compile grows much faster),
#: sample_time [s], each weight (Q_t, R_t), each τ_max [N, N, N m], the iteration budgets,
#: max_solve_time [s], the relative tolerances.
MAX_HORIZON = 50
MAX_SAMPLE_TIME_S = 10.0
MAX_WEIGHT = 1e12
MAX_TAU = 1e6
MAX_ITERATIONS = {"sqp_iterations": 100, "max_qp_iterations": 1_000_000, "max_nlp_iterations": 100_000}
MAX_SOLVE_TIME_S = 60.0
MAX_TOLERANCE = 1.0
MAX_THRUSTER_TIME_CONSTANT_S = 10.0

#: R_Δ of the chatter-free LMPC (issue 11, docs/TRACKING.md "Chattering"): the wrench-increment weights
#: [1/N², 1/N², 1/(N m)²] that remove the period-2 oscillation of the binding contraction at ρ = 1.
SMOOTH_INPUT_RATE_WEIGHTS = (3e-6, 3e-6, 3e-5)
#: The TrackerParams overrides that give the paper's OCP exactly (Section 5.2, SPEC §8): no R_Δ.
PAPER_SETTINGS: dict[str, Any] = {"input_rate_weights": (0.0, 0.0, 0.0)}


@dataclass(frozen=True)
class TrackerParams:
    """LMPC settings (SPEC §8 Section 5.2 defaults, §11 ρ, §12 solver); validated at construction.

    ``horizon`` N steps of ``sample_time`` T [s]; ``state_weights`` diag Q_t for (x, y, ψ, u, v, r);
    ``input_weights`` diag R_t; ``tau_max`` (N, N, N m) per-axis bound; ``rho`` ∈ (0, 1] contraction
    relaxation; ``use_contraction`` False gives plain MPC (the comparison row). Budgets: ``sqp_iterations``
    QPs per step (default 1 = pure RTI), ``max_qp_iterations`` per QP (0 forces a fallback),
    ``max_nlp_iterations`` for IPOPT, ``max_solve_time`` [s] time of the solver calls in one step (by
    ``LmpcTracker``'s ``budget_clock``: wall time, unless a campaign gives CPU time). Tolerances:
    ``contraction_tol`` relative (to 1 + |sᵀa| + |bound|), ``bound_tol`` relative to τ_max. ``compile``
    the QP-data function to C once, cached in ``cache_dir`` ("": ``<repo>/.cache/auv_core``).

    Beyond the paper (issue 11, docs/TRACKING.md; every other default is the paper's method):
    ``input_rate_weights`` diag R_Δ [1/N², 1/N², 1/(N m)²] on the wrench increments τ_0 − τ_applied,
    τ_i − τ_{i−1}: default :data:`SMOOTH_INPUT_RATE_WEIGHTS`, which removes the period-2 chattering of
    the binding contraction (0 = the paper's OCP, :data:`PAPER_SETTINGS`);
    ``disturbance_estimation`` a lumped body wrench d̂ estimated each step (:mod:`auv_core.disturbance`)
    enters the prediction model, τ_D, τ_h and the contraction row (offset-free under current and model
    mismatch); ``observer`` its settings and those of the state filter that comes with it (x̂ instead of
    the raw measurement; only with estimation); ``thruster_time_constant`` T_f [s] (≤ 10 s, 0 = instant
    thrust, the SPEC's) of a first-order lag between the commanded and the delivered wrench, in the
    prediction model and the observer (the Simulator's per-thruster lag through the allocation is this
    lag on τ).

    ``rti_split`` (issue 16, docs/TRACKING.md "Preparation and feedback"): the real-time iteration in two
    phases — :meth:`LmpcTracker.prepare`, right after the wrench went out, linearises the OCP about the
    state predicted for the next step and the shifted guess; :meth:`LmpcTracker.step` at that step is then
    the feedback phase alone (the measured state enters the prepared QP to first order, one QP; the
    contraction row and every acceptance check use the measured state exactly). False (the default): every
    step linearises about its measured state (the paper's RTI, SPEC §12). Needs an ``rti-*`` solver with
    ``sqp_iterations`` 1.
    """

    horizon: int = Timing.tracker_horizon  # the spine's defaults: N and T are declared once, in config
    sample_time: float = Timing.period
    state_weights: tuple[float, ...] = (1e4, 1e4, 1e3, 10.0, 10.0, 10.0)
    input_weights: tuple[float, float, float] = (1e-8, 1e-8, 1e-8)
    tau_max: tuple[float, float, float] = (1000.0, 1000.0, 500.0)
    rho: float = 1.0
    use_contraction: bool = True
    solver: str = "rti-daqp"
    sqp_iterations: int = 1
    max_qp_iterations: int = 1000
    max_nlp_iterations: int = 200
    max_solve_time: float = 0.1
    contraction_tol: float = 1e-7
    bound_tol: float = 1e-7
    ipopt_tol: float = 1e-8
    compile: bool = True
    cache_dir: str = ""
    input_rate_weights: tuple[float, float, float] = SMOOTH_INPUT_RATE_WEIGHTS
    disturbance_estimation: bool = False
    observer: ObserverParams = field(default_factory=ObserverParams)
    thruster_time_constant: float = 0.0
    rti_split: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "horizon", require_int_at_least("TrackerParams.horizon", self.horizon, 2, MAX_HORIZON))
        set_(self, "sample_time",
             require_positive("TrackerParams.sample_time", self.sample_time, maximum=MAX_SAMPLE_TIME_S))
        set_(self, "state_weights", require_vector("TrackerParams.state_weights", self.state_weights, 6,
                                                   maximum=MAX_WEIGHT))
        set_(self, "input_weights", require_vector("TrackerParams.input_weights", self.input_weights, 3,
                                                   maximum=MAX_WEIGHT))
        set_(self, "input_rate_weights", require_vector("TrackerParams.input_rate_weights",
                                                        self.input_rate_weights, 3, maximum=MAX_WEIGHT))
        for name in ("state_weights", "input_weights", "input_rate_weights"):
            for i, w in enumerate(getattr(self, name)):
                require_non_negative(f"TrackerParams.{name}[{i}]", w)
        if min(self.input_weights) <= 0.0 and min(self.state_weights) <= 0.0:
            raise ValueError("TrackerParams.input_weights must be > 0 when a state weight is 0")
        set_(self, "tau_max", require_vector("TrackerParams.tau_max", self.tau_max, 3, positive=True,
                                             maximum=MAX_TAU))
        rho = require_positive("TrackerParams.rho", self.rho)
        if rho > 1.0:
            raise ValueError(f"TrackerParams.rho must be in (0, 1], got {self.rho!r}")
        set_(self, "rho", rho)
        if not isinstance(self.use_contraction, bool):
            raise ValueError(f"TrackerParams.use_contraction must be a bool, got {self.use_contraction!r}")
        if not isinstance(self.disturbance_estimation, bool):
            raise ValueError(f"TrackerParams.disturbance_estimation must be a bool, got "
                             f"{self.disturbance_estimation!r}")
        set_(self, "thruster_time_constant", require_non_negative(
            "TrackerParams.thruster_time_constant", self.thruster_time_constant,
            maximum=MAX_THRUSTER_TIME_CONSTANT_S))
        if not isinstance(self.observer, ObserverParams):
            raise ValueError(f"TrackerParams.observer must be an ObserverParams, got "
                             f"{type(self.observer).__name__}")
        if self.solver not in SOLVERS:
            raise ValueError(f"TrackerParams.solver must be one of {SOLVERS}, got {self.solver!r}")
        if not isinstance(self.rti_split, bool):
            raise ValueError(f"TrackerParams.rti_split must be a bool, got {self.rti_split!r}")
        for name, low in (("sqp_iterations", 1), ("max_qp_iterations", 0), ("max_nlp_iterations", 0)):
            set_(self, name, require_int_at_least(f"TrackerParams.{name}", getattr(self, name), low,
                                                  MAX_ITERATIONS[name]))
        set_(self, "max_solve_time",
             require_positive("TrackerParams.max_solve_time", self.max_solve_time, maximum=MAX_SOLVE_TIME_S))
        if self.rti_split and (self.solver == "ipopt" or self.sqp_iterations != 1):
            raise ValueError(f"TrackerParams.rti_split needs a real-time iteration (solver rti-daqp or "
                             f"rti-qrqp, sqp_iterations 1), got solver {self.solver!r}, sqp_iterations "
                             f"{self.sqp_iterations}")
        for name in ("contraction_tol", "bound_tol", "ipopt_tol"):
            set_(self, name, require_positive(f"TrackerParams.{name}", getattr(self, name),
                                              maximum=MAX_TOLERANCE))


@dataclass(frozen=True)
class TrackerStep:
    """What one tracker step did (SPEC §8).

    ``tau`` (3,) the wrench to apply [N, N, N m], always finite and within τ_max; ``fallback`` True when
    it is sat(τ_h) because the solver output was rejected, ``reason`` why ('' otherwise); ``tau_h`` (3,)
    sat(τ_h) at this step; ``lyapunov`` V = ½‖s‖²; ``vdot`` sᵀṡ under ``tau``; ``vdot_bound``
    max(ρV̇_h, V̇_h); ``contraction_ok`` vdot ≤ bound within tolerance; ``solve_time`` [s] solver calls;
    ``step_time`` [s] the whole step; ``iterations`` solver iterations; ``tau_sequence`` (N, 3) the
    accepted horizon (or the τ_h rollout on fallback); ``disturbance`` d̂ (3) [N, N, N m, body FLU] the
    step used (zeros without estimation); ``state`` (6) the state the step used (the measurement, or the
    observer's x̂ when it runs); ``prepared`` True when the step was the feedback phase of a QP
    prepared by :meth:`LmpcTracker.prepare` (``TrackerParams.rti_split``).
    """

    tau: np.ndarray
    fallback: bool
    reason: str
    tau_h: np.ndarray
    lyapunov: float
    vdot: float
    vdot_bound: float
    contraction_ok: bool
    solve_time: float
    step_time: float
    iterations: int
    tau_sequence: np.ndarray = field(repr=False)
    disturbance: np.ndarray = field(default_factory=lambda: np.zeros(3))
    state: np.ndarray = field(default_factory=lambda: np.zeros(6), repr=False)
    prepared: bool = False


@dataclass(frozen=True)
class _Prepared:
    """A QP prepared for the step at ``t`` [s] (``TrackerParams.rti_split``): linearised about the predicted
    state ``x`` (6) (and ``disturbance`` d̂, with estimation) and the guess ``u`` (3N) [τ/τ_max]. The
    feedback gradient is ``g0 + m @ δ`` with δ = [measured x − x(, d̂_now − d̂)]; ``hess`` 2JᵀJ."""

    t: float
    reference: Any
    x: np.ndarray
    disturbance: np.ndarray
    u: np.ndarray
    sample: ReferenceSample
    hess: np.ndarray
    g0: np.ndarray
    m: np.ndarray


#: |t − prepared t| [s] within which a step is the prepared one (stamps are sums of periods).
PREPARED_TIME_TOL_S = 1e-6


class LmpcTracker:
    """The LMPC of SPEC §8 with its τ_h fallback, built once, stepped every control period.

    Typical use (the tracker node)::

        tracker = LmpcTracker(TrackerParams())
        tracker.set_reference(PlanReference(plan))       # on every new plan
        result = tracker.step(t, measured_state)           # every control step
        apply(result.tau)

    ``budget_clock`` [s] times the solver calls that ``max_solve_time`` bounds: the wall clock by default,
    since on a vehicle a solve that was preempted is late all the same. An offline campaign passes
    ``time.thread_time`` (the solver's own CPU time): there a preempted solve is only a loaded machine,
    and its fallback would make a scene's outcome depend on what else ran (``auv_core.campaign``).
    """

    def __init__(
        self,
        params: TrackerParams | None = None,
        model: FalconParams = DEFAULT_FALCON,
        gains: IsmcGains | None = None,
        budget_clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.params = params or TrackerParams()
        self._budget_clock = budget_clock
        self.model = model
        self.gains = gains or IsmcGains()
        self._tau_max = np.asarray(self.params.tau_max, dtype=float)
        self._neg_tau_max = -self._tau_max
        n = self.params.horizon
        self._offsets = np.arange(n) * self.params.sample_time
        self._tau_scale_seq = np.tile(self._tau_max, n)
        self._estimating = self.params.disturbance_estimation
        self._rate_penalty = max(self.params.input_rate_weights) > 0.0
        self._lag = self.params.thruster_time_constant
        self._build_problem()
        self._ismc = IsmcController(self.gains, self.model)
        self._observer: DisturbanceObserver | None = None
        if self._estimating:
            self._observer = DisturbanceObserver(
                self.params.observer, self.model, sample_time=self.params.sample_time,
                tau_max=self._tau_max, estimate_disturbance=self._estimating)
        self._reference: Reference | None = None
        self._warm: np.ndarray | None = None
        self._last_tau = np.zeros(3)  # the wrench handed out last (the observer's τ_{k−1}, R_Δ's τ_{−1})
        self._delivered = np.zeros(3)  # with a thruster lag: the wrench the thrusters deliver now
        self._last_time: float | None = None
        self._prepared: _Prepared | None = None
        self._last_step: tuple[float, np.ndarray] | None = None  # (t, state used) of the last step
        self.last_prepare_time = 0.0  # [s] wall time of the last prepare()
        self.step_count = 0
        self.fallback_count = 0
        self.fallback_reasons: Counter[str] = Counter()

    # ---------------------------------------------------------------- construction
    def _build_problem(self) -> None:
        """The condensed OCP in CasADi SX and the solver objects (once)."""
        p, n, T = self.params, self.params.horizon, self.params.sample_time
        nu = 3 * n
        u = ca.SX.sym("u", nu)  # τ_i / τ_max, stacked i = 0..N−1
        x0 = ca.SX.sym("x0", 6)
        z = ca.SX.sym("z", 3)
        terms0 = ca.SX.sym("terms0", 9)
        xref = ca.SX.sym("xref", 6, n)
        nudot_ref = ca.SX.sym("nudot_ref", 2, n)  # (u̇_D, ṙ_D) per stage: τ_D is formed here, from the model
        rho = ca.SX.sym("rho")  # a parameter, not a constant: one compiled function serves every ρ
        dist = ca.SX.sym("dist", 3)  # d̂, body FLU [N, N, N m] (in the graph only when estimating)
        tau_prev = ca.SX.sym("tau_prev", 3)  # the wrench applied last (only with R_Δ > 0)
        delivered = ca.SX.sym("delivered", 3)  # the wrench the thrusters deliver now (only with a lag)
        extra = (([dist] if self._estimating else []) + ([tau_prev] if self._rate_penalty else [])
                 + ([delivered] if self._lag > 0.0 else []))
        par = ca.vertcat(x0, z, terms0, ca.vec(xref), ca.vec(nudot_ref), rho, *extra)
        self._n_par = par.numel()

        tau_max = ca.DM(self._tau_max)
        taus = [u[3 * i: 3 * i + 3] * tau_max for i in range(n)]
        # The model the prediction runs: the thrust (its mean over each step behind the lag) plus d̂
        # (held over the horizon, body frame).
        thrust = taus
        if self._lag > 0.0:
            decay, mean_weight = _lag_weights(T, self._lag)
            thrust, now = [], delivered
            for t_i in taus:
                thrust.append(t_i + (now - t_i) * mean_weight)
                now = t_i + (now - t_i) * decay
        forces = [t_i + dist for t_i in thrust] if self._estimating else thrust

        def rhs(xx: Any, tt: Any) -> Any:
            return falcon_rhs(xx, tt, self.model, CASADI)

        sq_q = np.sqrt(p.state_weights)
        sq_r = ca.DM(np.sqrt(p.input_weights))
        # One stage of the prediction (RK4 of the model, the weighted error at its end), the single
        # definition both the condensed step data and IPOPT's NLP are built from.
        stage = stage_function(rhs, rk4_step, T, sq_q, _state_error)
        # τ_D is the wrench the reference needs (SPEC §6, the same formula as ReferenceSample.wrench); with
        # d̂ acting, the thrusters owe τ_D − d̂ of it.
        tauref = ca.horzcat(*[ca.vertcat(*feedforward_terms(xref[3, i], nudot_ref[0, i], xref[5, i],
                                                             nudot_ref[1, i], self.model, CASADI))
                              for i in range(n)])
        thrust_ref = tauref - ca.repmat(dist, 1, n) if self._estimating else tauref
        linear = [sq_r * (taus[i] - thrust_ref[:, i]) for i in range(n)]
        if self._rate_penalty:
            sq_d = ca.DM(np.sqrt(p.input_rate_weights))
            linear += [sq_d * (taus[0] - tau_prev)]
            linear += [sq_d * (taus[i] - taus[i - 1]) for i in range(1, n)]
        lin = ca.vertcat(*linear)  # affine in u and d̂: its Jacobians are constants

        # Contraction row (SPEC §8, §11): x₀ is a parameter, so everything but τ₀ is a number.
        law = evaluate(x0, terms0, z, self.gains, self.model, CASADI,
                       disturbance=dist if self._estimating else None)
        s, a, tau_h = ca.vertcat(*law.s), ca.vertcat(*law.a), ca.vertcat(*law.tau_h)
        g_mat = ca.vertcat(*[ca.horzcat(*row) for row in law.G])
        tau_h_sat = ca.fmin(ca.fmax(tau_h, -tau_max), tau_max)
        s_g = s.T @ g_mat
        s_a = s.T @ a
        vdot_h = s_a + s_g @ tau_h_sat
        bound = ca.fmax(rho * vdot_h, vdot_h)
        row = ca.horzcat(s_g * tau_max.T, ca.DM.zeros(1, nu - 3))
        upper = bound - s_a
        v_val = 0.5 * s.T @ s
        law_out = [row, upper, tau_h_sat, v_val, s_g, s_a, vdot_h, bound]

        # The step data: residual and Jacobian by condensing (condensing.py: one stage's code, not the
        # horizon's), the rest from SX. Gauss-Newton (SPEC §12: the exact Hessian is indefinite): the
        # compiled function returns the residual and its Jacobian; H = 2JᵀJ is one small numpy product.
        # x_0 is measured: its cost term is a constant, the state residuals are x_1..x_{N−1}'s.
        side = ca.Function("lmpc_side", [u, par],
                           [x0, ca.horzcat(*forces[:n - 1]), xref[:, 1:], lin, *law_out])
        u_mx, par_mx = ca.MX.sym("u", nu), ca.MX.sym("par", par.numel())
        x0_mx, f_mx, refs_mx, lin_mx, *law_mx = side(u_mx, par_mx)
        u_blocks = [_block(forces[:n - 1], u[3 * j:3 * j + 3]) for j in range(n)]
        groups = [u_blocks]
        if p.rti_split:
            groups.append([Block(6, np.eye(6), [None] * (n - 1))])
            if self._estimating:
                groups.append([_block(forces[:n - 1], dist)])
        state_res, jacs = condensed_residuals(stage, x0_mx, [f_mx[:, i] for i in range(n - 1)],
                                              [refs_mx[:, i] for i in range(n - 1)], groups)
        res = ca.vertcat(state_res, lin_mx)
        jac = ca.densify(ca.vertcat(jacs[0], ca.MX(_constant(ca.jacobian(lin, u), "the cost's linear part"))))
        step_data = ca.Function("lmpc_step_data", [u_mx, par_mx], [res, jac, *law_mx])
        hess_sparsity = ca.Sparsity.dense(nu, nu)
        self._step_data = BufferedCall(compiled(step_data, p.cache_dir) if p.compile else step_data)
        self._n_res = res.numel()
        if p.rti_split:
            # Preparation: the residual's Jacobian in what only the next measurement tells (x₀, and d̂
            # when estimating), for the first-order feedback; the law alone (cheap) for the exact
            # contraction row at the measured state.
            fb = ca.vertcat(x0, dist) if self._estimating else x0
            jac_fb = ca.densify(ca.vertcat(ca.horzcat(*jacs[1:]),
                                           ca.MX(_constant(ca.jacobian(lin, fb), "the cost's linear part"))))
            prep = ca.Function("lmpc_prep_data", [u_mx, par_mx], [res, jac, jac_fb])
            law_fn = ca.Function("lmpc_law", [par], law_out)
            self._prep_data = BufferedCall(compiled(prep, p.cache_dir) if p.compile else prep)
            self._law = BufferedCall(compiled(law_fn, p.cache_dir) if p.compile else law_fn)
        nc = 1 if p.use_contraction else 0
        a_sp = row.sparsity() if nc else ca.Sparsity(0, nu)
        opts: dict[str, Any]
        if p.solver == "rti-daqp":
            # error_on_fail: a failed QP raises, so a solved one needs no stats query (_run_qp)
            opts = {"daqp": {"iter_limit": p.max_qp_iterations}, "error_on_fail": True}
            self._qp = BufferedCall(ca.conic("lmpc_qp", "daqp", {"h": hess_sparsity, "a": a_sp}, opts))
        elif p.solver == "rti-qrqp":
            opts = {"max_iter": p.max_qp_iterations, "print_iter": False, "print_header": False,
                    "print_info": False, "error_on_fail": False}
            self._qp = BufferedCall(ca.conic("lmpc_qp", "qrqp", {"h": hess_sparsity, "a": a_sp}, opts))
        if p.solver != "ipopt":
            qp_in = self._qp.inputs  # h, g, a, lba, uba, lbx, ubx, x0, lam_x0, lam_a0, ...
            qp_in[3][:] = -np.inf
            qp_in[5][:] = -1.0
            qp_in[6][:] = 1.0
        else:
            xi, state_sx = x0, []
            for i in range(n - 1):
                xi, r_i, _, _ = stage.function(xi, forces[i], xref[:, i + 1])
                state_sx.append(r_i)
            res_sx = ca.vertcat(*state_sx, lin)
            nlp = {"x": u, "p": par, "f": res_sx.T @ res_sx}
            if nc:
                nlp["g"] = row @ u - upper
            opts = {
                "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": p.max_nlp_iterations, "ipopt.tol": p.ipopt_tol,
                "ipopt.max_cpu_time": p.max_solve_time, "error_on_fail": False,
            }
            self._nlp = ca.nlpsol("lmpc_nlp", "ipopt", nlp, opts)

    #: TrackerParams fields a change of which needs a new tracker (the problem's structure, the solver
    #: and its compilation): :meth:`retune` refuses them.
    STRUCTURE_FIELDS = ("horizon", "sample_time", "solver", "compile", "cache_dir", "use_contraction",
                        "disturbance_estimation", "thruster_time_constant", "rti_split")
    #: Fields read at each step: a change to them alone rebuilds nothing (ρ is a parameter of the
    #: compiled function).
    STEP_FIELDS = ("rho", "contraction_tol", "bound_tol", "max_solve_time")

    def retune(self, params: TrackerParams) -> str:
        """Use ``params`` from the next step on (live parameter changes); returns what it did.

        Only :data:`STEP_FIELDS` changed: swapped, nothing rebuilt ("swapped"). Any other field (weights,
        τ_max, R_Δ, budgets, observer tuning): the OCP and the QP solver are rebuilt around it — a new
        compiled function when ``compile`` (cached in ``cache_dir``, about a second on the first build of
        those values) — the warm start restarts from a τ_h rollout, and with a new τ_max or observer tuning
        the observer restarts ("rebuilt"). The reference and the ISMC integral are kept. A change to a
        :data:`STRUCTURE_FIELDS` field raises ``ValueError`` naming it (build a new tracker instead)."""
        if not isinstance(params, TrackerParams):
            raise ValueError(f"LmpcTracker.retune needs TrackerParams, got {type(params).__name__}")
        old = self.params
        for name in self.STRUCTURE_FIELDS:
            if getattr(params, name) != getattr(old, name):
                raise ValueError(f"TrackerParams.{name} cannot change on a built tracker "
                                 f"({getattr(old, name)!r} -> {getattr(params, name)!r})")
        changed = {f.name for f in fields(TrackerParams) if getattr(params, f.name) != getattr(old, f.name)}
        self.params = params
        if changed <= set(self.STEP_FIELDS):
            return "swapped"
        self._tau_max = np.asarray(params.tau_max, dtype=float)
        self._neg_tau_max = -self._tau_max
        self._tau_scale_seq = np.tile(self._tau_max, params.horizon)
        self._rate_penalty = max(params.input_rate_weights) > 0.0
        self._build_problem()
        self._warm = None
        self._prepared = None
        if self._observer is not None and changed & {"tau_max", "observer"}:
            self._observer = DisturbanceObserver(
                params.observer, self.model, sample_time=params.sample_time,
                tau_max=self._tau_max, estimate_disturbance=self._estimating)
        return "rebuilt"

    # ---------------------------------------------------------------- reference and state
    def set_reference(self, reference: Reference, *, reset_integral: bool = True) -> None:
        """Track ``reference`` (anything with ``sample(times)``, e.g. PlanReference) from now on.

        A new plan restarts the integral state z = ∫e (default) and the warm start (the next step
        rolls τ_h out again), so nothing of the old reference leaks into the new one.
        """
        if not hasattr(reference, "sample"):
            raise TypeError(f"reference must have a sample(times) method, got {type(reference).__name__}")
        self._reference = reference
        if reset_integral:
            self._ismc.reset()
        self._warm = None
        self._prepared = None

    def hold_station(self, pose: Sequence[float] | np.ndarray) -> None:
        """Track the pose (x [m], y [m], ψ [rad]) at rest from now on."""
        self.set_reference(station_reference(pose, self.model))

    def reset(self) -> None:
        """Forget the integral state, the warm start, the counters, the observer's state and estimate and
        the last wrench (keeps the reference): a new run."""
        self._ismc.reset()
        self._warm = None
        self._prepared = None
        self._last_step = None
        if self._observer is not None:
            self._observer.reset()
        self._last_tau = np.zeros(3)
        self._delivered = np.zeros(3)
        self._last_time = None
        self.step_count = 0
        self.fallback_count = 0
        self.fallback_reasons = Counter()

    @property
    def integral(self) -> np.ndarray:
        """z = ∫e (3,) of the sliding surface [m s, m s, rad s]."""
        return self._ismc.integral.copy()

    @property
    def disturbance(self) -> np.ndarray:
        """d̂ (3,) [N, N, N m, body FLU], the current disturbance estimate (zeros without estimation)."""
        if self._observer is None or not self._estimating:
            return np.zeros(3)
        return self._observer.disturbance.copy()

    @property
    def observer(self) -> DisturbanceObserver | None:
        """The disturbance observer / state filter, when one runs (its counters: rejected, resyncs)."""
        return self._observer

    def recover(self, t: float, x: Sequence[float] | np.ndarray) -> tuple[np.ndarray, str]:
        """After a :meth:`step` that raised: the wrench to apply at (t [s], x) and what it is.

        sat(τ_h) (SPEC §7, always feasible) on the current reference and integral, or zero thrust when
        that cannot be evaluated or is not finite. Then the integral and the warm start restart on the
        same reference, as on a new plan: the failed step may have integrated an absurd error.
        """
        tau, applied = np.zeros(3), "zero thrust"
        try:
            with np.errstate(all="ignore"):
                if self._reference is not None:
                    terms = self._reference.sample([t]).terms[0]
                    law = evaluate(np.asarray(x, dtype=float).reshape(6), terms, self._ismc.integral,
                                   self.gains, self.model, NUMPY, disturbance=self._disturbance_or_none())
                    sat = np.clip(np.asarray(law.tau_h, dtype=float).reshape(3), -self._tau_max,
                                  self._tau_max)
                    if np.all(np.isfinite(sat)):
                        tau, applied = sat, "sat(tau_h)"
        except (ArithmeticError, ValueError, TypeError, IndexError):
            pass  # a state the law cannot take: zero thrust
        self._ismc.reset()
        self._warm = None
        self._prepared = None
        self._last_step = None
        if self._observer is not None:
            self._observer.reset()  # the failed step may have fed it the same absurd state
        self._last_tau = tau.copy()
        return tau, applied

    def snapshot(self) -> TrackerSnapshot:
        """Everything a :meth:`step`, :meth:`prepare` or :meth:`recover` changes, copied: the warm start,
        the preparation, the last wrench and thruster state, the counters, the ISMC integral and the
        observer's state and estimate. :meth:`restore` puts it back, so a step computed ahead of time
        and then not used (a lock-step node computes on the odometry before it knows whether the step
        brings a new plan) leaves no trace. Copies each attribute of the three objects (arrays and
        containers by value; compiled functions, references and parameters by reference: a step does
        not change them), not a list of names a later attribute could be missing from."""
        observer = self._observer
        return TrackerSnapshot(tracker=_state_of(self), ismc=_state_of(self._ismc),
                               observer=None if observer is None else _state_of(observer))

    def restore(self, snapshot: TrackerSnapshot) -> None:
        """Back to the state of :meth:`snapshot` (bit for bit: the next step computes what it would
        have computed then). The snapshot stays valid for another restore."""
        _set_state(self, snapshot.tracker)
        _set_state(self._ismc, snapshot.ismc)
        if self._observer is not None and snapshot.observer is not None:
            _set_state(self._observer, snapshot.observer)

    def _disturbance_or_none(self) -> np.ndarray | None:
        """d̂ for the law, or None without estimation (the SPEC's law, the same arithmetic bit for bit)."""
        return self._observer.disturbance.copy() if self._observer is not None and self._estimating else None

    # ---------------------------------------------------------------- one control step
    def step(self, t: float, x: Sequence[float] | np.ndarray,
             reference: Reference | None = None) -> TrackerStep:
        """One control step at time t [s] from the measured state x (6,): the wrench to apply."""
        started = time.perf_counter()
        if reference is not None and reference is not self._reference:
            self.set_reference(reference)
        if self._reference is None:
            raise RuntimeError("LmpcTracker.step: no reference set (call set_reference or hold_station)")
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (6,) or not np.isfinite(x).all():
            raise ValueError(f"measured state must be 6 finite numbers, got {x!r}")
        t = float(t)
        prepared, self._prepared = self._prepared, None
        if (prepared is not None and prepared.reference is self._reference
                and abs(t - prepared.t) <= PREPARED_TIME_TOL_S):
            return self._feedback(t, x, prepared, started)
        applied = self._advance_thrust(t)
        if self._observer is not None:
            x = self._observer.update(t, x, applied).state
        sample = self._reference.sample(t + self._offsets)
        terms0 = sample.terms[0]
        self._ismc.advance(t, x, terms0)
        par = self._parameter_vector(x, terms0, sample, self._step_data.inputs[1])
        if self._warm is None:
            self._warm = self._tau_h_rollout(x, sample) / self._tau_scale_seq
        self._step_data.inputs[0][:] = self._warm
        data = self._step_data()
        law = _law_values(data[4:10])  # copied: the buffers are reused by _solve

        solve_started = self._budget_clock()
        u_opt, iterations, failure = self._solve(par, data)
        solve_time = self._budget_clock() - solve_started
        return self._finish(t, x, sample, law, u_opt, iterations, failure, solve_time, started, False)

    def prepare(self) -> bool:
        """The preparation phase of the real-time iteration (``TrackerParams.rti_split``; call it right
        after the wrench of :meth:`step` went out): linearise the OCP for the next step, at t + T, about
        the state the model predicts there under that wrench and about the shifted guess, and build the
        QP but its gradient's measured part. The next :meth:`step` at t + T on the same reference is then
        the feedback phase only; any other step (another time, a new reference, a reset) linearises about
        its own measurement as without the split. Returns whether a QP was prepared (False: split off, no
        step since the last preparation, or the prediction was not finite)."""
        started = time.perf_counter()
        if not self.params.rti_split or self._last_step is None or self._reference is None:
            return False  # (a second call after one step keeps the first preparation)
        last, self._last_step = self._last_step, None
        self._prepared = None
        t_prev, x_prev = last
        p = self.params
        t = t_prev + p.sample_time
        tau = self._last_tau
        d = self._disturbance_or_none()
        # The thrust the plant gets over [t_prev, t] and the delivered wrench at t, as _advance_thrust
        # will compute them at t (exact when the next step comes one period later).
        thrust, delivered = tau, tau
        if self._lag > 0.0:
            decay, mean_weight = _lag_weights(p.sample_time, self._lag)
            thrust = tau + (self._delivered - tau) * mean_weight
            delivered = tau + (self._delivered - tau) * decay
        with np.errstate(all="ignore"):
            x_pred = falcon_step(x_prev, thrust if d is None else thrust + d, p.sample_time, self.model)
        if not np.all(np.isfinite(x_pred)):
            return False
        sample = self._reference.sample(t + self._offsets)
        u = (self._warm if self._warm is not None
             else self._tau_h_rollout(x_pred, sample) / self._tau_scale_seq)
        self._prep_data.inputs[0][:] = u
        self._parameter_vector(x_pred, sample.terms[0], sample, self._prep_data.inputs[1],
                               delivered=delivered)
        res, jac_flat, jac_fb_flat = self._prep_data()
        jac = jac_flat.reshape(-1, self._n_res).T  # stored column-major
        jac_fb = jac_fb_flat.reshape(-1, self._n_res).T
        hess = 2.0 * jac.T @ jac
        g0 = 2.0 * jac.T @ (res - jac @ u)
        m = 2.0 * jac.T @ jac_fb
        if not (np.all(np.isfinite(hess)) and np.all(np.isfinite(g0)) and np.all(np.isfinite(m))):
            return False
        self._prepared = _Prepared(t=t, reference=self._reference, x=x_pred,
                                   disturbance=self.disturbance, u=np.array(u, dtype=float), sample=sample,
                                   hess=hess.ravel(), g0=g0, m=m)
        self.last_prepare_time = time.perf_counter() - started
        return True

    def _feedback(self, t: float, x: np.ndarray, prep: _Prepared, started: float) -> TrackerStep:
        """The feedback phase at the prepared time: the measured state into the prepared QP (first order),
        the law and contraction row exactly at it, one QP."""
        applied = self._advance_thrust(t)
        if self._observer is not None:
            x = self._observer.update(t, x, applied).state
        terms0 = prep.sample.terms[0]
        self._ismc.advance(t, x, terms0)
        self._parameter_vector(x, terms0, prep.sample, self._law.inputs[0])
        row, upper, *outputs = self._law()
        law = _law_values(outputs)
        delta = x - prep.x
        if self._estimating:
            delta = np.concatenate([delta, self.disturbance - prep.disturbance])
        self._warm = prep.u
        qp_in = self._qp.inputs
        qp_in[0][:] = prep.hess
        qp_in[1][:] = prep.g0 + prep.m @ delta
        if self.params.use_contraction:
            qp_in[2][:] = row
            qp_in[4][:] = upper
        qp_in[7][:] = prep.u
        solve_started = self._budget_clock()
        u_opt, iterations, failure = self._run_qp()
        solve_time = self._budget_clock() - solve_started
        return self._finish(t, x, prep.sample, law, u_opt, iterations, failure, solve_time, started, True)

    def _finish(self, t: float, x: np.ndarray, sample: ReferenceSample, law: _LawValues,
                u_opt: np.ndarray, iterations: int, failure: str | None, solve_time: float, started: float,
                prepared: bool) -> TrackerStep:
        """Accept the solver's output or fall back to sat(τ_h) (SPEC §8), shift the guess, count, report.
        ``law``: sat τ_h, V, sᵀG, sᵀa, bound at the step's state (:func:`_law_values`)."""
        tau_h_sat, v_val, s_g, s_a, bound = law
        if not np.isfinite(tau_h_sat).all():
            tau_h_sat = np.zeros(3)  # unreachable for a finite state; never hand out NaN
        tol = self.params.contraction_tol * (1.0 + abs(s_a) + abs(bound))
        if failure is None and solve_time > self.params.max_solve_time:
            failure = f"time budget exceeded ({solve_time * 1e3:.2f} ms)"
        if failure is None:
            # one reduction for two checks: max |u| is NaN/inf exactly when an entry is not finite
            peak = float(np.abs(u_opt).max())
            if not math.isfinite(peak):
                failure = "non-finite solver output"
            elif peak > 1.0 + self.params.bound_tol:
                failure = f"bounds violated (|τ|/τ_max = {peak:.6g})"
        vdot = 0.0
        if failure is None:
            tau = np.minimum(np.maximum(u_opt[:3] * self._tau_max, self._neg_tau_max), self._tau_max)
            vdot = s_a + float(s_g @ tau)
            if self.params.use_contraction and vdot > bound + tol:
                failure = f"contraction violated by {vdot - bound:.3g}"

        if failure is None:
            clipped = np.minimum(np.maximum(u_opt, -1.0), 1.0)
            seq = clipped * self._tau_scale_seq
            warm = np.empty_like(clipped)  # shifted by one step, the last wrench repeated
            warm[:-3] = clipped[3:]
            warm[-3:] = clipped[-3:]
            self._warm = warm
        else:
            tau = tau_h_sat
            vdot = s_a + float(s_g @ tau)
            seq = self._tau_h_rollout(x, sample)
            self._warm = None  # restart from a τ_h rollout next step
            self.fallback_count += 1
            self.fallback_reasons[failure.split(" (")[0].split(" by ")[0]] += 1
        self.step_count += 1
        self._last_tau = tau.copy()
        self._last_step = (t, x.copy())
        disturbance = self._disturbance_or_none()
        return TrackerStep(
            tau=tau,
            fallback=failure is not None,
            reason=failure or "",
            tau_h=tau_h_sat,
            lyapunov=v_val,
            vdot=vdot,
            vdot_bound=bound,
            contraction_ok=vdot <= bound + tol,
            solve_time=solve_time,
            step_time=time.perf_counter() - started,
            iterations=iterations,
            tau_sequence=seq.reshape(-1, 3),
            disturbance=np.zeros(3) if disturbance is None else disturbance,
            state=x.copy(),
            prepared=prepared,
        )

    def _parameter_vector(self, x: np.ndarray, terms0: np.ndarray, sample: ReferenceSample,
                          out: np.ndarray, delivered: np.ndarray | None = None) -> np.ndarray:
        """Write [x₀, z, terms₀, vec x_D, vec (u̇_D, ṙ_D), ρ(, d̂)(, τ_applied)(, τ_delivered)] into ``out``
        (a compiled function's input buffer) and return it (ψ_D as sampled, the OCP wraps the error and
        forms τ_D; d̂ with estimation, the last wrench with R_Δ > 0, with a thruster lag the delivered one:
        ``delivered``, or the thrusters' now)."""
        n = self.params.horizon
        out[:6] = x
        out[6:9] = self._ismc.integral
        out[9:18] = terms0
        out[18:18 + 6 * n].reshape(-1, 6)[:] = sample.state  # vec of the (6, N) x_D = its rows in order
        rates = out[18 + 6 * n:18 + 8 * n].reshape(-1, 2)
        rates[:, 0], rates[:, 1] = sample.speed_rate, sample.terms[:, 8]
        k = 18 + 8 * n
        out[k] = self.params.rho
        k += 1
        if self._estimating:
            out[k:k + 3] = self.disturbance
            k += 3
        if self._rate_penalty:
            out[k:k + 3] = self._last_tau
            k += 3
        if self._lag > 0.0:
            out[k:k + 3] = self._delivered if delivered is None else delivered
            k += 3
        assert k == out.size, "the parameter layout of _build_problem"
        return out

    def _advance_thrust(self, t: float) -> np.ndarray:
        """Bring the delivered wrench to time t [s] under the last command; return the mean wrench
        the plant got since the previous step (the command itself without a lag)."""
        dt = 0.0 if self._last_time is None else t - self._last_time
        self._last_time = t
        if self._lag <= 0.0:
            self._delivered = self._last_tau.copy()
            return self._last_tau.copy()
        if dt <= 0.0:  # no time has passed: the thrusters deliver what they did
            return self._delivered.copy()
        decay, mean_weight = _lag_weights(dt, self._lag)
        mean = self._last_tau + (self._delivered - self._last_tau) * mean_weight
        self._delivered = self._last_tau + (self._delivered - self._last_tau) * decay
        return mean

    def _evaluate_step_data(self, u: np.ndarray, par: np.ndarray) -> list[np.ndarray]:
        """The compiled step data at linearisation point u: [res, vec J, row, upper, sat τ_h, V, sᵀG, sᵀa,
        V̇_h, bound] as flat arrays (buffers reused by the next call: copy what must survive)."""
        self._step_data.inputs[0][:] = u
        self._step_data.inputs[1][:] = par
        return self._step_data()

    def _solve(self, par: np.ndarray, data: list[np.ndarray]) -> tuple[np.ndarray, int, str | None]:
        """Run the configured solver from the warm start: (u, iterations, failure message or None).

        ``data`` is the step-data evaluated at the warm start (the first RTI linearisation)."""
        p = self.params
        u = self._warm
        assert u is not None, "step() sets the warm start before solving"
        if p.solver == "ipopt":
            sol = self._nlp(x0=u, p=par, lbx=-1.0, ubx=1.0, lbg=-np.inf, ubg=0.0)
            stats = self._nlp.stats()
            u_opt = np.asarray(sol["x"], dtype=float).ravel()
            if not stats["success"]:
                return u_opt, int(stats.get("iter_count", 0)), f"solver failed ({stats['return_status']})"
            return u_opt, int(stats.get("iter_count", 0)), None
        iterations = 0
        qp_in = self._qp.inputs
        hess = qp_in[0].reshape(u.size, u.size)  # a view: the product lands in the QP's buffer
        for k in range(p.sqp_iterations):
            if k > 0:
                data = self._evaluate_step_data(u, par)
            # J (n_res, 3N) is stored column-major, so its flat buffer read row-major is Jᵀ.
            jac_t = data[1].reshape(-1, self._n_res)
            twice_jac_t = 2.0 * jac_t
            # min ‖res + J(v − u)‖²  ⇔  min ½ vᵀ(2JᵀJ)v + (2Jᵀ(res − J u))ᵀ v: the QP variable is v itself.
            np.matmul(twice_jac_t, jac_t.T, out=hess)  # symmetric: row- and column-major agree
            qp_in[1][:] = twice_jac_t @ (data[0] - jac_t.T @ u)
            if p.use_contraction:
                qp_in[2][:] = data[2]
                qp_in[4][:] = data[3]
            qp_in[7][:] = u
            u, count, failure = self._run_qp()
            iterations += count
            if failure is not None:
                return u, iterations, failure
        return u, iterations, None

    def _run_qp(self) -> tuple[np.ndarray, int, str | None]:
        """One QP on the data in its input buffers: (v, iterations, failure message or None).

        DAQP (``error_on_fail``) raises on a failure and reports no iteration count (CasADi's interface
        gives −1: a QP counts as one iteration), so its statistics are read only when it failed; qrqp's
        (which claims success in some failures: every output is checked in :meth:`_finish`) every time."""
        try:
            u = self._qp()[0].copy()
        except RuntimeError:  # DAQP failed: its status says why
            qp_in = self._qp.inputs  # H, g, A finite; the bounds (lba, uba, lbx, ubx) may be ±inf, not NaN
            posed = all(np.all(np.isfinite(b)) for b in qp_in[:3]) and not any(np.isnan(b).any()
                                                                            for b in qp_in[3:7])
            if not posed:
                # Not a failed solve but a step that cannot be posed (an absurd state overflowed the
                # linearisation): raised, as CasADi's ill-posed-problem check raised before, so the caller
                # resets the step's state (the integral that absorbed the absurd error) instead of
                # falling back with it kept.
                raise FloatingPointError("tracker QP data not finite (state out of range)") from None
            stats = self._qp.stats()
            return (self._qp.outputs[0].copy(), max(int(stats.get("iter_count", 1)), 1),
                    f"solver failed ({stats.get('return_status', 'unknown')})")
        if self.params.solver == "rti-daqp":
            return u, 1, None
        stats = self._qp.stats()
        iterations = max(int(stats.get("iter_count", 1)), 1)
        if not stats["success"]:
            return u, iterations, f"solver failed ({stats.get('return_status', 'unknown')})"
        return u, iterations, None

    def _tau_h_rollout(self, x: np.ndarray, sample: ReferenceSample) -> np.ndarray:
        """sat(τ_h) along the predicted horizon (the first warm start, SPEC §8), stacked (3N,)."""
        p, z = self.params, self._ismc.integral.copy()
        d = self._disturbance_or_none()
        xi, out = x.copy(), []
        for i in range(p.horizon):
            law = evaluate(xi, sample.terms[i], z, self.gains, self.model, NUMPY, disturbance=d)
            tau = np.clip(law.tau_h, -self._tau_max, self._tau_max)
            out.append(tau)
            z = z + p.sample_time * np.array(law.e)  # forward Euler (the controller is trapezoidal): a guess
            xi = falcon_step(xi, tau if d is None else tau + d, p.sample_time, self.model)
        return np.concatenate(out)


@dataclass(frozen=True)
class TrackerSnapshot:
    """A tracker's step state (:meth:`LmpcTracker.snapshot`): the attributes of the tracker, of its
    ISMC integral and of its observer (None without one), each copied."""

    tracker: dict[str, Any]
    ismc: dict[str, Any]
    observer: dict[str, Any] | None


def _copied(value: Any) -> Any:
    """``value`` by value when a step could change it in place (arrays, containers), else itself."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, dict):  # Counter too
        return type(value)({key: _copied(item) for key, item in value.items()})
    if isinstance(value, tuple) and hasattr(value, "_fields"):  # a named tuple takes its fields
        return type(value)(*(_copied(item) for item in value))
    if isinstance(value, (list, deque, tuple)):
        return type(value)(_copied(item) for item in value)
    return value


def _state_of(obj: object) -> dict[str, Any]:
    return {name: _copied(value) for name, value in vars(obj).items()}


def _set_state(obj: object, state: dict[str, Any]) -> None:
    attributes = vars(obj)
    attributes.clear()  # an attribute first set after the snapshot goes too
    attributes.update({name: _copied(value) for name, value in state.items()})


#: The contraction quantities of the law at a step's state: (sat τ_h (3) [N, N, N m], V = ½‖s‖²,
#: sᵀG (3), sᵀa, bound = max(ρV̇_h, V̇_h)).
_LawValues = tuple[np.ndarray, float, np.ndarray, float, float]


def _law_values(outputs: Sequence[np.ndarray]) -> _LawValues:
    """The law's outputs of a compiled call ([sat τ_h, V, sᵀG, sᵀa, V̇_h, bound], flat buffers that the
    next call overwrites) as copies and plain floats."""
    return (outputs[0].copy(), float(outputs[1][0]), outputs[2].copy(), float(outputs[3][0]),
            float(outputs[5][0]))


def _lag_weights(dt: float, time_constant: float) -> tuple[float, float]:
    """First-order lag of time constant T_f over dt [s] towards a held command c from f₀:
    f(dt) = c + (f₀ − c)·decay and mean f over [0, dt] = c + (f₀ − c)·mean_weight."""
    decay = math.exp(-dt / time_constant)
    return decay, (time_constant / dt) * (1.0 - decay)


def _state_error(x: Any, ref: Any) -> Any:
    """x − x_D with the heading error wrapped inside the model (``ismc.pose_error``, derivative 1): ψ_D
    needs no unwrapping per step."""
    return ca.vertcat(*pose_error(x, ref, CASADI), x[3:] - ref[3:])


def _constant(expr: ca.SX, what: str) -> ca.DM:
    """``expr`` as numbers (a derivative of an affine expression); a symbol left in it is a bug here."""
    if not expr.is_constant():
        raise AssertionError(f"LmpcTracker: the derivative of {what} is not constant")
    return ca.DM(ca.evalf(expr))


def _block(forces: Sequence[ca.SX], v: ca.SX) -> Block:
    """The block of variables ``v`` (3): ∂f_i/∂v per stage, diagonal (the thrust model never couples
    axes), None where f_i does not depend on it."""
    gains: list[np.ndarray | None] = []
    for f_i in forces:
        d = np.array(_constant(ca.jacobian(f_i, v), "a stage's force"))
        if np.any(d - np.diag(np.diag(d))):
            raise AssertionError("LmpcTracker: a stage's force couples axes")
        gains.append(np.diag(d).copy() if np.any(d) else None)
    return Block(v.numel(), None, gains)


__all__ = ["PAPER_SETTINGS", "SMOOTH_INPUT_RATE_WEIGHTS", "SOLVERS", "LmpcTracker", "TrackerParams",
           "TrackerSnapshot", "TrackerStep"]
