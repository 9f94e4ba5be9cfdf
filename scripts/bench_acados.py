#!/usr/bin/env python3
"""The tracker's feedback phase against acados' SQP-RTI feedback phase on the same OCP (issue 16; optional).

    ACADOS_SOURCE_DIR=... PYTHONPATH=<acados_template> scripts/ros_env.sh python scripts/bench_acados.py

Needs acados (built from source, its Python ``acados_template`` and a ``t_renderer``); it is no dependency
of the project (docs/PERFORMANCE.md says how it was built here). The OCP is the paper's (SPEC §8,
``PAPER_SETTINGS``): discrete RK4 model of ``auv_core.models``, stage cost on (x_k, τ_k) with Q on
x_1..x_{N−1} and R on τ_0..τ_{N−1} (NONLINEAR_LS, Gauss-Newton), the τ_max box on the scaled input, and
the contraction row as a linear constraint on τ_0 (``D`` of stage 0; stages 1..N−1 inactive). acados
runs SQP_RTI with FULL_CONDENSING_HPIPM (the same dense 30-variable QP the tracker solves with DAQP) and
with PARTIAL_CONDENSING_HPIPM. Two closed loops on the Section 5.2 sine advance interleaved, in a shuffled
order each step: the tracker with ``rti_split`` (timed: its whole feedback step) and acados (timed: set
x₀, the stage-0 row, feedback solve, read u₀; its contraction row is computed outside the timing, so
the comparison favours acados). Preparations are timed apart.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from auv_core.backend import CASADI
from auv_core.config import Timing
from auv_core.ismc import IsmcController, IsmcGains, evaluate
from auv_core.models import FalconParams, falcon_rhs, falcon_step, rk4_step
from auv_core.reference import SineReference
from auv_core.tracker import PAPER_SETTINGS, LmpcTracker, TrackerParams

X0 = np.array([0.0, 0.0, np.pi / 3, 0.0, 0.0, 0.0])


class AcadosRti:
    """The SPEC §8 OCP through acados SQP_RTI, stepped as preparation (phase 1) and feedback (phase 2)."""

    def __init__(self, params: TrackerParams, reference, model: FalconParams, gains: IsmcGains,
                 qp_solver: str, build_dir: Path):
        from acados_template import AcadosModel, AcadosOcp, AcadosOcpSolver

        n, T = params.horizon, params.sample_time
        self.params, self.reference, self.n = params, reference, n
        self.tau_max = np.asarray(params.tau_max, dtype=float)
        x = ca.SX.sym("x", 6)
        u = ca.SX.sym("u", 3)  # τ / τ_max
        m = AcadosModel()
        m.name = f"lmpc_{qp_solver.lower()}"
        m.x, m.u = x, u
        tau = u * ca.DM(self.tau_max)
        m.disc_dyn_expr = rk4_step(lambda xx, tt: falcon_rhs(xx, tt, model, CASADI), x, tau, T)
        m.cost_y_expr = ca.vertcat(x, u * ca.DM(self.tau_max))
        # The contraction at stage 0 as acados' RTI treats a constraint: h(x₀, u₀; p) ≤ 0 linearised in the
        # preparation about the predicted x₀ and embedded with the measured x₀ in the feedback (p: the
        # reference's terms at the step and the ISMC integral z).
        p = ca.SX.sym("p", 12)
        m.p = p
        law = evaluate(x, p[:9], p[9:], gains, model, CASADI)
        s_, a_ = ca.vertcat(*law.s), ca.vertcat(*law.a)
        g_ = ca.vertcat(*[ca.horzcat(*row) for row in law.G])
        tau_h = ca.fmin(ca.fmax(ca.vertcat(*law.tau_h), -ca.DM(self.tau_max)), ca.DM(self.tau_max))
        vdot_h = s_.T @ a_ + s_.T @ g_ @ tau_h
        m.con_h_expr_0 = s_.T @ a_ + s_.T @ g_ @ tau - ca.fmax(params.rho * vdot_h, vdot_h)
        ocp = AcadosOcp()
        ocp.model = m
        ocp.solver_options.N_horizon = n
        if getattr(ocp.dims, "N", n) is None:  # acados < 0.4 (the wheel's): N lives in dims
            ocp.dims.N = n
        ocp.solver_options.tf = n * T
        ocp.cost.cost_type = "NONLINEAR_LS"
        ocp.cost.cost_type_0 = "NONLINEAR_LS"
        ocp.model.cost_y_expr_0 = m.cost_y_expr
        q, r = np.diag(params.state_weights), np.diag(params.input_weights)
        self.w = np.block([[q, np.zeros((6, 3))], [np.zeros((3, 6)), r]])
        self.w0 = np.block([[np.zeros((6, 6)), np.zeros((6, 3))], [np.zeros((3, 6)), r]])  # x₀ is measured
        ocp.cost.W, ocp.cost.W_0 = self.w, self.w0
        ocp.cost.yref, ocp.cost.yref_0 = np.zeros(9), np.zeros(9)
        ocp.cost.cost_type_e = "LINEAR_LS"  # no terminal cost (the tracker's OCP has none on x_N)
        ocp.cost.Vx_e, ocp.cost.W_e, ocp.cost.yref_e = np.eye(6), np.zeros((6, 6)), np.zeros(6)
        ocp.constraints.lbu, ocp.constraints.ubu = -np.ones(3), np.ones(3)
        ocp.constraints.idxbu = np.arange(3)
        ocp.constraints.x0 = X0.copy()
        ocp.constraints.lh_0, ocp.constraints.uh_0 = np.array([-1e9]), np.array([0.0])
        ocp.parameter_values = np.zeros(12)
        so = ocp.solver_options
        so.qp_solver = qp_solver
        so.hessian_approx = "GAUSS_NEWTON"
        so.integrator_type = "DISCRETE"
        so.nlp_solver_type = "SQP_RTI"
        so.qp_solver_warm_start = 1
        so.print_level = 0
        ocp.code_export_directory = str(build_dir / f"c_generated_{m.name}")
        self.solver = AcadosOcpSolver(ocp, json_file=str(build_dir / f"{m.name}.json"), verbose=False)
        self.ismc = IsmcController(gains, model)
        self.offsets = np.arange(n + 1) * T
        self.prepare_times: list[float] = []
        self.feedback_times: list[float] = []
        self.violations = 0  # steps whose τ₀ broke the contraction at the measured state
        self.worst_excess = 0.0  # the largest excess sᵀṡ − bound, relative to 1 + |sᵀa| + |bound|
        self._yref(0.0, X0)
        self._prepare()

    def _yref(self, t: float, x: np.ndarray) -> None:
        sample = self.reference.sample(t + self.offsets)
        self.solver.set(0, "p", np.concatenate([sample.terms[0], self.ismc.integral]))
        xref = sample.state.copy()
        psi = np.unwrap(xref[:, 2])
        xref[:, 2] = psi + 2 * np.pi * np.round((x[2] - psi[0]) / (2 * np.pi))
        for k in range(self.n):
            self.solver.cost_set(k, "yref", np.concatenate([xref[k], sample.wrench[k]]))

    def _prepare(self) -> None:
        started = time.perf_counter()
        self.solver.options_set("rti_phase", 1)
        self.solver.solve()
        self.prepare_times.append(time.perf_counter() - started)

    def step(self, t: float, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        started = time.perf_counter()
        self.solver.set(0, "lbx", x)
        self.solver.set(0, "ubx", x)
        self.solver.options_set("rti_phase", 2)
        status = self.solver.solve()
        u0 = self.solver.get(0, "u")
        self.feedback_times.append(time.perf_counter() - started)
        if status not in (0, 2):
            raise RuntimeError(f"acados feedback status {status}")
        tau = np.clip(u0, -1.0, 1.0) * self.tau_max
        # untimed: the ISMC integral advances, and the contraction is checked exactly at the measured x
        law = self.ismc.step(t, x, self.reference.sample([t]).terms[0])
        s, a, g = np.array(law.s), np.array(law.a), np.array(law.G, dtype=float)
        vdot_h = s @ (a + g @ np.clip(law.tau_h, -self.tau_max, self.tau_max))
        bound = max(self.params.rho * vdot_h, vdot_h)
        excess = s @ a + s @ g @ tau - bound
        self.violations += int(excess > 1e-7 * (1 + abs(s @ a) + abs(bound)))
        self.worst_excess = max(self.worst_excess, excess / (1 + abs(s @ a) + abs(bound)))
        self._next = (t + self.params.sample_time, x)
        return tau

    def prepare(self) -> bool:
        t, x = self._next
        self._yref(t, x)
        self._prepare()
        return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--build-dir", type=Path, default=Path("out/acados"))
    ap.add_argument("--json", help="write the figures here ('-': print them)")
    args = ap.parse_args(argv)
    args.build_dir.mkdir(parents=True, exist_ok=True)
    model, reference, gains = FalconParams(), SineReference(), IsmcGains()
    params = TrackerParams(**PAPER_SETTINGS)
    rng = np.random.default_rng(0)
    names = ["tracker split (daqp)", "acados FULL_CONDENSING_HPIPM", "acados PARTIAL_CONDENSING_HPIPM"]
    med: dict[str, list[float]] = {n: [] for n in names}
    prep: dict[str, list[float]] = {n: [] for n in names}
    rmse: dict[str, float] = {}
    violations: dict[str, int] = {n: 0 for n in names}
    tracker = LmpcTracker(TrackerParams(**PAPER_SETTINGS, rti_split=True), model, gains)
    for _ in range(args.repeats):
        tracker.reset()
        tracker.set_reference(reference)
        ctrls: dict[str, Any] = {names[0]: tracker,
                 **{name: AcadosRti(params, reference, model, gains, name.split()[1], args.build_dir)
                    for name in names[1:]}}
        xs = {n: X0.copy() for n in names}
        times: dict[str, list[float]] = {n: [] for n in names}
        tprep: dict[str, list[float]] = {n: [] for n in names}
        err: dict[str, list[float]] = {n: [] for n in names}
        for k in range(args.steps):
            t = k * Timing.period
            for i in rng.permutation(len(names)):
                name, ctrl = names[i], ctrls[names[i]]
                started = time.perf_counter()
                out = ctrl.step(t, xs[name])
                elapsed = time.perf_counter() - started
                tau = getattr(out, "tau", out)
                if name == names[0]:
                    times[name].append(elapsed)
                    p0 = time.perf_counter()
                    if ctrl.prepare():
                        tprep[name].append(time.perf_counter() - p0)
                else:
                    times[name].append(ctrl.feedback_times[-1])
                    ctrl.prepare()
                    tprep[name].append(ctrl.prepare_times[-1])
                xs[name] = falcon_step(xs[name], tau, Timing.period, model, Timing.plant_substeps)
                if t + Timing.period >= 2.0 - 1e-9:
                    ref = reference.sample([t + Timing.period]).state[0]
                    err[name].append(float(np.sum((xs[name][:2] - ref[:2]) ** 2)))
        for name in names[1:]:
            violations[name] += ctrls[name].violations
            print(f"  {name}: worst relative contraction excess {ctrls[name].worst_excess:.3g}")
        violations[names[0]] += tracker.fallback_count  # the tracker never applies a violating τ: fallback
        for name in names:
            med[name].append(1e3 * float(np.median(times[name][1:])))  # the first step is not prepared
            prep[name].append(1e3 * float(np.median(tprep[name])))
            rmse[name] = 1e3 * float(np.sqrt(np.mean(err[name])))
    rows = []
    print(f"feedback phase [ms], Section 5.2 sine, {args.steps} steps, {args.repeats} runs interleaved "
          "per step; median over runs (min–max)")
    base = np.array(med[names[0]])
    for name in names:
        v = np.array(med[name])
        ratio = base / v
        rows.append({"solver": name, "feedback_median_ms": float(np.median(v)),
                     "feedback_spread": [float(v.min()), float(v.max())],
                     "prepare_median_ms": float(np.median(prep[name])), "rmse_mm": rmse[name],
                     "tracker_over_this": float(np.median(ratio)),
                     "contraction_violations" if name != names[0] else "fallbacks": violations[name]})
        print(f"  {name:32} feedback {np.median(v):7.3f} ({v.min():.3f}–{v.max():.3f})  prepare "
              f"{np.median(prep[name]):7.3f}  RMSE {rmse[name]:.4f} mm  tracker/this "
              f"{np.median(ratio):5.2f}  "
              f"{'fallbacks' if name == names[0] else 'contraction violated'} {violations[name]}")
    if args.json == "-":
        print(json.dumps({"steps": args.steps, "repeats": args.repeats, "rows": rows}, indent=1))
    elif args.json:
        Path(args.json).write_text(json.dumps({"steps": args.steps, "repeats": args.repeats, "rows": rows},
                                              indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
