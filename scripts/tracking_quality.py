"""Tracking quality of the sonar + obstacle tracker in the ROS-free closed loop (docs/SENSING.md).

    scripts/ros_env.sh .venv/bin/python scripts/tracking_quality.py [--scenes fig4 fig6 ...] [--random N]
        [--json FILE]

Per scene (default: every shipped scene, src/auv_core/scenes/*.yaml; ``--random N`` adds random scenes
seeds 0..N−1): the mission with ``obstacle_source="sonar"``, and against the ground truth at every step
(judged on the true pose): position and velocity RMSE of the estimates matched to the true obstacles
(an estimate matches a true obstacle when its centre lies inside the true circle; the nearest one),
the time from an obstacle entering the field of view (first step ≥ ``min_points`` noise-free beams
hit it first) to its first matched confirmed track, obstacles seen but never confirmed, and id
switches (the matched track id changing for one true obstacle). Also the outcome and the solves.

``--table1``: instead, Table 1's scenes (fig4, fig6, fig7) with the paper's method (guidance off) in
the closed loop (planner + tracker + plant: the sonar needs a vehicle), ground truth against sonar,
each with and without the event trigger: reached, collision-free, min clearance, solves.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from auv_core.closed_loop import ClosedLoopResult, run_closed_loop
from auv_core.mission import Mission
from auv_core.obstacles import ObstacleState
from auv_core.scene import SCENE_DIR, load_scene, random_scene
from auv_core.sonar import SonarParams, ray_cast


def visible_ids(pose: np.ndarray, truth: list[ObstacleState], sonar: SonarParams,
                min_points: int) -> set[int]:
    """Ids of the true obstacles that at least ``min_points`` noise-free beams hit first, in range."""
    if not truth:
        return set()
    bearings = float(pose[2]) + sonar.angles
    s = np.column_stack([ray_cast(pose[:2], bearings, [o]) for o in truth])
    first = np.argmin(s, axis=1)
    hit = s[np.arange(len(s)), first]
    ok = np.isfinite(hit) & (hit >= sonar.range_min) & (hit <= sonar.range_max)
    counts = np.bincount(first[ok], minlength=len(truth))
    return {o.id for o, c in zip(truth, counts, strict=True) if c >= min_points}


def quality(run: ClosedLoopResult, mission: Mission) -> dict[str, Any]:
    """The tracking figures of one run (see the module docstring)."""
    sonar, min_points = mission.sim_params.sonar, mission.obstacle_tracking.min_points
    pos_err, vel_err = [], []
    entered: dict[int, float] = {}
    confirmed: dict[int, float] = {}
    last_id: dict[int, int] = {}
    switches = 0
    for t, pose, truth, estimates in run.sensed:
        for oid in visible_ids(pose, truth, sonar, min_points):
            entered.setdefault(oid, t)
        for o in truth:
            if not estimates:
                break
            d = [math.dist(o.center, e.center) for e in estimates]
            k = int(np.argmin(d))
            if d[k] > o.radius:
                continue
            e = estimates[k]
            pos_err.append(d[k])
            vel_err.append(math.dist(o.velocity, e.velocity))
            if o.id in entered:
                confirmed.setdefault(o.id, t)
            if o.id in last_id and last_id[o.id] != e.id:
                switches += 1
            last_id[o.id] = e.id
    delays = [confirmed[i] - entered[i] for i in entered if i in confirmed]
    return {
        "scene": run.scene, "outcome": run.outcome, "solves": run.planner_solves, "steps": run.steps,
        "min_clearance_m": run.min_clearance,
        "position_rmse_m": float(np.sqrt(np.mean(np.square(pos_err)))) if pos_err else math.nan,
        "velocity_rmse_mps": float(np.sqrt(np.mean(np.square(vel_err)))) if vel_err else math.nan,
        "seen": len(entered), "never_confirmed": len(entered) - len(delays),
        "time_to_confirm_mean_s": float(np.mean(delays)) if delays else math.nan,
        "time_to_confirm_max_s": float(np.max(delays)) if delays else math.nan,
        "id_switches": switches,
    }


def table1(seed: int, json_path: str | None) -> int:
    """Table 1's scenes, paper's method, closed loop: ground truth vs sonar, trigger on vs off."""
    rows = []
    print(f"{'scene':6} {'obstacles':9} {'trigger':7} {'outcome':9} {'collision-free':>14} "
          f"{'min clear m':>11} {'solves':>6} {'steps':>5}")
    for name in ("fig4", "fig6", "fig7"):
        for source in ("markers", "sonar"):
            for trigger in (True, False):
                sim = {"sonar": SonarParams(seed=seed)} if source == "sonar" else {}
                mission = Mission(load_scene(name), obstacle_source=source, sim=sim,
                                  planner={"guidance": False, "event_triggered": trigger})
                run = run_closed_loop(mission)
                row = {"scene": name, "obstacles": source, "trigger": trigger, "outcome": run.outcome,
                       "collision_free": run.min_clearance >= 0.0, "min_clearance_m": run.min_clearance,
                       "solves": run.planner_solves, "steps": run.steps}
                rows.append(row)
                print(f"{name:6} {source:9} {'on' if trigger else 'off':7} {run.outcome:9} "
                      f"{str(row['collision_free']):>14} {run.min_clearance:11.3f} {run.planner_solves:6d} "
                      f"{run.steps:5d}", flush=True)
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(rows, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", nargs="*", help="shipped scene names or files (default: every shipped one)")
    ap.add_argument("--random", type=int, default=0, metavar="N", help="also random scenes, seeds 0..N-1")
    ap.add_argument("--seed", type=int, default=0, help="the sonar's seed")
    ap.add_argument("--table1", action="store_true", help="Table 1's scenes, trigger on/off, truth vs sonar")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    if args.table1:
        return table1(args.seed, args.json)
    names = args.scenes if args.scenes else sorted(p.stem for p in Path(SCENE_DIR).glob("*.yaml"))
    scenes = [load_scene(n) for n in names] + [random_scene(s) for s in range(args.random)]
    rows = []
    print(f"{'scene':16} {'outcome':9} {'solves':>6} {'pos RMSE m':>10} {'vel RMSE m/s':>12} {'seen':>4} "
          f"{'unconf':>6} {'confirm s (mean/max)':>20} {'id sw':>5}")
    for i, scene in enumerate(scenes):
        seed = args.seed if i < len(names) else args.seed + i
        mission = Mission(scene, obstacle_source="sonar", sim={"sonar": SonarParams(seed=seed)})
        row = quality(run_closed_loop(mission), mission)
        rows.append(row)
        print(f"{row['scene']:16} {row['outcome']:9} {row['solves']:6d} {row['position_rmse_m']:10.3f} "
              f"{row['velocity_rmse_mps']:12.3f} {row['seen']:4d} {row['never_confirmed']:6d} "
              f"{row['time_to_confirm_mean_s']:9.2f} / {row['time_to_confirm_max_s']:6.2f}     "
              f"{row['id_switches']:5d}", flush=True)
    if len(rows) > 1:
        def mean(key: str) -> float:
            return float(np.nanmean([r[key] for r in rows]))
        print(f"{'mean':16} {'':9} {mean('solves'):6.1f} {mean('position_rmse_m'):10.3f} "
              f"{mean('velocity_rmse_mps'):12.3f} {'':4} {sum(r['never_confirmed'] for r in rows):6d} "
              f"{mean('time_to_confirm_mean_s'):9.2f} / {max(r['time_to_confirm_max_s'] for r in rows):6.2f}"
              f"     {sum(r['id_switches'] for r in rows):5d}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
