#!/usr/bin/env python3
"""Whole planner step time (EventTriggeredPlanner.step) for the chosen solver vs IPOPT on the same OCP
(issue 4: median ≤ 1 ms on solve steps and ≥ 8× faster than IPOPT), same run, printed as ratios.

Paired: on fig7 (10 obstacles, 3 moving) the vehicle follows the chosen solver's command kinematically;
at every step each solver's planner is stepped with the identical (t, pose, obstacles) — the same OCP
at the same states, each warm-started from its own previous plan. Time-triggered (a solve every step)
and event-triggered. Rows: all steps, and the solve steps only (what the target is about).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auv_core.planner import EventTriggeredPlanner, PlannerParams
from auv_core.scene import load_scene, obstacles_at


def paired_run(scene, solvers: list[str], event: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{solver: (step wall times [s], solved flags)} along the trajectory driven by solvers[0]."""
    planners = {}
    for solver in solvers:
        planners[solver] = EventTriggeredPlanner(PlannerParams(solver=solver, event_triggered=event),
                                                 fixed_point=scene.fixed_point_or_centre)
        planners[solver].set_goal(scene.target)
    lead = planners[solvers[0]]
    pose = np.array(scene.start, float)
    times = {s: [] for s in solvers}
    solved = {s: [] for s in solvers}
    for k in range(int(round(scene.duration / lead.params.T))):
        t = k * lead.params.T
        obs = obstacles_at(scene, t)
        if lead.reached(pose):
            break
        command = None
        for solver, planner in planners.items():
            t0 = time.perf_counter()
            res = planner.step(t, pose, obs)
            times[solver].append(time.perf_counter() - t0)
            solved[solver].append(res.solved)
            command = res.command if command is None else command
        pose = lead.ocp.dense_path(pose, np.array([command]))[-1]
    return {s: (np.array(times[s]), np.array(solved[s])) for s in solvers}


def ms(x: np.ndarray) -> str:
    if x.size == 0:
        return f"{'-':>8} {'-':>8} {'-':>8}"
    v = 1e3 * x
    return f"{np.median(v):8.3f} {np.percentile(v, 95):8.3f} {v.max():8.3f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="fig7")
    ap.add_argument("--solver", default=PlannerParams().solver, help="the solver under test")
    ap.add_argument("--also", nargs="*", default=["sqp-daqp"], help="further solvers to time alongside")
    args = ap.parse_args()
    scene = load_scene(args.scene)
    solvers = [args.solver] + [s for s in args.also if s not in (args.solver, "ipopt")] + ["ipopt"]
    for event in (False, True):
        paired_run(scene, solvers, event)  # warm-up: builds and compiles (cached) once
    print(f"scene {args.scene}, whole EventTriggeredPlanner.step wall time [ms], paired on the trajectory "
          f"driven by {args.solver}")
    print(f"{'mode':6} {'solver':9} {'steps':>5} {'solves':>6} | {'solve steps: median':>19} {'p95':>8} "
          f"{'max':>8} | {'all steps: median':>17} {'p95':>8} {'max':>8}")
    for event in (False, True):
        res = paired_run(scene, solvers, event)
        mode = "event" if event else "every"
        for solver in solvers:
            t, s = res[solver]
            print(f"{mode:6} {solver:9} {t.size:5d} {int(s.sum()):6d} | {ms(t[s]):>37} | {ms(t):>35}")
        ti, si = res["ipopt"]
        for solver in solvers[:-1]:
            tc, sc = res[solver]
            solve_ratio = np.median(ti[si]) / np.median(tc[sc])
            step_ratio = np.median(ti) / np.median(tc)
            target = "MET" if np.median(tc[sc]) <= 1e-3 and solve_ratio >= 8.0 else "not met"
            print(f"  {mode}: ipopt/{solver} solve-step median ratio {solve_ratio:5.1f}x, all-step median "
                  f"ratio {step_ratio:4.1f}x (target ≤ 1 ms and ≥ 8x: {target})")


if __name__ == "__main__":
    main()
