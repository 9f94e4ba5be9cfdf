#!/usr/bin/env python3
"""Reproduce Section 5.2 of the paper (SPEC §8, §11): τ_h alone vs the LMPC on the sine reference.

Sine reference x_D = 0.5 t, y_D = sin 0.5 t, 120 steps of T = 0.2 s, x(0) = (0, 0, π/3, 0, 0, 0); the
plant is the Falcon model integrated with 10 RK4 substeps per control period (finer than the
controller's own one-step RK4 prediction). Prints a table, optionally writes JSON, and draws the paper's
Fig. 8-10 analogues (path, states vs reference, inputs) as PNG.

The first five rows are the paper's method (TrackerParams with PAPER_SETTINGS: no input-rate weight);
the rows marked R_Δ are this project's chatter-free LMPC (issue 11, docs/TRACKING.md "Chattering"): the
default input-rate weight, and that with a tanh boundary layer φ in τ_h and the contraction.

    scripts/ros_env.sh .venv/bin/python scripts/reproduce_tracking.py [--json FILE] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from auv_core.config import Timing
from auv_core.geometry import wrap_angle
from auv_core.ismc import IsmcGains, evaluate
from auv_core.models import FalconParams
from auv_core.reference import SineReference
from auv_core.tracker import PAPER_SETTINGS, SMOOTH_INPUT_RATE_WEIGHTS, LmpcTracker, TrackerParams
from auv_core.tracking_loop import SaturatedIsmc, run_tracking_loop

X0 = (0.0, 0.0, np.pi / 3, 0.0, 0.0, 0.0)


def settle_time(times, distance, radius=0.05):
    """First time after which the position error stays within ``radius`` [m] (None if it never does)."""
    outside = np.nonzero(distance > radius)[0]
    if outside.size == 0:
        return float(times[0])
    if outside[-1] + 1 >= len(times):
        return None
    return float(times[outside[-1] + 1])


def lyapunov_trace(run, controller, reference, gains, model, integrals):
    """V = ½‖s‖² and V̇ = sᵀ(a + Gτ) at each control step, recomputed with the numpy law."""
    v_vals, vdots = [], []
    for k, t in enumerate(run.times):
        law = evaluate(run.states[k], reference.sample([t]).terms[0], integrals[k], gains, model)
        s, a, g = np.array(law.s), np.array(law.a), np.array(law.G, dtype=float)
        v_vals.append(0.5 * s @ s)
        vdots.append(s @ (a + g @ run.taus[k]))
    return np.array(v_vals), np.array(vdots)


class _IntegralRecorder:
    """Wraps a controller to keep its integral state after each step (for the V trace)."""

    def __init__(self, controller):
        self.controller = controller
        self.integrals = []

    def step(self, t, x):
        out = self.controller.step(t, x)
        self.integrals.append(self.controller.integral)
        return out


def run_row(name, controller, reference, args, gains, model):
    rec = _IntegralRecorder(controller)
    run = run_tracking_loop(rec, reference, x0=X0, steps=args.steps, sample_time=args.T,
                            substeps=args.substeps, model=model)
    times, states, refs = run.times, run.states[:-1], run.references[:-1]
    dist = np.hypot(states[:, 0] - refs[:, 0], states[:, 1] - refs[:, 1])
    after = times >= 2.0 - 1e-9
    v_vals, vdots = lyapunov_trace(run, controller, reference, gains, model, rec.integrals)
    lmpc = isinstance(controller, LmpcTracker)
    row = {
        "_integrals": rec.integrals,
        "controller": name,
        "rmse_m": float(np.sqrt(np.mean(dist[after] ** 2))),
        "settle_5cm_s": settle_time(times, dist),
        "mean_abs_dtau": np.mean(np.abs(np.diff(run.taus, axis=0)), axis=0).tolist(),
        "max_abs_tau": np.max(np.abs(run.taus), axis=0).tolist(),
        "fallbacks": controller.fallback_count if lmpc else None,
        "contraction_violations": int(sum(not s.contraction_ok for s in run.steps)) if lmpc else None,
        "vdot_nonpositive_all_steps": bool(np.all(vdots <= 1e-9)),
        "v_increases": int(np.sum(np.diff(v_vals) > 1e-12)),
        "heading_rmse_rad": float(np.sqrt(np.mean(wrap_angle(states[after, 2] - refs[after, 2]) ** 2))),
    }
    if lmpc:
        active = [abs(s.vdot - s.vdot_bound) <= 1e-6 * (1 + abs(s.vdot_bound)) for s in run.steps]
        row["contraction_active_steps"] = int(sum(active))
        row["median_step_ms"] = float(np.median([s.step_time for s in run.steps]) * 1e3)
    return row, run


def chattering_analysis(args, model, reference):
    """The measurements behind docs/TRACKING.md "Chattering": per LMPC variant, after the first 10 steps
    (the start transient), mean |Δτ|, how often Δτ changes sign (1 = a period-2 oscillation), the planned
    |τ₁ − τ₀| of the accepted horizon (is the oscillation in the optimum itself?), how often the sliding
    surfaces s change sign and how often |s_i| < 2 T W_i (the band where the contraction's W|s| decrease
    over one period exceeds what V holds)."""
    variants = [
        ("paper RTI (1 QP)", PAPER_SETTINGS, IsmcGains()),
        ("paper 5 GN-SQP", PAPER_SETTINGS | {"sqp_iterations": 5}, IsmcGains()),
        ("paper IPOPT (converged)", PAPER_SETTINGS | {"solver": "ipopt"}, IsmcGains()),
        ("paper, no contraction", PAPER_SETTINGS | {"use_contraction": False}, IsmcGains()),
        ("paper, R_t = 1e-4", PAPER_SETTINGS | {"input_weights": (1e-4,) * 3}, IsmcGains()),
        ("paper, φ = 0.05", PAPER_SETTINGS, IsmcGains(boundary_layer=0.05)),
        ("paper, φ = 0.2", PAPER_SETTINGS, IsmcGains(boundary_layer=0.2)),
        *[(f"R_Δ = {w:g} (all axes)", {"input_rate_weights": (w, w, w)}, IsmcGains())
          for w in (1e-7, 1e-6, 1e-5, 1e-4)],
        ("R_Δ (default)", {}, IsmcGains()),
        ("R_Δ, φ = 0.2", {}, IsmcGains(boundary_layer=0.2)),
    ]
    skip = 10
    head = (f"{'LMPC rho=1 variant':<24} {'RMSE[mm]':>8} {'mean|Δτ| k≥10':>18} {'Δτ sign flips':>15} "
            f"{'plan |τ1−τ0|':>17} {'s sign flips':>15} {'|s|<2TW':>15}")
    lines = [head, "-" * len(head)]
    for name, settings, gains in variants:
        tracker = LmpcTracker(TrackerParams(sample_time=args.T, tau_max=tuple(args.tau_max), **settings),
                              model, gains)
        tracker.set_reference(reference)
        row, run = run_row(name, tracker, reference, args, gains, model)
        taus = run.taus[skip:]
        dtau = np.diff(taus, axis=0)
        flips = np.mean(np.sign(dtau[1:]) != np.sign(dtau[:-1]), axis=0)
        planned = np.mean([np.abs(s.tau_sequence[1] - s.tau_sequence[0]) for s in run.steps[skip:]], axis=0)
        surfaces = np.array([evaluate(run.states[k], reference.sample([t]).terms[0], z, gains, model).s
                             for k, (t, z) in enumerate(zip(run.times, row.pop("_integrals"), strict=True))],
                            dtype=float)[skip:]
        s_flips = np.mean(np.sign(surfaces[1:]) != np.sign(surfaces[:-1]), axis=0)
        band = np.mean(np.abs(surfaces) < 2.0 * args.T * np.asarray(gains.W), axis=0)

        def fmt(v, spec):
            return ",".join(format(x, spec) for x in v)

        mean_dtau = np.mean(np.abs(dtau), axis=0)
        lines.append(f"{name:<24} {row['rmse_m'] * 1e3:>8.4f} {fmt(mean_dtau, '.1f'):>18} "
                     f"{fmt(flips, '.2f'):>15} {fmt(planned, '.1f'):>17} {fmt(s_flips, '.2f'):>15} "
                     f"{fmt(band, '.2f'):>15}")
    return "\n".join(lines)


def format_table(rows):
    head = (f"{'controller':<22} {'RMSE t≥2s [mm]':>14} {'in 5 cm [s]':>11} {'mean|Δτ| u,v,r':>22} "
            f"{'max|τ| u,v,r':>20} {'fallb.':>6} {'viol.':>5} {'active':>6} {'V̇≤0':>5} {'V↑':>4}")
    lines = [head, "-" * len(head)]
    for r in rows:
        settle = "never" if r["settle_5cm_s"] is None else f"{r['settle_5cm_s']:.1f}"
        dtau = ",".join(f"{v:.1f}" for v in r["mean_abs_dtau"])
        tmax = ",".join(f"{v:.0f}" for v in r["max_abs_tau"])
        fb = "-" if r["fallbacks"] is None else str(r["fallbacks"])
        viol = "-" if r["contraction_violations"] is None else str(r["contraction_violations"])
        act = str(r.get("contraction_active_steps", "-"))
        lines.append(
            f"{r['controller']:<22} {r['rmse_m'] * 1e3:>14.4f} {settle:>11} {dtau:>22} {tmax:>20} {fb:>6} "
            f"{viol:>5} {act:>6} {'yes' if r['vdot_nonpositive_all_steps'] else 'no':>5} "
            f"{r['v_increases']:>4}"
        )
    return "\n".join(lines)


def plot(runs, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    first = next(iter(runs.values()))
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(first.references[:, 0], first.references[:, 1], "k--", lw=2, label="reference")
    for name, run in runs.items():
        ax.plot(run.states[:, 0], run.states[:, 1], lw=1, label=name)
    ax.set_xlabel("x [m] (east)")
    ax.set_ylabel("y [m] (north)")
    ax.set_aspect("equal")
    ax.legend(fontsize=7)
    ax.set_title("Path (cf. Fig. 8)")
    fig.tight_layout()
    fig.savefig(out / "path.png", dpi=120)
    plt.close(fig)

    labels = ["x [m]", "y [m]", "ψ [rad]", "u [m/s]", "v [m/s]", "r [rad/s]"]
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    t_all = np.append(first.times, first.times[-1] + (first.times[1] - first.times[0]))
    for i, ax in enumerate(axes.T.ravel()):
        ax.plot(t_all, first.references[:, i], "k--", lw=2, label="reference")
        for name, run in runs.items():
            ax.plot(t_all, run.states[:, i], lw=1, label=name)
        ax.set_ylabel(labels[i])
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle("States vs reference (cf. Fig. 9)")
    fig.tight_layout()
    fig.savefig(out / "states.png", dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, (ax, label) in enumerate(zip(axes, ["τ_u [N]", "τ_v [N]", "τ_r [N m]"], strict=True)):
        for name, run in runs.items():
            ax.step(run.times, run.taus[:, i], where="post", lw=1, label=name)
        ax.set_ylabel(label)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    fig.suptitle("Inputs (cf. Fig. 10)")
    fig.tight_layout()
    fig.savefig(out / "inputs.png", dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", type=Path, help="write the table as JSON here")
    parser.add_argument("--out", type=Path, default=Path("out/tracking"), help="directory for the PNG plots")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--steps", type=int, default=120)
    parser.add_argument("--T", type=float, default=Timing.period, help="control period [s]")
    parser.add_argument("--substeps", type=int, default=Timing.plant_substeps,
                        help="plant RK4 substeps per period")
    parser.add_argument("--small-rho", type=float, default=0.1, help="ρ of the relaxed-contraction row")
    parser.add_argument("--boundary-layer", type=float, default=0.05, help="φ of the tanh τ_h row")
    parser.add_argument("--tau-max", type=float, nargs=3, default=(1000.0, 1000.0, 500.0))
    parser.add_argument("--solver", default="rti-daqp")
    parser.add_argument("--smooth-boundary-layer", type=float, default=0.2,
                        help="φ of the R_Δ + tanh LMPC row")
    parser.add_argument("--chattering", action="store_true",
                        help="also print the chattering analysis (docs/TRACKING.md \"Chattering\")")
    args = parser.parse_args(argv)

    model, reference = FalconParams(), SineReference()
    gains = IsmcGains()
    smooth = {"sample_time": args.T, "tau_max": tuple(args.tau_max), "solver": args.solver,
              "input_rate_weights": SMOOTH_INPUT_RATE_WEIGHTS}
    base = smooth | PAPER_SETTINGS
    smooth_gains = IsmcGains(boundary_layer=args.smooth_boundary_layer)
    rows_spec = [
        ("tau_h (sgn)", SaturatedIsmc(reference, args.tau_max, gains, model), gains),
        ("tau_h (tanh)", SaturatedIsmc(reference, args.tau_max, IsmcGains(boundary_layer=args.boundary_layer),
                                       model), IsmcGains(boundary_layer=args.boundary_layer)),
        ("LMPC rho=1", LmpcTracker(TrackerParams(**base, rho=1.0), model, gains), gains),
        (f"LMPC rho={args.small_rho:g}",
         LmpcTracker(TrackerParams(**base, rho=args.small_rho), model, gains), gains),
        ("MPC no contraction",
         LmpcTracker(TrackerParams(**base, use_contraction=False), model, gains), gains),
        ("LMPC rho=1 R_Δ", LmpcTracker(TrackerParams(**smooth, rho=1.0), model, gains), gains),
        (f"LMPC rho=1 R_Δ φ={args.smooth_boundary_layer:g}",
         LmpcTracker(TrackerParams(**smooth, rho=1.0), model, smooth_gains), smooth_gains),
    ]
    rows, runs = [], {}
    for name, controller, row_gains in rows_spec:
        if isinstance(controller, LmpcTracker):
            controller.set_reference(reference)
        row, run = run_row(name, controller, reference, args, row_gains, model)
        row.pop("_integrals")
        rows.append(row)
        runs[name] = run
    print(f"Section 5.2 reproduction: sine reference, {args.steps} steps of {args.T} s, "
          f"x(0) = (0, 0, π/3, 0, 0, 0), τ_max = {tuple(args.tau_max)}, plant RK4 x{args.substeps}, "
          f"solver {args.solver}")
    print(format_table(rows))
    print("columns: mean|Δτ| = chattering per axis [N, N, N m]; viol. = contraction violations; "
          "active = steps with the contraction active; V̇≤0 = sᵀṡ ≤ 0 at every step; "
          "V↑ = steps where V = ½‖s‖² rose")
    if args.chattering:
        print("\nChattering analysis (LMPC rho=1; per axis u, v, r):")
        print(chattering_analysis(args, model, reference))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"config": {k: v for k, v in vars(args).items() if k != "json"} |
                                         {"out": str(args.out)}, "rows": rows}, indent=2, default=str))
    if not args.no_plots:
        plot(runs, args.out)
        print(f"plots: {args.out}/path.png, states.png, inputs.png")


if __name__ == "__main__":
    main()
