#!/usr/bin/env python3
"""Robustness of the trackers in real water (issue 11): controllers × plant conditions, one table.

The Section 5.2 task (sine reference x_D = 0.5 t, y_D = sin 0.5 t, x(0) = (0, 0, π/3, 0, 0, 0), T = 0.2 s)
run against the core :class:`auv_core.simulator.Simulator` (the missions' plant, obstacle-free scene,
10 RK4 substeps) under each condition:

- ``nominal``       the SPEC's ideal plant;
- ``current``       a constant 0.2 m/s current at 45° to the path's mean direction (+x);
- ``gauss_markov``  that current with Gauss–Markov speed (σ 0.05 m/s) and direction (σ 0.2 rad)
                    variation, T_c = 10 s;
- ``mismatch``      the plant's added mass +20 %, its damping −20 % (models.scaled_falcon);
- ``noise``         odometry noise of a DVL/USBL-aided navigation solution (the realistic profile's):
                    pose σ (0.05 m, 0.05 m, 0.0175 rad), twist σ (0.01 m/s, 0.01 m/s, 0.005 rad/s);
- ``thruster_lag``  first-order thruster lag, T_f = 0.1 s;
- ``all``           all of them at once;
- ``delay``         (beyond the issue's list) the navigation solution 1 step (0.2 s) late, nothing else.

Rows: τ_h (sgn), τ_h (tanh, φ = 0.05), the paper's LMPC at ρ = 1 and ρ = 0.1, MPC without the
contraction (all three with the paper's OCP), and this project's LMPC (ρ = 1, docs/TRACKING.md):
``LMPC R_Δ`` (the default input-rate weight that removes the period-2 chattering), ``LMPC R_Δ+DOB``
(with the disturbance observer and its state filter, told the thrusters' time constant — 0 or 0.1 s,
the plant's, as from a datasheet — and the navigation solution's latency), ``LMPC R_Δ+DOB T_f=0`` (the
same, never told of a lag: what an unmodelled thruster lag does) and ``LMPC 10R_Δ+DOB T_f=.05`` (a lag
known only roughly: 0.05 s assumed for plants of 0 and 0.1 s, with ten times R_Δ). Every number is a
measurement of this run; errors are against the true state.

JSON keys per row: controller, condition, rmse_m (t ≥ 2 s), max_error_m (t ≥ 2 s), steady_state_error_m
(mean over the last quarter), mean_abs_dtau (3: surge [N], sway [N], yaw [N m]), fallbacks,
contraction_violations (null for τ_h), plus disturbance_estimate_mean (body FLU, last quarter, for the
observer rows) and dropouts.

    scripts/ros_env.sh .venv/bin/python scripts/robustness.py [--json FILE] [--steps 200]
        [--conditions current all] [--controllers "LMPC R_Δ+DOB"]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from auv_core.config import Timing
from auv_core.disturbance import ObserverParams
from auv_core.ismc import IsmcGains
from auv_core.models import DEFAULT_FALCON, scaled_falcon
from auv_core.reference import SineReference
from auv_core.scene import Scene
from auv_core.sensing import SensingParams
from auv_core.simulator import SimParams, Simulator
from auv_core.tracker import PAPER_SETTINGS, SMOOTH_INPUT_RATE_WEIGHTS, LmpcTracker, TrackerParams
from auv_core.tracking_loop import SaturatedIsmc, run_tracking_loop
from auv_core.water import CurrentParams

X0 = (0.0, 0.0, math.pi / 3, 0.0, 0.0, 0.0)
TAU_MAX = TrackerParams().tau_max
SEED = 11

_ANGLE = math.radians(45.0)
CURRENT = CurrentParams(velocity=(0.2 * math.cos(_ANGLE), 0.2 * math.sin(_ANGLE)))
GAUSS_MARKOV = replace(CURRENT, sigma=0.05, direction_sigma=0.2, time_constant=10.0, seed=SEED)
MISMATCH = scaled_falcon(DEFAULT_FALCON, added_mass=1.2, damping=0.8)
NOISE = SensingParams(pose_sigma=(0.05, 0.05, 0.0175), twist_sigma=(0.01, 0.01, 0.005), seed=SEED)
THRUSTER_LAG_S = 0.1

#: condition -> SimParams fields (besides dt and substeps)
CONDITIONS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "current": {"current": CURRENT},
    "gauss_markov": {"current": GAUSS_MARKOV},
    "mismatch": {"falcon": MISMATCH},
    "noise": {"sensing": NOISE},
    "thruster_lag": {"thruster_time_constant": THRUSTER_LAG_S},
    "all": {"current": GAUSS_MARKOV, "falcon": MISMATCH, "sensing": NOISE,
            "thruster_time_constant": THRUSTER_LAG_S},
    "delay": {"sensing": SensingParams(delay_steps=1)},
}

#: A row setting replaced by the condition's thruster time constant (the controller knows its thrusters).
PLANT_LAG = "plant"
#: A row setting replaced by ObserverParams() with the condition's measurement delay (the latency of the
#: navigation solution is known).
PLANT_OBSERVER = "plant observer"
#: The row for a lag known only roughly (0.05 s assumed, plants of 0 and 0.1 s): ten times R_Δ.
ROBUST_INPUT_RATE_WEIGHTS = tuple(10.0 * w for w in SMOOTH_INPUT_RATE_WEIGHTS)

#: controller name -> (kind, TrackerParams overrides or IsmcGains boundary layer)
CONTROLLERS: dict[str, tuple[str, dict[str, Any]]] = {
    "tau_h (sgn)": ("ismc", {"boundary_layer": 0.0}),
    "tau_h (tanh)": ("ismc", {"boundary_layer": 0.05}),
    "LMPC rho=1": ("lmpc", {"rho": 1.0}),
    "LMPC rho=0.1": ("lmpc", {"rho": 0.1}),
    "MPC no contraction": ("lmpc", {"use_contraction": False}),
    "LMPC R_Δ": ("lmpc", {"rho": 1.0, "input_rate_weights": SMOOTH_INPUT_RATE_WEIGHTS}),
    "LMPC R_Δ+DOB": ("lmpc", {"rho": 1.0, "input_rate_weights": SMOOTH_INPUT_RATE_WEIGHTS,
                              "disturbance_estimation": True, "observer": PLANT_OBSERVER,
                              "thruster_time_constant": PLANT_LAG}),
    "LMPC R_Δ+DOB T_f=0": ("lmpc", {"rho": 1.0, "input_rate_weights": SMOOTH_INPUT_RATE_WEIGHTS,
                                    "disturbance_estimation": True, "observer": ObserverParams()}),
    "LMPC 10R_Δ+DOB T_f=.05": ("lmpc", {"rho": 1.0, "input_rate_weights": ROBUST_INPUT_RATE_WEIGHTS,
                                        "disturbance_estimation": True, "observer": ObserverParams(),
                                        "thruster_time_constant": 0.05}),
}
#: The paper's LMPC (tracker.PAPER_SETTINGS), under every row's own settings.
PAPER = PAPER_SETTINGS | {"disturbance_estimation": False}


def sim_params(condition: str, sample_time: float, seed: int = SEED) -> SimParams:
    """The plant of ``condition``, its current's and sensor's random streams seeded by ``seed``."""
    fields = dict(CONDITIONS[condition])
    for name in ("current", "sensing"):
        if name in fields:
            fields[name] = replace(fields[name], seed=seed)
    return SimParams(dt=sample_time, substeps=Timing.plant_substeps, **fields)


def build_controller(name: str, reference: SineReference, sample_time: float, condition: str,
                     cache: dict[tuple[tuple[str, str], ...], LmpcTracker]) -> SaturatedIsmc | LmpcTracker:
    """A fresh controller of row ``name`` (LMPC solvers are built once per parameter set and reset);
    the rows that are told the plant's thruster time constant and measurement delay get those of
    ``condition``."""
    kind, settings = CONTROLLERS[name]
    plant = CONDITIONS[condition]
    delay = plant["sensing"].delay_steps if "sensing" in plant else 0
    told = {PLANT_LAG: plant.get("thruster_time_constant", 0.0),
            PLANT_OBSERVER: ObserverParams(delay_steps=delay)}
    settings = {k: told[v] if isinstance(v, str) and v in told else v for k, v in settings.items()}
    if kind == "ismc":
        return SaturatedIsmc(reference, TAU_MAX, IsmcGains(**settings), DEFAULT_FALCON)
    params = TrackerParams(sample_time=sample_time, **(PAPER | settings))
    key = tuple(sorted((k, repr(v)) for k, v in (PAPER | settings).items()))
    tracker = cache.get(key)
    if tracker is None:
        tracker = cache[key] = LmpcTracker(params, DEFAULT_FALCON, IsmcGains())
    tracker.reset()
    tracker.set_reference(reference)
    return tracker


def run_row(name: str, condition: str, steps: int, sample_time: float,
            cache: dict[tuple[tuple[str, str], ...], LmpcTracker], seed: int = SEED) -> dict[str, Any]:
    """One controller under one condition: the row of the table."""
    reference = SineReference()
    controller = build_controller(name, reference, sample_time, condition, cache)
    scene = Scene("robustness", start=(X0[0], X0[1], X0[2]), target=(1e3, 0.0, 0.0), obstacles=(),
                  duration=steps * sample_time + 1.0)
    plant = Simulator(scene, sim_params(condition, sample_time, seed), x0=X0)
    run = run_tracking_loop(controller, reference, X0, steps, sample_time, plant=plant)
    states, refs, times = run.states[:-1], run.references[:-1], run.times
    dist = np.hypot(states[:, 0] - refs[:, 0], states[:, 1] - refs[:, 1])
    after = times >= 2.0 - 1e-9
    last = times >= times[-1] - 0.25 * (times[-1] - times[0]) - 1e-9
    lmpc = controller if isinstance(controller, LmpcTracker) else None
    row = {
        "controller": name,
        "condition": condition,
        "rmse_m": float(np.sqrt(np.mean(dist[after] ** 2))),
        "max_error_m": float(np.max(dist[after])),
        "steady_state_error_m": float(np.mean(dist[last])),
        "mean_abs_dtau": np.mean(np.abs(np.diff(run.taus, axis=0)), axis=0).tolist(),
        "fallbacks": lmpc.fallback_count if lmpc else 0,
        "contraction_violations": (int(sum(not s.contraction_ok for s in run.steps))
                                   if lmpc and lmpc.params.use_contraction else None),
        "dropouts": run.dropouts,
    }
    if lmpc and lmpc.params.disturbance_estimation:
        tail = [s.disturbance for s, t in zip(run.steps, times, strict=False) if t >= times[last][0]]
        row["disturbance_estimate_mean"] = np.mean(tail, axis=0).tolist()
    if not np.all(np.isfinite(run.states)) or not np.all(np.isfinite(run.taus)):
        row["non_finite"] = True
    return row


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"{'condition':<13} {'controller':<23} {'RMSE[mm]':>9} {'max[mm]':>8} {'ss[mm]':>8} "
            f"{'mean|Δτ| u,v,r':>20} {'fallb.':>6} {'viol.':>5}")
    lines = [head, "-" * len(head)]
    for r in rows:
        dtau = ",".join(f"{v:.1f}" for v in r["mean_abs_dtau"])
        viol = "-" if r["contraction_violations"] is None else str(r["contraction_violations"])
        lines.append(f"{r['condition']:<13} {r['controller']:<23} {r['rmse_m'] * 1e3:>9.2f} "
                     f"{r['max_error_m'] * 1e3:>8.1f} {r['steady_state_error_m'] * 1e3:>8.2f} {dtau:>20} "
                     f"{r['fallbacks']:>6} {viol:>5}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", type=Path, help="write the rows (and the configuration) as JSON here")
    parser.add_argument("--steps", type=int, default=200, help="control steps per run (default 200 = 40 s)")
    parser.add_argument("--T", type=float, default=Timing.period, help="control period [s]")
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS))
    parser.add_argument("--controllers", nargs="+", default=list(CONTROLLERS), choices=list(CONTROLLERS))
    parser.add_argument("--seed", type=int, default=SEED, help="seed of the current and the sensor noise")
    args = parser.parse_args(argv)
    if args.steps < 20:
        parser.error("--steps must be >= 20 (the metrics start at t = 2 s)")
    started = time.perf_counter()
    cache: dict[tuple[tuple[str, str], ...], LmpcTracker] = {}
    rows = [run_row(name, condition, args.steps, args.T, cache, args.seed)
            for condition in args.conditions for name in args.controllers]
    print(f"Robustness: sine reference, {args.steps} steps of {args.T} s, core Simulator (RK4 x"
          f"{Timing.plant_substeps}); RMSE and max error over t >= 2 s, ss = mean error over the last "
          f"quarter; {time.perf_counter() - started:.0f} s")
    print(format_table(rows))
    bad = [r for r in rows if r.get("non_finite")]
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        config = {"steps": args.steps, "T": args.T, "x0": X0, "seed": args.seed,
                  "conditions": {c: {k: repr(v) for k, v in CONDITIONS[c].items()} for c in args.conditions},
                  "controllers": {n: {k: repr(v) for k, v in CONTROLLERS[n][1].items()}
                                  for n in args.controllers}}
        args.json.write_text(json.dumps({"config": config, "rows": rows}, indent=1))
        print(f"rows: {args.json}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
