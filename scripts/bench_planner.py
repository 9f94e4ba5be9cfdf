#!/usr/bin/env python3
"""Whole planner step time (EventTriggeredPlanner.step) for the chosen solver vs IPOPT on the same OCP
(issue 4: median ≤ 1 ms on solve steps and ≥ 8× faster than IPOPT), same run, printed as ratios.

Same states: on fig7 (10 obstacles, 3 moving) the vehicle follows the chosen solver's commands
kinematically; the (t, pose, obstacles) of every step are recorded, and a fresh planner per solver is
stepped through them (each warm-started from its own previous plan) — the same OCP at the same states,
the solvers interleaved step by step in a shuffled order (load hits all alike), ``--repeat`` replays:
medians per replay, printed as the median over replays with the min–max spread; ``--json FILE|-``.
Time-triggered (a solve every step) and event-triggered. Rows: all steps, and the solve steps only
(what the target is about). Every solver runs with the planner's default (the global guide on, issue
13); the row ``<solver>/noguide`` is the chosen solver with ``guidance`` false (the
paper's method) through the same states, and the guide's own search times are printed apart.
"""

from __future__ import annotations

import argparse
import json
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


Replay = tuple[np.ndarray, np.ndarray, list[float]]  # step times [s], solved flags, guide search times [s]


def replay_interleaved(scene, states: list[tuple], solvers: list[str], event: bool, repeats: int,
                       rng: np.random.Generator) -> dict[str, list[Replay]]:
    """Per solver, per repeat: (step wall times [s], solved flags, the guide's search times [s]) of a fresh
    planner stepped through ``states`` (each warm-started from its own previous plan). The planners
    advance interleaved: at every state each solver takes its step, in a freshly shuffled order, so a load
    change on the machine hits all solvers alike."""
    out: dict[str, list[Replay]] = {s: [] for s in solvers}
    for _ in range(repeats):
        planners = {}
        for solver in solvers:
            planners[solver] = EventTriggeredPlanner(params_for(solver, event),
                                                     fixed_point=scene.fixed_point_or_centre)
            planners[solver].set_goal(scene.target)
        times: dict[str, list[float]] = {s: [] for s in solvers}
        solved: dict[str, list[bool]] = {s: [] for s in solvers}
        searches: dict[str, list[float]] = {s: [] for s in solvers}
        for t, pose, obs in states:
            for i in rng.permutation(len(solvers)):
                solver = solvers[i]
                t0 = time.perf_counter()
                res = planners[solver].step(t, pose, obs)
                times[solver].append(time.perf_counter() - t0)
                solved[solver].append(res.solved)
                if res.guide_search_time > 0.0:
                    searches[solver].append(res.guide_search_time)
        for solver in solvers:
            out[solver].append((np.array(times[solver]), np.array(solved[solver], dtype=bool),
                                searches[solver]))
    return out


def median_ms(x: np.ndarray) -> float:
    return float(1e3 * np.median(x)) if x.size else float("nan")


def summary(runs: list[Replay]) -> dict:
    """Medians per repeat (solve steps, all steps) [ms], their median and min–max, p95 / max pooled."""
    solve = np.array([median_ms(t[s]) for t, s, _ in runs])
    every = np.array([median_ms(t) for t, _, _ in runs])
    pooled = np.concatenate([t for t, _, _ in runs]) * 1e3
    pooled_solve = np.concatenate([t[s] for t, s, _ in runs]) * 1e3
    return {"steps": int(runs[0][0].size), "solves": int(runs[0][1].sum()),
            "solve_median_ms": float(np.median(solve)), "solve_median_spread": [float(solve.min()),
                                                                              float(solve.max())],
            "solve_p95_ms": float(np.percentile(pooled_solve, 95)) if pooled_solve.size else float("nan"),
            "solve_max_ms": float(pooled_solve.max()) if pooled_solve.size else float("nan"),
            "all_median_ms": float(np.median(every)), "all_median_spread": [float(every.min()),
                                                                          float(every.max())],
            "all_p95_ms": float(np.percentile(pooled, 95)), "all_max_ms": float(pooled.max()),
            "_solve": solve, "_all": every}


def fmt(med: float, spread: list[float]) -> str:
    return f"{med:8.3f} ({spread[0]:.3f}–{spread[1]:.3f})"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="fig7")
    ap.add_argument("--solver", default=PlannerParams().solver, help="the solver under test")
    ap.add_argument("--also", nargs="*", default=["sqp-daqp"], help="further solvers to time alongside")
    ap.add_argument("--repeat", "--repeats", type=int, default=3, dest="repeat",
                    help="interleaved replays; medians per replay, spread over replays")
    ap.add_argument("--seed", type=int, default=0, help="seed of the per-step solver order")
    ap.add_argument("--json", help="write the figures here ('-': print them)")
    ap.add_argument("--plot", type=Path, default=Path("out/bench/bench_planner_ratios.png"),
                    help="bar chart of the ratios (PNG)")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    ratios: dict[str, float] = {}
    rows: list[dict] = []
    scene = load_scene(args.scene)
    also = [s for s in args.also if s not in (args.solver, "ipopt")]
    solvers = [args.solver, args.solver + NOGUIDE, *also, "ipopt"]
    print(f"scene {args.scene}, whole EventTriggeredPlanner.step wall time [ms] on the states of the "
          f"trajectory driven by {args.solver}; {args.repeat} replays, all solvers interleaved step by step "
          "in a shuffled order; median over replays of each replay's median (min–max)")
    print(f"{'mode':6} {'solver':16} {'steps':>5} {'solves':>6} | {'solve steps: median':>27} {'p95':>8} "
          f"{'max':>8} | {'all steps: median':>27} {'p95':>8} {'max':>8}")
    for event in (False, True):
        mode = "event" if event else "every"
        states = drive(scene, args.solver, event)
        replay_interleaved(scene, states[:3], solvers, event, 1, rng)  # warm-up: builds, compiles (cached)
        runs = replay_interleaved(scene, states, solvers, event, args.repeat, rng)
        summ = {solver: summary(runs[solver]) for solver in solvers}
        for solver in solvers:
            m = summ[solver]
            print(f"{mode:6} {solver:16} {m['steps']:5d} {m['solves']:6d} | "
                  f"{fmt(m['solve_median_ms'], m['solve_median_spread']):>27} {m['solve_p95_ms']:8.3f} "
                  f"{m['solve_max_ms']:8.3f} | {fmt(m['all_median_ms'], m['all_median_spread']):>27} "
                  f"{m['all_p95_ms']:8.3f} {m['all_max_ms']:8.3f}")
        g, n = summ[args.solver], summ[args.solver + NOGUIDE]
        found = [x for _, _, f in runs[args.solver] for x in f]
        print(f"  {mode}: {args.solver} with/without the guide: solve-step median "
              f"{np.median(g['_solve'] / n['_solve']):4.2f}x, all-step median "
              f"{np.median(g['_all'] / n['_all']):4.2f}x;"
              f" guide searches {len(found)} over {args.repeat} replays"
              + (f", {1e3 * np.median(found):.2f} ms median, {1e3 * max(found):.2f} ms max" if found else ""))
        ip = summ["ipopt"]
        for solver in solvers:
            m = summ[solver]
            solve_r = ip["_solve"] / m["_solve"]  # per replay: both medians from the same interleaved run
            step_r = ip["_all"] / m["_all"]
            row = {"mode": mode, "solver": solver, **{k: v for k, v in m.items() if not k.startswith("_")},
                   "ipopt_ratio_solve": float(np.median(solve_r)),
                   "ipopt_ratio_solve_spread": [float(solve_r.min()), float(solve_r.max())],
                   "ipopt_ratio_all": float(np.median(step_r)),
                   "ipopt_ratio_all_spread": [float(step_r.min()), float(step_r.max())]}
            rows.append(row)
            if solver == "ipopt":
                continue
            ratios[f"{mode}: ipopt/{solver}, solve steps"] = row["ipopt_ratio_solve"]
            target = "MET" if m["solve_median_ms"] <= 1.0 and row["ipopt_ratio_solve"] >= 8.0 else "not met"
            print(f"  {mode}: ipopt/{solver} solve-step median ratio {row['ipopt_ratio_solve']:5.1f}x "
                  f"({solve_r.min():.1f}–{solve_r.max():.1f}), all-step median ratio "
                  f"{row['ipopt_ratio_all']:4.1f}x (target ≤ 1 ms and ≥ 8x: {target})")
    print(campaign_plots.ratio_bar_chart(ratios, args.plot, title="planner: IPOPT / chosen, median",
                                         target=8.0))
    result = {"scene": args.scene, "repeats": args.repeat, "interleaved": "per step, shuffled", "rows": rows}
    if args.json == "-":
        print(json.dumps(result, indent=1))
    elif args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2))
        print(args.json)


if __name__ == "__main__":
    main()
