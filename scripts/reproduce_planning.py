#!/usr/bin/env python3
"""Section 5.1 / Table 1 reproduction (SPEC §4): each shipped scene with and without the event trigger.

Planner-only: the vehicle follows the planner's (v, ω) kinematically (SPEC §1). Prints a table, writes
``--json FILE`` and PNG plots (Fig. 4/6/7-like paths with each solve's predicted sequence dashed, and the
Fig. 5 velocity profile) into ``--out DIR``. Reached = within PlannerParams.goal_tolerance (0.1 m) of the
target position. Clearance = hull (r_auv) to obstacle surface, sampled and between samples.

The first table is the paper's method (``guidance`` off: Table 1, on the paper's scenes). The second runs
the same planner with the global guide (issue 13, docs/PLANNING.md) on those scenes and on the shipped
``wall`` (a wall across the straight line with a way round), where the paper's method parks.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auv_core.planner import PlannerParams  # noqa: E402
from auv_core.planning_run import planning_mission, run_scene  # noqa: E402
from auv_core.scene import load_scene, obstacles_at  # noqa: E402

PAPER_SCENES = ["fig4", "fig6", "fig7"]


def plot_run(scene, run, out: Path, suffix: str = "") -> None:
    fig, ax = plt.subplots(figsize=(6, 6))
    for o in obstacles_at(scene, 0.0):
        ax.add_patch(plt.Circle(o.center, o.radius, fill=False, color="k", ls=":"))
    t_end = run.times[-1] if run.times.size else 0.0
    for spec in scene.obstacles:
        trace = np.array([spec.center_at(t) for t in np.linspace(0.0, t_end, 50)])
        ax.plot(trace[:, 0], trace[:, 1], color="g", lw=0.8)
        if spec.present_at(t_end):
            ax.add_patch(plt.Circle(trace[-1], spec.radius, fill=False, color="g"))
    for s in run.steps:
        if s.plan is not None:
            ax.plot(s.plan.poses[:, 0], s.plan.poses[:, 1], "r--", lw=0.6)
    ax.plot(run.poses[:, 0], run.poses[:, 1], "b-", lw=1.5, label="AUV path")
    ax.plot(*scene.start[:2], "r^", ms=9, label="start")
    ax.plot(*scene.target[:2], "g^", ms=9, label="target")
    ax.plot(*scene.fixed_point_or_centre, "kx", label="fixed point A")
    ax.set_aspect("equal")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_title(f"{scene.name}, trigger {'on' if run.event_triggered else 'off'}: {run.solves} solves")
    ax.legend(loc="upper left", fontsize=7)
    fig.savefig(out / f"{scene.name}_{'event' if run.event_triggered else 'every'}{suffix}_path.png", dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(6, 4), sharex=True)
    axes[0].step(run.times, run.commands[:, 0], where="post")
    axes[0].set_ylabel("v [m/s]")
    axes[1].step(run.times, run.commands[:, 1], where="post")
    axes[1].set_ylabel("ω [rad/s]")
    axes[1].set_xlabel("t [s]")
    fig.savefig(out / f"{scene.name}_{'event' if run.event_triggered else 'every'}{suffix}_velocity.png",
                dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenes", nargs="*", default=PAPER_SCENES, help="Table 1: the paper's method")
    ap.add_argument("--guided-scenes", nargs="*", default=[*PAPER_SCENES, "wall"],
                    help="the second table: with the global guide")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--out", type=Path, default=Path("out/planning"))
    ap.add_argument("--solver", default=PlannerParams().solver)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    header = (f"{'scene':6} {'trigger':7} {'steps':>5} {'solves':>6} {'reached':>7} {'clr_s[m]':>8} "
              f"{'clr_b[m]':>8} {'len[m]':>6} {'t_tar[s]':>8} {'med[ms]':>7} {'p95[ms]':>7}  causes")
    defaults = PlannerParams()
    issue13 = {"guidance": defaults.guidance, "event_rti_iterations": defaults.event_rti_iterations}
    for guidance, names in ((False, args.scenes), (True, args.guided_scenes)):
        print("Table 1, the paper's method (no guide, one Gauss-Newton QP per solve)" if not guidance else
              f"\nthe planner's defaults (issue 13): the global guide, event-triggered solves with up to "
              f"{defaults.event_rti_iterations} Gauss-Newton QPs")
        print(header)
        for name in names:
            scene = load_scene(name)
            for trig in (False, True):
                mission = planning_mission(scene, solver=args.solver, event_triggered=trig,
                                           **(issue13 if guidance else {}))
                params = mission.planner_params
                run = run_scene(mission)
                s = run.summary() | {"guidance": guidance}
                rows.append(s)
                on = 'on' if trig else 'off'
                t_tar = s['time_to_target_s']
                print(f"{name:6} {on:7} {s['steps']:5d} {s['solves']:6d} {str(s['reached']):>7} "
                      f"{s['min_clearance_sampled_m']:8.3f} {s['min_clearance_between_m']:8.3f} "
                      f"{s['path_length_m']:6.2f} {float('nan') if t_tar is None else t_tar:8.1f} "
                      f"{s['solve_ms_median']:7.2f} {s['solve_ms_p95']:7.2f}  {s['solves_by_cause']}")
                plot_run(scene, run, args.out, "_guided" if guidance else "")
    if args.json:
        meta = {"solver": params.solver, "T": params.T, "N_p": params.N_p,
                "goal_tolerance_m": params.goal_tolerance}
        args.json.write_text(json.dumps({"params": meta, "runs": rows}, indent=2))


if __name__ == "__main__":
    main()
