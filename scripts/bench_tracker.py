#!/usr/bin/env python3
"""Benchmark the tracker step (SPEC §8, §12): chosen solver vs IPOPT vs do-mpc on the identical OCP.

All in one process and one run, on the Section 5.2 closed loop (sine reference, 120 steps of 0.2 s,
plant RK4 x10), on the paper's OCP (TrackerParams with PAPER_SETTINGS) and, in two more rows, this
project's defaults (input-rate weight R_Δ; with the disturbance observer). Per-step wall time of the
*whole* tracker step — reference sampling and parameter building included — median / p95 / max, the
ratios to the chosen solver, and the tracking RMSE against a
fully converged solution (IPOPT at tol 1e-10 on the same OCP).

do-mpc gets the identical problem: discrete model x⁺ = RK4(x, τ) from auv_core.models, the same stage
cost over i = 0..N−1 (no terminal cost), the same box, the contraction row as a time-varying linear
constraint active at stage 0 only (coefficients from the same numpy τ_h law and integral state), inputs
scaled by τ_max, warm start from its previous solution and a τ_h rollout at the first step. A zero
r-term is set and the initial guess is given (SPEC §12: do-mpc sleeps in setup / the first step
otherwise).

    scripts/ros_env.sh .venv/bin/python scripts/bench_tracker.py [--json FILE] [--skip-dompc]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import time
import warnings
from pathlib import Path

import campaign_plots
import casadi as ca
import numpy as np

from auv_core.backend import CASADI
from auv_core.config import Timing
from auv_core.ismc import IsmcController, IsmcGains
from auv_core.models import FalconParams, falcon_rhs, rk4_step
from auv_core.reference import SineReference
from auv_core.tracker import PAPER_SETTINGS, LmpcTracker, TrackerParams
from auv_core.tracking_loop import run_tracking_loop

X0 = (0.0, 0.0, np.pi / 3, 0.0, 0.0, 0.0)


class TimedTracker:
    """Measures the wall time of every ``step`` call of the wrapped controller."""

    def __init__(self, controller):
        self.controller = controller
        self.times = []

    def step(self, t, x):
        started = time.perf_counter()
        out = self.controller.step(t, x)
        self.times.append(time.perf_counter() - started)
        return out


class DoMpcTracker:
    """The SPEC §8 OCP through do-mpc (IPOPT), with the tracker's ``step(t, x)`` shape."""

    def __init__(self, params: TrackerParams, reference, model: FalconParams, gains: IsmcGains):
        import do_mpc

        self.params, self.reference, self.model, self.gains = params, reference, model, gains
        n, T = params.horizon, params.sample_time
        self._tau_max = np.asarray(params.tau_max)
        m = do_mpc.model.Model("discrete", "SX")
        x = m.set_variable("_x", "x", (6, 1))
        tau = m.set_variable("_u", "tau", (3, 1))
        xref = m.set_variable("_tvp", "xref", (6, 1))
        tauref = m.set_variable("_tvp", "tauref", (3, 1))
        crow = m.set_variable("_tvp", "crow", (1, 3))
        cub = m.set_variable("_tvp", "cub", (1, 1))
        m.set_rhs("x", rk4_step(lambda xx, tt: falcon_rhs(xx, tt, model, CASADI), x, tau, T))
        m.setup()
        mpc = do_mpc.controller.MPC(m)
        mpc.settings.n_horizon = n
        mpc.settings.t_step = T
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                                    "ipopt.tol": params.ipopt_tol}
        q, r = ca.diag(ca.DM(params.state_weights)), ca.diag(ca.DM(params.input_weights))
        ex, eu = x - xref, tau - tauref
        mpc.set_objective(mterm=ca.SX(0), lterm=ex.T @ q @ ex + eu.T @ r @ eu)
        mpc.set_rterm(tau=0.0)
        mpc.bounds["lower", "_u", "tau"] = -self._tau_max
        mpc.bounds["upper", "_u", "tau"] = self._tau_max
        mpc.scaling["_u", "tau"] = self._tau_max
        mpc.set_nl_cons("contraction", crow @ tau - cub, ub=0.0)
        self._tvp = mpc.get_tvp_template()
        mpc.set_tvp_fun(lambda t_now: self._tvp)
        with contextlib.redirect_stdout(io.StringIO()):
            mpc.setup()
        self.mpc = mpc
        self._ismc = IsmcController(gains, model)
        self._reference_tracker = LmpcTracker(params, model, gains)  # only for its τ_h rollout helper
        self._offsets = np.arange(n + 1) * T
        self._first = True

    def step(self, t, x):
        x = np.asarray(x, dtype=float)
        sample = self.reference.sample(t + self._offsets)
        terms = sample.terms[0]
        law = self._ismc.step(t, x, terms)  # the same numpy law and integral state as the tracker's
        z = self._ismc.integral
        s, a, g = np.array(law.s), np.array(law.a), np.array(law.G, dtype=float)
        tau_h = np.clip(law.tau_h, -self._tau_max, self._tau_max)
        vdot_h = s @ (a + g @ tau_h)
        bound = max(self.params.rho * vdot_h, vdot_h)
        xref = sample.state.copy()
        psi = np.unwrap(xref[:, 2])
        xref[:, 2] = psi + 2 * np.pi * np.round((x[2] - psi[0]) / (2 * np.pi))
        for k in range(self.params.horizon + 1):
            self._tvp["_tvp", k, "xref"] = xref[k]
            self._tvp["_tvp", k, "tauref"] = sample.wrench[k]
            self._tvp["_tvp", k, "crow"] = (s @ g) if k == 0 else np.zeros(3)
            self._tvp["_tvp", k, "cub"] = (bound - s @ a) if k == 0 else 1e6
        if self._first:
            self.mpc.x0 = x
            self.mpc.u0 = tau_h
            self.mpc.set_initial_guess()
            self._reference_tracker._ismc.integral = z.copy()
            rollout = self._reference_tracker._tau_h_rollout(x, sample).reshape(-1, 3)
            for k in range(self.params.horizon):
                self.mpc.opt_x_num["_u", k, 0] = rollout[k]
            self._first = False
        self.mpc.t0 = t
        with contextlib.redirect_stdout(io.StringIO()):
            u = self.mpc.make_step(x.reshape(-1, 1))
        return np.asarray(u, dtype=float).ravel()


def rmse_to(run, other):
    d = run.states[:, :2] - other.states[:, :2]
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def tracking_rmse(run):
    after = run.times >= 2.0 - 1e-9
    d = run.states[:-1][after, :2] - run.references[:-1][after, :2]
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--skip-dompc", action="store_true")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    model, reference, gains = FalconParams(), SineReference(), IsmcGains()

    def closed_loop(controller):
        timed = TimedTracker(controller)
        run = run_tracking_loop(timed, reference, X0, args.steps, Timing.period, Timing.plant_substeps, model)
        return run, np.array(timed.times) * 1e3

    rows = {}
    build = {}
    for name, params in [
        ("daqp RTI (chosen)", TrackerParams(**PAPER_SETTINGS, solver="rti-daqp", sqp_iterations=1)),
        ("daqp 2 GN-SQP", TrackerParams(**PAPER_SETTINGS, solver="rti-daqp", sqp_iterations=2)),
        ("qrqp RTI", TrackerParams(**PAPER_SETTINGS, solver="rti-qrqp", sqp_iterations=1)),
        ("ipopt", TrackerParams(**PAPER_SETTINGS, solver="ipopt")),
        ("converged (ipopt 1e-10)", TrackerParams(**PAPER_SETTINGS, solver="ipopt", ipopt_tol=1e-10,
                                                  max_nlp_iterations=3000, max_solve_time=10.0)),
        # this project's defaults (issue 11): the step-time cost of R_Δ and of the observer; their RMSE
        # columns compare another OCP with the paper's converged one
        ("daqp RTI R_Δ (default)", TrackerParams(solver="rti-daqp")),
        ("daqp RTI R_Δ + observer", TrackerParams(solver="rti-daqp", disturbance_estimation=True)),
    ]:
        started = time.perf_counter()
        tracker = LmpcTracker(params, model, gains)
        build[name] = time.perf_counter() - started
        tracker.set_reference(reference)
        run, ms = closed_loop(tracker)
        rows[name] = (run, ms, tracker.fallback_count)
    if not args.skip_dompc:
        started = time.perf_counter()
        dompc = DoMpcTracker(TrackerParams(**PAPER_SETTINGS), reference, model, gains)
        build["do-mpc"] = time.perf_counter() - started
        run, ms = closed_loop(dompc)
        rows["do-mpc"] = (run, ms, None)

    converged = rows["converged (ipopt 1e-10)"][0]
    chosen_median = np.median(rows["daqp RTI (chosen)"][1])
    conv_rmse = tracking_rmse(converged)
    table = []
    for name, (run, ms, fallbacks) in rows.items():
        table.append({
            "solver": name,
            "build_s": build[name],
            "median_ms": float(np.median(ms)),
            "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(np.max(ms)),
            "ratio_median_to_chosen": float(np.median(ms) / chosen_median),
            "tracking_rmse_mm": tracking_rmse(run) * 1e3,
            "rmse_rel_to_converged": tracking_rmse(run) / conv_rmse - 1.0,
            "traj_rms_diff_to_converged_mm": rmse_to(run, converged) * 1e3,
            "fallbacks": fallbacks,
        })
    head = (f"{'solver':<24} {'build[s]':>8} {'median[ms]':>10} {'p95[ms]':>8} {'max[ms]':>8} "
            f"{'×chosen':>8} {'RMSE[mm]':>9} {'ΔRMSE vs conv':>13} {'traj Δ[mm]':>10} {'fallb.':>6}")
    print(f"Tracker step benchmark: Section 5.2 closed loop, {args.steps} steps, N = 10, "
          "same process and run")
    print(head)
    print("-" * len(head))
    for r in table:
        fb = "-" if r["fallbacks"] is None else str(r["fallbacks"])
        print(f"{r['solver']:<24} {r['build_s']:>8.2f} {r['median_ms']:>10.3f} {r['p95_ms']:>8.3f} "
              f"{r['max_ms']:>8.3f} {r['ratio_median_to_chosen']:>8.1f} {r['tracking_rmse_mm']:>9.4f} "
              f"{r['rmse_rel_to_converged'] * 100:>12.2f}% {r['traj_rms_diff_to_converged_mm']:>10.4f} "
              f"{fb:>6}")
    if "do-mpc" in rows:
        print(f"do-mpc / chosen, median step time: {np.median(rows['do-mpc'][1]) / chosen_median:.1f}×")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"steps": args.steps, "rows": table}, indent=2))
        print(campaign_plots.bench_tracker_plots({"steps": args.steps, "rows": table}, args.json.parent))


if __name__ == "__main__":
    main()
