#!/usr/bin/env python3
"""Whole planner step time (EventTriggeredPlanner.step) for the chosen solver vs IPOPT on the same OCP
(issue 4: median ≤ 1 ms on solve steps and ≥ 8× faster than IPOPT), same run, printed as ratios.

Same states: on fig7 (10 obstacles, 3 moving) the vehicle follows the chosen solver's commands
kinematically; the (t, pose, obstacles) of every step are recorded, and a fresh planner per solver is
stepped through them (each warm-started from its own previous plan) — the same OCP at the same states,
one solver at a time. Time-triggered (a solve every step) and event-triggered. Rows: all steps, and the
solve steps only (what the target is about). Every solver runs with the planner's default (the global
guide on, issue 13); the row ``<solver>/noguide`` is the chosen solver with ``guidance`` false (the
paper's method) through the same states, and the guide's own search times are printed apart.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import campaign_plots
import numpy as np

from auv_core.planner import EventTriggeredPlanner, PlannerParams
from auv_core.scene import load_scene, obstacles_at

NOGUIDE = "/noguide"


def params_for(solver: str, event: bool) -> PlannerParams:
    """``solver`` with the default guide, or ``<solver>/noguide`` without it."""
    return PlannerParams(solver=solver.removesuffix(NOGUIDE), event_triggered=event,
                         guidance=not solver.endswith(NOGUIDE))


def drive(scene, solver: str, event: bool) -> list[tuple]:
    """The (t, pose, obstacles) of every step while the vehicle follows ``solver``'s commands."""
    planner = EventTriggeredPlanner(params_for(solver, event),
                                    fixed_point=scene.fixed_point_or_centre)
    planner.set_goal(scene.target)
    pose = np.array(scene.start, float)
    states = []
    for k in range(int(round(scene.duration / planner.params.T))):
        t = k * planner.params.T
        if planner.reached(pose):
            break
        obs = obstacles_at(scene, t)
        states.append((t, pose.copy(), obs))
        res = planner.step(t, pose, obs)
        pose = planner.ocp.dense_path(pose, np.array([res.command]))[-1]
    return states


SEARCHES: dict[tuple[str, bool], list[float]] = {}  # the guide's search wall times [s] per replay


def replay(scene, states: list[tuple], solver: str, event: bool,
           repeat: int) -> tuple[np.ndarray, np.ndarray]:
    """(step wall times [s], solved flags) of a fresh planner stepped through ``states``, ``repeat``
    times (pooled). Each solver runs alone, so no solver pollutes another's caches."""
    times, solved, searches = [], [], []
    for _ in range(repeat):
        planner = EventTriggeredPlanner(params_for(solver, event), fixed_point=scene.fixed_point_or_centre)
        planner.set_goal(scene.target)
        for t, pose, obs in states:
            t0 = time.perf_counter()
            res = planner.step(t, pose, obs)
            times.append(time.perf_counter() - t0)
            solved.append(res.solved)
            if res.guide_search_time > 0.0:
                searches.append(res.guide_search_time)
    SEARCHES[(solver, event)] = searches
    return np.array(times), np.array(solved)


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
    ap.add_argument("--repeat", type=int, default=3, help="replays per solver, pooled")
    ap.add_argument("--plot", type=Path, default=Path("out/bench/bench_planner_ratios.png"),
                    help="bar chart of the ratios (PNG)")
    args = ap.parse_args()
    ratios: dict[str, float] = {}
    scene = load_scene(args.scene)
    also = [s for s in args.also if s not in (args.solver, "ipopt")]
    solvers = [args.solver, args.solver + NOGUIDE, *also, "ipopt"]
    print(f"scene {args.scene}, whole EventTriggeredPlanner.step wall time [ms] on the states of the "
          f"trajectory driven by {args.solver}, {args.repeat} replays each")
    print(f"{'mode':6} {'solver':9} {'steps':>5} {'solves':>6} | {'solve steps: median':>19} {'p95':>8} "
          f"{'max':>8} | {'all steps: median':>17} {'p95':>8} {'max':>8}")
    for event in (False, True):
        states = drive(scene, args.solver, event)
        for solver in solvers:
            replay(scene, states[:3], solver, event, 1)  # warm-up: builds and compiles (cached) once
        res = {solver: replay(scene, states, solver, event, args.repeat) for solver in solvers}
        mode = "event" if event else "every"
        for solver in solvers:
            t, s = res[solver]
            print(f"{mode:6} {solver:9} {t.size:5d} {int(s.sum()):6d} | {ms(t[s]):>37} | {ms(t):>35}")
        tg, sg = res[args.solver]
        tn, sn = res[args.solver + NOGUIDE]
        found = SEARCHES[(args.solver, event)]
        print(f"  {mode}: {args.solver} with/without the guide: solve-step median "
              f"{np.median(tg[sg]) / np.median(tn[sn]):4.2f}x, all-step median "
              f"{np.median(tg) / np.median(tn):4.2f}x;"
              f" guide searches {len(found)} over {args.repeat} replays"
              + (f", {1e3 * np.median(found):.2f} ms median, {1e3 * max(found):.2f} ms max" if found else ""))
        ti, si = res["ipopt"]
        for solver in solvers[:-1]:
            tc, sc = res[solver]
            solve_ratio = np.median(ti[si]) / np.median(tc[sc])
            ratios[f"{mode}: ipopt/{solver}, solve steps"] = float(solve_ratio)
            step_ratio = np.median(ti) / np.median(tc)
            target = "MET" if np.median(tc[sc]) <= 1e-3 and solve_ratio >= 8.0 else "not met"
            print(f"  {mode}: ipopt/{solver} solve-step median ratio {solve_ratio:5.1f}x, all-step median "
                  f"ratio {step_ratio:4.1f}x (target ≤ 1 ms and ≥ 8x: {target})")
    print(campaign_plots.ratio_bar_chart(ratios, args.plot, title="planner: IPOPT / chosen, median",
                                         target=8.0))


if __name__ == "__main__":
    main()
