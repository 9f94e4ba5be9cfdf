#!/usr/bin/env python3
"""Whole planner step time (EventTriggeredPlanner.step) for the chosen solver vs IPOPT on the same OCP,
fig7 (10 obstacles, 3 moving), time-triggered (a solve every step) and event-triggered; same run, ratios."""

from __future__ import annotations

import argparse
import time

import numpy as np

from auv_core.planner import EventTriggeredPlanner, PlannerParams
from auv_core.scene import load_scene, obstacles_at


def step_times(scene, params: PlannerParams) -> tuple[np.ndarray, np.ndarray]:
    """Step wall times [s] along the trajectory the planner itself drives (kinematic follow)."""
    planner = EventTriggeredPlanner(params, fixed_point=scene.fixed_point_or_centre)
    planner.set_goal(scene.target)
    pose = np.array(scene.start, float)
    times, solves = [], []
    for k in range(int(scene.duration / params.T)):
        t = k * params.T
        obs = obstacles_at(scene, t)
        if planner.reached(pose):
            break
        t0 = time.perf_counter()
        res = planner.step(t, pose, obs)
        times.append(time.perf_counter() - t0)
        solves.append(res.solved)
        pose = planner.ocp.dense_path(pose, np.array([res.command]))[-1]
    return np.array(times), np.array(solves)


def stats(x: np.ndarray) -> str:
    ms = 1e3 * x
    return f"median {np.median(ms):7.3f} ms  p95 {np.percentile(ms, 95):7.3f} ms  max {ms.max():7.3f} ms"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="fig7")
    ap.add_argument("--solver", default=PlannerParams().solver)
    args = ap.parse_args()
    scene = load_scene(args.scene)
    for event in (False, True):
        res = {}
        for solver in (args.solver, "ipopt"):
            params = PlannerParams(solver=solver, event_triggered=event)
            step_times(scene, params)  # warm-up: builds and compiles (cached) once
            res[solver] = step_times(scene, params)
            t, s = res[solver]
            mode = "event" if event else "every"
            print(f"{mode}-triggered {solver:9} steps {t.size:3d} solves {int(s.sum()):3d}  {stats(t)}")
        ratio = np.median(res["ipopt"][0]) / np.median(res[args.solver][0])
        (ti, si), (tc, sc) = res["ipopt"], res[args.solver]
        solve_ratio = np.median(ti[si]) / np.median(tc[sc])
        print(f"  ratio ipopt/{args.solver}: step median {ratio:.1f}x, "
              f"solving-step median {solve_ratio:.1f}x")


if __name__ == "__main__":
    main()
