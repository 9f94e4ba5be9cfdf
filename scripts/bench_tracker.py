#!/usr/bin/env python3
"""Benchmark the tracker step (SPEC §8, §12): chosen solver vs IPOPT vs do-mpc on the identical OCP.

All in one process, on the Section 5.2 closed loop (sine reference, 120 steps of 0.2 s, plant RK4 x10),
on the paper's OCP (TrackerParams with PAPER_SETTINGS) and, in two more rows, this project's defaults
(input-rate weight R_Δ; with the disturbance observer). Every solver has its own closed loop, and the
loops advance *interleaved*: at each step every solver takes its step, in a freshly shuffled order, so a
load change on the machine hits all solvers alike. ``--repeats`` whole runs; per run the median of the
*whole* tracker step (reference sampling and parameter building included) per solver and its ratio to the
chosen solver's median of the same run; printed: the median over runs with the min–max spread, p95 / max
pooled, and the tracking RMSE against a fully converged solution (IPOPT at tol 1e-10 on the same OCP).

do-mpc gets the identical problem: discrete model x⁺ = RK4(x, τ) from auv_core.models, the same stage
cost over i = 0..N−1 (no terminal cost), the same box, the contraction row as a time-varying linear
constraint active at stage 0 only (coefficients from the same numpy τ_h law and integral state), inputs
scaled by τ_max, warm start from its previous solution and a τ_h rollout at the first step. A zero
r-term is set and the initial guess is given (SPEC §12: do-mpc sleeps in setup / the first step
otherwise). do-mpc runs in its best plain setup (``DOMPC_SETUPS["best"]``, docs/PERFORMANCE.md);
``--dompc-plain`` adds the first benchmark's setup as a row. ``--alone`` also times the chosen solver on its
own closed loop, no other solver in between (its code and data stay in the caches: the interleaved rows pay
for the other solvers' evicting them, docs/PERFORMANCE.md "Trimming the full step").

    scripts/ros_env.sh .venv/bin/python scripts/bench_tracker.py [--json FILE|-] [--repeats 3] [--skip-dompc]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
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
from auv_core.tracking_loop import TrackingLoop

X0 = (0.0, 0.0, np.pi / 3, 0.0, 0.0, 0.0)


class TimedTracker:
    """Measures the wall time of every ``step`` call of the wrapped controller."""

    def __init__(self, controller):
        self.controller = controller
        self.times = []
        self.prepare_times = []

    def step(self, t, x):
        started = time.perf_counter()
        out = self.controller.step(t, x)
        self.times.append(time.perf_counter() - started)
        return out

    def prepare(self):
        """The controller's preparation phase (an LmpcTracker with rti_split), timed apart."""
        prepare = getattr(self.controller, "prepare", None)
        if prepare is None:
            return False
        started = time.perf_counter()
        made = prepare()
        if made:
            self.prepare_times.append(time.perf_counter() - started)
        return made


#: do-mpc configurations: "plain" as first benchmarked (do-mpc's defaults: it records multipliers and
#: solver stats every step; tvp filled through the struct), "best" = plain + these IPOPT options + no
#: per-step records + the tvp filled as one vector (docs/PERFORMANCE.md).
DOMPC_SETUPS: dict[str, dict] = {
    "plain": {},
    "best": {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5, "ipopt.warm_start_bound_push": 1e-9,
             "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.check_derivatives_for_naninf": "no"},
}


class DoMpcTracker:
    """The SPEC §8 OCP through do-mpc (IPOPT), with the tracker's ``step(t, x)`` shape."""

    def __init__(self, params: TrackerParams, reference, model: FalconParams, gains: IsmcGains,
                 setup: str = "best"):
        import do_mpc

        if setup not in DOMPC_SETUPS:
            raise ValueError(f"do-mpc setup {setup!r}: one of {tuple(DOMPC_SETUPS)}")
        self.params, self.reference, self.model, self.gains = params, reference, model, gains
        self.setup = setup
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
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": params.ipopt_tol}
        if setup == "best":
            # do-mpc's own speed advice: keep no per-step records beyond the trajectory; IPOPT warm-started
            # from do-mpc's previous primal-dual solution (it passes lam_x0 / lam_g0) with a small initial
            # barrier and small bound pushes (the warm start is near-optimal), no NaN check of derivatives.
            mpc.settings.store_lagr_multiplier = False
            mpc.settings.store_solver_stats = []
            opts.update(DOMPC_SETUPS["best"])
        mpc.settings.nlpsol_opts = opts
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
        self._tvp_rows = np.zeros((n + 1, 13))  # per stage [xref (6), tauref (3), crow (3), cub]: the
        self._tvp_rows[1:, 12] = 1e6  # template's layout (checked below); the row is active at stage 0 only
        self._tvp.master = ca.DM(self._tvp_rows.ravel())
        if float(self._tvp["_tvp", 1, "cub"]) != 1e6:
            raise RuntimeError("do-mpc's tvp layout is not [xref, tauref, crow, cub] per stage")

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
        if self.setup == "best":  # one vector assignment instead of 4 (N + 1) struct look-ups
            rows = self._tvp_rows
            rows[:, :6], rows[:, 6:9] = xref, sample.wrench
            rows[0, 9:12], rows[0, 12] = s @ g, bound - s @ a
            self._tvp.master = ca.DM(rows.ravel())
        else:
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


SOLVERS = {
    "daqp RTI (chosen)": dict(**PAPER_SETTINGS, solver="rti-daqp", sqp_iterations=1),
    # the same RTI split (issue 16): the timed step is the feedback phase; the preparation is timed apart
    "daqp RTI split: feedback": dict(**PAPER_SETTINGS, solver="rti-daqp", rti_split=True),
    "daqp 2 GN-SQP": dict(**PAPER_SETTINGS, solver="rti-daqp", sqp_iterations=2),
    "qrqp RTI": dict(**PAPER_SETTINGS, solver="rti-qrqp", sqp_iterations=1),
    "ipopt": dict(**PAPER_SETTINGS, solver="ipopt"),
    "converged (ipopt 1e-10)": dict(**PAPER_SETTINGS, solver="ipopt", ipopt_tol=1e-10,
                                    max_nlp_iterations=3000, max_solve_time=10.0),
    # this project's defaults (issue 11): the step-time cost of R_Δ and of the observer; their RMSE
    # columns compare another OCP with the paper's converged one
    "daqp RTI R_Δ (default)": dict(solver="rti-daqp"),
    "daqp RTI R_Δ + observer": dict(solver="rti-daqp", disturbance_estimation=True),
}
CHOSEN = "daqp RTI (chosen)"


def spread(values) -> list[float]:
    """[min, max] of per-repeat figures."""
    return [float(np.min(values)), float(np.max(values))]


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path, help="write the table (and plot) here; '-' prints the JSON")
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--repeats", type=int, default=3,
                        help="whole interleaved runs; medians are over each run's steps, spread over runs")
    parser.add_argument("--seed", type=int, default=0, help="seed of the per-step solver order")
    parser.add_argument("--skip-dompc", action="store_true")
    parser.add_argument("--alone", action="store_true",
                        help="also time the chosen solver on its own loop (no other solver in between)")
    parser.add_argument("--dompc-plain", action="store_true",
                        help="also time do-mpc as first benchmarked (defaults, struct-filled tvp)")
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")
    model, reference, gains = FalconParams(), SineReference(), IsmcGains()
    rng = np.random.default_rng(args.seed)

    build: dict[str, float] = {}
    controllers: dict[str, object] = {}
    for name, kwargs in SOLVERS.items():
        started = time.perf_counter()
        controllers[name] = LmpcTracker(TrackerParams(**kwargs), model, gains)
        build[name] = time.perf_counter() - started
    dompc = [] if args.skip_dompc else ["do-mpc (best setup)"]
    dompc += ["do-mpc (plain)"] if args.dompc_plain and not args.skip_dompc else []

    def new_dompc(name):
        return DoMpcTracker(TrackerParams(**PAPER_SETTINGS), reference, model, gains,
                            setup="plain" if "plain" in name else "best")

    for name in dompc:
        started = time.perf_counter()
        new_dompc(name)
        build[name] = time.perf_counter() - started
    names = list(SOLVERS) + dompc
    medians: dict[str, list[float]] = {n: [] for n in names}
    prepare_medians: dict[str, list[float]] = {n: [] for n in names}
    pooled: dict[str, list[float]] = {n: [] for n in names}
    runs, fallbacks = {}, {}
    for _ in range(args.repeats):
        timed, loops = {}, {}
        for name in names:
            if name in controllers:
                tracker = controllers[name]
                tracker.reset()
                tracker.set_reference(reference)
                ctrl = tracker
            else:
                ctrl = new_dompc(name)  # do-mpc keeps its data and warm start: a fresh one per run
            timed[name] = TimedTracker(ctrl)
            loops[name] = TrackingLoop(timed[name], reference, X0, Timing.period, Timing.plant_substeps,
                                       model)
        # every step, the solvers in a new random order: load changes hit all of them alike
        for _ in range(args.steps):
            for i in rng.permutation(len(names)):
                loops[names[i]].advance()
        for name in names:
            ms = np.array(timed[name].times) * 1e3
            medians[name].append(float(np.median(ms)))
            if timed[name].prepare_times:
                prepare_medians[name].append(float(np.median(timed[name].prepare_times)) * 1e3)
            pooled[name].extend(ms.tolist())
            runs[name] = loops[name].result()
            fallbacks[name] = controllers[name].fallback_count if name in controllers else None

    converged = runs["converged (ipopt 1e-10)"]
    conv_rmse = tracking_rmse(converged)
    chosen = np.array(medians[CHOSEN])
    table = []
    for name in names:
        run, ms, med = runs[name], np.array(pooled[name]), np.array(medians[name])
        ratios = med / chosen  # per repeat: both medians from the same interleaved run
        table.append({
            "solver": name,
            "build_s": build[name],
            "median_ms": float(np.median(med)),
            "median_ms_spread": spread(med),
            "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(np.max(ms)),
            "ratio_median_to_chosen": float(np.median(ratios)),
            "ratio_spread": spread(ratios),
            "tracking_rmse_mm": tracking_rmse(run) * 1e3,
            "rmse_rel_to_converged": tracking_rmse(run) / conv_rmse - 1.0,
            "traj_rms_diff_to_converged_mm": rmse_to(run, converged) * 1e3,
            "fallbacks": fallbacks[name],
        })
        if prepare_medians[name]:
            table[-1]["prepare_median_ms"] = float(np.median(prepare_medians[name]))
            table[-1]["prepare_median_spread"] = spread(prepare_medians[name])
    load = os.getloadavg()  # the machine's 1/5/15-min load: absolute times follow it, ratios much less
    result = {"steps": args.steps, "repeats": args.repeats, "interleaved": "per step, shuffled",
              "dompc_setup": DOMPC_SETUPS["best"], "load_average": list(load), "rows": table}
    head = (f"{'solver':<24} {'build[s]':>8} {'median[ms] (spread)':>21} {'p95[ms]':>8} {'max[ms]':>8} "
            f"{'×chosen (spread)':>18} {'RMSE[mm]':>9} {'ΔRMSE vs conv':>13} {'traj Δ[mm]':>10} "
            f"{'fallb.':>6}")
    print(f"Tracker step benchmark: Section 5.2 closed loop, {args.steps} steps, N = 10, "
          f"{args.repeats} runs, "
          "all solvers interleaved step by step in a shuffled order; medians over each run's steps, "
          f"median over runs (min–max); load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end")
    print(head)
    print("-" * len(head))
    for r in table:
        fb = "-" if r["fallbacks"] is None else str(r["fallbacks"])
        lo, hi = r["median_ms_spread"]
        rlo, rhi = r["ratio_spread"]
        print(f"{r['solver']:<24} {r['build_s']:>8.2f} {r['median_ms']:>8.3f} ({lo:.3f}–{hi:.3f}) "
              f"{r['p95_ms']:>8.3f} {r['max_ms']:>8.3f} {r['ratio_median_to_chosen']:>7.1f} "
              f"({rlo:.1f}–{rhi:.1f}) "
              f"{r['tracking_rmse_mm']:>9.4f} {r['rmse_rel_to_converged'] * 100:>12.2f}% "
              f"{r['traj_rms_diff_to_converged_mm']:>10.4f} {fb:>6}")
    for r in table:
        if "prepare_median_ms" in r:
            lo, hi = r["prepare_median_spread"]
            print(f"{r['solver']}: preparation phase (after the wrench is out) "
                  f"{r['prepare_median_ms']:.3f} ms median ({lo:.3f}–{hi:.3f}); the feedback phase is the "
                  "row's step time")
    for name in dompc:
        row = next(r for r in table if r["solver"] == name)
        print(f"{name} / chosen, median step time: {row['ratio_median_to_chosen']:.1f}× "
              f"(runs: {row['ratio_spread'][0]:.1f}–{row['ratio_spread'][1]:.1f}×)")
    if args.alone:
        alone = []
        for _ in range(args.repeats):
            tracker = controllers[CHOSEN]
            tracker.reset()
            tracker.set_reference(reference)
            timed_alone = TimedTracker(tracker)
            loop = TrackingLoop(timed_alone, reference, X0, Timing.period, Timing.plant_substeps, model)
            for _ in range(args.steps):
                loop.advance()
            alone.append(float(np.median(timed_alone.times)) * 1e3)
        result["chosen_alone_median_ms"] = float(np.median(alone))
        result["chosen_alone_spread"] = spread(alone)
        print(f"{CHOSEN} alone (no other solver between its steps): {np.median(alone):.3f} ms median "
              f"({min(alone):.3f}–{max(alone):.3f})")
    if args.json and str(args.json) == "-":
        print(json.dumps(result, indent=1))
    elif args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
        print(campaign_plots.bench_tracker_plots(result, args.json.parent))

if __name__ == "__main__":
    main()
